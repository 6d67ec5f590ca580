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


#: The criteria of the claims' sentences, as the sentences name them.
SENTENCE_CRITERIA = (("geometric", "geometrically"), ("imitation", "by imitation (decision 22)"),
                     ("functional", "by the functional criterion (decision 25)"))
#: How a bracket of counts names a criterion where two criteria share one verdict.
SHORT = {"geometrically": "geometric", "by imitation (decision 22)": "imitation",
         "by the functional criterion (decision 25)": "functional"}


def _readings_words(readings: list[str], total: int) -> str:
    """"under the default reading", "under both readings", "under all 3 readings", "under the default and
    paper-literal readings"."""
    if len(readings) == total > 1:
        return "under both readings" if total == 2 else f"under all {total} readings"
    return f"under the {' and '.join(readings)} reading{'s' if len(readings) > 1 else ''}"


def summary_sentences(config, rows: list[dict]) -> list[dict]:
    """One sentence per claim of Figs. 5-8, in plain words: what the paper claims, then each verdict once, with the
    criteria and readings that gave it and, in brackets, what was measured under each reading.  Criteria that give
    a verdict under the same readings share the words; one that cannot judge (decision 24) has no counts."""
    out, by_key = [], {}
    for row in rows:
        if row["key"] != "values":
            by_key.setdefault(row["key"], []).append(row)
    for claim in CLAIMS:
        here = by_key.get(claim.key, [])
        if not here:
            continue
        went = "succeed" if claim.expects == "success" else "fail"
        # verdict -> readings' words -> the criteria saying it there, each with its counts
        said: dict[str, dict[str, list[tuple[str, str]]]] = {}
        for criterion, how in SENTENCE_CRITERIA:
            answers = [(row["reading"], row["answers"][criterion]) for row in here if criterion in row["answers"]]
            groups: dict[str, list[tuple[str, object]]] = {}
            for reading, a in answers:
                groups.setdefault(a.verdict, []).append((reading, a))
            for verdict, group in groups.items():
                words = _readings_words([reading for reading, _ in group], len(answers))
                counts = ", ".join(f"{reading} {a.passed} of {a.placements}"
                                   + (_within(rows, claim, reading, criterion) if verdict == "reproduced" else "")
                                   for reading, a in group)
                judged = verdict not in (NOT_JUDGEABLE, "not covered")
                said.setdefault(verdict, {}).setdefault(words, []).append((how, counts if judged else ""))
        parts = []
        for verdict, where in said.items():
            items = []
            for words, saying in where.items():
                counts = [c for _, c in saying if c]
                if len(counts) > 1:
                    bracket = " (" + "; ".join(f"{SHORT[how]}: {c}" for how, c in saying) + ")"
                else:
                    bracket = f" ({counts[0]})" if counts else ""
                items.append(f"{' and '.join(how for how, _ in saying)} {words}{bracket}")
            head = "no placement of this build covers it" if verdict == "not covered" else f"<strong>{verdict}</strong>"
            parts.append(f"{head}: {', '.join(items)}" if verdict != "not covered" else f"{head} ({', '.join(items)})")
        out.append({"key": claim.key, "verdicts": [row["answers"][c].verdict for row in here for c in JUDGED
                                                   if c in row["answers"]],
                    "html": f"<strong>{claim.title}.</strong> The paper claims {claim.claimed} (in brackets, per "
                            f"reading, the placements that {went} of those the criterion judges): "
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
    return f" [{a.placements - a.passed} of {a.placements} within the limit too]"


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
    ranges = [f"{reading}, {rows.success_rate.min():.1%}-{rows.success_rate.max():.1%} "
              f"({rows.success_lo.min():.3f}-{rows.success_lo.max():.3f})"
              for reading, rows in exact.groupby("reading", sort=False)] if len(exact) else []
    spread = (" Across the sweep's placements, imitation with the oracle homography (exact up to rounding) succeeds "
              "in these shares of episodes per reading (the lower 95% bounds in brackets): " + "; ".join(ranges)
              + ".") if ranges else ""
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
            parts.append(f"{reading}, {int(met.criterion_met.sum())} of {len(bad)}")
    if not parts:
        return ""
    return (f" The test is blind to shape: where the median learned triangle's area ratio is outside [{low:g}, "
            f"{high:g}] (collapsed or flipped), imitation still succeeds (decision 22) at these placements of those, "
            "per reading: " + "; ".join(parts) + ". Imitation needs the mapped start and the named "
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
        good, closest = [], []
        for series in ("both", "parallel", "rotation"):
            rows = part[part.series == series]
            if rows.empty:
                continue
            where = {"both": "both series", "parallel": "the parallel series", "rotation": "the rotation series"}[series]
            if rows.reproduces.any():
                good.append(f"thresholds {_ranges(rows[rows.reproduces].threshold.to_numpy(), unit)} reproduce it "
                            f"for {where}")
            else:
                best = rows.matching.max()
                at = rows[rows.matching == best].threshold.to_numpy()
                closest.append(f"{best} of {rows.placements.iloc[0]} for {where} (at {_ranges(at, unit)})")
        bits = good + ([("for the others none does" if good else "no threshold reproduces it")
                        + "; the closest give the paper's mark at " + ", ".join(closest)] if closest else [])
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
                rows.append(f"{reading}, {td.median_rms_cells:.2f} [{td.median_lo:.2f}, {td.median_hi:.2f}] "
                            f"({td.success_rate:.0%}) against {ident.median_rms_cells:.2f}")
        if rows:
            out.append("<p><strong>The control.</strong> With the observer in the demonstrator's own place "
                       "(rotation 0 degrees) the identity is right. Where learning ends, per reading: the median "
                       "error in cells [95% interval] (the share of seeds that succeed) against the identity's: "
                       + "; ".join(rows) + ".</p>")
    if minima is not None and terms is not None:
        parts = []
        for reading in minima.reading.unique():
            m = minima[minima.reading == reading].set_index("configuration")
            t = terms[(terms.reading == reading) & (terms.configuration == "control") & (terms["at"] == "truth")]
            parts.append(
                f"{reading}, {m.loc['control', 'minimiser_rms_cells']:.2f}, "
                f"{m.loc['fig5', 'minimiser_rms_cells']:.2f} and {m.loc['fig6', 'minimiser_rms_cells']:.2f} cells, "
                f"{t.touch_share.iloc[0]:.0%} ({t.v_touch_mean.iloc[0]:.3f})")
        out.append("<p><strong>The objective (measured in the mechanism section).</strong> Medians over the "
                   "selection sets, per reading of the objective: how far J's minimiser lies from the truth at the "
                   "control, Fig. 5 and Fig. 6, and the share of J that the touch steps make at the truth (the mean "
                   "V at the observed touch): " + "; ".join(parts) + ".</p>")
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


#: The verdict box's criteria, in the claims table's words (its column headings).
VERDICT_CRITERIA = (("geometric", "geometric"), ("imitation", "by imitation (decision 22)"),
                    ("functional", "functional (decision 25)"))
#: Fig. 8's two panels and, for each, the claim within the paper's limit and the claim beyond it.
VERDICT_PANELS = (("(a) parallel", "parallel", "parallel-beyond"), ("(b) rotation", "rotation", "rotation-beyond"))


def verdict_lines(rows: list[dict], limits) -> list[dict]:
    """The verdict box at the top of the report: one line per reading and criterion, each giving Fig. 8 (a) and
    (b), within the paper's limit and beyond it, in the claims table's words, undecided and not-judgeable answers
    included (``answer`` is the claims' :class:`Answer`, or None where this build did not judge the claim)."""
    by = {(r["key"], r["reading"]): r for r in rows}
    readings = list(dict.fromkeys(r["reading"] for r in rows if r["key"] in ("parallel", "rotation")))
    bounds = {"parallel": f"{limits.parallel_right_m:.3f} m", "rotation": f"{limits.rotation_deg:g} deg"}
    lines = []
    for reading in readings:
        for question, words in VERDICT_CRITERIA:
            if not any(question in by.get((key, reading), {}).get("answers", {}) for _, key, _ in VERDICT_PANELS):
                continue
            panels = []
            for panel, within, beyond in VERDICT_PANELS:
                parts = []
                for key, where in ((within, f"up to {bounds[within]}"), (beyond, "beyond")):
                    row = by.get((key, reading))
                    parts.append({"where": where, "answer": row["answers"].get(question) if row else None})
                panels.append({"panel": panel, "parts": parts})
            answers = [part["answer"] for panel in panels for part in panel["parts"]]
            # one verdict for the whole line where every part has it and none judged a placement
            same = (answers[0] if all(a is not None and a.verdict == answers[0].verdict and a.decided
                                      and not a.placements for a in answers) else None)
            lines.append({"reading": reading, "criterion": words, "question": question, "panels": panels,
                          "all": same})
    return lines


def readings_definition(config) -> list[dict]:
    """The three readings the report sweeps, each defined by what it sets: the default (this build's
    configuration), the paper-literal one and the footnote-3 view (decision 19)."""
    from replication.experiments.selection import literal
    from replication.experiments.visibility import footnote_reading

    def sets(c) -> str:
        s, v = c.scene, c.view
        head = ("the head turned to the objects, so the triangle is watched from anywhere (the wide view)"
                if s.gaze == "objects" else
                f"the head fixed in the body, turned {s.head_yaw_deg:.3g} deg to the left")
        return f"palms {s.palm}, T in {v.coords} coordinates, beta = {v.beta:g}, {head}"

    out = [{"name": "default", "what": "the configuration of this build, chosen by the two rules below before any "
                                       "sweep ran", "sets": sets(config)}]
    if literal(config) != config:
        out.append({"name": "paper-literal", "what": "the paper's words taken literally where the default departs "
                                                     "from them (decisions 3, 17, 18)", "sets": sets(literal(config))})
    if config.scene.gaze == "objects":
        out.append({"name": "footnote-3 view", "what": "the default with the head that footnote 3 implies: it can "
                                                       "watch the demonstrator only so far (decision 19)",
                    "sets": sets(footnote_reading(config))})
    return out
