"""The triangle test's shape scores (decision 21), the collapsed baseline, and the exact intervals (decision 16)."""

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from replication.config import Config
from replication.experiments.baselines import collapsed
from replication.experiments.metrics import goal_regions, procrustes_distance, score_triangle, signed_area
from replication.model.demonstrations import DemonstrationSet, triangle, triangle_vertices
from replication.model.perception import perceive_frames
from replication.model.value import learn_robot_values
from replication.sim.geometry import SELF
from replication.studies.stats import binomial_interval, with_rate

angles = st.floats(-np.pi, np.pi)
scales = st.floats(0.2, 5.0)
shifts = st.floats(-50, 50)


def _rotation(theta: float) -> np.ndarray:
    return np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])


def _shape(seed: int, n: int = 12) -> np.ndarray:
    """A random, clearly two-dimensional, non-symmetric point set."""
    points = np.random.default_rng(seed).normal(size=(n, 2)) * [4.0, 1.5]
    return points + np.linspace(0, 3, n)[:, None] ** 2 * [0.3, 0.0]


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10**6), angles, scales, shifts, shifts)
def test_procrustes_distance_ignores_a_similarity_and_sees_a_mirror(seed, theta, scale, dx, dy):
    truth = _shape(seed)
    moved = scale * truth @ _rotation(theta).T + [dx, dy]
    assert procrustes_distance(moved, truth) < 1e-9
    mirrored = moved * [-1.0, 1.0]
    assert procrustes_distance(mirrored, truth) > 1e-3
    assert 0.0 <= procrustes_distance(np.random.default_rng(seed + 1).normal(size=truth.shape), truth) <= 1.0


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10**6), angles, scales)
def test_signed_area_scales_with_the_square_and_flips_with_a_mirror(seed, theta, scale):
    corners = _shape(seed, 3)
    moved = scale * corners @ _rotation(theta).T
    np.testing.assert_allclose(signed_area(moved), scale**2 * signed_area(corners), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(signed_area(moved * [-1, 1]), -signed_area(moved), rtol=1e-9, atol=1e-12)


@pytest.fixture(scope="module")
def scoring():
    config = Config.quick_config()
    mdp = learn_robot_values(config).observer.mdp
    return config, mdp, goal_regions(mdp, config.evaluation.goal_dilation)


def _triangle_path(config, corners: np.ndarray) -> np.ndarray:
    n = config.view.triangle_frames
    t = np.arange(n)[:, None] / n
    sides = [corners[k] + t * (corners[(k + 1) % 3] - corners[k]) for k in range(3)]
    return np.concatenate([*sides, corners[:1]])


def test_the_collapsed_triangle_fails_whatever_the_threshold(scoring):
    """Collapsed onto its principal axis, the true triangle keeps its corners near their goals and a small RMS
    error, but no RMS threshold lets it succeed: the shape guard refuses its zero area (decision 21)."""
    config, mdp, regions = scoring
    tri = perceive_frames(config, SELF, DemonstrationSet.from_paths([triangle(config)], [-1]))
    line = collapsed(tri.truth)
    lenient = config.replace(evaluation={"success_rms_cells": 100.0, "goal_dilation": 10})
    score = score_triangle(lenient, mdp, line, tri.truth, tri.visible)
    assert score.rms_cells < 100 and score.vertices_in_goal == 3
    assert abs(score.area_ratio) < 1e-9 and not score.shape_ok and not score.success
    truth_score = score_triangle(lenient, mdp, tri.truth, tri.truth, tri.visible)
    assert truth_score.success and truth_score.area_ratio == pytest.approx(1.0)
    assert truth_score.procrustes == pytest.approx(0.0, abs=1e-12) and truth_score.relative_corner_rms == 0.0


def test_a_mirrored_triangle_fails_and_a_shifted_one_keeps_its_shape(scoring):
    config, mdp, regions = scoring
    corners = np.array([[150.0, 150.0], [180.0, 140.0], [200.0, 160.0]])
    truth = _triangle_path(config, corners)
    visible = np.ones(len(truth), bool)
    centre = corners.mean(axis=0)
    mirrored = (truth - centre) * [1.0, -1.0] + centre
    flipped = score_triangle(config, mdp, mirrored, truth, visible, regions)
    assert flipped.area_ratio == pytest.approx(-1.0) and not flipped.shape_ok and not flipped.success
    shifted = score_triangle(config, mdp, truth + [3.0, 2.0], truth, visible, regions)
    assert shifted.area_ratio == pytest.approx(1.0) and shifted.shape_ok
    assert shifted.procrustes == pytest.approx(0.0, abs=1e-12)
    cell = mdp.grid.cell_px
    np.testing.assert_allclose(shifted.corner_rms_cells, np.linalg.norm([3.0, 2.0] / cell))
    radius = np.sqrt(np.mean(np.sum(((corners - centre) / cell) ** 2, axis=1)))
    np.testing.assert_allclose(shifted.relative_corner_rms, shifted.corner_rms_cells / radius)
    assert list(triangle_vertices(config)) == [0, config.view.triangle_frames, 2 * config.view.triangle_frames]


def test_exact_intervals_of_success_rates():
    low, high = binomial_interval(0, 10)
    assert low == 0.0 and high == pytest.approx(0.3085, abs=5e-4)
    low, high = binomial_interval(10, 10)
    assert low == pytest.approx(0.6915, abs=5e-4) and high == 1.0
    low, high = binomial_interval(5, 10)
    assert low == pytest.approx(0.1871, abs=5e-4) and high == pytest.approx(0.8129, abs=5e-4)
    assert all(np.isnan(binomial_interval(0, 0)))
    table = with_rate(pd.DataFrame({"k": [0, 3], "n": [10, 4]}), "k", "n")
    np.testing.assert_allclose(table.success_rate, [0.0, 0.75])
    np.testing.assert_allclose(table.success_hi, [binomial_interval(0, 10)[1], binomial_interval(3, 4)[1]])


def test_shape_settings_are_checked():
    with pytest.raises(ValueError, match="evaluation.area_ratio_range"):
        Config().replace(evaluation={"area_ratio_range": (2.0, 0.5)})
    with pytest.raises(ValueError, match="evaluation.threshold_cells"):
        Config().replace(evaluation={"threshold_cells": (1.0, 0.5, 0.05)})
    with pytest.raises(ValueError, match="evaluation.relative_thresholds"):
        Config().replace(evaluation={"relative_thresholds": (0.1, 0.2, 0.5)})
