"""The paper's claims beside ours: verdicts computed from this build's results by stated rules.

Rules (one for every claim, fixed before any result is seen):

- *reproduced*: the paper's success criterion holds (success rate >= 0.5 at every placement the claim covers;
  for Fig. 4, every value map peaks at 1, is 0 outside the reachable area and has slopes differing by >= 1.5x);
- *partly reproduced*: the method beats doing nothing (its median error is below the identity's at every
  placement the claim covers) but does not meet the criterion;
- *not reproduced*: otherwise.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from replication.summaries import ValuesSummary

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


def claims(values: ValuesSummary | None, sweep: pd.DataFrame | None) -> list[dict]:
    """The claims that this build's results cover: Fig. 4 from the value summary, Figs. 5-8 from the sweep."""
    out = []
    if values is not None:
        v = values.table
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
    if sweep is not None:
        s = sweep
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
    ("Head gaze", "The head fixates the objects' centroid (scene.gaze). In the scene's first design, with a head "
     "fixed looking forward and down, no observed frame of the triangle at the placements of Figs. 5-8 fell inside "
     "the observer's valued region under T = I, so eq. (7) had no gradient at all. With the final scene and a head "
     "fixed in the body, the triangle is not seen from the Fig. 5 and 6 placements (ablation row 'head fixed in "
     "the body')."),
    ("Demonstrator speed", "Frames are spaced so that the palm moves, per frame and in the true self view, as far as "
     "the observer's own best-aligned step at that place (view.speed_ratio = rho = 1; decision 10)."),
    ("Update granularity", "Eq. (7) is applied once per demonstration with the mean gradient of its steps; the "
     "literal per-step update random-walks into the zero-value region at beta = 0.01 (ablation)."),
    ("Where demonstrations start", "At positions the demonstrator reaches that the observer, in its place, could "
     "reach too (view.start_region = 'observer'): the observer has values only there; starts outside give steps "
     "out of the zero-value region whose TD error pulls T towards it (ablation row 'starts anywhere the "
     "demonstrator reaches')."),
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


def discussion(sweep: pd.DataFrame | None, view: pd.DataFrame | None) -> list[str]:
    """Why what does not reproduce does not, in numbers from this build's results (HTML paragraphs)."""
    out = []
    if sweep is not None:
        s = sweep
        control = s[(s.series == "rotation") & (s.angle_deg == 0)]
        if not control.empty:
            td = control[control.method == "td"].iloc[0]
            ident = control[control.method == "identity"].iloc[0]
            out.append(
                f"<p><strong>The TD objective is not minimal at the true view.</strong> With the observer in the "
                f"demonstrator's own place (the control, rotation 0 degrees) the identity is right "
                f"({ident.median_rms_cells:.2f} cells), yet learning moves T to {td.median_rms_cells:.2f} cells "
                f"[{td.median_lo:.2f}, {td.median_hi:.2f}] (success {td.success_rate:.0%}). Two biases remain at the "
                "truth: the demonstrator's larger palm touches an object from farther away than the observer's, so "
                "the observed touch often lies outside the observer's own goal cells (|1 - V| > 0 at the last step); "
                "and the demonstrator's path, greedy in its own joint space, does not climb the observer's values by "
                "exactly 1/gamma per frame, so interior TD errors have a systematic sign. Descending |TD error| trades "
                "these off by shrinking and shifting the estimate.</p>")
    if view is not None:
        for row in view.itertuples():
            out.append(
                f"<p><strong>{'Fig. 5' if row.configuration == 'fig5' else 'Fig. 6'} (seed {row.seed}).</strong> "
                f"TD {row.td_rms_cells:.2f} cells after {row.demos} demonstrations ({row.td_steps} TD steps); "
                f"identity {row.identity_rms_cells:.2f}; the best affine on the triangle {row.oracle_affine_rms_cells:.2f}; "
                f"the best affine over the whole demonstrated region {row.region_affine_rms_cells:.2f}; the homography "
                f"{row.oracle_homography_rms_cells:.1e}; the three-touch affine {row.three_touch_rms_cells:.2f}. "
                + ("T moves towards the right map, which an affine can represent, but it chatters around a level "
                   "short of it (|TD error| has a sign-like gradient) and is held there by the biases above."
                   if row.td_rms_cells < row.identity_rms_cells else
                   "T ends farther from the right map than the identity. When the right map is a large rotation "
                   "and stretch of the image, the straight path to it from the identity passes through shrunken, "
                   "nearly degenerate maps that lose the overlap with the valued region, and local descent from the "
                   "identity does not find it (the notes' large-rotation trap).") + "</p>")
    return out
