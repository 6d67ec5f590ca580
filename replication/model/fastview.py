"""A compiled twin of the view-estimation loop of :mod:`replication.model.view` (eqs. 5-9, per step or per demonstration).

:class:`replication.model.view.ViewEstimator` is the readable reference: one numpy
call per observed step.  This module runs the same loop over a whole set of
demonstrations in one compiled call (numba), repeating the reference's
floating-point operations one for one and in the same order, so both give the
same phi after every demonstration (``tests/test_fastview.py`` checks it to
1e-9 over whole runs; in practice they agree bit for bit).  The per-step
descent is sensitive to the last bit of every operation: any reordering here
(or a fused multiply-add) would give a different trajectory.

Nothing here is new method: eq. (5) maps each frame, eq. (8) interpolates V
bilinearly between cell centres, eq. (6) forms the TD error, eq. (9) takes
central differences over the twelve perturbed phi_ij, eq. (7) steps phi.
"""

from __future__ import annotations

import numba
import numpy as np

#: Row i and column j of T for each of the six parameters phi_ij, in phi's order.
_ROW = np.array([0, 0, 0, 1, 1, 1])
_COL = np.array([0, 1, 2, 0, 1, 2])


@numba.njit(cache=True)
def _value(padded, u, v, cell_u, cell_v, grid):
    """Eq. (8) at one pixel position, as :meth:`replication.model.value.StateGrid.interpolate` computes it."""
    gx = u / cell_u + 0.5
    gy = v / cell_v + 0.5
    if not np.isfinite(gx):
        gx = -10.0
    if not np.isfinite(gy):
        gy = -10.0
    gx = min(max(gx, 0.0), grid + 1.0)
    gy = min(max(gy, 0.0), grid + 1.0)
    c0 = min(int(gx), grid)
    r0 = min(int(gy), grid)
    wx = gx - c0
    wy = gy - r0
    top = padded[r0, c0] + wx * (padded[r0, c0 + 1] - padded[r0, c0])
    bottom = padded[r0 + 1, c0] + wx * (padded[r0 + 1, c0 + 1] - padded[r0 + 1, c0])
    return top + wy * (bottom - top)


@numba.njit(cache=True)
def _goal(goals, u, v, cell_u, cell_v, grid):
    """r(F_hash(d_x)) of eq. (6), as :meth:`replication.model.view.ValueLandscape.reward` computes it."""
    if not (np.isfinite(u) and np.isfinite(v)):
        return 0.0
    col = int(np.floor(u / cell_u))
    row = int(np.floor(v / cell_v))
    if col < 0 or col >= grid or row < 0 or row >= grid:
        return 0.0
    return 1.0 if goals[row * grid + col] else 0.0


@numba.njit(cache=True)
def _to_pixels(x, y, m, b, full):
    """T's coordinates to pixels, as :meth:`replication.model.view.Coordinates.to_pixels` computes it."""
    if full:
        return x * m[0, 0] + y * m[0, 1] + b[0], x * m[1, 0] + y * m[1, 1] + b[1]
    return x * m[0, 0] + b[0], y * m[1, 1] + b[1]


@numba.njit(cache=True)
def _variants(phi, x, y, delta, m, b, full, out_u, out_v):
    """Eq. (5) for phi and its 12 perturbations (centre, 6 plus, 6 minus), in pixels, into ``out_u, out_v``."""
    cx = x * phi[0] + y * phi[1] + phi[2]
    cy = x * phi[3] + y * phi[4] + phi[5]
    out_u[0], out_v[0] = _to_pixels(cx, cy, m, b, full)
    for p in range(6):
        col = _COL[p]
        step = delta * (x if col == 0 else (y if col == 1 else 1.0))
        if _ROW[p] == 0:
            out_u[1 + p], out_v[1 + p] = _to_pixels(cx + step, cy + 0.0, m, b, full)
            out_u[7 + p], out_v[7 + p] = _to_pixels(cx - step, cy - 0.0, m, b, full)
        else:
            out_u[1 + p], out_v[1 + p] = _to_pixels(cx + 0.0, cy + step, m, b, full)
            out_u[7 + p], out_v[7 + p] = _to_pixels(cx - 0.0, cy - step, m, b, full)


@numba.njit(cache=True)
def learn(padded, goals, obs, visible, starts, objects, phi0, gamma, beta, delta, m, b, full, cell_u, cell_v, grid,
          literal, per_step):
    """The reference loop of :meth:`replication.model.view.ViewEstimator.observe` over every demonstration.

    ``padded`` (n_objects, grid + 2, grid + 2) are the observer's values with a
    zero border, ``goals`` (n_objects, n_states) its goal states; ``obs`` (n, 2)
    and ``visible`` (n,) every observed frame in T's coordinates, demonstration
    d being ``starts[d]:starts[d + 1]`` and reaching ``objects[d]``.  Pixels are
    ``m x + b`` (only the diagonal of ``m`` unless ``full``).  Returns phi after each demonstration (n_demos, 6),
    the number of valid steps of each, the mean |TD error| of each (per step
    only; NaN otherwise), the TD error of every valid step before its update
    (NaN elsewhere), and the first demonstration after which phi was not
    finite (-1 if none).
    """
    n_demos = len(objects)
    phis = np.empty((n_demos, 6))
    steps = np.zeros(n_demos, np.int64)
    means = np.full(n_demos, np.nan)
    errors = np.full(len(obs), np.nan)
    phi = phi0.copy()
    twodelta = 2 * delta
    u0 = np.empty(13)
    v0 = np.empty(13)
    u1 = np.empty(13)
    v1 = np.empty(13)
    e = np.empty(13)
    diverged = -1
    for d in range(n_demos):
        a = starts[d]
        k = objects[d]
        n = starts[d + 1] - a
        valid = np.empty(n, np.bool_)
        for t in range(n):
            valid[t] = visible[a + t] and (t == n - 1 or visible[a + t + 1])
        n_valid = 0
        for t in range(n):
            n_valid += valid[t]
        steps[d] = n_valid
        if n_valid == 0:
            phis[d] = phi
            continue
        total, first = 0.0, True
        sums = np.zeros(6)
        for t in range(n):
            if not valid[t]:
                continue
            _td(padded[k], goals[k], obs, a + t, t == n - 1, phi, gamma, delta, m, b, full, cell_u, cell_v, grid,
                literal, u0, v0, u1, v1, e)
            errors[a + t] = e[0]
            total += abs(e[0])
            for p in range(6):
                g = (abs(e[1 + p]) - abs(e[7 + p])) / twodelta  # eq. (9)
                if per_step:
                    phi[p] = phi[p] - beta * g  # eq. (7) after this step
                else:
                    sums[p] = g if first else sums[p] + g
            first = False
        if per_step:
            means[d] = total / n_valid
        else:
            for p in range(6):
                phi[p] = phi[p] - beta * (sums[p] / n_valid)  # eq. (7) with the demonstration's mean gradient
        phis[d] = phi
        finite = True
        for p in range(6):
            finite = finite and np.isfinite(phi[p])
        if not finite:
            diverged = d
            break
    return phis, steps, means, errors, diverged


@numba.njit(cache=True)
def _td(values, goals, obs, i, last, phi, gamma, delta, m, b, full, cell_u, cell_v, grid, literal, u0, v0, u1, v1, e):
    """Eq. (6) at frame ``i`` for phi and its 12 perturbations, into ``e`` (the frame after is ``i + 1``)."""
    _variants(phi, obs[i, 0], obs[i, 1], delta, m, b, full, u0, v0)
    if not last:
        _variants(phi, obs[i + 1, 0], obs[i + 1, 1], delta, m, b, full, u1, v1)
    for q in range(13):
        v_now = _value(values, u0[q], v0[q], cell_u, cell_v, grid)
        if literal:
            r = _goal(goals, u0[q], v0[q], cell_u, cell_v, grid)
            terminal = last or r > 0
        else:
            r = 1.0 if last else 0.0
            terminal = last
        v_next = 0.0 if terminal else _value(values, u1[q], v1[q], cell_u, cell_v, grid)
        e[q] = r + gamma * v_next - v_now


#: The forms of the objective :func:`objective` can take (see :mod:`replication.model.objective`).
FORM_CODES = {"abs": 0, "squared": 1, "monte_carlo": 2, "touch": 3, "interior": 4}


@numba.njit(cache=True)
def objective(padded, goals, obs, visible, starts, objects, phis, gamma, cell_u, cell_v, grid, literal, form):
    """J for each map in ``phis`` (k, 6), an affine of pixels: the mean of one form of eq. (6)'s TD error over the
    valid steps of every demonstration (the steps eq. (7) learns from), with T o_x in pixels as eq. (8)'s input."""
    out = np.empty(len(phis))
    v = np.empty(len(obs))
    u_px = np.empty(len(obs))
    v_px = np.empty(len(obs))
    for j in range(len(phis)):
        phi = phis[j]
        for i in range(len(obs)):
            u_px[i] = obs[i, 0] * phi[0] + obs[i, 1] * phi[1] + phi[2]
            v_px[i] = obs[i, 0] * phi[3] + obs[i, 1] * phi[4] + phi[5]
        total = 0.0
        count = 0
        for d in range(len(objects)):
            a, n, k = starts[d], starts[d + 1] - starts[d], objects[d]
            for t in range(n):
                v[a + t] = _value(padded[k], u_px[a + t], v_px[a + t], cell_u, cell_v, grid) if visible[a + t] else 0.0
            for t in range(n):
                last = t == n - 1
                if not (visible[a + t] and (last or visible[a + t + 1])):
                    continue
                if (form == 3 and not last) or (form == 4 and last):
                    continue
                if form == 2:  # Monte-Carlo target: the discounted touch, gamma^(steps to it)
                    e = gamma ** (n - 1 - t) - v[a + t]
                else:
                    if literal:
                        r = _goal(goals[k], u_px[a + t], v_px[a + t], cell_u, cell_v, grid)
                        terminal = last or r > 0
                    else:
                        r = 1.0 if last else 0.0
                        terminal = last
                    e = r + gamma * (0.0 if terminal else v[a + t + 1]) - v[a + t]
                total += e * e if form == 1 else abs(e)
                count += 1
        out[j] = total / count if count else np.nan
    return out
