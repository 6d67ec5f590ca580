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


#: numpy's pairwise summation: blocks of at most this many values are summed by eight accumulators.
PAIRWISE_BLOCK = 128


@numba.njit(cache=True)
def _block_sum(a, lo, n):
    """numpy's sum of at most :data:`PAIRWISE_BLOCK` values ``a[lo:lo + n]``: below eight one by one; else eight
    running sums combined pairwise, then the rest one by one."""
    if n < 8:
        total = 0.0
        for i in range(lo, lo + n):
            total += a[i]
        return total
    r = a[lo:lo + 8].copy()
    i = 8
    while i < n - n % 8:
        for j in range(8):
            r[j] += a[lo + i + j]
        i += 8
    total = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        total += a[lo + i]
        i += 1
    return total


@numba.njit(cache=True)
def _pairwise_sum(a, lo, n):
    """numpy's sum of ``a[lo:lo + n]`` (``np.add.reduce`` of a contiguous float64 array), its operations one for one:
    a block of at most :data:`PAIRWISE_BLOCK` values by :func:`_block_sum`; a longer run as the sum of its two halves
    (the first a multiple of eight long), each summed so.  numpy recurses; this walks the same tree with a stack of
    its own (numba's cache cannot hold a recursive function): each node is (start, length, halves summed), and the
    sum of its first half waits in ``left``."""
    if n <= PAIRWISE_BLOCK:
        return _block_sum(a, lo, n)
    starts, lengths, done, left = np.empty(128, np.int64), np.empty(128, np.int64), np.empty(128, np.int64), \
        np.empty(128)
    starts[0], lengths[0], done[0], top = lo, n, 0, 1
    value = 0.0
    while top:
        node = top - 1
        length = lengths[node]
        half = length // 2 - (length // 2) % 8
        if length > PAIRWISE_BLOCK and done[node] < 2:
            child = (starts[node], half) if done[node] == 0 else (starts[node] + half, length - half)
            starts[top], lengths[top], done[top] = child[0], child[1], 0
            top += 1
            continue
        value = _block_sum(a, starts[node], length)  # a leaf: a longer node is completed by its second half below
        top -= 1
        while top:  # hand the value to the parent: it is the first half's sum, or completes the parent
            parent = top - 1
            done[parent] += 1
            if done[parent] == 1:
                left[parent] = value
                break
            value = left[parent] + value
            top -= 1
    return value


@numba.njit(cache=True)
def demonstration_means(errors, starts, steps, means):
    """The mean |TD error| of each demonstration that updated T (``steps > 0``), into ``means``: the reference's
    ``np.abs(e[np.isfinite(e)]).mean()`` of its errors ``e``, numpy's pairwise sum divided by the count, bit for bit
    (``tests/test_fastview.py``); NaN where none of its errors is finite."""
    buffer = np.empty(len(errors))
    for d in range(len(steps)):
        if steps[d] <= 0:
            continue
        count = 0
        for i in range(starts[d], starts[d + 1]):
            if np.isfinite(errors[i]):
                buffer[count] = abs(errors[i])
                count += 1
        means[d] = _pairwise_sum(buffer, 0, count) / count if count else np.nan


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


# --- J over a demonstration set, one map at a time (the Nelder-Mead searches), and eq. (6) at every step --------


@numba.njit(cache=True)
def _value_of(padded, k, u, v, cell_u, cell_v, grid):
    """Eq. (8) for object ``k`` of ``padded`` (n_objects, grid + 2, grid + 2): :func:`_value`'s operations, one for
    one, without taking a view of ``padded[k]``."""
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
    top = padded[k, r0, c0] + wx * (padded[k, r0, c0 + 1] - padded[k, r0, c0])
    bottom = padded[k, r0 + 1, c0] + wx * (padded[k, r0 + 1, c0 + 1] - padded[k, r0 + 1, c0])
    return top + wy * (bottom - top)


@numba.njit(cache=True)
def frame_layout(visible, starts, objects, gamma, form):
    """What :func:`objective` works out per frame, once for a set: each frame's object, whether its step counts
    towards J (valid, eq. (6) defined, and kept by ``form``), whether it is the touch, and the Monte-Carlo target
    gamma^(steps to the touch), computed as :func:`objective` computes it (float64 ** int64)."""
    n_frames = len(visible)
    frame_object = np.zeros(n_frames, np.int64)
    counted = np.zeros(n_frames, np.bool_)
    last = np.zeros(n_frames, np.bool_)
    target = np.zeros(n_frames)
    for d in range(len(objects)):
        a, n, k = starts[d], starts[d + 1] - starts[d], objects[d]
        for t in range(n):
            i = a + t
            is_last = t == n - 1
            frame_object[i] = k
            last[i] = is_last
            keep = not ((form == 3 and not is_last) or (form == 4 and is_last))
            counted[i] = visible[i] and (is_last or visible[i + 1]) and keep
            if form == 2:
                target[i] = gamma ** (n - 1 - t)
    return frame_object, counted, last, target


@numba.njit(cache=True)
def _j(padded, goals, obs, frame_object, counted, last, target, phi, gamma, cell_u, cell_v, grid, literal, form):
    """J at one affine of pixels ``phi``: :func:`objective`'s sum in its order, over the frames laid out by
    :func:`frame_layout`.  Each counted step takes T o_x (eq. 5), V there (eq. 8) and eq. (6)'s TD error with the
    same operations as :func:`objective`; V at the next frame is computed once and reused as that frame's own V."""
    total = 0.0
    count = 0
    cached = -1
    cached_value = 0.0
    for i in range(len(obs)):
        if not counted[i]:
            continue
        k = frame_object[i]
        u = obs[i, 0] * phi[0] + obs[i, 1] * phi[1] + phi[2]
        w = obs[i, 0] * phi[3] + obs[i, 1] * phi[4] + phi[5]
        now = cached_value if cached == i else _value_of(padded, k, u, w, cell_u, cell_v, grid)
        if form == 2:  # Monte-Carlo target: the discounted touch
            e = target[i] - now
        else:
            if literal:
                r = _goal(goals[k], u, w, cell_u, cell_v, grid)
                terminal = last[i] or r > 0
            else:
                r = 1.0 if last[i] else 0.0
                terminal = last[i]
            if terminal:
                after = 0.0
            else:
                u1 = obs[i + 1, 0] * phi[0] + obs[i + 1, 1] * phi[1] + phi[2]
                w1 = obs[i + 1, 0] * phi[3] + obs[i + 1, 1] * phi[4] + phi[5]
                after = _value_of(padded, k, u1, w1, cell_u, cell_v, grid)
                cached, cached_value = i + 1, after
            e = r + gamma * after - now
        total += e * e if form == 1 else abs(e)
        count += 1
    return total / count if count else np.nan


@numba.njit(cache=True)
def objective_maps(padded, goals, obs, frame_object, counted, last, target, phis, gamma, cell_u, cell_v, grid,
                   literal, form):
    """J for each affine of pixels in ``phis`` (k, 6), by :func:`_j` (equal to :func:`objective` bit for bit)."""
    out = np.empty(len(phis))
    for j in range(len(phis)):
        out[j] = _j(padded, goals, obs, frame_object, counted, last, target, phis[j], gamma, cell_u, cell_v, grid,
                    literal, form)
    return out


@numba.njit(cache=True)
def objective_map(padded, goals, obs, frame_object, counted, last, target, phi, gamma, cell_u, cell_v, grid,
                  literal, form):
    """J at one affine of pixels ``phi`` (6,), as a float, by :func:`_j` (for the minimiser searches)."""
    return _j(padded, goals, obs, frame_object, counted, last, target, phi, gamma, cell_u, cell_v, grid, literal,
              form)


@numba.njit(cache=True)
def step_errors(padded, goals, positions, visible, starts, objects, gamma, cell_u, cell_v, grid, literal):
    """Eq. (6) at every frame of a set at given pixel positions (n, 2): the compiled twin of
    :func:`replication.model.objective.step_errors`, with its operations one for one.

    A frame not seen is at NaN, where eq. (8) gives 0 (the reference's clip of a non-finite index); the TD error is
    NaN where the step is not valid, V at the next frame NaN at the touch.  Returns the error, V, V at the next frame
    and the touch flags (n,).
    """
    n_frames = len(positions)
    error = np.full(n_frames, np.nan)
    value = np.full(n_frames, np.nan)
    next_value = np.full(n_frames, np.nan)
    touch = np.zeros(n_frames, np.bool_)
    for d in range(len(objects)):
        a, n, k = starts[d], starts[d + 1] - starts[d], objects[d]
        for t in range(n):
            i = a + t
            u, w = (positions[i, 0], positions[i, 1]) if visible[i] else (np.nan, np.nan)
            value[i] = _value_of(padded, k, u, w, cell_u, cell_v, grid)
        for t in range(n):
            i = a + t
            is_last = t == n - 1
            if not (visible[i] and (is_last or visible[i + 1])):
                if not is_last:
                    next_value[i] = value[i + 1]
                continue
            if literal:
                r = _goal(goals[k], positions[i, 0], positions[i, 1], cell_u, cell_v, grid)
                terminal = is_last or r > 0
            else:
                r = 1.0 if is_last else 0.0
                terminal = is_last
            error[i] = r + gamma * (0.0 if terminal else value[i + 1]) - value[i]
            if not is_last:
                next_value[i] = value[i + 1]
        touch[a + n - 1] = True
    return error, value, next_value, touch
