import numpy as np
import pytest
from helpers import refused
from hypothesis import given, settings
from hypothesis import strategies as st

from replication.config import Config, SceneConfig
from replication.sim.geometry import (
    FIG5,
    FIG6,
    MIN_TRIANGLE_AREA_M2,
    MIN_VIEW_AREA_CELLS2,
    SELF,
    Placement,
    Robot,
    Scene,
    base_pose,
    check_scene,
    denormalise,
    normalise,
    object_index,
    triangle_area,
    view_area_cells,
)

SCENE = SceneConfig()
OBSERVER = Robot(SCENE, SCENE.observer_scale, FIG5)
coord = st.floats(-0.6, 0.6)


@settings(max_examples=200, deadline=None)
@given(st.floats(-0.5, 0.5), st.floats(-0.55, -0.1))
def test_backprojection_inverts_projection_on_the_arm_plane(x, y):
    point = np.array([x, y, OBSERVER.arm_z])
    uv, depth = OBSERVER.camera.project_points(point)
    if depth <= 0:
        return
    np.testing.assert_allclose(OBSERVER.camera.backproject_to_plane(uv, OBSERVER.arm_z), point, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(st.floats(-0.3, 0.4), st.floats(-0.5, -0.2), st.floats(1e-4, 0.04))
def test_sphere_ellipse_centre_tends_to_the_point_projection(x, y, radius):
    centre = np.array([x, y, OBSERVER.arm_z])
    point_uv, _ = OBSERVER.camera.project_points(centre)
    ellipse_uv, _ = OBSERVER.camera.project_sphere(centre, radius)
    # the offset grows with the square of the apparent size, and vanishes with it
    depth = np.linalg.norm(centre - OBSERVER.camera.position)
    bound = 2 * OBSERVER.camera.focal_px * (radius / depth) ** 2 * (1 + np.linalg.norm(point_uv - [160, 120]) / 100)
    assert np.linalg.norm(ellipse_uv - point_uv) <= bound + 1e-9


def test_sphere_ellipse_centre_on_the_optical_axis_is_the_image_centre():
    cam = OBSERVER.camera
    centre = cam.position - 0.5 * cam.rotation[:, 2]
    uv, visible = cam.project_sphere(centre, 0.02)
    np.testing.assert_allclose(uv, [cam.width / 2, cam.height / 2], atol=1e-9)
    assert visible


@settings(max_examples=200, deadline=None)
@given(st.floats(0, 1), st.floats(0, 1), st.sampled_from([1.0, 2 / 3]))
def test_inverse_kinematics_inverts_forward_kinematics(a, b, scale):
    robot = Robot(SCENE, scale)
    lim = robot.joint_limits
    q = lim[:, 0] + np.array([a, b]) * (lim[:, 1] - lim[:, 0])
    q_back, ok = robot.inverse_kinematics(robot.palm_position(q))
    assert ok
    np.testing.assert_allclose(q_back, q, atol=1e-7)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-5, 5), min_size=2, max_size=2))
def test_normalise_round_trip(xy):
    xy = np.array(xy)
    np.testing.assert_allclose(normalise(denormalise(xy, 320, 240), 320, 240), xy, atol=1e-12)


def test_image_centre_is_the_normalised_origin():
    np.testing.assert_allclose(normalise([160, 120], 320, 240), [0, 0])
    np.testing.assert_allclose(normalise([320, 0], 320, 240), [1, -1])


def test_demonstrator_stands_at_the_self_placement_facing_the_table():
    xy, yaw = base_pose(SCENE, SELF)
    np.testing.assert_allclose(xy, [0, -SCENE.stand_distance], atol=1e-12)
    assert yaw == pytest.approx(np.pi / 2)


def test_fig5_placement_is_back_and_right():
    xy, yaw = base_pose(SCENE, FIG5)
    np.testing.assert_allclose(xy, [0.3, -SCENE.stand_distance - 0.1], atol=1e-12)


def test_rotation_keeps_the_distance_to_the_table_centre():
    for angle in (15, 105, 180):
        xy, yaw = base_pose(SCENE, Placement(angle_deg=angle))
        assert np.linalg.norm(xy) == pytest.approx(SCENE.stand_distance)
    xy, _ = base_pose(SCENE, FIG6)
    assert xy[0] > 0  # 105 degrees towards the demonstrator's right (+x)


def test_every_length_scales_with_the_robot():
    big, small = Robot(SCENE, 1.0), Robot(SCENE, 2 / 3)
    assert small.upper_arm == pytest.approx(2 / 3 * big.upper_arm)
    import dataclasses

    scaled = dataclasses.replace(SCENE, palm="scaled")
    assert Robot(scaled, 2 / 3).palm_radius == pytest.approx(2 / 3 * Robot(scaled, 1.0).palm_radius)
    assert small.palm_radius == big.palm_radius == pytest.approx(2 / 3 * SCENE.palm_radius)  # palm="equal"
    assert small.camera.position[2] < big.camera.position[2]
    assert small.camera.position[2] - small.arm_z == pytest.approx(2 / 3 * (big.camera.position[2] - big.arm_z))


def test_objects_are_reachable_by_both_robots_and_seen_by_every_camera_of_the_paper():
    scene = Scene(SCENE)
    points = np.array([o.position[:2].tolist() + [scene.demonstrator.arm_z] for o in scene.objects])
    for robot in (scene.demonstrator, scene.self_view):
        _, ok = robot.inverse_kinematics(points)
        assert ok.all()
    for placement in (SELF, FIG5, FIG6):
        uv, visible = Scene(SCENE, placement).observer.camera.project_sphere(points, SCENE.object_radius)
        assert visible.all(), placement


@pytest.mark.parametrize(("placement", "message"), [
    (Placement(angle_deg=0, back=-0.5), "inside the table"),
    (Placement(angle_deg=5), "inside the demonstrator"),
    (Placement(angle_deg=0, back=0.05, right=0.05), "inside the demonstrator"),
    (Placement(angle_deg=float("nan")), "finite"),
])
def test_bad_placements_raise_clear_errors(placement, message):
    with pytest.raises(ValueError, match=message) as info:
        Scene(SCENE, placement)
    assert "placement" in str(info.value)


def test_placement_that_loses_the_table_raises():
    """A head fixed in the body, 3 m to the side, looks past the table."""
    import dataclasses

    scene = dataclasses.replace(SCENE, gaze="body")
    with pytest.raises(ValueError, match="out of the observer's view") as info:
        Scene(scene, Placement(angle_deg=0, back=0.0, right=3.0))
    assert "placement" in str(info.value)


def test_bad_scale_and_object_raise_clear_errors():
    with pytest.raises(ValueError, match=r"scale=0"):
        Robot(SCENE, 0.0)
    with pytest.raises(ValueError, match=r"scale=-1"):
        Robot(SCENE, -1)
    with pytest.raises(ValueError, match="object='purple'.*red"):
        object_index(SCENE, "purple")


def _flatten(tree, prefix=""):
    if isinstance(tree, dict):
        out = {}
        for key, value in tree.items():
            out.update(_flatten(value, f"{prefix}{key}."))
        return out
    return {prefix.rstrip("."): tree}


@pytest.mark.parametrize("placement", [FIG5, FIG6, SELF])
def test_the_equal_palm_reading_changes_only_the_palm(placement):
    """Decision 17: 'equal' gives the demonstrator the observer's palm; nothing else in the scene moves."""
    import dataclasses

    scaled = _flatten(Scene(dataclasses.replace(SCENE, palm="scaled"), placement).as_dict())
    equal = _flatten(Scene(dataclasses.replace(SCENE, palm="equal"), placement).as_dict())
    changed = sorted(k for k in scaled if scaled[k] != equal[k])
    assert changed == ["robots.demonstrator.palm_radius"]
    assert equal["robots.demonstrator.palm_radius"] == pytest.approx(scaled["robots.observer.palm_radius"])
    assert equal["robots.observer.palm_radius"] == scaled["robots.observer.palm_radius"]


# --- the scene check refuses degenerate scenes and names the cause (issue 19) ----------------------------------

ON_A_LINE = ((-0.03, -0.46), (0.06, -0.46), (0.15, -0.46))
#: (the change, the field the one line must start with, what else it must say): each refused by check_scene.
DEGENERATE = [
    # coincident objects: the configuration's own check; nearly coincident (small pucks): the area guard
    ({"scene": {"object_xy": ((0.06, -0.41), (0.06, -0.41), (0.16, -0.47))}}, "scene.object_xy", "do not overlap"),
    ({"scene": {"object_radius": 0.001, "object_xy": ((0.06, -0.41), (0.063, -0.41), (0.06, -0.413))}},
     "scene.object_xy", "its area is 4.5e-06 m^2"),
    # collinear (the case, about 5e-15 square cells in the self view), and nearly so, below the minimum
    ({"scene": {"object_xy": ON_A_LINE}}, "scene.object_xy", "MIN_TRIANGLE_AREA_M2 = 0.0005 m^2"),
    ({"scene": {"object_xy": ((-0.03, -0.46), (0.06, -0.4555), (0.15, -0.46))}}, "scene.object_xy",
     "its area is 0.000405 m^2"),
    # a triangle too small in the views the robots learn in: seen from 2 m up, in a 6 x 6 grid, through 179 degrees
    ({"scene": {"camera_height": 2.0}}, "scene.object_xy", "MIN_VIEW_AREA_CELLS2 = 1 square cell"),
    ({"value": {"grid": 6}}, "scene.object_xy", "(a 6 x 6 grid, value.grid"),
    ({"scene": {"fovy": 179.0}}, "scene.object_xy", "179-degree field of view, scene.fovy"),
    # cameras that do not see the objects: the camera's fields are named, not the placements
    ({"scene": {"fovy": 1.0}}, "scene.fovy", "object 1 (red) projects outside the demonstrator's 320 x 240 px image"),
    ({"scene": {"fovy": 20.0}}, "scene.fovy", "projects outside"),
    ({"scene": {"image_width": 100}}, "scene.fovy", "100 x 240 px"),
    ({"scene": {"fovy": 30.0}, "evaluation": {"angles": (0.0, 20.0)}}, "scene.fovy",
     "object 3 (blue) projects outside the observer's 320 x 240 px image, at (u, v) = (257, 244) px, at "
     "evaluation.angles 20 degrees"),
    ({"scene": {"gaze": "body", "head_yaw_deg": 180.0}}, "scene.head_yaw_deg",
     "scene.head_yaw_deg=180 with scene.gaze=body is not allowed: expected a head turn at which the observer sees "
     "at least one object"),
    ({"scene": {"gaze": "body", "head_yaw_deg": 180.0}}, "scene.head_yaw_deg", "at evaluation.parallel_right=0.15 m"),
    ({"scene": {"gaze": "body", "head_yaw_deg": -60.0}}, "scene.head_yaw_deg", "object 1 (red) projects outside"),
    # placement lists that are bad in themselves, named as before
    ({"evaluation": {"parallel_right": (0.0, 0.01)}}, "evaluation.parallel_right", "clears the demonstrator's body"),
    ({"scene": {"gaze": "body"}, "evaluation": {"parallel_right": (2.0,)}}, "evaluation.parallel_right",
     "at 2 m it leaves the table out of the observer's view"),
    ({"evaluation": {"angles": (0.0, 5.0)}}, "evaluation.angles", "inside the demonstrator"),
]


@pytest.mark.parametrize(("change", "name", "says"), DEGENERATE, ids=[f"{n}: {s[:30]}" for _, n, s in DEGENERATE])
def test_a_degenerate_scene_is_refused_in_one_line_naming_its_cause(change, name, says):
    """Class: clear.  One line that starts with the field responsible and states the failing condition."""
    message = refused(change, name)
    assert says in message, message


#: Scenes near the limits that are allowed (the areas: on the table [m^2]; in the demonstrator's and the self view
#: [square cells]).
ALLOWED = [
    {"scene": {"object_xy": ((-0.03, -0.46), (0.06, -0.4533), (0.15, -0.46))}},  # 6.0e-4 m^2; 2.4, 3.3 cells^2
    {"scene": {"camera_height": 1.5}},  # 1.15, 2.5 cells^2
    {"value": {"grid": 7}},  # 1.07, 1.44 cells^2
    {"scene": {"fovy": 120.0}},  # 2.19, 2.93 cells^2
    {"scene": {"fovy": 30.0}},  # every object in view, near the image's edge
    {"scene": {"gaze": "body"}},  # the ablation 'head fixed in the body': some objects leave the view, as footnote 3
    {"scene": {"gaze": "body", "head_yaw_deg": 37.8}},  # the footnote-3 reading's yaw (decision 19)
    {"scene": {"gaze": "body", "head_yaw_deg": 80.0}},
    {"scene": {"camera_height": 0.45}},  # the scene study's second height
]


@pytest.mark.parametrize("change", ALLOWED, ids=[str(c)[:60] for c in ALLOWED])
def test_a_scene_near_the_limits_is_allowed(change):
    check_scene(Config().replace(**change))
    check_scene(Config.quick_config().replace(**change))


def test_the_default_scene_passes_the_area_guards_with_a_wide_margin():
    """The minimums are validity guards, not tuning: the default scene is ten and twenty times above them."""
    config = Config()
    scene, grid = config.scene, config.value.grid
    assert triangle_area(scene.object_xy) == pytest.approx(5.2e-3)
    assert triangle_area(scene.object_xy) >= 10 * MIN_TRIANGLE_AREA_M2
    demonstrator = view_area_cells(scene, Robot(scene, 1.0).camera, grid)
    self_view = view_area_cells(scene, Robot(scene, scene.observer_scale).camera, grid)
    assert demonstrator == pytest.approx(19.67, abs=0.01) and self_view == pytest.approx(26.40, abs=0.01)
    assert min(demonstrator, self_view) >= 15 * MIN_VIEW_AREA_CELLS2
    # the collinear scene: about 5e-15 square cells in the self view (0 on the table, refused there)
    flat = SceneConfig(object_xy=ON_A_LINE)
    assert view_area_cells(flat, Robot(flat, flat.observer_scale).camera, grid) < 1e-12
