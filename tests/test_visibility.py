"""Footnote 3 as a reading (decision 19): the readings of "0.2 m away", and the head derived from them."""

import math

import numpy as np
import pytest

from replication.config import Config
from replication.experiments import visibility
from replication.experiments.sweeps import FOOTNOTE, readings
from replication.sim.geometry import FIG5, FIG6, Placement


@pytest.fixture(scope="module")
def config():
    return Config()


def test_the_readings_of_the_distance_at_fig_5(config):
    scene = config.scene
    radii = scene.torso_radius * (1 + scene.observer_scale)
    assert visibility.distance(scene, FIG5, "right offset") == FIG5.right
    assert visibility.distance(scene, FIG5, "gap between the bodies") == pytest.approx(math.hypot(0.1, 0.3) - radii)
    clear = math.sqrt(radii**2 - FIG5.back**2)
    assert visibility.distance(scene, FIG5, "beyond where the bodies clear") == pytest.approx(FIG5.right - clear)
    for reading in visibility.DISTANCES:
        limit = visibility.limit_offset(scene, FIG5.back, reading)
        assert visibility.distance(scene, Placement(0.0, FIG5.back, limit), reading) == pytest.approx(visibility.LIMIT_M)
    # the right offset puts Fig. 5 beyond the limit; the rule takes the next reading, under which it is within
    assert visibility.distance(scene, FIG5, "right offset") > visibility.LIMIT_M
    assert visibility.chosen_distance(config) == ("gap between the bodies", True)


def test_the_derived_head_watches_the_triangle_up_to_the_footnotes_limit_and_not_beyond(config):
    """Checked from the geometry: the whole triangle in view at every parallel offset from where the bodies clear
    to the limit, at Fig. 5 among them, and not just beyond the limit."""
    derived = visibility.footnote_reading(config)
    assert derived.scene.gaze == "body" and derived.scene.head_yaw_deg == visibility.derive_head_yaw(config)
    reading, _ = visibility.chosen_distance(config)
    back = config.evaluation.parallel_back
    limit = visibility.limit_offset(config.scene, back, reading)
    start = visibility.clearing_offset(config.scene, back)
    for right in np.linspace(start + 1e-3, limit - 1e-3, 25):
        assert visibility.triangle_watched(derived, Placement(0.0, back, right)) == 1.0, right
    assert visibility.triangle_watched(derived, FIG5) == 1.0
    for right in (limit + 1e-3, limit + 0.05, limit + 0.2):
        assert visibility.triangle_watched(derived, Placement(0.0, back, right)) < 1.0, right


def test_the_wide_view_watches_everywhere_and_the_self_view_is_unchanged(config):
    derived = visibility.footnote_reading(config)
    for placement in (FIG5, FIG6, Placement(0.0, 0.1, 0.6), Placement(180.0)):
        assert visibility.triangle_watched(config, placement) == 1.0
    from replication.sim.geometry import Scene

    wide, turned = Scene(config.scene), Scene(derived.scene)
    np.testing.assert_array_equal(wide.self_view.camera.rotation, turned.self_view.camera.rotation)
    assert not np.allclose(Scene(config.scene, FIG5).observer.camera.rotation,
                           Scene(derived.scene, FIG5).observer.camera.rotation)


def test_the_footnote_view_is_swept_beside_the_wide_view(config):
    swept = readings(config)
    assert FOOTNOTE in swept and swept[FOOTNOTE].scene.gaze == "body"
    assert FOOTNOTE not in readings(config, views=False)
    assert FOOTNOTE not in readings(config.replace(scene={"gaze": "body"}))
