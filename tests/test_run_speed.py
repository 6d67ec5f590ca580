"""The fast paths of a view-estimation run give the reference's numbers bit for bit: the triangle test of all the
learning curve's checkpoints scored in one pass (``score_triangles``), and the evaluation triangle, its baselines
and the goal regions made once and shared (Sec. III-B)."""

import dataclasses

import numpy as np
import pytest
from helpers import tiny_config

from replication.experiments.baselines import baseline_estimates
from replication.experiments.metrics import (
    goal_regions,
    procrustes_distance,
    procrustes_distances,
    score_triangle,
    score_triangles,
    shared_goal_regions,
)
from replication.experiments.results import RunSpec
from replication.experiments.runs import evaluation_triangle, run_view_estimation, time_split
from replication.model.demonstrations import DemonstrationSet, triangle, triangle_vertices
from replication.model.perception import perceive_frames
from replication.sim.geometry import FIG5, FIG6, Placement

CONFIG = tiny_config()
#: The head kept in the body's orientation and turned: at FIG5 the first corner is out of view, at 90 degrees
#: most of the triangle is (too little seen to judge: NaN scores).
TURNED = CONFIG.replace(scene={"gaze": "body", "head_yaw_deg": 30.0})
CASES = {"fig5": (CONFIG, FIG5), "fig6": (CONFIG, FIG6), "turned fig5": (TURNED, FIG5),
         "turned 90": (TURNED, Placement(angle_deg=90.0))}


def bits(score) -> tuple:
    """A score's fields with their types, floats as their bytes (NaN and signed zeros included)."""
    return tuple((type(v).__name__, np.float64(v).tobytes() if isinstance(v, float) else v)
                 for v in dataclasses.astuple(score))


@pytest.fixture(scope="module")
def runs(values, demonstration_sets):
    return {name: run_view_estimation(config, values, demonstration_sets(config, 0), RunSpec(placement, 0, True))
            for name, (config, placement) in CASES.items()}


def _damaged(estimates: np.ndarray) -> np.ndarray:
    """Real estimates and some made worse: all NaN, NaN in a quarter of the frames and at a corner, NaN in more
    than half the frames, and a corner pushed out of the image."""
    base = estimates[-1]
    some = base.copy()
    some[::4] = np.nan
    most = base.copy()
    most[: int(0.6 * len(base))] = np.nan
    outside = base.copy()
    outside[triangle_vertices(CONFIG)[1]] = [-40.0, 1e4]
    return np.concatenate([estimates, np.full_like(base, np.nan)[None], some[None], most[None], outside[None]])


@pytest.mark.parametrize("name", list(CASES))
def test_batched_scores_are_the_reference_scores_bit_for_bit(runs, values, name):
    config, _ = CASES[name]
    result, mdp = runs[name], values.observer.mdp
    tri = result.triangle
    regions = goal_regions(mdp, config.evaluation.goal_dilation)
    stacked = _damaged(np.concatenate([result.transit, np.stack(list(tri.estimates.values()))]))
    batched = score_triangles(config, mdp, stacked, tri.truth, tri.visible, regions)
    assert len(batched) == len(stacked)
    for estimate, score in zip(stacked, batched, strict=True):
        assert bits(score) == bits(score_triangle(config, mdp, estimate, tri.truth, tri.visible, regions))
    # the run's own scores and learning curve are the reference's of its estimates
    for method, estimate in tri.estimates.items():
        assert bits(result.scores[method]) == bits(score_triangle(config, mdp, estimate, tri.truth, tri.visible))
    curve = [score_triangle(config, mdp, e, tri.truth, tri.visible) for e in result.transit]
    for field in ("rms_px", "rms_cells", "max_cells", "vertices_in_goal"):
        expected = np.array([getattr(s, field) for s in curve])
        assert np.array_equal(getattr(result.curve, field), expected, equal_nan=True), field


def test_the_cases_reach_unseen_corners_and_unjudged_triangles(runs):
    """The cases above cover what the batched scoring must get right: an unseen corner, and too little seen."""
    assert runs["fig5"].triangle.visible.all()
    assert not runs["turned fig5"].triangle.visible[0] and runs["turned fig5"].triangle.visible.mean() >= 0.5
    assert np.isnan(runs["turned fig5"].scores["three_touch"].rms_px)
    assert runs["turned 90"].triangle.visible.mean() < 0.5 and np.isnan(runs["turned 90"].scores["td"].rms_px)


def test_procrustes_distances_are_the_reference_row_by_row():
    rng = np.random.default_rng(0)
    truth = rng.normal(size=(61, 2)) * [4.0, 1.5]
    sets = np.concatenate([rng.normal(size=(5, 61, 2)) * 10, (truth * [-1.0, 1.0])[None], truth[None] * 3 + 1,
                           np.ones((1, 61, 2))])
    batched = procrustes_distances(sets, truth)
    for points, distance in zip(sets, batched, strict=True):
        assert np.float64(distance).tobytes() == np.float64(procrustes_distance(points, truth)).tobytes()
    assert batched[-1] == 1.0 and np.all(procrustes_distances(sets, np.zeros_like(truth)) == 1.0)


@pytest.mark.parametrize("config", [CONFIG, TURNED], ids=["default", "turned"])
def test_the_shared_triangle_is_a_fresh_one_and_cannot_be_changed(config):
    shared = evaluation_triangle(config.scene, config.perception, config.view.triangle_frames, FIG5)
    fresh = perceive_frames(config, FIG5, DemonstrationSet.from_paths([triangle(config)], [-1]))
    for field in dataclasses.fields(fresh):
        ours, theirs = getattr(shared.frames, field.name), getattr(fresh, field.name)
        assert ours.dtype == theirs.dtype and np.array_equal(ours, theirs, equal_nan=True), field.name
        with pytest.raises(ValueError, match="read-only"):
            ours[0] = ours[0]
    expected = baseline_estimates(config, fresh)
    assert list(shared.baselines) == list(expected)
    for name, estimate in expected.items():
        assert np.array_equal(shared.baselines[name], estimate, equal_nan=True), name
        with pytest.raises(ValueError, match="read-only"):
            shared.baselines[name][0] = 0.0
    with pytest.raises(TypeError):
        shared.baselines["identity"] = fresh.observed
    # made once per key: fields outside it (here beta) share it
    other = config.replace(view={"beta": 0.5 * config.view.beta})
    assert evaluation_triangle(other.scene, other.perception, other.view.triangle_frames, FIG5) is shared


def test_shared_goal_regions_are_fresh_ones_and_cannot_be_changed(values):
    mdp = values.observer.mdp
    for dilation in (0, 1, 2):
        shared = shared_goal_regions(mdp, dilation)
        assert np.array_equal(shared, goal_regions(mdp, dilation)) and shared is shared_goal_regions(mdp, dilation)
        with pytest.raises(ValueError, match="read-only"):
            shared[0, 0] = True


def test_a_runs_arrays_are_its_own(runs):
    """What a run returns is writable and shares no memory with the triangle shared by the runs at its placement."""
    shared = evaluation_triangle(CONFIG.scene, CONFIG.perception, CONFIG.view.triangle_frames, FIG5)
    tri = runs["fig5"].triangle
    for array in (tri.observed, tri.truth, tri.visible, *tri.estimates.values()):
        assert array.flags.writeable
        assert not any(np.shares_memory(array, other) for other in
                       (shared.frames.observed, shared.frames.truth, shared.frames.visible, *shared.baselines.values()))


def test_time_split_times_the_run_and_its_td_loop(values, demonstration_sets):
    split = time_split(CONFIG, values, demonstration_sets(CONFIG, 0), RunSpec(FIG6, 0), repeats=2)
    assert 0 < split["td_s"] < split["run_s"] and split["ratio"] == split["run_s"] / split["td_s"]
    assert split["repeats"] == 2 and not split["first_sight"]


def test_time_split_at_first_sight_projects_the_set_for_every_run(values, demonstration_sets):
    """With ``first_sight`` every timed run projects its set afresh; without, only the first run does."""
    from replication.model import perception

    demos = demonstration_sets(CONFIG, 0)
    time_split(CONFIG, values, demos, RunSpec(FIG6, 0), repeats=1)  # the set projected once in this process
    before = perception._projected_palms.cache_info()
    assert not time_split(CONFIG, values, demos, RunSpec(FIG6, 0), repeats=2)["first_sight"]
    after = perception._projected_palms.cache_info()
    assert after.misses == before.misses and after.hits == before.hits + 3
    assert time_split(CONFIG, values, demos, RunSpec(FIG6, 0), repeats=2, first_sight=True)["first_sight"]
    after = perception._projected_palms.cache_info()  # emptied before the last run, which projected its set
    assert (after.misses, after.hits, after.currsize) == (1, 0, 1)
