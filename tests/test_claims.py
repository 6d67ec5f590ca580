"""The verdict rules of the claims, on small hand-made tables (replication.studies.claims)."""

import numpy as np
import pandas as pd
import pytest

from replication.config import Config
from replication.report.prose import summary_sentences
from replication.sim.geometry import FIG5, FIG6
from replication.studies.claims import (
    FAILS_EVERYWHERE,
    NOT_JUDGEABLE,
    ROTATION_LIMIT_DEG,
    SUCCEEDS_EVERYWHERE,
    boundary_verdicts,
    claims,
    limits_text,
    paper_limits,
)
from replication.studies.thresholds import threshold_pattern

PARALLEL = [0.15, 0.2, 0.3, 0.4, 0.5]
LIMITS = paper_limits(Config())
ANGLES = [0.0, 45.0, 105.0, 135.0]


def _placements():
    return ([("parallel", FIG5.back, r, 0.0) for r in PARALLEL]
            + [("rotation", 0.0, 0.0, a) for a in ANGLES])


def _sweep(td_rate, td_error=1.2, identity_error=3.0, reading="default"):
    """A sweep summary with the TD method's success rate and median error given per placement (functions of the
    series, right offset and angle), and the identity's."""
    rows = []
    for series, back, right, angle in _placements():
        for method, rate, error in (("td", td_rate(series, right, angle), td_error),
                                    ("identity", 0.0, identity_error)):
            rows.append({"reading": reading, "series": series, "back_m": back, "right_m": right, "angle_deg": angle,
                         "method": method, "seeds": 10, "successes": round(10 * rate), "success_rate": rate,
                         "success_lo": 0.0, "success_hi": 1.0, "median_rms_cells": error})
    return pd.DataFrame(rows)


def _imitation(learned_met, learned_rate=0.9, identity_rate=0.5, reading="default"):
    rows = []
    for series, back, right, angle in _placements():
        for name, rate, met in (("learned", learned_rate, learned_met(series, right, angle)),
                                ("identity", identity_rate, False)):
            rows.append({"reading": reading, "series": series, "back_m": back, "right_m": right, "angle_deg": angle,
                         "map": name, "episodes": 200, "success_rate": rate, "success_lo": rate - 0.05,
                         "success_hi": rate + 0.05, "criterion_met": met})
    return pd.DataFrame(rows)


def _paper(series, right, angle):
    return LIMITS.mark(series, right, angle) == "success"


def _verdicts(rows, question):
    return {(r["key"], r["reading"]): r["answers"][question].verdict for r in rows if r["key"] != "values"}


def test_the_papers_pattern_reproduces_every_claim_and_a_failure_everywhere_reproduces_none():
    """Marks exactly as footnote 3 and Fig. 8 state, under decision 19's one reading of "0.2 m away", reproduce every
    claim of Figs. 5-8, Fig. 5 (0.3 m right, within the gap's limit of 0.353 m) among them.  A failure everywhere
    reproduces no claim: the crosses fail everywhere, with no boundary shown (decision 27)."""
    rows = claims(None, _sweep(lambda *p: 1.0 if _paper(*p) else 0.0), _imitation(_paper))
    for question in ("geometric", "imitation"):
        assert set(_verdicts(rows, question).values()) == {"reproduced"}
    figures = next(r for r in rows if r["key"] == "figures")["answers"]["geometric"]
    assert (figures.passed, figures.placements) == (2, 2)
    failing = claims(None, _sweep(lambda *p: 0.0), _imitation(lambda *p: False))
    geometric = _verdicts(failing, "geometric")
    assert geometric["parallel", "default"] == geometric["rotation", "default"] == "not reproduced"
    assert geometric["figures", "default"] == "not reproduced"
    assert geometric["parallel-beyond", "default"] == geometric["rotation-beyond", "default"] == FAILS_EVERYWHERE
    sentences = {s["key"]: s["html"] for s in summary_sentences(Config(), failing)}
    assert "<strong>fails everywhere: no boundary shown</strong>" in sentences["parallel-beyond"]
    assert "within the limit too" not in sentences["parallel-beyond"]  # said by the verdict itself (decision 27)
    assert "<strong>not reproduced</strong>" in sentences["parallel"]


def test_success_needs_half_the_seeds_and_every_placement_of_the_claim():
    just = claims(None, _sweep(lambda *p: 0.5 if _paper(*p) else 0.0), _imitation(_paper))
    assert _verdicts(just, "geometric")["parallel", "default"] == "reproduced"
    below = claims(None, _sweep(lambda s, r, a: 0.4 if r == 0.2 else float(_paper(s, r, a))), _imitation(_paper))
    answer = next(r for r in below if r["key"] == "parallel")["answers"]["geometric"]
    assert answer.verdict == "not reproduced" and (answer.passed, answer.placements) == (2, 3)
    figures = next(r for r in below if r["key"] == "figures")["answers"]["geometric"]
    assert figures.placements == 2 and "Fig. 5" in figures.detail and "Fig. 6" in figures.detail


def test_a_series_must_show_its_boundary_to_reproduce_a_claim():
    """Decision 27 as a pure function: the boundary shown (both sides as the paper says) keeps both reproduced; a
    series that fails on both sides makes its failure claim fail everywhere; one that succeeds on both sides makes
    its success claim succeed everywhere; a side not covered, or a claim without a pair, keeps its verdict."""
    shown = {"parallel": ("reproduced", 2, 2), "parallel-beyond": ("reproduced", 2, 2), "figures": ("reproduced", 2, 2)}
    assert boundary_verdicts(shown) == {key: "reproduced" for key in shown}
    failing = {"parallel": ("not reproduced", 0, 2), "parallel-beyond": ("reproduced", 2, 2)}
    assert boundary_verdicts(failing) == {"parallel": "not reproduced", "parallel-beyond": FAILS_EVERYWHERE}
    partly = {"rotation": ("not reproduced", 1, 6), "rotation-beyond": ("reproduced", 5, 5)}
    assert boundary_verdicts(partly)["rotation-beyond"] == FAILS_EVERYWHERE
    succeeding = {"rotation": ("reproduced", 6, 6), "rotation-beyond": ("not reproduced", 0, 5)}
    assert boundary_verdicts(succeeding) == {"rotation": SUCCEEDS_EVERYWHERE, "rotation-beyond": "not reproduced"}
    some_beyond = {"rotation": ("reproduced", 6, 6), "rotation-beyond": ("not reproduced", 1, 5)}
    assert boundary_verdicts(some_beyond) == {"rotation": "reproduced", "rotation-beyond": "not reproduced"}
    uncovered = {"rotation": ("not covered", 0, 0), "rotation-beyond": ("reproduced", 5, 5)}
    assert boundary_verdicts(uncovered) == {"rotation": "not covered", "rotation-beyond": "reproduced"}


def test_claims_and_the_multiverse_judge_a_boundaryless_series_alike():
    """The rule reaches the claims' answers (with noise no smaller than either side's) and the multiverse's
    verdicts, from the same hand-made outcomes: everything succeeding."""
    from replication.studies.multiverse import verdicts

    rows = claims(None, _sweep(lambda *p: 1.0), _imitation(lambda *p: True))
    geometric = _verdicts(rows, "geometric")
    assert geometric["parallel", "default"] == geometric["rotation", "default"] == SUCCEEDS_EVERYWHERE
    assert geometric["figures", "default"] == "reproduced"
    placements = pd.DataFrame([{"specification": "s", "choice": "a", "series": series, "back_m": back,
                                "right_m": right, "angle_deg": angle, "geometric": True, "imitation": True}
                               for series, back, right, angle in _placements()])
    judged = verdicts(placements, ["choice"], LIMITS).set_index("criterion")
    assert (judged["parallel"] == SUCCEEDS_EVERYWHERE).all() and (judged["rotation"] == SUCCEEDS_EVERYWHERE).all()
    assert (judged["parallel-beyond"] == "not reproduced").all()


def test_learning_beats_no_learning_is_asked_apart_from_the_claim():
    rows = claims(None, _sweep(lambda *p: 0.0, td_error=1.2, identity_error=3.0),
                  _imitation(lambda *p: False, learned_rate=0.9, identity_rate=0.5))
    beats = {r["key"]: r["answers"]["beats"].verdict for r in rows if r["key"] != "values"}
    assert set(beats.values()) == {"yes"}
    worse = claims(None, _sweep(lambda *p: 0.0, td_error=4.0), _imitation(lambda *p: False, learned_rate=0.9))
    assert {r["answers"]["beats"].verdict for r in worse if r["key"] != "values"} == {"partly"}
    none = claims(None, _sweep(lambda *p: 0.0, td_error=4.0), _imitation(lambda *p: False, learned_rate=0.2))
    assert {r["answers"]["beats"].verdict for r in none if r["key"] != "values"} == {"no"}


def test_a_claim_no_placement_covers_is_not_covered():
    sweep = _sweep(lambda *p: 1.0)
    sweep = sweep[~((sweep.series == "rotation") & (sweep.angle_deg > ROTATION_LIMIT_DEG))]
    rows = claims(None, sweep, None)
    row = next(r for r in rows if r["key"] == "rotation-beyond")
    assert row["answers"]["geometric"].verdict == "not covered"
    assert row["answers"]["imitation"].verdict == "not covered"
    sentence = next(s for s in summary_sentences(Config(), rows) if s["key"] == "rotation-beyond")
    assert "no placement of this build covers it" in sentence["html"]


def _curve(rate_at):
    """A threshold curve for one reading and measure: each placement's success rate as a function of the
    threshold."""
    rows = []
    for series, back, right, angle in _placements():
        for threshold in np.round(np.arange(0.5, 3.01, 0.25), 2):
            rows.append({"reading": "default", "series": series, "back_m": back, "right_m": right,
                         "angle_deg": angle, "measure": "rms_cells", "threshold": threshold,
                         "success_rate": rate_at(series, right, angle, threshold)})
    return pd.DataFrame(rows)


def test_a_threshold_reproduces_the_pattern_only_where_every_mark_is_the_papers():
    # success below a threshold of 1.5 only where the paper claims it
    curve = _curve(lambda s, r, a, t: float(t >= 1.5 and _paper(s, r, a) or t >= 2.5))
    pattern = threshold_pattern(curve, LIMITS)
    both = pattern[pattern.series == "both"].set_index("threshold")
    assert both.reproduces[[1.5, 1.75, 2.0, 2.25]].all()
    assert not both.reproduces[[1.25, 2.5, 3.0]].any()
    assert both.placements.iloc[0] == len(PARALLEL) + len(ANGLES) - 1  # the control is left out
    assert both.matching[1.25] == sum(not _paper(s, r, a) for s, _, r, a in _placements() if (s, a) != ("rotation", 0))


@pytest.mark.parametrize("series, right, angle, mark", [
    ("parallel", LIMITS.parallel_right_m, 0.0, "success"), ("parallel", LIMITS.parallel_right_m + 0.01, 0.0, "failure"),
    ("parallel", FIG5.right, 0.0, "success"), ("parallel", 0.4, 0.0, "failure"),
    ("rotation", 0.0, ROTATION_LIMIT_DEG, "success"), ("rotation", 0.0, ROTATION_LIMIT_DEG + 15, "failure"),
    ("rotation", FIG5.right, FIG6.angle_deg, "success")])
def test_the_papers_marks(series, right, angle, mark):
    assert LIMITS.mark(series, right, angle) == mark


def test_one_reading_of_the_papers_distance_is_used_and_the_right_offset_contradiction_is_stated():
    """Decision 19's reading (the gap between the bodies) puts the limit at 0.353 m right with the default bodies;
    the claims' words say that the right-offset reading would put Fig. 5 beyond it."""
    assert LIMITS.reading == "gap between the bodies" and LIMITS.consistent
    assert LIMITS.parallel_right_m == pytest.approx(0.3536, abs=1e-3) and LIMITS.literal_right_m == 0.2
    text = limits_text(LIMITS)
    assert "0.353 m right" in text and "would contradict itself" in text and "Fig. 5" in text


def _validity(judge, criteria=("geometric", "imitation", "functional")):
    """A validity table in which ``judge(criterion, series, right, angle)`` gives whether a placement is judgeable."""
    rows = []
    for criterion in criteria:
        for series, back, right, angle in _placements():
            ok = judge(criterion, series, right, angle)
            rows.append({"criterion": criterion, "reading": "default", "series": series, "back_m": back,
                         "right_m": right, "angle_deg": angle, "judgeable": ok,
                         "reason": "" if ok else "the oracle affine fails it"})
    return pd.DataFrame(rows)


def test_a_criterion_judges_only_the_placements_its_oracle_passes():
    """Decision 24 in the claims: placements a criterion cannot judge are left out of the claim and named; a claim
    with none left is not judgeable by that criterion, and no boundary is looked for across it."""
    sweep, imitation = _sweep(lambda *p: 1.0 if _paper(*p) else 0.0), _imitation(_paper)
    oracle_fails_beyond = _validity(lambda c, s, r, a: _paper(s, r, a) or c != "geometric")
    rows = claims(None, sweep, imitation, validity=oracle_fails_beyond)
    geometric, imitated = _verdicts(rows, "geometric"), _verdicts(rows, "imitation")
    assert geometric["parallel-beyond", "default"] == geometric["rotation-beyond", "default"] == NOT_JUDGEABLE
    assert geometric["parallel", "default"] == "reproduced"  # its pair not judgeable: no boundary looked for
    assert set(imitated.values()) == {"reproduced"}
    detail = next(r for r in rows if r["key"] == "rotation-beyond")["answers"]["geometric"].detail
    assert "135 deg: the oracle affine fails it" in detail
    partly = _validity(lambda c, s, r, a: not (s == "parallel" and r == 0.2))
    answer = next(r for r in claims(None, sweep, imitation, validity=partly)
                  if r["key"] == "parallel")["answers"]["geometric"]
    assert (answer.verdict, answer.passed, answer.placements) == ("reproduced", 2, 2)
    assert "not judgeable by this criterion at 0.2 m" in answer.detail
    nothing = claims(None, sweep, imitation, validity=_validity(lambda *p: False))
    for question in ("geometric", "imitation"):
        assert set(_verdicts(nothing, question).values()) == {NOT_JUDGEABLE}


def _values_summary(peak=1.0, outside=0.0, steep=3.0, gentle=1.0):
    from replication.studies.values import ValuesSummary

    table = pd.DataFrame({"object": ["red"], "reachable_cells": [2], "max_V": [peak], "gentlest_slope_per_cell": [gentle],
                          "steepest_slope_per_cell": [steep], "max_abs_diff_from_DP": [1e-7]})
    values = pd.DataFrame({"object": ["red"] * 3, "i": [0, 0, 1], "j": [0, 1, 0], "V": [1.0, 0.5, outside],
                           "reachable": [True, True, False]})
    return ValuesSummary(table, values, 1e-7)


@pytest.mark.parametrize("summary, verdict", [
    (_values_summary(), "reproduced"), (_values_summary(outside=0.1), "not reproduced"),
    (_values_summary(peak=0.9), "not reproduced"), (_values_summary(steep=1.2), "not reproduced")])
def test_the_fig_4_rule_peaks_at_one_is_zero_outside_the_reach_and_has_two_slopes(summary, verdict):
    row = claims(summary, None, None)[0]
    assert row["answers"]["geometric"].verdict == verdict
    if verdict == "reproduced":
        assert "0 at every one of the 1 cells outside the 2 reachable ones" in row["answers"]["geometric"].detail
