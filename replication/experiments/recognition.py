"""Beyond the paper: what the learned view is for. Recognising the observed behaviour (Sec. II-C, step 4) and
imitating it (Sec. II-A, process 3), with the package's own learned T.

Recognition.  The observer maps each observed frame of a held-out
demonstration through T and reads its three value functions at the estimated
positions (eq. 8).  After a fraction f of a demonstration's frames it names
an object by one of two rules, both fixed before any result was seen and both
always reported (the paper names neither; Sec. II-C, step 4 says only "based
on the sequence of the estimated state value"):

* ``highest``: the object whose value is highest at the latest frame seen;
  none if every value there is zero.  The values rise towards the goal of the
  behaviour shown, so the right object's value is highest near the end.
* ``rising``: the object whose value rose over the most steps between
  consecutive seen frames so far (eq. 6 with r = 0: a behaviour aimed at an
  object raises its value by 1/gamma each step); ties go to the larger rise
  from the first frame seen to the latest.  None before two frames are seen.

A wrong or missing name counts as wrong.  Accuracy is the share of
demonstrations named right at each f; earliness is the fraction after which
a demonstration's answer is right and stays right.  The T of learning seed s
is tested on its own held-out set, drawn from (``evaluation.heldout_seed``, s).

Imitation.  In its own composer :class:`~replication.sim.tasks.ReachTask`, the
observer puts its palm where T says the demonstration started, and reaches the
object it names from the whole demonstration by the ``highest`` rule, with the greedy policy of
its own values (a one-step look-ahead through its kinematics, the values read by
``evaluation.imitation_policy``, decision 23).  The episode
succeeds when it touches the demonstrated object.  Also measured: how far that
start is from the true start, in cells; and how far its path is from the true
view of self of the demonstration, as the mean distance from each point of one
path to the nearest point of the other, both ways, in cells.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from typing import Annotated

import dm_env
import numpy as np

from replication.config import Config, SceneConfig
from replication.experiments import fastreach, reaching
from replication.experiments.baselines import apply_homography, fit_affine, fit_homography
from replication.experiments.reaching import COMPOSER_SAMPLE_EVERY, check_agrees, twin_of
from replication.experiments.results import RunResult
from replication.model.demonstrations import DemonstrationSet, generate_demonstrations, like_me_demonstrations
from replication.model.perception import Frames, perceive_frames
from replication.model.value import ACTIONS, Values
from replication.model.view import IDENTITY, apply_affine
from replication.seeding import stage_rng
from replication.sim.geometry import Placement, Scene

#: The fractions of a demonstration after which the observer names the object.
FRACTIONS = tuple(np.round(np.linspace(0.1, 1.0, 10), 2).tolist())
#: The recognition rules (module docstring), the first of which names the object an imitation reaches.
RULES = ("highest", "rising")
#: The maps the observer recognises with: what it sees, what it learned, and the best affine for the triangle.
MAPS = ("identity", "learned", "oracle_affine")
#: The maps it imitates with: those, and the best homography for the triangle (the true model class's best).
IMITATION_MAPS = (*MAPS, "oracle_homography")


def heldout_demonstrations(config: Config, values: Values, seed: int) -> DemonstrationSet:
    """Learning seed ``seed``'s held-out set: ``evaluation.heldout_demos`` demonstrations drawn from
    (``evaluation.heldout_seed``, ``seed``), a stream no learning uses."""
    rng = stage_rng(config, "demonstrations", config.evaluation.heldout_seed, seed)
    n = config.evaluation.heldout_demos
    if config.view.demonstrations == "like_me":
        paths, objects = like_me_demonstrations(config, values, n, rng)
    else:
        paths, objects = generate_demonstrations(config, values.demonstrator.mdp, values.demonstrator.learned.values,
                                                 values.observer.mdp, n, rng)
    return DemonstrationSet.from_paths(paths, objects)


def maps_of(run: RunResult, names: tuple[str, ...] = MAPS) -> dict[str, np.ndarray]:
    """Maps of pixels, by name: the identity, the run's learned T, the oracle affine of its triangle (each as the
    six phi of an affine), and the oracle homography of its triangle (a 3 x 3 matrix).  An oracle needs at least
    four frames of the triangle seen; where fewer are (decision 19), it is left out."""
    tri = run.triangle
    seen = tri.visible & np.all(np.isfinite(tri.truth), axis=-1)
    fits = {"identity": lambda: IDENTITY, "learned": lambda: run.phi_px,
            "oracle_affine": lambda: fit_affine(tri.observed[seen], tri.truth[seen]),
            "oracle_homography": lambda: fit_homography(tri.observed[seen], tri.truth[seen])}
    return {name: fits[name]() for name in names if not name.startswith("oracle") or seen.sum() >= 4}


def apply_map(m: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A map of :func:`maps_of` applied to pixels: an affine (eq. 5) or a homography."""
    return apply_homography(m, x) if m.shape == (3, 3) else apply_affine(m, x)


def named_objects(values: Values, frames: Frames, phi_px: np.ndarray, rule: str = "highest") -> np.ndarray:
    """The object named by ``rule`` after each fraction of each demonstration (n_demos, len(FRACTIONS)); -1: none."""
    if rule not in RULES:
        raise ValueError(f"rule = {rule!r}: expected one of {', '.join(RULES)}")
    mdp, learned = values.observer.mdp, values.observer.learned.values
    estimate = apply_map(phi_px, frames.observed)
    v = np.stack([mdp.grid.interpolate(learned[k], estimate) for k in range(len(learned))], axis=-1)  # (n, K)
    index = np.arange(len(frames.visible))
    latest_seen = np.maximum.accumulate(np.where(frames.visible, index, -1))  # the last frame seen up to each
    first, length = frames.starts[:-1, None], np.diff(frames.starts)[:, None]
    upto = np.ceil(np.asarray(FRACTIONS)[None] * length - 1e-9).astype(int)  # frames observed so far
    latest = latest_seen[np.maximum(first + upto - 1, 0)]
    seen = (upto >= 1) & (latest >= first)
    at = v[np.maximum(latest, 0)]  # (n_demos, fractions, K)
    if rule == "highest":
        return np.where(seen & (at.max(axis=-1) > 0), np.argmax(at, axis=-1), -1)
    # rising: steps between consecutive seen frames of one demonstration, and on how many of them each value rose
    previous = np.concatenate([[-1], latest_seen[:-1]])
    segment_first = np.repeat(frames.starts[:-1], np.diff(frames.starts))
    step = frames.visible & (previous >= segment_first)
    rose = step[:, None] & (v > v[np.maximum(previous, 0)])
    steps = np.concatenate([[0], np.cumsum(step)])
    rises = np.concatenate([np.zeros((1, v.shape[1]), int), np.cumsum(rose, axis=0)])
    next_seen = np.minimum.accumulate(np.where(frames.visible, index, len(index))[::-1])[::-1]
    first_seen = next_seen[np.minimum(frames.starts[:-1], len(index) - 1)][:, None]
    end = np.maximum(latest, 0) + 1
    counted = steps[end] - steps[first]
    # integer counts first; the rise from the first frame seen, within (-1/4, 1/4), breaks ties only
    score = rises[end] - rises[first] + (at - v[np.minimum(first_seen, len(index) - 1)]) / 4
    return np.where(seen & (counted >= 1), np.argmax(score, axis=-1), -1)


def earliness(right: np.ndarray) -> np.ndarray:
    """Per demonstration, the first fraction from which the answer is right and stays right (NaN: not right at the end)."""
    stays = np.flip(np.cumprod(np.flip(right, axis=1), axis=1), axis=1).astype(bool)
    first = np.argmax(stays, axis=1)
    return np.where(stays[:, -1], np.asarray(FRACTIONS)[first], np.nan)


@dataclass(frozen=True)
class Recognition:
    """One run's learned T (and the two other maps) on its held-out set, seen from its placement; keyed by
    (rule, map)."""

    accuracy: dict[tuple[str, str], np.ndarray]  # (len(FRACTIONS),) share named right after each fraction
    earliness: dict[tuple[str, str], float]  # mean over the demonstrations right at the end
    recognised: dict[tuple[str, str], float]  # share right at the end


def recognise(config: Config, values: Values, heldout: DemonstrationSet, run: RunResult) -> Recognition:
    frames = perceive_frames(config, run.spec.placement, heldout)
    accuracy, early, recognised = {}, {}, {}
    for name, phi in maps_of(run).items():
        for rule in RULES:
            right = named_objects(values, frames, phi, rule) == frames.objects[:, None]
            accuracy[rule, name] = right.mean(axis=0)
            when = earliness(right)
            early[rule, name] = float(np.nanmean(when)) if np.isfinite(when).any() else float("nan")
            recognised[rule, name] = float(right[:, -1].mean())
    return Recognition(accuracy, early, recognised)


@dataclass(frozen=True)
class ImitationSpec:
    placement: Placement
    seed: int  # the learning run's (its T is imitated with)
    maps: tuple[str, ...] = IMITATION_MAPS  # the maps imitated with (the multiverse needs only the learned T's)


@dataclass(frozen=True)
class Imitation:
    """Each imitated demonstration under each map: what was reached, how well the start and the path match."""

    demonstrated: Annotated[np.ndarray, "iu", ("n",)]  # (n,) the object shown
    recognised: dict[str, Annotated[np.ndarray, "iu", ("n",)]]  # map -> (n,) the object named from the whole demonstration (-1: none)
    touched: dict[str, Annotated[np.ndarray, "b", ("n",)]]  # map -> (n,) the episode touched the object it reached for
    success: dict[str, Annotated[np.ndarray, "b", ("n",)]]  # map -> (n,) it touched the demonstrated object
    start_error_cells: dict[str, Annotated[np.ndarray, "f", ("n",)]]  # map -> (n,)
    path_distance_cells: dict[str, Annotated[np.ndarray, "f", ("n",)]]  # map -> (n,) NaN where the episode could not start
    steps: dict[str, Annotated[np.ndarray, "iu", ("n",)]]  # map -> (n,)


def imitate(config: Config, values: Values, heldout: DemonstrationSet, run: RunResult,
            spec: ImitationSpec) -> Imitation:
    """Composer episodes: the observer starts where T says each demonstration started and reaches what it named.

    Each episode is run by the compiled policy and composer's kinematic twin, and a fixed sample by the reference
    (the numpy policy and composer) as well (:func:`checked_reach`): a disagreement raises
    :class:`~replication.experiments.reaching.TwinDisagrees`."""
    mdp, learned = values.observer.mdp, values.observer.learned.values
    scene = Scene(config.scene)
    robot, camera = scene.self_view, scene.self_view.camera
    demos = heldout.head(config.evaluation.imitation_demos)
    frames = perceive_frames(config, spec.placement, demos)
    cell = mdp.grid.cell_px
    out = {key: {} for key in ("recognised", "touched", "success", "start", "path", "steps")}
    episodes = 0
    for name, phi in maps_of(run, spec.maps).items():
        named = named_objects(values, frames, phi, RULES[0])[:, -1]
        n = len(demos)
        touched, start_error, path, steps = np.zeros(n, bool), np.full(n, np.nan), np.full(n, np.nan), np.zeros(n, int)
        for d in range(n):
            a, b = frames.starts[d], frames.starts[d + 1]
            seen = np.flatnonzero(frames.visible[a:b])
            if not seen.size:
                continue
            first = a + seen[0]
            start_px = apply_map(phi, frames.observed[first][None])[0]
            start_error[d] = float(np.linalg.norm((start_px - frames.truth[first]) / cell))
            k = named[d]
            q_start, ok = robot.inverse_kinematics(camera.backproject_to_plane(start_px[None], robot.arm_z))
            if k < 0 or not ok[0]:
                continue
            task, env = reach_environment(config.scene, mdp.object_names[k], mdp.step_rad)
            episode = checked_reach(episodes, f"imitation at {spec.placement}, seed {spec.seed}, map {name}, demonstration {d}", env, task, mdp,
                                    learned[k], q_start[0], config.evaluation.imitation_steps,
                                    config.evaluation.imitation_policy)
            episodes += 1
            touched[d], steps[d] = episode.touched, episode.steps
            path[d] = _path_distance(episode.path, frames.truth[a:b][frames.truth_visible[a:b]], cell)
        out["recognised"][name], out["touched"][name] = named, touched
        out["success"][name] = touched & (named == demos.objects)
        out["start"][name], out["path"][name], out["steps"][name] = start_error, path, steps
    return Imitation(demos.objects, out["recognised"], out["touched"], out["success"], out["start"], out["path"],
                     out["steps"])


@functools.lru_cache(maxsize=16)
def reach_environment(scene: SceneConfig, target: str, step_rad: float):
    """The observer's composer :class:`~replication.sim.tasks.ReachTask` for ``target`` and its environment, built
    once per process: every episode resets the same scene, so building it (about 0.1 s) and compiling it at every
    reset (composer's default, about 20 ms) would cost more than the episodes themselves."""
    from dm_control import composer

    from replication.sim.tasks import ReachTask

    task = ReachTask(scene, target, scene.observer_scale, step_rad)
    return task, composer.Environment(task, random_state=0, recompile_mjcf_every_episode=False)


@dataclass(frozen=True)
class Episode:
    """One episode of reaching: whether it ended on touch, its steps, the palm's path in the self view."""

    touched: bool
    steps: int
    path: np.ndarray  # (steps + 1, 2) pixels of the self view, from the start
    last: object  # the last dm_env.TimeStep (the twin's has no observation)


#: How the imitating observer values a candidate move (``evaluation.imitation_policy``, decision 23).
POLICIES = ("interpolated", "cells")
#: What runs an episode: ``fast`` (the default), the compiled greedy policy
#: (:func:`replication.experiments.fastreach.greedy_poses`) and the kinematic twin's touch; ``twin``, the numpy
#: policy and the kinematic twin (:class:`replication.experiments.reaching.KinematicReach`); ``composer``, the
#: numpy policy and composer itself, the definition of the episode.
ENGINES = ("fast", "twin", "composer")


def greedy_action(robot, mdp, value: np.ndarray, padded: np.ndarray, q: np.ndarray, policy: str) -> int:
    """The greedy policy's move from joint angles ``q``, as an index into
    :data:`~replication.model.value.ACTIONS` (the numpy reference): the first best worth of the 8 candidate poses
    q + ``step_rad`` * a, their palms by ``robot.palm_pixels``.  ``interpolated``: eq. (8) at the palm where its
    cell is in the image and the pose within the joint limits, else -1; ``cells``: the value of the palm's cell
    where it is in the image, else -1.  ``padded``: ``mdp.grid.pad(value)``."""
    limits = robot.joint_limits
    candidates = q + mdp.step_rad * ACTIONS
    uv, _ = robot.palm_pixels(candidates)
    cells = mdp.grid.hash(uv)
    if policy == "cells":
        worth = np.where(cells >= 0, value[cells], -1)
    else:
        allowed = (cells >= 0) & np.all((candidates >= limits[:, 0]) & (candidates <= limits[:, 1]), axis=1)
        worth = np.where(allowed, mdp.grid.interpolate(value, uv, padded), -1)
    return int(np.argmax(worth))


def reach(env, task, mdp, value: np.ndarray, q_start: np.ndarray, max_steps: int,
          policy: str = "interpolated", engine: str = "fast") -> Episode:
    """Reach ``task.target`` from ``q_start`` by the greedy policy of ``value``: each step, the action whose next
    palm position (through the robot's own kinematics) has the highest value; at most ``max_steps`` steps, and the
    episode ends when the task says so (the touch).

    ``policy`` (decision 23): ``interpolated`` reads the value at the next palm position by eq. (8) and never
    chooses a move beyond the joint limits (the task would clip it, so its look-ahead would be wrong);
    ``cells`` reads the value of the next position's cell and does neither (0.2.0's policy).  From a palm that
    is not at a cell's reference pose, the cell values have plateaus on which the greedy policy can cycle
    between two cells until it runs out of steps.

    ``engine`` (:data:`ENGINES`): ``composer`` steps ``env``, the composer episode that defines imitation, with
    the policy in numpy; ``twin`` repeats its steps and touch on the task's compiled model without composer
    (:class:`~replication.experiments.reaching.KinematicReach`, about a hundred times cheaper a step) with the
    same numpy policy; ``fast`` (the default) runs the policy compiled
    (:func:`~replication.experiments.fastreach.greedy_poses`: its palm pixels agree with numpy's to rounding, about
    1e-12 px) and the twin's touch.  Where every step takes the same action, the poses are the same bit for bit
    (q + ``step_rad`` * action, clipped), and so is the path, which every engine computes from them in numpy
    (:meth:`~replication.sim.geometry.Robot.palm_pixels`): the three agree bit for bit on every episode tested
    (``tests/test_reaching.py``), and every build checks a sample of its episodes against composer
    (:func:`checked_reach`).  The twin and ``fast`` leave ``env``'s arm at the episode's last pose.
    """
    if policy not in POLICIES:
        raise ValueError(f"policy = {policy!r}: expected one of {', '.join(POLICIES)}")
    if engine not in ENGINES:
        raise ValueError(f"engine = {engine!r}: expected one of {', '.join(ENGINES)}")
    robot, padded = task.geometry, mdp.grid.pad(value)
    timestep, touched = None, False
    if engine == "fast":
        twin = twin_of(task, env)
        poses = fastreach.greedy_poses(twin.arrays, mdp, value, padded, np.asarray(q_start, float), max_steps,
                                       policy)
        steps, touched = twin.first_touch(poses)
        angles = poses[:steps + 1]
    else:
        if engine == "composer":
            env.reset()
            task.robot.set_joint_angles(env.physics, q_start)
            angles = [task.robot.joint_angles(env.physics)]
        else:
            twin = twin_of(task, env)
            angles = [np.array(q_start, float)]
        for _ in range(max_steps):
            action = ACTIONS[greedy_action(robot, mdp, value, padded, angles[-1], policy)].astype(int)
            if engine == "composer":
                timestep = env.step(action)
                angles.append(task.robot.joint_angles(env.physics))
                touched = bool(timestep.last() and timestep.reward == 1.0)
                if timestep.last():
                    break
            else:
                angles.append(twin.step(angles[-1], action))
                touched = twin.touching(angles[-1])
                if touched:
                    break
    if engine != "composer":
        task.robot.set_joint_angles(env.physics, angles[-1])
        timestep = dm_env.TimeStep(dm_env.StepType.LAST if touched else dm_env.StepType.MID, float(touched),
                                   0.0 if touched else 1.0, None) if max_steps > 0 else None
    path = robot.palm_pixels(np.array(angles))[0]
    return Episode(touched, len(angles) - 1, path, timestep)


def checked_reach(index: int, where: str, env, task, mdp, value: np.ndarray, q_start: np.ndarray, max_steps: int,
                  policy: str = "interpolated") -> Episode:
    """:func:`reach` by the ``fast`` engine (compiled policy, kinematic twin), for the ``index``-th episode (from 0)
    of a stage's call; every :data:`~replication.experiments.reaching.COMPOSER_SAMPLE_EVERY`-th is run by the
    reference as well (the numpy policy and composer), and a disagreement (touch, steps, or path beyond
    :data:`~replication.experiments.reaching.PATH_ATOL_PX`: a different action anywhere moves the path) raises
    :class:`~replication.experiments.reaching.TwinDisagrees` naming the episode ``where``."""
    episode = reach(env, task, mdp, value, q_start, max_steps, policy, engine="fast")
    if index % COMPOSER_SAMPLE_EVERY == 0:
        reference = reach(env, task, mdp, value, q_start, max_steps, policy, engine="composer")
        check_agrees(episode, reference, f"{where} (episode {index} of the call), target {task.target}, "
                                         f"start q = {np.asarray(q_start).tolist()}")
    return episode


def _path_distance(path: np.ndarray, truth: np.ndarray, cell: np.ndarray) -> float:
    """Mean distance from each point of one path to the nearest point of the other, both ways, in cells."""
    if not len(path) or not len(truth):
        return float("nan")
    d = np.linalg.norm((path[:, None] - truth[None]) / cell, axis=-1)
    return float((d.min(axis=1).mean() + d.min(axis=0).mean()) / 2)


def reach_ratios(config=None, values=None, episodes: int = 20, repeats: int = 1) -> dict[str, float]:
    """Time :func:`reach` per episode by each engine (``composer``, ``twin``,
    ``fast``), side by side in one process, on ``episodes`` seeded starts (:func:`replication.experiments.reaching.random_starts`) in the observer's
    own ``ReachTask`` (the greedy policy of its own ``values``, every object in turn), each episode run ``repeats``
    times by each engine, alternating; the environments are built and the compiled policy loaded before the
    clock starts.  ``config``: the quick configuration by default; ``values``: the robots' learned values
    (:func:`replication.model.value.learn_robot_values` of ``config`` by default, the ``values`` stage's result).

    Returns
    -------
    dict
        ``composer_s``, ``twin_s``, ``fast_s`` (mean seconds per episode), ``composer_over_twin``,
        ``composer_over_fast``, ``twin_over_fast`` (ratios of those times), ``steps`` (mean steps per episode),
        ``episodes``.  Each episode of the twin and of ``fast`` is checked to agree with composer's
        (:func:`~replication.experiments.reaching.check_agrees`).
    """
    from replication.model.value import learn_robot_values

    config = config or Config.quick_config()
    values = values if values is not None else learn_robot_values(config)
    mdp, learned = values.observer.mdp, values.observer.learned.values
    starts = reaching.random_starts(config, episodes, np.random.default_rng(0))
    engines = ("composer", "twin", "fast")
    settings = (config.evaluation.imitation_steps, config.evaluation.imitation_policy)
    for k, name in enumerate(mdp.object_names):  # build, compile and load outside the timing
        task, env = reach_environment(config.scene, name, mdp.step_rad)
        reach(env, task, mdp, learned[k], starts[0], *settings, engine="fast")
    times = dict.fromkeys(engines, 0.0)
    steps = 0
    for i, q in enumerate(starts):
        k = i % len(mdp.object_names)
        task, env = reach_environment(config.scene, mdp.object_names[k], mdp.step_rad)
        run = {}
        for _ in range(repeats):
            for engine in engines:
                t = time.perf_counter()
                run[engine] = reach(env, task, mdp, learned[k], q, *settings, engine=engine)
                times[engine] += time.perf_counter() - t
        reaching.check_agrees(run["twin"], run["composer"], f"timed episode {i}", "twin")
        reaching.check_agrees(run["fast"], run["composer"], f"timed episode {i}", "fast")
        steps += run["composer"].steps
    n = len(starts) * repeats
    return {"composer_s": times["composer"] / n, "twin_s": times["twin"] / n, "fast_s": times["fast"] / n,
            "composer_over_twin": times["composer"] / times["twin"],
            "composer_over_fast": times["composer"] / times["fast"], "twin_over_fast": times["twin"] / times["fast"],
            "steps": steps / len(starts), "episodes": len(starts)}
