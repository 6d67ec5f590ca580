"""One view-estimation run (Sec. III-B, Figs. 5-8): learn T from a demonstration set, then take the triangle test.

The observer at ``spec.placement`` watches the seed's demonstrations,
learns T by eq. (7) from the identity (:func:`replication.model.view.learn`, the
compiled engine unless told otherwise), and the final T, the learning curve
and the baselines are scored on the evaluation triangle
(:mod:`replication.experiments.metrics`, :mod:`replication.experiments.baselines`).
What does not depend on the seed (the triangle as seen from the placement, the baselines fitted to it, the goal
regions) is made once per process and shared (:func:`evaluation_triangle`); every curve row and method is scored
in one pass (:func:`replication.experiments.metrics.score_triangles`), bit for bit as one by one.
"""

from __future__ import annotations

import dataclasses
import functools
import statistics
import time
import types
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from replication.config import Config, PerceptionConfig, SceneConfig
from replication.experiments.baselines import baseline_estimates, region_affine
from replication.experiments.metrics import score_triangles, shared_goal_regions
from replication.experiments.results import METHODS, LearningCurve, RunResult, RunSpec, Triangle
from replication.model.demonstrations import DemonstrationSet, OwnSteps, triangle
from replication.model.perception import Frames, SelfView, perceive_frames, self_view
from replication.model.value import Values
from replication.model.view import IDENTITY, Coordinates, ValueLandscape, apply_affine, learn
from replication.seeding import stage_rng
from replication.sim.geometry import Placement, denormalise, normalise


def curve_rows(n_demos: int, eval_every: int) -> np.ndarray:
    """The demonstrations after which the learning curve is recorded: every ``eval_every``, and the last."""
    ends = np.arange(eval_every, n_demos + 1, eval_every)
    if n_demos == 0 or (ends.size and ends[-1] == n_demos):
        return ends
    return np.r_[ends, n_demos].astype(int)


def learner_coordinates(config: Config, frames: Frames) -> tuple[Coordinates, int]:
    """T's coordinates (``view.coords``), and how many demonstrations the observer watches to fix them.

    Standardised coordinates use only what the observer has seen: the mean and covariance of the palm positions
    it saw in the first ``view.standardise_demos`` demonstrations, which it watches without learning.  If those
    do not span a region (fewer than three positions, or all on a line), it watches twice as many, and so on; if
    no demonstration would, it watches them all and T stays the identity.
    """
    w, h = config.scene.image_width, config.scene.image_height
    if config.view.coords == "normalised":
        return Coordinates.normalised(w, h), 0
    if config.view.coords == "pixels":
        return Coordinates.pixels(), 0
    n, k = len(frames.objects), config.view.standardise_demos
    while True:
        k = min(k, n)
        seen = frames.observed[:frames.starts[k]][frames.visible[:frames.starts[k]]]
        if len(seen) >= 3 and np.linalg.eigvalsh(np.cov(seen.T)).min() > 1e-9:
            return Coordinates.standardised(seen), k
        if k == n:
            return Coordinates.pixels(), n
        k *= 2


@dataclass(frozen=True)
class SelfViewOfSet:
    """What a run needs of its demonstration set that does not depend on where the observer stands: the true
    self view of every frame, and rho, the demonstrator's per-frame travel over the observer's own step there."""

    view: SelfView
    rho_median: float
    rho_iqr: tuple[float, float]


def self_view_of_set(config: Config, values: Values, demos: DemonstrationSet) -> SelfViewOfSet:
    truth = self_view(config, demos)
    segment = np.repeat(np.arange(len(demos)), np.diff(demos.starts))
    rho = OwnSteps(config, values.observer.mdp).rho(truth.truth, segment)
    return SelfViewOfSet(truth, float(np.median(rho)), (float(np.percentile(rho, 25)), float(np.percentile(rho, 75))))


@dataclass(frozen=True)
class EvaluationTriangle:
    """The evaluation triangle as the observer at one placement sees it, with the baselines that need no learning:
    the same for every seed and demonstration set, so made once per placement (:func:`evaluation_triangle`).
    Every array is read-only; a caller that needs to change one copies it."""

    frames: Frames  # the triangle's frames, observed and in the self view (Sec. III-B)
    baselines: Mapping[str, np.ndarray]  # :func:`replication.experiments.baselines.baseline_estimates`


@functools.lru_cache(maxsize=256)
def evaluation_triangle(scene: SceneConfig, perception: PerceptionConfig, triangle_frames: int,
                        placement: Placement) -> EvaluationTriangle:
    """The triangle of Sec. III-B seen from ``placement`` (:func:`perceive_frames` of
    :func:`replication.model.demonstrations.triangle`) and its baselines (:func:`baseline_estimates`), computed
    once per process for the configuration fields they read (``scene``, ``perception``, ``view.triangle_frames``)
    and the placement, and shared by every run there.

    The computations are given only those fields (anything else they read raises ``AttributeError``), so what is
    shared cannot depend on a field outside the key.
    """
    reads = types.SimpleNamespace(scene=scene, perception=perception,
                                  view=types.SimpleNamespace(triangle_frames=triangle_frames))
    tri = perceive_frames(reads, placement, DemonstrationSet.from_paths([triangle(reads)], [-1]))
    baselines = baseline_estimates(reads, tri)
    for array in (*(getattr(tri, f.name) for f in dataclasses.fields(tri)), *baselines.values()):
        array.setflags(write=False)
    return EvaluationTriangle(tri, types.MappingProxyType(baselines))


def degrade(config: Config, spec: RunSpec, frames: Frames) -> Frames:
    """Beyond the paper: the learner's observations with Gaussian noise of ``perception.noise_cells`` grid cells and
    a share ``perception.drop_fraction`` of frames lost, drawn from the run's own Generator; unchanged at 0.  For
    testing verification only, ``perception.ulp_shift`` moves every observed position that many ulps up."""
    for _ in range(config.perception.ulp_shift):
        frames = dataclasses.replace(frames, observed=np.nextafter(frames.observed, np.inf))
    noise, drop = config.perception.noise_cells, config.perception.drop_fraction
    if noise == 0 and drop == 0:
        return frames
    rng = stage_rng(config, "perception-noise", spec.placement.label, spec.seed)
    cell = np.array([config.scene.image_width, config.scene.image_height]) / config.value.grid
    observed = frames.observed + rng.normal(0.0, noise, frames.observed.shape) * cell if noise else frames.observed
    visible = frames.visible & (rng.random(len(frames.visible)) >= drop) if drop else frames.visible
    return dataclasses.replace(frames, observed=observed, visible=visible)


def run_view_estimation(config: Config, values: Values, demos: DemonstrationSet, spec: RunSpec,
                        truth: SelfViewOfSet | None = None, engine: str = "fast") -> RunResult:
    """One view-estimation run: perception, learning of T, the triangle test and the baselines.

    The observer at ``spec.placement`` perceives the demonstrations (degraded by ``perception.noise_cells`` and
    ``perception.drop_fraction`` where set), learns T by eq. (7) from the identity in ``view.coords``, and the
    final T, the learning curve and the baselines are scored on the evaluation triangle.

    Parameters
    ----------
    config : Config
        The configuration of the run.
    values : Values
        The learned state values of the demonstrator and the observer.
    demos : DemonstrationSet
        The demonstration set the observer watches, in order.
    spec : RunSpec
        Where the observer stands, which demonstration set (seed), and whether to keep the estimated triangle at
        every learning-curve point.
    truth : SelfViewOfSet, optional
        The set's :class:`SelfViewOfSet`; computed here when not given.
    engine : str, optional
        The engine that learns T, ``"fast"`` (the compiled engine, the default) or ``"reference"``.

    Returns
    -------
    RunResult
        The learned T, the triangle test for the TD method and the baselines, and how learning went.

    Raises
    ------
    ValueError
        If ``engine`` is not one of the engines of :func:`replication.model.view.learn`.
    """
    start = time.perf_counter()
    obs_mdp, obs_values = values.observer.mdp, values.observer.learned
    truth = truth or self_view_of_set(config, values, demos)
    frames = degrade(config, spec, perceive_frames(config, spec.placement, demos, truth=truth.view))
    placed = evaluation_triangle(config.scene, config.perception, config.view.triangle_frames, spec.placement)
    tri = placed.frames
    coords, watched = learner_coordinates(config, frames)
    learning = frames.tail(watched)
    landscape = ValueLandscape(obs_mdp.grid, obs_values.values, obs_mdp.goals, config.value.gamma, coords)
    # T starts at the identity (Sec. III-B), which is the same map in every coordinate system
    trace = learn(landscape, config.view, coords.from_pixels(learning.observed), learning.visible, learning.starts,
                  learning.objects, IDENTITY, engine)
    tri_obs = coords.from_pixels(tri.observed)
    n_learning = len(learning.objects)
    ends = curve_rows(n_learning, config.view.eval_every)
    phis = np.concatenate([IDENTITY[None], trace.phis[ends - 1]])
    counted, steps = np.r_[0, np.cumsum(trace.counted)], np.r_[0, np.cumsum(trace.steps)]
    blocks = np.split(trace.mean_abs_td, ends[:-1]) if len(ends) else []
    block_means = [np.nan] + [float(np.nanmean(block)) if np.isfinite(block).any() else np.nan for block in blocks]
    estimates = coords.to_pixels(apply_affine(phis, tri_obs))  # (rows, n, 2): T at each curve row, on the triangle
    phi = trace.phis[-1] if n_learning else IDENTITY.copy()
    phi_region = region_affine(config, frames)  # in normalised coordinates, whatever T's are
    w, h = config.scene.image_width, config.scene.image_height
    region_est = (denormalise(apply_affine(phi_region, normalise(tri.observed, w, h)), w, h)
                  if phi_region is not None else np.full_like(tri.observed, np.nan))
    final = {"td": coords.to_pixels(apply_affine(phi, tri_obs)),
             **{name: e.copy() for name, e in placed.baselines.items()}, "region_affine": region_est}
    methods = {name: final[name] for name in METHODS}
    # the triangle test of every curve row and every method in one pass, each score that of score_triangle
    regions = shared_goal_regions(obs_mdp, config.evaluation.goal_dilation)
    scores = score_triangles(config, obs_mdp, np.concatenate([estimates, np.stack(list(methods.values()))]),
                             tri.truth, tri.visible, regions)
    rows, scores = scores[:len(estimates)], scores[len(estimates):]
    curve = LearningCurve(
        demos=np.r_[0, counted[ends]], td_steps=np.r_[0, steps[ends]], mean_abs_td=np.array(block_means),
        rms_px=np.array([s.rms_px for s in rows]), rms_cells=np.array([s.rms_cells for s in rows]),
        max_cells=np.array([s.max_cells for s in rows]),
        vertices_in_goal=np.array([s.vertices_in_goal for s in rows]), phi=phis)
    return RunResult(
        spec=spec, perception=config.perception.mode, coords=coords, phi=phi, phi_px=coords.phi_in_pixels(phi),
        demos=int(counted[-1]), td_steps=int(steps[-1]), scores=dict(zip(methods, scores, strict=True)),
        curve=curve, triangle=Triangle(tri.observed.copy(), tri.truth.copy(), tri.visible.copy(), methods),
        transit=estimates if spec.snapshots else None,
        rho_median=truth.rho_median, rho_iqr=truth.rho_iqr,
        visible_fraction_demos=float(frames.visible.mean()), frames_per_demo=float(len(frames.q) / max(len(demos), 1)),
        seconds=time.perf_counter() - start)


def run_on_inputs(config: Config, values: Values, demos: DemonstrationSet, truth: SelfViewOfSet,
                  spec: RunSpec) -> RunResult:
    """:func:`run_view_estimation` with the pipeline's order of arguments: the stage's inputs, then its spec."""
    return run_view_estimation(config, values, demos, spec, truth)


def time_split(config: Config, values: Values, demos: DemonstrationSet, spec: RunSpec,
               truth: SelfViewOfSet | None = None, repeats: int = 1, first_sight: bool = False) -> dict[str, float]:
    """How long a view-estimation run takes, and how much of it is the TD loop of eq. (7) (for the benchmark).

    Runs :func:`run_view_estimation` ``repeats`` times (after one run that warms the compiled engine and the
    shared per-placement pieces) and times, inside each run, the compiled loop
    :func:`replication.model.fastview.learn`; the results are the medians.  With ``first_sight`` the process's
    shared perception (:func:`replication.model.perception.perceive_frames`) is emptied before each run, so every
    run projects its set afresh, as the first run of a set at a placement does; otherwise every run after the
    first finds it projected, as the other configurations of a sweep do.

    Returns
    -------
    dict
        ``run_s`` (seconds per run), ``td_s`` (seconds of the TD loop in it), ``ratio`` (``run_s / td_s``),
        ``repeats`` and ``first_sight``.
    """
    from replication.model import fastview, perception

    truth = truth or self_view_of_set(config, values, demos)
    compiled, loops = fastview.learn, []

    def timed(*args):
        start = time.perf_counter()
        try:
            return compiled(*args)
        finally:
            loops.append(time.perf_counter() - start)

    fastview.learn = timed
    try:
        run_view_estimation(config, values, demos, spec, truth)
        loops.clear()
        runs = []
        for _ in range(repeats):
            if first_sight:
                perception.forget_projections()
            start = time.perf_counter()
            run_view_estimation(config, values, demos, spec, truth)
            runs.append(time.perf_counter() - start)
    finally:
        fastview.learn = compiled
    run_s, td_s = statistics.median(runs), statistics.median(loops)
    return {"run_s": run_s, "td_s": td_s, "ratio": run_s / td_s, "repeats": repeats, "first_sight": first_sight}
