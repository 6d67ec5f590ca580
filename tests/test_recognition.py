"""Beyond the paper: recognition (Sec. II-C, step 4), imitation (Sec. II-A, process 3) and robustness."""

import numpy as np
import pytest
from helpers import archived_table, tiny_config

from replication.archive.statistical import ATOL, RTOL
from replication.config import Config
from replication.engine.cache import Cache
from replication.engine.pipeline import Call, Pipeline
from replication.experiments import recognition
from replication.experiments.recognition import FRACTIONS, RULES, named_objects, recognise
from replication.experiments.results import RunSpec
from replication.experiments.runs import degrade, run_view_estimation
from replication.model.perception import perceive_frames
from replication.model.view import IDENTITY
from replication.sim.geometry import FIG5, FIG6, SELF
from replication.studies import STAGES


@pytest.fixture(scope="module")
def pipeline(shared_cache_dir):
    return Pipeline(tiny_config(), STAGES, Cache(shared_cache_dir))


def _one(pipeline, name, params=None, config=None):
    return pipeline.compute([Call(name, config or pipeline.config, params)], name)[0]


def _inputs(pipeline, placement, seed=0):
    values, heldout = _one(pipeline, "values"), _one(pipeline, "held-out", seed)
    return pipeline.config, values, heldout, _one(pipeline, "view-run", RunSpec(placement, seed))


def test_each_seed_has_its_own_heldout_set_drawn_apart_from_learning(pipeline):
    """Held-out sets come from their own streams: not the learning set's draws, and one per learning seed."""
    config = pipeline.config
    learning = [_one(pipeline, "demonstrations", seed) for seed in range(2)]
    sets = [_one(pipeline, "held-out", seed) for seed in range(2)]
    assert all(len(s) == config.evaluation.heldout_demos for s in sets)
    n = min(s.starts[10] for s in (*learning, *sets))
    draws = [s.q[:n] for s in (*learning, *sets)]
    for i in range(len(draws)):
        for j in range(i):
            assert not np.array_equal(draws[i], draws[j]), (i, j)
    np.testing.assert_array_equal(_one(pipeline, "held-out", 1).q, sets[1].q)


@pytest.mark.parametrize("placement", [FIG5, FIG6], ids=["fig5", "fig6"])
def test_the_oracle_recognises_noise_free_demonstrations_at_least_as_well_as_the_identity(pipeline, placement):
    """Over the whole demonstration and at its end, for both rules: the oracle affine is the best affine for the
    triangle, so its estimates lie nearer the self view than what the observer sees."""
    config, values, heldout, run = _inputs(pipeline, placement)
    assert config.perception.noise_cells == 0 and config.perception.drop_fraction == 0
    result = recognise(config, values, heldout, run)
    for rule in RULES:
        oracle, identity = result.accuracy[rule, "oracle_affine"], result.accuracy[rule, "identity"]
        assert oracle[-1] >= identity[-1], rule
        assert oracle.mean() >= identity.mean(), rule


def test_where_the_identity_is_right_it_names_the_object_at_the_touch(pipeline):
    """At the control the observer sees its own view; a demonstration ends touching its object, where that
    object's value is 1, so the highest value at the end names it."""
    config, values, heldout, _ = _inputs(pipeline, SELF)
    frames = perceive_frames(config, SELF, heldout)
    named = named_objects(values, frames, IDENTITY, "highest")
    assert np.mean(named[:, -1] == frames.objects) >= 0.95
    assert named.shape == (len(heldout), len(FRACTIONS))


def test_an_unknown_rule_is_refused(pipeline):
    config, values, heldout, _ = _inputs(pipeline, SELF)
    with pytest.raises(ValueError, match="rule = 'vote'"):
        named_objects(values, perceive_frames(config, SELF, heldout), IDENTITY, "vote")


def test_an_imitation_episode_is_a_composer_episode_that_ends_on_touch(pipeline, gl):
    """The observer in its own ReachTask, started where a demonstration truly starts in its self view, reaches
    the object shown by its own values, and the composer episode ends on that touch."""
    from dm_control import composer

    from replication.sim.geometry import Scene
    from replication.sim.tasks import ReachTask

    config, values, heldout, _ = _inputs(pipeline, SELF)
    mdp, learned = values.observer.mdp, values.observer.learned.values
    robot = Scene(config.scene).self_view
    frames = perceive_frames(config, SELF, heldout.head(1))
    q_start, ok = robot.inverse_kinematics(robot.camera.backproject_to_plane(frames.truth[:1], robot.arm_z))
    assert ok[0]
    k = int(heldout.objects[0])
    task = ReachTask(config.scene, mdp.object_names[k], config.scene.observer_scale, mdp.step_rad)
    env = composer.Environment(task, random_state=0)
    episode = recognition.reach(env, task, mdp, learned[k], q_start[0], config.evaluation.imitation_steps,
                                engine="composer")
    assert episode.touched and episode.last.last() and episode.last.reward == 1.0
    assert episode.steps < config.evaluation.imitation_steps
    assert task.touched_object(env.physics, task.robot) == mdp.object_names[k]
    assert len(episode.path) == episode.steps + 1
    # the truth is the palm sphere's projected centroid, the start the projection of its centre: 0.12 px apart here
    np.testing.assert_allclose(episode.path[0], frames.truth[0], atol=0.05 * mdp.grid.cell_px.min())


def test_imitation_success_needs_the_demonstrated_object(pipeline, gl):
    config, values, heldout, run = _inputs(pipeline, FIG5)
    result = recognition.imitate(config, values, heldout, run, recognition.ImitationSpec(FIG5, 0))
    for name in recognition.MAPS:
        np.testing.assert_array_equal(result.success[name],
                                      result.touched[name] & (result.recognised[name] == result.demonstrated))
        assert np.all(result.steps[name] <= config.evaluation.imitation_steps)
        assert np.all(result.start_error_cells[name] >= 0)


def test_noise_of_sigma_zero_reproduces_the_noise_free_run_exactly(pipeline):
    """The robustness study's sigma = 0 condition, built as the study builds it, is the noise-free run of the
    sweep bit for bit; a recomputation outside the cache agrees; and noise of 0.5 cells does change T."""
    config = pipeline.config
    robustness = pipeline.result("robustness")
    sweep = pipeline.result("sweep")
    swept = dict(zip([p for _, p in sweep.placements], sweep.runs["default"], strict=True))
    for seed in range(config.evaluation.seeds):
        run, _ = robustness["default", "noise", 0.0, 0.0, "fig5", seed]
        np.testing.assert_array_equal(run.phi, swept[FIG5][seed].phi)
        np.testing.assert_array_equal(run.curve.rms_cells, swept[FIG5][seed].curve.rms_cells)
    zero = config.replace(perception={"noise_cells": 0.5}).replace(perception={"noise_cells": 0.0})
    values, demos = _one(pipeline, "values"), _one(pipeline, "demonstrations", 0)
    fresh = run_view_estimation(zero, values, demos, RunSpec(FIG5, 0))
    np.testing.assert_array_equal(fresh.phi, swept[FIG5][0].phi)
    noisy, _ = robustness["default", "noise", config.evaluation.noise_levels[0], 0.0, "fig5", 0]
    assert not np.array_equal(noisy.phi, fresh.phi)


def test_degraded_observations_have_the_stated_noise_and_losses(pipeline):
    config = pipeline.config
    demos = _one(pipeline, "demonstrations", 0)
    frames = perceive_frames(config, FIG5, demos)
    cell = np.array([config.scene.image_width, config.scene.image_height]) / config.value.grid
    spec = RunSpec(FIG5, 0)
    assert degrade(config, spec, frames) is frames
    noisy = degrade(config.replace(perception={"noise_cells": 1.0}), spec, frames)
    std = np.std((noisy.observed - frames.observed) / cell, axis=0)
    np.testing.assert_allclose(std, 1.0, rtol=0.1)  # about 1000 frames: 0.1 is over four standard errors
    np.testing.assert_array_equal(noisy.visible, frames.visible)
    dropped = degrade(config.replace(perception={"drop_fraction": 0.3}), spec, frames)
    assert not np.any(dropped.visible & ~frames.visible)
    lost = 1 - dropped.visible.sum() / frames.visible.sum()
    assert abs(lost - 0.3) < 0.06  # four standard errors
    again = degrade(config.replace(perception={"drop_fraction": 0.3}), spec, frames)
    np.testing.assert_array_equal(again.visible, dropped.visible)


def test_robustness_and_recognition_settings_are_checked():
    with pytest.raises(ValueError, match="perception.noise_cells"):
        Config().replace(perception={"noise_cells": -1.0})
    with pytest.raises(ValueError, match="evaluation.heldout_seed"):
        Config().replace(evaluation={"heldout_seed": 3})


def test_the_shared_environment_gives_the_episodes_of_a_fresh_one(pipeline, gl):
    """Imitation builds each target's composer environment once per process and compiles it once; every episode
    is the one a fresh environment, compiled at every reset (composer's default), would give."""
    from dm_control import composer

    from replication.sim.tasks import ReachTask

    config, values, heldout, run = _inputs(pipeline, FIG5)
    mdp, learned = values.observer.mdp, values.observer.learned.values
    robot = recognition.Scene(config.scene).self_view
    frames = perceive_frames(config, FIG5, heldout.head(3))
    for d in range(3):
        k = int(heldout.objects[d])
        q, ok = robot.inverse_kinematics(robot.camera.backproject_to_plane(frames.truth[frames.starts[d]][None],
                                                                           robot.arm_z))
        assert ok[0]
        task, env = recognition.reach_environment(config.scene, mdp.object_names[k], mdp.step_rad)
        shared = recognition.reach(env, task, mdp, learned[k], q[0], config.evaluation.imitation_steps,
                                   engine="composer")
        fresh_task = ReachTask(config.scene, mdp.object_names[k], config.scene.observer_scale, mdp.step_rad)
        fresh = recognition.reach(composer.Environment(fresh_task, random_state=d), fresh_task, mdp, learned[k],
                                  q[0], config.evaluation.imitation_steps, engine="composer")
        assert (shared.touched, shared.steps) == (fresh.touched, fresh.steps)
        np.testing.assert_array_equal(shared.path, fresh.path)


def test_imitation_runs_at_every_sweep_placement_with_exact_intervals(pipeline, gl):
    from replication.studies.stats import binomial_interval

    config = pipeline.config
    tables = pipeline.result("imitation-tables")
    placements = [p for _, p in pipeline.result("sweep").placements]
    summary = tables.summary
    for reading in ("default", "paper-literal"):
        here = summary[summary.reading == reading]
        assert len(here) == len(placements) * len(recognition.IMITATION_MAPS)
        assert set(here["map"]) == set(recognition.IMITATION_MAPS)
    assert (summary.episodes == config.evaluation.seeds * config.evaluation.imitation_demos).all()
    for row in summary.itertuples():
        assert (row.success_lo, row.success_hi) == binomial_interval(row.successes, row.episodes)
        assert row.criterion_met == (row.success_lo >= config.evaluation.imitation_bound)
    assert set(summary.configuration) >= {"fig5", "fig6"}


@pytest.fixture(scope="module")
def quick_cells(shared_cache_dir):
    """The quick configuration with 0.2.0's imitation policy."""
    config = Config.quick_config().replace(evaluation={"imitation_policy": "cells"})
    return Pipeline(config, STAGES, Cache(shared_cache_dir))


@pytest.mark.parametrize("label, placement", [("fig5", FIG5), ("fig6", FIG6)])
def test_imitation_at_figs_5_and_6_is_0_2_0s_where_its_inputs_are(quick_cells, gl, label, placement):
    """0.2.0 imitated at the Figs. 5-6 placements only, with the identity, the learned T and the oracle affine, by
    the policy now called ``cells``. With that policy, every one of those episodes is the same now: imitation at
    every placement, the shared environments and the fourth map changed none of them, where the inputs are
    0.2.0's: the identity and the oracle affine.  0.2.0 computed without the arithmetic pins (on the CPU that made
    its archive), so its distances agree within rounding, not bit for bit (every count, name and flag is exact),
    and its learned T, which the per-step descent of eq. (7) made from its CPU's last bits, is not the one learned
    with the pins: the learned map's episodes are not compared."""
    old = archived_table("0.2.0", "quick", "imitation.csv")
    if old is None:
        pytest.skip("the 0.2.0 archive is not in this checkout's git history")
    for seed in range(quick_cells.config.evaluation.seeds):
        result = _one(quick_cells, "imitation", recognition.ImitationSpec(placement, seed))
        was = old[(old.reading == "default") & (old.configuration == label) & (old.seed == seed)]
        assert len(was) and set(was["map"]) == set(recognition.MAPS)
        for row in was[was["map"] != "learned"].itertuples():
            assert result.demonstrated[row.demo] == row.demonstrated
            assert result.recognised[row.map][row.demo] == row.recognised
            assert result.success[row.map][row.demo] == row.success
            assert result.steps[row.map][row.demo] == row.steps
            for found, archived in ((result.start_error_cells, row.start_error_cells),
                                    (result.path_distance_cells, row.path_distance_cells)):
                np.testing.assert_allclose(found[row.map][row.demo], archived, rtol=RTOL, atol=ATOL)


def test_the_default_policy_is_the_one_that_imitates_best_through_the_exact_map(quick_cells, gl):
    """Decision 23's rule, on the quick run's own check: at the control the identity is the exact map, and the
    default policy is the one with which imitation through it succeeds most often."""
    config = Config.quick_config()
    assert config.evaluation.imitation_policy == "interpolated"
    pipeline = Pipeline(config, STAGES, quick_cells.cache)
    policies = pipeline.result("imitation-tables").policies
    exact = policies[policies["map"] == "identity"].set_index("policy").success_rate
    assert set(exact.index) == set(recognition.POLICIES)
    assert exact[config.evaluation.imitation_policy] == exact.max()
    assert (policies.episodes == config.evaluation.seeds * config.evaluation.imitation_demos).all()
