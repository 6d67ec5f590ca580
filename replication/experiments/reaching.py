"""A kinematic twin of the observer's composer :class:`~replication.sim.tasks.ReachTask` episode, for imitation.

An imitation episode (:func:`replication.experiments.recognition.reach`) is a composer episode of the
``ReachTask``: each step, ``before_step`` sets the joint angles to q + ``step_rad`` * action, clipped to the joint
limits, and calls ``forward``; the physics steps once (one physics step per control step); and the episode ends
with reward 1 when the palm touches the target (:func:`replication.sim.tasks.touching`:
``mujoco.mj_geomDistance`` <= 0).  The arm has no actuators, its joints turn about vertical axes, and their
velocity is set to zero with every pose, so the physics step leaves the joint angles where ``before_step`` put
them (gravity has no moment about a vertical axis; a pose clipped to a limit lies on it, not beyond): the episode
is kinematic.  Composer's own work around that (observation buffers, hooks, a full ``mj_forward`` and
``mj_step``) costs about 1.7 ms a step, most of an episode's time.

:class:`KinematicReach` repeats the episode without composer: the same clipped pose arithmetic, written into one
bare ``mujoco.MjData`` of the composer task's compiled model, ``mj_kinematics`` (which computes the geom poses
that ``mj_forward`` computes), and the same ``mj_geomDistance`` call as ``touching``.  With the twin, the numpy
policy's look-ahead is most of an episode's time; the ``fast`` engine runs it compiled
(:mod:`replication.experiments.fastreach`) and the twin's touch, and records the path from the poses in numpy as
the reference does.  Composer with the numpy policy stays the definition of the episode: every build runs a fixed
sample of its episodes through it as well (:data:`COMPOSER_SAMPLE_EVERY`, :func:`check_agrees`), so a
disagreement of the twin or of the compiled policy fails the build, in the touch, the step count or the path
beyond :data:`PATH_ATOL_PX`; ``tests/test_reaching.py`` compares every episode of the tiny configuration's
imitation and functional stages and a seeded random set of starts, bit for bit.
"""

from __future__ import annotations

import weakref

import numpy as np

from replication.experiments import fastreach

#: Every this many-th episode of an ``imitate`` or ``functional_imitation`` call, counting from its first in the
#: order the call runs them (map by map, demonstration by demonstration), is also run by the reference (the numpy
#: policy and composer) and compared with the ``fast`` engine's (:func:`check_agrees`).  A composer episode costs
#: about 25 fast ones, so one in twenty keeps the check near half the fast episodes' own time (one in ten made it
#: the larger part of the stage), while every call, however few its episodes, checks at least its first; a build of
#: the full run compares over 2,000 episodes this way.  Every episode of the tiny configuration is compared in
#: tests/test_reaching.py, and every episode of the quick run was compared once by hand (at issue 30: 5,176,
#: none differed).
COMPOSER_SAMPLE_EVERY = 20

#: The largest difference, in pixels, between the fast (or twin) engine's and composer's palm paths that counts as agreement
#: (the paths are expected to agree bit for bit; the tests check both).
PATH_ATOL_PX = 1e-9


class TwinDisagrees(RuntimeError):
    """The kinematic twin (or the compiled policy) and composer disagree on an episode: its touch, its step count or
    its path."""


class KinematicReach:
    """The composer ``ReachTask``'s step and touch, on one bare ``mujoco.MjData`` of its compiled model.

    Parameters
    ----------
    task : ReachTask
        The composer task whose episode this repeats.
    physics : dm_control.mjcf.Physics
        The physics of the task's environment (only its compiled model and element ids are read).
    """

    def __init__(self, task, physics):
        import mujoco  # here, not at import: a build that renders nothing imports this module under any MUJOCO_GL

        self._mujoco = mujoco
        self.model = physics.model.ptr
        self.data = mujoco.MjData(self.model)
        self.qpos_address = np.asarray(physics.bind(task.robot.joints).qposadr, int)
        self.palm = int(physics.bind(task.robot.palm).element_id)
        self.target = int(physics.bind(task.props[task.target].geom).element_id)
        self.step_rad = task.step_rad
        self.limits = task.geometry.joint_limits
        self.arrays = fastreach.robot_arrays(task.geometry)
        self._fromto = np.zeros(6)

    def step(self, q: np.ndarray, action: np.ndarray) -> np.ndarray:
        """``ReachTask.before_step``'s pose: ``q`` + ``step_rad`` * ``action``, clipped to the joint limits."""
        return np.clip(q + self.step_rad * np.asarray(action, float), self.limits[:, 0], self.limits[:, 1])

    def touching(self, q: np.ndarray) -> bool:
        """:func:`replication.sim.tasks.touching` of the palm and the target at joint angles ``q``."""
        self.data.qpos[self.qpos_address] = q
        self._mujoco.mj_kinematics(self.model, self.data)
        distance = self._mujoco.mj_geomDistance(self.model, self.data, self.palm, self.target, 1.0, self._fromto)
        return bool(distance <= 0.0)

    def first_touch(self, poses: np.ndarray) -> tuple[int, bool]:
        """The steps of an episode through ``poses`` (row t: the pose after t steps) that ends at its first touch
        (:meth:`touching`, tested from row 1 on, as the episode tests each pose it steps to), and whether it
        touched; ``len(poses) - 1`` steps where no pose touches."""
        for t in range(1, len(poses)):
            if self.touching(poses[t]):
                return t, True
        return len(poses) - 1, False


_TWINS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def twin_of(task, env) -> KinematicReach:
    """The :class:`KinematicReach` of ``task`` in ``env``, built once per task."""
    twin = _TWINS.get(task)
    if twin is None:
        twin = _TWINS[task] = KinematicReach(task, env.physics)
    return twin


def check_agrees(episode, reference, where: str, engine: str = "fast") -> None:
    """Raise :class:`TwinDisagrees`, naming the episode ``where`` and what differs, unless the ``engine``'s episode
    and composer's (``reference``: the numpy policy and composer) have the same touch, the same step count and paths
    within :data:`PATH_ATOL_PX`."""
    differs = []
    if episode.touched != reference.touched:
        differs.append(f"touched {episode.touched} ({engine}) != {reference.touched} (composer)")
    if episode.steps != reference.steps:
        differs.append(f"steps {episode.steps} ({engine}) != {reference.steps} (composer)")
    elif not np.allclose(episode.path, reference.path, rtol=0.0, atol=PATH_ATOL_PX, equal_nan=True):
        gap = np.abs(np.asarray(episode.path) - np.asarray(reference.path))
        differs.append(f"path differs by up to {np.nanmax(gap):.3g} px (tolerance {PATH_ATOL_PX:g} px)")
    if differs:
        raise TwinDisagrees(f"the {engine} engine disagrees with composer on {where}: {'; '.join(differs)}")


def random_starts(config, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` joint poses of the observer for test and timing episodes: uniform within the joint limits, every
    fourth on a limit (a joint, or both, clipped to one end)."""
    from replication.sim.geometry import Scene

    limits = Scene(config.scene).self_view.joint_limits
    q = rng.uniform(limits[:, 0], limits[:, 1], size=(n, 2))
    edge = np.arange(n) % 4 == 3
    side = rng.integers(0, 3, size=n)  # 0: shoulder, 1: elbow, 2: both
    end = rng.integers(0, 2, size=(n, 2))
    for j in range(2):
        on = edge & ((side == j) | (side == 2))
        q[on, j] = limits[j, end[on, j]]
    return q
