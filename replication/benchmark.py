"""Throughput of the expensive pieces, written to a JSON file (``nox -s benchmark``).

Timing assertions never go into the tests; this is where speed is measured.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
from dm_control import composer

from replication.cache import atomic_write_text
from replication.config import Config
from replication.sim import check_gl
from replication.sim.geometry import FIG5
from replication.sim.tasks import ObservationTask


def _rate(fn, seconds: float = 2.0) -> float:
    fn()
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        fn()
        count += 1
    return count / (time.perf_counter() - start)


def measure(config: Config) -> dict:
    check_gl()
    task = ObservationTask(config.scene, FIG5)
    env = composer.Environment(task, random_state=0)
    env.reset()
    physics = env.physics
    camera = task.observer.camera.full_identifier
    rng = np.random.default_rng(0)
    lim = task.scene.demonstrator.joint_limits
    results = {}
    for width, height in ((160, 120), (320, 240)):
        results[f"renders_per_s_{width}x{height}"] = _rate(lambda w=width, h=height: physics.render(h, w, camera_id=camera))

    def kinematic_step():
        task.demonstrator.set_joint_angles(physics, rng.uniform(lim[:, 0], lim[:, 1]))

    results["kinematic_steps_per_s_composer"] = _rate(kinematic_step)
    q = rng.uniform(lim[:, 0], lim[:, 1], size=(100_000, 2))
    start = time.perf_counter()
    task.scene.observer.camera.project_sphere(task.scene.demonstrator.palm_position(q), 0.02)
    results["analytic_palm_projections_per_s"] = len(q) / (time.perf_counter() - start)
    results.update(learning_times(config))
    return {k: round(v, 3) for k, v in results.items()}


def learning_times(config: Config) -> dict:
    """Wall time of value learning (both robots, all objects) and of one default view-estimation run."""
    from replication.cache import Cache
    from replication.evaluation import run_view_estimation
    from replication.pipeline import Run
    from replication.value import observer_and_demonstrator_values

    start = time.perf_counter()
    learned = observer_and_demonstrator_values(Run(config, cache=Cache(enabled=False)))
    values_s = time.perf_counter() - start
    updates = int(sum(learned[who][1].td_updates.sum() for who in learned))
    start = time.perf_counter()
    result = run_view_estimation(config, FIG5, 0, learned)
    return {"value_learning_s_both_robots": values_s, "value_td_updates_both_robots": updates,
            "view_run_s_fig5": time.perf_counter() - start, "view_run_demos": result["demos"],
            "view_run_td_steps": result["td_steps"]}


def main(out: Path) -> int:
    results = measure(Config())
    atomic_write_text(Path(out), json.dumps(results, indent=2))
    print(json.dumps(results, indent=2))
    return 0
