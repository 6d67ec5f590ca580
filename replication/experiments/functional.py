"""Beyond the paper: imitation that sees the view (decisions 24, 25), with every map the criteria are checked on.

Decision 22 asks of an imitation episode only that the observer, starting where T maps the demonstration's start,
names the demonstrated object and touches it.  Two things make that test blind to the view: a start that T maps
outside the observer's reach fails the episode however good T is elsewhere (the oracle affine fails that way), and
naming one of three well-separated objects and reaching it says little about where T puts the path.  Here every
episode is run once more, under decision 25:

* the observer starts from the *reachable pose nearest* to where T maps the demonstration's start (nearest in the
  self view, in cells: :func:`nearest_reachable`), so that a reach limit is not scored as a view error; where the
  mapped start is reachable, that is the start decision 22 uses, and the episode is the same;
* it succeeds when it names and touches the demonstrated object and its palm's path stays within ``d`` cells of the
  true self-view path of the demonstration (:func:`path_excursion`: the largest distance from a point of the
  imitated path to the nearest point of the true one).  ``d`` is calibrated on the oracle homography only
  (:func:`replication.studies.validity.calibrate_d`).

The maps (:data:`MAPS`), each as a map of pixels: the identity, the learned T, the oracle affine and the oracle
homography of the run's triangle (:func:`replication.experiments.recognition.maps_of`); the region affine (the
affine that gives the run's region-affine estimate of the triangle); J's minimiser (the lower of the error budget's
two searches, decision 20, where the budget was computed); and the *collapsed* map, the oracle affine followed by
the projection onto the true triangle's principal axis, a map whose triangle is the collapsed baseline of decision
21.  Each map's episodes under decision 22 as registered are recorded too, so that its validity check (decision 24)
reads the same episodes.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Annotated

import numpy as np

from replication.config import Config, SceneConfig
from replication.experiments.baselines import fit_affine
from replication.experiments.recognition import (
    RULES,
    apply_map,
    checked_reach,
    maps_of,
    named_objects,
    reach_environment,
)
from replication.experiments.results import RunResult
from replication.model.demonstrations import DemonstrationSet
from replication.model.perception import perceive_frames
from replication.model.value import Values
from replication.sim.geometry import Placement, Scene

#: The maps every episode is imitated with: the learned T and the baselines of the validity check (decision 24).
MAPS = ("identity", "learned", "oracle_affine", "oracle_homography", "region_affine", "minimiser", "collapsed")

#: The joint grid searched for the nearest reachable pose: points per joint in the coarse pass, and in the fine
#: pass around the coarse pass's best (two coarse steps either side).
GRID_POINTS = (121, 41)


@dataclass(frozen=True)
class FunctionalSpec:
    """Where the observer stands, which learning seed's T, and whether J's minimiser is among the maps (it is only
    where the error budget was computed)."""

    placement: Placement
    seed: int
    minimiser: bool = False
    maps: tuple[str, ...] = MAPS  # the maps imitated with (those that can be formed)


@dataclass(frozen=True)
class Functional:
    """Each imitated demonstration under each map, by decision 22 as registered and by decision 25."""

    demonstrated: Annotated[np.ndarray, "iu", ("n",)]  # (n,) the object shown
    named: dict[str, Annotated[np.ndarray, "iu", ("n",)]]  # map -> (n,) the object named (-1: none)
    registered: dict[str, Annotated[np.ndarray, "b", ("n",)]]  # map -> (n,) decision 22's success
    reachable: dict[str, Annotated[np.ndarray, "b", ("n",)]]  # map -> (n,) the mapped start is within reach
    touched: dict[str, Annotated[np.ndarray, "b", ("n",)]]  # map -> (n,) from the nearest reachable start: touched the demonstrated object
    start_shift_cells: dict[str, Annotated[np.ndarray, "f", ("n",)]]  # map -> (n,) mapped start to the start used (NaN: never seen)
    excursion_cells: dict[str, Annotated[np.ndarray, "f", ("n",)]]  # map -> (n,) path_excursion (NaN: no episode)


def map_set(run: RunResult, budget=None) -> dict[str, np.ndarray]:
    """The maps of :data:`MAPS` that can be formed for ``run`` (and its error ``budget``, for J's minimiser)."""
    maps = maps_of(run, ("identity", "learned", "oracle_affine", "oracle_homography"))
    tri = run.triangle
    region = tri.estimates.get("region_affine")
    if region is not None:
        ok = np.all(np.isfinite(region), axis=1) & np.all(np.isfinite(tri.observed), axis=1)
        if ok.sum() >= 4:
            maps["region_affine"] = fit_affine(tri.observed[ok], region[ok])
    if budget is not None and budget.seen:
        best = min((budget.from_learned, budget.from_region), key=lambda m: m.end.j)
        maps["minimiser"] = np.asarray(best.end.phi_px, float)
    if "oracle_affine" in maps:
        seen = tri.visible & np.all(np.isfinite(tri.truth), axis=-1)
        maps["collapsed"] = collapsed_map(maps["oracle_affine"], tri.truth[seen])
    return {name: maps[name] for name in MAPS if name in maps}


def collapsed_map(phi: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """The affine ``phi`` followed by the orthogonal projection onto the principal axis of ``truth`` through its
    centroid (the collapsed baseline of decision 21, as a map): x -> c + v v^T (A x + b - c)."""
    centre = truth.mean(axis=0)
    _, _, vt = np.linalg.svd(truth - centre, full_matrices=False)
    project = np.outer(vt[0], vt[0])
    linear, offset = np.asarray(phi, float).reshape(2, 3)[:, :2], np.asarray(phi, float).reshape(2, 3)[:, 2]
    a = project @ linear
    b = centre + project @ (offset - centre)
    return np.r_[a[0], b[0], a[1], b[1]]


@functools.lru_cache(maxsize=8)
def _pose_grid(scene: SceneConfig) -> tuple[np.ndarray, np.ndarray]:
    robot = Scene(scene).self_view
    (s0, s1), (e0, e1) = robot.joint_limits
    q = np.stack(np.meshgrid(np.linspace(s0, s1, GRID_POINTS[0]), np.linspace(e0, e1, GRID_POINTS[0]),
                             indexing="ij"), axis=-1).reshape(-1, 2)
    return q, robot.palm_pixels(q)[0]


def nearest_reachable(scene: SceneConfig, target_px: np.ndarray, cell_px: np.ndarray) -> np.ndarray:
    """The joint angles within the joint limits whose palm, in the observer's own view, is nearest ``target_px``
    (in cells): the best of a coarse grid over the joint box, refined on a fine grid two coarse steps around it."""
    robot = Scene(scene).self_view
    q, uv = _pose_grid(scene)
    best = q[np.nanargmin(np.linalg.norm((uv - target_px) / cell_px, axis=1))]
    limits = robot.joint_limits
    step = (limits[:, 1] - limits[:, 0]) / (GRID_POINTS[0] - 1)
    axes = [np.clip(np.linspace(best[j] - 2 * step[j], best[j] + 2 * step[j], GRID_POINTS[1]), *limits[j])
            for j in range(2)]
    fine = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 2)
    fine_uv = robot.palm_pixels(fine)[0]
    return fine[np.nanargmin(np.linalg.norm((fine_uv - target_px) / cell_px, axis=1))]


def path_excursion(path: np.ndarray, truth: np.ndarray, cell: np.ndarray) -> float:
    """Decision 25: the largest distance, in cells, from a point of the imitated ``path`` to the nearest point of
    the ``truth`` path (NaN where either is empty)."""
    if not len(path) or not len(truth):
        return float("nan")
    return float(np.linalg.norm((path[:, None] - truth[None]) / cell, axis=-1).min(axis=1).max())


def functional_imitation(config: Config, values: Values, heldout: DemonstrationSet, run: RunResult,
                         *budget_and_spec) -> Functional:
    """Composer episodes with every map of :func:`map_set`: from the mapped start where it is reachable (decision
    22 and 25 alike), else from the nearest reachable pose (decision 25 only).  ``budget_and_spec``: the run's
    error budget where ``spec.minimiser``, then the :class:`FunctionalSpec`.  Each episode is run by the compiled
    policy and composer's kinematic twin, and a fixed sample by the reference (the numpy policy and composer) as well
    (:func:`~replication.experiments.recognition.checked_reach`): a disagreement raises
    :class:`~replication.experiments.reaching.TwinDisagrees`."""
    *budget, spec = budget_and_spec
    mdp, learned = values.observer.mdp, values.observer.learned.values
    robot = Scene(config.scene).self_view
    camera = robot.camera
    demos = heldout.head(config.evaluation.imitation_demos)
    frames = perceive_frames(config, spec.placement, demos)
    cell = mdp.grid.cell_px
    n = len(demos)
    out = {key: {} for key in ("named", "registered", "reachable", "touched", "shift", "excursion")}
    maps = {name: phi for name, phi in map_set(run, budget[0] if budget else None).items() if name in spec.maps}
    episodes = 0
    for name, phi in maps.items():
        named = named_objects(values, frames, phi, RULES[0])[:, -1]
        registered, reachable, touched = np.zeros(n, bool), np.zeros(n, bool), np.zeros(n, bool)
        shift, excursion = np.full(n, np.nan), np.full(n, np.nan)
        for d in range(n):
            a, b = frames.starts[d], frames.starts[d + 1]
            seen = np.flatnonzero(frames.visible[a:b])
            if not seen.size:
                continue
            start_px = apply_map(phi, frames.observed[a + seen[0]][None])[0]
            if not np.all(np.isfinite(start_px)):  # a homography can send a point to infinity: no start
                continue
            q_start, ok = robot.inverse_kinematics(camera.backproject_to_plane(start_px[None], robot.arm_z))
            reachable[d] = bool(ok[0])
            q = q_start[0] if ok[0] else nearest_reachable(config.scene, start_px, cell)
            shift[d] = float(np.linalg.norm((robot.palm_pixels(q[None])[0][0] - start_px) / cell))
            k = named[d]
            if k < 0:
                continue
            task, env = reach_environment(config.scene, mdp.object_names[k], mdp.step_rad)
            where = f"functional imitation at {spec.placement}, seed {spec.seed}, map {name}, demonstration {d}"
            episode = checked_reach(episodes, where, env, task, mdp, learned[k], q, config.evaluation.imitation_steps,
                                    config.evaluation.imitation_policy)
            episodes += 1
            right = bool(episode.touched and k == demos.objects[d])
            registered[d], touched[d] = right and reachable[d], right
            excursion[d] = path_excursion(episode.path, frames.truth[a:b][frames.truth_visible[a:b]], cell)
        out["named"][name], out["registered"][name], out["reachable"][name] = named, registered, reachable
        out["touched"][name], out["shift"][name], out["excursion"][name] = touched, shift, excursion
    return Functional(demos.objects, out["named"], out["registered"], out["reachable"], out["touched"],
                      out["shift"], out["excursion"])
