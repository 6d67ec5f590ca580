"""Perception of Sec. III-A: "simple color image processing" on the head-camera image, or its analytic twin.

One interface, two modes (``PerceptionConfig.mode``):

``rendered``
    render the robot's head camera offscreen, threshold the palm's and the
    objects' flat colours, and return pixel centroids with a visible flag;
``projected``
    project the palm sphere (its exact image-ellipse centre) and the objects'
    top faces through the same camera's pose and field of view.

``tests/test_perception.py`` proves the two agree to within 0.5 px on the palm.
Robot bodies sit in :data:`replication.sim.arena.BODY_GROUP`, which the
robots' cameras do not draw, so one robot's torso never hides the other's palm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from replication.config import PerceptionConfig
from replication.sim.geometry import Camera
from replication.sim.props import COLOURS


@dataclass(frozen=True)
class Detection:
    """Where a coloured thing is in an image: centroid (u, v) in pixels, whether it is seen, and its pixel count."""

    uv: np.ndarray
    visible: bool
    pixels: int


@dataclass(frozen=True)
class Percept:
    palm: Detection
    objects: dict[str, Detection]


def colour_mask(image: np.ndarray, colour: str, tolerance: float) -> np.ndarray:
    """Pixels whose every channel is within ``tolerance`` of the flat colour (image in 0-255)."""
    target = np.asarray(COLOURS[colour][:3]) * 255
    return np.all(np.abs(image[..., :3].astype(float) - target) <= tolerance * 255, axis=-1)


def detect(image: np.ndarray, colour: str, config: PerceptionConfig) -> Detection:
    """Centroid of one flat colour; not visible if too few pixels or the blob touches the image border.

    Pixel (row i, column j) has its centre at (j + 0.5, i + 0.5), matching the
    continuous image coordinates of :class:`replication.sim.geometry.Camera`.
    """
    mask = colour_mask(image, colour, config.colour_tolerance)
    rows, cols = np.nonzero(mask)
    count = rows.size
    if count == 0:
        return Detection(np.array([np.nan, np.nan]), False, 0)
    uv = np.array([cols.mean() + 0.5, rows.mean() + 0.5])
    on_border = mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any()
    return Detection(uv, bool(count >= config.min_pixels and not on_border), int(count))


def physics_camera(physics, camera_element, width: int, height: int) -> Camera:
    """The camera's pose and field of view as the simulator has them."""
    bound = physics.bind(camera_element)
    return Camera(np.array(bound.xpos, float), np.array(bound.xmat, float).reshape(3, 3),
                  float(physics.model.cam_fovy[bound.element_id]), width, height)


class Perceiver:
    """Finds a palm and the objects in one robot's head-camera view, in either mode."""

    def __init__(self, config: PerceptionConfig, width: int, height: int):
        config.validate()
        self.config = config
        self.width = width
        self.height = height

    def render(self, physics, camera_element) -> np.ndarray:
        return physics.render(self.height, self.width, camera_id=camera_element.full_identifier)

    def perceive(self, physics, camera_element, palm_element, props: dict, mode: str | None = None) -> Percept:
        mode = mode or self.config.mode
        if mode == "rendered":
            image = self.render(physics, camera_element)
            return Percept(detect(image, "palm", self.config),
                           {name: detect(image, name, self.config) for name in props})
        if mode == "projected":
            camera = physics_camera(physics, camera_element, self.width, self.height)
            palm = physics.bind(palm_element)
            radius = float(physics.model.geom_size[palm.element_id][0])
            uv, visible = camera.project_sphere(np.array(palm.xpos, float), radius)
            objects = {}
            for name, prop in props.items():
                geom = physics.bind(prop.geom)
                top = np.array(geom.xpos, float) + [0, 0, float(physics.model.geom_size[geom.element_id][1])]
                o_uv, depth = camera.project_points(top)
                inside = bool(depth > 0 and np.all((o_uv >= 0) & (o_uv < [self.width, self.height])))
                objects[name] = Detection(o_uv, inside, -1)
            return Percept(Detection(uv, bool(visible), -1), objects)
        raise ValueError(f"mode={mode!r} is not allowed: expected 'projected' or 'rendered'")
