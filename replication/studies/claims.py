"""The paper's claims beside ours: verdicts computed from this build's results by rules fixed before any result.

Two questions, kept apart, for every claim of Figs. 5-8 and every reading:

1. *Does the paper's claim hold?*  Asked under three criteria of a placement's success:

   geometric (decisions 15 and 21), by imitation (decision 22), as :func:`criteria_text` states them, the one
   statement of the criteria that every caption and section uses, and by the functional criterion (decision 25,
   :mod:`replication.studies.validity`).  Which placements a claim covers follows the paper's limits under
   decision 19's one reading of footnote 3 (:func:`paper_limits`).

   A claim of success is *reproduced* when every placement it covers succeeds; a claim of failure (the crosses of
   Fig. 8) when every placement it covers fails.  Otherwise it is *not reproduced*, and a claim that no placement
   of the build covers is *not covered*.  A criterion judges only the placements that pass its validity check
   (decision 24, :func:`judged_rows`); a claim none of whose placements it can judge is *not judgeable by this
   criterion*.
2. *Does learning beat no learning?*  At every placement the claim covers, the learned T's median error is below
   the identity's, and its imitation success rate above the identity's.

Each answer carries its noise (decision 26): its *margin*, how many seeds (geometric) or episodes (imitation) would
have to come out the other way to change it, and the share of resamples of the seeds (the same seeds at every
placement the claim covers) under which it comes out differently.  An answer that changes in more than
:data:`UNDECIDED_SHARE` of them is *undecided*: within its own noise, so another block of seeds could give the
other answer.

Fig. 4 is *reproduced* when every value map peaks at 1, is 0 outside the reachable area, and has slopes that
differ by at least :data:`SLOPE_RATIO`.

The threshold pattern: at each threshold of the threshold curve, a placement is a circle when at least
:data:`SUCCESS_RATE` of its seeds succeed; the threshold *reproduces* the paper's pattern when every placement's
mark is the paper's (:meth:`~replication.experiments.visibility.PaperLimits.mark`).
"""

from __future__ import annotations

import dataclasses
import functools
import re
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from replication.experiments.visibility import LIMIT_M, PaperLimits, paper_limits
from replication.sim.geometry import FIG5, FIG6, Placement
from replication.studies.stats import PLACEMENT_KEYS, figure_label
from replication.studies.values import ValuesSummary

SUCCESS_RATE = 0.5


SLOPE_RATIO = 1.5


#: Decision 26: an answer that another answer replaces in more than this share of the resamples of its seeds is
#: undecided.
UNDECIDED_SHARE = 0.05


#: The report section that shows the claims' table, and the module that computes it.
SECTION = "sweeps"
SCRIPT = "replication/studies/claims.py"

#: Footnote 3: "the furthest distance that the observer can watch the trajectory of the demonstrator" [m], the
#: paper's words; where it falls in the parallel series is decision 19's reading (:func:`paper_limits`).
PAPER_DISTANCE_M = LIMIT_M


#: Sec. III-B, Figs. 7b and 8b: success up to this angle around the table, failure beyond; the paper's last success
#: is Fig. 6's placement.
ROTATION_LIMIT_DEG = FIG6.angle_deg


EPS = 1e-9


def _at(placement: Placement) -> Callable[[pd.DataFrame], pd.Series]:
    return lambda t: (np.isclose(t.angle_deg, placement.angle_deg) & np.isclose(t.back_m, placement.back)
                      & np.isclose(t.right_m, placement.right))


@dataclass(frozen=True)
class Claim:
    """One claim of Figs. 5-8: what the paper says, whether it claims success or failure, and which placements of a
    table (rows with ``series``, ``back_m``, ``right_m``, ``angle_deg``) it covers under the paper's limits
    (:class:`~replication.experiments.visibility.PaperLimits`)."""

    key: str
    title: str
    paper: str
    expects: str  # "success" or "failure"
    where: Callable[[pd.DataFrame, PaperLimits], pd.Series]
    evidence: str
    claimed: str  # what is claimed, in words
    pair: str = ""  # a claim of failure: the claim of success on the other side of its limit

    def covers(self, table: pd.DataFrame, limits: PaperLimits) -> pd.Series:
        """Which rows of ``table`` the claim covers."""
        return self.where(table, limits)


def _parallel(t: pd.DataFrame, limits: PaperLimits, within: bool) -> pd.Series:
    near = t.right_m <= limits.parallel_right_m + EPS
    return (t.series == "parallel") & (near if within else ~near)


CLAIMS = (
    Claim("figures", "Figs. 5-6: the estimated view correct enough",
          "\"the parameters of the view estimation matrix become correct enough to estimate the trajectory in the "
          "view of self during the imitation\" at both placements (Sec. III-B)", "success",
          lambda t, limits: _at(FIG5)(t) | _at(FIG6)(t), "Figs. 5, 6, 8; sweep_summary.csv; imitation_summary.csv",
          "success at the placements of Figs. 5 and 6"),
    Claim("parallel", f"Parallel translation: success up to {PAPER_DISTANCE_M:g} m away",
          f"estimated trajectories close to the demonstrator's view within the {PAPER_DISTANCE_M:g} m of footnote 3 "
          "(Figs. 7a, 8a)", "success", lambda t, limits: _parallel(t, limits, True),
          "Figs. 7a, 8a; sweep_summary.csv; imitation_summary.csv (offsets from the first at which the bodies clear)",
          f"success at parallel placements up to {PAPER_DISTANCE_M:g} m away"),
    Claim("parallel-beyond", f"Parallel translation: failure beyond {PAPER_DISTANCE_M:g} m away",
          f"\"the furthest distance that the observer can watch the trajectory of the demonstrator is "
          f"{PAPER_DISTANCE_M:g}m\" (footnote 3; crosses in Fig. 8a)", "failure",
          lambda t, limits: _parallel(t, limits, False), "Figs. 7a, 8a; sweep_summary.csv; imitation_summary.csv",
          f"failure at parallel placements beyond {PAPER_DISTANCE_M:g} m away", pair="parallel"),
    Claim("rotation", f"Rotation around the table: success up to {ROTATION_LIMIT_DEG:g} degrees",
          f"\"the observer can estimate the trajectories from the demonstrator until {ROTATION_LIMIT_DEG:g} degrees\" "
          "(Figs. 7b, 8b)", "success",
          lambda t, limits: (t.series == "rotation") & (t.angle_deg > EPS) & (t.angle_deg <= limits.rotation_deg + EPS),
          "Figs. 7b, 8b; sweep_summary.csv; imitation_summary.csv (0 degrees, the self placement, is the control)",
          f"success around the table up to {ROTATION_LIMIT_DEG:g} degrees"),
    Claim("rotation-beyond", f"Rotation around the table: failure beyond {ROTATION_LIMIT_DEG:g} degrees",
          f"crosses beyond {ROTATION_LIMIT_DEG:g} degrees (Fig. 8b)", "failure",
          lambda t, limits: (t.series == "rotation") & (t.angle_deg > limits.rotation_deg + EPS),
          "Figs. 7b, 8b; sweep_summary.csv; imitation_summary.csv",
          f"failure around the table beyond {ROTATION_LIMIT_DEG:g} degrees", pair="rotation"),
)


def limits_text(limits: PaperLimits) -> str:
    """Where the paper's limits fall in the sweep, in words: the one sentence the claims table, Fig. 8 and the prose
    use (decision 19)."""
    text = (f"\"{PAPER_DISTANCE_M:g} m away\" (footnote 3) is read as the {limits.reading}, so the parallel series "
            f"succeeds up to {limits.parallel_right_m:.3f} m right and fails beyond; the rotation series up to "
            f"{limits.rotation_deg:g} degrees (Fig. 6)")
    if limits.consistent and limits.reading != "right offset":
        text += (f". Read as the right offset, the paper would contradict itself: Fig. 5's placement, "
                 f"{FIG5.right:g} m right and shown succeeding, would lie beyond the limit of "
                 f"{limits.literal_right_m:g} m right")
    elif not limits.consistent:
        text += ". Under no reading is Fig. 5's placement within the limit: the paper's statements contradict each other"
    return text + " (decision 19)."


def covered(placed: list[tuple[str, Placement]], limits: PaperLimits,
            expects: tuple[str, ...] = ("success", "failure")) -> list[bool]:
    """For each (series, placement), whether a claim that expects one of ``expects`` covers it."""
    table = pd.DataFrame([{"series": series, "back_m": p.back, "right_m": p.right, "angle_deg": p.angle_deg}
                          for series, p in placed])
    out = np.zeros(len(table), bool)
    for claim in CLAIMS:
        if claim.expects in expects and len(table):
            out |= np.asarray(claim.covers(table, limits), bool)
    return out.tolist()


#: The criteria of a placement's success, in the order the report shows them.
CRITERIA = ("geometric", "imitation")


#: Decision 27: a claim of failure whose series shows no success where the paper claims one, and a claim of success
#: whose series succeeds beyond its limit too, show no boundary, and are not reproduced by it.
FAILS_EVERYWHERE = "fails everywhere: no boundary shown"
SUCCEEDS_EVERYWHERE = "succeeds everywhere: no boundary shown"
#: Decision 24: a claim none of whose placements a criterion can judge (the oracle affine fails it there, or the
#: collapsed triangle or the identity passes it).
NOT_JUDGEABLE = "not judgeable by this criterion"
VERDICTS = ("reproduced", "not reproduced", FAILS_EVERYWHERE, SUCCEEDS_EVERYWHERE, NOT_JUDGEABLE, "not covered")
#: The criteria the claims are judged by: the two of :data:`CRITERIA` and decision 25's functional criterion.
JUDGED = (*CRITERIA, "functional")


def boundary_verdicts(answers: dict[str, tuple[str, int, int]]) -> dict[str, str]:
    """Decision 27, on one reading and criterion: each claim's verdict once its series must show the boundary.

    ``answers`` maps a claim's key to (verdict, placements that went the claim's way, placements covered), as
    :func:`_answer` gives them before this rule.  A claim of failure (one with a ``pair``) stays *reproduced* only
    where its paired claim of success is reproduced too; otherwise it *fails everywhere: no boundary shown*.  A
    claim of success stays *reproduced* unless the claim of failure that pairs it covers placements and every one of
    them succeeded as well: then it *succeeds everywhere: no boundary shown*.  A pair one side of which is not
    covered keeps its verdicts (no boundary can be looked for).  Claims without a pair are left as they are."""
    out = {key: verdict for key, (verdict, _, _) in answers.items()}
    for claim in CLAIMS:
        if not claim.pair or claim.key not in answers or claim.pair not in answers:
            continue
        failure, success = answers[claim.key], answers[claim.pair]
        if {"not covered", NOT_JUDGEABLE} & {failure[0], success[0]}:
            continue
        if failure[0] == "reproduced" and success[0] != "reproduced":
            out[claim.key] = FAILS_EVERYWHERE
        if success[0] == "reproduced" and failure[1] == 0:
            out[claim.pair] = SUCCEEDS_EVERYWHERE
    return out


def _with_boundaries(rows: list[dict]) -> list[dict]:
    """The claims' rows with decision 27 applied to the geometric and the imitation answers of each reading; an
    answer the rule changes takes, as its noise, the smaller margin of the pair and the sum of the two shares of
    seed resamples that give another answer (an upper bound of the share that changes either)."""
    by_reading: dict[str, dict[str, dict]] = {}
    for row in rows:
        if row["key"] != "values":
            by_reading.setdefault(row["reading"], {})[row["key"]] = row
    pairs = {claim.key: claim.pair for claim in CLAIMS if claim.pair}
    partner = {**pairs, **{success: failure for failure, success in pairs.items()}}
    for here in by_reading.values():
        for criterion in (c for c in JUDGED if all(c in row["answers"] for row in here.values())):
            answers = {key: row["answers"][criterion] for key, row in here.items()}
            judged = boundary_verdicts({key: (a.verdict, a.passed, a.placements) for key, a in answers.items()})
            for key, verdict in judged.items():
                a = answers[key]
                if verdict == a.verdict:
                    continue
                other = answers[partner[key]]
                margins = [m for m in (a.margin, other.margin) if m is not None]
                here[key]["answers"][criterion] = dataclasses.replace(
                    a, verdict=verdict, margin=min(margins) if margins else None,
                    other_share=min(1.0, a.other_share + other.other_share))
    return rows


def _label(row) -> str:
    """A placement as the claims name it: its offset or angle, and the figure it is, if any."""
    figure = figure_label(Placement(row["angle_deg"], row["back_m"], row["right_m"]))
    where = f"{row['angle_deg']:g} deg" if row["angle_deg"] else f"{row['right_m']:g} m"
    return f"{where} (Fig. {figure[-1]})" if figure else where


def paired(table: pd.DataFrame, method: str, key: str = "method") -> pd.DataFrame:
    """Each placement's row of ``method`` beside the identity's (its columns suffixed ``_identity``)."""
    keys = [k for k in PLACEMENT_KEYS if k in table]
    return table[table[key] == method].merge(table[table[key] == "identity"], on=keys, suffixes=("", "_identity"))


@dataclass(frozen=True)
class Answer:
    """One question about one claim under one reading: the verdict, per placement what decided it, and its noise
    (decision 26): the margin and the share of seed resamples that give another answer."""

    verdict: str
    passed: int  # placements that went the way the claim says
    placements: int
    detail: str
    margin: int | None = None  # seeds or episodes that would have to come out the other way to change the verdict
    unit: str = ""  # what the margin counts: "seeds", "episodes", or "seeds and episodes"
    other_share: float = 0.0  # share of the seed resamples under which the verdict is another

    @property
    def decided(self) -> bool:
        return not self.other_share > UNDECIDED_SHARE

    def noise_text(self) -> str:
        """The margin and the resamples, in words (empty where the answer has no noise to state)."""
        if self.margin is None:
            return ""
        plural = {"seeds and episodes": "seeds or episodes"}.get(self.unit, self.unit)
        unit = plural if self.margin != 1 else {"seeds": "seed", "episodes": "episode"}.get(self.unit, "seed or episode")
        return f"{self.margin} {unit} from the boundary; another answer in {self.other_share:.0%} of seed resamples"


NOT_COVERED = Answer("not covered", 0, 0, "no placement of this build covers the claim")


@dataclass(frozen=True)
class Evidence:
    """The per-seed results the noise of the answers is computed from (decision 26): ``runs``, the sweep's rows
    (``sweep.csv``: one per reading, placement, seed and method), ``episodes``, the imitation episodes
    (``imitation.csv.gz``), ``resamples`` of the seeds, drawn from ``rng``."""

    runs: pd.DataFrame
    episodes: pd.DataFrame
    resamples: int
    rng: Callable[..., np.random.Generator]
    functional: pd.DataFrame | None = None  # decision 25's episodes (``functional.csv.gz``), ``success`` its outcome


def judged_rows(claim: Claim, rows: pd.DataFrame, limits: PaperLimits,
                judge: pd.DataFrame | None = None) -> tuple[pd.DataFrame, list[str]]:
    """The rows of ``rows`` that ``claim`` covers and its criterion can judge (decision 24: ``judge``, the
    criterion's rows of ``criteria_validity.csv``; None: every covered row), and the reasons of those left out."""
    rows = rows[claim.covers(rows, limits)] if len(rows) else rows
    if judge is None or rows.empty:
        return rows, []
    keys = [k for k in PLACEMENT_KEYS if k in rows and k in judge]
    found = rows[keys].merge(judge[[*keys, "judgeable", "reason"]], on=keys, how="left")
    ok = found.judgeable.fillna(False).to_numpy(bool)
    reasons = [f"{_label(r)}: {r.reason if isinstance(r.reason, str) and r.reason else 'no validity check'}"
               for (_, r), keep in zip(found.iterrows(), ok, strict=True) if not keep]
    return rows[ok], reasons


def _answer(claim: Claim, rows: pd.DataFrame, limits: PaperLimits, succeeded: Callable[[pd.DataFrame], pd.Series],
            describe, judge: pd.DataFrame | None = None) -> Answer:
    covered_rows = rows[claim.covers(rows, limits)] if len(rows) else rows
    if covered_rows.empty:
        return NOT_COVERED
    rows, left_out = judged_rows(claim, rows, limits, judge)
    unjudged = f"not judgeable by this criterion at {'; '.join(left_out)}" if left_out else ""
    if rows.empty:
        return Answer(NOT_JUDGEABLE, 0, 0, unjudged)
    went = succeeded(rows).astype(bool)
    went = went if claim.expects == "success" else ~went
    return Answer("reproduced" if bool(went.all()) else "not reproduced", int(went.sum()), len(rows),
                  "; ".join([*(describe(r) for _, r in rows.iterrows()), *([unjudged] if unjudged else [])]))


def _verdict_of(expects: str, succeeded: np.ndarray) -> np.ndarray:
    """The claim's verdict from each placement's success (axis 0), as True for "reproduced"."""
    went = succeeded if expects == "success" else ~succeeded
    return went.all(axis=0)


def _margin(expects: str, flips: np.ndarray, succeeded: np.ndarray) -> int:
    """Outcomes to change for the claim's verdict to change, from each placement's ``flips`` (outcomes to change
    for its success to change): the weakest placement where every one went the claim's way, else all those that
    did not."""
    went = succeeded if expects == "success" else ~succeeded
    return int(flips.min()) if went.all() else int(flips[~went].sum())


def _noisy(answer: Answer, margin: int, unit: str, verdicts: np.ndarray, observed) -> Answer:
    """``answer`` with its margin and the share of resampled ``verdicts`` that are not the ``observed`` one."""
    share = float(np.mean(verdicts != observed)) if len(verdicts) else 0.0
    return dataclasses.replace(answer, margin=margin, unit=unit, other_share=share)


def _seeds(rows: pd.DataFrame, placements: pd.DataFrame, column: str, seeds: np.ndarray) -> np.ndarray:
    """``column`` of ``rows`` as a (placement, seed) array, in the order of ``placements`` and ``seeds``."""
    keys = [k for k in PLACEMENT_KEYS if k in placements]
    table = rows.pivot_table(index=keys, columns="seed", values=column, aggfunc="first", dropna=False)
    index = pd.MultiIndex.from_frame(placements[keys])
    return table.reindex(index=index, columns=seeds).to_numpy(float)


def _draws(evidence: Evidence, n: int, *names) -> np.ndarray:
    """Seed indices of every resample: (resamples, n), the same seeds for every placement of a claim."""
    return evidence.rng(*names).integers(0, n, size=(evidence.resamples, n))


def _geometric(claim: Claim, sweep: pd.DataFrame, evidence: Evidence | None, reading: str, limits: PaperLimits,
               judge: pd.DataFrame | None = None) -> Answer:
    answer = _answer(claim, paired(sweep, "td"), limits, lambda rows: rows.success_rate >= SUCCESS_RATE,
                     lambda r: f"{_label(r)}: {r.successes:.0f} of {r.seeds:.0f} seeds ({r.success_lo:.0%}-"
                               f"{r.success_hi:.0%}), " + _median_text(r.median_rms_cells), judge)
    if evidence is None or not answer.placements:
        return answer
    placed, _ = judged_rows(claim, paired(sweep, "td"), limits, judge)
    runs = evidence.runs[(evidence.runs.reading == reading) & (evidence.runs.method == "td")]
    seeds = np.sort(runs.seed.unique())
    success = _seeds(runs, placed, "success", seeds) > 0.5  # (placement, seed)
    n = success.shape[1]
    need = int(np.ceil(SUCCESS_RATE * n - 1e-9))  # successes for a circle
    k = success.sum(axis=1)
    ok = k >= need
    flips = np.where(ok, k - need + 1, need - k)
    drawn = success[:, _draws(evidence, n, "claims", claim.key, reading, "geometric")].sum(axis=2) >= need
    return _noisy(answer, _margin(claim.expects, flips, ok), "seeds", _verdict_of(claim.expects, drawn),
                  answer.verdict == "reproduced")


def _median_text(median: float) -> str:
    """A median error in words; an infinite one means that most seeds never saw the whole triangle."""
    return f"median {median:.2f} cells" if np.isfinite(median) else "no median (most seeds never see the triangle)"


def _imitation_rule(bound: float) -> Callable[[int], int | None]:
    """The least successes of n episodes whose exact 95% lower bound reaches ``bound`` (decision 22; None: no
    count of n does), by n."""
    from replication.studies.stats import binomial_interval

    @functools.cache
    def least(n: int) -> int | None:
        passing = [k for k in range(n + 1) if binomial_interval(k, n)[0] >= bound]
        return passing[0] if passing else None

    return least


def _imitation(claim: Claim, imitation: pd.DataFrame, evidence: Evidence | None, reading: str,
               bound: float | None, limits: PaperLimits, judge: pd.DataFrame | None = None,
               question: str = "imitation") -> Answer:
    """Decision 22 (``question`` "imitation", ``imitation`` the rows of ``imitation_summary.csv``) or decision 25
    ("functional", the rows of ``functional_summary.csv`` in the same columns)."""
    answer = _answer(claim, paired(imitation, "learned", key="map"), limits, lambda rows: rows.criterion_met,
                     lambda r: f"{_label(r)}: {r.success_rate:.0%} of {r.episodes:.0f} episodes "
                               f"({r.success_lo:.0%}-{r.success_hi:.0%})", judge)
    table = None if evidence is None else (evidence.episodes if question == "imitation" else evidence.functional)
    if table is None or not answer.placements or bound is None:
        return answer
    placed, _ = judged_rows(claim, paired(imitation, "learned", key="map"), limits, judge)
    episodes = table[(table.reading == reading) & (table["map"] == "learned")]
    per_seed = episodes.groupby([*PLACEMENT_KEYS, "seed"], sort=False).success.agg(["sum", "size"]).reset_index()
    seeds = np.sort(per_seed.seed.unique())
    k, n = (np.nan_to_num(_seeds(per_seed, placed, column, seeds)).astype(int) for column in ("sum", "size"))
    least = _imitation_rule(bound)
    need = np.array([least(int(total)) if least(int(total)) is not None else int(total) + 1 for total in n.sum(1)])
    ok = k.sum(axis=1) >= need
    flips = np.where(ok, k.sum(axis=1) - need + 1, need - k.sum(axis=1))
    draws = _draws(evidence, len(seeds), "claims", claim.key, reading, question)
    drawn_k, drawn_n = k[:, draws].sum(axis=2), n[:, draws].sum(axis=2)  # (placement, resample)
    need_drawn = np.vectorize(lambda total: least(int(total)) if least(int(total)) is not None
                              else int(total) + 1)(drawn_n)
    return _noisy(answer, _margin(claim.expects, flips, ok), "episodes",
                  _verdict_of(claim.expects, drawn_k >= need_drawn), answer.verdict == "reproduced")


def _beats_verdict(error_better: np.ndarray, use_better: np.ndarray) -> np.ndarray:
    """"yes", "no" or "partly" from each comparison's outcome (axis 0)."""
    both = np.concatenate([error_better, use_better], axis=0)
    return np.where(both.all(axis=0), "yes", np.where(~both.any(axis=0), "no", "partly"))


def _median_flips(errors: np.ndarray, threshold: float) -> int:
    """Seeds whose error would have to cross ``threshold`` for the median's side of it to change: those on its
    side moved across one at a time, the closest first."""
    below = bool(np.median(errors) < threshold)
    moved = errors.copy()
    side = np.flatnonzero(moved < threshold if below else moved >= threshold)
    order = side[np.argsort(-moved[side] if below else moved[side], kind="stable")]
    across = np.nextafter(threshold, np.inf) if below else np.nextafter(threshold, -np.inf)
    for count, i in enumerate(order, 1):
        moved[i] = across
        if bool(np.median(moved) < threshold) != below:
            return count
    return len(order)


def _beats(claim: Claim, sweep: pd.DataFrame, imitation: pd.DataFrame, limits: PaperLimits,
           evidence: Evidence | None = None, reading: str = "") -> Answer:
    """Learning beats no learning: error below the identity's and imitation above it, at every placement."""
    geo, imi = paired(sweep, "td"), paired(imitation, "learned", key="map")
    geo, imi = (t[claim.covers(t, limits)] if len(t) else t for t in (geo, imi))
    if geo.empty and imi.empty:
        return NOT_COVERED
    error = int((geo.median_rms_cells < geo.median_rms_cells_identity).sum())
    use = int((imi.success_rate > imi.success_rate_identity).sum())
    both = error == len(geo) and use == len(imi)
    answer = Answer("yes" if both else ("no" if error == 0 and use == 0 else "partly"), error + use,
                    len(geo) + len(imi), f"median error below the identity's at {error} of {len(geo)} placements; "
                    f"imitation success above the identity's at {use} of {len(imi)}")
    if evidence is None:
        return answer
    runs = evidence.runs[evidence.runs.reading == reading]
    seeds = np.sort(runs.seed.unique())
    td = np.nan_to_num(_seeds(runs[runs.method == "td"], geo, "rms_cells", seeds), nan=np.inf)
    ident = np.nan_to_num(_seeds(runs[runs.method == "identity"], geo, "rms_cells", seeds), nan=np.inf)
    episodes = evidence.episodes[evidence.episodes.reading == reading]
    counts = episodes.groupby([*PLACEMENT_KEYS, "map", "seed"], sort=False).success.agg(["sum", "size"]).reset_index()
    learned_k, learned_n, ident_k, ident_n = (
        np.nan_to_num(_seeds(counts[counts["map"] == name], imi, column, seeds)).astype(int)
        for name in ("learned", "identity") for column in ("sum", "size"))
    with np.errstate(over="ignore", invalid="ignore"):  # unseen triangles are infinitely far: medians of inf
        better_error = np.median(td, axis=1) < np.median(ident, axis=1)
        error_flips = np.array([_median_flips(t, float(np.median(i))) for t, i in zip(td, ident, strict=True)], int)
    better_use = learned_k.sum(1) * ident_n.sum(1) > ident_k.sum(1) * learned_n.sum(1)
    gap = learned_k.sum(1) - ident_k.sum(1)  # episodes of equal count: successes to move for a tie or a lead
    use_flips = np.where(better_use, gap, 1 - gap)
    outcomes = np.concatenate([better_error, better_use])
    flips = np.concatenate([error_flips, use_flips])
    if answer.verdict == "partly":
        margin = int(min(flips[~outcomes].sum(), flips[outcomes].sum()))
    else:
        margin = int(flips.min())
    units = [u for u, present in (("seeds", len(geo)), ("episodes", len(imi))) if present]
    draws = _draws(evidence, len(seeds), "claims", claim.key, reading, "beats")
    with np.errstate(over="ignore", invalid="ignore"):
        drawn_error = np.median(td[:, draws], axis=2) < np.median(ident[:, draws], axis=2)
    lk, ln, ik, i_n = (a[:, draws].sum(axis=2) for a in (learned_k, learned_n, ident_k, ident_n))
    drawn = _beats_verdict(drawn_error, lk * i_n > ik * ln)
    return _noisy(answer, margin, " and ".join(units), drawn, answer.verdict)


def _values_claim(values: ValuesSummary) -> dict:
    v = values.table
    ratio = v.steepest_slope_per_cell / v.gentlest_slope_per_cell
    cells = values.values
    outside = cells[~cells.reachable.astype(bool)]
    zero_outside = bool((outside.V == 0).all())
    ok = bool((v.max_V > 0.999).all() and zero_outside and (ratio >= SLOPE_RATIO).all())
    detail = (f"peaks {v.max_V.min():.2f}-{v.max_V.max():.2f}; "
              + (f"0 at every one of the {len(outside) // max(len(v), 1)} cells outside the "
                 f"{int(v.reachable_cells.iloc[0])} reachable ones" if zero_outside else
                 f"nonzero at {int((outside.V != 0).sum())} cells outside the reachable area")
              + f"; steepest/gentlest slope {ratio.min():.1f}-{ratio.max():.1f} (at least {SLOPE_RATIO:g} wanted); "
              f"largest difference from exact DP {v.max_abs_diff_from_DP.max():.1e}")
    return {"key": "values", "claim": "Fig. 4: shape of the value functions",
            "paper": "\"like a mountain with gentle and steep slopes\", limited by the reachable area (Sec. III-B)",
            "reading": "both", "answers": {"geometric": Answer("reproduced" if ok else "not reproduced",
                                                               int(ok), 1, detail)},
            "evidence": "Fig. 4, values_summary.csv, values.csv"}


def functional_rows(summary: pd.DataFrame) -> pd.DataFrame:
    """``functional_summary.csv``'s decision-25 columns under the names the imitation answers read."""
    names = {"functional_successes": "successes", "functional": "success_rate", "functional_lo": "success_lo",
             "functional_hi": "success_hi", "functional_met": "criterion_met"}
    return summary[[*PLACEMENT_KEYS, "map", "episodes", *names]].rename(columns=names)


def claims(values: ValuesSummary | None, sweep: pd.DataFrame | None, imitation: pd.DataFrame | None,
           evidence: Evidence | None = None, bound: float | None = None, limits: PaperLimits | None = None,
           validity: pd.DataFrame | None = None, functional: pd.DataFrame | None = None) -> list[dict]:
    """The claims this build's results cover: Fig. 4 from the values, Figs. 5-8 from the sweep and the imitation
    summaries, one row per claim and reading, each with its answers; with ``evidence`` (the per-seed results) and
    the imitation ``bound``, each answer's noise (decision 26).

    ``limits`` are the paper's (decision 19; the default configuration's where None).  With ``validity``
    (``criteria_validity.csv``) each criterion judges only the placements it can (decision 24); with ``functional``
    (``functional_summary.csv``) the claims are judged by decision 25 too."""
    if limits is None:
        from replication.config import Config

        limits = paper_limits(Config())
    out = [_values_claim(values)] if values is not None else []
    if sweep is None:
        return out
    if imitation is None or imitation.empty:
        imitation = pd.DataFrame(columns=[*PLACEMENT_KEYS, "map", "success_rate", "criterion_met"])
    functional = None if functional is None or functional.empty else functional_rows(functional)

    def judge(criterion: str, reading: str) -> pd.DataFrame | None:
        if validity is None:
            return None
        return validity[(validity.criterion == criterion) & (validity.reading == reading)]

    for claim in CLAIMS:
        for reading in sweep.reading.unique():
            s, i = sweep[sweep.reading == reading], imitation[imitation.reading == reading]
            answers = {"geometric": _geometric(claim, s, evidence, reading, limits, judge("geometric", reading)),
                       "imitation": _imitation(claim, i, evidence, reading, bound, limits,
                                               judge("imitation", reading))}
            if functional is not None:
                answers["functional"] = _imitation(claim, functional[functional.reading == reading], evidence,
                                                   reading, bound, limits, judge("functional", reading),
                                                   "functional")
            answers["beats"] = _beats(claim, s, i, limits, evidence, reading)
            out.append({"key": claim.key, "claim": claim.title, "paper": claim.paper, "reading": reading,
                        "expects": claim.expects, "pair": claim.pair, "answers": answers,
                        "evidence": claim.evidence})
    return _with_boundaries(out)


#: The questions asked of each claim, as ``claims.csv`` names them.
QUESTIONS = ("geometric", "imitation", "functional", "beats")


def claims_table(rows: list[dict]) -> pd.DataFrame:
    """``claims.csv``: every claim's answer under every reading and question, with its noise (decision 26); what
    the statistical level of verification compares."""
    out = []
    for row in rows:
        for question, answer in row["answers"].items():
            out.append({"key": row["key"], "reading": row["reading"], "question": question,
                        "verdict": answer.verdict, "passed": answer.passed, "placements": answer.placements,
                        "margin": answer.margin, "margin_unit": answer.unit, "other_share": answer.other_share,
                        "decided": answer.decided})
    table = pd.DataFrame(out, columns=["key", "reading", "question", "verdict", "passed", "placements", "margin",
                                       "margin_unit", "other_share", "decided"])
    return table.astype({"margin": "Int64"})


def criteria_text(config, html: bool = True) -> str:
    """The two criteria of a placement's success, in one sentence: HTML, or plain text (for a caption) where
    ``html`` is false.  The one statement of the criteria; every caption and section that names them uses it."""
    e = config.evaluation
    low, high = e.area_ratio_range
    text = (f"A placement succeeds <em>geometrically</em> when at least {SUCCESS_RATE:.0%} of its seeds end with the "
            f"triangle's RMS error under {e.success_rms_cells:g} cell, every corner in its goal region (the object's "
            f"touching cells grown by <code>evaluation.goal_dilation</code> = {e.goal_dilation} cell"
            f"{'s' if e.goal_dilation != 1 else ''}) and the area ratio within [{low:g}, {high:g}] (decisions 15, 21); it succeeds <em>by imitation</em> when the lower "
            f"end of the exact 95% interval of the learned T's imitation success is at least {e.imitation_bound:g} "
            "(decision 22). Both were fixed before the sweeps they judge ran. A third, <em>functional</em> criterion "
            "(decision 25) imitates from the reachable pose nearest the mapped start and needs the path within d "
            "cells of the true one, d calibrated on the oracle homography; each criterion judges only the placements "
            "where the oracle affine passes it and the collapsed triangle and the identity fail it (decision 24).")
    return text if html else re.sub(r"<[^>]+>", "", text)
