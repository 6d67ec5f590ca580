"""The archived multiverse (:mod:`replication.experiments.multiverse`): ``results/multiverse/``.

Made by ``python -m replication multiverse`` (``nox -s multiverse``) apart from the full build, which it does not
fit: ``multiverse.csv`` (per specification and criterion, every claim's verdict and the share of claimed placements
reproduced), ``multiverse_placements.csv`` (per specification and placement), ``multiverse_runs.csv`` (per
specification, placement and seed) and the manifest.  Every build reads it;
the report draws the archived specification curve and says which command made it, and when.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from replication.archive import studies
from replication.archive.store import ARCHIVE_ROOT
from replication.report.findings.multiverse import COMMAND, CRITERIA, PLACEMENT_COLUMNS, placement_table, verdicts

DIRECTORY = ARCHIVE_ROOT / "multiverse"
#: Columns each archived table must have.
COLUMNS = {"multiverse": ["specification", "criterion", "share_reproduced"],
           "multiverse_placements": ["specification", *PLACEMENT_COLUMNS, *CRITERIA],
           "multiverse_runs": ["specification", *PLACEMENT_COLUMNS, "seed", "td_rms_cells"]}


def _check(name: str):
    def check(table: pd.DataFrame) -> None:
        missing = [c for c in COLUMNS[name] if c not in table]
        if missing or table.empty:
            raise ValueError(f"no column {', '.join(missing)}" if missing else "no rows")
    return check


def write(runs: pd.DataFrame, names: list[str], provenance: dict, seconds: float, executor: str,
          directory: Path = DIRECTORY, marked: dict[str, str] | None = None) -> Path:
    """The multiverse's runs, judged (:mod:`replication.report.findings.multiverse`), and its manifest (``marked``:
    the specifications the report marks, by label)."""
    e = provenance["config"]["evaluation"]
    config = {k: v for k, v in e.items() if k.startswith("multiverse_") or k in ("first_seed", "imitation_bound",
                                                                                 "imitation_demos")}
    placements = placement_table(runs, names, e["imitation_bound"])
    return studies.write(directory, {"multiverse": verdicts(placements, names), "multiverse_placements": placements,
                                     "multiverse_runs": runs}, provenance, seconds, COMMAND, config, choices=names,
                         executor=executor, marked=marked or {})


def read_archived(directory: Path = DIRECTORY):
    """``(tables, manifest)``, None where the multiverse has not been run, or ``(None, {"unreadable": ...})``."""
    return studies.read(directory, {name: _check(name) for name in COLUMNS})
