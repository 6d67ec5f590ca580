"""The triangle test of Sec. III-B: how close an estimated trajectory is to the true view of self.

The demonstrator moves its palm to the three objects one by one (the
triangle).  The estimated trajectory T o_x is compared with the true
trajectory in the view of self (the observer's own camera in the
demonstrator's place, decision 2): RMS and largest error in pixels and in
grid cells, and whether each corner lands in the goal region of the right
object.  Success (decision 15): RMS under ``evaluation.success_rms_cells``
cells and every corner in its goal region.
"""

from __future__ import annotations

import numpy as np

from replication.config import Config
from replication.demonstrations import triangle_vertices
from replication.results import TriangleScore
from replication.value import CellMDP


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


def score_triangle(config: Config, mdp: CellMDP, estimated_px: np.ndarray, truth_px: np.ndarray,
                   visible: np.ndarray, regions: np.ndarray | None = None) -> TriangleScore:
    """Errors of an estimated triangle against the true self view (pixels and grid cells), and success.

    ``regions`` are :func:`goal_regions` of ``mdp`` (computed here when not given).
    """
    cell = mdp.grid.cell_px
    seen = visible & np.all(np.isfinite(estimated_px), axis=-1)
    if seen.mean() < 0.5:  # too little of the triangle is seen to judge it
        return TriangleScore(np.nan, np.nan, np.nan, 0, False, float(visible.mean()))
    err_px = np.linalg.norm(estimated_px[seen] - truth_px[seen], axis=-1)
    err_cells = np.linalg.norm((estimated_px[seen] - truth_px[seen]) / cell, axis=-1)
    if regions is None:
        regions = goal_regions(mdp, config.evaluation.goal_dilation)
    corners = estimated_px[triangle_vertices(config)]
    states = mdp.grid.hash(corners)
    in_goal = [bool(s >= 0 and regions[k][s]) for k, s in enumerate(states)]
    rms_cells = float(np.sqrt(np.mean(err_cells**2)))
    return TriangleScore(float(np.sqrt(np.mean(err_px**2))), rms_cells, float(err_cells.max()), int(sum(in_goal)),
                         bool(rms_cells < config.evaluation.success_rms_cells and all(in_goal)),
                         float(visible.mean()))
