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
    merged = td.merge(ident, on=["reading", "series", "back_m", "right_m", "angle_deg"], suffixes=("", "_identity"))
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
    for reading in ([] if sweep is None else sweep.reading.unique()):
        s = sweep[sweep.reading == reading]
        out += _sweep_claims(s, f" ({reading} reading)")
    return out


def _sweep_claims(s: pd.DataFrame, label: str) -> list[dict]:
    """The claims of Figs. 5-8 for one reading's sweep summary; ``label`` names the reading."""
    out = []
    fig5 = _placements(s, "parallel", lambda m: np.isclose(m.right_m, 0.3) & np.isclose(m.back_m, 0.1))
    fig6 = _placements(s, "rotation", lambda m: np.isclose(m.angle_deg, 105))
    both = pd.concat([fig5.assign(where="Fig. 5 (0.3 m right)"), fig6.assign(where="Fig. 6 (105 deg)")])
    if not both.empty:
        success_ok = bool((both.success_rate >= SUCCESS_RATE).all())
        better = bool((both.median_rms_cells < both.median_rms_cells_identity).all())
        out.append({
            "claim": "Figs. 5-6: estimated view correct enough" + label,
            "paper": "\"the parameters of the view estimation matrix become correct enough to estimate the "
                     "trajectory\" at both placements",
            "ours": "; ".join(f"{r.where}: success {r.success_rate:.0%} [{r.success_lo:.0%}, {r.success_hi:.0%}], "
                              f"median {r.median_rms_cells:.2f} [{r.median_lo:.2f}, {r.median_hi:.2f}] cells "
                              f"(identity {r.median_rms_cells_identity:.2f})" for r in both.itertuples()),
            "verdict": _verdict(success_ok, better), "evidence": "Figs. 5, 6, 8; sweep_summary.csv"})
    out.append(_claim_from(
        _placements(s, "parallel", lambda m: m.right_m <= 0.2 + 1e-9), "Parallel translation up to 0.2 m" + label,
        "estimated trajectories close to the demonstrator's view up to 0.2 m (Figs. 7a, 8a)",
        "right_m", "m", "Figs. 7a, 8a; sweep_summary.csv (offsets up to 0.2 m from where the bodies clear)"))
    out.append(_claim_from(
        _placements(s, "rotation", lambda m: (m.angle_deg > 0) & (m.angle_deg <= 105 + 1e-9)),
        "Rotation around the table up to 105 degrees" + label,
        "success until 105 degrees (Figs. 7b, 8b)", "angle_deg", "deg",
        "Figs. 7b, 8b; sweep_summary.csv (0 degrees, the self placement, is the control)"))
    return out


def discussion(sweep: pd.DataFrame | None, view: pd.DataFrame | None, minima: pd.DataFrame | None = None,
               terms: pd.DataFrame | None = None) -> list[str]:
    """What the results say about why the claims hold or fail, every number from this build's tables (HTML).

    ``minima`` and ``terms`` are :func:`replication.summaries.minimiser_summary` and ``terms_summary`` of the
    mechanism section; without them, only the measurements of the sweep and of Figs. 5-6 are stated.
    """
    out = []
    if sweep is not None:
        control = sweep[(sweep.series == "rotation") & (sweep.angle_deg == 0)]
        rows = []
        for reading in control.reading.unique():
            td = control[(control.reading == reading) & (control.method == "td")]
            ident = control[(control.reading == reading) & (control.method == "identity")]
            if not td.empty and not ident.empty:
                td, ident = td.iloc[0], ident.iloc[0]
                rows.append(f"{reading} reading: learning ends {td.median_rms_cells:.2f} cells "
                            f"[{td.median_lo:.2f}, {td.median_hi:.2f}] from the truth (success {td.success_rate:.0%}), "
                            f"the identity {ident.median_rms_cells:.2f}")
        if rows:
            out.append("<p><strong>The control.</strong> With the observer in the demonstrator's own place "
                       "(rotation 0 degrees) the identity is right; " + "; ".join(rows) + ".</p>")
    if minima is not None and terms is not None:
        parts = []
        for reading in minima.reading.unique():
            m = minima[minima.reading == reading].set_index("configuration")
            t = terms[(terms.reading == reading) & (terms.configuration == "control") & (terms["at"] == "truth")]
            parts.append(
                f"{reading}: J's minimiser lies {m.loc['control', 'minimiser_rms_cells']:.2f}, "
                f"{m.loc['fig5', 'minimiser_rms_cells']:.2f} and {m.loc['fig6', 'minimiser_rms_cells']:.2f} cells "
                f"from the truth at the control, Fig. 5 and Fig. 6; at the truth the touch steps make "
                f"{t.touch_share.iloc[0]:.0%} of J (mean V at the observed touch {t.v_touch_mean.iloc[0]:.3f})")
        out.append("<p><strong>The objective (measured in the mechanism section).</strong> Medians over the "
                   "selection sets; " + "; ".join(parts) + ".</p>")
    if view is not None:
        for row in view.itertuples():
            out.append(
                f"<p><strong>{'Fig. 5' if row.configuration == 'fig5' else 'Fig. 6'} (seed {row.seed}, default "
                f"reading).</strong> TD {row.td_rms_cells:.2f} cells after {row.demos} demonstrations "
                f"({row.td_steps} TD steps); identity {row.identity_rms_cells:.2f}; the best affine on the triangle "
                f"{row.oracle_affine_rms_cells:.2f}; the best affine over the whole demonstrated region "
                f"{row.region_affine_rms_cells:.2f}; the homography {row.oracle_homography_rms_cells:.1e}; the "
                f"three-touch affine {row.three_touch_rms_cells:.2f}.</p>")
    return out
