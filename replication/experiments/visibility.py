"""Footnote 3: how far the observer can watch the demonstrator, as a reading of the scene (decision 19).

"The furthest distance that the observer can watch the trajectory of the demonstrator is 0.2m in this
experiment" (footnote 3), while Fig. 5's observer stands 0.1 m back and 0.3 m right and is watched (Sec. III-B).
A head that fixates the objects (``scene.gaze = 'objects'``) watches from anywhere, so the footnote's limit
cannot occur with it: that is the *wide view*.  The *footnote-3 view* is derived, by the rule below, written
before any sweep ran and never looking at the claims:

1. "0.2 m away" has three readings (:data:`DISTANCES`): the right offset itself; the gap between the two bodies;
   the offset beyond the first one at which the bodies clear.  The parallel series stands at Fig. 5's back offset
   (``evaluation.parallel_back``).  The reading is the first of these, in that order (from the most literal), under
   which Fig. 5's placement lies within the limit; if none does, the statements contradict each other, the report
   says so, and the footnote's own words (the right offset) are kept.
2. The observer's head is fixed in its body while it watches (it "stays in the position", and a head that turned
   to the objects would watch from anywhere), keeping the orientation it has in the demonstrator's place turned
   by ``scene.head_yaw_deg`` to the left; the field of view stays that of decision 14.  The yaw is the one at
   which the whole evaluation triangle is in view at every parallel offset from the first at which the bodies
   clear up to the footnote's limit, and not beyond it (:func:`derive_head_yaw`).

Where the triangle is watched is measured with the package's own projection: a frame is watched when the palm's
image lies inside the observer's image (:meth:`replication.sim.geometry.Camera.project_sphere`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from replication.config import Config, SceneConfig
from replication.model.demonstrations import triangle
from replication.sim.geometry import FIG5, FIG6, Placement, Robot, Scene

#: Footnote 3: the furthest distance from which the observer can watch [m].
LIMIT_M = 0.2
#: The readings of "0.2 m away", in the order the rule tries them (the most literal first).
DISTANCES = ("right offset", "gap between the bodies", "beyond where the bodies clear")
#: Offsets are resolved to this [m] when the watched range is searched.
RESOLUTION_M = 1e-4


def _radii(scene: SceneConfig) -> float:
    return scene.torso_radius * (1.0 + scene.observer_scale)


def distance(scene: SceneConfig, placement: Placement, reading: str) -> float:
    """How far the observer at a parallel placement is from the demonstrator, under a reading of footnote 3 [m]."""
    if reading == "right offset":
        return placement.right
    if reading == "gap between the bodies":
        return math.hypot(placement.back, placement.right) - _radii(scene)
    if reading == "beyond where the bodies clear":
        return placement.right - clearing_offset(scene, placement.back)
    raise ValueError(f"reading={reading!r} is not allowed: expected one of {', '.join(DISTANCES)}")


def clearing_offset(scene: SceneConfig, back: float) -> float:
    """The smallest right offset, at a back offset, at which the two bodies no longer overlap [m]."""
    return math.sqrt(max(_radii(scene) ** 2 - back**2, 0.0))


def limit_offset(scene: SceneConfig, back: float, reading: str) -> float:
    """The right offset of the parallel series at which a reading's distance is the footnote's limit [m]."""
    if reading == "right offset":
        return LIMIT_M
    if reading == "gap between the bodies":
        return math.sqrt((LIMIT_M + _radii(scene)) ** 2 - back**2)
    return clearing_offset(scene, back) + LIMIT_M


@dataclass(frozen=True)
class PaperLimits:
    """The paper's limits of success in the series of Fig. 8, under decision 19's reading of footnote 3: the one
    definition that the claims, Fig. 8, the threshold pattern, the multiverse, the footnote-3 view and the prose use.

    ``parallel_right_m`` is the right offset of the parallel series (at ``evaluation.parallel_back``) up to which the
    paper claims success, "0.2 m away" read as ``reading``; ``rotation_deg`` is the last angle around the table at
    which it claims success (Fig. 6's); ``consistent`` is False where no reading puts Fig. 5 within the limit."""

    parallel_right_m: float
    rotation_deg: float
    reading: str
    consistent: bool
    literal_right_m: float  # the limit under the footnote's own words, the right offset itself

    def mark(self, series: str, right_m: float, angle_deg: float) -> str:
        """The paper's mark at a placement of the series of Fig. 8: ``success`` (a circle) or ``failure`` (a cross)."""
        within = (right_m <= self.parallel_right_m + 1e-9 if series == "parallel"
                  else angle_deg <= self.rotation_deg + 1e-9)
        return "success" if within else "failure"


def paper_limits(config: Config) -> PaperLimits:
    """The paper's limits (:class:`PaperLimits`) for ``config``'s bodies and parallel series, by rule 1."""
    reading, consistent = chosen_distance(config)
    back = config.evaluation.parallel_back
    return PaperLimits(limit_offset(config.scene, back, reading), FIG6.angle_deg, reading, consistent,
                       limit_offset(config.scene, back, DISTANCES[0]))


def chosen_distance(config: Config) -> tuple[str, bool]:
    """Rule 1: the first reading under which Fig. 5's placement is within the limit, and whether there is one (if
    not, the statements contradict each other and the right offset, the footnote's own words, is kept)."""
    for reading in DISTANCES:
        if distance(config.scene, FIG5, reading) <= LIMIT_M + 1e-12:
            return reading, True
    return DISTANCES[0], False


@functools.lru_cache(maxsize=64)
def _triangle_palm(config: Config) -> tuple[np.ndarray, float]:
    robot = Scene(config.scene).demonstrator
    return robot.palm_position(triangle(config)), robot.palm_radius


def triangle_watched(config: Config, placement: Placement, scene: SceneConfig | None = None) -> float:
    """The share of the evaluation triangle's frames in the observer's view at a placement."""
    scene = scene or config.scene
    palm, radius = _triangle_palm(config)
    _, visible = Robot(scene, scene.observer_scale, placement).camera.project_sphere(palm, radius)
    return float(visible.mean())


def watched_to(config: Config, yaw_deg: float) -> float:
    """Rule 2's measure: with the head turned ``yaw_deg``, the largest right offset of the parallel series up to
    which the whole triangle is in view from the first offset at which the bodies clear (NaN if not even there).

    The boundary is found by bisection between the last watched and the first unwatched of offsets 1 cm apart."""
    scene = dataclasses.replace(config.scene, gaze="body", head_yaw_deg=float(yaw_deg))
    back = config.evaluation.parallel_back
    start = clearing_offset(scene, back) + RESOLUTION_M

    def whole(right: float) -> bool:
        return triangle_watched(config, Placement(0.0, back, right), scene) == 1.0

    if not whole(start):
        return float("nan")
    offsets = start + 0.01 * np.arange(1, 300)
    lost = next((r for r in offsets if not whole(r)), None)
    if lost is None:
        return float("inf")
    low, high = lost - 0.01, lost
    while high - low > RESOLUTION_M:
        middle = (low + high) / 2
        low, high = (middle, high) if whole(middle) else (low, middle)
    return low


@functools.lru_cache(maxsize=16)
def derive_head_yaw(config: Config) -> float:
    """Rule 2: the head yaw [deg] at which the triangle is watched up to the footnote's limit and not beyond, by
    bisection on the yaw (turning further left watches farther), to 0.01 degree."""
    reading, _ = chosen_distance(config)
    target = limit_offset(config.scene, config.evaluation.parallel_back, reading)
    grid = np.arange(-60.0, 90.01, 2.0)
    reach = np.array([watched_to(config, y) for y in grid])
    below = [i for i in range(len(grid) - 1) if reach[i] < target <= reach[i + 1]]
    if not below:
        raise ValueError(f"no head yaw in [{grid[0]:g}, {grid[-1]:g}] degrees watches the triangle up to the limit "
                         f"of footnote 3 ({target:.3f} m right) and not beyond: check scene.fovy and scene.object_xy")
    low, high = grid[below[0]], grid[below[0] + 1]
    while high - low > 0.01:
        middle = (low + high) / 2
        low, high = (middle, high) if watched_to(config, middle) < target else (low, middle)
    return round(float(high), 2)


def footnote_reading(config: Config) -> Config:
    """``config`` with the footnote-3 view: the head fixed in the body, turned by the derived yaw (decision 19)."""
    return config.replace(scene={"gaze": "body", "head_yaw_deg": derive_head_yaw(config)})


def visibility_table(config: Config) -> pd.DataFrame:
    """The derivation of decision 19: each reading of "0.2 m away", its distance at Fig. 5, whether Fig. 5 is
    then watched, the parallel offset of its limit, and which the rule chose, with the derived yaw and where the
    footnote-3 head watches the triangle to."""
    reading, consistent = chosen_distance(config)
    back = config.evaluation.parallel_back
    yaw = derive_head_yaw(config)
    return pd.DataFrame([{
        "reading": name, "fig5_distance_m": distance(config.scene, FIG5, name),
        "fig5_within_limit": bool(distance(config.scene, FIG5, name) <= LIMIT_M + 1e-12),
        "limit_right_m": limit_offset(config.scene, back, name), "chosen": name == reading,
        "statements_consistent": consistent, "parallel_back_m": back,
        "head_yaw_deg": yaw if name == reading else float("nan"),
        "watched_to_right_m": watched_to(config, yaw) if name == reading else float("nan")}
        for name in DISTANCES])
