"""Rendered colour processing and the analytic projection agree (issue: 0.5 px at 320 x 240)."""

import numpy as np
import pytest
from dm_control import composer
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from replication.config import PerceptionConfig, SceneConfig
from replication.model.perception import Perceiver, colour_mask, detect
from replication.sim.colours import COLOURS
from replication.sim.geometry import FIG5, FIG6, Placement, palm_object_distance
from replication.sim.tasks import ObservationTask

SCENE = SceneConfig()
POSES = 120


def observing(placement):
    """The observation task at ``placement``, reset, with a perceiver for its images."""
    task = ObservationTask(SCENE, placement)
    env = composer.Environment(task, random_state=0)
    env.reset()
    return task, env, Perceiver(PerceptionConfig(), SCENE.image_width, SCENE.image_height)


@pytest.mark.slow
@pytest.mark.parametrize("placement", [FIG5, FIG6, Placement(angle_deg=180), Placement(angle_deg=45)])
def test_rendered_palm_centroid_matches_projection(gl, placement):
    task, env, perceiver = observing(placement)
    rng = np.random.default_rng(7)
    lim = task.scene.demonstrator.joint_limits
    errors, compared = [], 0
    while compared < POSES:
        q = rng.uniform(lim[:, 0], lim[:, 1])
        palm = task.scene.demonstrator.palm_position(q)
        # a palm pressed against a puck can be partly hidden behind it: not a clean view
        if min(palm_object_distance(palm, task.scene.demonstrator.palm_radius, o) for o in task.scene.objects) < 0.005:
            continue
        compared += 1
        env.step(q)
        rendered = perceiver.perceive(env.physics, task.observer.camera, task.demonstrator.palm, task.props, "rendered")
        projected = perceiver.perceive(env.physics, task.observer.camera, task.demonstrator.palm, task.props, "projected")
        if rendered.palm.visible != projected.palm.visible:
            # allowed only where the ellipse grazes a border pixel's centre (rasterisation decides)
            uv, half = task.scene.observer.camera.sphere_ellipse(palm, task.scene.demonstrator.palm_radius)
            margin = np.min(np.r_[uv - half, [SCENE.image_width, SCENE.image_height] - uv - half])
            assert abs(margin - 0.5) < 0.25, (q, rendered.palm, projected.palm, margin)
            continue
        if projected.palm.visible:
            errors.append(np.linalg.norm(rendered.palm.uv - projected.palm.uv))
            analytic, _ = task.scene.observer.camera.project_sphere(palm, task.scene.demonstrator.palm_radius)
            np.testing.assert_allclose(projected.palm.uv, analytic, atol=1e-6)
    assert len(errors) >= POSES // 3
    assert max(errors) < 0.5, f"largest centroid error {max(errors):.3f} px over {len(errors)} visible palms"


def test_detect_finds_a_square_blob_centre():
    image = np.zeros((40, 50, 3), np.uint8)
    image[10:20, 30:36] = (255, 255, 0)
    det = detect(image, "palm", PerceptionConfig())
    assert det.visible and det.pixels == 60
    np.testing.assert_allclose(det.uv, [33.0, 15.0])


def test_detect_ignores_near_colours_and_flags_border_blobs():
    image = np.full((40, 50, 3), (200, 190, 40), np.uint8)  # lit table-like yellowish, not the flat palm
    assert not detect(image, "palm", PerceptionConfig()).visible
    image[0:5, 0:5] = (255, 255, 0)
    det = detect(image, "palm", PerceptionConfig())
    assert det.pixels == 25 and not det.visible


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.uint8, (6, 7, 3)), st.floats(0.001, 0.499), st.sampled_from(sorted(COLOURS)))
def test_integer_colour_thresholds_are_the_distance_test(image, tolerance, colour):
    """The 8-bit test of colour_mask is |x - t| <= tolerance * 255 on every channel, as stated."""
    target = np.asarray(COLOURS[colour][:3]) * 255
    expected = np.all(np.abs(image.astype(float) - target) <= tolerance * 255, axis=-1)
    np.testing.assert_array_equal(colour_mask(image, colour, tolerance), expected)


@pytest.mark.parametrize("placement", [FIG5, FIG6])
def test_the_perceivers_renderer_draws_the_pixels_of_physics_render(gl, placement):
    task, env, perceiver = observing(placement)
    rng = np.random.default_rng(2)
    lim = task.scene.demonstrator.joint_limits
    for _ in range(10):
        task.demonstrator.set_joint_angles(env.physics, rng.uniform(lim[:, 0], lim[:, 1]))
        expected = env.physics.render(SCENE.image_height, SCENE.image_width,
                                      camera_id=task.observer.camera.full_identifier)
        np.testing.assert_array_equal(perceiver.render(env.physics, task.observer.camera), expected)


def test_fig3_overview_is_the_scene_after_the_robots_views(gl):
    """The overview is drawn after the perceiver drew both robots' views: it must still be the scene."""
    from dm_control.mujoco.wrapper.core import MjvOption

    from replication.config import Config
    from replication.experiments.scene_views import FIG3_ARM_DEG, viewer_frames
    from replication.sim.arena import BODY_GROUP

    config = Config()
    task = ObservationTask(config.scene, FIG5)
    env = composer.Environment(task, random_state=config.seed)
    env.reset()
    env.step(np.deg2rad(FIG3_ARM_DEG))
    option = MjvOption()
    option.geomgroup[BODY_GROUP] = 1
    expected = env.physics.render(480, 640, camera_id=task.root_entity.overview_camera.full_identifier,
                                  scene_option=option)
    overview = viewer_frames(config).overview
    np.testing.assert_array_equal(overview, expected)
    r, g, b = (overview[..., i].astype(int) for i in range(3))
    assert np.mean((r > g + 10) & (g > b + 10)) > 0.1  # the brown table top fills a good part of the view


def test_a_set_is_projected_once_per_place_and_each_call_gets_arrays_of_its_own(values, demonstration_sets):
    """The projected palms and the self view are shared by every call that perceives the same set from the same
    place (replication.model.perception, issue 30), keyed by content: equal to computing them afresh, bit for bit,
    whatever object holds the set; another place, or other frames, are other entries; and a caller that changes
    its arrays changes nothing another call gets."""
    import dataclasses

    from replication.config import Config
    from replication.model import perception
    from replication.model.demonstrations import DemonstrationSet
    from replication.sim.geometry import Scene

    config = Config()
    demos = demonstration_sets(config, 0)
    copy = DemonstrationSet(**{f.name: np.array(getattr(demos, f.name)) for f in dataclasses.fields(demos)})
    perception._projected_palms.cache_clear()
    perception._self_view.cache_clear()
    first = perception.perceive_frames(config, FIG5, demos)
    scene = Scene(config.scene, FIG5)
    afresh = scene.observer.camera.project_sphere(scene.demonstrator.palm_position(demos.q),
                                                  scene.demonstrator.palm_radius)
    assert np.array_equal(first.observed, afresh[0], equal_nan=True)
    assert np.array_equal(first.visible, afresh[1])
    first.observed[:] = -1.0
    first.truth[:] = -1.0
    again = perception.perceive_frames(config, FIG5, copy)
    assert np.array_equal(again.observed, afresh[0], equal_nan=True)
    assert np.array_equal(again.truth, perception._self_view.__wrapped__(config.scene,
                                                                        perception._ByContent(demos.q)).truth)
    assert perception._projected_palms.cache_info().hits == 1 and perception._self_view.cache_info().hits == 1
    other = perception.perceive_frames(config, FIG6, demos)
    assert not np.array_equal(other.observed, again.observed, equal_nan=True)
    fewer = perception.perceive_frames(config, FIG5, demos.head(3))
    assert len(fewer.observed) < len(again.observed)
    assert perception._projected_palms.cache_info().misses == 3
