"""Beyond the paper: the scene's part in the verdict.  The paper shows its scene (Fig. 3) but gives no coordinates;
ours (decision 1) is one layout of three objects and one camera height.  The scene study varies both, by rules
written before it ran and never looking at a result:

* **layouts** (:func:`layouts`): today's (``scene.object_xy``); today's spread about its centroid by the largest
  factor at which both robots still reach every object and the demonstrator the triangle between them (the
  geometry's own check, :func:`replication.sim.geometry.check_objects`), the layout moved as little as needed
  (:func:`widest_spread`); and ``evaluation.scene_layouts`` layouts drawn by a seeded rule (:func:`drawn_layout`):
  three points uniform in a square about today's centroid, kept when both robots reach them, the objects are at
  least four object radii apart, and their triangle is at least as large as today's;
* **camera heights**: each layout with each of ``evaluation.scene_camera_heights`` (``scene.camera_height``, the
  height of the head's camera above the arm plane, which the observer's body scales by its 2/3; the demonstrator's
  own camera takes part in no learning, so this is the observer's camera height).

Every scene must pass the whole scene check (:func:`replication.sim.geometry.check_scene`); a layout or height that
does not is refused by name.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from replication.config import Config
from replication.sim.geometry import check_objects, check_scene

#: The spread factors tried (from 1, in steps of 0.01) and the shifts of the layout's centre [m] tried with each.
SPREADS = np.round(np.arange(1.0, 3.0001, 0.01), 2)
SHIFTS = np.round(np.arange(-0.10, 0.10001, 0.02), 2)
#: Drawn layouts: the half-width of the square about today's centroid [m], and the most draws tried per layout.
DRAW_HALF_WIDTH_M = 0.25
MAX_DRAWS = 20000


def triangle_area(xy: np.ndarray) -> float:
    """The area of the triangle of three points in the table plane [m^2]."""
    a, b, c = np.asarray(xy, float)
    (ux, uy), (vx, vy) = b - a, c - a
    return float(abs(ux * vy - uy * vx) / 2)


def _fits(config: Config, xy: np.ndarray) -> bool:
    try:
        check_objects(dataclasses.replace(config.scene, object_xy=_layout(xy)))  # on the table, and reached
    except ValueError:
        return False
    return True


def _layout(xy: np.ndarray) -> tuple[tuple[float, float], ...]:
    return tuple((float(x), float(y)) for x, y in np.round(np.asarray(xy, float), 4))


def widest_spread(config: Config) -> tuple[float, tuple[float, float], tuple[tuple[float, float], ...]]:
    """The largest spread factor of :data:`SPREADS` at which today's layout, spread about its centroid and its centre
    moved by the smallest shift of :data:`SHIFTS` (nearest first) that makes it fit, is within both robots' reach;
    with that shift and the layout."""
    xy = np.asarray(config.scene.object_xy, float)
    centre = xy.mean(axis=0)
    shifts = sorted(itertools.product(SHIFTS, SHIFTS), key=lambda s: (np.hypot(*s), s))
    best = (1.0, (0.0, 0.0), _layout(xy))
    for spread in SPREADS:
        for shift in shifts:
            moved = centre + np.asarray(shift) + spread * (xy - centre)
            if _fits(config, moved):
                best = (float(spread), (float(shift[0]), float(shift[1])), _layout(moved))
                break
    return best


def drawn_layout(config: Config, k: int) -> tuple[tuple[float, float], ...]:
    """The ``k``-th drawn layout: three points uniform in the square of half-width :data:`DRAW_HALF_WIDTH_M` about
    today's centroid, drawn from (``evaluation.scene_layout_seed``, k), the first draw that both robots reach, with
    the objects at least four object radii apart and a triangle at least as large as today's."""
    xy = np.asarray(config.scene.object_xy, float)
    centre, least = xy.mean(axis=0), triangle_area(xy)
    rng = np.random.default_rng([config.evaluation.scene_layout_seed, k])
    gap = 4 * config.scene.object_radius
    for _ in range(MAX_DRAWS):
        points = centre + rng.uniform(-DRAW_HALF_WIDTH_M, DRAW_HALF_WIDTH_M, size=(3, 2))
        apart = min(np.linalg.norm(points[i] - points[j]) for i, j in ((0, 1), (1, 2), (0, 2)))
        if apart >= gap and triangle_area(points) >= least and _fits(config, points):
            return _layout(points)
    raise ValueError(f"evaluation.scene_layout_seed={config.evaluation.scene_layout_seed} is not allowed: no layout "
                     f"within both robots' reach in {MAX_DRAWS} draws for layout {k}")


def layouts(config: Config) -> dict[str, tuple[tuple[float, float], ...]]:
    """The layouts of the study, by name: today's, the widest spread, and the drawn ones."""
    spread, _, widest = widest_spread(config)
    out = {"today's": _layout(config.scene.object_xy), f"spread x{spread:.2f}": widest}
    for k in range(config.evaluation.scene_layouts):
        out[f"drawn {k + 1}"] = drawn_layout(config, k)
    return out


def scene_configs(config: Config) -> dict[str, Config]:
    """Every scene of the study, by name ("<layout>, camera <height> m"): ``config`` with the layout and the camera
    height, each passing the whole scene check."""
    out = {}
    for name, xy in layouts(config).items():
        for height in config.evaluation.scene_camera_heights:
            scene = config.replace(scene={"object_xy": xy, "camera_height": float(height)})
            check_scene(scene)
            out[f"{name}, camera {height:g} m"] = scene
    return out
