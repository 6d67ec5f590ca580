"""The composer scene agrees with the analytic geometry it is built from."""

import numpy as np
import pytest
from dm_control import composer

from replication.config import SceneConfig
from replication.model.perception import physics_camera
from replication.sim.geometry import FIG5, FIG6, Placement, palm_object_distance
from replication.sim.tasks import ObservationTask, ReachTask, touching

SCENE = SceneConfig()


@pytest.mark.parametrize("placement", [FIG5, FIG6, Placement(180)])
def test_mjcf_poses_match_the_analytic_model(placement):
    task = ObservationTask(SCENE, placement)
    env = composer.Environment(task, random_state=0)
    env.reset()
    rng = np.random.default_rng(1)
    lim = task.scene.demonstrator.joint_limits
    for _ in range(20):
        q = rng.uniform(lim[:, 0], lim[:, 1])
        env.step(q)
        np.testing.assert_allclose(task.demonstrator.palm_position(env.physics),
                                   task.scene.demonstrator.palm_position(q), atol=1e-9)
    for entity, geometry in ((task.demonstrator, task.scene.demonstrator), (task.observer, task.scene.observer)):
        cam = physics_camera(env.physics, entity.camera, SCENE.image_width, SCENE.image_height)
        np.testing.assert_allclose(cam.position, geometry.camera.position, atol=1e-9)
        np.testing.assert_allclose(cam.rotation, geometry.camera.rotation, atol=1e-9)
        assert cam.fovy_deg == pytest.approx(SCENE.fovy)


def test_touch_matches_the_analytic_distance():
    task = ReachTask(SCENE, "green", 2 / 3, 0.05)
    env = composer.Environment(task, random_state=0)
    env.reset()
    geometry = task.geometry
    obj = [o for o in task.scene.objects if o.name == "green"][0]
    q_goal, ok = geometry.inverse_kinematics(np.r_[obj.position[:2], geometry.arm_z])
    assert ok
    agree = 0
    for offset in np.linspace(-0.4, 0.4, 41):
        q = q_goal + [offset, 0.0]
        task.robot.set_joint_angles(env.physics, q)
        analytic = palm_object_distance(geometry.palm_position(q), geometry.palm_radius, obj) <= 0
        agree += analytic == touching(env.physics, task.robot.palm, task.props["green"].geom)
    assert agree == 41


def test_reach_task_rewards_and_ends_on_touch():
    task = ReachTask(SCENE, "red", 2 / 3, np.deg2rad(2.0))
    env = composer.Environment(task, random_state=0)
    timestep = env.reset()
    assert timestep.observation["robot/joint_angles"].shape[-1] == 2
    obj = [o for o in task.scene.objects if o.name == "red"][0]
    goal_q, _ = task.geometry.inverse_kinematics(np.r_[obj.position[:2], task.geometry.arm_z])
    for _ in range(400):
        q = env.physics.bind(task.robot.joints).qpos
        action = np.sign(np.round((goal_q - q) / task.step_rad)).astype(int)
        timestep = env.step(action)
        if timestep.last():
            break
    assert timestep.last() and timestep.reward == 1.0 and timestep.discount == 0.0


def test_observation_task_exposes_the_observer_image():
    task = ObservationTask(SCENE, FIG5)
    env = composer.Environment(task, random_state=0)
    timestep = env.reset()
    image = timestep.observation["observer/camera"]
    assert image.shape[-3:] == (SCENE.image_height, SCENE.image_width, 3)
    assert "demonstrator/camera" not in timestep.observation


def test_gl_error_names_the_backends(tmp_path):
    import subprocess
    import sys

    result = subprocess.run([sys.executable, "-c", "from replication.sim import check_gl; check_gl()"],
                            env={"MUJOCO_GL": "no-such-backend", "PATH": "/usr/bin:/bin"},
                            capture_output=True, text=True)
    assert result.returncode != 0
    assert "GLUnavailableError" in result.stderr and "egl, osmesa, glfw" in result.stderr


def test_the_equal_palm_reading_changes_only_the_demonstrators_palm_in_the_model():
    """The two MJCF models of the observation task differ in one attribute: the size of the demonstrator's palm."""
    import dataclasses
    import difflib

    scaled = ObservationTask(dataclasses.replace(SCENE, palm="scaled"), FIG5).root_entity.mjcf_model.to_xml_string()
    scaled = scaled.splitlines()
    equal = ObservationTask(dataclasses.replace(SCENE, palm="equal"), FIG5).root_entity.mjcf_model.to_xml_string()
    changed = [line for line in difflib.unified_diff(scaled, equal.splitlines(), lineterm="", n=0)
               if line[:1] in "+-" and not line.startswith(("+++", "---"))]
    assert len(changed) == 2 and all('name="demonstrator/palm"' in line for line in changed), changed
    assert f'size="{SCENE.palm_radius}"' in changed[0]
    assert f'size="{SCENE.palm_radius * SCENE.observer_scale!r}"' in changed[1]
