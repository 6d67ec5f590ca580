"""Typed results of the view-estimation runs (Sec. III-B, Figs. 5-8): what a run is asked to do and what it found.

Plain frozen dataclasses of numbers, strings and numpy arrays, so the cache
(:mod:`replication.engine.codec`) can store and check them without pickle and figures
and tables can read them by name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np
import pandas as pd

from replication.model.view import Coordinates
from replication.sim.geometry import Placement

#: The TD method and the baselines that bracket it (decisions, "Baselines"), in the tables' order: what the observer
#: sees, the best affine and the best homography on the triangle, the affine of the three touches, the best affine
#: over the demonstrated region (what the demonstrations can teach an affine map), and the true triangle collapsed
#: onto its principal axis (a shape that RMS alone would let pass, decision 21).
METHODS = ("td", "identity", "oracle_affine", "oracle_homography", "three_touch", "region_affine", "collapsed")


@dataclass(frozen=True)
class RunSpec:
    """One view-estimation run: where the observer stands, which demonstration set (seed), and whether to keep
    the estimated triangle at every learning-curve point (Figs. 5(c), 6(c))."""

    placement: Placement
    seed: int
    snapshots: bool = False


@dataclass(frozen=True)
class TriangleScore:
    """How close an estimated triangle is to the true one in the self view, in size and in shape (decisions 15,
    21); :mod:`replication.experiments.metrics` says how each is measured."""

    rms_px: float
    rms_cells: float
    max_cells: float
    vertices_in_goal: int
    success: bool  # decision 15 with the shape guard of decision 21
    visible_fraction: float
    corner_rms_cells: float  # RMS error of the three corners
    relative_corner_rms: float  # corner_rms_cells over the true corners' RMS radius about their centroid
    area_ratio: float  # signed area of the estimated corners over the true corners' (negative: flipped)
    procrustes: float  # shape distance after the best similarity, in [0, 1]
    shape_ok: bool  # area_ratio within evaluation.area_ratio_range (decision 21)


@dataclass(frozen=True)
class Triangle:
    """The evaluation triangle in pixels: observed (o_x), true self view, and each method's estimate."""

    observed: Annotated[np.ndarray, "f", ("n", 2)]  # (n, 2)
    truth: Annotated[np.ndarray, "f", ("n", 2)]  # (n, 2)
    visible: Annotated[np.ndarray, "b", ("n",)]  # (n,) bool: the observer sees the palm
    estimates: dict[str, Annotated[np.ndarray, "f", ("n", 2)]]  # method -> (n, 2), NaN where it cannot be formed


@dataclass(frozen=True)
class LearningCurve:
    """The triangle's error while T learns, every ``view.eval_every`` demonstrations (first row: before learning)."""

    demos: Annotated[np.ndarray, "iu", ("rows",)]  # demonstrations that updated T so far
    td_steps: Annotated[np.ndarray, "iu", ("rows",)]
    mean_abs_td: Annotated[np.ndarray, "f", ("rows",)]  # mean |TD error| over the block since the previous row
    rms_px: Annotated[np.ndarray, "f", ("rows",)]
    rms_cells: Annotated[np.ndarray, "f", ("rows",)]
    max_cells: Annotated[np.ndarray, "f", ("rows",)]
    vertices_in_goal: Annotated[np.ndarray, "iu", ("rows",)]
    phi: Annotated[np.ndarray, "f", ("rows", 6)]  # (rows, 6)

    def table(self) -> pd.DataFrame:
        columns = {name: getattr(self, name) for name in
                   ("demos", "td_steps", "mean_abs_td", "rms_px", "rms_cells", "max_cells", "vertices_in_goal")}
        columns.update({f"phi{i + 1}{j + 1}": self.phi[:, 3 * i + j] for i in range(2) for j in range(3)})
        return pd.DataFrame(columns)


@dataclass(frozen=True)
class RunResult:
    """One run: the learned T, the triangle test for the TD method and the baselines, and how learning went."""

    spec: RunSpec
    perception: str
    coords: Coordinates  # the coordinates T learned in
    phi: Annotated[np.ndarray, "f", (6,)]  # (6,) in those coordinates
    phi_px: Annotated[np.ndarray, "f", (6,)]  # (6,) the same map, as an affine of pixels
    demos: int
    td_steps: int
    scores: dict[str, TriangleScore]  # by method, in the order of METHODS
    curve: LearningCurve
    triangle: Triangle
    transit: Annotated[np.ndarray, "f", ("rows", "n", 2)] | None  # (rows, n, 2): the TD estimate at each curve row (spec.snapshots)
    rho_median: float  # demonstrator's per-frame travel over the observer's own step (decision 10)
    rho_iqr: tuple[float, float]
    visible_fraction_demos: float
    frames_per_demo: float
    seconds: float


@dataclass(frozen=True)
class RenderedCheckSpec:
    """The check of projected against rendered perception at one placement, and the learned T it scores (as an
    affine of pixels, whatever coordinates it was learned in)."""

    placement: Placement
    seed: int
    phi_px: tuple[float, ...]


@dataclass(frozen=True)
class RenderedCheck:
    """Colour processing of rendered images against the analytic projection, over the same frames."""

    frames: int
    compared: int
    visible_agree: float
    max_px: float
    median_px: float
    p99_px: float
    triangle_rendered: Annotated[np.ndarray, "f", ("n", 2)]  # (n, 2) the triangle as colour processing sees it
    triangle_estimate: Annotated[np.ndarray, "f", ("n", 2)]  # (n, 2) the learned T applied to it
    td_rms_cells_rendered: float
    td_success_rendered: bool
    render_seconds: float  # wall time of rendering and colour-processing the frames (renders/s; never in a table)
