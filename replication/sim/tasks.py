"""The composer tasks of the experiment: reaching (Sec. III-B) and observing (Sec. II-A, III-B).

Both tasks drive arms kinematically: an action sets joint angles and the task
calls ``forward``.  The behaviour of the paper is a sequence of discrete palm
moves, and kinematic driving makes every step reproducible bit for bit.
Touch is geometric contact between palm and object, measured with
``mujoco.mj_geomDistance`` (no collision forces are simulated).
"""

from __future__ import annotations

import mujoco
import numpy as np
from dm_control import composer
from dm_control.composer.observation import observable
from dm_env import specs

from replication.config import SceneConfig
from replication.sim.arena import TableArena
from replication.sim.geometry import SELF, Placement, Robot, Scene, object_index
from replication.sim.props import ColouredObject
from replication.sim.robot import Humanoid

#: Time per control step; kinematic, so it only labels the frames.
CONTROL_TIMESTEP = 0.04


def build_scene(scene: Scene, robots: dict[str, Robot]) -> tuple[TableArena, dict[str, ColouredObject], dict[str, Humanoid]]:
    """The arena with the objects of ``scene`` and the given robots attached at their poses."""
    arena = TableArena(scene.config)
    props = {}
    for obj in scene.objects:
        prop = ColouredObject(obj.name, obj.radius, obj.height)
        arena.attach(prop).pos = obj.position
        props[obj.name] = prop
    entities = {}
    for name, geometry in robots.items():
        entity = Humanoid(geometry, name=name)
        frame = arena.attach(entity)
        frame.pos = (*geometry.base_xy, 0.0)
        frame.euler = (0, 0, geometry.yaw)
        entities[name] = entity
    return arena, props, entities


def park_pose(robot: Robot) -> np.ndarray:
    """A resting arm pose pointing sideways, out of the robot's own view."""
    lim = robot.joint_limits
    return np.array([lim[0, 0], lim[1, 0]])


def touching(physics, palm, geom, tolerance: float = 0.0) -> bool:
    """Geometric contact: signed distance between palm and object geoms <= tolerance."""
    fromto = np.zeros(6)
    distance = mujoco.mj_geomDistance(physics.model.ptr, physics.data.ptr, physics.bind(palm).element_id,
                                      physics.bind(geom).element_id, 1.0, fromto)
    return bool(distance <= tolerance)


class _TableTask(composer.Task):
    def __init__(self, scene: Scene, robots: dict[str, Robot], image_size: tuple[int, int] | None,
                 cameras_enabled: tuple[str, ...] = ()):
        self.scene = scene
        self._arena, self.props, self.robots = build_scene(scene, robots)
        self.set_timesteps(control_timestep=CONTROL_TIMESTEP, physics_timestep=CONTROL_TIMESTEP)
        width, height = image_size or (scene.config.image_width, scene.config.image_height)
        for name, robot in self.robots.items():
            camera = observable.MJCFCamera(robot.camera, width=width, height=height)
            robot.observables.add_observable("camera", camera, enabled=name in cameras_enabled)
            robot.observables.joint_angles.enabled = True
            robot.observables.palm_position.enabled = True

    @property
    def root_entity(self):
        return self._arena

    def touched_object(self, physics, robot: Humanoid) -> str | None:
        for name, prop in self.props.items():
            if touching(physics, robot.palm, prop.geom):
                return name
        return None


class ReachTask(_TableTask):
    """One robot in the demonstrator's place reaches one object (Sec. III-B).

    Action: joint increments (-1, 0 or +1 per joint, in units of ``step_rad``).
    Reward 1 when the palm touches the target, 0 otherwise; the episode ends on touch.
    Each episode starts at uniformly drawn joint angles within the limits at which the palm does not touch the
    target.

    Parameters
    ----------
    scene_config : SceneConfig
        Geometry of the table scene.
    target : str
        The object to reach, one of ``scene_config.object_names``.
    scale : float
        The robot's body scale (1 = demonstrator), > 0.
    step_rad : float
        The joint increment of one action step (rad).
    image_size : tuple of int, optional
        The camera image's (width, height) in px; by default ``scene_config.image_width`` and
        ``scene_config.image_height``.

    Raises
    ------
    ValueError
        If ``target`` is not one of the scene's objects or ``scale`` is not > 0.
    """

    def __init__(self, scene_config: SceneConfig, target: str, scale: float, step_rad: float,
                 image_size: tuple[int, int] | None = None):
        object_index(scene_config, target)
        if not scale > 0:
            raise ValueError(f"scale={scale!r} is not allowed: expected a body scale > 0")
        geometry = Robot(scene_config, scale, SELF)
        super().__init__(Scene(scene_config, SELF), {"robot": geometry}, image_size)
        self.robot = self.robots["robot"]
        self.geometry = geometry
        self.target = target
        self.step_rad = float(step_rad)
        self._limits = geometry.joint_limits

    def action_spec(self, physics):
        return specs.BoundedArray((2,), np.int64, -1, 1, name="joint_increments")

    def initialize_episode(self, physics, random_state):
        while True:
            q = random_state.uniform(self._limits[:, 0], self._limits[:, 1])
            self.robot.set_joint_angles(physics, q)
            if self.touched_object(physics, self.robot) != self.target:
                return

    def before_step(self, physics, action, random_state):
        q = self.robot.joint_angles(physics) + self.step_rad * np.asarray(action, float)
        self.robot.set_joint_angles(physics, np.clip(q, self._limits[:, 0], self._limits[:, 1]))

    def _touching(self, physics) -> bool:
        return touching(physics, self.robot.palm, self.props[self.target].geom)

    def get_reward(self, physics):
        return float(self._touching(physics))

    def should_terminate_episode(self, physics):
        return self._touching(physics)

    def get_discount(self, physics):
        return 0.0 if self._touching(physics) else 1.0


class ObservationTask(_TableTask):
    """The demonstrator acts while the observer watches from its placement (Sec. II-A, Fig. 1).

    Action: the demonstrator's two joint angles (radians), set kinematically.
    The observer's own arm rests out of its view.  Observables include the
    observer's camera image; the reward is the demonstrator's touch, which the
    observer sees (footnote 2).

    Parameters
    ----------
    scene_config : SceneConfig
        Geometry of the table scene.
    placement : Placement
        Where the observer stands, relative to the demonstrator.
    image_size : tuple of int, optional
        The camera image's (width, height) in px; by default ``scene_config.image_width`` and
        ``scene_config.image_height``.
    include_self_view : bool, optional
        Also attach the observer standing in the demonstrator's place (its self view); default False.

    Raises
    ------
    ValueError
        If ``placement`` is not allowed: not finite, or the observer would stand inside the table or the
        demonstrator, or not see the table.
    """

    def __init__(self, scene_config: SceneConfig, placement: Placement,
                 image_size: tuple[int, int] | None = None, include_self_view: bool = False):
        scene = Scene(scene_config, placement)
        names = ("demonstrator", "observer") + (("self_view",) if include_self_view else ())
        super().__init__(scene, {name: getattr(scene, name) for name in names}, image_size, ("observer",))
        self.demonstrator = self.robots["demonstrator"]
        self.observer = self.robots["observer"]
        self._limits = scene.demonstrator.joint_limits

    def action_spec(self, physics):
        return specs.BoundedArray((2,), np.float64, self._limits[:, 0], self._limits[:, 1], name="joint_angles")

    def initialize_episode(self, physics, random_state):
        for name, robot in self.robots.items():
            robot.set_joint_angles(physics, park_pose(getattr(self.scene, name)))

    def before_step(self, physics, action, random_state):
        self.demonstrator.set_joint_angles(physics, action)

    def get_reward(self, physics):
        return float(self.touched_object(physics, self.demonstrator) is not None)

    def should_terminate_episode(self, physics):
        return False
