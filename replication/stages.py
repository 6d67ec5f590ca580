"""The stages of the replication, declared once (:class:`replication.pipeline.Stage`), in the order data flows.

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

from replication import demonstrations, rendered, runs, scene_views, summaries, sweeps, value
from replication.pipeline import Stage, StageContext
from replication.results import RenderedCheck, RenderedCheckSpec, RunResult, RunSpec

#: What one view-estimation run reads beyond the values and demonstrations it is given.
RUN_READS = ("scene", "perception", "value.gamma", "view", "evaluation.success_rms_cells",
             "evaluation.goal_dilation")


def _values_and_demonstrations(spec: RunSpec | RenderedCheckSpec) -> list[tuple[str, object]]:
    return [("values", None), ("demonstrations", spec.seed)]


def _view_runs(ctx: StageContext) -> dict[str, RunResult]:
    """Figs. 5-6: the base seed's run at each placement, with the triangle kept along the learning curve."""
    specs = [(ctx.config, RunSpec(placement, ctx.config.seed, snapshots=True)) for _, placement in
             sweeps.FIGURE_PLACEMENTS]
    results = ctx.compute("view-run", specs, "Figs. 5-6")
    return {key: result for (key, _), result in zip(sweeps.FIGURE_PLACEMENTS, results, strict=True)}


def _rendered_checks(ctx: StageContext) -> dict[str, RenderedCheck]:
    view_runs = ctx.result("view-runs")
    calls = [(ctx.config, RenderedCheckSpec(placement, ctx.config.seed, tuple(view_runs[key].phi.tolist())))
             for key, placement in sweeps.FIGURE_PLACEMENTS]
    results = ctx.compute("rendered-check", calls, "rendered check")
    return {key: check for (key, _), check in zip(sweeps.FIGURE_PLACEMENTS, results, strict=True)}


def _ablation(ctx: StageContext) -> sweeps.Ablation:
    """Every ablation variant at the Fig. 5 and 6 placements, ``evaluation.ablation_seeds`` seeds each."""
    config = ctx.config
    variants = sweeps.ablation_variants()
    calls, labels = [], []
    for name, change in variants.items():
        variant = sweeps.variant_config(config, change)
        for key, placement in sweeps.FIGURE_PLACEMENTS:
            for seed in range(config.evaluation.ablation_seeds):
                calls.append((variant, RunSpec(placement, seed)))
                labels.append((name, key))
    results = ctx.compute("view-run", calls, "ablation")
    return sweeps.Ablation(list(variants), [(n, k, r) for (n, k), r in zip(labels, results, strict=True)])


def _sweep(ctx: StageContext) -> sweeps.Sweep:
    """Every placement of both series (Figs. 7-8), ``evaluation.seeds`` seeds each."""
    config = ctx.config
    placements = sweeps.sweep_placements(config)
    seeds = range(config.evaluation.seeds)
    results = ctx.compute("view-run", [(config, RunSpec(p, s)) for _, p in placements for s in seeds], "sweep")
    n = len(seeds)
    return sweeps.Sweep(placements, [results[i * n:(i + 1) * n] for i in range(len(placements))])


STAGES: dict[str, Stage] = {stage.name: stage for stage in (
    Stage("values", value.learn_robot_values, reads=("scene", "value", "seed"), result=value.Values),
    Stage("demonstrations", demonstrations.demonstration_set,
          reads=("scene", "value", "view.demos", "view.speed_ratio", "view.start_region", "seed"),
          needs=("values",), result=demonstrations.DemonstrationSet, params=int),
    Stage("view-run", runs.run_view_estimation, reads=RUN_READS, needs=("values", "demonstrations"),
          result=RunResult, params=RunSpec, inputs=_values_and_demonstrations),
    Stage("rendered-check", rendered.rendered_check,
          reads=("scene", "perception", "view.coords", "view.triangle_frames", "evaluation.rendered_check_demos",
                 "evaluation.success_rms_cells", "evaluation.goal_dilation"),
          needs=("values", "demonstrations"), result=RenderedCheck, params=RenderedCheckSpec,
          inputs=_values_and_demonstrations),
    Stage("viewer-frames", scene_views.viewer_frames, reads=("scene", "perception", "seed"),
          result=scene_views.ViewerFrames),
    Stage("scene", lambda ctx: scene_views.scene_table(ctx.config), reads=("scene",)),
    Stage("values-summary", lambda ctx: summaries.values_summary(ctx.config, ctx.result("values")),
          reads=("value.gamma",), needs=("values",)),
    Stage("view-runs", _view_runs, reads=("seed",), needs=("view-run",)),
    Stage("rendered-checks", _rendered_checks, reads=("seed",), needs=("view-runs", "rendered-check")),
    Stage("view-summary", lambda ctx: summaries.view_summary(ctx.result("view-runs"), ctx.result("rendered-checks")),
          needs=("view-runs", "rendered-checks")),
    Stage("ablation", _ablation, reads=("evaluation.ablation_seeds", "evaluation.ablation_demos"),
          needs=("view-run",)),
    Stage("ablation-summary", lambda ctx: summaries.ablation_summary(ctx.result("ablation")), needs=("ablation",)),
    Stage("sweep", _sweep, reads=("evaluation.seeds", "evaluation.parallel_right", "evaluation.parallel_back",
                                  "evaluation.angles"), needs=("view-run",)),
    Stage("sweep-summary", lambda ctx: summaries.sweep_summary(ctx.config, ctx.result("sweep")),
          reads=("evaluation.bootstrap", "seed"), needs=("sweep",)),
)}


def figure_stage(module) -> Stage:
    """A figure script (``figures/figN_*.py``) as a stage: it needs its ``NEEDS`` and runs its ``make(ctx)``."""
    name = module.__name__.rsplit(".", 1)[-1]
    return Stage(name, module.make, needs=tuple(module.NEEDS))
