"""Statistical verification: does this build reproduce the archive's science where it cannot reproduce its bits?

With the arithmetic pins (:mod:`replication.cpu`) the bitwise level (:mod:`replication.archive.verify`) holds on
every x86-64 CPU.  Where it cannot (a build without the pins, other package versions, another seed block or a
perturbed input), the per-step descent of eq. (7) amplifies any last-bit difference, so a TD table may differ
everywhere while the science is the same.  This level judges what the science rests on: the summary tables'
statistics against their archived 95% intervals, and the claims' answers.

The rule (the first three points fixed in 0.5.0, the rest in 0.6.0 with decision 26, each before any build was
judged by it):

* **Judged tables** are the tables with intervals: every column ``X`` with columns ``X_lo`` and ``X_hi`` (or, for
  ``success_rate`` and ``median_rms_cells``, ``success_lo``/``_hi`` and ``median_lo``/``_hi``;
  :func:`interval_columns`).  Where a rate over episodes also has a seed-clustered interval (``X_cluster_lo``,
  ``X_cluster_hi``), that one is used: the episodes of one seed share its T (decision 26).  Rows are matched by
  their key columns (:data:`KEYS`): a row or key that differs makes the table "differs".
* **Each statistic** of each row is *inside* when this build's value lies within the archived interval (NaN with
  NaN, and an infinity with the same infinity, count as inside); else *overlapping* when this build's interval
  and the archived one overlap; else *outside*.  A *deterministic* statistic, whose archived interval has zero
  width (a baseline, the same for every seed), is instead *within rounding* when it equals the archived value
  within |found - archived| <= :data:`ATOL` + :data:`RTOL` |archived|, and otherwise *outside*.
* **A table's verdict** is its bitwise one where that matched ("bitwise equal", "equal within rounding"), else
  "statistically equal" when no statistic is outside, else "differs", naming each statistic outside.  A table
  without intervals (per-seed rows, a single deterministic computation) is "not judged" here; its bitwise verdict
  stands beside it.
* **The claims** (``claims.csv``, each side's answers with their noise): an answer that differs counts as
  *changed* only when both sides decided it (decision 26: outside its own noise); one that differs while either
  side left it undecided is *undecided*, listed by name, and changes nothing.
* The build is **statistically verified** when no judged table differs and no claim answer changed.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

#: Floating-point rounding: absolute (in the column's unit) and relative, for the bitwise level's floating-point
#: columns and this level's deterministic statistics.
ATOL = 1e-12
RTOL = 1e-9
#: Columns that name a row of a summary table (a placement, a method, a reading, a count fixed by the
#: configuration); rows are matched on the ones a table has.
KEYS = ("reading", "series", "back_m", "right_m", "angle_deg", "method", "map", "configuration", "rule", "fraction",
        "kind", "noise_cells", "drop_fraction", "variant", "object", "seeds", "episodes", "runs")
#: Statistics whose interval columns have a shorter prefix than their own name.
PREFIX = {"success_rate": "success", "median_rms_cells": "median"}
#: The table of the claims' answers (:func:`replication.studies.claims.claims_table`).
CLAIMS_TABLE = "claims.csv"
PLACES = ("inside", "within rounding", "overlapping", "outside")


def interval_columns(columns) -> dict[str, tuple[str, str]]:
    """Each statistic with a 95% interval in a table's columns: statistic -> (low column, high column); a
    seed-clustered interval where the table has one."""
    columns, out = list(columns), {}
    for column in columns:
        prefix = PREFIX.get(column, column)
        if f"{prefix}_lo" in columns and f"{prefix}_hi" in columns and column not in (f"{prefix}_lo", f"{prefix}_hi"):
            clustered = (f"{prefix}_cluster_lo", f"{prefix}_cluster_hi")
            out[column] = clustered if all(c in columns for c in clustered) else (f"{prefix}_lo", f"{prefix}_hi")
    return out


@dataclass(frozen=True)
class Outside:
    """One statistic of one row outside the archived interval, with neither interval overlapping the other."""

    row: str
    statistic: str
    found: float
    found_interval: tuple[float, float]
    archived: float
    archived_interval: tuple[float, float]

    def text(self) -> str:
        return (f"{self.statistic} at {self.row}: {self.found:.4g} [{self.found_interval[0]:.4g}, "
                f"{self.found_interval[1]:.4g}] against the archive's {self.archived:.4g} "
                f"[{self.archived_interval[0]:.4g}, {self.archived_interval[1]:.4g}]")


@dataclass(frozen=True)
class TableJudgement:
    table: str
    status: str  # "bitwise equal", "equal within rounding", "statistically equal", "differs", "not judged"
    inside: int = 0
    overlapping: int = 0
    outside: tuple[Outside, ...] = ()
    problem: str = ""  # rows or keys that differ
    rounding: int = 0  # deterministic statistics equal within rounding

    @property
    def statistics(self) -> int:
        return self.inside + self.rounding + self.overlapping + len(self.outside)

    def short(self) -> str:
        """The judgement's counts in a few words."""
        if self.problem:
            return self.problem
        if not self.statistics:
            return "no intervals"
        return (f"{self.inside + self.rounding} of {self.statistics} inside or within rounding, {self.overlapping} "
                f"overlapping, {len(self.outside)} outside")

    def line(self, cpu: str) -> str:
        if self.status == "not judged":
            return f"{self.table}: not judged (no intervals) on {cpu}"
        if not self.statistics and not self.problem:
            return f"{self.table}: {self.status} on {cpu} (no intervals)"
        counts = (f"{self.inside} of {self.statistics} statistics inside the archived 95% intervals, "
                  f"{self.rounding} deterministic ones equal within rounding, {self.overlapping} with overlapping "
                  f"intervals, {len(self.outside)} outside")
        head = f"{self.table}: {self.status if self.status != 'differs' else 'DIFFERS'} on {cpu} ({counts})"
        if self.problem:
            return f"{head}: {self.problem}"
        if self.outside:
            return f"{head}: " + "; ".join(o.text() for o in self.outside)
        return head


@dataclass(frozen=True)
class ClaimChange:
    claim: str
    reading: str
    criterion: str
    archived: str
    found: str
    decided: bool = True  # both sides decided the answer: a change; else an undecided answer that moved

    def text(self) -> str:
        what = "changed" if self.decided else "undecided"
        return f"{self.claim} ({self.reading}, {self.criterion}): {what}, {self.archived} in the archive, {self.found} here"


@dataclass(frozen=True)
class StatisticalVerification:
    status: str  # "verified", "differs", "claims not compared"
    cpu: str
    archive_cpu: str
    verdicts: tuple[TableJudgement, ...] = ()
    claims_compared: int = 0
    claim_changes: tuple[ClaimChange, ...] = ()  # every answer that differs: changed (decided) or undecided
    reason: str = ""
    claims_undecided: int = 0  # answers undecided in the archive or here

    @property
    def ok(self) -> bool:
        return self.status == "verified"

    @property
    def changed(self) -> tuple[ClaimChange, ...]:
        return tuple(c for c in self.claim_changes if c.decided)

    @property
    def moved_undecided(self) -> tuple[ClaimChange, ...]:
        return tuple(c for c in self.claim_changes if not c.decided)

    def counts(self) -> dict[str, int]:
        judged = [v for v in self.verdicts if v.status != "not judged" and not v.problem]
        attribute = {"inside": "inside", "within rounding": "rounding", "overlapping": "overlapping"}
        return {place: sum(len(v.outside) if place == "outside" else getattr(v, attribute[place]) for v in judged)
                for place in PLACES}

    @property
    def share_inside(self) -> float:
        counts = self.counts()
        total = sum(counts.values())
        return counts["inside"] / total if total else float("nan")

    def summary(self) -> str:
        return f"statistical level: {self.describe()}"

    def describe(self) -> str:
        """The verdict in one sentence, without the level's name."""
        if self.reason and not self.verdicts:
            return f"{self.status}: {self.reason}"
        by = self.table_counts()
        counts, total = self.counts(), sum(self.counts().values())
        if self.claims_compared:
            same = self.claims_compared - len(self.claim_changes)
            claims = (f"{same} of {self.claims_compared} claim answers the same, {len(self.changed)} changed, "
                      f"{len(self.moved_undecided)} undecided that moved ({self.claims_undecided} undecided in "
                      "the archive or here)")
        else:
            claims = "the claims not compared (" + self.reason + ")"
        return (f"{self.status} on {self.cpu} (archive made on {self.archive_cpu}): "
                f"{by['bitwise equal']} tables bitwise equal, {by['equal within rounding']} equal within rounding, "
                f"{by['statistically equal']} statistically equal, {by['differs']} differ, {by['not judged']} not "
                f"judged (no intervals); {counts['inside']} of {total} statistics inside the archived 95% "
                f"intervals, {counts['within rounding']} deterministic ones equal within rounding, "
                f"{counts['overlapping']} with overlapping intervals, {counts['outside']} outside; {claims}")

    def table_counts(self) -> dict[str, int]:
        return {s: sum(v.status == s for v in self.verdicts) for s in
                ("bitwise equal", "equal within rounding", "statistically equal", "differs", "not judged")}

    def lines(self) -> list[str]:
        return [v.line(self.cpu) for v in self.verdicts] + [f"claim {c.text()}" for c in self.claim_changes] + [
            self.summary()]


def _finite_equal(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return (np.isnan(x) & np.isnan(y)) | (np.isinf(x) & (x == y))


def _row_label(frame: pd.DataFrame, i: int, keys: list[str]) -> str:
    parts = [f"{k}={frame[k].iloc[i]:g}" if isinstance(frame[k].iloc[i], float) else f"{k}={frame[k].iloc[i]}"
             for k in keys if k not in ("seeds", "episodes", "runs")]
    return ", ".join(parts) or f"row {i}"


def close(found: np.ndarray, archived: np.ndarray) -> np.ndarray:
    """Equal within rounding (:data:`ATOL`, :data:`RTOL`), NaN with NaN and an infinity with the same one."""
    with np.errstate(invalid="ignore"):
        return np.isclose(found, archived, rtol=RTOL, atol=ATOL) | _finite_equal(found, archived)


def judge_table(name: str, archived: pd.DataFrame, found: pd.DataFrame, bitwise: str | None) -> TableJudgement:
    """One table under the rule of this module; ``bitwise`` is its verdict at the bitwise level where that matched
    ("bitwise equal" or "equal within rounding"), else None."""
    intervals = interval_columns(archived.columns)
    bitwise_equal = bitwise in ("bitwise equal", "equal within rounding")
    if not intervals:
        return TableJudgement(name, bitwise if bitwise_equal else "not judged")
    missing = [c for c in (*intervals, *(c for pair in intervals.values() for c in pair)) if c not in found]
    keys = [k for k in KEYS if k in archived.columns]
    problem = ""
    if missing:
        problem = f"this build has no column {', '.join(missing)}"
    elif len(archived) != len(found):
        problem = f"{len(found)} rows where the archive has {len(archived)}"
    else:
        for key in keys:
            a, b = archived[key], found[key]
            if pd.api.types.is_float_dtype(a) and pd.api.types.is_numeric_dtype(b):
                same = np.isclose(a.to_numpy(float), b.to_numpy(float), equal_nan=True)
            else:  # a missing label (an empty CSV field) equals a missing label, whatever its dtype
                same = ((a.astype(str) == b.astype(str)) | (a.isna() & b.isna())).to_numpy(bool)
            if not same.all():
                row = int(np.flatnonzero(~same)[0])
                problem = f"key {key} differs at row {row}: archive {a.iloc[row]!r}, this build {b.iloc[row]!r}"
                break
    if problem:
        return TableJudgement(name, bitwise if bitwise_equal else "differs", problem=problem)
    inside = overlapping = rounding = 0
    outside = []
    for statistic, (lo, hi) in intervals.items():
        a, a_lo, a_hi = (archived[c].to_numpy(float) for c in (statistic, lo, hi))
        b, b_lo, b_hi = (found[c].to_numpy(float) for c in (statistic, lo, hi))
        with np.errstate(invalid="ignore"):
            deterministic = (a_lo == a_hi) | (np.isnan(a_lo) & np.isnan(a_hi))  # one value for every seed
            equal = close(b, a)
            within = ~deterministic & (((a_lo <= b) & (b <= a_hi)) | _finite_equal(a, b))
            overlap = ~deterministic & ~within & (np.maximum(a_lo, b_lo) <= np.minimum(a_hi, b_hi))
        rounding += int((deterministic & equal).sum())
        inside += int(within.sum())
        overlapping += int(overlap.sum())
        for i in np.flatnonzero(~(deterministic & equal) & ~within & ~overlap):
            outside.append(Outside(_row_label(archived, int(i), keys), statistic, float(b[i]),
                                   (float(b_lo[i]), float(b_hi[i])), float(a[i]), (float(a_lo[i]), float(a_hi[i]))))
    status = bitwise if bitwise_equal else ("differs" if outside else "statistically equal")
    return TableJudgement(name, status, inside, overlapping, tuple(outside), rounding=rounding)


def claim_answers(tables: Path) -> pd.DataFrame | None:
    """Every claim's answer under every reading and question, with whether it is decided (``claims.csv``); None
    where the folder has no such table."""
    path = tables / CLAIMS_TABLE
    return pd.read_csv(path, keep_default_na=False) if path.is_file() else None


def compare_claims(archived: pd.DataFrame, found: pd.DataFrame) -> tuple[int, int, tuple[ClaimChange, ...]]:
    """The answers compared: how many, how many undecided on either side, and each that differs (decision 26:
    a change where both sides decided it, else an undecided answer that moved)."""
    keys = ["key", "reading", "question"]
    both = archived.merge(found, on=keys, how="left", suffixes=("_archive", "_found"))
    decided = lambda column: both[column].astype(str).str.lower() == "true"  # noqa: E731 (CSV booleans)
    undecided = ~decided("decided_archive") | ~decided("decided_found")
    changes = tuple(ClaimChange(r.key, r.reading, r.question, r.verdict_archive,
                                "absent" if pd.isna(r.verdict_found) or r.verdict_found == "" else r.verdict_found,
                                bool(not u))
                    for r, u in zip(both.itertuples(), undecided, strict=True) if r.verdict_found != r.verdict_archive)
    return len(both), int(undecided.sum()), changes


def verify_statistically(archive_tables: Path, run_tables: Path, bitwise: dict[str, str], names: list[str],
                         cpu: str, archive_cpu: str) -> StatisticalVerification:
    """The build's tables (``names``, in ``run_tables``) against the archived ones, under the rule of this module;
    ``bitwise`` is each table's bitwise verdict (:attr:`replication.archive.verify.TableVerdict.kind`)."""
    from replication.archive.store import read_table

    verdicts = []
    for name in sorted(names):
        archived_path = archive_tables / name
        if not archived_path.is_file() or name.endswith(".json"):
            continue
        verdicts.append(judge_table(name, read_table(archived_path), read_table(run_tables / name),
                                    bitwise.get(name)))
    archived, found = claim_answers(archive_tables), claim_answers(run_tables)
    if archived is None or found is None:
        failed = any(v.status == "differs" for v in verdicts)
        side = "the archive" if archived is None else "this build"
        return StatisticalVerification("differs" if failed else "claims not compared", cpu, archive_cpu,
                                       tuple(verdicts), reason=f"{side} has no {CLAIMS_TABLE}")
    compared, undecided, changes = compare_claims(archived, found)
    ok = not any(c.decided for c in changes) and not any(v.status == "differs" for v in verdicts)
    return StatisticalVerification("verified" if ok else "differs", cpu, archive_cpu, tuple(verdicts),
                                   compared, changes, claims_undecided=undecided)


def from_dict(data: dict | None) -> StatisticalVerification | None:
    if data is None:
        return None
    verdicts = tuple(TableJudgement(**{**v, "outside": tuple(
        Outside(**{**o, "found_interval": tuple(o["found_interval"]),
                   "archived_interval": tuple(o["archived_interval"])}) for o in v["outside"])})
        for v in data["verdicts"])
    return StatisticalVerification(**{**data, "verdicts": verdicts,
                                      "claim_changes": tuple(ClaimChange(**c) for c in data["claim_changes"])})


def to_json(result: StatisticalVerification) -> str:
    return json.dumps(asdict(result), indent=2, default=str)
