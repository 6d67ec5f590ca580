"""Value learning by TD, eqs. (3)-(4), against closed forms and exact dynamic programming."""

import numpy as np
import pytest
from dm_control import composer

from replication.config import Config, ValueConfig
from replication.model.value import (
    ACTIONS,
    CellMDP,
    StateGrid,
    build_mdp,
    dynamic_programming,
    greedy_path,
    learn_value,
    learn_values,
    td_error,
    td_update,
)
from replication.sim.tasks import ReachTask

CONFIG = Config()


@pytest.fixture(scope="module")
def observer_mdp():
    return build_mdp(CONFIG.scene, CONFIG.value, CONFIG.scene.observer_scale)


@pytest.fixture(scope="module")
def observer_values(observer_mdp):
    return learn_values(observer_mdp, CONFIG.value, np.random.default_rng(0))


def chain_mdp(length: int) -> CellMDP:
    """States 0..length-1 along the first row of a grid; joint-1 increments move left/right, goal at the end."""
    grid = StateGrid(length, 10 * length, 10 * length)
    n = grid.n_states
    reachable = np.zeros(n, bool)
    reachable[:length] = True
    nxt = np.tile(np.arange(n)[:, None], (1, len(ACTIONS)))
    for s in range(length):
        for a, (d, _) in enumerate(ACTIONS):
            nxt[s, a] = int(np.clip(s + d, 0, length - 1))
    goal = np.zeros((1, n), bool)
    goal[0, length - 1] = True
    return CellMDP(grid, reachable, np.zeros((n, 2)), np.zeros((n, 3)), nxt, goal, 0.1, ("end",))


def test_td_equations():
    assert td_error(0.0, 0.5, 0.2, 0.9) == pytest.approx(0.25)  # eq. (4)
    assert td_update(0.2, 0.25, 0.5) == pytest.approx(0.325)  # eq. (3)


@pytest.mark.parametrize("gamma", [0.8, 0.9, 0.95])
def test_td_learning_on_a_chain_reaches_the_closed_form(gamma):
    mdp = chain_mdp(8)
    config = ValueConfig(gamma=gamma, grid=8)
    v, sweeps, updates, change = learn_value(mdp, mdp.goals[0], config, np.random.default_rng(1))
    expected = gamma ** (7 - np.arange(8))  # V = gamma^(steps to the goal), r = 1 in the goal
    np.testing.assert_allclose(v[:8], expected, atol=1e-5)
    assert np.all(v[8:] == 0)
    np.testing.assert_allclose(dynamic_programming(mdp, mdp.goals[0], gamma)[:8], expected, atol=1e-10)


def test_learned_values_match_dynamic_programming(observer_mdp, observer_values):
    for k, goal in enumerate(observer_mdp.goals):
        dp = dynamic_programming(observer_mdp, goal, CONFIG.value.gamma)
        assert np.max(np.abs(dp - observer_values.values[k])) < 1e-5


def test_values_are_zero_outside_one_in_the_goal_and_rise_along_the_greedy_path(observer_mdp, observer_values):
    rng = np.random.default_rng(3)
    for k, goal in enumerate(observer_mdp.goals):
        v = observer_values.values[k]
        assert goal.any()
        assert np.all(v[~observer_mdp.reachable] == 0)
        np.testing.assert_allclose(v[goal], 1.0, atol=1e-5)
        starts = rng.choice(np.flatnonzero(v > 0), 20, replace=False)
        for start in starts:
            path = greedy_path(observer_mdp, v, goal, start)
            assert np.all(np.diff(v[path]) > 0) and goal[path[-1]]


def test_same_seed_same_values_bit_for_bit(observer_mdp):
    a = learn_values(observer_mdp, CONFIG.value, np.random.default_rng(5))
    b = learn_values(observer_mdp, CONFIG.value, np.random.default_rng(5))
    assert np.array_equal(a.values, b.values) and np.array_equal(a.td_updates, b.td_updates)


def test_one_step_moves_the_palm_about_one_cell(observer_mdp):
    centres = observer_mdp.grid.centres_px()
    s = np.flatnonzero(observer_mdp.reachable)
    nxt = observer_mdp.next_state[s]
    moved = nxt != s[:, None]
    dist = np.linalg.norm((centres[nxt] - centres[s][:, None]) / observer_mdp.grid.cell_px, axis=-1)[moved]
    assert 0.8 < np.median(dist) < 2.0


def test_vectorised_dynamics_match_the_composer_reach_task(observer_mdp):
    """The kinematic model inside the learning loop predicts the composer task's next palm cell."""
    task = ReachTask(CONFIG.scene, "green", CONFIG.scene.observer_scale, observer_mdp.step_rad)
    env = composer.Environment(task, random_state=0)
    env.reset()
    camera = task.geometry.camera
    rng = np.random.default_rng(4)
    states = rng.choice(np.flatnonzero(observer_mdp.reachable), 60, replace=False)
    checked = 0
    for s in states:
        for a in rng.choice(len(ACTIONS), 3, replace=False):
            predicted = observer_mdp.next_state[s, a]
            if predicted == s:
                continue  # blocked moves stay put in the model; the composer arm clips at its limits
            env.reset()  # a touch ends the episode, and dm_env would reset instead of stepping
            task.robot.set_joint_angles(env.physics, observer_mdp.q_ref[s])
            env.step(ACTIONS[a].astype(int))
            uv, _ = camera.project_sphere(task.robot.palm_position(env.physics), task.geometry.palm_radius)
            assert observer_mdp.grid.hash(uv) == predicted
            checked += 1
    assert checked > 100


def test_greedy_policy_reaches_the_goal_in_the_composer_task(observer_mdp, observer_values):
    """The learned values drive the continuous composer arm (no snapping to cells) to the object.

    The policy looks one step ahead from the arm's actual joint angles with the
    kinematic model and takes the move into the highest-valued cell.
    """
    k = CONFIG.scene.object_names.index("blue")
    task = ReachTask(CONFIG.scene, "blue", CONFIG.scene.observer_scale, observer_mdp.step_rad)
    env = composer.Environment(task, random_state=0)
    env.reset()
    v = observer_values.values[k]
    rng = np.random.default_rng(8)
    starts = rng.choice(np.flatnonzero(v > 0.3), 25, replace=False)
    reached = 0
    for s in starts:
        env.reset()
        task.robot.set_joint_angles(env.physics, observer_mdp.q_ref[s])
        for _ in range(60):
            q = task.robot.joint_angles(env.physics)
            uv, _ = task.geometry.palm_pixels(q + observer_mdp.step_rad * ACTIONS)
            cells = observer_mdp.grid.hash(uv)
            action = ACTIONS[np.argmax(np.where(cells >= 0, v[cells], -1))].astype(int)
            timestep = env.step(action)
            if timestep.last():
                reached += timestep.reward == 1.0
                break
    assert reached >= 0.9 * len(starts)
