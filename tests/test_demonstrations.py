"""The demonstrator's behaviour (Sec. III-B): demonstrations drawn from their own Generator, each a function of its
object and start."""

import numpy as np
import pytest

from replication.config import Config
from replication.model.demonstrations import OwnSteps, demonstration_set, generate_demonstrations, resample_paths
from replication.model.value import greedy_path, learn_robot_values
from replication.seeding import stage_rng
from replication.sim.geometry import Scene


@pytest.fixture(scope="module")
def setting():
    config = Config.quick_config()
    return config, learn_robot_values(config)


def test_a_paths_frames_do_not_depend_on_the_other_paths_resampled_with_it(setting):
    """Demonstrations share the frames of each (object, start) pair drawn, computed once in one batch with the
    other pairs: that is exact only if resampling a path alone gives the same frames as resampling it among
    others, which this checks bit for bit."""
    config, values = setting
    demo, observer = values.demonstrator, values.observer
    steps, robot = OwnSteps(config, observer.mdp), Scene(config.scene).demonstrator
    paths = []
    for k in range(len(demo.mdp.object_names)):
        starts = np.flatnonzero(demo.mdp.reachable & (demo.learned.values[k] > 0) & ~demo.mdp.goals[k])
        for start in starts[:: max(len(starts) // 3, 1)][:3]:
            path = greedy_path(demo.mdp, demo.learned.values[k], demo.mdp.goals[k], int(start))
            paths.append(demo.mdp.q_ref[path])
    together = resample_paths(robot, paths + paths[:2], steps, config.view.speed_ratio)
    for path, frames in zip(paths + paths[:2], together, strict=True):
        np.testing.assert_array_equal(resample_paths(robot, [path], steps, config.view.speed_ratio)[0], frames)


def test_a_set_repeats_the_frames_of_a_repeated_object_and_start(setting):
    config, values = setting
    demo = values.demonstrator
    rng = stage_rng(config, "demonstrations", 0)
    paths, objects = generate_demonstrations(config, demo.mdp, demo.learned.values, values.observer.mdp, 300, rng)
    seen = {}
    for frames, k in zip(paths, objects, strict=True):
        seen.setdefault((int(k), frames.tobytes()), 0)
        seen[int(k), frames.tobytes()] += 1
    assert max(seen.values()) > 1 and len(seen) < len(paths)


def test_the_same_seed_gives_the_same_set_and_another_seed_another(setting):
    config, values = setting
    a, b, c = (demonstration_set(config, values, seed) for seed in (0, 0, 1))
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.objects, b.objects)
    assert not np.array_equal(a.q[:50], c.q[:50])
