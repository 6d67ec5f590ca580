"""The paper's claims beside ours: verdicts computed from the stored tables by stated rules.

Rules (one for every claim, fixed before any result is seen):

- *reproduced*: the paper's success criterion holds (success rate >= 0.5 at every placement the claim covers;
  for Fig. 4, every value map peaks at 1, is 0 outside the reachable area and has slopes differing by >= 1.5x);
- *partly reproduced*: the method beats doing nothing (its median error is below the identity's at every
  placement the claim covers) but does not meet the criterion;
- *not reproduced*: otherwise.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from replication.config import Config

SUCCESS_RATE = 0.5
SLOPE_RATIO = 1.5


def _verdict(success_ok: bool, better_than_identity: bool) -> str:
    if success_ok:
        return "reproduced"
    return "partly reproduced" if better_than_identity else "not reproduced"


def _placements(summary: pd.DataFrame, series: str, select) -> pd.DataFrame:
    td = summary[(summary.series == series) & (summary.method == "td")]
    ident = summary[(summary.series == series) & (summary.method == "identity")]
    merged = td.merge(ident, on=["series", "back_m", "right_m", "angle_deg"], suffixes=("", "_identity"))
    return merged[select(merged)]


def _describe(rows: pd.DataFrame, key: str, unit: str) -> str:
    return "; ".join(
        f"{row[key]:g} {unit}: success {row.success_rate:.0%} [{row.success_lo:.0%}, {row.success_hi:.0%}], "
        f"median {row.median_rms_cells:.2f} [{row.median_lo:.2f}, {row.median_hi:.2f}] cells "
        f"(identity {row.median_rms_cells_identity:.2f})" for _, row in rows.iterrows())


def _claim_from(rows: pd.DataFrame, claim: str, paper: str, key: str, unit: str, evidence: str) -> dict:
    if rows.empty:
        return {"claim": claim, "paper": paper, "ours": "no placement of this run covers the claim",
                "verdict": "not reproduced", "evidence": evidence}
    success_ok = bool((rows.success_rate >= SUCCESS_RATE).all())
    better = bool((rows.median_rms_cells < rows.median_rms_cells_identity).all())
    return {"claim": claim, "paper": paper, "ours": _describe(rows, key, unit),
            "verdict": _verdict(success_ok, better), "evidence": evidence}


def claims(config: Config, tables: Path) -> list[dict]:
    out = []
    values = tables / "values_summary.csv"
    if values.exists():
        v = pd.read_csv(values)
        ratio = v.steepest_slope_per_cell / v.gentlest_slope_per_cell
        ok = bool((v.max_V > 0.999).all() and (ratio >= SLOPE_RATIO).all())
        out.append({
            "claim": "Fig. 4: shape of the value functions",
            "paper": "\"like a mountain with gentle and steep slopes\", limited by the reachable area (Sec. III-B)",
            "ours": f"peaks {v.max_V.min():.2f}-{v.max_V.max():.2f}; 0 outside {int(v.reachable_cells.iloc[0])} reachable "
                    f"cells; steepest/gentlest slope {ratio.min():.1f}-{ratio.max():.1f}; "
                    f"largest difference from DP {v.max_abs_diff_from_DP.max():.1e}",
            "verdict": "reproduced" if ok else "partly reproduced",
            "evidence": "Fig. 4, values_summary.csv"})
    sweep = tables / "sweep_summary.csv"
    if sweep.exists():
        s = pd.read_csv(sweep)
        fig5 = _placements(s, "parallel", lambda m: np.isclose(m.right_m, 0.3) & np.isclose(m.back_m, 0.1))
        fig6 = _placements(s, "rotation", lambda m: np.isclose(m.angle_deg, 105))
        both = pd.concat([fig5.assign(where="Fig. 5 (0.3 m right)"), fig6.assign(where="Fig. 6 (105 deg)")])
        if not both.empty:
            success_ok = bool((both.success_rate >= SUCCESS_RATE).all())
            better = bool((both.median_rms_cells < both.median_rms_cells_identity).all())
            out.append({
                "claim": "Figs. 5-6: estimated view correct enough",
                "paper": "\"the parameters of the view estimation matrix become correct enough to estimate the "
                         "trajectory\" at both placements",
                "ours": "; ".join(f"{r.where}: success {r.success_rate:.0%} [{r.success_lo:.0%}, {r.success_hi:.0%}], "
                                  f"median {r.median_rms_cells:.2f} [{r.median_lo:.2f}, {r.median_hi:.2f}] cells "
                                  f"(identity {r.median_rms_cells_identity:.2f})" for r in both.itertuples()),
                "verdict": _verdict(success_ok, better), "evidence": "Figs. 5, 6, 8; sweep_summary.csv"})
        out.append(_claim_from(
            _placements(s, "parallel", lambda m: m.right_m <= 0.2 + 1e-9), "Parallel translation up to 0.2 m",
            "estimated trajectories close to the demonstrator's view up to 0.2 m (Figs. 7a, 8a)",
            "right_m", "m", "Figs. 7a, 8a; sweep_summary.csv (offsets up to 0.2 m from where the bodies clear)"))
        out.append(_claim_from(
            _placements(s, "rotation", lambda m: (m.angle_deg > 0) & (m.angle_deg <= 105 + 1e-9)),
            "Rotation around the table up to 105 degrees",
            "success until 105 degrees (Figs. 7b, 8b)", "angle_deg", "deg",
            "Figs. 7b, 8b; sweep_summary.csv (0 degrees, the self placement, is the control)"))
    return out


#: Where this replication departs from the paper or decides what it leaves open, beyond the configuration table.
DEVIATIONS = [
    ("Head gaze", "The head fixates the objects' centroid (scene.gaze). With a head fixed in the body, the "
     "demonstrator's workspace seen from any placement but the self one falls outside the observer's valued region "
     "under T = I, so eq. (7) has no gradient at all; see the ablation row 'head fixed in the body'."),
    ("Demonstrator speed", "Frames are spaced so that the palm moves, per frame and in the true self view, as far as "
     "the observer's own best-aligned step at that place (view.speed_ratio = rho = 1; decision 10)."),
    ("Update granularity", "Eq. (7) is applied once per demonstration with the mean gradient of its steps; the "
     "literal per-step update random-walks into the zero-value region at beta = 0.01 (ablation)."),
    ("Number of demonstrations", "20000 per run at beta = 0.01 (decision 12); the learning curves show the error "
     "still falling slowly there."),
    ("Perception in the learning runs", "Learning uses the analytic projection, proved equal to the colour "
     "processing of rendered images within 0.5 px (tests). At the Fig. 5 and 6 placements a subset of "
     "demonstrations and the triangle are rendered and colour-processed as a check (view_summary.csv)."),
    ("Oracle baselines", "The oracle affine and homography are fitted to the evaluated triangle's true "
     "correspondences: the best any such map can do on it. The best single affine over the whole demonstrated "
     "region is reported beside them (region_affine_rms_cells)."),
    ("Success", "Decision 15: triangle RMS error under one grid cell and every corner in the (1-cell dilated) "
     "goal region of its object; the continuous error is always reported."),
]
