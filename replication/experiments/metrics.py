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

:func:`score_triangle` is the reference; :func:`score_triangles` scores a stack of estimates (a run's learning
curve and methods) in one pass, with the same numbers bit for bit.
"""

from __future__ import annotations

import functools

import numpy as np

from replication.config import Config
from replication.experiments.results import TriangleScore
from replication.model.demonstrations import triangle_vertices
from replication.model.value import CellMDP


def goal_regions(mdp: CellMDP, dilation: int) -> np.ndarray:
    """Goal cells of each object, grown by ``dilation`` cells (Chebyshev), as (n_objects, n_states) masks."""
    return _grown(mdp.goals, mdp.grid.grid, dilation)


def _grown(goals: np.ndarray, g: int, dilation: int) -> np.ndarray:
    out = []
    for goal in goals:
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


def shared_goal_regions(mdp: CellMDP, dilation: int) -> np.ndarray:
    """:func:`goal_regions`, made once per goal masks and dilation and shared, read-only.

    The goal regions of the triangle test (Sec. III-B) depend on the observer's goal states alone, not on the
    seed or the placement, so the runs of a process with the same goals share one array (keyed by the masks'
    bytes, so equal goals share it whatever object holds them).
    """
    goals = np.ascontiguousarray(mdp.goals, bool)
    return _shared_grown(goals.tobytes(), goals.shape, int(mdp.grid.grid), int(dilation))


@functools.lru_cache(maxsize=64)
def _shared_grown(goals: bytes, shape: tuple[int, int], g: int, dilation: int) -> np.ndarray:
    out = _grown(np.frombuffer(goals, bool).reshape(shape), g, dilation)
    out.setflags(write=False)
    return out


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


def procrustes_distances(estimates: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """:func:`procrustes_distance` of each of a stack of point sets (k, m, 2) onto one ``truth`` (m, 2), in one pass.

    Repeats the reference's operations on every set, in the same order and along the same axes (the means over
    the points, the norms as dot products, the products, SVDs and determinants of the (2, 2) matrices stacked),
    so each distance is bit for bit the reference's.
    """
    estimates = np.ascontiguousarray(estimates)
    e = estimates - estimates.mean(axis=1, keepdims=True)
    t = truth - truth.mean(axis=0)
    ne = np.sqrt(np.array([np.dot(row, row) for row in e.reshape(len(e), -1)]))
    nt = np.linalg.norm(t)
    out = np.ones(len(e))
    ok = ne != 0
    if nt == 0 or not ok.any():
        return out
    u, s, vt = np.linalg.svd(np.swapaxes(e[ok] / ne[ok, None, None], 1, 2) @ (t / nt))
    trace = s[:, 0] + np.sign(np.linalg.det(u @ vt)) * s[:, 1]
    # the reference squares a NumPy scalar (C pow, not the array square), so this last step is taken per set
    out[ok] = [float(max(0.0, 1.0 - tr**2)) for tr in trace]
    return out


def score_triangles(config: Config, mdp: CellMDP, estimated_px: np.ndarray, truth_px: np.ndarray,
                    visible: np.ndarray, regions: np.ndarray | None = None) -> list[TriangleScore]:
    """:func:`score_triangle` of each of a stack of estimated triangles (k, n, 2), in one pass (Sec. III-B).

    For the learning curve (every ``view.eval_every`` demonstrations) and the methods of a run.  The estimates are
    grouped by the frames each has seen; within a group every error, mean and shape score is the reference's
    operation done along the same axis for all the group at once, so each score is bit for bit what
    :func:`score_triangle` gives for that estimate alone (a test checks it on real runs), NaN in the same places.
    """
    estimated_px = np.asarray(estimated_px, float)
    k = len(estimated_px)
    cell = mdp.grid.cell_px
    seen = visible & np.all(np.isfinite(estimated_px), axis=-1)  # (k, n)
    judged = seen.mean(axis=-1) >= 0.5
    nan = float("nan")
    visible_fraction = float(visible.mean())
    scores: list[TriangleScore] = [
        TriangleScore(nan, nan, nan, 0, False, visible_fraction, nan, nan, nan, nan, False)] * k
    if not judged.any():
        return scores
    if regions is None:
        regions = goal_regions(mdp, config.evaluation.goal_dilation)
    # the corners: nothing here depends on which frames are seen
    vertices = triangle_vertices(config)
    corners = estimated_px[:, vertices]  # (k, 3, 2)
    states = mdp.grid.hash(corners)
    in_goal = (states >= 0) & regions[np.arange(len(vertices)), np.maximum(states, 0)]
    goals_hit, all_hit = in_goal.sum(axis=-1).tolist(), in_goal.all(axis=-1).tolist()
    corners_cells, truth_cells = corners / cell, truth_px[vertices] / cell
    finite = np.all(np.isfinite(corners_cells), axis=(-2, -1))
    corner = [(nan, nan, nan)] * k  # corner RMS, it over the true corners' radius, area ratio (NaN: a corner lost)
    if finite.any():
        radius = float(np.sqrt(np.mean(np.sum((truth_cells - truth_cells.mean(axis=0)) ** 2, axis=-1))))
        truth_area = signed_area(truth_cells)
        cc = corners_cells[finite]
        corner_rms = np.sqrt(np.mean(np.sum((cc - truth_cells) ** 2, axis=-1), axis=-1)).tolist()
        (ax, ay), (bx, by), (cx, cy) = np.moveaxis(cc, (1, 2), (0, 1))
        areas = (0.5 * ((bx - ax) * (cy - ay) - (by - ay) * (cx - ax))).tolist()
        for i, c_rms, area in zip(np.flatnonzero(finite).tolist(), corner_rms, areas, strict=True):
            corner[i] = (c_rms, c_rms / radius, area / truth_area)
    low, high = config.evaluation.area_ratio_range
    threshold, all_seen = config.evaluation.success_rms_cells, bool(visible.all())
    # the errors over the seen frames, one group of estimates per set of frames seen
    groups: dict[bytes, list[int]] = {}
    for i in np.flatnonzero(judged).tolist():
        groups.setdefault(seen[i].tobytes(), []).append(i)
    for members in groups.values():
        mask = seen[members[0]]
        # C order, as the reference's boolean selection is: NumPy sums pairwise only along a contiguous axis
        chosen = np.ascontiguousarray(estimated_px[members][:, mask])  # (members, m, 2)
        diff = chosen - truth_px[mask]
        err_px = np.linalg.norm(diff, axis=-1)
        err_cells = np.linalg.norm(diff / cell, axis=-1)
        rms_px = np.sqrt(np.mean(err_px**2, axis=-1)).tolist()
        rms_cells = np.sqrt(np.mean(err_cells**2, axis=-1)).tolist()
        max_cells = err_cells.max(axis=-1).tolist()
        procrustes = procrustes_distances(chosen / cell, truth_px[mask] / cell).tolist()
        for i, px, cells, worst, shape in zip(members, rms_px, rms_cells, max_cells, procrustes, strict=True):
            c_rms, relative, area_ratio = corner[i]
            shape_ok = bool(low <= area_ratio <= high)
            scores[i] = TriangleScore(px, cells, worst, goals_hit[i],
                                      bool(cells < threshold and all_hit[i] and shape_ok and all_seen),
                                      visible_fraction, c_rms, relative, area_ratio, shape, shape_ok)
    return scores
