"""The stages of the replication, declared once (:class:`replication.engine.pipeline.Stage`), in the order data flows.

Cached stages, called once per parameter value and keyed by what they read::

    values          both robots' value functions (Sec. II-B, III-B)
    demonstrations  one seed's demonstration set (Sec. III-B)
    view-run        one run of view estimation and the triangle test (Sec. II-C to II-E, III-B)
    rendered-check  colour processing of rendered frames against the projection, at one placement
    viewer-frames   the rendered panels of Fig. 3

Stages computed in each build from the results they need::

    scene -> values-summary -> view-runs -> rendered-checks -> view-summary
    ablation -> ablation-summary;  sweep -> sweep-summary;  then the figures and the report

A figure script in ``figures/`` is a stage too: it declares ``NEEDS`` and its
``make(ctx)`` draws from those results (:func:`figure_stage`).
"""

from __future__ import annotations

import functools

import pandas as pd

from replication.archive import convergence as archived_convergence
from replication.archive import multiverse as archived_multiverse
from replication.engine.pipeline import Stage, StageContext
from replication.experiments import (
    mechanism,
    multiverse,
    recognition,
    rendered,
    runs,
    scene_views,
    selection,
    sweeps,
    visibility,
)
from replication.experiments.results import RenderedCheck, RenderedCheckSpec, RunResult, RunSpec
from replication.model import demonstrations, value
from replication.report import claims, summaries
from replication.report.findings import budget as findings_budget
from replication.report.findings import map as findings_map
from replication.report.findings import mechanism as findings_mechanism
from replication.report.findings import multiverse as findings_multiverse
from replication.report.findings import purpose as findings_purpose
from replication.report.findings import sweeps as findings_sweeps
from replication.report.findings import values as findings_values
from replication.report.findings import view as findings_view
from replication.sim.geometry import FIGURE_PLACEMENTS, SELF

#: What one view-estimation run reads beyond the values and demonstrations it is given.
RUN_READS = ("scene", "perception", "value.gamma", "value.grid", "view", "evaluation.success_rms_cells", "seed",
             "evaluation.goal_dilation", "evaluation.area_ratio_range")
#: What J at given maps reads (:func:`replication.experiments.mechanism.objective_at`).
J_READS = ("scene", "perception", "value.gamma", "view.reward", "view.triangle_frames",
           "evaluation.success_rms_cells", "evaluation.goal_dilation", "evaluation.area_ratio_range",
           "mechanism.demos")
#: What the landscape of J reads beyond that: the search and the slices.
LANDSCAPE_READS = J_READS + ("mechanism.starts", "mechanism.start_spread_cells", "mechanism.max_evaluations",
                             "mechanism.slice_points", "mechanism.map_points", "mechanism.translation_cells",
                             "mechanism.scale_range", "mechanism.rotation_deg", "seed")


@functools.lru_cache(maxsize=1024)
def in_demonstrators_place(config):
    """``config`` with the observer's head at its defaults (``scene.gaze``, ``scene.head_yaw_deg``).  The values,
    the demonstrations, the self view and the held-out sets are all made in the demonstrator's place, where every
    head fixates the objects (:meth:`replication.sim.geometry.Robot.camera_axes_local`), so they cannot depend on how the
    head watches from elsewhere: the readings and the multiverse's specifications that differ only there share
    their entries."""
    from replication.config import SceneConfig

    default = SceneConfig()
    if (config.scene.gaze, config.scene.head_yaw_deg) == (default.gaze, default.head_yaw_deg):
        return config
    return config.replace(scene={"gaze": default.gaze, "head_yaw_deg": default.head_yaw_deg})


def _values_and_demonstrations(spec) -> list[tuple[str, object]]:
    return [("values", None), ("demonstrations", spec.seed)]


def _run_inputs(spec: RunSpec) -> list[tuple[str, object]]:
    return [("values", None), ("demonstrations", spec.seed), ("self-view", spec.seed)]


def _view_runs(ctx: StageContext) -> dict[str, RunResult]:
    """Figs. 5-6: the base seed's run at each placement, with the triangle kept along the learning curve."""
    specs = [(ctx.config, RunSpec(placement, ctx.config.evaluation.first_seed, snapshots=True)) for _, placement in
             FIGURE_PLACEMENTS]
    results = ctx.compute("view-run", specs, "Figs. 5-6")
    return {key: result for (key, _), result in zip(FIGURE_PLACEMENTS, results, strict=True)}


def _rendered_checks(ctx: StageContext) -> dict[str, RenderedCheck]:
    view_runs = ctx.result("view-runs")
    calls = [(ctx.config, RenderedCheckSpec(placement, ctx.config.evaluation.first_seed, tuple(view_runs[key].phi_px.tolist())))
             for key, placement in FIGURE_PLACEMENTS]
    results = ctx.compute("rendered-check", calls, "rendered check")
    return {key: check for (key, _), check in zip(FIGURE_PLACEMENTS, results, strict=True)}


def _ablation(ctx: StageContext) -> sweeps.Ablation:
    """Every ablation variant at the control and the Figs. 5-6 placements, ``evaluation.ablation_seeds`` seeds
    each; a one-at-a-time variant that is the default itself is left out."""
    config = ctx.config
    plain = sweeps.variant_config(config, {})
    variants = {name: change for name, change in sweeps.ablation_variants().items()
                if sweeps.is_grid_variant(name) or sweeps.variant_config(config, change) != plain}
    calls, labels = [], []
    for name, change in variants.items():
        variant = sweeps.variant_config(config, change)
        for key, placement in sweeps.CONTROL_AND_FIGURES:
            for seed in config.evaluation.ablation_seed_range:
                calls.append((variant, RunSpec(placement, seed)))
                labels.append((name, key))
    results = ctx.compute("view-run", calls, "ablation")
    return sweeps.Ablation(list(variants), [(n, k, r) for (n, k), r in zip(labels, results, strict=True)])


def _sweep(ctx: StageContext) -> sweeps.Sweep:
    """Every placement of both series (Figs. 7-8), ``evaluation.seeds`` seeds each, under both readings."""
    return _runs_at(ctx, sweeps.sweep_placements(ctx.config), sweeps.readings(ctx.config), "sweep")


def _map(ctx: StageContext) -> sweeps.Sweep:
    """The success map beyond the paper: the default reading on a grid of placements."""
    return _runs_at(ctx, sweeps.map_placements(ctx.config), {"default": ctx.config}, "success map")


def _runs_at(ctx: StageContext, placements, configs: dict, desc: str) -> sweeps.Sweep:
    seeds = ctx.config.evaluation.seed_range
    calls = [(config, RunSpec(p, s)) for config in configs.values() for _, p in placements for s in seeds]
    results = iter(ctx.compute("view-run", calls, desc))
    return sweeps.Sweep(placements, {name: [[next(results) for _ in seeds] for _ in placements] for name in configs})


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
                "paper-literal": {"coords": "normalised", "beta": 0.01}}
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


def _values_and_heldout(ctx: StageContext, config) -> tuple[value.Values, dict]:
    """The values of ``config`` and the held-out set of each learning seed, by seed."""
    seeds = ctx.config.evaluation.seed_range
    sets = ctx.compute("held-out", [(config, seed) for seed in seeds], "held-out sets")
    return ctx.compute("values", [(config, None)])[0], dict(zip(seeds, sets, strict=True))


def _judged_placements(sweep: sweeps.Sweep) -> tuple[list, list]:
    """Where the learned T is put to use: every placement of the sweep, then the Figs. 5-6 placements where the
    sweep leaves them out (series ``figure``)."""
    swept = {placement for _, placement in sweep.placements}
    return list(sweep.placements), [p for _, p in FIGURE_PLACEMENTS if p not in swept]


def _recognition(ctx: StageContext) -> dict[tuple, recognition.Recognition]:
    """Every sweep run's learned T (and the identity and the oracle affine) on its seed's held-out set, and at
    the Figs. 5-6 placements too where the sweep leaves them out (series ``figure``)."""
    sweep, out, seeds = ctx.result("sweep"), {}, ctx.config.evaluation.seed_range
    _, extra = _judged_placements(sweep)
    for name, config in sweeps.readings(ctx.config).items():
        values, heldout = _values_and_heldout(ctx, config)
        placed = list(zip(sweep.placements, sweep.runs[name], strict=True))
        if extra:
            runs_extra = ctx.compute("view-run", [(config, RunSpec(p, s)) for p in extra for s in seeds],
                                     "Figs. 5-6 placements")
            placed += [(("figure", p), runs_extra[i * len(seeds):(i + 1) * len(seeds)]) for i, p in enumerate(extra)]
        for (series, placement), runs_here in placed:
            for run in runs_here:
                out[name, series, placement, run.spec.seed] = recognition.recognise(config, values,
                                                                                    heldout[run.spec.seed], run)
    return out


def _imitation(ctx: StageContext) -> dict[tuple, recognition.Imitation]:
    """Fig. 8 by use: composer episodes imitating held-out demonstrations at every placement of the sweep and at
    the Figs. 5-6 placements, under both readings, with every seed's T; keyed by (reading, series, placement,
    seed)."""
    swept, extra = _judged_placements(ctx.result("sweep"))
    placed = swept + [("figure", placement) for placement in extra]
    keys, calls = [], []
    for name, config in sweeps.readings(ctx.config).items():
        for series, placement in placed:
            for seed in ctx.config.evaluation.seed_range:
                keys.append((name, series, placement, seed))
                calls.append((config, recognition.ImitationSpec(placement, seed)))
    return dict(zip(keys, ctx.compute("imitation", calls, "imitation episodes"), strict=True))


def _imitation_policies(ctx: StageContext) -> dict[tuple, recognition.Imitation]:
    """The check of decision 23: every imitation policy at the control, where the identity (like the oracle
    homography everywhere) is the exact map, with every seed; keyed by (policy, seed)."""
    keys, calls = [], []
    for policy in recognition.POLICIES:
        config = ctx.config.replace(evaluation={"imitation_policy": policy})
        for seed in ctx.config.evaluation.seed_range:
            keys.append((policy, seed))
            calls.append((config, recognition.ImitationSpec(SELF, seed)))
    return dict(zip(keys, ctx.compute("imitation", calls, "imitation policies"), strict=True))


def _convergence(ctx: StageContext) -> pd.DataFrame:
    """The convergence study (decision 12): the default reading at the placements the paper claims success at,
    with ``evaluation.convergence_demos`` demonstrations and each of ``evaluation.convergence_betas``; the
    triangle error along the way, one row per placement, beta, seed and checkpoint."""
    e = ctx.config.evaluation
    placed = sweeps.sweep_placements(ctx.config)
    claimed = [p for p, keep in zip(placed, claims.covered(placed, ("success",)), strict=True) if keep]
    calls, keys = [], []
    for beta in e.convergence_betas:
        config = ctx.config.replace(view={"demos": e.convergence_demos, "eval_every": e.convergence_every,
                                          "beta": beta})
        for series, placement in claimed:
            for seed in e.seed_range:
                calls.append((config, RunSpec(placement, seed)))
                keys.append({"series": series, "back_m": placement.back, "right_m": placement.right,
                             "angle_deg": placement.angle_deg, "beta": beta, "seed": seed})
    results = ctx.compute("view-run", calls, "convergence")
    rows = [{**key, "demos": int(d), "rms_cells": float(r)} for key, run in zip(keys, results, strict=True)
            for d, r in zip(run.curve.demos, run.curve.rms_cells, strict=True)]
    return pd.DataFrame(rows)


def _multiverse(ctx: StageContext) -> pd.DataFrame:
    """The multiverse of silent choices (:mod:`replication.experiments.multiverse`): per specification, placement of
    Fig. 8 that a claim covers, and seed (``evaluation.multiverse_seeds``), the triangle test and the imitation."""
    placed = sweeps.sweep_placements(ctx.config)
    claimed = [p for p, keep in zip(placed, claims.covered(placed), strict=True) if keep]
    return multiverse.run(ctx.compute, ctx.config, claimed)


#: The readings of the error budget (decision 20): the default under both views (decision 19).
BUDGET_READINGS = ("default", sweeps.FOOTNOTE)


def _budgets(ctx: StageContext) -> dict[tuple, tuple[RunResult, mechanism.Budget]]:
    """Decision 20 at every sweep placement and seed, under both views of the default reading: each run with its
    budget; keyed by (reading, series, placement, seed)."""
    sweep, configs = ctx.result("sweep"), sweeps.readings(ctx.config)
    keys, calls, runs = [], [], []
    for name in (n for n in BUDGET_READINGS if n in configs):
        for (series, placement), placed in zip(sweep.placements, sweep.runs[name], strict=True):
            for run in placed:
                keys.append((name, series, placement, run.spec.seed))
                calls.append((configs[name], mechanism.BudgetSpec(placement, run.spec.seed)))
                runs.append(run)
    budgets = ctx.compute("budget", calls, "error budget")
    return {key: (run, budget) for key, run, budget in zip(keys, runs, budgets, strict=True)}


def _robustness(ctx: StageContext) -> dict[tuple, tuple[RunResult, recognition.Recognition]]:
    """Learning with noisy or lost observations at the Figs. 5-6 placements, and what it then recognises."""
    e, out = ctx.config.evaluation, {}
    conditions = [("noise", 0.0, 0.0)] + [("noise", x, 0.0) for x in e.noise_levels] + [("drop", 0.0, x)
                                                                                       for x in e.drop_levels]
    for name, base in sweeps.readings(ctx.config, views=False).items():
        values, heldout = _values_and_heldout(ctx, base)
        keys, calls = [], []
        for kind, noise, drop in conditions:
            config = base.replace(perception={"noise_cells": noise, "drop_fraction": drop})
            for label, placement in FIGURE_PLACEMENTS:
                for seed in e.seed_range:
                    keys.append((name, kind, noise, drop, label, seed))
                    calls.append((config, RunSpec(placement, seed)))
        for key, run in zip(keys, ctx.compute("view-run", calls, f"robustness ({name})"), strict=True):
            out[key] = (run, recognition.recognise(base, values, heldout[run.spec.seed], run))
    return out


STAGES: dict[str, Stage] = {stage.name: stage for stage in (
    Stage("values", value.learn_robot_values, reads=("scene", "value", "seed"), result=value.Values,
          canonical=in_demonstrators_place),
    Stage("demonstrations", demonstrations.demonstration_set,
          reads=("scene", "value", "view.demos", "view.demonstrations", "view.speed_ratio", "view.start_region", "seed"),
          needs=("values",), result=demonstrations.DemonstrationSet, params=int, canonical=in_demonstrators_place),
    Stage("self-view", runs.self_view_of_set, reads=("scene",), needs=("values", "demonstrations"),
          result=runs.SelfViewOfSet, params=int, inputs=lambda seed: [("values", None), ("demonstrations", seed)],
          given_params=False, canonical=in_demonstrators_place),
    Stage("view-run", runs.run_on_inputs, reads=RUN_READS, needs=("values", "demonstrations", "self-view"),
          result=RunResult, params=RunSpec, inputs=_run_inputs,
          renders=lambda config: config.perception.mode == "rendered"),
    Stage("rendered-check", rendered.rendered_check,
          reads=("scene", "perception", "view.triangle_frames", "evaluation.rendered_check_demos",
                 "evaluation.success_rms_cells", "evaluation.goal_dilation", "evaluation.area_ratio_range"),
          needs=("values", "demonstrations"), result=RenderedCheck, params=RenderedCheckSpec,
          inputs=_values_and_demonstrations, renders=lambda config: True),
    Stage("viewer-frames", scene_views.viewer_frames, reads=("scene", "perception", "seed"),
          result=scene_views.ViewerFrames, renders=lambda config: True),
    Stage("held-out", recognition.heldout_demonstrations,
          reads=("scene", "value", "view.demonstrations", "view.speed_ratio", "view.start_region",
                 "evaluation.heldout_seed", "evaluation.heldout_demos", "seed"),
          needs=("values",), result=demonstrations.DemonstrationSet, params=int, canonical=in_demonstrators_place),
    Stage("imitation", recognition.imitate,
          reads=("scene", "perception", "value.gamma", "evaluation.imitation_demos", "evaluation.imitation_steps",
                 "evaluation.imitation_policy"),
          needs=("values", "held-out", "view-run"), result=recognition.Imitation, params=recognition.ImitationSpec,
          inputs=lambda spec: [("values", None), ("held-out", spec.seed), ("view-run", RunSpec(spec.placement, spec.seed))],
          renders=lambda config: True),
    Stage("objective", mechanism.objective_landscape, reads=LANDSCAPE_READS, needs=("values", "demonstrations"),
          result=mechanism.ObjectiveResult, params=mechanism.ObjectiveSpec, inputs=_values_and_demonstrations),
    Stage("budget", mechanism.error_budget,
          reads=J_READS + ("mechanism.budget_evaluations", "mechanism.budget_simplex", "mechanism.segment_points"),
          needs=("values", "demonstrations", "view-run"), result=mechanism.Budget, params=mechanism.BudgetSpec,
          inputs=lambda spec: [("values", None), ("demonstrations", spec.seed),
                               ("view-run", RunSpec(spec.placement, spec.seed))]),
    Stage("objective-at", mechanism.objective_at, reads=J_READS, needs=("values", "demonstrations"),
          result=dict[str, mechanism.Marker], params=mechanism.MapsSpec, inputs=_values_and_demonstrations),
    Stage("scene", lambda ctx: scene_views.scene_table(ctx.config), reads=("scene",)),
    Stage("values-summary", lambda ctx: summaries.values_summary(ctx.config, ctx.result("values")),
          reads=("value.gamma",), needs=("values",)),
    Stage("view-runs", _view_runs, reads=("evaluation.first_seed",), needs=("view-run",)),
    Stage("rendered-checks", _rendered_checks, reads=("evaluation.first_seed",), needs=("view-runs", "rendered-check")),
    Stage("view-summary", lambda ctx: summaries.view_summary(ctx.result("view-runs"), ctx.result("rendered-checks")),
          needs=("view-runs", "rendered-checks")),
    Stage("ablation", _ablation, reads=("evaluation.ablation_seeds", "evaluation.first_seed", "evaluation.ablation_demos"),
          needs=("view-run",)),
    Stage("ablation-summary", lambda ctx: summaries.ablation_summary(ctx.result("ablation")), needs=("ablation",)),
    Stage("sweep", _sweep, reads=("evaluation.seeds", "evaluation.first_seed", "evaluation.parallel_right", "evaluation.parallel_back",
                                  "evaluation.angles"), needs=("view-run",)),
    Stage("sweep-summary", lambda ctx: summaries.sweep_summary(ctx.config, ctx.result("sweep")),
          reads=("evaluation.bootstrap", "seed"), needs=("sweep",)),
    Stage("map", _map, reads=("evaluation.seeds", "evaluation.first_seed", "evaluation.map_back", "evaluation.map_right",
                              "evaluation.map_angles", "evaluation.map_distance"), needs=("view-run",)),
    Stage("map-summary", lambda ctx: summaries.sweep_summary(ctx.config, ctx.result("map"), "bootstrap-map"),
          reads=("evaluation.bootstrap", "seed"), needs=("map",)),
    Stage("objectives", _objectives, reads=("mechanism.seeds",), needs=("objective",)),
    Stage("objective-variants", _objective_variants, reads=("mechanism.seeds", "mechanism.demos"),
          needs=("objective",)),
    Stage("learned-markers", _learned_markers, reads=("mechanism.seeds", "view.coords", "view.beta"),
          needs=("view-run", "objective-at")),
    Stage("selection", _selection, reads=("mechanism.seeds", "mechanism.coords_candidates",
                                          "mechanism.beta_candidates"),
          needs=("objectives", "view-run", "objective-at")),
    Stage("recognition", _recognition, reads=("evaluation.seeds", "evaluation.first_seed",), needs=("sweep", "values", "held-out", "view-run")),
    Stage("imitations", _imitation, reads=("evaluation.seeds", "evaluation.first_seed",), needs=("imitation", "sweep")),
    Stage("convergence", _convergence, reads=("evaluation.seeds", "evaluation.first_seed", "evaluation.convergence_demos",
                                              "evaluation.convergence_every", "evaluation.convergence_betas",
                                              "evaluation.parallel_right", "evaluation.parallel_back",
                                              "evaluation.angles"), needs=("view-run",)),
    Stage("archived-convergence", lambda ctx: archived_convergence.read_archived()),
    Stage("archived-multiverse", lambda ctx: archived_multiverse.read_archived()),
    Stage("multiverse", _multiverse, reads=("evaluation.first_seed", "evaluation.multiverse_seeds",
                                            "evaluation.multiverse_demos", "evaluation.multiverse_betas",
                                            "evaluation.multiverse_coords", "evaluation.imitation_bound",
                                            "evaluation.parallel_right", "evaluation.parallel_back",
                                            "evaluation.angles"), needs=("view-run", "imitation")),
    Stage("visibility", lambda ctx: visibility.visibility_table(ctx.config)),
    Stage("visibility-summary", lambda ctx: summaries.visibility_summary(ctx.result("sweep").table()),
          needs=("sweep",)),
    Stage("budgets", _budgets, needs=("sweep", "budget")),
    Stage("budget-tables", lambda ctx: summaries.budget_tables(ctx.result("budgets")), needs=("budgets",)),
    Stage("imitation-policies", _imitation_policies, reads=("evaluation.seeds", "evaluation.first_seed",), needs=("imitation",)),
    Stage("imitation-tables", lambda ctx: summaries.imitation_tables(ctx.config, ctx.result("imitations"),
                                                                     ctx.result("imitation-policies")),
          reads=("evaluation.imitation_steps", "evaluation.imitation_bound", "evaluation.imitation_policy"),
          needs=("imitations", "imitation-policies")),
    Stage("threshold-tables", lambda ctx: claims.threshold_tables(ctx.config, ctx.result("sweep").table()),
          reads=("evaluation.threshold_cells", "evaluation.relative_thresholds", "evaluation.success_rms_cells"),
          needs=("sweep",)),
    Stage("robustness", _robustness, reads=("evaluation.seeds", "evaluation.first_seed", "evaluation.noise_levels", "evaluation.drop_levels"),
          needs=("view-run", "values", "held-out")),
    Stage("purpose-tables", lambda ctx: summaries.purpose_tables(
        ctx.config, ctx.result("recognition"), ctx.result("robustness")),
          reads=("evaluation.bootstrap", "seed"), needs=("recognition", "robustness")),
    Stage("mechanism-summaries", lambda ctx: summaries.mechanism_summaries(ctx.result("mechanism-tables")),
          needs=("mechanism-tables",)),
    Stage("findings-values", lambda ctx: findings_values.values_findings(
        ctx.config, ctx.result("values"), ctx.result("values-summary")), needs=("values", "values-summary")),
    Stage("findings-view", lambda ctx: findings_view.view_findings(
        ctx.config, ctx.result("ablation"), ctx.result("ablation-summary")), needs=("ablation", "ablation-summary")),
    Stage("findings-sweeps", lambda ctx: findings_sweeps.sweeps_findings(ctx.config, ctx.result("sweep")),
          needs=("sweep",)),
    Stage("findings-map", lambda ctx: findings_map.map_findings(ctx.result("map-summary")), needs=("map-summary",)),
    Stage("findings-readings", lambda ctx: findings_mechanism.readings_findings(ctx.config, ctx.result("selection")),
          needs=("selection",)),
    Stage("findings-mechanism", lambda ctx: findings_mechanism.mechanism_findings(
        ctx.config, ctx.result("mechanism-summaries"), ctx.result("selection")),
          needs=("mechanism-summaries", "selection")),
    Stage("findings-purpose", lambda ctx: findings_purpose.purpose_findings(
        ctx.config, ctx.result("purpose-tables"), ctx.result("imitation-tables").summary, ctx.result("view-runs")),
          needs=("purpose-tables", "imitation-tables", "view-runs")),
    Stage("findings-budget", lambda ctx: findings_budget.why_findings(
        ctx.result("visibility"), ctx.result("visibility-summary"), ctx.result("budget-tables")),
          needs=("visibility", "visibility-summary", "budget-tables")),
    Stage("findings-multiverse", lambda ctx: findings_multiverse.multiverse_findings(ctx.result("archived-multiverse")),
          needs=("archived-multiverse",)),
    Stage("findings-convergence", lambda ctx: findings_budget.convergence_findings(ctx.result("archived-convergence")),
          needs=("archived-convergence",)),
    Stage("mechanism-tables", lambda ctx: summaries.mechanism_tables(
        ctx.result("objectives"), ctx.result("learned-markers"), ctx.result("objective-variants")),
          needs=("objectives", "learned-markers", "objective-variants")),
)}


def figure_stage(module) -> Stage:
    """A figure script (``figures/figN_*.py``) as a stage: it needs its ``NEEDS`` and runs its ``make(ctx)``."""
    name = module.__name__.rsplit(".", 1)[-1]
    return Stage(name, module.make, needs=tuple(module.NEEDS))


def graph_markdown(stages: dict[str, Stage] | None = None) -> str:
    """The stage graph as ``docs/architecture.md`` lists it (a test holds the two together): one line per stage,
    cached or not, what it needs and which configuration fields it reads."""
    lines = []
    for stage in (stages or STAGES).values():
        kind = "cached, per call" if stage.cached else "once per build"
        needs = ", ".join(f"`{n}`" for n in stage.needs) or "nothing"
        reads = ", ".join(f"`{r}`" for r in stage.reads) or "no field"
        lines.append(f"- `{stage.name}` ({kind}): needs {needs}; reads {reads}.")
    return "\n".join(lines)
