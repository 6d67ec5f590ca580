"""The demonstrator's behaviour and what the observer sees of it (Sec. II-A, III-B).

A demonstration: the demonstrator's palm starts at a random reachable
position, then the demonstrator reaches one of the objects with the greedy
policy of its own learned values, until it touches the object.  The palm's
path is resampled into frames spaced ``speed_ratio`` times the observer's own
step at each place (decision 10, :class:`OwnSteps`), counted back from the
touch so the last frame is the touch.  What the observer sees of the frames is
:func:`replication.model.perception.perceive_frames`.

The evaluation trajectory: the palm moves to the three objects one by one,
in straight lines (the triangle of Sec. III-B).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np

from replication.config import Config
from replication.model.value import ACTIONS, CellMDP, Values, greedy_path
from replication.seeding import stage_rng
from replication.sim.geometry import Scene

#: Joint-space samples per greedy step when measuring the path's length in the world.
_DENSE = 12


class OwnSteps:
    """The observer's own one-step palm moves at each of its states, in the world and in its own view.

    The demonstrator's speed is measured against them (decision 10): at a
    place and in a direction u, the observer's own step is the progress of its
    best-aligned move in its own view, max_a (d_a . u) in pixels.  Frames spaced
    ``speed_ratio`` such steps apart make the demonstrator's palm move, per
    frame and in the true self view, as far as the child's own palm would in
    one step there: rho = ``speed_ratio``.
    """

    def __init__(self, config: Config, observer_mdp: CellMDP):
        robot = Scene(config.scene).self_view
        self.robot, self.mdp = robot, observer_mdp
        q0 = np.where(observer_mdp.reachable[:, None], observer_mdp.q_ref, 0.0)
        q1 = q0[:, None] + observer_mdp.step_rad * ACTIONS[None]
        lim = robot.joint_limits
        self.valid = np.all((q1 >= lim[:, 0]) & (q1 <= lim[:, 1]), axis=-1) & observer_mdp.reachable[:, None]
        self.world = (robot.palm_position(q1) - robot.palm_position(q0)[:, None])[..., :2]
        uv0, _ = robot.palm_pixels(q0)
        uv1, _ = robot.palm_pixels(q1)
        self.pixels = uv1 - uv0[:, None]
        self.median_world = float(np.median(np.linalg.norm(self.world, axis=-1)[self.valid]))

    def _progress(self, vectors: np.ndarray, states: np.ndarray, direction: np.ndarray) -> np.ndarray:
        unit = direction / np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-12)
        s = np.maximum(states, 0)
        known = (states >= 0) & self.mdp.reachable[s]
        progress = np.where(self.valid[s], np.einsum("nad,nd->na", vectors[s], unit), -np.inf).max(axis=1)
        return np.where(known & (progress > 0), progress, np.nan)

    def state_of(self, palm: np.ndarray) -> np.ndarray:
        uv, _ = self.robot.camera.project_sphere(palm, self.robot.palm_radius)
        return self.mdp.grid.hash(uv)

    def world_step(self, palm: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """World length (m) along ``direction`` (world xy) that the palm at ``palm`` travels while its image in
        the self view moves as far as the observer's own best-aligned step there (median where unknown)."""
        eps = 1e-4
        unit = direction / np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-12)
        ahead = palm + eps * np.c_[unit, np.zeros(len(unit))]
        uv0, _ = self.robot.camera.project_sphere(palm, self.robot.palm_radius)
        uv1, _ = self.robot.camera.project_sphere(ahead, self.robot.palm_radius)
        px_per_m = np.linalg.norm(uv1 - uv0, axis=-1) / eps
        progress_px = self._progress(self.pixels, self.mdp.grid.hash(uv0), uv1 - uv0)
        step = progress_px / px_per_m
        return np.where(np.isfinite(step), step, self.median_world)

    def rho(self, truth: np.ndarray, segment: np.ndarray) -> np.ndarray:
        """Per-frame displacement in the self view over the observer's own step there (px / px), where defined."""
        same = np.diff(segment) == 0
        move = np.diff(truth, axis=0)
        own = self._progress(self.pixels, self.mdp.grid.hash(truth[:-1]), move)
        ratio = np.linalg.norm(move, axis=-1) / own
        return ratio[same & np.isfinite(ratio)]


def _dense_path(q_path: np.ndarray) -> np.ndarray:
    t = np.linspace(0, 1, _DENSE, endpoint=False)
    segments = q_path[:-1, None] + t[None, :, None] * np.diff(q_path, axis=0)[:, None]  # (m, _DENSE, 2)
    return np.concatenate([segments.reshape(-1, 2), q_path[-1:]])


def resample_paths(robot, q_paths: list[np.ndarray], steps: OwnSteps, speed_ratio: float) -> list[np.ndarray]:
    """Frames along joint-space polylines, counted back from each end (the touch), each ``speed_ratio``
    of the observer's own step at that place and in that direction (decision 10)."""
    dense = [_dense_path(q) for q in q_paths]
    lengths = np.array([len(d) for d in dense])
    palm = robot.palm_position(np.concatenate(dense))
    tangent = np.concatenate([np.gradient(p[:, :2], axis=0) for p in np.split(palm, np.cumsum(lengths)[:-1])])
    spacing = speed_ratio * steps.world_step(palm, tangent)
    frames = []
    for d, p, w in zip(dense, np.split(palm, np.cumsum(lengths)[:-1]), np.split(spacing, np.cumsum(lengths)[:-1]),
                       strict=True):
        arc = np.r_[0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=-1))]
        targets = [arc[-1]]
        while (a := targets[-1] - float(np.interp(targets[-1], arc, w))) >= 0:
            targets.append(a)
        targets = np.array(targets[::-1])
        frames.append(np.stack([np.interp(targets, arc, d[:, j]) for j in range(2)], -1))
    return frames


def generate_demonstrations(config: Config, demo_mdp: CellMDP, demo_values: np.ndarray, observer_mdp: CellMDP,
                            n: int, rng: np.random.Generator) -> tuple[list[np.ndarray], np.ndarray]:
    """Joint-angle frames of ``n`` demonstrations and the object each one reaches."""
    scene = Scene(config.scene)
    steps = OwnSteps(config, observer_mdp)
    if config.view.start_region == "observer":
        # start where the observer, standing in the demonstrator's place, could reach too
        cells = steps.state_of(demo_mdp.palm_ref)
        common = demo_mdp.reachable & (cells >= 0) & observer_mdp.reachable[np.maximum(cells, 0)]
    else:
        common = demo_mdp.reachable
    starts = []
    for k in range(len(demo_mdp.object_names)):
        starts.append(np.flatnonzero(common & (demo_values[k] > 0) & ~demo_mdp.goals[k]))
        if starts[k].size == 0:
            raise ValueError(f"object {demo_mdp.object_names[k]!r} cannot be reached from any start "
                             f"(view.start_region={config.view.start_region!r}): check scene.object_xy")
    drawn = []
    for _ in range(n):
        k = int(rng.integers(len(demo_mdp.object_names)))
        drawn.append((k, int(rng.choice(starts[k]))))
    # A demonstration is a function of its object and start: greedy paths and their frames are computed once for
    # each pair drawn (a few hundred), not once per demonstration.
    unique = list(dict.fromkeys(drawn))
    paths = [demo_mdp.q_ref[greedy_path(demo_mdp, demo_values[k], demo_mdp.goals[k], start)] for k, start in unique]
    frames = dict(zip(unique, resample_paths(scene.demonstrator, paths, steps, config.view.speed_ratio), strict=True))
    return [frames[pair] for pair in drawn], np.array([k for k, _ in drawn], int)


@dataclass(frozen=True)
class DemonstrationSet:
    """The demonstrator's joint angles over a set of demonstrations: demonstration d is ``q[starts[d]:starts[d + 1]]``,
    its last frame the touch of object ``objects[d]``.  They do not depend on where the observer stands."""

    q: Annotated[np.ndarray, "f", ("frames", 2)]  # (n_frames, 2)
    starts: Annotated[np.ndarray, "iu", ("demos+1",)]  # (n_demos + 1,)
    objects: Annotated[np.ndarray, "iu", ("demos",)]  # (n_demos,)

    @classmethod
    def from_paths(cls, paths: list[np.ndarray], objects: np.ndarray) -> DemonstrationSet:
        starts = np.r_[0, np.cumsum([len(p) for p in paths])].astype(np.int64)
        q = np.concatenate(paths) if paths else np.zeros((0, 2))
        return cls(q, starts, np.asarray(objects, np.int64))

    def __len__(self) -> int:
        return len(self.objects)

    def head(self, n: int) -> DemonstrationSet:
        """The first ``n`` demonstrations."""
        n = min(n, len(self))
        return DemonstrationSet(self.q[: self.starts[n]], self.starts[: n + 1], self.objects[:n])

    def then(self, other: DemonstrationSet) -> DemonstrationSet:
        """These demonstrations followed by ``other``'s."""
        return DemonstrationSet(np.concatenate([self.q, other.q]), np.r_[self.starts, self.starts[-1] + other.starts[1:]],
                                np.r_[self.objects, other.objects])


def like_me_demonstrations(config: Config, values: Values, n: int,
                           rng: np.random.Generator) -> tuple[list[np.ndarray], np.ndarray]:
    """A control: the demonstrator's palm follows the observer's own greedy paths, mapped through the true geometry.

    Each demonstration starts at a random state of the observer's own values and goes, one frame per step of the
    observer's own greedy policy, to its goal: the palm centre is put where the observer's own palm would be
    (the reference pose of each cell), by the demonstrator's inverse kinematics. So rho = 1 and, in the true view
    of self, every frame climbs the observer's own values: the best case for the TD objective.
    """
    mdp, learned = values.observer.mdp, values.observer.learned.values
    demonstrator = Scene(config.scene).demonstrator
    q_demo, reach = demonstrator.inverse_kinematics(np.where(mdp.reachable[:, None], mdp.palm_ref, np.nan))
    usable = []
    for k, goal in enumerate(mdp.goals):
        starts = [s for s in np.flatnonzero(mdp.reachable & (learned[k] > 0) & ~goal)
                  if reach[greedy_path(mdp, learned[k], goal, int(s))].all()]
        if not starts:
            raise ValueError(f"object {mdp.object_names[k]!r}: no like-me start the demonstrator can follow")
        usable.append(np.array(starts))
    paths, objects = [], np.empty(n, int)
    for i in range(n):
        k = int(rng.integers(len(mdp.object_names)))
        path = greedy_path(mdp, learned[k], mdp.goals[k], int(rng.choice(usable[k])))
        paths.append(q_demo[path])
        objects[i] = k
    return paths, objects


def demonstration_set(config: Config, values: Values, seed: int) -> DemonstrationSet:
    """Seed ``seed``'s ``view.demos`` demonstrations (``view.demonstrations``), drawn from their own Generator.

    With ``view.demonstrations == "own"`` the demonstrator reaches with the greedy policy of its own values from
    starts in ``view.start_region``; with ``"like_me"`` its palm follows the observer's own greedy paths, a
    control.  The Generator is derived from ``config.seed``, the stage name and ``seed``.

    Parameters
    ----------
    config : Config
        The configuration; ``view.demos``, ``view.demonstrations``, ``view.start_region`` and
        ``view.speed_ratio`` choose the demonstrations.
    values : Values
        Both robots' learned values: the demonstrator's drive its greedy reaches, the observer's give its own
        steps (and, for ``"like_me"``, its paths).
    seed : int
        The demonstration set's seed.

    Returns
    -------
    DemonstrationSet
        The demonstrator's joint angles (rad) over the set, each demonstration ending in the touch of its object.

    Raises
    ------
    ValueError
        If an object cannot be reached from any start (``"own"``) or has no like-me start the demonstrator can
        follow (``"like_me"``).
    RuntimeError
        If a greedy path stalls because the values have not converged.
    """
    rng = stage_rng(config, "demonstrations", seed)
    if config.view.demonstrations == "like_me":
        paths, objects = like_me_demonstrations(config, values, config.view.demos, rng)
    else:
        paths, objects = generate_demonstrations(config, values.demonstrator.mdp, values.demonstrator.learned.values,
                                                 values.observer.mdp, config.view.demos, rng)
    return DemonstrationSet.from_paths(paths, objects)


def triangle(config: Config) -> np.ndarray:
    """Demonstrator joint angles along straight lines through the three objects and back (Sec. III-B)."""
    scene = Scene(config.scene)
    robot = scene.demonstrator
    corners = np.array([[*o.position[:2], robot.arm_z] for o in scene.objects])
    n = config.view.triangle_frames
    t = np.linspace(0, 1, n, endpoint=False)[:, None]
    points = np.concatenate([corners[i] + t * (corners[(i + 1) % 3] - corners[i]) for i in range(3)] + [corners[:1]])
    q, ok = robot.inverse_kinematics(points)
    if not ok.all():
        raise ValueError("scene.object_xy: the evaluation triangle leaves the demonstrator's reach")
    return q


def triangle_vertices(config: Config) -> np.ndarray:
    """Frame indices of the triangle's corners (red, green, blue)."""
    n = config.view.triangle_frames
    return np.array([0, n, 2 * n])
