"""The multiverse of silent choices: every combination of the readings the paper leaves open, as a specification
curve (Simonsohn, Simmons & Nelson, 2020, Nature Human Behaviour 4, 1208-1214).

The ablation and the readings change one choice at a time.  Here every combination is run, so that a reader sees
how many defensible specifications reproduce each claim of Fig. 8.  The choices (:data:`CHOICES`, each a
configuration change with its levels fixed before any specification was run):

* **palm**: ``scene.palm`` equal or scaled (decision 17);
* **coordinates** of T: ``view.coords`` standardised or normalised (decisions 3, 18);
* **beta**: ``view.beta``, each of ``evaluation.multiverse_betas`` (decision 4);
* **demonstrations**: ``view.demos``, each of ``evaluation.multiverse_demos`` (decision 12);
* **granularity** of eq. (7): ``view.granularity`` per step or per demonstration (decision 11);
* **visibility**: the wide view, or the footnote-3 view (decision 19).

Each specification is learned with ``evaluation.multiverse_seeds`` seeds at every placement of Fig. 8 that a claim
covers (the Figs. 5-6 placements among them), through the ordinary stages (a specification's run is the ordinary
run of its configuration, and shares its cache entry).  The report layer judges it as it judges the full run
(:mod:`replication.studies.multiverse`):

* **geometric**: a placement succeeds when at least ``claims.SUCCESS_RATE`` of its seeds pass the triangle test;
* **imitation**: when the lower end of the exact 95% interval of the learned T's imitation success, over
  ``evaluation.imitation_demos`` held-out demonstrations per seed, is at least ``evaluation.imitation_bound``.

A claim is reproduced under a specification when every placement it covers went the way the paper says.  The
outcome a specification is sorted by is the share of claimed placements reproduced.  The choice that moves the
outcome most (``main_effects``, fixed with the rest before the run): the largest difference, over the
specifications, between the mean outcome at one level of a choice and at the other.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import pandas as pd

from replication.config import Config
from replication.experiments.sweeps import FOOTNOTE
from replication.experiments.visibility import footnote_reading
from replication.sim.geometry import Placement

WIDE = "wide view"


@dataclass(frozen=True)
class Choice:
    """One silent choice: its name, the configuration field it sets, and its levels as changes of a configuration."""

    name: str
    field: str
    levels: dict[str, Callable[[Config], Config]]


def _set(section: str, field: str, value) -> Callable[[Config], Config]:
    return lambda config: config.replace(**{section: {field: value}})


def choices(config: Config) -> tuple[Choice, ...]:
    """The choices of the multiverse and their levels, in the order a specification names them."""
    e = config.evaluation
    return (
        Choice("palm", "scene.palm", {p: _set("scene", "palm", p) for p in ("equal", "scaled")}),
        Choice("coordinates", "view.coords", {c: _set("view", "coords", c) for c in e.multiverse_coords}),
        Choice("beta", "view.beta", {f"{b:g}": _set("view", "beta", b) for b in e.multiverse_betas}),
        Choice("demonstrations", "view.demos", {f"{d}": _set("view", "demos", d) for d in e.multiverse_demos}),
        Choice("granularity", "view.granularity", {g: _set("view", "granularity", g) for g in ("step", "demo")}),
        # last, since the footnote-3 head is derived from the scene the other choices leave
        Choice("visibility", "scene.gaze", {WIDE: lambda c: c, FOOTNOTE: footnote_reading}),
    )


@dataclass(frozen=True)
class Specification:
    levels: tuple[tuple[str, str], ...]  # (choice, level) in the order of :func:`choices`
    config: Config

    @property
    def name(self) -> str:
        return ", ".join(f"{choice}={level}" for choice, level in self.levels)


def marked(config: Config, specs: list[Specification]) -> dict[str, str]:
    """The specifications that are the run's default and its paper-literal reading, by label: those whose
    configuration is ``config`` and the paper-literal reading of it (:func:`replication.experiments.selection.
    literal`)."""
    from replication.experiments.selection import literal

    wanted = {"default": config, "paper-literal": literal(config)}
    return {label: spec.name for label, target in wanted.items() for spec in specs if spec.config == target}


def specifications(config: Config) -> list[Specification]:
    """Every combination of the levels of :func:`choices`, applied to ``config`` (its own values of the fields
    the choices set are replaced; the rest of it is every specification's)."""
    out = []
    axes = choices(config)
    for combination in itertools.product(*(choice.levels.items() for choice in axes)):
        spec = config
        for _, change in combination:
            spec = change(spec)
        out.append(Specification(tuple((choice.name, level) for choice, (level, _) in
                                       zip(axes, combination, strict=True)), spec))
    return out


def run(compute, config: Config, placed: list[tuple[str, Placement]], specs: list[Specification] | None = None,
        seeds: range | None = None) -> pd.DataFrame:
    """Every specification at every placement of ``placed`` with every seed, through the ordinary stages
    (``compute``, a :meth:`replication.engine.pipeline.StageContext.compute`): ``multiverse_runs.csv``, one row per
    specification, placement and seed, with the triangle test and the imitation by the learned T.  ``specs`` and
    ``seeds`` default to the whole multiverse of ``config``."""
    from replication.experiments.recognition import ImitationSpec
    from replication.experiments.results import RunSpec

    e = config.evaluation
    specs = specifications(config) if specs is None else specs
    seeds = range(e.first_seed, e.first_seed + e.multiverse_seeds) if seeds is None else seeds
    where = [(spec, series, p, s) for spec in specs for series, p in placed for s in seeds]
    runs = compute("view-run", [(spec.config, RunSpec(p, s)) for spec, _, p, s in where], "multiverse: learning")
    imitated = compute("imitation", [(spec.config, ImitationSpec(p, s, ("learned",))) for spec, _, p, s in where],
                       "multiverse: imitation")
    rows = []
    for (spec, series, p, seed), result, imitation in zip(where, runs, imitated, strict=True):
        score = result.scores["td"]
        rows.append({"specification": spec.name, **dict(spec.levels), "series": series, "back_m": p.back,
                     "right_m": p.right, "angle_deg": p.angle_deg, "seed": seed, "td_rms_cells": score.rms_cells,
                     "td_success": bool(score.success), "episodes": len(imitation.success["learned"]),
                     "imitation_successes": int(imitation.success["learned"].sum())})
    return pd.DataFrame(rows)
