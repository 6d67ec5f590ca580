"""Throughput of the expensive pieces, measured side by side in one run (``nox -s benchmark``).

Writes ``reports/tables/benchmark.json``:

- TD steps/s of eq. (7): the reference (:class:`replication.model.view.ViewEstimator`)
  and the compiled engine (:mod:`replication.model.fastview`) on the same
  demonstrations, their ratio, and the largest difference of their phi;
- renders/s: the perception path (a head-camera render through dm_control and
  the colour processing of :mod:`replication.model.perception`) against a raw
  ``mujoco.Renderer`` of the same camera at the same size;
- the wall time of value learning (both robots, every object);
- the wall time of every pipeline stage, from an empty cache;
- the cost of the arithmetic pins (:mod:`replication.cpu`): the same build from an empty cache, in a fresh process
  with the pins and in one without (``REPLICATION_UNPINNED=1``), and the ratio of their wall times;
- where the time goes: every stage's compute in the full build from an empty cache (its provenance), and the top
  functions inside the costly stages, from a profile of the quick build's calls (:func:`stage_profiles`);
- demonstration sets in the multiverse: the wall time of one set (and its self view), and how many sets the
  multiverse makes when each specification made its own, when the cache shares them by exact keys, and when the
  sets made in the demonstrator's place are keyed without the observer's head (``Stage.canonical``).

Timing assertions never go into the tests; this is where speed is measured.
"""

from __future__ import annotations

import dataclasses
import json
import multiprocessing
import os
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import mujoco
import numpy as np
from dm_control import composer

from replication import cpu
from replication.config import Config
from replication.engine.cache import Cache, atomic_write_text
from replication.engine.executors import _die_with_parent, available_cores, killed_with_parent
from replication.engine.pipeline import Call, Pipeline
from replication.engine.profiling import StageProfiles
from replication.experiments import multiverse
from replication.experiments.runs import learner_coordinates, self_view_of_set
from replication.model.demonstrations import demonstration_set
from replication.model.perception import perceive_frames, render_palms
from replication.model.value import learn_robot_values
from replication.model.view import ValueLandscape, learn
from replication.paths import check_file
from replication.report.provenance import cpu_name
from replication.sim.geometry import FIG5
from replication.sim.tasks import ObservationTask
from replication.studies import STAGES


def td_engines(config: Config) -> dict:
    """Both engines of eq. (7) on the default run's demonstrations at the Fig. 5 placement."""

    start = time.perf_counter()
    values = learn_robot_values(config)
    value_s = time.perf_counter() - start
    demos = demonstration_set(config, values, 0)
    frames = perceive_frames(config, FIG5, demos)
    coords, watched = learner_coordinates(config, frames)
    learning = frames.tail(watched)
    mdp, learned = values.observer.mdp, values.observer.learned
    landscape = ValueLandscape(mdp.grid, learned.values, mdp.goals, config.value.gamma, coords)
    args = (landscape, config.view, coords.from_pixels(learning.observed), learning.visible, learning.starts,
            learning.objects)
    learn(*args, engine="fast")  # compile (or load the compiled code) outside the timing
    out = {}
    for engine in ("reference", "fast"):
        start = time.perf_counter()
        trace = learn(*args, engine=engine)
        seconds = time.perf_counter() - start
        out[engine] = {"seconds": seconds, "td_steps": int(trace.steps.sum()),
                       "td_steps_per_s": trace.steps.sum() / seconds, "phis": trace.phis}
    difference = float(np.max(np.abs(out["fast"].pop("phis") - out["reference"].pop("phis"))))
    return {"value_learning_s": value_s,
            "value_td_updates": int(values.observer.learned.td_updates.sum() + values.demonstrator.learned.td_updates.sum()),
            "td": {"demonstrations": len(demos), "placement": "fig5", **out,
                   "fast_over_reference": out["fast"]["td_steps_per_s"] / out["reference"]["td_steps_per_s"],
                   "max_abs_phi_difference": difference}}


def renders(config: Config, frames: int = 1000) -> dict:
    """Frames/s of the rendered perception path (:func:`replication.model.perception.render_palms`: render the
    observer's head camera, find the palm by its colour) against a raw ``mujoco.Renderer`` of the same camera and
    size that only draws and reads the pixels, over the same arm poses.

    The perception path's rate is its steady one, (frames - 200) / (t(frames) - t(200)): building the scene
    and its GL contexts (``setup_s``) happens once per call, e.g. once per rendered check.
    """

    rng = np.random.default_rng(0)
    task = ObservationTask(config.scene, FIG5)
    lim = task.scene.demonstrator.joint_limits
    q = rng.uniform(lim[:, 0], lim[:, 1], size=(frames, 2))
    times = {}
    for n in (1, 200, frames):
        start = time.perf_counter()
        render_palms(config, FIG5, q[:n])
        times[n] = time.perf_counter() - start
    perception = (frames - 200) / (times[frames] - times[200])
    # a raw renderer has a GL context of its own, which would unsettle dm_control's in this process
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"), initializer=_die_with_parent,
                             initargs=(os.getpid(),)) as child:
        plain = child.submit(_raw_rate, config, q).result()
    width, height = config.scene.image_width, config.scene.image_height
    return {"size": f"{width}x{height}", "frames": frames, "setup_s": times[1], "perception_path_per_s": perception,
            "raw_mujoco_renderer_per_s": plain, "perception_over_raw": perception / plain}


def _raw_rate(config: Config, q: np.ndarray) -> float:
    """Frames/s of a bare ``mujoco.Renderer`` drawing and reading the observer's view, one arm pose a frame."""


    task = ObservationTask(config.scene, FIG5)
    env = composer.Environment(task, random_state=0)
    env.reset()
    physics = env.physics
    renderer = mujoco.Renderer(physics.model.ptr, config.scene.image_height, config.scene.image_width)
    camera_id = physics.bind(task.observer.camera).element_id
    start = time.perf_counter()
    for angles in q:
        task.demonstrator.set_joint_angles(physics, angles)
        renderer.update_scene(physics.data.ptr, camera=camera_id)
        renderer.render()
    rate = len(q) / (time.perf_counter() - start)
    renderer.close()
    return rate


def build_from_nothing(quick: bool, pinned: bool = True) -> dict:
    """A whole build (``python -m replication figures``) from an empty cache and an empty numba cache, in a fresh
    process, with or without the arithmetic pins: its wall time and every stage's, from its provenance."""


    with tempfile.TemporaryDirectory(prefix="benchmark-") as scratch:
        env = {k: v for k, v in os.environ.items() if k not in cpu.PINS and k != cpu.UNPINNED}
        env.update({"NUMBA_CACHE_DIR": str(Path(scratch) / "numba"), **({} if pinned else {cpu.UNPINNED: "1"})})
        command = [sys.executable, "-m", "replication", "figures", "--out", str(Path(scratch) / "reports"),
                   "--cache-dir", str(Path(scratch) / "cache"), *(["--quick"] if quick else [])]
        start = time.perf_counter()
        subprocess.run(command, env=env, check=True, capture_output=True, text=True, preexec_fn=killed_with_parent)
        wall = time.perf_counter() - start
        provenance = json.loads((Path(scratch) / "reports" / "provenance.json").read_text())
    return {"configuration": "quick" if quick else "full", "pinned": provenance["arithmetic"]["pinned"],
            "executor": provenance["executor"], "wall_s": wall,
            "compute_s": sum(s["compute_seconds"] for s in provenance["stages"].values()),
            "stages": provenance["stages"]}


def pins_cost(quick: bool) -> dict:
    """The build with and without the arithmetic pins, one after the other on this machine."""
    pinned, unpinned = build_from_nothing(quick, True), build_from_nothing(quick, False)
    return {"pinned": pinned, "unpinned": {k: v for k, v in unpinned.items() if k != "stages"},
            "wall_ratio_pinned_over_unpinned": pinned["wall_s"] / unpinned["wall_s"],
            "compute_ratio_pinned_over_unpinned": pinned["compute_s"] / unpinned["compute_s"]}


def demonstration_sets(config: Config, repeats: int = 3) -> dict:
    """The cost of the multiverse's demonstration sets, and how much sharing saves (:mod:`replication.experiments.
    multiverse`): sets it makes (one per distinct cache key of the ``demonstrations`` stage) one per specification
    and seed, with exact keys only, and with the demonstrator-side stages keyed in the demonstrator's place."""


    values = learn_robot_values(config)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        demos = demonstration_set(config, values, 0)
        generated = time.perf_counter() - start
        self_view_of_set(config, values, demos)
        times.append((generated, time.perf_counter() - start))
    specs = multiverse.specifications(config)
    seeds = range(config.evaluation.first_seed, config.evaluation.first_seed + config.evaluation.multiverse_seeds)
    calls = [Call("demonstrations", spec.config, seed) for spec in specs for seed in seeds]
    exact = {name: dataclasses.replace(stage, canonical=None) for name, stage in STAGES.items()}
    off = Cache(enabled=False)
    counts = {"one per specification and seed": len(calls),
              "exact keys": len({Pipeline(config, exact, off).key(c)[0] for c in calls}),
              "keyed in the demonstrator's place": len({Pipeline(config, STAGES, off).key(c)[0] for c in calls})}
    per_set = statistics.median(t for t, _ in times)
    with_view = statistics.median(t for _, t in times)
    return {"demonstrations_per_set": config.view.demos, "set_s": per_set, "set_and_self_view_s": with_view,
            "multiverse_specifications": len(specs), "multiverse_seeds": len(seeds),
            "sets": counts, "projected_s": {k: n * with_view for k, n in counts.items()},
            "note": "sets of the multiverse's larger demonstration counts take proportionally longer; the counts "
                    "are of distinct sets, over every level of view.demos"}


def fast_paths(config: Config, runs: int = 30) -> dict:
    """Every fast path beside its reference, timed side by side in this process on the same inputs (Fig. 5, the
    default values, seed 0's demonstrations), as ratios (reference over fast; the TD engines are in ``td``):

    - J (:func:`replication.model.objective.j_ratio`): the numpy reference, the call the searches made before issue
      30, and the compiled evaluation the landscapes, searches and budget use now;
    - the triangle test of a run's curve rows and methods: one :func:`~replication.experiments.metrics.score_triangle`
      each against :func:`~replication.experiments.metrics.score_triangles` over all at once;
    - a minimiser search of the error budget from the identity: scipy's Nelder-Mead against the compiled one
      (:func:`replication.experiments.mechanism.nelder_mead`, the same end point);
    - a view run against the TD loop inside it (:func:`replication.experiments.runs.time_split`; the goal is at
      most 2), with the set's perception shared (every run of a sweep after the first) and at first sight;
    - an imitation episode (:func:`replication.experiments.recognition.reach_ratios`): composer, the kinematic twin,
      and the compiled policy on the twin.
    """
    from replication.experiments import mechanism, recognition
    from replication.experiments.metrics import score_triangle, score_triangles, shared_goal_regions
    from replication.experiments.results import RunSpec
    from replication.experiments.runs import run_view_estimation, time_split
    from replication.model.objective import j_ratio

    values = learn_robot_values(config)
    demos = demonstration_set(config, values, 0)
    spec = RunSpec(FIG5, 0)
    at = mechanism._Setting(config, values, demos, FIG5, "abs")
    run = run_view_estimation(config, values, demos, RunSpec(FIG5, 0, snapshots=True))
    mdp, tri = values.observer.mdp, run.triangle
    stack = np.concatenate([run.transit, np.stack(list(tri.estimates.values()))])  # the curve rows, the methods
    regions = shared_goal_regions(mdp, config.evaluation.goal_dilation)

    def one_by_one():
        return [score_triangle(config, mdp, e, tri.truth, tri.visible, regions) for e in stack]

    def batched():
        return score_triangles(config, mdp, stack, tri.truth, tri.visible, regions)

    scoring = {"estimates": len(stack), **_side_by_side({"reference_s": one_by_one, "fast_s": batched}, runs)}
    scoring["reference_over_fast"] = scoring["reference_s"] / scoring["fast_s"]
    theta0, budget = np.zeros(6), config.mechanism.budget_evaluations
    searches = {f"{engine}_s": (lambda engine=engine: mechanism.nelder_mead(at.j, at.shapes, theta0, 0.5, budget,
                                                                            engine=engine))
                for engine in ("scipy", "fast")}
    search = {"evaluations": mechanism.nelder_mead(at.j, at.shapes, theta0, 0.5, budget)[1],
              **_side_by_side(searches, max(runs // 3, 1))}
    search["scipy_over_fast"] = search["scipy_s"] / search["fast_s"]
    return {"placement": "fig5", "j": j_ratio(at.landscape, at.frames, 300),
            "triangle_scoring": scoring, "search": search,
            "view_run": {"shared_perception": time_split(config, values, demos, spec, repeats=runs),
                         "first_sight": time_split(config, values, demos, spec, repeats=runs, first_sight=True)},
            "imitation_episode": recognition.reach_ratios(config, values)}


def _side_by_side(functions: dict, rounds: int) -> dict:
    """The median seconds of each function over ``rounds`` interleaved rounds (one call each a round)."""
    times: dict[str, list[float]] = {name: [] for name in functions}
    for _ in range(rounds):
        for name, fn in functions.items():
            start = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - start)
    return {name: statistics.median(t) for name, t in times.items()}


#: The stages whose calls :func:`stage_profiles` ranks, those that cost the most compute.
PROFILED = ("view-run", "objective", "imitation", "functional", "budget", "demonstrations")


def stage_profiles(stages: tuple[str, ...] = PROFILED, n: int = 12) -> dict:
    """The quick build from an empty cache, in this process, every call of a cached stage under its stage's profile
    (:class:`~replication.engine.profiling.StageProfiles`): for each of ``stages``, its calls, its profiled seconds
    and its ``n`` functions of most time of their own.  The quick build's calls stand for the full build's: the
    same stages and functions, on fewer placements, seeds and episodes (a profiled full build in one process would
    take over an hour).  Profiling slows Python calls more than compiled ones, so the shares, not the seconds,
    are what to read."""
    from replication.build import check_environment, make_pipeline, run

    with tempfile.TemporaryDirectory(prefix="benchmark-profile-") as scratch:
        pipeline = make_pipeline(Config.quick_config(), Path(scratch) / "reports", Cache(Path(scratch) / "cache"),
                                 progress=False)
        pipeline.profiles = StageProfiles()
        check_environment(pipeline)
        start = time.perf_counter()
        run(pipeline)
        wall = time.perf_counter() - start
    return {"configuration": "quick", "executor": "this process", "profiled_wall_s": wall,
            "stages": pipeline.profiles.summary(list(stages), n)}


def main(out: Path, quick: bool = False) -> int:
    """Measure, and write the figures to ``out`` (a JSON file, checked first by :func:`replication.paths.check_file`:
    a ValueError names the problem before minutes of measuring; an earlier file is replaced at the end, atomically).
    Every process it starts dies with it."""
    out = check_file("--out", out, suffix=".json", what="choose another file, e.g. reports/benchmark.json")

    results = {"cpu": cpu_name(), "cpu_level": cpu.isa_level(), "cores": available_cores(),
               "arithmetic": cpu.in_effect(), **td_engines(Config()), "fast_paths": fast_paths(Config()), "renders": renders(Config()),
               "demonstration_sets": demonstration_sets(Config()), "profiles": stage_profiles(),
               "pins": pins_cost(quick)}
    results["pipeline"] = results["pins"].pop("pinned")
    text = json.dumps(results, indent=2, default=float)
    atomic_write_text(out, text)
    print(text)
    return 0
