"""The triangle test of Sec. III-B: how close an estimated trajectory is to the true view of self, in size and shape.

The demonstrator moves its palm to the three objects one by one (the
triangle).  The estimated trajectory T o_x is compared with the true
trajectory in the view of self (the observer's own camera in the
demonstrator's place, decision 2), in grid cells along each image axis:

- size: the RMS and largest error over the seen frames, and the RMS error of
  the three corners alone, also relative to the true triangle's size (the RMS
  radius of its corners about their centroid);
- shape (decision 21): the signed area of the estimated corners over the true
  corners' (1 is the true area; near 0 a triangle collapsed onto a line;
  negative a mirror image), and the Procrustes distance of the whole seen
  trajectory after the best shift, rotation and uniform scale (0: the same
  shape);
- whether each corner lands in the goal region of the right object.

Success (decisions 15, 19 and 21): RMS under ``evaluation.success_rms_cells``
cells, every corner in its goal region, the area ratio within
``evaluation.area_ratio_range``, so that neither a collapsed nor a flipped
triangle succeeds however small its RMS error, and every frame of the
triangle seen: what the observer does not watch it cannot be said to
estimate.  The errors are taken over the frames seen, and not at all where
fewer than half are.
"""

from __future__ import annotations

import numpy as np

from replication.config import Config
from replication.experiments.results import TriangleScore
from replication.model.demonstrations import triangle_vertices
from replication.model.value import CellMDP


def goal_regions(mdp: CellMDP, dilation: int) -> np.ndarray:
    """Goal cells of each object, grown by ``dilation`` cells (Chebyshev), as (n_objects, n_states) masks."""
    g = mdp.grid.grid
    out = []
    for goal in mdp.goals:
        m = goal.reshape(g, g)
        grown = m.copy()
        for dr in range(-dilation, dilation + 1):
            for dc in range(-dilation, dilation + 1):
                shifted = np.zeros_like(m)
                rs, cs = slice(max(dr, 0), g + min(dr, 0)), slice(max(dc, 0), g + min(dc, 0))
                rd, cd = slice(max(-dr, 0), g + min(-dr, 0)), slice(max(-dc, 0), g + min(-dc, 0))
                shifted[rs, cs] = m[rd, cd]
                grown |= shifted
        out.append(grown.ravel())
    return np.stack(out)


def signed_area(corners: np.ndarray) -> float:
    """Signed area of a triangle of three points (positive when counter-clockwise in the axes' own sense)."""
    (ax, ay), (bx, by), (cx, cy) = corners
    return 0.5 * float((bx - ax) * (cy - ay) - (by - ay) * (cx - ax))


def procrustes_distance(estimate: np.ndarray, truth: np.ndarray) -> float:
    """Shape distance of two point sets after the best similarity of ``estimate`` onto ``truth`` (shift, rotation
    and uniform scale; no reflection): ``1 - t**2`` for both sets centred and scaled to unit Frobenius norm, where
    t is the largest trace of R^T E^T T over proper rotations R.  0: the same shape; 1: nothing in common (or one
    set a single point).

    ``scipy.spatial.procrustes`` also allows reflections, under which a mirrored triangle would have distance 0,
    so the proper rotation is taken from the SVD here (Kabsch's sign correction).
    """
    e, t = estimate - estimate.mean(axis=0), truth - truth.mean(axis=0)
    ne, nt = np.linalg.norm(e), np.linalg.norm(t)
    if ne == 0 or nt == 0:
        return 1.0
    u, s, vt = np.linalg.svd((e / ne).T @ (t / nt))
    trace = s[0] + np.sign(np.linalg.det(u @ vt)) * s[1]
    return float(max(0.0, 1.0 - trace**2))


def score_triangle(config: Config, mdp: CellMDP, estimated_px: np.ndarray, truth_px: np.ndarray,
                   visible: np.ndarray, regions: np.ndarray | None = None) -> TriangleScore:
    """Errors of an estimated triangle against the true self view (pixels and grid cells), its shape, and success.

    ``regions`` are :func:`goal_regions` of ``mdp`` (computed here when not given).
    """
    cell = mdp.grid.cell_px
    seen = visible & np.all(np.isfinite(estimated_px), axis=-1)
    if seen.mean() < 0.5:  # too little of the triangle is seen to judge it
        nan = float("nan")
        return TriangleScore(nan, nan, nan, 0, False, float(visible.mean()), nan, nan, nan, nan, False)
    err_px = np.linalg.norm(estimated_px[seen] - truth_px[seen], axis=-1)
    err_cells = np.linalg.norm((estimated_px[seen] - truth_px[seen]) / cell, axis=-1)
    if regions is None:
        regions = goal_regions(mdp, config.evaluation.goal_dilation)
    vertices = triangle_vertices(config)
    corners = estimated_px[vertices]
    states = mdp.grid.hash(corners)
    in_goal = [bool(s >= 0 and regions[k][s]) for k, s in enumerate(states)]
    rms_cells = float(np.sqrt(np.mean(err_cells**2)))
    corners_cells, truth_cells = corners / cell, truth_px[vertices] / cell
    if np.all(np.isfinite(corners_cells)):
        corner_rms = float(np.sqrt(np.mean(np.sum((corners_cells - truth_cells) ** 2, axis=-1))))
        radius = float(np.sqrt(np.mean(np.sum((truth_cells - truth_cells.mean(axis=0)) ** 2, axis=-1))))
        area_ratio = signed_area(corners_cells) / signed_area(truth_cells)
    else:  # a corner cannot be estimated
        corner_rms = radius = area_ratio = float("nan")
    low, high = config.evaluation.area_ratio_range
    shape_ok = bool(low <= area_ratio <= high)
    return TriangleScore(
        float(np.sqrt(np.mean(err_px**2))), rms_cells, float(err_cells.max()), int(sum(in_goal)),
        bool(rms_cells < config.evaluation.success_rms_cells and all(in_goal) and shape_ok and visible.all()),
        float(visible.mean()),
        corner_rms, corner_rms / radius, area_ratio,
        procrustes_distance(estimated_px[seen] / cell, truth_px[seen] / cell), shape_ok)
