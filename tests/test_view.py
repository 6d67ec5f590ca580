"""View estimation, eqs. (5)-(9): the affine map, the TD error, the numerical gradient, and learning."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from replication.config import Config, ViewConfig
from replication.experiments.results import RunSpec
from replication.experiments.runs import run_view_estimation
from replication.model.demonstrations import demonstration_set
from replication.model.value import StateGrid, learn_robot_values
from replication.model.view import (
    IDENTITY,
    ValueLandscape,
    ViewEstimator,
    affine_matrix,
    apply_affine,
    invert_affine,
    perturbations,
    perturbed_points,
    step_gradients,
    td_errors,
)
from replication.sim.geometry import SELF

GRID = StateGrid(30, 320, 240)
finite = st.floats(-3, 3, allow_nan=False)


def well_conditioned_phi():
    # |off-diagonal| <= 0.2 < diagonal >= 0.5 keeps the determinant >= 0.21: invertible and well conditioned
    return st.tuples(st.floats(0.5, 2), st.floats(-0.2, 0.2), finite, st.floats(-0.2, 0.2), st.floats(0.5, 2),
                     finite).map(np.array)


@settings(max_examples=200, deadline=None)
@given(well_conditioned_phi(), st.lists(st.tuples(finite, finite), min_size=1, max_size=10))
def test_affine_map_and_its_inverse_round_trip(phi, points):
    x = np.array(points)
    back = apply_affine(invert_affine(phi), apply_affine(phi, x))
    np.testing.assert_allclose(back, x, atol=1e-8)


@settings(max_examples=100, deadline=None)
@given(well_conditioned_phi(), st.lists(st.tuples(finite, finite), min_size=1, max_size=5))
def test_apply_affine_is_the_matrix_of_sec_II_E(phi, points):
    x = np.array(points)
    homogeneous = np.c_[x, np.ones(len(x))] @ affine_matrix(phi).T
    np.testing.assert_allclose(apply_affine(phi, x), homogeneous[:, :2], atol=1e-12)
    assert np.all(affine_matrix(phi)[2] == [0, 0, 1])


@settings(max_examples=100, deadline=None)
@given(well_conditioned_phi(), st.lists(st.tuples(finite, finite), min_size=1, max_size=5), st.floats(1e-5, 1e-2))
def test_perturbed_points_equal_the_twelve_perturbed_maps(phi, points, delta):
    x = np.array(points)
    fast = perturbed_points(phi, x, delta)
    slow = apply_affine(perturbations(phi, delta), x).reshape(12, len(x), 2)
    np.testing.assert_allclose(fast[0], apply_affine(phi, x), atol=1e-12)
    np.testing.assert_allclose(fast[1:], slow, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.floats(0, 320), st.floats(0, 240), st.floats(-2, 2), st.floats(-2, 2))
def test_interpolation_is_linear_between_cell_centres(u, v, a, b):
    """Eq. (8) reproduces any affine function of position exactly inside the grid of cell centres."""
    centres = GRID.centres_px()
    values = a * centres[:, 0] + b * centres[:, 1]
    cell = GRID.cell_px
    u = np.clip(u, cell[0] / 2, 320 - cell[0] / 2)
    v = np.clip(v, cell[1] / 2, 240 - cell[1] / 2)
    assert GRID.interpolate(values, np.array([u, v])) == pytest.approx(a * u + b * v, abs=1e-9)


def test_interpolation_is_zero_beyond_the_grid_and_exact_at_centres():
    values = np.random.default_rng(0).random(GRID.n_states)
    np.testing.assert_allclose(GRID.interpolate(values, GRID.centres_px()), values, atol=1e-12)
    assert GRID.interpolate(values, np.array([-50.0, -50.0])) == 0
    assert GRID.interpolate(values, np.array([np.nan, 3.0])) == 0


def landscape_from(function, gamma=0.9):
    centres = GRID.centres_px()
    values = function(centres)[None]
    return ValueLandscape(GRID, values, np.zeros_like(values, bool), gamma)


def test_trajectory_consistent_with_the_values_has_zero_td_error():
    """Construct V so that consecutive frames sit on values v, v/gamma, ..., 1: eq. (6) gives zeros."""
    gamma = 0.8
    centres = GRID.centres_px()
    frames_states = [10 * 30 + 5, 10 * 30 + 6, 10 * 30 + 7, 10 * 30 + 8]
    values = np.zeros(GRID.n_states)
    for k, s in enumerate(frames_states):
        values[s] = gamma ** (len(frames_states) - 1 - k)
    land = ValueLandscape(GRID, values[None], np.zeros((1, GRID.n_states), bool), gamma)
    x = (centres[frames_states] - [160, 120]) / [160, 120]
    np.testing.assert_allclose(td_errors(land, 0, x, "observed"), 0.0, atol=1e-12)


def bilinear_gradient(land, x):
    """dV/dx of the bilinear interpolant inside a cell, from its four corner values (normalised coordinates)."""
    g = (np.asarray(x) * [160, 120] + [160, 120]) / GRID.cell_px - 0.5
    c0, r0 = np.floor(g).astype(int)
    wx, wy = g - [c0, r0]
    v = land.values[0].reshape(30, 30)
    dv_dgx = (1 - wy) * (v[r0, c0 + 1] - v[r0, c0]) + wy * (v[r0 + 1, c0 + 1] - v[r0 + 1, c0])
    dv_dgy = (1 - wx) * (v[r0 + 1, c0] - v[r0, c0]) + wx * (v[r0 + 1, c0 + 1] - v[r0, c0 + 1])
    # g = x * half / cell + const, so dg/dx = half / cell
    return np.array([dv_dgx, dv_dgy]) * np.array([160, 120]) / GRID.cell_px


def test_central_differences_match_the_analytic_subgradient_away_from_cell_edges():
    """Eq. (9) against d|dV|/dphi of the piecewise-linear interpolated V, at points inside cells."""
    rng = np.random.default_rng(3)
    values = rng.random(GRID.n_states)
    land = ValueLandscape(GRID, values[None], np.zeros((1, GRID.n_states), bool), 0.9)
    config = ViewConfig(delta_phi=1e-6)
    checked = 0
    for _ in range(50):
        # two frames strictly inside the cell-centre lattice cells (away from the kinks of the interpolant)
        cells = rng.integers(2, 27, size=(2, 2))
        frac = rng.uniform(0.2, 0.8, size=(2, 2))
        px = (cells + 0.5 + frac) * GRID.cell_px
        obs = (px - [160, 120]) / [160, 120]
        phi = IDENTITY.copy()
        grads, errors = step_gradients(land, 0, phi, obs, np.array([True, True]), config)
        # analytic: dV/dx by finite-free bilinear derivative, chain rule through T
        d0, d1 = bilinear_gradient(land, obs[0]), bilinear_gradient(land, obs[1])
        e0 = errors[0]
        if abs(e0) < 1e-6:
            continue
        homogeneous = np.r_[obs[0], 1.0]
        homogeneous1 = np.r_[obs[1], 1.0]
        expected = np.zeros(6)
        for p, (i, j) in enumerate(((0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2))):
            expected[p] = np.sign(e0) * (0.9 * d1[i] * homogeneous1[j] - d0[i] * homogeneous[j])
        np.testing.assert_allclose(grads[0], expected, rtol=1e-4, atol=1e-6)
        checked += 1
    assert checked >= 40


def test_learning_recovers_a_known_transformation_on_a_smooth_landscape():
    """A smooth bowl of values and a known T*: descending |TD error| from the identity recovers T*.

    Each demonstration runs straight to the goal in the true self view, with
    V rising by exactly 1/gamma per frame, so T* has zero TD error.  The bowl
    is elongated: a round one would not change under rotations about the goal.
    """
    gamma, width = 0.9, np.array([70.0, 120.0])
    goal_px = np.array([170.0, 125.0])
    land = landscape_from(lambda p: np.exp(-np.sum(((p - goal_px) / width) ** 2, axis=-1)), gamma)
    true_phi = np.array([0.92, 0.05, 0.06, -0.04, 1.07, -0.05])
    inverse = invert_affine(true_phi)
    rng = np.random.default_rng(0)
    config = ViewConfig(granularity="demo", beta=0.05, demos=4000)
    estimator = ViewEstimator(land, config)
    half = np.array([160.0, 120.0])
    for _ in range(config.demos):
        direction = rng.normal(size=2)
        direction /= np.linalg.norm(direction)
        v0 = rng.uniform(0.3, 0.7)
        values = np.minimum(v0 * gamma ** -np.arange(30), 1.0)
        values = values[: np.argmax(values >= 1.0) + 1]
        radius = np.sqrt(-np.log(values)) / np.linalg.norm(direction / width)
        path_px = goal_px + radius[:, None] * direction
        path = (path_px - half) / half
        estimator.observe(0, apply_affine(inverse, path), np.ones(len(path), bool))
    assert np.abs(estimator.phi - true_phi).max() < 0.05, estimator.phi


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_bad_input_raises_clear_errors():
    land = landscape_from(lambda p: np.ones(len(p)))
    estimator = ViewEstimator(land, ViewConfig())
    with pytest.raises(ValueError, match="empty"):
        estimator.observe(0, np.zeros((0, 2)), np.zeros(0, bool))
    with pytest.raises(ValueError, match="non-finite"):
        estimator.observe(0, np.array([[np.nan, 0.0], [0.0, 0.0]]), np.array([True, True]))
    estimator.phi = np.array([np.inf, 0, 0, 0, 1, 0])
    with pytest.raises(FloatingPointError, match="not finite"):
        estimator.observe(0, np.zeros((3, 2)), np.ones(3, bool))


@pytest.mark.slow
def test_observer_in_the_demonstrators_place_keeps_T_near_identity():
    """With the observer in the demonstrator's place the identity is right; learning must not leave it.

    It does not stay exactly there: the TD objective is biased (the report's discussion), and per-step
    updates chatter. After 3000 demonstrations seeds 0-7 end 0.61-1.56 cells from the truth, with every
    parameter within 0.32 of the identity (measured). The bounds guard against collapse into the zero-value
    region, which moves translation terms by 0.7 or more and the triangle error past 10 cells.
    """
    config = Config().replace(view={"demos": 3000, "eval_every": 500})
    values = learn_robot_values(config)
    result = run_view_estimation(config, values, demonstration_set(config, values, 0), RunSpec(SELF, 0))
    assert result.scores["identity"].rms_cells < 0.05
    assert result.scores["td"].rms_cells < 2.5
    assert result.scores["td"].vertices_in_goal == 3
    assert np.max(np.abs(result.phi - IDENTITY)) < 0.5
