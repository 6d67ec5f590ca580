"""The mechanism and readings studies (decisions 17, 18): the landscape of the objective J that eq. (7) descends,
the learned T marked on it, the objective's variants, the rules that chose the default reading, their summaries,
tables and findings (the readings section and the mechanism section).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from replication.engine.pipeline import Stage, StageContext
from replication.engine.tables import Table, tables_stage
from replication.experiments import (
    mechanism,
    selection,
    sweeps,
)
from replication.experiments.mechanism import MAPS, SHAPE, SLICES, Marker, ObjectiveResult
from replication.experiments.results import RunSpec
from replication.experiments.selection import LITERAL, RULES, Selection
from replication.sim.geometry import FIGURE_PLACEMENTS


@dataclass(frozen=True)
class MechanismTables:
    """The tables of the mechanism section (``objective_*.csv``), one row per set and placement and reading."""

    slices: pd.DataFrame  # reading, configuration, seed, slice, value, j
    maps: pd.DataFrame  # reading, configuration, map, first, second, j_median (over the sets)
    minima: pd.DataFrame  # reading, configuration, seed, start, j_start, evaluations, j, rms_cells, shape
    markers: pd.DataFrame  # reading, configuration, seed, marker, j, rms_cells, shape
    terms: pd.DataFrame  # reading, configuration, seed, at, the parts of J and what V does along the paths
    variants: pd.DataFrame  # variant, configuration, seed, j_min, rms_cells (best start), oracle j and error


def _shape(marker: Marker) -> dict:
    return {"j": marker.j, "rms_cells": marker.rms_cells, **dict(zip(SHAPE, marker.shape.tolist(), strict=True))}


def mechanism_tables(objectives: dict[tuple, ObjectiveResult], learned: dict[tuple, dict[str, Marker]],
                     variants: dict[tuple, ObjectiveResult]) -> MechanismTables:
    slices, maps, minima, markers, terms = [], [], [], [], []
    grids: dict[tuple, list] = {}
    for (reading, label, seed), result in objectives.items():
        where = {"reading": reading, "configuration": label, "seed": seed}
        for name, values, js in zip(SLICES, result.slice_values, result.slice_j, strict=True):
            slices += [{**where, "slice": name, "value": v, "j": j} for v, j in zip(values, js, strict=True)]
        for (a, b), (first, second), j in zip(MAPS, result.map_values, result.map_j, strict=True):
            grids.setdefault((reading, label, f"{a} x {b}"), []).append((first, second, j))
        minima += [{**where, "start": m.start, "j_start": m.j_start, "evaluations": m.evaluations, **_shape(m.end)}
                   for m in result.minima]
        named = {**result.markers, **learned.get((reading, label, seed), {})}
        markers += [{**where, "marker": name, **_shape(marker)} for name, marker in named.items()]
        for at, t in result.terms.items():
            terms.append({**where, "at": at, "j": t.j, "j_touch": t.j_touch, "j_interior": t.j_interior,
                          "touch_share": t.touch_share, "steps": t.steps, "touches": t.touches,
                          "v_touch_mean": t.v_touch_mean, "v_touch_p10": t.v_touch_quantiles[0],
                          "v_touch_p50": t.v_touch_quantiles[1], "v_touch_p90": t.v_touch_quantiles[2],
                          "v_touch_at_one": t.v_touch_at_one, "rise_median": t.rise_median,
                          "rise_mean": t.rise_mean})
    for (reading, label, name), per_set in grids.items():
        first, second = per_set[0][0], per_set[0][1]
        median = np.median(np.stack([j for _, _, j in per_set]), axis=0)
        maps += [{"reading": reading, "configuration": label, "map": name, "first": x, "second": y, "j_median": median[i, k]}
                 for i, x in enumerate(first) for k, y in enumerate(second)]
    variant_rows = []
    for (variant, label, seed), result in variants.items():
        best = result.markers["minimiser"]
        variant_rows.append({"variant": variant, "configuration": label, "seed": seed, "j_min": best.j,
                             "rms_cells": best.rms_cells, "j_oracle": result.markers["oracle"].j,
                             "oracle_rms_cells": result.markers["oracle"].rms_cells})
    return MechanismTables(*(pd.DataFrame(rows) for rows in (slices, maps, minima, markers, terms, variant_rows)))


def minimiser_summary(tables: MechanismTables) -> pd.DataFrame:
    """Per reading and placement, over the sets: where J's best minimiser lies against the truth, and its shape,
    beside T*, the identity and each learner's final T."""
    m = tables.markers
    rows = []
    for (reading, label), group in m.groupby(["reading", "configuration"], sort=False):
        at = {name: g for name, g in group.groupby("marker", sort=False)}
        best = at["minimiser"]
        row = {"reading": reading, "configuration": label, "sets": len(best),
               "minimiser_rms_cells": best.rms_cells.median(), "minimiser_rms_min": best.rms_cells.min(),
               "minimiser_rms_max": best.rms_cells.max(), "minimiser_ty": best.ty.median(),
               "minimiser_sy": best.sy.median(), "minimiser_tx": best.tx.median(), "minimiser_sx": best.sx.median(),
               "j_min": best.j.median(), "j_oracle": at["oracle"].j.median(), "j_identity": at["identity"].j.median(),
               "oracle_rms_cells": at["oracle"].rms_cells.median(),
               "identity_rms_cells": at["identity"].rms_cells.median()}
        for name in at:
            if name.startswith("learned, "):
                learner = name.removeprefix("learned, ")
                row[f"learned_{learner}_rms_cells"] = at[name].rms_cells.median()
                row[f"learned_{learner}_j"] = at[name].j.median()
        rows.append(row)
    return pd.DataFrame(rows)


def terms_summary(tables: MechanismTables) -> pd.DataFrame:
    """Per reading, placement and where J is taken (the truth, T*): medians over the sets of J's parts."""
    columns = ["j", "j_touch", "j_interior", "touch_share", "v_touch_mean", "v_touch_at_one", "rise_median"]
    return tables.terms.groupby(["reading", "configuration", "at"], sort=False)[columns].median().reset_index()


def variants_summary(tables: MechanismTables) -> pd.DataFrame:
    """Per objective variant and placement: the median (and largest) error of J's minimiser over the sets."""
    return (tables.variants.groupby(["variant", "configuration"], sort=False)
            .agg(minimiser_rms_cells=("rms_cells", "median"), minimiser_rms_max=("rms_cells", "max"),
                 sets=("seed", "size")).reset_index())


@dataclass(frozen=True)
class MechanismSummaries:
    """The mechanism's summaries over the sets, computed once for the figures, the findings and the report."""

    minima: pd.DataFrame  # objective_minimiser_summary.csv
    terms: pd.DataFrame  # objective_terms_summary.csv
    variants: pd.DataFrame  # objective_variants_summary.csv


def mechanism_summaries(tables: MechanismTables) -> MechanismSummaries:
    return MechanismSummaries(minimiser_summary(tables), terms_summary(tables), variants_summary(tables))


#: The placements of the mechanism's tables, in the order the sentences name them.
LABELS = ("control", *(label for label, _ in FIGURE_PLACEMENTS))


@dataclass(frozen=True)
class Candidate:
    coords: str
    beta: float
    gap: float
    learned_rms: float


@dataclass(frozen=True)
class ReadingsFindings:
    seeds: tuple[int, ...]
    rules: tuple[tuple[str, str], ...]
    palm_medians: dict[str, float]
    palm: str
    coords: str
    beta: float
    candidates: tuple[Candidate, ...]
    best_gap: float
    agrees: bool
    config_palm: str
    config_coords: str
    config_beta: float
    literal_palm: str
    literal_coords: str
    literal_beta: float


def readings_findings(config, selection: Selection) -> ReadingsFindings:
    palm = selection.palm_table.groupby("palm", sort=False).minimiser_rms_cells.median()
    learning = selection.learning_table.groupby(["coords", "beta"], sort=False).agg(
        gap=("gap", "median"), learned_rms=("learned_rms_cells", "median")).reset_index()
    return ReadingsFindings(
        tuple(config.mechanism.seeds), RULES, {p: float(v) for p, v in palm.items()}, selection.palm,
        selection.coords, selection.beta,
        tuple(Candidate(r.coords, float(r.beta), float(r.gap), float(r.learned_rms)) for r in learning.itertuples()),
        float(learning.gap.min()), selection.agrees_with(config), config.scene.palm, config.view.coords,
        config.view.beta, LITERAL["scene"]["palm"], LITERAL["view"]["coords"], LITERAL["view"]["beta"])


@dataclass(frozen=True)
class Where:
    """J's minimiser at one placement (medians over the sets), relative to the truth and to T*."""

    label: str
    rms: float
    rms_min: float
    rms_max: float
    ty: float
    sy: float


@dataclass(frozen=True)
class ReadingMechanism:
    reading: str
    minimisers: tuple[Where, ...]
    all_under_one: bool
    j_truth: float
    v_touch_mean: float
    v_touch_at_one: float
    touch_share: float
    rise_median: float


@dataclass(frozen=True)
class MechanismFindings:
    readings: tuple[ReadingMechanism, ...]
    inverse_gamma: float
    palm: str
    coords: str
    beta: float
    best_gap: float
    literal_gap: float
    literal_coords: str
    literal_beta: float
    condition: float
    variants_worst: dict[str, float]
    variants_all_over_one: bool
    bound: float  # evaluation.success_rms_cells: the error a map must stay under [cells]


def mechanism_findings(config, summaries: MechanismSummaries, selection: Selection) -> MechanismFindings:
    minima, terms, variants = summaries.minima, summaries.terms, summaries.variants
    out = []
    for reading in minima.reading.unique():
        m = minima[minima.reading == reading].set_index("configuration")
        t = terms[(terms.reading == reading) & (terms.configuration == "control") & (terms["at"] == "truth")]
        where = tuple(Where(label, *(float(m.loc[label, c]) for c in ("minimiser_rms_cells", "minimiser_rms_min",
                                                                       "minimiser_rms_max", "minimiser_ty",
                                                                       "minimiser_sy")))
                      for label in LABELS if label in m.index)
        first = t.iloc[0] if len(t) else pd.Series(dtype=float)
        out.append(ReadingMechanism(reading, where, all(w.rms < config.evaluation.success_rms_cells for w in where),
                                    *(float(first.get(c, float("nan"))) for c in
                                      ("j", "v_touch_mean", "v_touch_at_one", "touch_share", "rise_median"))))
    learning = selection.learning_table.groupby(["coords", "beta"], sort=False).gap.median()
    literal = (LITERAL["view"]["coords"], LITERAL["view"]["beta"])
    worst = variants.groupby("variant", sort=False).minimiser_rms_cells.max()
    return MechanismFindings(
        tuple(out), 1 / config.value.gamma, selection.palm, selection.coords, selection.beta, float(learning.min()),
        float(learning.get(literal, float("nan"))), *literal,
        float(selection.learning_table["normalised_condition"].median()), {k: float(v) for k, v in worst.items()},
        bool((worst >= config.evaluation.success_rms_cells).all()), config.evaluation.success_rms_cells)


def _objectives(ctx: StageContext) -> dict[tuple[str, str, int], mechanism.ObjectiveResult]:
    """The landscape of J for each objective reading, at the control and the Figs. 5-6 placements."""
    keys, calls = [], []
    for name, change in selection.OBJECTIVE_READINGS.items():
        config = selection.reading(ctx.config, change)
        for label, placement in sweeps.CONTROL_AND_FIGURES:
            for seed in ctx.config.mechanism.seeds:
                keys.append((name, label, seed))
                calls.append((config, mechanism.ObjectiveSpec(label, placement, seed)))
    return dict(zip(keys, ctx.compute("objective", calls, "objective landscapes"), strict=True))


#: Variants of the objective, to test whether another form or demonstrator speed would move its minimiser to the
#: truth: under the paper-literal palm, at Figs. 5 and 6, searched from the identity, T* and the region affine.
OBJECTIVE_VARIANTS = {
    **{f"form: {form}": ({}, form) for form in ("squared", "monte_carlo", "touch", "interior")},
    **{f"rho = {rho:g}": ({"view": {"speed_ratio": rho}}, "abs") for rho in (0.8, 0.87)},
}


def _objective_variants(ctx: StageContext) -> dict[tuple[str, str, int], mechanism.ObjectiveResult]:
    keys, calls = [], []
    base = selection.reading(ctx.config, selection.OBJECTIVE_READINGS["palm scaled"])
    for name, (change, form) in OBJECTIVE_VARIANTS.items():
        # only J's first mechanism.demos demonstrations are used: a set of that size is their beginning
        config = base.replace(view={**change.get("view", {}), "demos": ctx.config.mechanism.demos})
        for label, placement in FIGURE_PLACEMENTS:
            for seed in ctx.config.mechanism.seeds:
                keys.append((name, label, seed))
                calls.append((config, mechanism.ObjectiveSpec(label, placement, seed, form, landscape=False)))
    return dict(zip(keys, ctx.compute("objective", calls, "objective variants"), strict=True))


def _learners(ctx: StageContext) -> dict[str, dict]:
    """The learners marked on J's landscapes: the default's and the paper-literal coordinates and beta."""
    learners = {"default": {"coords": ctx.config.view.coords, "beta": ctx.config.view.beta},
                "paper-literal": {"coords": LITERAL["view"]["coords"], "beta": LITERAL["view"]["beta"]}}
    return learners if learners["default"] != learners["paper-literal"] else {"default": learners["default"]}


def _learned_markers(ctx: StageContext) -> dict[tuple[str, str, int], dict[str, mechanism.Marker]]:
    """Each learner's final T on each objective reading's landscape, with J there (same sets, same placements)."""
    learners = _learners(ctx)
    runs_calls, keys = [], []
    for name, change in selection.OBJECTIVE_READINGS.items():
        for learner, view in learners.items():
            config = selection.reading(ctx.config, change).replace(view=view)
            for label, placement in sweeps.CONTROL_AND_FIGURES:
                for seed in ctx.config.mechanism.seeds:
                    keys.append((name, learner, label, seed))
                    runs_calls.append((config, RunSpec(placement, seed)))
    learned = dict(zip(keys, ctx.compute("view-run", runs_calls, "learned T on the mechanism's sets"), strict=True))
    calls, marker_keys = [], []
    for name, change in selection.OBJECTIVE_READINGS.items():
        for label, placement in sweeps.CONTROL_AND_FIGURES:
            for seed in ctx.config.mechanism.seeds:
                maps = tuple((f"learned, {learner}", tuple(learned[name, learner, label, seed].phi_px.tolist()))
                             for learner in learners)
                marker_keys.append((name, label, seed))
                calls.append((selection.reading(ctx.config, change), mechanism.MapsSpec(label, placement, seed, maps)))
    return dict(zip(marker_keys, ctx.compute("objective-at", calls, "J at the learned T"), strict=True))


def _selection(ctx: StageContext) -> selection.Selection:
    """The rules of :mod:`replication.experiments.selection`, on the mechanism's demonstration sets."""
    config, objectives = ctx.config, ctx.result("objectives")
    palm_table = selection.palm_table(config, objectives)
    palm = selection.choose_palm(palm_table, selection.PALMS)
    candidates = selection.candidates(config)
    under = config.replace(scene={"palm": palm})
    keys, calls = [], []
    for coords, beta in candidates:
        for label, placement in FIGURE_PLACEMENTS:
            for seed in config.mechanism.seeds:
                keys.append((coords, beta, label, seed))
                calls.append((under.replace(view={"coords": coords, "beta": beta}), RunSpec(placement, seed)))
    learned = dict(zip(keys, ctx.compute("view-run", calls, "rule (ii): learning"), strict=True))
    j_calls, j_keys = [], []
    for label, placement in FIGURE_PLACEMENTS:
        for seed in config.mechanism.seeds:
            maps = tuple((f"{c} / {b:g}", tuple(learned[c, b, label, seed].phi_px.tolist())) for c, b in candidates)
            j_keys.append((label, seed))
            j_calls.append((under, mechanism.MapsSpec(label, placement, seed, maps)))
    at = dict(zip(j_keys, ctx.compute("objective-at", j_calls, "rule (ii): J at the learned T"), strict=True))
    learning_table = selection.learning_table(config, palm, objectives, learned, at)
    coords, beta = selection.choose_learner(learning_table, candidates)
    return selection.Selection(palm_table, learning_table, palm, coords, beta)


#: The report section this study fills.
SECTION = "mechanism"
SECTION_OF = {"findings-readings": "readings"}
def slice_band(slices: pd.DataFrame, reading: str, configuration: str, name: str) -> pd.DataFrame | None:
    """J's quartiles over the sets along one slice (columns 0.25, 0.5, 0.75, indexed by the slice's value), or
    None where the reading has no such slice."""
    rows = slices[(slices.reading == reading) & (slices.configuration == configuration) & (slices.slice == name)]
    return None if rows.empty else rows.groupby("value").j.quantile([0.25, 0.5, 0.75]).unstack()


def marker_median(markers: pd.DataFrame, configuration: str, marker: str, columns: list[str],
                  reading: str | None = None) -> pd.Series:
    """The median over the sets of a named map's ``columns`` (a marker of ``objective_markers.csv``) at one
    configuration, under one objective reading (over every reading where None)."""
    at = markers[(markers.configuration == configuration) & (markers.marker == marker)]
    return (at if reading is None else at[at.reading == reading])[columns].median()


SCRIPT = "replication/studies/mechanism.py"
TABLES = (
    Table("objective_slices", "mechanism-tables", lambda t: t.slices, show=False,
          caption="J along each slice, every set (reading, configuration, seed, slice, value, J)."),
    Table("objective_maps", "mechanism-tables", lambda t: t.maps, show=False,
          caption="The median of J over the sets on each two-dimensional map."),
    Table("objective_minima", "mechanism-tables", lambda t: t.minima, show=False,
          caption="The search for J's minimiser: every start, its J, where it ended, that map's triangle error and "
                  "its shape relative to T*."),
    Table("objective_markers", "mechanism-tables", lambda t: t.markers, show=False,
          caption="J, triangle error and shape of the named maps (identity, T*, region affine, each learner's final "
                  "T, J's minimiser)."),
    Table("objective_terms", "mechanism-tables", lambda t: t.terms, show=False,
          caption="J at the truth and at T* split into the touch and interior terms; the values at the observed "
                  "touch; the per-frame rise of V."),
    Table("objective_variants", "mechanism-tables", lambda t: t.variants, show=False,
          caption="J's minimiser under other forms of the objective and other demonstrator speeds (paper-literal "
                  "palm)."),
    Table("selection_palm", "selection", lambda s: s.palm_table, show=False,
          caption="Rule (i): J's minimiser at the control, per palm reading and set."),
    Table("selection_learning", "selection", lambda s: s.learning_table, show=False,
          caption="Rule (ii): per candidate coordinates and beta, placement and set, J at the learned T against "
                  "J_min."),
    Table("objective_minimiser_summary", "mechanism-summaries", lambda m: m.minima,
          caption="Where J's minimiser lies (median over the sets; triangle RMS error against the truth, cells; its "
                  "shift ty and vertical scale sy relative to T*), J there, at T* and at the identity, and each "
                  "learner's final T."),
    Table("objective_terms_summary", "mechanism-summaries", lambda m: m.terms,
          caption="J's parts (median over the sets) at the truth and at T*: the touch term |1 - V(touch)|, the "
                  "interior terms, the touch steps' share of J, V at the observed touch, and the per-frame rise of V."),
    Table("objective_variants_summary", "mechanism-summaries", lambda m: m.variants,
          caption="J's minimiser under each objective variant: median and largest triangle error over the sets."),
)
STAGES = (
    Stage("objectives", _objectives, reads=("mechanism.seeds",), needs=("objective",)),
    Stage("objective-variants", _objective_variants, reads=("mechanism.seeds", "mechanism.demos"),
          needs=("objective",)),
    Stage("learned-markers", _learned_markers, reads=("mechanism.seeds", "view.coords", "view.beta"),
          needs=("view-run", "objective-at")),
    Stage("selection", _selection, reads=("mechanism.seeds", "mechanism.coords_candidates",
                                          "mechanism.beta_candidates"),
          needs=("objectives", "view-run", "objective-at")),
    Stage("mechanism-summaries", lambda ctx: mechanism_summaries(ctx.result("mechanism-tables")),
          needs=("mechanism-tables",)),
    Stage("findings-readings", lambda ctx: readings_findings(ctx.config, ctx.result("selection")),
          needs=("selection",)),
    Stage("findings-mechanism", lambda ctx: mechanism_findings(
        ctx.config, ctx.result("mechanism-summaries"), ctx.result("selection")),
          needs=("mechanism-summaries", "selection")),
    Stage("mechanism-tables", lambda ctx: mechanism_tables(
        ctx.result("objectives"), ctx.result("learned-markers"), ctx.result("objective-variants")),
          needs=("objectives", "learned-markers", "objective-variants")),
    tables_stage("write-mechanism", SECTION, SCRIPT, TABLES),
)
