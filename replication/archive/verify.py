"""Does this build reproduce the archived results? Every table compared with ``results/``, column by column.

The archive (``results/full``, ``results/quick``; :mod:`replication.archive.store`) holds the tables of one version's
full and quick runs, with the configuration hash, commit, versions and CPU that made them.  A build is compared
with the archive of its own kind, and only when its configuration hash is the archive's: another configuration
is a different experiment, not a failed reproduction.

Tolerances, stated per column (:data:`RULES`, :func:`rule_for`):

* counts, identifiers, flags and labels (every column that is not floating point): exactly equal;
* floating-point columns: ``|run - archive| <= ATOL + RTOL * |archive|``, NaN equal to NaN, infinities equal in
  sign.  With the arithmetic pins (:mod:`replication.cpu`) the same code writes bit-identical tables on every
  x86-64 CPU (the CSVs keep every digit), so these absorb nothing but decimal round trips; a larger difference is
  reported, never hidden.  A table is *bitwise equal* when its bytes are the archive's, *equal within rounding*
  when they are not but every value is within these tolerances;
* wall-time columns (``seconds``): not compared, since they measure the machine, not the method;
* tables a build copies from a study archived apart (the convergence study, the multiverse) are *archived, not
  recomputed*: named, never counted as matches.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from replication.archive.statistical import ATOL, RTOL, StatisticalVerification
from replication.archive.store import is_table, load_json, read_table, sha256, tables_digest


@dataclass(frozen=True)
class Rule:
    kind: str  # "exact", "close" or "ignored"
    reason: str
    atol: float = 0.0
    rtol: float = 0.0

    def describe(self) -> str:
        if self.kind == "close":
            return f"|run - archive| <= {self.atol:g} + {self.rtol:g} |archive|"
        return self.kind


EXACT = Rule("exact", "counts, identifiers, flags and labels")
CLOSE = Rule("close", "floating point: bit-identical on every x86-64 CPU with the arithmetic pins; the tolerance "
                      "absorbs decimal round trips", ATOL, RTOL)
IGNORED = Rule("ignored", "wall time: it measures the machine, not the method")
#: Columns with a rule of their own, by name; every other column follows its type (EXACT or CLOSE).
RULES: dict[str, Rule] = {"seconds": IGNORED}


def rule_for(column: str, values: pd.Series) -> Rule:
    return RULES.get(column, CLOSE if pd.api.types.is_float_dtype(values) else EXACT)


@dataclass(frozen=True)
class ColumnDifference:
    column: str
    rule: str
    rows: int  # rows that differ
    first_row: int
    archived: str
    found: str
    max_abs: float | None = None


@dataclass(frozen=True)
class TableVerdict:
    table: str
    #: "match", "differs", "missing" (archived, not built), "new" (built, not archived), "archived" (copied from a
    #: study archived apart: not recomputed, not compared)
    status: str
    rows: int = 0
    columns: int = 0
    ignored: tuple[str, ...] = ()
    problems: tuple[str, ...] = ()  # shape and column-set differences
    differences: tuple[ColumnDifference, ...] = ()
    exact: bool = False  # a match whose bytes are the archive's (bitwise equal), not only within the tolerances

    @property
    def ok(self) -> bool:
        return self.status in ("match", "new", "archived")

    @property
    def kind(self) -> str:
        """The verdict in the words the report counts: "bitwise equal", "equal within rounding", "differs", ..."""
        if self.status == "match":
            return "bitwise equal" if self.exact else "equal within rounding"
        return {"archived": "archived, not recomputed"}.get(self.status, self.status)

    def short(self) -> str:
        """The verdict's detail in a few words: the table's size, or what differs."""
        if self.status == "match":
            return f"{self.rows} rows, {self.columns} columns"
        if self.status == "differs":
            named = [d.column for d in self.differences]
            return "; ".join([*self.problems, *([f"{len(named)} column{'s' if len(named) != 1 else ''} differ: "
                                                 + ", ".join(named[:4]) + (" ..." if len(named) > 4 else "")]
                                                if named else [])])
        return self.line().split(": ", 1)[1]

    def line(self) -> str:
        head = f"{self.table}: {self.kind.upper() if not self.ok else self.kind}"
        if self.status == "match":
            extra = f" ({self.rows} rows, {self.columns} columns" + (
                f"; not compared: {', '.join(self.ignored)})" if self.ignored else ")")
            return head + extra
        if self.status == "archived":
            return head + " (copied from the study's own archive; not compared)"
        if self.status == "missing":
            return head + " (archived, but this build did not write it)"
        if self.status == "new":
            return head + " (not in the archive; not compared)"
        parts = list(self.problems) + [
            f"column {d.column} ({d.rule}): {d.rows} {'row differs' if d.rows == 1 else 'rows differ'}, first at row "
            f"{d.first_row}: archive {d.archived}, "
            f"this run {d.found}" + (f", largest difference {d.max_abs:.3g}" if d.max_abs is not None else "")
            for d in self.differences]
        return head + ": " + "; ".join(parts)


#: The packages whose versions decide the arithmetic: a bitwise comparison needs the archive's.
ARITHMETIC_PACKAGES = ("mujoco", "numpy", "scipy", "numba", "dm-control", "pandas")


@dataclass(frozen=True)
class Verification:
    """A build's tables against an archive."""

    status: str  # "verified", "differs", "not comparable", "no archive", "archive unreadable"
    archive: str
    reason: str = ""
    manifest: dict = field(default_factory=dict)
    verdicts: tuple[TableVerdict, ...] = ()
    #: the statistical level (:mod:`replication.archive.statistical`), wherever the tables were compared
    statistical: StatisticalVerification | None = None
    cpu: str = ""  # this machine's CPU
    cpu_level: str = ""  # its x86-64 level (:func:`replication.cpu.isa_level`)
    arithmetic: dict = field(default_factory=dict)  # what this build's libraries chose (replication.cpu.in_effect)
    packages: dict = field(default_factory=dict)  # this build's versions of ARITHMETIC_PACKAGES

    @staticmethod
    def rules() -> list[dict]:
        """The verification's tolerances, as the report states them."""
        return [{"columns": "any column that is not floating point", "rule": EXACT.describe(), "why": EXACT.reason},
                {"columns": "floating-point columns", "rule": CLOSE.describe(), "why": CLOSE.reason},
                *({"columns": f"<code>{name}</code>", "rule": rule.describe(), "why": rule.reason}
                  for name, rule in RULES.items())]

    @property
    def same_cpu(self) -> bool:
        return bool(self.cpu) and self.cpu == self.manifest.get("cpu")

    @property
    def same_arithmetic(self) -> bool:
        """Whether this build and the archive computed with the arithmetic pins and the same versions of the
        packages that compute: then every bit must agree, whatever the two CPUs."""
        archived = self.manifest.get("arithmetic") or {}
        versions = self.manifest.get("packages") or {}
        return (bool(archived.get("pinned")) and bool(self.arithmetic.get("pinned"))
                and all(versions.get(p) == self.packages.get(p) for p in ARITHMETIC_PACKAGES))

    def statistical_verdict(self, table: str) -> str:
        """A table's verdict at the statistical level, as the report's table shows it."""
        for judged in self.statistical.verdicts if self.statistical is not None else ():
            if judged.table == table:
                return judged.line(self.cpu).split(": ", 1)[1]
        return "not compared"

    def detail(self, table: str, level: str = "auto") -> str:
        """A table's verdict in a few words at ``level``: its size where it matched, what differs where not."""
        verdict = next(v for v in self.verdicts if v.table == table)
        if verdict.status == "differs" and self.resolve(level) == "statistical" and self.statistical is not None:
            judged = next((j for j in self.statistical.verdicts if j.table == table), None)
            if judged is not None:
                return judged.short()
        return verdict.short()

    def resolve(self, level: str) -> str:
        """"auto" is the bitwise level where the arithmetic is the archive's (both pinned, the same versions;
        :attr:`same_arithmetic`) or the CPU is the archive's own, and the statistical level elsewhere."""
        if level != "auto":
            return level
        return "bitwise" if self.same_arithmetic or self.same_cpu else "statistical"

    def why_level(self) -> str:
        """Why ``auto`` chose its level, in a few words."""
        if self.same_arithmetic:
            return "the archive's arithmetic: both pinned, the same package versions"
        if self.same_cpu:
            return "the archive's CPU type"
        if not self.arithmetic.get("pinned"):
            return "this build's arithmetic is not pinned"
        if not (self.manifest.get("arithmetic") or {}).get("pinned"):
            return "the archive's arithmetic was not pinned"
        return "package versions differ from the archive's"

    def level_ok(self, level: str) -> bool:
        """Whether the build verifies at ``level``: "bitwise", "statistical" or "auto" (:meth:`resolve`)."""
        if self.resolve(level) == "bitwise":
            return self.ok
        return self.statistical is not None and self.statistical.ok

    @property
    def ok(self) -> bool:
        return self.status == "verified"

    def counts(self) -> dict[str, int]:
        """Tables by their bitwise verdict: bitwise equal, equal within rounding, differs, missing, new, archived."""
        kinds = ("bitwise equal", "equal within rounding", "differs", "missing", "new", "archived, not recomputed")
        return {kind: sum(v.kind == kind for v in self.verdicts) for kind in kinds}

    def summary(self) -> str:
        if self.status in ("no archive", "not comparable", "archive unreadable"):
            return f"{self.status}: {self.reason}"
        counts = self.counts()
        compared = counts["bitwise equal"] + counts["equal within rounding"] + counts["differs"]
        m = self.manifest
        made = (f"archive {self.archive} (version {m.get('version')}, config {m.get('config_hash')}, commit "
                f"{str(m.get('git_commit'))[:12]}, mujoco {m.get('packages', {}).get('mujoco')}, numpy "
                f"{m.get('packages', {}).get('numpy')}, CPU {m.get('cpu')})")
        return (f"{self.status}: {counts['bitwise equal']} of {compared} tables bitwise equal and "
                f"{counts['equal within rounding']} equal within rounding to {made}"
                + (f"; {counts['archived, not recomputed']} archived, not recomputed"
                   if counts["archived, not recomputed"] else "")
                + (f"; {counts['missing']} archived tables not built" if counts["missing"] else "")
                + (f"; {counts['new']} new tables not archived" if counts["new"] else "")
                + (f" ({self.reason})" if "a replication" in self.reason else ""))

    def table_status(self, level: str = "auto") -> dict[str, str]:
        """Each table's verdict at ``level`` (resolved as :meth:`resolve`): "bitwise equal", "equal within
        rounding", "archived, not recomputed", and for the rest the level's own: "differs" at the bitwise level;
        "statistically equal", "differs" or "not judged" at the statistical one."""
        level, out = self.resolve(level), {}
        judged = {v.table: v.status for v in (self.statistical.verdicts if self.statistical else ())}
        for v in self.verdicts:
            if v.status in ("match", "archived") or level == "bitwise":
                out[v.table] = v.kind
            else:
                out[v.table] = judged.get(v.table, "not judged" if v.status == "differs" else v.kind)
        return out

    def tally(self, level: str = "auto") -> dict[str, int]:
        statuses = list(self.table_status(level).values())
        kinds = ("bitwise equal", "equal within rounding", "statistically equal", "differs", "not judged",
                 "archived, not recomputed", "missing", "new")
        return {kind: statuses.count(kind) for kind in kinds}

    def verdict_sentence(self, level: str = "auto") -> str:
        """The verification in one plain sentence, at ``level``."""
        if self.status in ("no archive", "not comparable", "archive unreadable"):
            return f"Not verified: {self.status} ({self.reason})."
        level, counts = self.resolve(level), self.tally(level)
        recomputed = sum(counts[k] for k in ("bitwise equal", "equal within rounding", "statistically equal",
                                             "differs", "not judged"))
        if level == "bitwise":
            if self.ok:
                how = "bit for bit" if not counts["equal within rounding"] else "bit for bit or within rounding"
                return f"This build reproduces the archive {how}: all {recomputed} tables it recomputed agree."
            return (f"This build does not reproduce the archive bit for bit: {counts['differs'] + counts['missing']} "
                    f"of {recomputed + counts['missing']} tables differ or are missing.")
        st = self.statistical
        if st is not None and st.ok:
            return ("This build reproduces the archive's results statistically, not bit for bit: no statistic "
                    "falls outside the archived intervals and no decided claim answer changed.")
        changed = len(st.changed) if st is not None else 0
        return (f"This build does not reproduce the archive: {counts['differs']} tables differ at the statistical "
                f"level and {changed} decided claim answer{'s' if changed != 1 else ''} changed.")

    def lines(self, level: str = "bitwise") -> list[str]:
        """The verdict lines of ``level`` ("bitwise", "statistical" or "both"), each naming the CPU."""
        cpu = self.cpu or "this CPU"
        bitwise = [f"{v.line()} on {cpu}" for v in self.verdicts] + [self.summary()]
        statistical = self.statistical.lines() if self.statistical is not None else [
            f"statistical level: not run ({self.status})"]
        return {"bitwise": bitwise, "statistical": statistical, "both": bitwise + statistical}[level]

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=2, default=str)


def _text(value) -> str:
    return repr(value.item() if hasattr(value, "item") else value)


def compare_frames(name: str, archived: pd.DataFrame, found: pd.DataFrame) -> TableVerdict:
    """One table, column by column under :func:`rule_for` of the archived column."""
    problems = []
    if list(archived.columns) != list(found.columns):
        gone = [c for c in archived.columns if c not in found.columns]
        extra = [c for c in found.columns if c not in archived.columns]
        problems.append("columns differ" + (f"; missing {', '.join(gone)}" if gone else "")
                        + (f"; new {', '.join(extra)}" if extra else "")
                        + ("" if gone or extra else "; same columns in another order"))
    if len(archived) != len(found):
        problems.append(f"{len(found)} rows where the archive has {len(archived)}")
    differences, ignored = [], []
    if not problems:
        for column in archived.columns:
            rule = rule_for(column, archived[column])
            if rule.kind == "ignored":
                ignored.append(column)
                continue
            a, b = archived[column], found[column]
            if rule.kind == "close" and pd.api.types.is_numeric_dtype(b):
                x, y = a.to_numpy(float), b.to_numpy(float)
                with np.errstate(invalid="ignore"):
                    same = (np.isclose(y, x, rtol=rule.rtol, atol=rule.atol, equal_nan=True)
                            | ((x == y) & np.isinf(x)))
                    gap = np.where(same, np.nan, np.abs(y - x))
                largest = float(np.nanmax(gap)) if np.isfinite(gap).any() else None
            else:
                # a missing label (an empty CSV field) equals a missing label; pandas' string columns compare
                # missing values as unequal
                equal = (a.astype(str) == b.astype(str)).fillna(False).astype(bool)
                same = (equal | (a.isna() & b.isna())).to_numpy(bool)
                largest = None
            if not same.all():
                bad = np.flatnonzero(~same)
                differences.append(ColumnDifference(column, rule.describe(), int(bad.size), int(bad[0]),
                                                    _text(a.iloc[bad[0]]), _text(b.iloc[bad[0]]), largest))
    status = "differs" if problems or differences else "match"
    return TableVerdict(name, status, len(found), len(found.columns), tuple(ignored), tuple(problems),
                        tuple(differences))


def _flatten(data, prefix="") -> dict[str, object]:
    if isinstance(data, dict):
        out = {}
        for key in sorted(data):
            out.update(_flatten(data[key], f"{prefix}.{key}" if prefix else str(key)))
        return out
    if isinstance(data, list):
        out = {}
        for i, item in enumerate(data):
            out.update(_flatten(item, f"{prefix}[{i}]"))
        return out
    return {prefix: data}


def compare_json(name: str, archived: dict, found: dict) -> TableVerdict:
    """A JSON table (``scene.json``), field by field: numbers that are not integers under CLOSE, the rest EXACT."""
    a, b = _flatten(archived), _flatten(found)
    problems = []
    if a.keys() != b.keys():
        gone, extra = sorted(a.keys() - b.keys()), sorted(b.keys() - a.keys())
        problems.append("fields differ" + (f"; missing {', '.join(gone)}" if gone else "")
                        + (f"; new {', '.join(extra)}" if extra else ""))
    differences = []
    for i, key in enumerate(k for k in a if k in b):
        x, y = a[key], b[key]
        floating = isinstance(x, float) and isinstance(y, int | float) and not isinstance(y, bool)
        rule = CLOSE if floating else EXACT
        same = (math.isclose(y, x, rel_tol=rule.rtol, abs_tol=rule.atol) or x == y or (x != x and y != y)
                if floating else x == y)
        if not same:
            differences.append(ColumnDifference(key, rule.describe(), 1, i, repr(x), repr(y),
                                                abs(y - x) if floating else None))
    return TableVerdict(name, "differs" if problems or differences else "match", 1, len(b), (), tuple(problems),
                        tuple(differences))


def compare_directories(archive_tables: Path, run_tables: Path, names: list[str] | None = None,
                        copied: tuple[str, ...] = ()) -> list[TableVerdict]:
    """Every archived table against the run's (``names``: the files this build wrote; others are "missing";
    ``copied``: those it copied from a study archived apart, "archived" and not compared).  An archived table
    that cannot be read raises :class:`ArchiveUnreadable`, naming the file and why."""
    archived = {p.name: p for p in sorted(archive_tables.glob("*")) if is_table(p)}
    written = sorted(names) if names is not None else sorted(
        p.name for p in run_tables.glob("*") if is_table(p))
    verdicts = []
    for name in sorted(set(archived) | set(written)):
        if name in copied and name in written:
            verdicts.append(TableVerdict(name, "archived"))
        elif name not in written:
            verdicts.append(TableVerdict(name, "missing"))
        elif name not in archived:
            verdicts.append(TableVerdict(name, "new"))
        else:
            compare = compare_json if name.endswith(".json") else compare_frames
            try:
                table = read_table(archived[name])
            except Exception as error:  # anything that stops a table's parse: its file is named
                raise ArchiveUnreadable(f"{_shown(archive_tables)}/{name}: {_reason(error)}") from None
            verdict = compare(name, table, read_table(run_tables / name))
            exact = verdict.status == "match" and sha256(archived[name]) == sha256(run_tables / name)
            verdicts.append(dataclasses.replace(verdict, exact=exact))
    return verdicts


def _replication_of(config, manifest: dict) -> list[str] | None:
    """Whether ``config`` replicates the archived configuration (equal but for
    :data:`replication.config.REPLICATION_FIELDS`): the fields that differ, or None where it does not."""
    from replication.config import Config, experiment_hash, replication_changes

    try:
        archived = Config.from_dict(manifest.get("config") or {})
    except (TypeError, ValueError):
        return None
    return replication_changes(config, archived) if experiment_hash(archived) == experiment_hash(config) else None


def verify(config_hash: str, quick: bool, run_tables: Path, names: list[str] | None = None, partial: bool = False,
           archive_root: Path | None = None, config=None, archived: list[str] | tuple[str, ...] = ()) -> Verification:
    """The build's tables against the archive of its kind, at both levels: bitwise and statistical.

    The bitwise level is this module's, the statistical one :mod:`replication.archive.statistical`'s. An archived
    table the build did not write fails the verification unless the build is ``partial`` (``--only``).  A build
    is compared when its configuration hash is the archive's, or when its ``config`` differs from the archived one
    only in the fields that choose the draws (:data:`replication.config.REPLICATION_FIELDS`: a replication).  The
    archive is checked first against its manifest (:func:`archive_problems`); a damaged one gives the status
    "archive unreadable", naming the file and why, and never an exception.

    Parameters
    ----------
    config_hash : str
        The build's configuration hash (:func:`replication.config.config_hash`).
    quick : bool
        Whether the build is a quick one: it is compared with the quick archive, else with the full one.
    run_tables : Path
        The folder of the build's tables.
    names : list of str, optional
        The files the build wrote; by default all there.
    partial : bool, optional
        Whether the build is partial (``--only``): then an archived table it did not write does not fail it.
    archive_root : Path, optional
        The archives' root folder; by default :data:`replication.archive.store.ARCHIVE_ROOT`.
    config : Config, optional
        The build's configuration, to recognise a replication of the archived experiment; without it, only an
        equal configuration hash is comparable.
    archived : list or tuple of str, optional
        The tables the build copied from studies archived apart: they are named "archived, not recomputed" and
        never counted as matches.

    Returns
    -------
    Verification
        The build's tables against the archive: its status ("verified", "differs", "not comparable", "no archive"
        or "archive unreadable"), the reason, the per-table verdicts and the statistical level, and this
        machine's CPU, arithmetic and package versions.
    """
    import importlib.metadata

    from replication import cpu as arithmetic
    from replication.archive.statistical import verify_statistically
    from replication.archive.store import ARCHIVE_ROOT, archive_dir, reading, recover
    from replication.paths import REPO_ROOT, resolve_path, system_folder
    from replication.report.provenance import cpu_name

    root = archive_root or ARCHIVE_ROOT
    directory = archive_dir(quick, root)
    shown, cpu = _shown(directory), cpu_name()
    packages = {}
    for name in ARITHMETIC_PACKAGES:
        try:
            packages[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            packages[name] = None
    here = {"cpu": cpu, "cpu_level": arithmetic.isa_level(), "arithmetic": arithmetic.in_effect(),
            "packages": packages}
    if (system := system_folder(root)) is not None and resolve_path(root) != REPO_ROOT / "results":
        return Verification("archive unreadable", shown, f"{root}: inside {system}, a system folder, where no archive "
                            "is read from (REPLICATION_ARCHIVE names the archive)", **here)
    recover(root)  # an archive's swap that a kill interrupted
    with reading(root):  # no archive's two renames in the middle of this
        try:
            manifest = _manifest(directory)
        except ArchiveUnreadable as error:
            return Verification("archive unreadable", shown, str(error), **here)
        if manifest is None:
            return Verification("no archive", shown, f"no archived results at {shown}", **here)
        changes = [] if manifest["config_hash"] == config_hash else (
            None if config is None else _replication_of(config, manifest))
        if changes is None:
            return Verification("not comparable", shown, f"this build's configuration ({config_hash}) is not the "
                                f"archived one ({manifest['config_hash']}, version {manifest.get('version')})", manifest,
                                **here)
        if problems := archive_problems(directory, manifest):
            return Verification("archive unreadable", shown, "; ".join(problems), manifest, **here)
        try:
            verdicts = compare_directories(directory / "tables", run_tables, names, tuple(archived))
            written = [v.table for v in verdicts if v.status in ("match", "differs")]
            statistical = verify_statistically(directory / "tables", run_tables, {v.table: v.kind for v in verdicts},
                                               written, cpu, str(manifest.get("cpu")))
        except ArchiveUnreadable as error:  # an archived table that matches its SHA-256 but cannot be parsed
            return Verification("archive unreadable", shown, str(error), manifest, **here)
        except Exception as error:  # a table that parses but that the statistical level cannot judge
            return Verification("archive unreadable", shown, f"{shown}/tables: the statistical level failed "
                                f"({_reason(error)})", manifest, **here)
    failed = [v for v in verdicts if not v.ok and not (partial and v.status == "missing")]
    matched = any(v.status == "match" for v in verdicts)
    reason = "; ".join(filter(None, [
        "a partial build: only the tables it wrote are compared" if partial else "",
        f"a replication of the archived experiment: {', '.join(changes)}" if changes else ""]))
    return Verification("verified" if matched and not failed else "differs", shown, reason, manifest,
                        tuple(verdicts), statistical, **here)


class ArchiveUnreadable(ValueError):
    """The archive's manifest cannot be read: the message is "<file>: <reason>"."""


def _reason(error: BaseException) -> str:
    text = " ".join(str(error).split()) or type(error).__name__
    return f"{type(error).__name__}: {text[:160]}"


#: How a table's SHA-256 is written in a manifest: 64 lower-case hexadecimal digits.
SHA256 = re.compile(r"[0-9a-f]{64}")


def _manifest(directory: Path) -> dict | None:
    """The archive's manifest, or None where there is none; raises :class:`ArchiveUnreadable` for one that is not
    a manifest (a link or not a regular file, not UTF-8 JSON, a key given twice, not an object, no configuration
    hash or table list, a configuration whose hash is not the one recorded, a table entry without a lower-case
    SHA-256 or a byte count, or a digest of the tables that is not theirs)."""
    path = directory / "MANIFEST.json"
    shown = f"{_shown(directory)}/MANIFEST.json"
    if directory.is_symlink():
        raise ArchiveUnreadable(f"{_shown(directory)}: a symbolic link (to {os.readlink(directory)!r}); an archive "
                                "holds regular files and folders only")
    if not path.exists() and not path.is_symlink():
        return None
    if path.is_symlink() or not path.is_file():
        raise ArchiveUnreadable(f"{shown}: {_kind(path)}; an archive holds regular files only")
    try:
        manifest = load_json(path.read_bytes())
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise ArchiveUnreadable(f"{shown}: {_reason(error)}") from None
    if not isinstance(manifest, dict):
        raise ArchiveUnreadable(f"{shown}: not a JSON object")
    for key, kind in (("config_hash", str), ("tables", dict), ("config", dict), ("tables_digest", str)):
        if not isinstance(manifest.get(key), kind):
            raise ArchiveUnreadable(f"{shown}: no {key} ({'a string' if kind is str else 'an object'} expected)")
    for name, entry in sorted(manifest["tables"].items()):
        if not isinstance(entry, dict) or not isinstance(entry.get("sha256"), str):
            raise ArchiveUnreadable(f"{shown}: the table {name!r} has no sha256")
        if not SHA256.fullmatch(entry["sha256"]):
            raise ArchiveUnreadable(f"{shown}: the table {name!r} has the sha256 {entry['sha256'][:80]!r}, which "
                                    "is not 64 lower-case hexadecimal digits")
        count = entry.get("bytes")
        if not (isinstance(count, int) and not isinstance(count, bool) and count >= 0):
            raise ArchiveUnreadable(f"{shown}: the table {name!r} has the byte count {str(count)[:40]!r}, which is "
                                    "not a whole number >= 0")
    if (digest := tables_digest(manifest["tables"])) != manifest["tables_digest"]:
        raise ArchiveUnreadable(f"{shown}: its tables_digest {manifest['tables_digest'][:40]!r} is not the digest of "
                                f"the tables it lists ({digest})")
    if (recorded := _config_problem(manifest)) is not None:
        raise ArchiveUnreadable(f"{shown}: {recorded}")
    return manifest


def _config_problem(manifest: dict) -> str | None:
    """Why the manifest's configuration is not the one its hash names, or None where it is."""
    from replication.config import Config, config_hash

    try:
        found = config_hash(Config.from_dict(manifest["config"]))
    except (TypeError, ValueError, KeyError) as error:
        return f"its config is not a configuration of this version ({_reason(error)})"
    if found != manifest["config_hash"]:
        return (f"its config hashes to {found}, not to the config_hash it records ({manifest['config_hash'][:40]}); "
                "the configuration was changed after it was archived")
    return None


def _kind(path: Path) -> str:
    """What ``path`` is, where an archive needs a regular file."""
    if path.is_symlink():
        return f"a symbolic link (to {os.readlink(path)!r})"
    return "a folder" if path.is_dir() else "not a regular file"


def archive_problems(directory: Path, manifest: dict) -> list[str]:
    """What is wrong with an archive's tables against its manifest, each naming the file: a link anywhere inside
    the archive, a table listed but missing, one present but not listed, one that is not a regular file, or one
    whose size or SHA-256 is not the manifest's (changed after archiving)."""
    from replication.archive.store import sha256

    tables, shown = directory / "tables", _shown(directory)
    problems = [f"{shown}/{Path(top, name).relative_to(directory)}: a symbolic link (to "
                f"{os.readlink(Path(top, name))!r}); an archive holds regular files and folders only"
                for top, folders, files in os.walk(directory) for name in sorted([*folders, *files])
                if Path(top, name).is_symlink()]
    if problems:
        return problems
    present = {p.name: p for p in sorted(tables.glob("*"))} if tables.is_dir() else {}
    for name, entry in sorted(manifest["tables"].items()):
        path = present.get(name)
        if path is None:
            problems.append(f"{shown}/tables/{name}: missing (MANIFEST.json lists it)")
        elif not path.is_file():
            problems.append(f"{shown}/tables/{name}: {_kind(path)}; an archive holds regular files only")
        elif (size := path.stat().st_size) != entry["bytes"]:
            problems.append(f"{shown}/tables/{name}: {size} bytes, where MANIFEST.json records {entry['bytes']} (the "
                            "file changed after it was archived)")
        else:
            try:
                digest = sha256(path)
            except OSError as error:
                problems.append(f"{shown}/tables/{name}: {_reason(error)}")
                continue
            if digest != entry["sha256"]:
                problems.append(f"{shown}/tables/{name}: its SHA-256 is not the one MANIFEST.json records (the file "
                                "changed after it was archived)")
    for name in sorted(set(present) - set(manifest["tables"])):
        problems.append(f"{shown}/tables/{name}: not listed in MANIFEST.json")
    return problems


def _shown(directory: Path) -> str:
    try:
        return str(directory.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(directory)


def verification_from_json(text: str) -> Verification:
    """A :class:`Verification` read back from :meth:`Verification.to_json` (``verification.json``)."""
    from replication.archive.statistical import from_dict

    data = json.loads(text)
    verdicts = tuple(TableVerdict(**{**v, "ignored": tuple(v["ignored"]), "problems": tuple(v["problems"]),
                                     "differences": tuple(ColumnDifference(**d) for d in v["differences"])})
                     for v in data.pop("verdicts"))
    return Verification(**{**data, "statistical": from_dict(data.get("statistical"))}, verdicts=verdicts)
