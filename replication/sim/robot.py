"""A simple humanoid upper body with a head camera and a 2-DOF arm (Sec. III-A), as a composer Entity.

Every dimension comes from :class:`replication.sim.geometry.Robot`, so the
MJCF model and the analytic model cannot drift apart.
"""

from __future__ import annotations

import numpy as np
from dm_control import composer, mjcf
from dm_control.composer.observation import observable

from replication.sim.arena import BODY_GROUP
from replication.sim.geometry import Robot
from replication.sim.props import COLOURS, flat_material


class Humanoid(composer.Entity):
    """Torso, head with a perspective camera, and a planar arm (shoulder and elbow about vertical axes).

    The arm has no actuators: tasks drive it kinematically by setting joint
    angles and calling ``forward`` (the paper's behaviour is discrete moves of
    the palm, not dynamics).
    """

    def _build(self, geometry: Robot, name: str) -> None:
        self.geometry = geometry
        s = geometry.scale
        cfg = geometry.scene
        root = self._mjcf_root = mjcf.RootElement(model=name)
        root.asset.add("material", name="body", rgba=(0.82, 0.82, 0.86, 1), specular=0.1)
        root.asset.add("material", name="link", rgba=(0.45, 0.47, 0.55, 1), specular=0.1)
        palm_material = flat_material(root, "palm", COLOURS["palm"])
        arm_z = geometry.arm_z
        torso_top = arm_z + 0.05 * s
        torso_bottom = arm_z - cfg.torso_height * s
        body = dict(contype=0, conaffinity=0, group=BODY_GROUP)
        root.worldbody.add("geom", name="stand", type="cylinder", size=(0.04, torso_bottom / 2),
                           pos=(0, 0, torso_bottom / 2), material="link", **body)
        root.worldbody.add("geom", name="torso", type="capsule", size=(geometry.torso_radius,),
                           fromto=(0, 0, torso_bottom + geometry.torso_radius, 0, 0, torso_top - geometry.torso_radius * 0.5),
                           material="body", **body)
        head_z = arm_z + cfg.camera_height * s
        root.worldbody.add("geom", name="head", type="sphere", size=(cfg.head_radius * s,),
                           pos=(0, 0, head_z), material="body", **body)
        axes = geometry.camera_axes_local
        self._camera = root.worldbody.add(
            "camera", name="head_camera", pos=geometry.camera_local, fovy=cfg.fovy,
            xyaxes=np.concatenate([axes[:, 0], axes[:, 1]]))
        upper = root.worldbody.add("body", name="upper_arm", pos=geometry.shoulder_local)
        lim = np.rad2deg(geometry.joint_limits)
        self._shoulder = upper.add("joint", name="shoulder", type="hinge", axis=(0, 0, 1),
                                   range=np.deg2rad(lim[0]), limited=True)
        upper.add("geom", name="upper_arm", type="capsule", size=(0.02 * s,),
                  fromto=(0, 0, 0, geometry.upper_arm, 0, 0), material="link", **body)
        fore = upper.add("body", name="forearm", pos=(geometry.upper_arm, 0, 0))
        self._elbow = fore.add("joint", name="elbow", type="hinge", axis=(0, 0, 1),
                               range=np.deg2rad(lim[1]), limited=True)
        fore.add("geom", name="forearm", type="capsule", size=(0.016 * s,),
                 fromto=(0, 0, 0, geometry.forearm, 0, 0), material="link", **body)
        self._palm = fore.add("geom", name="palm", type="sphere", size=(geometry.palm_radius,),
                              pos=(geometry.forearm, 0, 0), material=palm_material, contype=0, conaffinity=0)

    def _build_observables(self):
        return HumanoidObservables(self)

    @property
    def mjcf_model(self) -> mjcf.RootElement:
        return self._mjcf_root

    @property
    def camera(self) -> mjcf.Element:
        return self._camera

    @property
    def joints(self) -> tuple[mjcf.Element, mjcf.Element]:
        return self._shoulder, self._elbow

    @property
    def palm(self) -> mjcf.Element:
        return self._palm

    def set_joint_angles(self, physics, q) -> None:
        """Drive the arm kinematically: set both joint angles and recompute positions."""
        physics.bind(self.joints).qpos = q
        physics.bind(self.joints).qvel = 0
        physics.forward()

    def joint_angles(self, physics) -> np.ndarray:
        return np.array(physics.bind(self.joints).qpos, float)

    def palm_position(self, physics) -> np.ndarray:
        return np.array(physics.bind(self.palm).xpos, float)


class HumanoidObservables(composer.Observables):
    """What a robot senses: its joint angles and the palm position (its head camera is added by tasks)."""

    @composer.observable
    def joint_angles(self):
        return observable.MJCFFeature("qpos", self._entity.joints)

    @composer.observable
    def palm_position(self):
        return observable.MJCFFeature("xpos", self._entity.palm)
