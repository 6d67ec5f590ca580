"""The paper's claims beside ours: verdicts computed from this build's results by rules fixed before any result.

Two questions, kept apart, for every claim of Figs. 5-8 and every reading:

1. *Does the paper's claim hold?*  Asked under two criteria of a placement's success:

   - geometric (decisions 15 and 21): at least :data:`SUCCESS_RATE` of the seeds succeed, a seed succeeding when
     its triangle's RMS error is under ``evaluation.success_rms_cells``, every corner lies in its goal region and
     the area ratio lies in ``evaluation.area_ratio_range`` (a circle of Fig. 8);
   - by imitation (decision 22): the lower end of the exact 95% interval of the learned T's imitation success is
     at least ``evaluation.imitation_bound``.

   A claim of success is *reproduced* when every placement it covers succeeds; a claim of failure (the crosses of
   Fig. 8) when every placement it covers fails.  Otherwise it is *not reproduced*, and a claim that no placement
   of the build covers is *not covered*.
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
mark is the paper's (:func:`paper_mark`).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from replication.report.summaries import (
    PLACEMENT_KEYS,
    THRESHOLD_MEASURES,
    ValuesSummary,
    figure_label,
    threshold_curve,
)
from replication.sim.geometry import FIG5, FIG6, Placement

SUCCESS_RATE = 0.5
SLOPE_RATIO = 1.5
#: Decision 26: an answer that another answer replaces in more than this share of the resamples of its seeds is
#: undecided.
UNDECIDED_SHARE = 0.05
#: Footnote 3 and Sec. III-B: success up to this right offset in the parallel series, failure beyond.
PARALLEL_LIMIT_M = 0.2
#: Sec. III-B, Figs. 7b and 8b: success up to this angle around the table, failure beyond.
ROTATION_LIMIT_DEG = 105.0
_EPS = 1e-9


def paper_mark(series: str, right_m: float, angle_deg: float) -> str:
    """The paper's mark at a placement of the series of Fig. 8: ``success`` (a circle) or ``failure`` (a cross)."""
    limit = right_m <= PARALLEL_LIMIT_M + _EPS if series == "parallel" else angle_deg <= ROTATION_LIMIT_DEG + _EPS
    return "success" if limit else "failure"


def _at(placement: Placement) -> Callable[[pd.DataFrame], pd.Series]:
    return lambda t: (np.isclose(t.angle_deg, placement.angle_deg) & np.isclose(t.back_m, placement.back)
                      & np.isclose(t.right_m, placement.right))


@dataclass(frozen=True)
class Claim:
    """One claim of Figs. 5-8: what the paper says, whether it claims success or failure, and which placements of a
    table (rows with ``series``, ``back_m``, ``right_m``, ``angle_deg``) it covers."""

    key: str
    title: str
    paper: str
    expects: str  # "success" or "failure"
    covers: Callable[[pd.DataFrame], pd.Series]
    evidence: str
    claimed: str  # what is claimed, in words
    pair: str = ""  # a claim of failure: the claim of success on the other side of its limit


CLAIMS = (
    Claim("figures", "Figs. 5-6: the estimated view correct enough",
          "\"the parameters of the view estimation matrix become correct enough to estimate the trajectory in the "
          "view of self during the imitation\" at both placements (Sec. III-B)", "success",
          lambda t: _at(FIG5)(t) | _at(FIG6)(t), "Figs. 5, 6, 8; sweep_summary.csv; imitation_summary.csv",
          "success at the placements of Figs. 5 and 6"),
    Claim("parallel", f"Parallel translation: success up to {PARALLEL_LIMIT_M:g} m",
          f"estimated trajectories close to the demonstrator's view up to {PARALLEL_LIMIT_M:g} m (Figs. 7a, 8a)",
          "success", lambda t: (t.series == "parallel") & (t.right_m <= PARALLEL_LIMIT_M + _EPS),
          "Figs. 7a, 8a; sweep_summary.csv; imitation_summary.csv (offsets from the first at which the bodies clear)",
          f"success at parallel offsets up to {PARALLEL_LIMIT_M:g} m"),
    Claim("parallel-beyond", f"Parallel translation: failure beyond {PARALLEL_LIMIT_M:g} m",
          f"\"the furthest distance that the observer can watch the trajectory of the demonstrator is "
          f"{PARALLEL_LIMIT_M:g}m\" (footnote 3; crosses in Fig. 8a)", "failure",
          lambda t: (t.series == "parallel") & (t.right_m > PARALLEL_LIMIT_M + _EPS),
          "Figs. 7a, 8a; sweep_summary.csv; imitation_summary.csv",
          f"failure at parallel offsets beyond {PARALLEL_LIMIT_M:g} m", pair="parallel"),
    Claim("rotation", f"Rotation around the table: success up to {ROTATION_LIMIT_DEG:g} degrees",
          f"\"the observer can estimate the trajectories from the demonstrator until {ROTATION_LIMIT_DEG:g} degrees\" "
          "(Figs. 7b, 8b)", "success",
          lambda t: (t.series == "rotation") & (t.angle_deg > _EPS) & (t.angle_deg <= ROTATION_LIMIT_DEG + _EPS),
          "Figs. 7b, 8b; sweep_summary.csv; imitation_summary.csv (0 degrees, the self placement, is the control)",
          f"success around the table up to {ROTATION_LIMIT_DEG:g} degrees"),
    Claim("rotation-beyond", f"Rotation around the table: failure beyond {ROTATION_LIMIT_DEG:g} degrees",
          f"crosses beyond {ROTATION_LIMIT_DEG:g} degrees (Fig. 8b)", "failure",
          lambda t: (t.series == "rotation") & (t.angle_deg > ROTATION_LIMIT_DEG + _EPS),
          "Figs. 7b, 8b; sweep_summary.csv; imitation_summary.csv",
          f"failure around the table beyond {ROTATION_LIMIT_DEG:g} degrees", pair="rotation"),
)
def covered(placed: list[tuple[str, Placement]], expects: tuple[str, ...] = ("success", "failure")) -> list[bool]:
    """For each (series, placement), whether a claim that expects one of ``expects`` covers it."""
    table = pd.DataFrame([{"series": series, "back_m": p.back, "right_m": p.right, "angle_deg": p.angle_deg}
                          for series, p in placed])
    out = np.zeros(len(table), bool)
    for claim in CLAIMS:
        if claim.expects in expects and len(table):
            out |= np.asarray(claim.covers(table), bool)
    return out.tolist()


#: The criteria of a placement's success, in the order the report shows them.
CRITERIA = ("geometric", "imitation")
VERDICTS = ("reproduced", "not reproduced", "not covered")


def _label(row) -> str:
    """A placement as the claims name it: its offset or angle, and the figure it is, if any."""
    figure = figure_label(Placement(row["angle_deg"], row["back_m"], row["right_m"]))
    where = f"{row['angle_deg']:g} deg" if row["angle_deg"] else f"{row['right_m']:g} m"
    return f"{where} (Fig. {figure[-1]})" if figure else where


def _paired(table: pd.DataFrame, method: str, key: str = "method") -> pd.DataFrame:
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


def _answer(claim: Claim, rows: pd.DataFrame, succeeded: Callable[[pd.DataFrame], pd.Series], describe) -> Answer:
    rows = rows[claim.covers(rows)] if len(rows) else rows
    if rows.empty:
        return NOT_COVERED
    went = succeeded(rows).astype(bool)
    went = went if claim.expects == "success" else ~went
    return Answer("reproduced" if bool(went.all()) else "not reproduced", int(went.sum()), len(rows),
                  "; ".join(describe(r) for _, r in rows.iterrows()))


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


def _geometric(claim: Claim, sweep: pd.DataFrame, evidence: Evidence | None, reading: str) -> Answer:
    answer = _answer(claim, _paired(sweep, "td"), lambda rows: rows.success_rate >= SUCCESS_RATE,
                     lambda r: f"{_label(r)}: {r.successes:.0f} of {r.seeds:.0f} seeds ({r.success_lo:.0%}-"
                               f"{r.success_hi:.0%}), " + _median_text(r.median_rms_cells))
    if evidence is None or answer is NOT_COVERED:
        return answer
    rows = _paired(sweep, "td")
    placed = rows[claim.covers(rows)]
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
    from replication.report.summaries import binomial_interval

    @functools.cache
    def least(n: int) -> int | None:
        passing = [k for k in range(n + 1) if binomial_interval(k, n)[0] >= bound]
        return passing[0] if passing else None

    return least


def _imitation(claim: Claim, imitation: pd.DataFrame, evidence: Evidence | None, reading: str,
               bound: float | None) -> Answer:
    answer = _answer(claim, _paired(imitation, "learned", key="map"), lambda rows: rows.criterion_met,
                     lambda r: f"{_label(r)}: {r.success_rate:.0%} of {r.episodes:.0f} episodes "
                               f"({r.success_lo:.0%}-{r.success_hi:.0%})")
    if evidence is None or answer is NOT_COVERED or bound is None:
        return answer
    rows = _paired(imitation, "learned", key="map")
    placed = rows[claim.covers(rows)]
    episodes = evidence.episodes[(evidence.episodes.reading == reading) & (evidence.episodes["map"] == "learned")]
    per_seed = episodes.groupby([*PLACEMENT_KEYS, "seed"], sort=False).success.agg(["sum", "size"]).reset_index()
    seeds = np.sort(per_seed.seed.unique())
    k, n = (np.nan_to_num(_seeds(per_seed, placed, column, seeds)).astype(int) for column in ("sum", "size"))
    least = _imitation_rule(bound)
    need = np.array([least(int(total)) if least(int(total)) is not None else int(total) + 1 for total in n.sum(1)])
    ok = k.sum(axis=1) >= need
    flips = np.where(ok, k.sum(axis=1) - need + 1, need - k.sum(axis=1))
    draws = _draws(evidence, len(seeds), "claims", claim.key, reading, "imitation")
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


def _beats(claim: Claim, sweep: pd.DataFrame, imitation: pd.DataFrame, evidence: Evidence | None = None,
           reading: str = "") -> Answer:
    """Learning beats no learning: error below the identity's and imitation above it, at every placement."""
    geo, imi = _paired(sweep, "td"), _paired(imitation, "learned", key="map")
    geo, imi = (t[claim.covers(t)] if len(t) else t for t in (geo, imi))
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


def claims(values: ValuesSummary | None, sweep: pd.DataFrame | None, imitation: pd.DataFrame | None,
           evidence: Evidence | None = None, bound: float | None = None) -> list[dict]:
    """The claims this build's results cover: Fig. 4 from the values, Figs. 5-8 from the sweep and the imitation
    summaries, one row per claim and reading, each with its answers to the two questions; with ``evidence`` (the
    per-seed results) and the imitation ``bound``, each answer's noise (decision 26)."""
    out = [_values_claim(values)] if values is not None else []
    if sweep is None:
        return out
    if imitation is None or imitation.empty:
        imitation = pd.DataFrame(columns=[*PLACEMENT_KEYS, "map", "success_rate", "criterion_met"])
    for claim in CLAIMS:
        for reading in sweep.reading.unique():
            s, i = sweep[sweep.reading == reading], imitation[imitation.reading == reading]
            out.append({"key": claim.key, "claim": claim.title, "paper": claim.paper, "reading": reading,
                        "expects": claim.expects, "pair": claim.pair,
                        "answers": {"geometric": _geometric(claim, s, evidence, reading),
                                    "imitation": _imitation(claim, i, evidence, reading, bound),
                                    "beats": _beats(claim, s, i, evidence, reading)},
                        "evidence": claim.evidence})
    return out


def criteria_text(config) -> str:
    """The two criteria of a placement's success, in one sentence (HTML)."""
    e = config.evaluation
    low, high = e.area_ratio_range
    return (f"A placement succeeds <em>geometrically</em> when at least {SUCCESS_RATE:.0%} of its seeds end with the "
            f"triangle's RMS error under {e.success_rms_cells:g} cell, every corner in its goal region (the object's "
            f"touching cells grown by <code>evaluation.goal_dilation</code> = {e.goal_dilation} cell"
            f"{'s' if e.goal_dilation != 1 else ''}) and the area ratio within [{low:g}, {high:g}] (decisions 15, 21); it succeeds <em>by imitation</em> when the lower "
            f"end of the exact 95% interval of the learned T's imitation success is at least {e.imitation_bound:g} "
            "(decision 22). Both were fixed before the sweeps they judge ran.")


def rules_text(config) -> str:
    """The verdict rules, as the report states them (HTML)."""
    return ("Each claim is asked two questions. <em>Does the paper's claim hold?</em> A claim of success is "
            "<em>reproduced</em> when every placement it covers succeeds, a claim of failure when every placement it "
            "covers fails, and otherwise <em>not reproduced</em>. <em>Does learning beat no learning?</em> "
            "<em>yes</em> when, at every placement the claim covers, the learned T's median error is below the "
            "identity's and its imitation success above the identity's; <em>no</em> when at none; otherwise "
            "<em>partly</em>. Fig. 4 is reproduced when every value map peaks at 1, is 0 outside the reachable area "
            f"and has slopes differing at least {SLOPE_RATIO:g} times. Success rates carry exact (Clopper-Pearson) "
            "95% intervals, medians bootstrap ones (decision 16).")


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
        for criterion, how in (("geometric", "geometrically"), ("imitation", "by imitation")):
            answers = [(row["reading"], row["answers"][criterion]) for row in here]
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
            if verdicts == {"reproduced"}:
                verdict = f"<strong>reproduced</strong> under {every}"
            elif "reproduced" not in verdicts:
                verdict = f"<strong>not reproduced</strong> under {anyone}"
            else:
                reproduced = [reading for reading, a in answers if a.verdict == "reproduced"]
                verdict = (f"<strong>reproduced</strong> under the {' and '.join(reproduced)} "
                           f"reading{'s' if len(reproduced) > 1 else ''} only")
            parts.append(f"{how} {verdict} ({counts})")
        out.append({"key": claim.key, "verdicts": [row["answers"][c].verdict for row in here for c in CRITERIA],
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
        imi = _paired(summary[summary.reading == reading], "learned", key="map")
        met = bad.merge(imi, on=PLACEMENT_KEYS, suffixes=("", "_imitation"))
        if len(bad):
            parts.append(f"under the {reading} reading, the median learned triangle's area ratio is outside "
                         f"[{low:g}, {high:g}] (collapsed or flipped) at {len(bad)} placements, and imitation still "
                         f"succeeds (decision 22) at {int(met.criterion_met.sum())} of them")
    if not parts:
        return ""
    return (" The test is blind to shape: " + "; ".join(parts) + ". Imitation needs the mapped start and the named "
            "object right, not the trajectory's shape, so the two criteria answer different questions.")


@dataclass(frozen=True)
class ThresholdTables:
    """The threshold curve (``threshold_curve.csv``) and, at each threshold, how many placements get the paper's
    mark (``threshold_pattern.csv``)."""

    curve: pd.DataFrame
    pattern: pd.DataFrame


def threshold_tables(config, sweep_table: pd.DataFrame) -> ThresholdTables:
    curve = threshold_curve(config, sweep_table)
    return ThresholdTables(curve, threshold_pattern(curve))


def threshold_pattern(curve: pd.DataFrame) -> pd.DataFrame:
    """Per reading, measure, series (and both series together) and threshold: the placements of the paper's series
    (the control left out), how many get the paper's mark, and whether all do."""
    judged = curve[~((curve.series == "rotation") & (curve.angle_deg.abs() < _EPS))].copy()
    if judged.empty:
        return pd.DataFrame(columns=["reading", "measure", "series", "threshold", "placements", "matching",
                                     "reproduces"])
    judged["mark"] = np.where(judged.success_rate >= SUCCESS_RATE, "success", "failure")
    judged["paper"] = [paper_mark(s, r, a) for s, r, a in zip(judged.series, judged.right_m, judged.angle_deg,
                                                              strict=True)]
    judged["match"] = judged.mark == judged.paper
    rows = []
    for series, part in [*judged.groupby("series", sort=False), ("both", judged)]:
        for (reading, measure, threshold), group in part.groupby(["reading", "measure", "threshold"], sort=False):
            rows.append({"reading": reading, "measure": measure, "series": series, "threshold": threshold,
                         "placements": len(group), "matching": int(group.match.sum()),
                         "reproduces": bool(group.match.all())})
    return pd.DataFrame(rows)


MEASURE_TEXT = {"rms_cells": ("RMS threshold", "cells"), "relative_corner_rms": ("relative threshold", "")}


def pattern_sentences(config, pattern: pd.DataFrame) -> list[str]:
    """Whether any threshold reproduces the paper's circles and crosses, per reading and measure (HTML)."""
    out = ["<p class='note'>The paper states no threshold. At each threshold of the <a href='#fig8_thresholds'>"
           f"threshold curve</a>, a placement is a circle when at least {SUCCESS_RATE:.0%} of its seeds succeed (every "
           "corner in its goal and the shape guard held), and the threshold reproduces the paper's pattern when every "
           f"placement's mark is the paper's: success up to {PARALLEL_LIMIT_M:g} m and {ROTATION_LIMIT_DEG:g} degrees, "
           "failure beyond (the control left out).</p>"]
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
        if b - a > step * 1.5 + _EPS:
            runs.append((start, a))
            start = b
    runs.append((start, values[-1]))
    suffix = f" {unit}" if unit else ""
    return ", ".join(f"{a:g}{suffix}" if a == b else f"{a:g}-{b:g}{suffix}" for a, b in runs)


def discussion(sweep: pd.DataFrame | None, view: pd.DataFrame | None, minima: pd.DataFrame | None = None,
               terms: pd.DataFrame | None = None) -> list[str]:
    """What the results say about why the claims hold or fail, every number from this build's tables (HTML).

    ``minima`` and ``terms`` are :func:`replication.report.summaries.minimiser_summary` and ``terms_summary`` of the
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


def plain_summary(rows: list[dict], reading: str = "default") -> dict | None:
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

    return {"reading": reading, "geometric": total(success, "geometric"), "imitation": total(success, "imitation"),
            "beats": (sum(r["answers"]["beats"].verdict == "yes" for r in success), len(success)),
            "failing": total(failure, "imitation"), "limits": (PARALLEL_LIMIT_M, ROTATION_LIMIT_DEG)}


#: The questions asked of each claim, as ``claims.csv`` names them.
QUESTIONS = ("geometric", "imitation", "beats")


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
