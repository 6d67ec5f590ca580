"""Statistical verification: does this build reproduce the archive's science where it cannot reproduce its bits?

The bitwise level (:mod:`replication.archive.verify`) holds on the archive's own kind of CPU.  Elsewhere numpy's
SIMD arithmetic and MuJoCo's results differ in the last bits, and the per-step descent of eq. (7) amplifies them,
so a TD table may differ everywhere while the science is the same.  This level judges what the science rests on:
the summary tables' statistics against their archived 95% intervals, and the claims' verdicts.

The rule, fixed before any build was judged by it:

* **Judged tables** are the tables with intervals: every column ``X`` with columns ``X_lo`` and ``X_hi`` (or, for
  ``success_rate`` and ``median_rms_cells``, ``success_lo``/``_hi`` and ``median_lo``/``_hi``;
  :func:`interval_columns`).  Rows are matched by their key columns (:data:`KEYS`): a row or key that differs
  makes the table "differs".
* **Each statistic** of each row is *inside* when this build's value lies within the archived interval (NaN with
  NaN, and an infinity with the same infinity, count as inside); else *overlapping* when this build's interval
  and the archived one overlap; else *outside*.
* **A table's verdict** is "bitwise equal" where the bitwise level matched it, else "statistically equal" when no
  statistic is outside, else "differs", naming each statistic outside.  A table without intervals (per-seed rows,
  a single deterministic computation) is "not judged" here; its bitwise verdict stands beside it.
* **The claims** (:func:`replication.report.claims.claims`, from each side's values, sweep and imitation
  summaries): every claim's verdict, under every reading and criterion, must be the same.
* The build is **statistically verified** when no judged table differs and every claim's verdict is the same.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

#: Columns that name a row of a summary table (a placement, a method, a reading, a count fixed by the
#: configuration); rows are matched on the ones a table has.
KEYS = ("reading", "series", "back_m", "right_m", "angle_deg", "method", "map", "configuration", "rule", "fraction",
        "kind", "noise_cells", "drop_fraction", "variant", "object", "seeds", "episodes", "runs")
#: Statistics whose interval columns have a shorter prefix than their own name.
PREFIX = {"success_rate": "success", "median_rms_cells": "median"}
#: The tables the claims are computed from.
CLAIM_TABLES = ("values_summary.csv", "values.csv", "sweep_summary.csv", "imitation_summary.csv")
PLACES = ("inside", "overlapping", "outside")


def interval_columns(columns) -> dict[str, tuple[str, str]]:
    """Each statistic with a 95% interval in a table's columns: statistic -> (low column, high column)."""
    columns, out = list(columns), {}
    for column in columns:
        prefix = PREFIX.get(column, column)
        if f"{prefix}_lo" in columns and f"{prefix}_hi" in columns and column not in (f"{prefix}_lo", f"{prefix}_hi"):
            out[column] = (f"{prefix}_lo", f"{prefix}_hi")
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
    status: str  # "bitwise equal", "statistically equal", "differs", "not judged"
    inside: int = 0
    overlapping: int = 0
    outside: tuple[Outside, ...] = ()
    problem: str = ""  # rows or keys that differ

    @property
    def statistics(self) -> int:
        return self.inside + self.overlapping + len(self.outside)

    def line(self, cpu: str) -> str:
        if self.status == "not judged":
            return f"{self.table}: not judged (no intervals) on {cpu}"
        if not self.statistics and not self.problem:
            return f"{self.table}: {self.status} on {cpu} (no intervals)"
        counts = (f"{self.inside} of {self.statistics} statistics inside the archived 95% intervals, "
                  f"{self.overlapping} with overlapping intervals, {len(self.outside)} outside")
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


@dataclass(frozen=True)
class StatisticalVerification:
    status: str  # "verified", "differs", "claims not compared"
    cpu: str
    archive_cpu: str
    verdicts: tuple[TableJudgement, ...] = ()
    claims_compared: int = 0
    claim_changes: tuple[ClaimChange, ...] = ()
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "verified"

    def counts(self) -> dict[str, int]:
        judged = [v for v in self.verdicts if v.status != "not judged" and not v.problem]
        return {place: sum(getattr(v, place) if place != "outside" else len(v.outside) for v in judged)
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
        by = {s: sum(v.status == s for v in self.verdicts) for s in
              ("bitwise equal", "statistically equal", "differs", "not judged")}
        counts, total = self.counts(), sum(self.counts().values())
        claims = (f"{self.claims_compared - len(self.claim_changes)} of {self.claims_compared} claim verdicts the "
                  "same" if self.claims_compared else "the claims not compared (" + self.reason + ")")
        return (f"{self.status} on {self.cpu} (archive made on {self.archive_cpu}): "
                f"{by['bitwise equal']} tables bitwise equal, {by['statistically equal']} statistically equal, "
                f"{by['differs']} differ, {by['not judged']} not judged (no intervals); {counts['inside']} of "
                f"{total} statistics inside the archived 95% intervals, {counts['overlapping']} with overlapping "
                f"intervals, {counts['outside']} outside; {claims}")

    def lines(self) -> list[str]:
        changed = [f"claim {c.claim} ({c.reading}, {c.criterion}): {c.archived} in the archive, {c.found} here"
                   for c in self.claim_changes]
        return [v.line(self.cpu) for v in self.verdicts] + changed + [self.summary()]


def _finite_equal(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return (np.isnan(x) & np.isnan(y)) | (np.isinf(x) & (x == y))


def _row_label(frame: pd.DataFrame, i: int, keys: list[str]) -> str:
    parts = [f"{k}={frame[k].iloc[i]:g}" if isinstance(frame[k].iloc[i], float) else f"{k}={frame[k].iloc[i]}"
             for k in keys if k not in ("seeds", "episodes", "runs")]
    return ", ".join(parts) or f"row {i}"


def judge_table(name: str, archived: pd.DataFrame, found: pd.DataFrame, bitwise_equal: bool) -> TableJudgement:
    """One table under the rule of this module."""
    intervals = interval_columns(archived.columns)
    if not intervals:
        return TableJudgement(name, "bitwise equal" if bitwise_equal else "not judged")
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
        return TableJudgement(name, "bitwise equal" if bitwise_equal else "differs", problem=problem)
    inside = overlapping = 0
    outside = []
    for statistic, (lo, hi) in intervals.items():
        a, a_lo, a_hi = (archived[c].to_numpy(float) for c in (statistic, lo, hi))
        b, b_lo, b_hi = (found[c].to_numpy(float) for c in (statistic, lo, hi))
        with np.errstate(invalid="ignore"):
            within = ((a_lo <= b) & (b <= a_hi)) | _finite_equal(a, b)
            overlap = ~within & (np.maximum(a_lo, b_lo) <= np.minimum(a_hi, b_hi))
        inside += int(within.sum())
        overlapping += int(overlap.sum())
        for i in np.flatnonzero(~within & ~overlap):
            outside.append(Outside(_row_label(archived, int(i), keys), statistic, float(b[i]),
                                   (float(b_lo[i]), float(b_hi[i])), float(a[i]), (float(a_lo[i]), float(a_hi[i]))))
    status = "bitwise equal" if bitwise_equal else ("differs" if outside else "statistically equal")
    return TableJudgement(name, status, inside, overlapping, tuple(outside))


def claim_verdicts(tables: Path) -> dict[tuple[str, str, str], str] | None:
    """Every claim's verdict under every reading and criterion, from a folder of tables; None where a table the
    claims need is missing."""
    from replication.report.claims import claims
    from replication.report.summaries import ValuesSummary

    if not all((tables / name).is_file() for name in CLAIM_TABLES):
        return None
    values = ValuesSummary(pd.read_csv(tables / "values_summary.csv"), pd.read_csv(tables / "values.csv"),
                           float("nan"))
    rows = claims(values, pd.read_csv(tables / "sweep_summary.csv"), pd.read_csv(tables / "imitation_summary.csv"))
    return {(row["key"], row["reading"], criterion): answer.verdict for row in rows
            for criterion, answer in row["answers"].items()}


def verify_statistically(archive_tables: Path, run_tables: Path, bitwise: dict[str, str], names: list[str],
                         cpu: str, archive_cpu: str) -> StatisticalVerification:
    """The build's tables (``names``, in ``run_tables``) against the archived ones, under the rule of this module;
    ``bitwise`` is each table's bitwise status ("match" or not)."""
    from replication.archive.store import read_table

    verdicts = []
    for name in sorted(names):
        archived_path = archive_tables / name
        if not archived_path.is_file() or name.endswith(".json"):
            continue
        verdicts.append(judge_table(name, read_table(archived_path), read_table(run_tables / name),
                                    bitwise.get(name) == "match"))
    archived, found = claim_verdicts(archive_tables), claim_verdicts(run_tables)
    if archived is None or found is None:
        failed = any(v.status == "differs" for v in verdicts)
        return StatisticalVerification("differs" if failed else "claims not compared", cpu, archive_cpu,
                                       tuple(verdicts), reason="this build did not write every table the claims "
                                                               "need (" + ", ".join(CLAIM_TABLES) + ")")
    changes = tuple(ClaimChange(key, reading, criterion, archived[key, reading, criterion],
                                found.get((key, reading, criterion), "absent"))
                    for key, reading, criterion in archived
                    if found.get((key, reading, criterion)) != archived[key, reading, criterion])
    ok = not changes and not any(v.status == "differs" for v in verdicts)
    return StatisticalVerification("verified" if ok else "differs", cpu, archive_cpu, tuple(verdicts),
                                   len(archived), changes)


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
