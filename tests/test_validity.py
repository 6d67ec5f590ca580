"""Decisions 24 and 25: the validity check of the criteria and the functional criterion, as pure functions on small
hand-made tables, and the functional episodes against the imitation stage's (replication.studies.validity,
replication.experiments.functional)."""

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from replication.config import Config
from replication.engine.cache import Cache
from replication.engine.pipeline import Call, Pipeline
from replication.experiments import functional, recognition
from replication.experiments.baselines import collapsed
from replication.model.view import apply_affine
from replication.sim.geometry import FIG6, SELF, Scene
from replication.studies import STAGES
from replication.studies.validity import calibrate_d, judgeable, validity_table

WHERE = {"reading": "default", "series": "rotation", "back_m": 0.0, "right_m": 0.0}


def _episodes(rows):
    """Oracle-homography episodes: (angle, touched, excursion) each."""
    return pd.DataFrame([{**WHERE, "angle_deg": a, "map": "oracle_homography", "touched": t, "excursion_cells": e}
                         for a, t, e in rows])


def test_d_is_the_largest_per_placement_bound_at_which_the_oracle_homography_reaches_its_share():
    """Per placement seen whole, the smallest d with the share of episodes touching within d; d is their largest;
    a placement not seen whole does not calibrate, and one where too few touch gives an infinite d."""
    episodes = _episodes([(30.0, True, e) for e in (0.5, 1.0, 1.5, 9.0)]
                         + [(60.0, True, e) for e in (0.2, 0.4, 2.5, 2.6)]
                         + [(90.0, False, 0.1)] * 4)
    seen = pd.DataFrame([{**WHERE, "angle_deg": a, "whole": w} for a, w in ((30.0, True), (60.0, True), (90.0, False))])
    d, table = calibrate_d(episodes, seen, 0.75)
    assert d == 2.5 and table.set_index("angle_deg").d_cells.to_dict() == {30.0: 1.5, 60.0: 2.5}
    assert table.set_index("angle_deg").sets_d.to_dict() == {30.0: False, 60.0: True}
    assert calibrate_d(episodes, seen, 1.0)[0] == 9.0
    none_touch = seen.assign(whole=[False, False, True])
    assert calibrate_d(episodes, none_touch, 0.75)[0] == np.inf


@pytest.mark.parametrize("passes, control, ok, reason", [
    ({"oracle_affine": True, "collapsed": False, "identity": False}, False, True, ""),
    ({"oracle_affine": False, "collapsed": False, "identity": False}, False, False, "the oracle affine fails it"),
    ({"oracle_affine": None, "collapsed": None, "identity": False}, False, False, "cannot be formed"),
    ({"oracle_affine": True, "collapsed": True, "identity": False}, False, False, "the collapsed triangle passes it"),
    ({"oracle_affine": True, "collapsed": False, "identity": True}, False, False, "the identity passes it"),
    ({"oracle_affine": True, "collapsed": False, "identity": True}, True, True, ""),
    ({"oracle_affine": False, "collapsed": True, "identity": True}, False, False,
     "the oracle affine fails it; the collapsed triangle passes it; the identity passes it")])
def test_a_criterion_judges_a_placement_only_where_the_oracle_passes_and_the_bad_maps_fail(passes, control, ok,
                                                                                            reason):
    found, why = judgeable(passes, control)
    assert found == ok and reason in why and (why == "") == ok


def test_the_validity_table_names_every_baseline_and_the_reason():
    """One placement where the oracle fails, one where everything fails (the collapsed triangle and the identity
    too), one where the check passes, and the control, where the identity may pass."""
    rates = {30.0: {"oracle_affine": 0.0, "collapsed": 0.0, "identity": 0.0, "learned": 0.0},
             60.0: {"oracle_affine": 0.0, "collapsed": 1.0, "identity": 1.0, "learned": 1.0},
             90.0: {"oracle_affine": 1.0, "collapsed": 0.0, "identity": 0.0, "learned": 1.0},
             0.0: {"oracle_affine": 1.0, "collapsed": 0.0, "identity": 1.0, "learned": 1.0}}
    geometric = pd.DataFrame([{**WHERE, "angle_deg": a, "map": m, "rate": r} for a, by in rates.items()
                              for m, r in by.items()])
    summary = pd.DataFrame([{**WHERE, "angle_deg": a, "map": m, "registered": r, "registered_met": r > 0.5,
                             "functional": r, "functional_met": r > 0.5}
                            for a, by in rates.items() for m, r in by.items()])
    table = validity_table(geometric, summary)
    assert set(table.criterion) == {"geometric", "imitation", "functional"}
    for _, rows in table.groupby("criterion"):
        by = rows.set_index("angle_deg")
        assert by.judgeable.to_dict() == {30.0: False, 60.0: False, 90.0: True, 0.0: True}
        assert by.reason[30.0] == "the oracle affine fails it"
        assert by.reason[60.0] == ("the oracle affine fails it; the collapsed triangle passes it; "
                                   "the identity passes it")
        assert np.isnan(by.oracle_homography_rate[90.0]) and by.oracle_homography_passes.isna().all()


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.floats(-50, 50), st.floats(-50, 50)), min_size=3, max_size=12, unique=True),
       st.floats(0.5, 2.0), st.floats(-3.0, 3.0))
def test_the_collapsed_map_is_the_oracle_followed_by_the_principal_axis(points, scale, shift):
    """Through an affine that maps the observed points exactly onto the truth, the collapsed map gives the
    collapsed baseline of decision 21: the truth projected onto its principal axis."""
    truth = np.asarray(points, float)
    if np.linalg.svd(truth - truth.mean(0), compute_uv=False)[-1] < 1e-3:
        return
    phi = np.array([scale, 0.0, shift, 0.0, scale, -shift])
    observed = (truth - [shift, -shift]) / scale
    found = apply_affine(functional.collapsed_map(phi, truth), observed)
    np.testing.assert_allclose(found, collapsed(truth), atol=1e-8 * (1 + np.abs(truth).max()))


def test_the_path_excursion_is_the_largest_distance_from_the_imitated_path_to_the_true_one():
    truth = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
    path = np.array([[0.0, 5.0], [10.0, 0.0], [30.0, 0.0]])
    assert functional.path_excursion(path, truth, np.array([5.0, 5.0])) == 2.0
    assert np.isnan(functional.path_excursion(path[:0], truth, np.array([5.0, 5.0])))


def test_the_nearest_reachable_pose_is_the_pose_itself_where_reachable_and_on_the_reach_elsewhere():
    scene = Config().scene
    robot = Scene(scene).self_view
    cell = np.array([scene.image_width, scene.image_height]) / 30
    limits = robot.joint_limits
    q = limits.mean(axis=1)
    target = robot.palm_pixels(q[None])[0][0]
    found = functional.nearest_reachable(scene, target, cell)
    assert np.linalg.norm((robot.palm_pixels(found[None])[0][0] - target) / cell) < 0.05
    far = target + np.array([10.0, 0.0]) * cell  # ten cells to the side
    near = functional.nearest_reachable(scene, far, cell)
    assert np.all((near >= limits[:, 0] - 1e-12) & (near <= limits[:, 1] + 1e-12))
    grid_q, grid_uv = functional._pose_grid(scene)
    best = np.nanmin(np.linalg.norm((grid_uv - far) / cell, axis=1))
    assert np.linalg.norm((robot.palm_pixels(near[None])[0][0] - far) / cell) <= best + 1e-12


@pytest.fixture(scope="module")
def quick(shared_cache_dir):
    return Pipeline(Config.quick_config(), STAGES, Cache(shared_cache_dir))


@pytest.mark.parametrize("placement", [SELF, FIG6])
def test_decision_22_as_the_functional_stage_runs_it_is_the_imitation_stages_own(quick, gl, placement):
    """The functional stage runs decision 22's episodes again (from the mapped start where it is reachable): for the
    four maps of the imitation stage, every episode's named object and success are the imitation stage's, and a
    reachable start is where decision 22 starts."""
    seed = quick.config.evaluation.first_seed
    imitation = quick.compute([Call("imitation", quick.config, recognition.ImitationSpec(placement, seed))], "i")[0]
    found = quick.compute([Call("functional", quick.config, functional.FunctionalSpec(placement, seed, True))], "f")[0]
    assert set(found.named) >= set(recognition.IMITATION_MAPS) | {"region_affine", "minimiser", "collapsed"}
    for name in recognition.IMITATION_MAPS:
        np.testing.assert_array_equal(found.named[name], imitation.recognised[name])
        np.testing.assert_array_equal(found.registered[name], imitation.success[name])
        reachable = found.reachable[name]
        # a reachable start is decision 22's own: the shift is only the palm sphere's image centre against the
        # back-projected point (a few hundredths of a cell)
        assert np.all(found.start_shift_cells[name][reachable] < 0.1)
        assert np.all(found.touched[name] >= found.registered[name])
