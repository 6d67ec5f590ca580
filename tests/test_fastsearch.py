"""The compiled Nelder-Mead of the minimiser searches (replication.experiments.fastsearch) against scipy's, its
reference: the same end point and the same number of evaluations of J, bit for bit."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from replication import cpu
from replication.config import Config
from replication.experiments import fastsearch, mechanism
from replication.sim.geometry import FIG5, FIG6, SELF, Placement

CONFIG = Config().replace(view={"demos": 300}, mechanism={"demos": 200})


@pytest.fixture(scope="module")
def settings_at(values, demonstration_sets):
    """J at the control, Figs. 5 and 6 and a placement far round the table, on two demonstration sets, with every
    objective form: what the searches minimise."""
    made = {}
    for placement in (SELF, FIG5, FIG6, Placement(150.0, 0.1, 0.3)):
        for seed in (100, 101):
            for form in ("abs", "squared"):
                made[placement, seed, form] = mechanism._Setting(CONFIG, values, demonstration_sets(CONFIG, seed),
                                                                 placement, form)
    return made


def _starts(at, rng, n):
    """The searches' named starts (the identity, T*, the region affine) and seeded perturbations of T*."""
    shapes = at.shapes
    unit, _ = mechanism._scaled(shapes)

    def to_theta(phi_px):
        p = mechanism.affine_matrix(phi_px) @ np.linalg.inv(shapes.oracle)
        linear = p[:2, :2]
        return np.r_[(linear @ shapes.centre + p[:2, 2] - shapes.centre) / shapes.cell,
                     ((linear - np.eye(2)) / unit).ravel()]

    named = [to_theta(phi) for phi in (mechanism.IDENTITY, at.oracle, at.region)]
    return named + [named[1] + rng.normal(0.0, 3.0, 6) for _ in range(n)]


def test_the_pins_are_in_effect_for_the_comparison():
    assert cpu.in_effect()["pinned"]


@pytest.mark.parametrize("evaluations", [1, 6, 7, 8, 9, 30, 150, 400])
def test_the_compiled_search_is_scipys_bit_for_bit(settings_at, evaluations):
    """Every placement, set and form, from the named starts and seeded perturbations, with budgets that end the
    search inside the first simplex (1, 6), right after it (7), in the first iterations and at the stopping rule:
    the same end point to the last bit and the same number of evaluations, counted by J alike."""
    rng = np.random.default_rng(evaluations)
    compared = 0
    for at in settings_at.values():
        for step in (0.5, 2.0):
            for theta0 in _starts(at, rng, 2):
                before = at.j.evaluations
                x_ref, n_ref = mechanism.nelder_mead(at.j, at.shapes, theta0, step, evaluations, engine="scipy")
                counted = at.j.evaluations - before
                x, n = mechanism.nelder_mead(at.j, at.shapes, theta0, step, evaluations)
                assert n == n_ref == counted and at.j.evaluations - before == 2 * counted
                assert x.tobytes() == x_ref.tobytes(), (x, x_ref)
                compared += 1
    assert compared == len(settings_at) * 2 * 5


def test_an_unknown_engine_is_refused_by_name(settings_at):
    at = next(iter(settings_at.values()))
    with pytest.raises(ValueError, match=r"engine='simplex' is not allowed: expected one of fast, scipy"):
        mechanism.nelder_mead(at.j, at.shapes, np.zeros(6), 0.5, 10, engine="simplex")


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-50, 50), min_size=6, max_size=6), st.lists(st.floats(-3, 3), min_size=6, max_size=6))
def test_the_compiled_coordinates_are_the_searches_bit_for_bit(theta, oracle):
    """fastsearch.to_phi is _scaled's theta -> T, to the last bit (signed zeros included)."""
    shapes = mechanism.Shapes(np.array(oracle) + [1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
                              np.array([[100.0, 100.0], [160.0, 90.0], [130.0, 150.0]]), np.array([320 / 30, 8.0]))
    unit, to_phi = mechanism._scaled(shapes)
    out = np.empty(6)
    fastsearch.to_phi(np.array(theta), unit, shapes.centre, shapes.cell, shapes.oracle, out)
    assert out.tobytes() == to_phi(np.array(theta)).tobytes()


def test_the_simplex_is_sorted_as_numpy_sorts_it_nan_last_and_ties_in_order():
    fsim = np.array([3.0, np.nan, 1.0, 3.0, -np.inf, 1.0, np.inf])
    sim = np.arange(7.0)[:, None] * np.ones((7, 6))
    order = np.argsort(fsim)
    expected_sim, expected_f = sim[order], fsim[order]
    fastsearch._sort(sim, fsim)
    np.testing.assert_array_equal(fsim, expected_f)
    np.testing.assert_array_equal(sim, expected_sim)
