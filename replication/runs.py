"""One view-estimation run (Sec. III-B, Figs. 5-8): learn T from a demonstration set, then take the triangle test.

The observer at ``spec.placement`` watches the seed's demonstrations,
learns T by eq. (7) from the identity (:func:`replication.view.learn`, the
compiled engine unless told otherwise), and the final T, the learning curve
and the baselines are scored on the evaluation triangle
(:mod:`replication.metrics`, :mod:`replication.baselines`).
"""

from __future__ import annotations

import time

import numpy as np

from replication.baselines import baseline_estimates, region_affine
from replication.config import Config
from replication.demonstrations import DemonstrationSet, OwnSteps, triangle
from replication.metrics import goal_regions, score_triangle
from replication.perception import perceive_frames
from replication.results import LearningCurve, RunResult, RunSpec, Triangle
from replication.sim.geometry import denormalise, normalise
from replication.value import Values
from replication.view import IDENTITY, ValueLandscape, apply_affine, learn


def curve_rows(n_demos: int, eval_every: int) -> np.ndarray:
    """The demonstrations after which the learning curve is recorded: every ``eval_every``, and the last."""
    ends = np.arange(eval_every, n_demos + 1, eval_every)
    return ends if ends.size and ends[-1] == n_demos else np.r_[ends, n_demos].astype(int)


def run_view_estimation(config: Config, values: Values, demos: DemonstrationSet, spec: RunSpec,
                        engine: str = "fast") -> RunResult:
    """One view-estimation run: perception, learning of T, the triangle test and the baselines."""
    start = time.perf_counter()
    obs_mdp, obs_values = values.observer.mdp, values.observer.learned
    frames = perceive_frames(config, spec.placement, demos)
    tri = perceive_frames(config, spec.placement, DemonstrationSet.from_paths([triangle(config)], [-1]))
    w, h = config.scene.image_width, config.scene.image_height
    normalised = config.view.coords == "normalised"

    def to_t(uv: np.ndarray) -> np.ndarray:
        return normalise(uv, w, h) if normalised else np.asarray(uv, float)

    def to_px(x: np.ndarray) -> np.ndarray:
        return denormalise(x, w, h) if normalised else x

    landscape = ValueLandscape(obs_mdp.grid, obs_values.values, obs_mdp.goals, config.value.gamma, config.view.coords)
    # T starts at the identity (Sec. III-B), which is the same map in either coordinate system
    trace = learn(landscape, config.view, to_t(frames.observed), frames.visible, frames.starts, frames.objects,
                  IDENTITY, engine)
    regions = goal_regions(obs_mdp, config.evaluation.goal_dilation)
    tri_obs = to_t(tri.observed)

    def score(estimate: np.ndarray):
        return score_triangle(config, obs_mdp, estimate, tri.truth, tri.visible, regions)

    ends = curve_rows(len(demos), config.view.eval_every)
    phis = np.concatenate([IDENTITY[None], trace.phis[ends - 1]])
    counted, steps = np.cumsum(trace.counted), np.cumsum(trace.steps)
    block_means = [np.nan] + [float(np.nanmean(block)) if np.isfinite(block).any() else np.nan
                              for block in np.split(trace.mean_abs_td, ends[:-1])]
    estimates = [to_px(apply_affine(p, tri_obs)) for p in phis]
    scores = [score(e) for e in estimates]
    curve = LearningCurve(
        demos=np.r_[0, counted[ends - 1]], td_steps=np.r_[0, steps[ends - 1]], mean_abs_td=np.array(block_means),
        rms_px=np.array([s.rms_px for s in scores]), rms_cells=np.array([s.rms_cells for s in scores]),
        max_cells=np.array([s.max_cells for s in scores]),
        vertices_in_goal=np.array([s.vertices_in_goal for s in scores]), phi=phis)
    phi = trace.phis[-1] if len(demos) else IDENTITY.copy()
    methods = {"td": to_px(apply_affine(phi, tri_obs)), **baseline_estimates(config, tri)}
    phi_region = region_affine(config, frames)
    region_est = to_px(apply_affine(phi_region, tri_obs)) if phi_region is not None and normalised else None
    rho = OwnSteps(config, obs_mdp).rho(frames.truth, frames.segment)
    return RunResult(
        spec=spec, perception=config.perception.mode, phi=phi, demos=int(counted[-1]) if len(demos) else 0,
        td_steps=int(steps[-1]) if len(demos) else 0, scores={name: score(e) for name, e in methods.items()},
        curve=curve, triangle=Triangle(tri.observed, tri.truth, tri.visible, methods),
        transit=np.array(estimates) if spec.snapshots else None,
        rho_median=float(np.median(rho)), rho_iqr=(float(np.percentile(rho, 25)), float(np.percentile(rho, 75))),
        region_affine_rms_cells=score(region_est).rms_cells if region_est is not None else float("nan"),
        visible_fraction_demos=float(frames.visible.mean()), frames_per_demo=float(len(frames.q) / max(len(demos), 1)),
        seconds=time.perf_counter() - start)

