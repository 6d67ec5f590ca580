"""Scene geometry as plain numpy: placements, arm kinematics, head cameras, projection.

This module is the single source of every pose in the scene.  The MJCF
entities (:mod:`replication.sim.robot`, :mod:`replication.sim.arena`) are
built from it, and the fast analytic perception and the learning loops use it
directly; ``tests/test_geometry.py`` proves the two agree.

Frames.  World: z up, table centre at the origin.  Robot: x forward, y left,
z up, origin on the floor under the torso axis.  Camera (MuJoCo's): looks
along -z, x to the right of the image, y up.  Images: u to the right, v down,
pixel (row i, column j) covers [j, j+1) x [i, i+1).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # a type only: the configuration module checks scenes with this one
    from replication.config import SceneConfig


@dataclass(frozen=True)
class Placement:
    """Where the observer stands, relative to the demonstrator (Figs. 5(a), 6(a), 7-8).

    ``angle_deg`` rotates the demonstrator's stand about the table's vertical
    axis (counter-clockwise seen from above, i.e. towards the demonstrator's
    right); ``back`` and ``right`` then shift it in the rotated robot's own frame.
    """

    angle_deg: float = 0.0
    back: float = 0.0
    right: float = 0.0

    @property
    def label(self) -> str:
        return f"angle {self.angle_deg:g} deg, back {self.back:g} m, right {self.right:g} m"

    @property
    def is_self(self) -> bool:
        return self.angle_deg % 360 == 0 and self.back == 0 and self.right == 0


#: The observer in the demonstrator's place: the "view of self during imitation" (decision 2).
SELF = Placement()
#: Fig. 5(a): 0.1 m back and 0.3 m right of the demonstrator, same orientation.
FIG5 = Placement(angle_deg=0.0, back=0.1, right=0.3)
#: Fig. 6(a): 105 degrees around the table.
FIG6 = Placement(angle_deg=105.0)
PRESETS = {"self": SELF, "fig5": FIG5, "fig6": FIG6}
#: The placements of Figs. 5 and 6, by label.
FIGURE_PLACEMENTS = (("fig5", FIG5), ("fig6", FIG6))


def rot_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def look_at_axes(position, target) -> np.ndarray:
    """MuJoCo ``xyaxes`` (image right, image up) of a camera at ``position`` looking at ``target``, no roll."""
    forward = np.asarray(target, float) - np.asarray(position, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    return np.concatenate([right, np.cross(right, forward)])


def base_pose(scene: SceneConfig, placement: Placement) -> tuple[np.ndarray, float]:
    """World (x, y) of a robot's base axis and its heading, for a placement.

    The demonstrator is ``base_pose(scene, SELF)``: on the -y side, facing +y.
    """
    theta = np.deg2rad(placement.angle_deg)
    yaw = np.pi / 2 + theta
    forward = np.array([np.cos(yaw), np.sin(yaw)])
    right = np.array([np.sin(yaw), -np.cos(yaw)])
    xy = -scene.stand_distance * forward - placement.back * forward + placement.right * right
    return xy, float(yaw)


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: position, rotation (columns = camera x, y, z axes in world), intrinsics."""

    position: np.ndarray
    rotation: np.ndarray
    fovy_deg: float
    width: int
    height: int

    @property
    def focal_px(self) -> float:
        """Focal length in pixels: MuJoCo's fovy is the full vertical angle."""
        return 0.5 * self.height / np.tan(np.deg2rad(self.fovy_deg) / 2)

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) to a z-forward camera frame (x right, y down, z along the view)."""
        local = (np.asarray(points, float) - self.position) @ self.rotation
        return local * np.array([1.0, -1.0, -1.0])

    def project_points(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pinhole projection of world points: pixel (u, v) and depth along the view."""
        q = self.to_camera(points)
        depth = q[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = self.focal_px * q[..., :2] / depth[..., None] + np.array([self.width, self.height]) / 2
        return uv, depth

    def sphere_ellipse(self, centres: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """Centre and half-extents (along u and v) of the image ellipses of spheres, in pixels.

        A sphere's silhouette is an ellipse whose centre is not the projection
        of the sphere's centre; the colour centroid of the rendered palm is the
        ellipse centre.  The ellipse is the conic d^T (c c^T - (|c|^2 - r^2) I) d = 0
        on the image plane d = (x, y, 1), x and y in focal units.
        """
        c = self.to_camera(centres)
        k = np.sum(c * c, axis=-1) - radius**2
        m = c[..., :, None] * c[..., None, :] - k[..., None, None] * np.eye(3)
        q = m[..., :2, :2]
        b = m[..., :2, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            q_inv = np.linalg.inv(q)
            centre = -np.einsum("...ij,...j->...i", q_inv, b)
            level = np.einsum("...i,...ij,...j->...", b, q_inv, b) - m[..., 2, 2]
            half = np.sqrt(np.maximum(level[..., None] * np.stack([q_inv[..., 0, 0], q_inv[..., 1, 1]], -1), 0))
        uv = self.focal_px * centre + np.array([self.width, self.height]) / 2
        half_px = np.where((c[..., 2] > radius)[..., None], self.focal_px * half, np.inf)
        return uv, half_px

    def project_sphere(self, centres: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """Image-ellipse centre of spheres, and a flag that the ellipse misses every border pixel's centre.

        The flag matches the rendered rule "no palm pixel in the first or last row or column":
        a border pixel is drawn when the ellipse reaches its centre, half a pixel in.
        """
        uv, half = self.sphere_ellipse(centres, radius)
        size = np.array([self.width, self.height])
        inside = np.all((uv - half > 0.5) & (uv + half < size - 0.5), axis=-1)
        return uv, inside & np.all(np.isfinite(uv), axis=-1)

    def backproject_to_plane(self, uv: np.ndarray, z: float) -> np.ndarray:
        """World points on the horizontal plane at height ``z`` seen at pixels ``uv``."""
        uv = np.asarray(uv, float)
        rays_cam = np.concatenate([(uv - np.array([self.width, self.height]) / 2) / self.focal_px,
                                   np.ones(uv.shape[:-1] + (1,))], axis=-1)
        rays = (rays_cam * np.array([1.0, -1.0, -1.0])) @ self.rotation.T
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (z - self.position[2]) / rays[..., 2]
        points = self.position + t[..., None] * rays
        points[t <= 0] = np.nan
        return points

    def as_dict(self) -> dict:
        return {"position": self.position.tolist(), "rotation": self.rotation.tolist(),
                "fovy_deg": self.fovy_deg, "width": self.width, "height": self.height}


def normalise(uv: np.ndarray, width: int, height: int) -> np.ndarray:
    """Pixels to centred image coordinates in [-1, 1] (decision 3)."""
    half = np.array([width, height]) / 2
    return (np.asarray(uv, float) - half) / half


def denormalise(xy: np.ndarray, width: int, height: int) -> np.ndarray:
    half = np.array([width, height]) / 2
    return np.asarray(xy, float) * half + half


class Robot:
    """One robot's body, arm and head camera at a placement, in world coordinates.

    Every length of Sec. III-A (arm, body, head, camera height) scales with
    ``scale``; the arm plane is the table's working height for both robots,
    so the smaller robot stands on a longer stand (the stand is not body).
    The palm, on which the paper is silent, follows ``scene.palm`` (decision 17).
    """

    def __init__(self, scene: SceneConfig, scale: float, placement: Placement = SELF):
        if not scale > 0:
            raise ValueError(f"scale={scale!r} is not allowed: expected a body scale > 0 (1 = demonstrator)")
        self.scene = scene
        self.scale = float(scale)
        self.placement = placement
        self.base_xy, self.yaw = base_pose(scene, placement)
        self.arm_z = scene.table_height + scene.arm_clearance

    # --- lengths in the robot's own frame -------------------------------------------------
    @property
    def upper_arm(self) -> float:
        return self.scene.upper_arm * self.scale

    @property
    def forearm(self) -> float:
        return self.scene.forearm * self.scale

    @property
    def palm_radius(self) -> float:
        """Scaled with the body (``scene.palm='scaled'``), or the observer's absolute size for both (``'equal'``)."""
        scale = self.scene.observer_scale if self.scene.palm == "equal" else self.scale
        return self.scene.palm_radius * scale

    @property
    def torso_radius(self) -> float:
        return self.scene.torso_radius * self.scale

    @property
    def joint_limits(self) -> np.ndarray:
        """[[shoulder lo, hi], [elbow lo, hi]] in radians."""
        return np.deg2rad(np.array([self.scene.shoulder_range, self.scene.elbow_range], float))

    @property
    def shoulder_local(self) -> np.ndarray:
        s = self.scene
        return np.array([s.shoulder_forward * self.scale, -s.shoulder_lateral * self.scale, self.arm_z])

    @property
    def camera_local(self) -> np.ndarray:
        s = self.scene
        return np.array([s.camera_forward * self.scale, 0.0, self.arm_z + s.camera_height * self.scale])

    @property
    def gaze_target(self) -> np.ndarray:
        """The world point the head fixates: the objects' centroid on the arm plane (``gaze='objects'``)."""
        return np.array([*np.mean(self.scene.object_xy, axis=0), self.arm_z])

    @property
    def camera_axes_local(self) -> np.ndarray:
        """Camera x (image right), y (image up), z (backwards) axes as columns, in the robot frame.

        ``gaze='objects'``: the head fixates the objects' centroid from wherever the robot stands.
        ``gaze='body'``: the head keeps, in the body, the orientation it has when fixating from the demonstrator's
        place; at any other placement (where the robot watches, not acts) it is turned ``scene.head_yaw_deg`` to
        the left of that (decision 19).
        """
        base_xy, yaw = (self.base_xy, self.yaw) if self.scene.gaze == "objects" else base_pose(self.scene, SELF)
        target_local = (self.gaze_target - np.array([*base_xy, 0.0])) @ rot_z(yaw)
        forward = target_local - self.camera_local
        if self.scene.gaze == "body" and not self.placement.is_self:
            forward = rot_z(np.deg2rad(self.scene.head_yaw_deg)) @ forward
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        return np.stack([right, up, -forward], axis=1)

    # --- world poses ------------------------------------------------------------------------
    @cached_property
    def frame(self) -> np.ndarray:
        """Rotation of the robot frame in world."""
        return rot_z(self.yaw)

    def to_world(self, local: np.ndarray) -> np.ndarray:
        return np.asarray(local, float) @ self.frame.T + np.array([*self.base_xy, 0.0])

    @cached_property
    def camera(self) -> Camera:
        s = self.scene
        return Camera(self.to_world(self.camera_local), self.frame @ self.camera_axes_local,
                      s.fovy, s.image_width, s.image_height)

    @property
    def shoulder(self) -> np.ndarray:
        return self.to_world(self.shoulder_local)

    def palm_position(self, q: np.ndarray) -> np.ndarray:
        """Forward kinematics: joint angles (..., 2) to world palm centres (..., 3)."""
        q = np.asarray(q, float)
        a1, a12 = q[..., 0], q[..., 0] + q[..., 1]
        x = self.upper_arm * np.cos(a1) + self.forearm * np.cos(a12)
        y = self.upper_arm * np.sin(a1) + self.forearm * np.sin(a12)
        local = np.stack([x, y, np.zeros_like(x)], axis=-1) + self.shoulder_local
        return self.to_world(local)

    def inverse_kinematics(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles that put the palm at world points on the arm plane, and a reachable flag.

        The elbow branch is fixed by the elbow's joint range (one sign), so the solution is unique.
        """
        local = (np.asarray(points, float) - np.array([*self.base_xy, 0.0])) @ self.frame
        d = local[..., :2] - self.shoulder_local[:2]
        l1, l2 = self.upper_arm, self.forearm
        r2 = np.sum(d * d, axis=-1)
        with np.errstate(invalid="ignore"):
            cos_q2 = (r2 - l1**2 - l2**2) / (2 * l1 * l2)
            q2 = np.arccos(np.clip(cos_q2, -1, 1))
            q1 = np.arctan2(d[..., 1], d[..., 0]) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
        q1 = (q1 + np.pi) % (2 * np.pi) - np.pi
        q = np.stack([q1, q2], axis=-1)
        lim = self.joint_limits
        eps = 1e-9  # joint limits are closed; allow rounding at the boundary
        ok = (np.abs(cos_q2) <= 1 + eps) & np.all((q >= lim[:, 0] - eps) & (q <= lim[:, 1] + eps), axis=-1)
        return q, ok & np.all(np.isfinite(points), axis=-1)

    def palm_pixels(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Palm image position in this robot's own camera (ellipse centre) and visibility."""
        return self.camera.project_sphere(self.palm_position(q), self.palm_radius)

    def footprint_overlaps(self, other: Robot) -> bool:
        gap = np.linalg.norm(self.base_xy - other.base_xy)
        return bool(gap < self.torso_radius + other.torso_radius)

    def as_dict(self) -> dict:
        return {"scale": self.scale, "placement": vars(self.placement), "base_xy": self.base_xy.tolist(),
                "yaw_deg": float(np.rad2deg(self.yaw)), "shoulder": self.shoulder.tolist(),
                "upper_arm": self.upper_arm, "forearm": self.forearm, "palm_radius": self.palm_radius,
                "joint_limits_deg": np.rad2deg(self.joint_limits).tolist(), "camera": self.camera.as_dict()}


@dataclass(frozen=True)
class SceneObject:
    name: str
    position: np.ndarray  # (x, y) of the axis and z of the bottom, on the table top
    radius: float
    height: float


def scene_objects(scene: SceneConfig) -> list[SceneObject]:
    return [SceneObject(name, np.array([x, y, scene.table_height]), scene.object_radius, scene.object_height)
            for name, (x, y) in zip(scene.object_names, scene.object_xy, strict=True)]


def object_index(scene: SceneConfig, name: str) -> int:
    if name not in scene.object_names:
        raise ValueError(f"object={name!r} is not allowed: expected one of {list(scene.object_names)}")
    return scene.object_names.index(name)


def palm_object_distance(palm: np.ndarray, palm_radius: float, obj: SceneObject) -> np.ndarray:
    """Signed distance between palm spheres (..., 3) and an upright cylinder (<= 0 means touching)."""
    palm = np.asarray(palm, float)
    radial = np.linalg.norm(palm[..., :2] - obj.position[:2], axis=-1)
    bottom, top = obj.position[2], obj.position[2] + obj.height
    d_r = np.maximum(radial - obj.radius, 0.0)
    d_z = np.maximum(np.maximum(palm[..., 2] - top, bottom - palm[..., 2]), 0.0)
    outside = np.hypot(d_r, d_z)
    inside = -np.minimum(obj.radius - radial, np.minimum(top - palm[..., 2], palm[..., 2] - bottom))
    return np.where((d_r > 0) | (d_z > 0), outside, inside) - palm_radius


def stand_problem(scene: SceneConfig, placement: Placement, observer: Robot, demonstrator: Robot, *,
                  allow_self: bool) -> str | None:
    """Why the observer cannot stand at ``placement`` (not finite, inside the table, inside the demonstrator), as
    the end of a sentence that starts with the placement; None where it can."""
    p, s = placement, scene
    if not all(np.isfinite([p.angle_deg, p.back, p.right])):
        return "is not allowed: expected finite numbers"
    dist = np.linalg.norm(observer.base_xy)
    if dist < s.table_radius + observer.torso_radius:
        return (f"puts the observer inside the table: its base is {dist:.3f} m from the centre; allowed is at least "
                f"table_radius + torso radius = {s.table_radius + observer.torso_radius:.3f} m")
    if not (p.is_self and allow_self) and observer.footprint_overlaps(demonstrator):
        gap = np.linalg.norm(observer.base_xy - demonstrator.base_xy)
        return (f"puts the observer inside the demonstrator: bases {gap:.3f} m apart; allowed is at least "
                f"{observer.torso_radius + demonstrator.torso_radius:.3f} m (the self placement, angle 0 with no "
                "offset, is the virtual self view)")
    return None


def table_view_problem(scene: SceneConfig, observer: Robot) -> str | None:
    """Why the observer's camera cannot be used (it sees no point of the table top), or None."""
    s = scene
    rim = np.linspace(0, 2 * np.pi, 32, endpoint=False)
    table_points = np.concatenate([
        np.zeros((1, 3)),
        np.stack([s.table_radius * np.cos(rim), s.table_radius * np.sin(rim), np.zeros_like(rim)], -1),
        np.stack([0.5 * s.table_radius * np.cos(rim), 0.5 * s.table_radius * np.sin(rim), np.zeros_like(rim)], -1),
    ]) + np.array([0, 0, s.table_height])
    uv, depth = observer.camera.project_points(table_points)
    seen = (depth > 0) & np.all((uv >= 0) & (uv <= [s.image_width, s.image_height]), axis=-1)
    if not seen.any():
        return ("leaves the table out of the observer's view: allowed are placements whose camera sees part of the "
                "table top")
    return None


class Scene:
    """The demonstrator, the observer at a placement, the observer's self view, and the objects."""

    def __init__(self, scene: SceneConfig, placement: Placement = SELF, *, allow_self: bool = True):
        self.config = scene
        self.placement = placement
        self.demonstrator = Robot(scene, 1.0, SELF)
        self.observer = Robot(scene, scene.observer_scale, placement)
        #: The observer standing in the demonstrator's place (decision 2): ground truth and learning place.
        self.self_view = Robot(scene, scene.observer_scale, SELF)
        self.objects = scene_objects(scene)
        self.validate_placement(allow_self=allow_self)

    def validate_placement(self, *, allow_self: bool) -> None:
        p = self.placement
        if not all(np.isfinite([p.angle_deg, p.back, p.right])):
            raise ValueError(f"placement={p!r} is not allowed: expected finite numbers")
        problem = stand_problem(self.config, self.placement, self.observer, self.demonstrator, allow_self=allow_self)
        problem = problem or table_view_problem(self.config, self.observer)
        if problem:
            raise ValueError(f"placement=({self.placement.label}) {problem}")

    def as_dict(self) -> dict:
        return {
            "placement": vars(self.placement),
            "table": {"radius": self.config.table_radius, "height": self.config.table_height,
                      "thickness": self.config.table_thickness},
            "arm_plane_z": self.demonstrator.arm_z,
            "cameras": {"demonstrator": self.demonstrator.camera.as_dict(),
                        "observer": self.observer.camera.as_dict(),
                        "self_view": self.self_view.camera.as_dict()},
            "robots": {"demonstrator": self.demonstrator.as_dict(), "observer": self.observer.as_dict(),
                       "self_view": self.self_view.as_dict()},
            "objects": [{"name": o.name, "position": o.position.tolist(), "radius": o.radius, "height": o.height}
                        for o in self.objects],
        }


#: The smallest area [m^2] of the triangle of the three objects' positions on the table (``scene.object_xy``): a
#: tenth of decision 1's triangle (5.2e-3 m^2), e.g. a 0.1 m base with the third object 1 cm (a third of an object's
#: radius) off it.  Below it the objects coincide or are all but on one line, and the evaluation triangle (Sec. III-B)
#: has no shape for the view estimate to map.  A validity guard, not tuning.
MIN_TRIANGLE_AREA_M2 = 5e-4
#: The smallest area [square cells of the ``value.grid`` x ``value.grid`` state grid] of the objects' triangle in the
#: views the robots learn their values in, at the self placement: the demonstrator's own and the observer's in the
#: demonstrator's place (the self view).  One cell, a twentieth of the default scene's (19.7 square cells in the
#: demonstrator's view, 26.4 in the self view): below it the whole triangle fits in one cell of the grid, and the
#: one-cell success threshold (``evaluation.success_rms_cells``) cannot tell it from a point.  A validity guard, not
#: tuning.
MIN_VIEW_AREA_CELLS2 = 1.0


def triangle_area(xy) -> float:
    """The area of the triangle of three points of a plane (in the points' units, squared)."""
    a, b, c = np.asarray(xy, float)[:, :2]
    (ux, uy), (vx, vy) = b - a, c - a
    return float(abs(ux * vy - uy * vx) / 2)


def object_points(scene: SceneConfig) -> np.ndarray:
    """The objects' positions on the arm plane (3, 3): where the palm touches them, the evaluation triangle's
    corners."""
    z = scene.table_height + scene.arm_clearance
    return np.array([[x, y, z] for x, y in scene.object_xy], float)


def unseen_objects(scene: SceneConfig, camera: Camera, who: str) -> list[str]:
    """The objects (on the arm plane) that are behind ``camera`` or project outside its image, each in words
    (empty where every object is in view)."""
    uv, depth = camera.project_points(object_points(scene))
    out = []
    for k, (name, (u, v), d) in enumerate(zip(scene.object_names, uv, depth, strict=True), start=1):
        if not d > 0:
            out.append(f"object {k} ({name}) is behind {who}'s camera")
        elif not (0 <= u <= camera.width and 0 <= v <= camera.height):
            out.append(f"object {k} ({name}) projects outside {who}'s {camera.width} x {camera.height} px image, "
                       f"at (u, v) = ({u:.0f}, {v:.0f}) px")
    return out


def view_area_cells(scene: SceneConfig, camera: Camera, grid: int) -> float:
    """The area of the objects' triangle (on the arm plane) in ``camera``'s image, in square cells of the
    ``grid`` x ``grid`` state grid that spans the image."""
    uv, _ = camera.project_points(object_points(scene))
    return triangle_area(uv * grid / np.array([camera.width, camera.height]))


def check_scene(config) -> None:
    """Refuse a configuration whose scene a robot cannot use (:func:`check_objects`, :func:`check_views`) or whose
    placement lists leave a study nothing to run (:func:`check_placements`), in one line naming the field.  The
    configuration checks its own values; what only the simulator's geometry can tell is checked here, by every build
    and command before anything runs (:func:`replication.build.make_pipeline`, the command line).  Causes come
    before their effects: a degenerate triangle, then cameras that do not see the objects, then placements."""
    check_objects(config.scene)
    check_views(config.scene, config.value.grid)
    check_placements(config.scene, config.evaluation)


@functools.lru_cache(maxsize=64)
def check_objects(scene: SceneConfig) -> None:
    """Refuse objects that coincide or lie (all but) on one line (a triangle between them smaller than
    :data:`MIN_TRIANGLE_AREA_M2`), that a robot in the demonstrator's place cannot reach, or a triangle between them
    that leaves the demonstrator's reach (the evaluation of Sec. III-B walks it)."""
    area = triangle_area(scene.object_xy)
    if area < MIN_TRIANGLE_AREA_M2:
        raise ValueError(f"scene.object_xy={scene.object_xy!r} is not allowed: expected three objects that neither "
                         f"coincide nor lie on one line, a triangle between them of at least MIN_TRIANGLE_AREA_M2 = "
                         f"{MIN_TRIANGLE_AREA_M2:g} m^2 on the table; its area is {area:.3g} m^2")
    robots = {"the demonstrator": Robot(scene, 1.0), "the observer": Robot(scene, scene.observer_scale)}
    points = object_points(scene)
    for who, robot in robots.items():
        _, ok = robot.inverse_kinematics(points)
        if not ok.all():
            far = [name for name, fine in zip(scene.object_names, ok, strict=True) if not fine]
            raise ValueError(f"scene.object_xy={scene.object_xy!r} is not allowed: expected positions within reach of "
                             f"{who} from the demonstrator's place ({', '.join(far)} out of reach)")
    t = np.linspace(0, 1, 21)[:, None]
    edges = np.concatenate([points[i] + t * (points[(i + 1) % 3] - points[i]) for i in range(3)])
    _, ok = robots["the demonstrator"].inverse_kinematics(edges)
    if not ok.all():
        raise ValueError(f"scene.object_xy={scene.object_xy!r} is not allowed: expected a triangle between the objects "
                         "inside the demonstrator's reach (the evaluation walks it, Sec. III-B)")


@functools.lru_cache(maxsize=64)
def check_views(scene: SceneConfig, grid: int) -> None:
    """Refuse a camera that does not see every object from the demonstrator's place (the demonstrator's own, or the
    observer's there: the views the robots learn in), naming ``scene.fovy``; then a triangle between the objects
    smaller than :data:`MIN_VIEW_AREA_CELLS2` in either view, naming ``scene.object_xy``."""
    views = {"the demonstrator": Robot(scene, 1.0).camera, "the self view": Robot(scene, scene.observer_scale).camera}
    for who, camera in views.items():
        if unseen := unseen_objects(scene, camera, who):
            whose = "the demonstrator" if who == "the demonstrator" else "the observer in the demonstrator's place"
            raise ValueError(f"scene.fovy={scene.fovy:g} is not allowed: expected a field of view (with "
                             f"scene.image_width x scene.image_height = {scene.image_width} x {scene.image_height} "
                             f"px) in which {whose} sees every object (scene.object_xy); {unseen[0]}")
    for who, camera in views.items():
        area = view_area_cells(scene, camera, grid)
        if area < MIN_VIEW_AREA_CELLS2:
            raise ValueError(f"scene.object_xy={scene.object_xy!r} is not allowed: expected a triangle between the "
                             f"objects of at least MIN_VIEW_AREA_CELLS2 = {MIN_VIEW_AREA_CELLS2:g} square cell in the "
                             f"view of {who} (a {grid} x {grid} grid, value.grid, over a {scene.fovy:g}-degree field "
                             f"of view, scene.fovy, from {scene.camera_height:g} m above the arm plane, "
                             f"scene.camera_height); its area there is {area:.3g} square cells")


def check_placements(scene: SceneConfig, evaluation) -> None:
    """Refuse a head that does not see the objects from the placements the studies use, naming the camera's fields
    (``scene.fovy``; ``scene.head_yaw_deg`` with ``scene.gaze='body'``), then placement lists that leave a study
    nothing to run: no parallel offset at which the bodies clear, an angle of the rotation series at which the
    observer cannot stand (angle 0, the control, always can), or a success map with no placement in a series.
    Cached: configurations are frozen, and derived ones repeat."""
    _check_placements(scene, evaluation)


class _Look:
    """The observer at one placement: why it cannot stand there and why its camera sees no table (each None where
    there is no such problem), and the objects it does not see."""

    def __init__(self, scene: SceneConfig, demonstrator: Robot, placement: Placement, allow_self: bool):
        observer = Robot(scene, scene.observer_scale, placement)
        self.stand = stand_problem(scene, placement, observer, demonstrator, allow_self=allow_self)
        self.table = None if self.stand else table_view_problem(scene, observer)
        self.unseen = [] if self.stand else unseen_objects(scene, observer.camera, "the observer")

    @property
    def problem(self) -> str | None:
        """Why the placement cannot be used at all (the observer cannot stand there or sees no table)."""
        return self.stand or self.table


def _camera_fields(scene: SceneConfig) -> str:
    """The fields that aim and open the observer's camera away from the demonstrator's place, as ``name=value``."""
    if scene.gaze == "body":
        return f"scene.head_yaw_deg={scene.head_yaw_deg:g} with scene.gaze=body"
    return f"scene.fovy={scene.fovy:g}"


def _clearing_right(scene: SceneConfig, back: float) -> float:
    """The smallest right offset at which the observer, ``back`` m back, clears the demonstrator's body."""
    reach = scene.torso_radius * (1.0 + scene.observer_scale)
    return float(np.sqrt(max(reach**2 - back**2, 0.0))) + 1e-6


@functools.lru_cache(maxsize=64)
def _check_placements(scene: SceneConfig, evaluation) -> None:
    demonstrator = Robot(scene, 1.0, SELF)

    @functools.cache
    def look(placement: Placement, allow_self: bool) -> _Look:
        return _Look(scene, demonstrator, placement, allow_self)

    e = evaluation
    camera, back = _camera_fields(scene), f"{e.parallel_back:g} m back, evaluation.parallel_back"
    what = ("a head turn at which the observer" if scene.gaze == "body" else
            f"a field of view (with {scene.image_width} x {scene.image_height} px) in which the observer")
    # the cause first: a head that does not see the objects where the observer first clears the demonstrator's body
    # (with the head fixed in the body some may leave the view there, and more farther on, as footnote 3 says: the
    # experiment, not a fault; with none in view there is nothing to watch)
    def blind(at: _Look) -> bool:
        if at.stand:
            return False
        return len(at.unseen) == len(scene.object_xy) if scene.gaze == "body" else bool(at.unseen)

    needs = "at least one object" if scene.gaze == "body" else "every object"
    nearest = Placement(0.0, e.parallel_back, _clearing_right(scene, e.parallel_back))
    first = look(nearest, False)
    if blind(first):
        why = first.unseen[0]
        where = f"at {nearest.right:.3f} m right ({back}), the nearest parallel placement at which the bodies clear"
        for right in e.parallel_right:
            at = look(Placement(0.0, e.parallel_back, right), False)
            if not at.stand:
                if blind(at):
                    why, where = at.unseen[0], f"at evaluation.parallel_right={right:g} m ({back})"
                break
        raise ValueError(f"{camera} is not allowed: expected {what} sees {needs} where it first clears the "
                         f"demonstrator's body in the parallel series; {why}, {where}")
    if scene.gaze == "objects":  # the head fixates the objects: they are in view wherever the observer stands
        visited = [(f"evaluation.parallel_right={r:g} m ({back})", Placement(0.0, e.parallel_back, r), False)
                   for r in e.parallel_right]
        visited += [(f"evaluation.angles {a:g} degrees", Placement(float(a)), True) for a in e.angles]
        visited += [(f"evaluation.map_back={b:g} m, evaluation.map_right={r:g} m", Placement(0.0, b, r), True)
                    for b in e.map_back for r in e.map_right]
        visited += [(f"evaluation.map_angles {a:g} degrees, evaluation.map_distance={b:g} m", Placement(a, b, 0.0),
                     True) for b in e.map_distance for a in e.map_angles]
        for where, placement, allow_self in visited:
            at = look(placement, allow_self)
            if not at.stand and at.unseen:
                raise ValueError(f"{camera} is not allowed: expected {what} sees every object wherever it stands "
                                 f"(scene.gaze=objects: the head fixates them); {at.unseen[0]}, at {where}")

    parallel = [(right, look(Placement(0.0, e.parallel_back, right), False).problem) for right in e.parallel_right]
    if all(why for _, why in parallel):
        other = next(((right, why) for right, why in parallel if "inside the demonstrator" not in why), None)
        raise ValueError(f"evaluation.parallel_right={e.parallel_right!r} is not allowed: expected at least one right "
                         f"offset at which the observer, {e.parallel_back:g} m back (evaluation.parallel_back), "
                         "clears the demonstrator's body" + (
                             f" and can watch; at {other[0]:g} m it {other[1]}" if other else ""))
    for angle in e.angles:
        at = look(Placement(float(angle)), True)
        if why := at.problem:
            head = f" ({camera})" if at.table and not at.stand else ""
            raise ValueError(f"evaluation.angles={e.angles!r} is not allowed: expected angles at which the observer "
                             f"can stand; {angle:g} degrees {why}{head}")
    for name, value, other, grid in (
            ("map_right", e.map_right, f"map_back = {e.map_back!r}",
             [Placement(0.0, b, r) for b in e.map_back for r in e.map_right]),
            ("map_angles", e.map_angles, f"map_distance = {e.map_distance!r}",
             [Placement(a, b, 0.0) for b in e.map_distance for a in e.map_angles])):
        if all(look(p, True).problem for p in grid):
            raise ValueError(f"evaluation.{name}={value!r} is not allowed: expected, with evaluation.{other}, at "
                             "least one placement of the success map at which the observer can stand")
