"""Where a build's time goes: a profile of every call of each cached stage, by stage (``nox -s benchmark``).

:class:`StageProfiles` runs each call of a cached stage under its stage's own :class:`cProfile.Profile`, so that
the functions inside one stage (a view run, J's landscape, an imitation, an error budget) are ranked apart from
every other stage's.  It profiles calls run in this process only: a :class:`~replication.engine.pipeline.Pipeline`
given one refuses an executor that runs calls elsewhere.  Profiling slows every Python call, so a profiled build's
times are read as shares, never as the build's speed.
"""

from __future__ import annotations

import cProfile
import pstats
from collections.abc import Callable
from typing import Any

#: How many functions :meth:`StageProfiles.top` lists for a stage by default.
TOP = 12


class StageProfiles:
    """A :class:`cProfile.Profile` for each cached stage, filled by :meth:`call` around each call of that stage."""

    def __init__(self) -> None:
        self.profiles: dict[str, cProfile.Profile] = {}
        self.calls: dict[str, int] = {}

    def call(self, execute: Callable[..., Any], fn: Callable[..., Any], stage: str, *rest: Any) -> Any:
        """``execute(fn, stage, *rest)`` under the stage's profile."""
        profile = self.profiles.setdefault(stage, cProfile.Profile())
        self.calls[stage] = self.calls.get(stage, 0) + 1
        profile.enable()
        try:
            return execute(fn, stage, *rest)
        finally:
            profile.disable()

    def top(self, stage: str, n: int = TOP) -> list[dict[str, Any]]:
        """The ``n`` functions in which the stage's calls spent the most time of their own (``tottime``), each with
        its cumulative time (itself and what it calls) and its number of calls, longest first."""
        stats = pstats.Stats(self.profiles[stage]).stats  # {(file, line, name): (primitive, calls, tottime, cumtime, callers)}
        rows = sorted(stats.items(), key=lambda item: -item[1][2])[:n]
        return [{"function": _name(where), "calls": int(calls), "own_s": round(own, 4), "cumulative_s": round(cumulative, 4)}
                for where, (_, calls, own, cumulative, _) in rows]

    def summary(self, stages: list[str] | None = None, n: int = TOP) -> dict[str, dict[str, Any]]:
        """For each stage profiled (or each of ``stages`` that was): its calls, its profiled seconds, its top functions."""
        names = [s for s in (stages or sorted(self.profiles)) if s in self.profiles]
        return {name: {"calls": self.calls[name],
                       "profiled_s": round(sum(v[2] for v in pstats.Stats(self.profiles[name]).stats.values()), 3),
                       "top": self.top(name, n)} for name in names}


def _name(where: tuple[str, int, str]) -> str:
    """``package/module.py:line(function)``, shortened to the part after ``site-packages/`` or the repository."""
    path, line, function = where
    if path == "~":  # a built-in
        return function
    for marker in ("site-packages/", "/replication/", "/figures/"):
        if marker in path:
            path = ("replication/" if marker == "/replication/" else "figures/" if marker == "/figures/" else "") + \
                path.split(marker, 1)[1]
            break
    return f"{path}:{line}({function})"
