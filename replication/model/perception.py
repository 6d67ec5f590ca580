"""Perception of Sec. III-A: "simple color image processing" on the head-camera image, or its analytic twin.

One interface, two modes (``PerceptionConfig.mode``):

``rendered``
    render the robot's head camera offscreen, threshold the palm's and the
    objects' flat colours, and return pixel centroids with a visible flag;
``projected``
    project the palm sphere (its exact image-ellipse centre) and the objects'
    top faces through the same camera's pose and field of view.

``tests/test_perception.py`` proves the two agree to within 0.5 px on the palm.
:func:`perceive_frames` applies either mode to a set of demonstrations seen
from a placement, beside the true "view of self during imitation": the
observer's own palm at the same point, seen by its own camera in the
demonstrator's place (decision 2).
Robot bodies sit in :data:`replication.sim.arena.BODY_GROUP`, which the
robots' cameras do not draw, so one robot's torso never hides the other's palm.
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass
from typing import Annotated

import numpy as np

from replication.config import Config, PerceptionConfig, SceneConfig
from replication.model.demonstrations import DemonstrationSet
from replication.sim.colours import COLOURS
from replication.sim.geometry import Camera, Placement, Scene


@dataclass(frozen=True)
class Detection:
    """Where a coloured thing is in an image: centroid (u, v) in pixels, whether it is seen, and its pixel count."""

    uv: Annotated[np.ndarray, "f", (2,)]
    visible: bool
    pixels: int


@dataclass(frozen=True)
class Percept:
    palm: Detection
    objects: dict[str, Detection]


def colour_mask(image: np.ndarray, colour: str, tolerance: float) -> np.ndarray:
    """Pixels whose every channel is within ``tolerance`` of the flat colour (an 8-bit image, 0-255).

    |x - t| <= d for an integer channel value x is ceil(t - d) <= x <= floor(t + d): the test is made on the
    8-bit image directly, without converting it to floating point.
    """
    target = np.asarray(COLOURS[colour][:3]) * 255
    low = np.clip(np.ceil(target - tolerance * 255), 0, 256).astype(np.int16)
    high = np.clip(np.floor(target + tolerance * 255), -1, 255).astype(np.int16)
    pixels = image[..., :3]
    mask = (pixels[..., 0] >= low[0]) & (pixels[..., 0] <= high[0])
    for channel in (1, 2):
        mask &= (pixels[..., channel] >= low[channel]) & (pixels[..., channel] <= high[channel])
    return mask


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
        self._camera = None
        self._key = None

    def render(self, physics, camera_element) -> np.ndarray:
        """The camera's 8-bit RGB image: the pixels of ``physics.render`` (a test checks it), from one dm_control
        camera kept for this physics and camera instead of a new camera and scene for every frame."""
        from dm_control.mujoco.engine import Camera

        camera_id = physics.bind(camera_element).element_id
        if self._key != (id(physics), camera_id):
            self._camera, self._key = Camera(physics, self.height, self.width, camera_id), (id(physics), camera_id)
        return self._camera.render()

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


@dataclass(frozen=True)
class Frames:
    """Every palm frame of a set of demonstrations as the observer sees it, and as the self view would.

    ``observed`` (o_x) and ``truth`` (the ground truth of d_x) are in pixels;
    demonstration d is frames ``starts[d]:starts[d + 1]``.
    """

    q: np.ndarray  # (n, 2) demonstrator joint angles
    palm: np.ndarray  # (n, 3) world palm centres
    observed: np.ndarray  # (n, 2) palm in the observer's image at its placement
    visible: np.ndarray  # (n,) bool: the observer sees the palm
    truth: np.ndarray  # (n, 2) palm in the self view
    truth_visible: np.ndarray  # (n,) bool
    starts: np.ndarray  # (n_demos + 1,)
    objects: np.ndarray  # (n_demos,) object of each demonstration (-1: none)

    @property
    def segment(self) -> np.ndarray:
        """The demonstration each frame belongs to."""
        return np.repeat(np.arange(len(self.objects)), np.diff(self.starts))

    def tail(self, k: int) -> Frames:
        """The frames of every demonstration but the first ``k``."""
        first = int(self.starts[k])
        return Frames(self.q[first:], self.palm[first:], self.observed[first:], self.visible[first:],
                      self.truth[first:], self.truth_visible[first:], self.starts[k:] - first, self.objects[k:])


@dataclass(frozen=True)
class SelfView:
    """A demonstration set as the observer would see it doing the same itself, from the demonstrator's place:
    the ground truth of d_x (decision 2), the same wherever the observer stands."""

    truth: Annotated[np.ndarray, "f", ("n", 2)]  # (n, 2) the observer's own palm at the demonstrator's palm centre, in its own image
    visible: Annotated[np.ndarray, "b", ("n",)]  # (n,) bool
    palm: Annotated[np.ndarray, "f", ("n", 3)]  # (n, 3) the demonstrator's palm centres in the world, wherever the observer stands


class _ByContent:
    """An array as a key of :func:`functools.lru_cache`: hashed and compared by its dtype, shape and bytes, so that
    equal arrays held by different objects (a set loaded from the cache twice) are one entry."""

    __slots__ = ("array", "_digest")

    def __init__(self, array: np.ndarray):
        self.array = np.ascontiguousarray(array)
        head = f"{self.array.dtype.str}{self.array.shape}".encode()
        self._digest = hashlib.blake2b(head + self.array.tobytes(), digest_size=16).digest()

    def __hash__(self) -> int:
        return hash(self._digest)

    def __eq__(self, other) -> bool:
        return isinstance(other, _ByContent) and self._digest == other._digest


#: How many sets' projections a process keeps (:func:`_self_view`, :func:`_projected_palms`): a view run, the
#: imitation and the error budget at one placement and seed see the same set, and the configurations of a sweep
#: differ in what they learn, not in what the observer sees.  A projection keeps 41 bytes a frame (its pixels and
#: flags, and the palm centres of its key), a self view 57: about 0.8 and 1.1 MB for a set of the full run's 20,000
#: frames, ten times as much for the multiverse's sets of 30,000 demonstrations, so at most about 0.5 GB of
#: projections in a multiverse worker.
SEEN_SETS = 64


@functools.lru_cache(maxsize=SEEN_SETS)
def _self_view(scene: SceneConfig, q: _ByContent) -> SelfView:
    seen = Scene(scene)
    palm = seen.demonstrator.palm_position(q.array)
    return SelfView(*seen.self_view.camera.project_sphere(palm, seen.self_view.palm_radius), palm)


@functools.lru_cache(maxsize=SEEN_SETS)
def _projected_palms(scene: SceneConfig, placement: Placement, palm: _ByContent) -> tuple[np.ndarray, np.ndarray]:
    seen = Scene(scene, placement)
    return seen.observer.camera.project_sphere(palm.array, seen.demonstrator.palm_radius)


def forget_projections() -> None:
    """Empty this process's shared projections (for timing a run that sees its set first)."""
    _self_view.cache_clear()
    _projected_palms.cache_clear()


def self_view(config: Config, demos: DemonstrationSet) -> SelfView:
    """The true self view of a demonstration set (decision 2), computed once per process for the scene and the
    set's joint angles; each call gets arrays of its own."""
    view = _self_view(config.scene, _ByContent(demos.q))
    return SelfView(view.truth.copy(), view.visible.copy(), view.palm.copy())


def perceive_frames(config: Config, placement: Placement, demos: DemonstrationSet, mode: str | None = None,
                    truth: SelfView | None = None) -> Frames:
    """What the observer at ``placement`` sees of each frame (``mode``, by default ``perception.mode``), and the
    true self view (``truth``, computed here when not given).

    The projected palms are computed once per process for the scene, the placement and the palm centres, and
    shared by every run that perceives the same set from the same place (each call gets arrays of its own), so
    the configurations of a sweep, and the stages after a view run, do not project it again.
    """
    truth = truth or self_view(config, demos)
    palm = truth.palm
    if (mode or config.perception.mode) == "projected":
        observed, visible = (a.copy() for a in _projected_palms(config.scene, placement, _ByContent(palm)))
    else:
        observed, visible = render_palms(config, placement, demos.q)
    return Frames(demos.q, palm, observed, visible, truth.truth, truth.visible, demos.starts, demos.objects)


def render_palms(config: Config, placement: Placement, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The demonstrator's palm found by colour processing in the observer's rendered view, for each arm pose."""
    from dm_control import composer

    from replication.sim import check_gl
    from replication.sim.tasks import ObservationTask

    check_gl()
    task = ObservationTask(config.scene, placement)
    env = composer.Environment(task, random_state=0)
    env.reset()
    perceiver = Perceiver(config.perception, config.scene.image_width, config.scene.image_height)
    observed = np.empty((len(q), 2))
    visible = np.empty(len(q), bool)
    for i, angles in enumerate(q):
        task.demonstrator.set_joint_angles(env.physics, angles)
        percept = perceiver.perceive(env.physics, task.observer.camera, task.demonstrator.palm, {}, "rendered")
        observed[i], visible[i] = percept.palm.uv, percept.palm.visible
    return observed, visible
