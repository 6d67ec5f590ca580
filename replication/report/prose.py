"""The report's prose computed from the claims: the verdict rules in words, the summary sentences of the claims
table, the plain-words summary, the imitation check, the threshold pattern in sentences and the discussion.  Every
number in them comes from this build's results and configuration.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from replication.studies.claims import (
    CLAIMS,
    EPS,
    JUDGED,
    NOT_JUDGEABLE,
    SLOPE_RATIO,
    SUCCESS_RATE,
    Claim,
    limits_text,
    paired,
    paper_limits,
)
from replication.studies.stats import PLACEMENT_KEYS
from replication.studies.thresholds import MEASURE_TEXT, THRESHOLD_MEASURES


def rules_text(config) -> str:
    """The verdict rules, as the report states them (HTML)."""
    return ("Each claim is asked two questions. <em>Does the paper's claim hold?</em> A claim of success is "
            "<em>reproduced</em> when every placement it covers succeeds, a claim of failure when every placement it "
            "covers fails, and otherwise <em>not reproduced</em>. <em>Does learning beat no learning?</em> "
            "<em>yes</em> when, at every placement the claim covers, the learned T's median error is below the "
            "identity's and its imitation success above the identity's; <em>no</em> when at none; otherwise "
            "<em>partly</em>. A series must show the paper's boundary (decision 27): a claim of failure whose "
            "series does not succeed where the paper claims success <em>fails everywhere: no boundary shown</em>, "
            "and a claim of success whose series succeeds beyond its limit too <em>succeeds everywhere: no boundary "
            "shown</em>; neither is a reproduction. A criterion judges a placement only where it passes the oracle "
            "affine and fails the collapsed triangle and the identity (decision 24); where it cannot, the claim is "
            f"judged on the placements it can, and <em>{NOT_JUDGEABLE}</em> where none is left. Fig. 4 is reproduced when every value map peaks at 1, is 0 outside the reachable area "
            f"and has slopes differing at least {SLOPE_RATIO:g} times. Success rates carry exact (Clopper-Pearson) "
            "95% intervals, medians bootstrap ones (decision 16). Where the claims' limits fall: "
            + limits_text(paper_limits(config)))


def summary_sentences(config, rows: list[dict]) -> list[dict]:
    """One sentence per claim of Figs. 5-8, in plain words: what the paper claims, and under each criterion the
    verdict and what we measured under each reading."""
    out, by_key = [], {}
    for row in rows:
        if row["key"] != "values":
            by_key.setdefault(row["key"], []).append(row)
    for claim in CLAIMS:
        here = by_key.get(claim.key, [])
        if not here:
            continue
        went = "succeed" if claim.expects == "success" else "fail"
        parts = []
        for criterion, how in (("geometric", "geometrically"), ("imitation", "by imitation (decision 22)"),
                               ("functional", "by the functional criterion (decision 25)")):
            answers = [(row["reading"], row["answers"][criterion]) for row in here if criterion in row["answers"]]
            if not answers:
                continue
            counts = ", ".join(f"{a.passed} of {a.placements} {went} under the {reading} reading"
                               + _within(rows, claim, reading, criterion) for reading, a in answers
                               if a.verdict != "not covered")
            verdicts = {a.verdict for _, a in answers}
            n = len(answers)
            every = {1: f"the {answers[0][0]} reading", 2: "both readings"}.get(n, f"all {n} readings")
            anyone = {1: f"the {answers[0][0]} reading", 2: "either reading"}.get(n, f"any of the {n} readings")
            if verdicts == {"not covered"}:
                parts.append(f"{how}, no placement of this build covers it")
                continue
            named = verdicts - {"not covered"}
            if named == {"reproduced"}:
                verdict = f"<strong>reproduced</strong> under {every}"
            elif named == {"not reproduced"}:
                verdict = f"<strong>not reproduced</strong> under {anyone}"
            elif len(named) == 1:
                verdict = f"<strong>{next(iter(named))}</strong> under {every}"
            else:
                verdict = ", ".join(f"<strong>{a.verdict}</strong> under the {reading} reading"
                                    for reading, a in answers if a.verdict != "not covered")
            parts.append(f"{how} {verdict} ({counts})")
        out.append({"key": claim.key, "verdicts": [row["answers"][c].verdict for row in here for c in JUDGED
                                                   if c in row["answers"]],
                    "html": f"<strong>{claim.title}.</strong> The paper claims {claim.claimed}: "
                            + "; ".join(parts) + "."})
    return out


def _within(rows: list[dict], claim: Claim, reading: str, criterion: str) -> str:
    """For a claim of failure: how the placements within its limit went, when they failed too."""
    if not claim.pair:
        return ""
    pair = next((r for r in rows if r["key"] == claim.pair and r["reading"] == reading), None)
    if pair is None or pair["answers"][criterion].verdict != "not reproduced":
        return ""
    a = pair["answers"][criterion]
    return f", but so do {a.placements - a.passed} of the {a.placements} placements within the limit"


def imitation_check(config, policies: pd.DataFrame, summary: pd.DataFrame, sweep: pd.DataFrame | None) -> str:
    """How good the imitation test itself is (decision 23): imitation with the exact map at the control under each
    policy, the oracle homography's success across the sweep, and what imitation says where the learned triangle
    has lost its shape (HTML)."""
    if policies.empty:
        return ""
    parts = [f"{r.successes} of {r.episodes} episodes ({r.success_lo:.0%}-{r.success_hi:.0%}) with the "
             f"{r.policy} policy{' (the default)' if r.default else ''}"
             for r in policies[policies["map"] == "identity"].itertuples()]
    exact = summary[(summary["map"] == "oracle_homography") & (summary.series != "figure")] if len(summary) else summary
    ranges = [f"{reading}: {rows.success_rate.min():.1%}-{rows.success_rate.max():.1%} of episodes, lower 95% "
              f"bounds {rows.success_lo.min():.3f}-{rows.success_lo.max():.3f}"
              for reading, rows in exact.groupby("reading", sort=False)] if len(exact) else []
    spread = (" Across the sweep's placements, imitation with the oracle homography (exact up to rounding) succeeds "
              "in, under each reading, " + "; ".join(ranges) + ".") if ranges else ""
    return ("<p><strong>The imitation test itself (decision 23).</strong> With the exact map (the observer in the "
            "demonstrator's place, the identity), imitation reaches the demonstrated object in "
            + "; in ".join(parts) + "." + spread + _shapeless(config, summary, sweep) + "</p>")


def _shapeless(config, summary: pd.DataFrame, sweep: pd.DataFrame | None) -> str:
    """Where the learned triangle fails the shape guard, how often imitation still succeeds."""
    if sweep is None or summary.empty:
        return ""
    low, high = config.evaluation.area_ratio_range
    parts = []
    for reading in sweep.reading.unique():
        td = sweep[(sweep.reading == reading) & (sweep.method == "td")]
        bad = td[~td.median_area_ratio.between(low, high)]
        imi = paired(summary[summary.reading == reading], "learned", key="map")
        met = bad.merge(imi, on=PLACEMENT_KEYS, suffixes=("", "_imitation"))
        if len(bad):
            parts.append(f"under the {reading} reading, the median learned triangle's area ratio is outside "
                         f"[{low:g}, {high:g}] (collapsed or flipped) at {len(bad)} placements, and imitation still "
                         f"succeeds (decision 22) at {int(met.criterion_met.sum())} of them")
    if not parts:
        return ""
    return (" The test is blind to shape: " + "; ".join(parts) + ". Imitation needs the mapped start and the named "
            "object right, not the trajectory's shape, so the two criteria answer different questions.")


def pattern_sentences(config, pattern: pd.DataFrame) -> list[str]:
    """Whether any threshold reproduces the paper's circles and crosses, per reading and measure (HTML)."""
    limits = paper_limits(config)
    out = ["<p class='note'>The paper states no threshold. At each threshold of the <a href='#fig8_thresholds'>"
           f"threshold curve</a>, a placement is a circle when at least {SUCCESS_RATE:.0%} of its seeds succeed (every "
           "corner in its goal and the shape guard held), and the threshold reproduces the paper's pattern when every "
           f"placement's mark is the paper's: success up to {limits.parallel_right_m:.3f} m right and "
           f"{limits.rotation_deg:g} degrees, failure beyond (the control left out; decision 19).</p>"]
    for (reading, measure), part in pattern.groupby(["reading", "measure"], sort=False):
        name, unit = MEASURE_TEXT[measure]
        low, high, _ = getattr(config.evaluation, THRESHOLD_MEASURES[measure])
        span = f"{name}s from {low:g} to {high:g}{' ' + unit if unit else ''}"
        bits = []
        for series in ("both", "parallel", "rotation"):
            rows = part[part.series == series]
            if rows.empty:
                continue
            good = rows[rows.reproduces]
            where = {"both": "both series", "parallel": "the parallel series", "rotation": "the rotation series"}[series]
            if len(good):
                bits.append(f"for {where}, thresholds {_ranges(good.threshold.to_numpy(), unit)} reproduce it")
            else:
                best = rows.matching.max()
                at = rows[rows.matching == best].threshold.to_numpy()
                bits.append(f"for {where}, none does, and the closest ({_ranges(at, unit)}) gives the paper's mark "
                            f"at {best} of {rows.placements.iloc[0]} placements")
        out.append(f"<p><strong>{reading.capitalize()} reading, {name}s.</strong> Over {span}: "
                   + "; ".join(bits) + ".</p>")
    return out


def _ranges(values: np.ndarray, unit: str) -> str:
    """Sorted thresholds as runs of neighbours on the grid: "1.25-1.4 cells, 2 cells"."""
    values = np.sort(values)
    if len(values) == 0:
        return "none"
    step = np.min(np.diff(values)) if len(values) > 1 else 0.0
    runs, start = [], values[0]
    for a, b in zip(values[:-1], values[1:], strict=True):
        if b - a > step * 1.5 + EPS:
            runs.append((start, a))
            start = b
    runs.append((start, values[-1]))
    suffix = f" {unit}" if unit else ""
    return ", ".join(f"{a:g}{suffix}" if a == b else f"{a:g}-{b:g}{suffix}" for a, b in runs)


def discussion(sweep: pd.DataFrame | None, view: pd.DataFrame | None, minima: pd.DataFrame | None = None,
               terms: pd.DataFrame | None = None) -> list[str]:
    """What the results say about why the claims hold or fail, every number from this build's tables (HTML).

    ``minima`` and ``terms`` are :func:`replication.studies.mechanism.minimiser_summary` and ``terms_summary`` of the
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
                f"three-touch affine {row.three_touch_rms_cells:.2f}; the true triangle collapsed onto its principal "
                f"axis {row.collapsed_rms_cells:.2f}.</p>")
    return out


def plain_summary(rows: list[dict], limits, reading: str = "default") -> dict | None:
    """The counts the report's summary in plain words states, for one reading: over the placements where the paper
    claims success, how many succeed geometrically and by imitation, and at how many learning beats doing nothing;
    over those where it claims failure, how many fail by imitation."""
    mine = [r for r in rows if r.get("reading") == reading and r["key"] != "figures"]
    success = [r for r in mine if r["expects"] == "success"]
    failure = [r for r in mine if r["expects"] == "failure"]
    if not success:
        return None

    def total(group, question):
        answers = [r["answers"][question] for r in group]
        return sum(a.passed for a in answers), sum(a.placements for a in answers)

    functional = total(success, "functional") if all("functional" in r["answers"] for r in success) else None
    return {"reading": reading, "geometric": total(success, "geometric"), "imitation": total(success, "imitation"),
            "functional": functional,
            "beats": (sum(r["answers"]["beats"].verdict == "yes" for r in success), len(success)),
            "failing": total(failure, "imitation"), "limits": (limits.parallel_right_m, limits.rotation_deg)}
