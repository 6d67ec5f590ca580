"""The baselines that bracket the method (decisions, "Baselines"), as estimates of the evaluation triangle.

Identity: what the observer sees.  Oracle least-squares affine from the true
correspondences: the best any affine T can do.  Oracle homography by DLT: the
best of the true model class (a plane seen by two cameras).  Three-touch
affine: the affine fixed exactly by the three touched objects.  The oracles
are fitted to the evaluated triangle itself; :func:`region_affine` is the best
single affine over the whole demonstrated region, the most an affine map could
learn from the demonstrations.  Collapsed: the true triangle projected onto
its principal axis, a shape that a small RMS error alone would let pass
(decision 21).
"""

from __future__ import annotations

import numpy as np

from replication.config import Config
from replication.model.demonstrations import triangle_vertices
from replication.model.perception import Frames
from replication.model.view import apply_affine
from replication.sim.geometry import denormalise, normalise


def fit_affine(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Least-squares affine phi (6,) with dst ~ T src."""
    a = np.c_[src, np.ones(len(src))]
    sol, *_ = np.linalg.lstsq(a, dst, rcond=None)
    return np.r_[sol[:, 0], sol[:, 1]]


def fit_homography(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Direct linear transform (Hartley's normalised DLT): 3 x 3 H with dst ~ H src."""
    def conditioner(p):
        mean, scale = p.mean(0), np.sqrt(2) / np.mean(np.linalg.norm(p - p.mean(0), axis=1))
        return np.array([[scale, 0, -scale * mean[0]], [0, scale, -scale * mean[1]], [0, 0, 1]])

    c_src, c_dst = conditioner(src), conditioner(dst)
    s = np.c_[src, np.ones(len(src))] @ c_src.T
    d = np.c_[dst, np.ones(len(dst))] @ c_dst.T
    rows = []
    for (x, y, w), (u, v, z) in zip(s, d, strict=True):
        rows.append([0, 0, 0, -z * x, -z * y, -z * w, v * x, v * y, v * w])
        rows.append([z * x, z * y, z * w, 0, 0, 0, -u * x, -u * y, -u * w])
    _, _, vt = np.linalg.svd(np.asarray(rows), full_matrices=False)
    h = np.linalg.inv(c_dst) @ vt[-1].reshape(3, 3) @ c_src
    return h / h[2, 2]


def apply_homography(h: np.ndarray, x: np.ndarray) -> np.ndarray:
    p = np.c_[x, np.ones(len(x))] @ h.T
    return p[:, :2] / p[:, 2:]


def baseline_estimates(config: Config, tri: Frames) -> dict[str, np.ndarray]:
    """The baselines' estimates of the triangle, in pixels (NaN where a baseline cannot be formed).

    The oracles are fitted to the true correspondences of the evaluated
    triangle itself: the best any affine (or homography) can do on it.
    """
    w, h = config.scene.image_width, config.scene.image_height
    obs_n = normalise(tri.observed, w, h)
    out = {"identity": tri.observed.copy()}
    both = tri.visible & tri.truth_visible
    src, dst = obs_n[both], normalise(tri.truth[both], w, h)
    nan = np.full_like(tri.observed, np.nan)
    enough = both.sum() >= 4
    out["oracle_affine"] = denormalise(apply_affine(fit_affine(src, dst), obs_n), w, h) if enough else nan
    out["oracle_homography"] = denormalise(apply_homography(fit_homography(src, dst), obs_n), w, h) if enough else nan
    corners = triangle_vertices(config)
    if tri.visible[corners].all():
        phi = fit_affine(obs_n[corners], normalise(tri.truth[corners], w, h))
        out["three_touch"] = denormalise(apply_affine(phi, obs_n), w, h)
    else:
        out["three_touch"] = nan
    out["collapsed"] = collapsed(tri.truth)
    return out


def collapsed(truth: np.ndarray) -> np.ndarray:
    """The true trajectory projected onto its principal axis (through its centroid): a line, scored like an
    estimate (decision 21)."""
    centre = truth.mean(axis=0)
    _, _, vt = np.linalg.svd(truth - centre, full_matrices=False)
    return centre + np.outer((truth - centre) @ vt[0], vt[0])


def region_affine(config: Config, demos: Frames) -> np.ndarray | None:
    """Least-squares affine over every demonstrated frame: the best single affine for the whole valued region."""
    both = demos.visible & demos.truth_visible
    if both.sum() < 4:
        return None
    w, h = config.scene.image_width, config.scene.image_height
    return fit_affine(normalise(demos.observed[both], w, h), normalise(demos.truth[both], w, h))
