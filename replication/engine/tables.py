"""Tables as data: what a study writes, declared beside it, and the stage that writes them.

A study declares its tables as :class:`Table` s, each read from one stage's result, and :func:`tables_stage` makes
the stage that writes them through the build's :class:`replication.engine.output.Output`.  Figure scripts name
that stage in ``NEEDS`` and only draw: a build that makes a figure writes the tables it draws from.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import pandas as pd

from replication.engine.pipeline import Stage, StageContext


@dataclass(frozen=True)
class Table:
    """One CSV of a study: ``tables/<name>.csv`` (``.csv.gz`` where ``compressed``).

    Parameters
    ----------
    name : str
        The file's name, without its suffix.
    stage : str
        The stage whose result the table is read from.
    get : callable
        The table, from that result (``None``: nothing to write in this build, a study not archived, say).
    caption : str
        What the table holds; a Jinja template rendered with the configuration (``config``).
    show : bool
        Whether the report shows it inline (folded when long) or only links its file.
    compressed, archived : bool
        Gzipped CSV for the per-episode tables; a table of a study archived apart, copied and not recomputed.
    """

    name: str
    stage: str
    get: Callable[[object], pd.DataFrame | None]
    caption: str
    show: bool = True
    compressed: bool = False
    archived: bool = False


def tables_stage(name: str, section: str, script: str, tables: tuple[Table, ...]) -> Stage:
    """The stage ``name`` that writes ``tables`` into ``section`` of the report, naming ``script`` as the code
    that made them; its result is the tables written, by name."""
    needs = tuple(dict.fromkeys(table.stage for table in tables))

    def write(ctx: StageContext) -> dict[str, pd.DataFrame]:
        written = {}
        for table in tables:
            data = table.get(ctx.result(table.stage))
            if data is not None:
                ctx.out.table(data, table.name, section=section, script=script, caption=table.caption,
                              show=table.show, compressed=table.compressed, archived=table.archived)
                written[table.name] = data
        return written

    return Stage(name, write, needs=needs)
