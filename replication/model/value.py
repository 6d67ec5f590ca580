"""State values learned by TD: Sec. II-B (eqs. 1-4) and Sec. III-B of the paper.

The state is the palm's position in the robot's own camera image, each
coordinate cut into ``ValueConfig.grid`` slots (Sec. III-B): the hash F_hash
of Sec. II-D.  One value function per object; reward r(s) = 1 in the states
where the palm touches that object and 0 elsewhere; the episode ends there.

Discretised dynamics.  Every reachable cell has one reference arm
configuration: the inverse kinematics of the point on the arm plane seen at
the cell's centre.  An action adds one joint increment (-1, 0 or +1 times
``step_rad`` per joint, no no-op: 8 actions, decision 6) to the reference
configuration; the next state is the cell where the palm then appears.  Moves
that leave the joint limits, the image or the reachable cells are blocked
(the state stays).  Exact dynamic programming (:func:`dynamic_programming`)
on the same dynamics is the reference that TD learning must reach.

Learning.  Episodes start from every reachable cell, every sweep, in a seeded
random order.  Behaviour is epsilon-greedy on a one-step look-ahead through
the dynamics (epsilon decays linearly to 0 over ``explore_sweeps``); each
visited state is updated by eq. (3)-(4).  Learning stops when no value
changes by more than ``tolerance`` in a greedy sweep.

References
----------
Sutton and Barto, *Reinforcement Learning: An Introduction*, ch. 6 (TD(0)).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np

from replication.config import SceneConfig, ValueConfig
from replication.seeding import stage_rng
from replication.sim.geometry import SELF, Robot, palm_object_distance, scene_objects

#: The 8 joint increments: {-1, 0, +1}^2 without the no-op (decision 6).
ACTIONS = np.array([(a, b) for a in (-1, 0, 1) for b in (-1, 0, 1) if (a, b) != (0, 0)], float)


@dataclass(frozen=True)
class StateGrid:
    """F_hash of Sec. II-D: image pixels to one of grid x grid states (the grid spans the whole image)."""

    grid: int
    width: int
    height: int

    @property
    def n_states(self) -> int:
        return self.grid * self.grid

    @property
    def cell_px(self) -> np.ndarray:
        """Cell width and height in pixels."""
        return np.array([self.width, self.height]) / self.grid

    def cell_of(self, uv: np.ndarray) -> np.ndarray:
        """(column, row) of the cell containing each pixel position; may fall outside the grid."""
        return np.floor(np.asarray(uv, float) / self.cell_px).astype(int)

    def hash(self, uv: np.ndarray) -> np.ndarray:
        """F_hash: state index row * grid + column, or -1 outside the image."""
        uv = np.asarray(uv, float)
        finite = np.all(np.isfinite(uv), axis=-1)
        cell = self.cell_of(np.where(finite[..., None], uv, -1.0))
        inside = finite & np.all((cell >= 0) & (cell < self.grid), axis=-1)
        return np.where(inside, cell[..., 1] * self.grid + cell[..., 0], -1)

    def centres_px(self) -> np.ndarray:
        """Pixel position of every cell centre, indexed by state (n_states, 2)."""
        cols, rows = np.meshgrid(np.arange(self.grid), np.arange(self.grid))
        return (np.stack([cols.ravel(), rows.ravel()], -1) + 0.5) * self.cell_px

    def pad(self, values: np.ndarray) -> np.ndarray:
        """Values (..., n_states) as (..., grid + 2, grid + 2) images with a border of zeros."""
        grid = values.reshape(values.shape[:-1] + (self.grid, self.grid))
        return np.pad(grid, [(0, 0)] * (values.ndim - 1) + [(1, 1), (1, 1)])

    def interpolate(self, values: np.ndarray, uv: np.ndarray, padded: np.ndarray | None = None) -> np.ndarray:
        """Eq. (8): V at pixel positions, bilinear between cell centres; 0 beyond the grid.

        ``values`` is indexed by state (n_states,); ``uv`` is (..., 2) in pixels.
        Pass ``padded = self.pad(values)`` to skip the padding in a hot loop.
        """
        padded = self.pad(values) if padded is None else padded
        g = np.asarray(uv, float) / self.cell_px + 0.5  # continuous index into the padded grid
        g = np.clip(np.where(np.isfinite(g), g, -10.0), 0.0, self.grid + 1.0)
        lo = np.minimum(g.astype(int), self.grid)
        w = g - lo
        c0, r0 = lo[..., 0], lo[..., 1]
        wx, wy = w[..., 0], w[..., 1]
        top = padded[r0, c0] + wx * (padded[r0, c0 + 1] - padded[r0, c0])
        bottom = padded[r0 + 1, c0] + wx * (padded[r0 + 1, c0 + 1] - padded[r0 + 1, c0])
        return top + wy * (bottom - top)


@dataclass(frozen=True)
class CellMDP:
    """The discretised reaching dynamics of one robot in its own view (see the module docstring)."""

    grid: StateGrid
    reachable: Annotated[np.ndarray, "b", ("states",)]  # (n_states,) bool
    q_ref: Annotated[np.ndarray, "f", ("states", 2)]  # (n_states, 2) reference joint angles (nan where unreachable)
    palm_ref: Annotated[np.ndarray, "f", ("states", 3)]  # (n_states, 3) reference palm positions in world
    next_state: Annotated[np.ndarray, "iu", ("states", 8)]  # (n_states, 8) int
    goals: Annotated[np.ndarray, "b", ("objects", "states")]  # (n_objects, n_states) bool: the palm touches the object
    step_rad: float
    object_names: tuple[str, ...]

    @property
    def n_states(self) -> int:
        return self.grid.n_states


def joint_step(robot: Robot, grid: StateGrid, step_cells: float) -> float:
    """Joint increment (rad) that moves the palm ``step_cells`` grid cells, median over the visible workspace.

    Decision 6: sized so one step moves the palm about one grid cell.
    """
    lim = robot.joint_limits
    q = np.stack(np.meshgrid(np.linspace(*lim[0], 60), np.linspace(*lim[1], 60)), -1).reshape(-1, 2)
    h = 1e-4
    uv, visible = robot.palm_pixels(q)
    moves = []
    for axis in range(2):
        dq = np.zeros(2)
        dq[axis] = h
        uv2, _ = robot.palm_pixels(q + dq)
        moves.append(np.linalg.norm((uv2 - uv) / grid.cell_px, axis=-1)[visible] / h)
    cells_per_rad = float(np.median(np.concatenate(moves)))
    return step_cells / cells_per_rad


def build_mdp(scene: SceneConfig, value: ValueConfig, scale: float) -> CellMDP:
    """The cell MDP of a robot of ``scale`` standing in the demonstrator's place, seen by its own camera."""
    robot = Robot(scene, scale, SELF)
    grid = StateGrid(value.grid, scene.image_width, scene.image_height)
    centres = grid.centres_px()
    points = robot.camera.backproject_to_plane(centres, robot.arm_z)
    q_ref, ok = robot.inverse_kinematics(points)
    # a cell is a state of the robot when its reference palm is reached and fully seen in that cell
    uv, visible = robot.palm_pixels(q_ref)
    reachable = ok & visible & (grid.hash(uv) == np.arange(grid.n_states))
    q_ref = np.where(reachable[:, None], q_ref, np.nan)
    palm_ref = robot.palm_position(q_ref)
    step = joint_step(robot, grid, value.step_cells)
    lim = robot.joint_limits
    q_next = q_ref[:, None, :] + step * ACTIONS[None]
    within = np.all((q_next >= lim[:, 0]) & (q_next <= lim[:, 1]), axis=-1)
    uv_next, vis_next = robot.palm_pixels(q_next)
    s_next = grid.hash(uv_next)
    valid = reachable[:, None] & within & vis_next & (s_next >= 0)
    valid &= reachable[np.where(s_next >= 0, s_next, 0)]
    next_state = np.where(valid, s_next, np.arange(grid.n_states)[:, None])
    objects = scene_objects(scene)
    goals = np.stack([reachable & (palm_object_distance(palm_ref, robot.palm_radius, o) <= 0) for o in objects])
    return CellMDP(grid, reachable, q_ref, palm_ref, next_state, goals, step, scene.object_names)


def td_error(reward: np.ndarray, v_next: np.ndarray, v: np.ndarray, gamma: float) -> np.ndarray:
    """Eq. (4): Delta V(s_t) = r_t + gamma V(s_{t+1}) - V(s_t)."""
    return reward + gamma * v_next - v


def td_update(v: np.ndarray, delta: np.ndarray, alpha: float) -> np.ndarray:
    """Eq. (3): V(s_t) <- V(s_t) + alpha Delta V(s_t)."""
    return v + alpha * delta


def dynamic_programming(mdp: CellMDP, goal: np.ndarray, gamma: float, tol: float = 1e-12) -> np.ndarray:
    """Exact values of the greedy (optimal) policy on the discretised dynamics: V = r in goal states,
    V(s) = gamma max_a V(next(s, a)) elsewhere (reward r(s) = 1 in the goal, where the episode ends)."""
    v = np.zeros(mdp.n_states)
    while True:
        new = np.where(goal, 1.0, gamma * v[mdp.next_state].max(axis=1))
        new[~mdp.reachable] = 0.0
        if np.max(np.abs(new - v)) < tol:
            return new
        v = new


@dataclass(frozen=True)
class LearnedValues:
    """Three (or one per object) learned value functions and how learning went."""

    values: Annotated[np.ndarray, "f", ("objects", "states")]  # (n_objects, n_states)
    sweeps: Annotated[np.ndarray, "iu", ("objects",)]  # (n_objects,)
    td_updates: Annotated[np.ndarray, "iu", ("objects",)]  # (n_objects,)
    max_change: Annotated[np.ndarray, "f", ("objects",)]  # (n_objects,) largest change in the last sweep


def learn_value(mdp: CellMDP, goal: np.ndarray, config: ValueConfig, rng: np.random.Generator):
    """TD(0) learning of one object's state values (eqs. 3-4) from episodes on the discretised dynamics.

    All episodes of a sweep run side by side; where several are in the same
    state at the same step, one of them (the first in the sweep's random
    order) makes the update, so every update is exactly eq. (3)-(4).
    """
    v = np.zeros(mdp.n_states)
    starts_all = np.flatnonzero(mdp.reachable)  # "from all possible positions of its palm" (Sec. III-B)
    updates = 0
    for sweep in range(config.max_sweeps):
        epsilon = config.epsilon * max(0.0, 1.0 - sweep / config.explore_sweeps)
        before = v.copy()
        states = rng.permutation(starts_all)
        for _ in range(config.max_episode_steps):
            if states.size == 0:
                break
            _, first = np.unique(states, return_index=True)
            s = states[np.sort(first)]
            at_goal = goal[s]
            # terminal: r(s) = 1 and the value after the episode's end is 0
            sg = s[at_goal]
            v[sg] = td_update(v[sg], td_error(1.0, 0.0, v[sg], config.gamma), config.alpha)
            s = s[~at_goal]
            candidates = mdp.next_state[s]  # (n, 8)
            look = v[candidates] + 1e-9 * rng.random(candidates.shape)  # random tie-breaking
            action = np.argmax(look, axis=1)
            explore = rng.random(s.size) < epsilon
            action[explore] = rng.integers(0, ACTIONS.shape[0], explore.sum())
            s_next = candidates[np.arange(s.size), action]
            v[s] = td_update(v[s], td_error(0.0, v[s_next], v[s], config.gamma), config.alpha)
            updates += sg.size + s.size
            states = s_next
        change = float(np.max(np.abs(v - before)))
        if epsilon == 0.0 and change < config.tolerance:
            return v, sweep + 1, updates, change
    return v, config.max_sweeps, updates, change


def learn_values(mdp: CellMDP, config: ValueConfig, rng: np.random.Generator) -> LearnedValues:
    results = [learn_value(mdp, goal, config, rng) for goal in mdp.goals]
    return LearnedValues(np.stack([r[0] for r in results]), np.array([r[1] for r in results]),
                         np.array([r[2] for r in results]), np.array([r[3] for r in results]))


def greedy_path(mdp: CellMDP, values: np.ndarray, goal: np.ndarray, start: int, max_steps: int = 500) -> list[int]:
    """States visited by the greedy policy on ``values`` from ``start`` until the goal (inclusive)."""
    path = [int(start)]
    while not goal[path[-1]]:
        candidates = mdp.next_state[path[-1]]
        nxt = int(candidates[np.argmax(values[candidates])])
        if values[nxt] <= values[path[-1]] or len(path) > max_steps:
            raise RuntimeError(f"greedy path from state {start} stalls at {path[-1]}: values have not converged")
        path.append(nxt)
    return path


@dataclass(frozen=True)
class RobotValues:
    """One robot's discretised dynamics and its learned value functions, in its own view."""

    mdp: CellMDP
    learned: LearnedValues


@dataclass(frozen=True)
class Values:
    """Both robots' values, each learned in its own view from the demonstrator's place.

    The observer ("self", scale 2/3) learns where it will later estimate its
    view (decision 2); the demonstrator (scale 1) learns the policy that
    generates the demonstrations.
    """

    observer: RobotValues
    demonstrator: RobotValues


def learn_robot_values(config) -> Values:
    """Sec. III-B: each robot learns one value function per object by TD, from every reachable start.

    The observer (scale ``scene.observer_scale``) and the demonstrator (scale 1) each learn in their own view from
    the demonstrator's place, with a Generator derived from ``config.seed`` and the robot's name.

    Parameters
    ----------
    config : Config
        The configuration; its ``scene`` and ``value`` sections give each robot's cell MDP and the TD learning.

    Returns
    -------
    Values
        Both robots' discretised dynamics and learned value functions, as ``observer`` and ``demonstrator``.
    """
    robots = {}
    for who, scale in (("observer", config.scene.observer_scale), ("demonstrator", 1.0)):
        mdp = build_mdp(config.scene, config.value, scale)
        robots[who] = RobotValues(mdp, learn_values(mdp, config.value, stage_rng(config, "values", who)))
    return Values(**robots)
