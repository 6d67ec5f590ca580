"""Rendered views of the scene for Fig. 3 and the scene table (``reports/tables/scene.json``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np

from replication.config import Config
from replication.model.perception import Detection, Perceiver, colour_mask
from replication.sim import check_gl
from replication.sim.colours import COLOURS
from replication.sim.geometry import FIG5, PRESETS, Placement, Scene

#: The demonstrator's arm in Fig. 3: reaching towards the green object.
FIG3_ARM_DEG = (-35.0, 100.0)


def mask_image(image: np.ndarray, tolerance: float) -> np.ndarray:
    """Each detected colour painted in its own colour on black: what the colour processing sees."""
    out = np.zeros_like(image)
    for name, rgba in COLOURS.items():
        out[colour_mask(image, name, tolerance)] = (np.asarray(rgba[:3]) * 255).astype(image.dtype)
    return out


@dataclass(frozen=True)
class RobotFrame:
    """One robot's head-camera image, what the colour processing sees in it, and its detections."""

    image: Annotated[np.ndarray, "u", ("height", "width", 3)]
    mask_image: Annotated[np.ndarray, "u", ("height", "width", 3)]
    detections: dict[str, Detection]


@dataclass(frozen=True)
class ViewerFrames:
    """The five panels of Fig. 3: both robots' views with their detections, and the overview."""

    size: tuple[int, int]
    demonstrator: RobotFrame
    observer: RobotFrame
    overview: Annotated[np.ndarray, "u", ("height", "width", 3)]


def viewer_frames(config: Config, placement: Placement = FIG5, arm_deg=FIG3_ARM_DEG) -> ViewerFrames:
    from dm_control import composer
    from dm_control.mujoco.wrapper.core import MjvOption

    from replication.sim.arena import BODY_GROUP
    from replication.sim.tasks import ObservationTask

    check_gl()
    scene_cfg = config.scene
    task = ObservationTask(scene_cfg, placement)
    env = composer.Environment(task, random_state=config.seed)
    env.reset()
    env.step(np.deg2rad(arm_deg))
    physics = env.physics
    perceiver = Perceiver(config.perception, scene_cfg.image_width, scene_cfg.image_height)
    robots = {}
    for who, robot in (("demonstrator", task.demonstrator), ("observer", task.observer)):
        image = perceiver.render(physics, robot.camera)
        percept = perceiver.perceive(physics, robot.camera, task.demonstrator.palm, task.props, mode="rendered")
        robots[who] = RobotFrame(image, mask_image(image, config.perception.colour_tolerance),
                                 {"palm": percept.palm, **percept.objects})
    option = MjvOption()
    option.geomgroup[BODY_GROUP] = 1
    overview = physics.render(480, 640, camera_id=task.root_entity.overview_camera.full_identifier,
                              scene_option=option)
    return ViewerFrames((scene_cfg.image_width, scene_cfg.image_height), robots["demonstrator"], robots["observer"],
                        overview)


def scene_table(config: Config, placements: dict[str, Placement] | None = None) -> dict:
    """Every camera, object, arm and table dimension of the run, for ``reports/tables/scene.json``."""
    placements = placements or {name: p for name, p in PRESETS.items() if not p.is_self}
    base = Scene(config.scene).as_dict()
    observers = {}
    for name, placement in placements.items():
        scene = Scene(config.scene, placement)
        observers[name] = {"placement": vars(placement), "camera": scene.observer.camera.as_dict(),
                           "robot": scene.observer.as_dict()}
    return {
        "table": base["table"], "arm_plane_z": base["arm_plane_z"], "objects": base["objects"],
        "cameras": {"demonstrator": base["cameras"]["demonstrator"], "self_view": base["cameras"]["self_view"],
                    "observers": {name: o["camera"] for name, o in observers.items()}},
        "robots": {"demonstrator": base["robots"]["demonstrator"], "self_view": base["robots"]["self_view"],
                   "observers": {name: o["robot"] for name, o in observers.items()}},
        "arm_lengths": {"demonstrator": [base["robots"]["demonstrator"]["upper_arm"], base["robots"]["demonstrator"]["forearm"]],
                        "observer": [base["robots"]["self_view"]["upper_arm"], base["robots"]["self_view"]["forearm"]]},
    }
