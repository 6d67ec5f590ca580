"""The cached stages every study calls, keyed by what they read: both robots' values (Sec. II-B), a seed's
demonstration set and its self view, one view-estimation run with its triangle test (Sec. II-C to II-E), the
rendered check and Fig. 3's frames, the held-out sets and imitation episodes, J's landscape, the error budget and J
at given maps.  Stages made in the demonstrator's place are keyed with the observer's head at its defaults
(:func:`in_demonstrators_place`).
"""

from __future__ import annotations

import functools

from replication.engine.pipeline import Stage, StageContext
from replication.experiments import (
    mechanism,
    recognition,
    rendered,
    runs,
    scene_views,
    sweeps,
)
from replication.experiments.results import RenderedCheck, RenderedCheckSpec, RunResult, RunSpec
from replication.model import demonstrations, value
from replication.sim.geometry import FIGURE_PLACEMENTS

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


def at_place_and_seed(spec) -> tuple:
    """The locality of a stage's calls (``Stage.locality``): its placement and seed, so that the runs and episodes
    that perceive one set from one place go to the workers in a row and find it projected
    (:func:`replication.model.perception.perceive_frames` keeps a process's projections)."""
    p = spec.placement
    return p.angle_deg, p.back, p.right, spec.seed


def _run_inputs(spec: RunSpec) -> list[tuple[str, object]]:
    return [("values", None), ("demonstrations", spec.seed), ("self-view", spec.seed)]


def values_and_heldout(ctx: StageContext, config) -> tuple[value.Values, dict]:
    """The values of ``config`` and the held-out set of each learning seed, by seed."""
    seeds = ctx.config.evaluation.seed_range
    sets = ctx.compute("held-out", [(config, seed) for seed in seeds], "held-out sets")
    return ctx.compute("values", [(config, None)])[0], dict(zip(seeds, sets, strict=True))


def judged_placements(sweep: sweeps.Sweep) -> tuple[list, list]:
    """Where the learned T is put to use: every placement of the sweep, then the Figs. 5-6 placements where the
    sweep leaves them out (series ``figure``)."""
    swept = {placement for _, placement in sweep.placements}
    return list(sweep.placements), [p for _, p in FIGURE_PLACEMENTS if p not in swept]


def at_use_placements(ctx, stage: str, spec, what: str) -> dict:
    """A cached stage where the learned T is put to use (:func:`judged_placements`), under every reading, with every
    seed: ``spec(reading, series, placement, seed)`` gives each call's parameters; keyed by (reading, series,
    placement, seed)."""
    swept, extra = judged_placements(ctx.result("sweep"))
    placed = swept + [("figure", placement) for placement in extra]
    keys, calls = [], []
    for name, config in sweeps.readings(ctx.config).items():
        for series, placement in placed:
            for seed in ctx.config.evaluation.seed_range:
                keys.append((name, series, placement, seed))
                calls.append((config, spec(name, series, placement, seed)))
    return dict(zip(keys, ctx.compute(stage, calls, what), strict=True))


#: The report section this study fills.
SECTION = None  # no section of its own: every study calls these
STAGES = (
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
          renders=lambda config: config.perception.mode == "rendered", locality=at_place_and_seed),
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
          renders=lambda config: True, locality=at_place_and_seed),
    Stage("objective", mechanism.objective_landscape, reads=LANDSCAPE_READS, needs=("values", "demonstrations"),
          result=mechanism.ObjectiveResult, params=mechanism.ObjectiveSpec, inputs=_values_and_demonstrations),
    Stage("budget", mechanism.error_budget,
          reads=J_READS + ("mechanism.budget_evaluations", "mechanism.budget_simplex", "mechanism.segment_points"),
          needs=("values", "demonstrations", "view-run"), result=mechanism.Budget, params=mechanism.BudgetSpec,
          inputs=lambda spec: [("values", None), ("demonstrations", spec.seed),
                               ("view-run", RunSpec(spec.placement, spec.seed))], locality=at_place_and_seed),
    Stage("objective-at", mechanism.objective_at, reads=J_READS, needs=("values", "demonstrations"),
          result=dict[str, mechanism.Marker], params=mechanism.MapsSpec, inputs=_values_and_demonstrations),
)
