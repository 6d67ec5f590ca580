"""The compiled loop of eq. (7) (replication.model.fastview) gives the reference's phi after every demonstration."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from replication.config import Config, ViewConfig
from replication.experiments.results import RunSpec
from replication.experiments.runs import learner_coordinates, run_view_estimation
from replication.experiments.selection import literal
from replication.model import fastview
from replication.model.demonstrations import demonstration_set
from replication.model.perception import perceive_frames
from replication.model.value import StateGrid, learn_robot_values
from replication.model.view import IDENTITY, ValueLandscape, learn
from replication.sim.geometry import FIG5, FIG6

CONFIG = Config()


@pytest.fixture(scope="module")
def demos(demonstration_sets):
    return demonstration_sets(CONFIG, 0)


def _inputs(config, values, demos, placement):
    """What a run gives eq. (7): the landscape in T's coordinates and the frames it learns from."""
    frames = perceive_frames(config, placement, demos)
    coords, watched = learner_coordinates(config, frames)
    learning = frames.tail(watched)
    mdp, learned = values.observer.mdp, values.observer.learned
    landscape = ValueLandscape(mdp.grid, learned.values, mdp.goals, config.value.gamma, coords)
    return landscape, coords.from_pixels(learning.observed), learning.visible, learning.starts, learning.objects


def _both(view, landscape, obs, visible, starts, objects):
    fast = learn(landscape, view, obs, visible, starts, objects, engine="fast")
    reference = learn(landscape, view, obs, visible, starts, objects, engine="reference")
    return fast, reference


@pytest.mark.slow
@pytest.mark.parametrize("reading", ["default", "paper-literal"])
def test_fast_path_equals_the_reference_over_a_whole_run(reading):
    """A whole run (per-step eq. 7, 10000 demonstrations) at Fig. 5: the same phi after every demonstration."""
    config = CONFIG if reading == "default" else literal(CONFIG)
    values = learn_robot_values(config)
    demos = demonstration_set(config, values, 0)
    fast, reference = _both(config.view, *_inputs(config, values, demos, FIG5))
    watched = config.view.standardise_demos if config.view.coords == "standardised" else 0
    assert len(fast.phis) == config.view.demos - watched
    assert np.max(np.abs(fast.phis - reference.phis)) <= 1e-9
    np.testing.assert_array_equal(fast.steps, reference.steps)
    np.testing.assert_allclose(fast.mean_abs_td, reference.mean_abs_td, rtol=0, atol=1e-12)
    assert np.max(np.abs(fast.phis[-1] - IDENTITY)) > 0.1  # T moved: the comparison is not of two idle runs


@pytest.mark.slow
@pytest.mark.parametrize("change", [
    {"granularity": "demo"}, {"reward": "literal"}, {"reward": "literal", "granularity": "demo"},
    {"coords": "pixels"}, {"coords": "standardised", "beta": 0.003}, {"beta": 0.05}, {"delta_phi": 1e-2},
])
def test_fast_path_equals_the_reference_in_every_reading(values, demos, change):
    config = CONFIG.replace(view=change)
    head = demos.head(1500)
    for placement in (FIG5, FIG6):
        fast, reference = _both(config.view, *_inputs(config, values, head, placement))
        assert np.max(np.abs(fast.phis - reference.phis)) <= 1e-9, (change, placement)
        np.testing.assert_array_equal(fast.steps, reference.steps)
        np.testing.assert_allclose(fast.mean_abs_td, reference.mean_abs_td, rtol=0, atol=1e-12)


GRID = StateGrid(30, 320, 240)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["observed", "literal"]), st.sampled_from(["step", "demo"]))
def test_fast_path_equals_the_reference_on_random_landscapes(seed, reward, granularity):
    """Random values, goals, visibility and paths, including frames off the grid and unseen frames."""
    rng = np.random.default_rng(seed)
    values = rng.random((2, GRID.n_states)) * (rng.random((2, GRID.n_states)) < 0.7)
    goals = rng.random((2, GRID.n_states)) < 0.05
    landscape = ValueLandscape(GRID, values, goals, 0.9)
    lengths = rng.integers(1, 12, size=30)
    starts = np.r_[0, np.cumsum(lengths)]
    obs = rng.uniform(-1.3, 1.3, size=(starts[-1], 2))
    visible = rng.random(starts[-1]) < 0.85
    objects = rng.integers(0, 2, size=len(lengths))
    view = ViewConfig(reward=reward, granularity=granularity, beta=0.05)
    fast, reference = _both(view, landscape, obs, visible, starts, objects)
    assert np.max(np.abs(fast.phis - reference.phis)) <= 1e-9
    np.testing.assert_array_equal(fast.steps, reference.steps)
    np.testing.assert_allclose(fast.mean_abs_td, reference.mean_abs_td, rtol=0, atol=1e-12)


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_both_engines_refuse_bad_demonstrations_alike():
    landscape = ValueLandscape(GRID, np.ones((1, GRID.n_states)), np.zeros((1, GRID.n_states), bool), 0.9)
    for engine in ("fast", "reference"):
        with pytest.raises(ValueError, match="empty"):
            learn(landscape, ViewConfig(), np.zeros((2, 2)), np.ones(2, bool), np.array([0, 2, 2]), np.zeros(2, int),
                  engine=engine)
        with pytest.raises(ValueError, match="non-finite"):
            learn(landscape, ViewConfig(), np.array([[np.nan, 0.0], [0.0, 0.0]]), np.ones(2, bool),
                  np.array([0, 2]), np.zeros(1, int), engine=engine)
        with pytest.raises(FloatingPointError, match="not finite"):
            learn(landscape, ViewConfig(), np.zeros((3, 2)), np.ones(3, bool), np.array([0, 3]), np.zeros(1, int),
                  phi0=np.array([np.inf, 0, 0, 0, 1, 0]), engine=engine)
    with pytest.raises(ValueError, match="engine='numpy'"):
        learn(landscape, ViewConfig(), np.zeros((3, 2)), np.ones(3, bool), np.array([0, 3]), np.zeros(1, int),
              engine="numpy")


@pytest.mark.slow
def test_a_run_gives_the_same_result_with_either_engine(values, demos):
    config = CONFIG.replace(view={"demos": 600, "eval_every": 200})
    head = demos.head(600)
    fast = run_view_estimation(config, values, head, RunSpec(FIG6, 0, snapshots=True), engine="fast")
    reference = run_view_estimation(config, values, head, RunSpec(FIG6, 0, snapshots=True), engine="reference")
    np.testing.assert_array_equal(fast.phi, reference.phi)
    assert fast.scores == reference.scores
    np.testing.assert_array_equal(fast.curve.phi, reference.curve.phi)
    np.testing.assert_array_equal(fast.transit, reference.transit)


@settings(max_examples=300, deadline=None)
@given(hnp.arrays(np.float64, st.integers(0, 2000), elements=st.floats(-1e6, 1e6, allow_nan=False, width=64)))
def test_the_compiled_sum_is_numpys_pairwise_sum_bit_for_bit(values):
    """fastview._pairwise_sum is np.add.reduce of a contiguous array (blocks of eight, halves above 128)."""
    assert fastview._pairwise_sum(values, 0, len(values)) == np.add.reduce(values)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.integers(1, 300), min_size=1, max_size=12), st.integers(0, 2**32 - 1))
def test_the_per_demonstration_means_are_numpys_bit_for_bit(lengths, seed):
    """The per-demonstration mean |TD error| of granularity "demo" is the reference's numpy mean of the finite
    errors, for demonstrations of any length, with NaN errors, none updated, or no finite error at all."""
    rng = np.random.default_rng(seed)
    starts = np.r_[0, np.cumsum(lengths)].astype(np.int64)
    errors = rng.normal(0.0, 10.0 ** rng.uniform(-4, 1), starts[-1])
    errors[rng.random(len(errors)) < 0.3] = np.nan
    errors[starts[0]:starts[1]] = np.nan if rng.random() < 0.2 else errors[starts[0]:starts[1]]
    steps = rng.integers(0, 3, len(lengths))
    means = np.full(len(lengths), np.nan)
    fastview.demonstration_means(errors, starts, steps, means)
    for d in range(len(lengths)):
        e = errors[starts[d]:starts[d + 1]]
        finite = np.abs(e[np.isfinite(e)])
        expected = np.nan if steps[d] <= 0 or not finite.size else finite.mean()
        assert means[d] == expected or (np.isnan(means[d]) and np.isnan(expected))
