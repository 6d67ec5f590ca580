"""The objective J and its landscape (replication.model.objective, replication.experiments.mechanism), the coordinates of T, the
like-me control and the selection rules (replication.experiments.selection)."""

import dataclasses

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from replication.config import Config
from replication.experiments.mechanism import ObjectiveSpec, Shapes, _scaled, objective_landscape
from replication.experiments.runs import learner_coordinates
from replication.experiments.selection import choose_learner, choose_palm, gap, literal
from replication.model import fastview
from replication.model.demonstrations import DemonstrationSet, demonstration_set
from replication.model.objective import FORMS, Objective, j_ratio, objective_reference, step_errors
from replication.model.perception import perceive_frames
from replication.model.view import Coordinates, ValueLandscape, affine_matrix, apply_affine
from replication.sim.geometry import FIG5, FIG6, SELF

CONFIG = Config().replace(view={"demos": 300})


@pytest.fixture(scope="module")
def demos(demonstration_sets):
    return demonstration_sets(CONFIG, 100)


def _landscape(values):
    mdp, learned = values.observer.mdp, values.observer.learned
    return ValueLandscape(mdp.grid, learned.values, mdp.goals, CONFIG.value.gamma)


@pytest.mark.parametrize(("form", "reward"), [(form, reward) for form in FORMS for reward in ("observed", "literal")
                                                if not (form == "monte_carlo" and reward == "literal")])
def test_the_compiled_objective_equals_the_reference(values, demos, form, reward):
    frames = perceive_frames(CONFIG, FIG5, demos)
    landscape = _landscape(values)
    rng = np.random.default_rng(0)
    phis = np.array([1, 0, 0, 0, 1, 0.0]) + rng.normal(0, [0.1, 0.1, 8, 0.1, 0.1, 8], size=(12, 6))
    j = Objective(landscape, frames, reward, form)
    fast = j(phis)
    reference = [objective_reference(landscape, frames, phi, reward, form) for phi in phis]
    np.testing.assert_allclose(fast, reference, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(fast, fastview.objective(*j._args, phis, *j._rest))  # the kernel of before
    np.testing.assert_array_equal([j.one(phi) for phi in phis], fast)


FORMS_AND_REWARDS = [(form, reward) for form in FORMS for reward in ("observed", "literal")
                     if not (form == "monte_carlo" and reward == "literal")]
#: Maps of pixels from near the identity to far off the grid (shifts of up to a few images, flips, collapses).
maps = st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(-600, 600), st.floats(-2, 2), st.floats(-2, 2),
                 st.floats(-600, 600))


@pytest.fixture(scope="module")
def settings_of(values, demos):
    """(landscape, frames) at Figs. 5 and 6 and the control, the Fig. 6 set with every fifth frame dropped too."""
    landscape = _landscape(values)
    out = {placement: (landscape, perceive_frames(CONFIG, placement, demos.head(80))) for placement in (FIG5, FIG6, SELF)}
    frames = out[FIG6][1]
    out["dropped"] = (landscape, dataclasses.replace(frames, visible=frames.visible & (np.arange(len(frames.q)) % 5 > 0)))
    return out


@settings(max_examples=60, deadline=None)
@given(maps, st.sampled_from(FORMS_AND_REWARDS), st.sampled_from([FIG5, FIG6, SELF, "dropped"]))
def test_one_compiled_j_serves_every_caller_and_equals_the_reference(settings_of, phi, form_reward, where):
    """Objective.__call__ (landscapes, budget segments) and Objective.one (the searches) give the kernel of before
    (fastview.objective) bit for bit, and the numpy reference within a relative 1e-12 (its mean sums pairwise)."""
    (form, reward), (landscape, frames) = form_reward, settings_of[where]
    j, phi = Objective(landscape, frames, reward, form), np.array(phi)
    before = fastview.objective(*j._args, phi[None], *j._rest)
    np.testing.assert_array_equal(j(phi), before)
    np.testing.assert_array_equal(j(np.stack([phi, phi])), np.r_[before, before])
    assert type(j.one(phi)) is float and np.array_equal(j.one(phi), before[0], equal_nan=True)
    np.testing.assert_allclose(before[0], objective_reference(landscape, frames, phi, reward, form), rtol=1e-12,
                               atol=0)


@settings(max_examples=40, deadline=None)
@given(maps, st.sampled_from(["observed", "literal"]), st.sampled_from([FIG5, FIG6, SELF, "dropped"]),
       st.booleans())
def test_the_compiled_step_terms_equal_the_reference_bit_for_bit(settings_of, phi, reward, where, truth):
    """Eq. (6) at every step (the landscape's truth and oracle terms): Objective.step_errors equals the numpy
    step_errors exactly, at the true positions or at T o_x for a drawn T."""
    landscape, frames = settings_of[where]
    positions = frames.truth if truth else apply_affine(np.array(phi), frames.observed)
    reference = step_errors(landscape, frames, positions, reward)
    fast = Objective(landscape, frames, reward).step_errors(frames, positions)
    for field in dataclasses.fields(reference):
        np.testing.assert_array_equal(getattr(fast, field.name), getattr(reference, field.name))
        assert getattr(fast, field.name).dtype == getattr(reference, field.name).dtype


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-5, 5), min_size=6, max_size=6))
def test_the_searches_coordinates_repeat_shapes_change_bit_for_bit(theta):
    """The searches' theta -> T, with its constants made once, is Shapes.change as the searches called it."""
    oracle = np.array([0.9, 0.1, 12.0, -0.05, 1.1, -7.0])
    shapes = Shapes(oracle, np.array([[100.0, 100.0], [160.0, 90.0], [130.0, 150.0]]), np.array([320 / 30, 8.0]))
    unit, to_phi = _scaled(shapes)
    theta = np.array(theta)
    before = shapes.change(tx=theta[0], ty=theta[1], linear=np.eye(2) + unit * theta[2:].reshape(2, 2))
    np.testing.assert_array_equal(to_phi(theta), before)


def test_the_timings_of_j_compare_like_with_like(values, demos):
    """j_ratio (for the benchmark) times the old call, the new ones and the reference on the same maps."""
    out = j_ratio(_landscape(values), perceive_frames(CONFIG, FIG5, demos.head(20)), n=5, reference_n=1, rounds=1)
    assert out["bitwise_one"] and out["bitwise_batch"] and out["bitwise_terms"]
    assert out["reference_max_rel"] <= 1e-12 and out["before_over_one"] > 0


def test_the_monte_carlo_form_needs_the_observed_touch(values, demos):
    frames = perceive_frames(CONFIG, FIG5, demos.head(3))
    with pytest.raises(ValueError, match="observed"):
        Objective(_landscape(values), frames, "literal", "monte_carlo")
    with pytest.raises(ValueError, match="form='cubic'"):
        Objective(_landscape(values), frames, "observed", "cubic")


def test_the_minimiser_search_is_deterministic_for_a_seed(values, demos):
    config = CONFIG.replace(mechanism={"demos": 200, "max_evaluations": 150, "starts": 4, "slice_points": 3,
                                       "map_points": 3})
    spec = ObjectiveSpec("fig6", FIG6, 100)
    first = objective_landscape(config, values, demos, spec)
    second = objective_landscape(config, values, demos, spec)
    assert [m.start for m in first.minima] == ["identity", "oracle", "region", "perturbed 1"]
    for a, b in zip(first.minima, second.minima, strict=True):
        assert a.j_start == b.j_start and a.evaluations == b.evaluations
        np.testing.assert_array_equal(a.end.phi_px, b.end.phi_px)
    other = objective_landscape(config, values, demos, dataclasses.replace(spec, seed=101))
    assert not np.array_equal(first.minima[3].end.phi_px, other.minima[3].end.phi_px)  # the starts follow the seed


def test_the_minimiser_is_no_worse_than_its_starts(values, demos):
    config = CONFIG.replace(mechanism={"demos": 200, "max_evaluations": 200})
    result = objective_landscape(config, values, demos, ObjectiveSpec("fig5", FIG5, 100, landscape=False))
    for minimum in result.minima:
        assert minimum.end.j <= minimum.j_start + 1e-12
    assert result.markers["minimiser"].j == min(m.end.j for m in result.minima)


finite = st.floats(-3, 3)


@settings(max_examples=100, deadline=None)
@given(finite, finite, st.floats(0.5, 1.5), st.floats(0.5, 1.5), st.floats(-40, 40))
def test_a_maps_shape_is_read_back_from_it(tx, ty, sx, sy, rotation):
    """Shapes.shape inverts Shapes.change: the shift of the centre, and the scales and angle of an unsheared map."""
    oracle = np.array([0.9, 0.1, 12.0, -0.05, 1.1, -7.0])
    shapes = Shapes(oracle, np.array([[100.0, 100.0], [160.0, 90.0], [130.0, 150.0]]), np.array([320 / 30, 8.0]))
    shape = shapes.shape(shapes.change(tx, ty, sx, sy, 0.0))
    np.testing.assert_allclose(shape[:4], [tx, ty, sx, sy], atol=1e-9)
    turned = shapes.shape(shapes.change(tx, ty, 1.0, 1.0, rotation))
    np.testing.assert_allclose(turned[[0, 1, 4, 5]], [tx, ty, 1.0, rotation], atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 320), st.floats(0, 240)), min_size=3, max_size=12, unique=True),
       st.tuples(st.floats(0.5, 1.5), st.floats(-0.3, 0.3), finite, st.floats(-0.3, 0.3), st.floats(0.5, 1.5), finite))
def test_coordinates_round_trip_and_conjugate_maps(points, phi):
    points = np.array(points)
    if np.linalg.eigvalsh(np.cov(points.T)).min() < 1.0:
        return  # a degenerate spread: the learner would keep watching (runs.learner_coordinates)
    phi = np.array(phi)
    for coords in (Coordinates.normalised(320, 240), Coordinates.pixels(), Coordinates.standardised(points)):
        np.testing.assert_allclose(coords.to_pixels(coords.from_pixels(points)), points, atol=1e-9)
        np.testing.assert_allclose(coords.phi_in_pixels(np.array([1, 0, 0, 0, 1, 0.0])), [1, 0, 0, 0, 1, 0],
                                   atol=1e-12)
        in_px = coords.phi_in_pixels(phi)
        np.testing.assert_allclose(apply_affine(in_px, points),
                                   coords.to_pixels(apply_affine(phi, coords.from_pixels(points))), atol=1e-7)
        np.testing.assert_allclose(coords.phi_from_pixels(in_px), phi, atol=1e-9)
    standard = Coordinates.standardised(points).from_pixels(points)
    np.testing.assert_allclose(standard.mean(axis=0), 0, atol=1e-9)
    np.testing.assert_allclose(np.cov(standard.T), np.eye(2), atol=1e-9)


def test_standardised_coordinates_use_only_the_first_demonstrations(values, demos):
    config = CONFIG.replace(view={"coords": "standardised", "standardise_demos": 50})
    frames = perceive_frames(config, FIG5, demos)
    coords, watched = learner_coordinates(config, frames)
    assert watched == 50
    later = dataclasses.replace(frames, observed=np.where(np.arange(len(frames.q))[:, None] >= frames.starts[50],
                                                          frames.observed + 37.0, frames.observed))
    again, _ = learner_coordinates(config, later)
    np.testing.assert_array_equal(coords.matrix, again.matrix)
    np.testing.assert_array_equal(coords.offset, again.offset)


def test_like_me_demonstrations_climb_the_observers_own_values(values):
    """In the true self view every like-me frame sits in the next cell of the observer's own greedy path."""
    config = CONFIG.replace(view={"demonstrations": "like_me", "demos": 40, "coords": "normalised",
                                  "standardise_demos": 20},
                            evaluation={"rendered_check_demos": 20})
    demos = demonstration_set(config, values, 0)
    frames = perceive_frames(config, SELF, demos)
    mdp, learned = values.observer.mdp, values.observer.learned.values
    states = mdp.grid.hash(frames.truth)
    for d, k in enumerate(demos.objects):
        path = states[demos.starts[d]:demos.starts[d + 1]]
        assert mdp.goals[k][path[-1]] and not mdp.goals[k][path[:-1]].any()
        np.testing.assert_allclose(learned[k][path[1:]], learned[k][path[:-1]] / config.value.gamma, rtol=1e-5)


def test_the_selection_rules_choose_by_their_medians_and_break_ties_in_order():
    palms = pd.DataFrame({"palm": ["scaled"] * 3 + ["equal"] * 3, "seed": [1, 2, 3] * 2,
                          "minimiser_rms_cells": [0.8, 0.9, 0.1, 0.2, 0.3, 5.0]})
    assert choose_palm(palms, ("scaled", "equal")) == "equal"  # medians 0.8 and 0.3; means would choose scaled
    tied = palms.assign(minimiser_rms_cells=0.5)
    assert choose_palm(tied, ("scaled", "equal")) == "scaled"
    learning = pd.DataFrame({"coords": ["normalised", "normalised", "standardised", "standardised"],
                             "beta": [0.01, 0.01, 0.01, 0.01], "gap": [0.02, 0.04, 0.01, 0.05]})
    assert choose_learner(learning, [("normalised", 0.01), ("standardised", 0.01)]) == ("normalised", 0.01)
    assert gap(0.03, 0.05) == 0.0 and gap(0.05, 0.03) == pytest.approx(0.02)


def test_the_paper_literal_reading_is_the_previous_default():
    config = literal(Config())
    assert (config.scene.palm, config.view.coords, config.view.beta) == ("scaled", "normalised", 0.01)
    assert dataclasses.replace(config.scene, palm=Config().scene.palm) == Config().scene


def test_triangle_frames_form_a_set(values):
    """The evaluation triangle as a one-demonstration set is what the runs and the landscape perceive."""
    from replication.model.demonstrations import triangle

    tri = DemonstrationSet.from_paths([triangle(CONFIG)], [-1])
    assert len(tri) == 1 and tri.starts.tolist() == [0, 3 * CONFIG.view.triangle_frames + 1]
    assert affine_matrix(np.array([1, 0, 0, 0, 1, 0.0]))[2].tolist() == [0, 0, 1]
