"""The kinematic twin of the composer reaching episode (replication.experiments.reaching) and the compiled greedy
policy (replication.experiments.fastreach): the same touch, steps and path as composer with the numpy policy on
every episode tested, and a build that checks a sample and fails on a disagreement."""

import functools

import numpy as np
import pytest
from helpers import tiny_config
from hypothesis import given, settings
from hypothesis import strategies as st

from replication.engine.cache import Cache
from replication.engine.pipeline import Call, Pipeline
from replication.experiments import fastreach, functional, reaching, recognition
from replication.experiments.results import RunSpec
from replication.sim.geometry import FIG5, FIG6, SELF, Robot, Scene
from replication.sim.tasks import ReachTask
from replication.studies import STAGES


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory):
    return Pipeline(tiny_config(), STAGES, Cache(tmp_path_factory.mktemp("cache")))


def _one(pipeline, name, params=None):
    return pipeline.compute([Call(name, pipeline.config, params)], name)[0]


@functools.cache
def _robots():
    """The robots whose palm pixels the compiled policy computes: the observer (scale 2/3) as the scene's self view
    and as its ReachTask's geometry, and the demonstrator (scale 1) in the same place."""
    config = tiny_config()
    scene = config.scene
    task = ReachTask(scene, scene.object_names[0], scene.observer_scale, 0.05)
    return {"self view": Scene(scene).self_view, "reach task": task.geometry, "demonstrator": Robot(scene, 1.0, SELF)}


def _limits():
    return Scene(tiny_config().scene).self_view.joint_limits


def _within_or_on(lo, hi):
    return st.one_of(st.floats(lo, hi), st.sampled_from([lo, hi]))


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(["self view", "reach task", "demonstrator"]), _within_or_on(*_limits()[0]),
       _within_or_on(*_limits()[1]))
def test_the_compiled_palm_pixels_are_the_robots_within_1e_9_px(name, shoulder, elbow):
    robot = _robots()[name]
    q = np.array([[shoulder, elbow]])
    np.testing.assert_allclose(fastreach.palm_pixels(robot, q), robot.palm_pixels(q)[0], rtol=0, atol=1e-9)


def test_the_compiled_palm_pixels_are_the_robots_on_seeded_poses_and_the_limits_corners():
    config = tiny_config()
    limits = Scene(config.scene).self_view.joint_limits
    corners = np.array([[limits[0, i], limits[1, j]] for i in (0, 1) for j in (0, 1)])
    q = np.concatenate([reaching.random_starts(config, 4000, np.random.default_rng(3)), corners])
    for robot in _robots().values():
        assert robot.scale in (1.0, config.scene.observer_scale)
        np.testing.assert_allclose(fastreach.palm_pixels(robot, q), robot.palm_pixels(q)[0], rtol=0, atol=1e-9)


def test_the_compiled_policy_takes_the_numpy_policys_action(pipeline):
    """From seeded poses (every fourth on a joint limit) and the poses one step beyond the limits, for every object
    and both policies: the compiled policy's action is the numpy policy's."""
    config, values = pipeline.config, _one(pipeline, "values")
    mdp, learned = values.observer.mdp, values.observer.learned.values
    robot = Scene(config.scene).self_view
    arrays = fastreach.robot_arrays(robot)
    starts = reaching.random_starts(config, 200, np.random.default_rng(4))
    starts = np.concatenate([starts, robot.joint_limits.T + mdp.step_rad * np.array([[-1, -1], [1, 1]])])
    for k in range(len(learned)):
        padded = mdp.grid.pad(learned[k])
        for policy in recognition.POLICIES:
            for q in starts:
                assert (fastreach.greedy_action(arrays, mdp, learned[k], padded, q, policy)
                        == recognition.greedy_action(robot, mdp, learned[k], padded, q, policy)), (k, policy, q)


def _same(episode, reference):
    """Bit for bit: the touch, the steps, every point of the path."""
    assert (episode.touched, episode.steps) == (reference.touched, reference.steps)
    np.testing.assert_array_equal(episode.path, reference.path)
    assert episode.last.last() == reference.last.last() and episode.last.reward == reference.last.reward


def _every_episode(monkeypatch):
    """Run every episode of a stage's call by all three engines; return the list of {engine: episode}."""
    runs = []
    real = recognition.reach

    def every(*args, engine="fast", **kwargs):
        episode = real(*args, engine=engine, **kwargs)
        if engine == "composer":
            runs.append({"composer": episode, "twin": real(*args, engine="twin", **kwargs)})
        return episode

    monkeypatch.setattr(recognition, "COMPOSER_SAMPLE_EVERY", 1)
    monkeypatch.setattr(recognition, "reach", every)
    monkeypatch.setattr(recognition, "check_agrees", lambda episode, reference, where: runs[-1].update(fast=episode))
    return runs


@pytest.mark.parametrize("placement", [FIG5, FIG6], ids=["fig5", "fig6"])
def test_the_fast_engine_and_the_twin_are_composer_on_every_imitation_and_functional_episode(pipeline, gl,
                                                                                          monkeypatch, placement):
    """Every episode of the tiny configuration's imitation and functional calls (every map; the nearest reachable
    starts of decision 25 too) at the Figs. 5-6 placements: the compiled policy with the twin, and the numpy policy
    with the twin, give composer's touch, steps and path (with the numpy policy), bit for bit."""
    config, values, heldout = pipeline.config, _one(pipeline, "values"), _one(pipeline, "held-out", 0)
    run = _one(pipeline, "view-run", RunSpec(placement, 0))
    runs = _every_episode(monkeypatch)
    recognition.imitate(config, values, heldout, run, recognition.ImitationSpec(placement, 0))
    functional.functional_imitation(config, values, heldout, run, functional.FunctionalSpec(placement, 0))
    assert len(runs) >= 8
    for episodes in runs:
        _same(episodes["fast"], episodes["composer"])
        _same(episodes["twin"], episodes["composer"])


def test_the_engines_are_composer_from_seeded_starts_at_and_within_the_joint_limits(pipeline, gl):
    """Seeded random starts, every fourth on a joint limit, for every object, under both policies; and starts
    already touching the target (the episode takes one step and ends on the touch).  Each engine leaves the arm
    where composer does."""
    config, values = pipeline.config, _one(pipeline, "values")
    mdp, learned = values.observer.mdp, values.observer.learned.values
    starts = reaching.random_starts(config, 24, np.random.default_rng(1))
    for i, q in enumerate(starts):
        k = i % len(mdp.object_names)
        task, env = recognition.reach_environment(config.scene, mdp.object_names[k], mdp.step_rad)
        for policy in recognition.POLICIES:
            reference = recognition.reach(env, task, mdp, learned[k], q, config.evaluation.imitation_steps, policy,
                                          engine="composer")
            end = task.robot.joint_angles(env.physics)
            for engine in ("fast", "twin"):
                episode = recognition.reach(env, task, mdp, learned[k], q, config.evaluation.imitation_steps, policy,
                                            engine=engine)
                _same(episode, reference)
                np.testing.assert_array_equal(task.robot.joint_angles(env.physics), end)
    # starts that already touch: the pose where each object's composer episode ended
    hit = 0
    for k, name in enumerate(mdp.object_names):
        task, env = recognition.reach_environment(config.scene, name, mdp.step_rad)
        for q in starts[k::len(mdp.object_names)]:
            first = recognition.reach(env, task, mdp, learned[k], q, config.evaluation.imitation_steps,
                                      engine="composer")
            if not first.touched:
                continue
            end = task.robot.joint_angles(env.physics)
            assert reaching.twin_of(task, env).touching(end)
            reference = recognition.reach(env, task, mdp, learned[k], end, config.evaluation.imitation_steps,
                                          engine="composer")
            for engine in ("fast", "twin"):
                _same(recognition.reach(env, task, mdp, learned[k], end, config.evaluation.imitation_steps,
                                        engine=engine), reference)
            hit += 1
            break
    assert hit >= 1


def test_the_twin_leaves_the_pose_where_composer_does_and_its_physics_step_keeps_the_joints(pipeline, gl):
    """The premise of the twin: composer's physics step leaves the joint angles where ``before_step`` set them,
    at and within the limits, so that reading them back is the clipped pose arithmetic."""
    config, mdp = pipeline.config, _one(pipeline, "values").observer.mdp
    task, env = recognition.reach_environment(config.scene, mdp.object_names[0], mdp.step_rad)
    twin = reaching.twin_of(task, env)
    limits = Scene(config.scene).self_view.joint_limits
    for q in reaching.random_starts(config, 16, np.random.default_rng(2)):
        env.reset()
        task.robot.set_joint_angles(env.physics, q)
        for action in ((1, 1), (-1, -1), (1, -1), (0, 1)):
            before = task.robot.joint_angles(env.physics)
            timestep = env.step(np.array(action))
            after = task.robot.joint_angles(env.physics)
            expected = twin.step(before, np.array(action))
            np.testing.assert_array_equal(after, expected)
            assert np.all((after >= limits[:, 0]) & (after <= limits[:, 1]))
            assert twin.touching(after) == (timestep.reward == 1.0)
            if timestep.last():
                break


def test_an_unknown_engine_is_refused(pipeline):
    values = _one(pipeline, "values")
    with pytest.raises(ValueError, match="engine = 'mujoco'"):
        recognition.reach(None, None, values.observer.mdp, values.observer.learned.values[0], np.zeros(2), 5,
                          engine="mujoco")


def _stage(stage, config, values, heldout, run):
    if stage == "imitation":
        recognition.imitate(config, values, heldout, run, recognition.ImitationSpec(FIG5, 0))
    else:
        functional.functional_imitation(config, values, heldout, run, functional.FunctionalSpec(FIG5, 0))


@pytest.mark.parametrize("stage", ["imitation", "functional"])
def test_a_fast_engine_that_disagrees_with_composer_fails_the_stage_naming_the_episode(pipeline, gl, monkeypatch,
                                                                                       stage):
    """A fast episode one step short (or with a moved path) on the sampled episodes makes the call raise
    TwinDisagrees, naming the stage, the map, the demonstration and what differs."""
    config, values, heldout = pipeline.config, _one(pipeline, "values"), _one(pipeline, "held-out", 0)
    run = _one(pipeline, "view-run", RunSpec(FIG5, 0))
    real = recognition.reach

    def short(*args, engine="fast", **kwargs):
        episode = real(*args, engine=engine, **kwargs)
        if engine == "fast":
            return recognition.Episode(episode.touched, episode.steps - 1, episode.path[:-1], episode.last)
        return episode

    monkeypatch.setattr(recognition, "reach", short)
    with pytest.raises(reaching.TwinDisagrees, match=r"map \w+, demonstration \d+ \(episode 0 of the call\).*steps"):
        _stage(stage, config, values, heldout, run)


@pytest.mark.parametrize("stage", ["imitation", "functional"])
def test_a_compiled_policy_that_disagrees_with_the_numpy_policy_fails_the_stage(pipeline, gl, monkeypatch, stage):
    """The sampled episodes are run by the numpy policy with composer, not by the compiled policy: a compiled
    policy planted to go wrong (it reads the values negated) fails the call on its first episode."""
    config, values, heldout = pipeline.config, _one(pipeline, "values"), _one(pipeline, "held-out", 0)
    run = _one(pipeline, "view-run", RunSpec(FIG5, 0))
    real = fastreach.greedy_poses

    def wrong(arrays, mdp, value, padded, *args):
        return real(arrays, mdp, -value, -padded, *args)

    monkeypatch.setattr(fastreach, "greedy_poses", wrong)
    with pytest.raises(reaching.TwinDisagrees, match=r"the fast engine disagrees with composer on .*"
                                                     r"\(episode 0 of the call\)"):
        _stage(stage, config, values, heldout, run)


def test_the_ratios_time_every_engine_on_the_same_episodes(pipeline, gl):
    ratios = recognition.reach_ratios(pipeline.config, _one(pipeline, "values"), episodes=3)
    assert ratios["episodes"] == 3 and ratios["steps"] > 0
    for engine in ("composer", "twin", "fast"):
        assert ratios[f"{engine}_s"] > 0
    assert ratios["composer_over_fast"] == pytest.approx(ratios["composer_s"] / ratios["fast_s"])
    assert ratios["twin_over_fast"] == pytest.approx(ratios["twin_s"] / ratios["fast_s"])


def test_the_check_names_each_difference():
    path = np.zeros((3, 2))
    a = recognition.Episode(True, 2, path, None)
    reaching.check_agrees(a, recognition.Episode(True, 2, path + 1e-10, None), "e")
    with pytest.raises(reaching.TwinDisagrees, match="path differs by up to 1e-06 px"):
        reaching.check_agrees(a, recognition.Episode(True, 2, path + 1e-6, None), "e")
    with pytest.raises(reaching.TwinDisagrees, match=r"the fast engine .* on e: touched True \(fast\) != False "
                                                     r"\(composer\)"):
        reaching.check_agrees(a, recognition.Episode(False, 2, path, None), "e")
    with pytest.raises(reaching.TwinDisagrees, match=r"steps 2 \(twin\) != 3 \(composer\)"):
        reaching.check_agrees(a, recognition.Episode(True, 3, path, None), "e", "twin")
