"""The minimiser searches of J (decisions 19-20), compiled: scipy's Nelder-Mead on J(T(theta)), in one call.

:func:`replication.experiments.mechanism._minima` and :func:`~replication.experiments.mechanism._search` minimise
J, the mean |TD error| of eq. (7)'s objective, over the searches' scaled coordinates theta (six numbers: the shift
of the triangle's centre in cells and the change of the linear part).  The reference is
``scipy.optimize.minimize(method="Nelder-Mead")`` with an initial simplex, ``maxfev``, ``xatol`` and ``fatol``, of
``lambda theta: j.one(to_phi(theta))``; most of a search's time there is spent outside J, in scipy's loop and in
``to_phi``'s small numpy products.  :func:`nelder_mead` is that loop and ``to_phi`` in numba, calling the compiled J
(:func:`replication.model.fastview.objective_map`) directly:

- the operations of scipy 1.17's ``_minimize_neldermead`` (``adaptive=False``, no bounds), one for one and in the
  same order: the same reflection, expansion, contraction and shrink coefficients, the centroid as numpy's
  row-by-row sum, the same comparisons, NaN included, and numpy's stable insertion sort of the simplex (its
  ``argsort`` of seven values, NaN last);
- its budget: a call beyond ``maxfev`` ends the iteration where scipy's ``_MaxFuncCallError`` does, leaving the
  simplex as scipy leaves it;
- ``to_phi`` (:func:`replication.experiments.mechanism._scaled`), with its products summed in numpy's order.

``tests/test_fastsearch.py`` checks the end point and the number of evaluations bit for bit against scipy, at four
placements, on two sets and with two forms of J, from the searches' named starts and seeded perturbations, with
budgets from 1 to 400 evaluations, under the pins of :mod:`replication.cpu` (which fix
numpy's and OpenBLAS's arithmetic; numba compiles for the generic x86-64 CPU, without fused multiply-adds).
"""

from __future__ import annotations

import numba
import numpy as np

from replication.model.fastview import _j

#: Nelder-Mead's coefficients as scipy gives them without ``adaptive``: reflection, expansion, contraction, shrink.
RHO, CHI, PSI, SIGMA = 1, 2, 0.5, 0.5
#: The point an iteration tries after the reflection: expanded, contracted outside or inside.
EXPANSION, OUTSIDE, INSIDE = 0, 1, 2


@numba.njit(cache=True)
def to_phi(theta, unit, centre, cell, oracle, out):
    """``_scaled``'s theta -> T into ``out`` (6,): P o T* for P the shift of c by ``theta[:2]`` cells and the linear
    part I + unit * theta[2:6] about c (numpy's ``eye2 + unit * theta[2:].reshape(2, 2)``, ``linear @ centre`` and
    ``(p @ oracle)[:2]``, each sum in numpy's order)."""
    l00 = 1.0 + unit * theta[2]
    l01 = 0.0 + unit * theta[3]
    l10 = 0.0 + unit * theta[4]
    l11 = 1.0 + unit * theta[5]
    t0 = centre[0] - (l00 * centre[0] + l01 * centre[1]) + theta[0] * cell[0]
    t1 = centre[1] - (l10 * centre[0] + l11 * centre[1]) + theta[1] * cell[1]
    for j in range(3):
        out[j] = l00 * oracle[0, j] + l01 * oracle[1, j] + t0 * oracle[2, j]
        out[3 + j] = l10 * oracle[0, j] + l11 * oracle[1, j] + t1 * oracle[2, j]


@numba.njit(cache=True)
def _less(a, b):
    """numpy's order of floats for sorting: NaN after every number."""
    return a < b or (b != b and a == a)


@numba.njit(cache=True)
def _sort(sim, fsim):
    """``ind = np.argsort(fsim); sim = np.take(sim, ind, 0); fsim = np.take(fsim, ind, 0)`` for a few values: numpy's
    insertion sort of the indices (stable), then the rows taken in that order."""
    n = len(fsim)
    ind = np.arange(n)
    for i in range(1, n):
        vi = ind[i]
        j = i
        while j > 0 and _less(fsim[vi], fsim[ind[j - 1]]):
            ind[j] = ind[j - 1]
            j -= 1
        ind[j] = vi
    sim[:] = sim[ind].copy()
    fsim[:] = fsim[ind].copy()


@numba.njit(cache=True)
def _largest(values):
    """``np.max(values)``: NaN if any value is NaN."""
    out = values[0]
    for v in values:
        if v != v:
            return v
        if v > out:
            out = v
    return out


@numba.njit(cache=True)
def nelder_mead(padded, goals, obs, frame_object, counted, last, target, gamma, cell_u, cell_v, grid, literal, form,
                unit, centre, cell, oracle, simplex, maxfev, xatol, fatol):
    """scipy's Nelder-Mead of J(to_phi(theta)) from ``simplex`` (N + 1, N), at most ``maxfev`` evaluations of J,
    stopping where every vertex is within ``xatol`` of the best and every J within ``fatol``.  J's arguments are
    :func:`replication.model.fastview.objective_map`'s, the next four :func:`to_phi`'s.  Returns the best vertex
    (scipy's ``result.x``) and the number of evaluations (``result.nfev``)."""
    n = simplex.shape[1]
    sim = simplex.copy()
    fsim = np.full(n + 1, np.inf)
    phi = np.empty(6)
    calls = 0

    def j_at(x, phi):
        to_phi(x, unit, centre, cell, oracle, phi)
        return _j(padded, goals, obs, frame_object, counted, last, target, phi, gamma, cell_u, cell_v, grid,
                  literal, form)

    for k in range(n + 1):
        if calls >= maxfev:
            break
        calls += 1
        fsim[k] = j_at(sim[k], phi)
    _sort(sim, fsim)
    xbar = np.empty(n)
    while calls < maxfev:
        if _largest(np.abs(sim[1:] - sim[0]).ravel()) <= xatol and _largest(np.abs(fsim[0] - fsim[1:])) <= fatol:
            break
        xbar[:] = sim[0]
        for k in range(1, n):
            xbar += sim[k]
        xbar /= n
        xr = (1 + RHO) * xbar - RHO * sim[-1]
        calls += 1
        fxr = j_at(xr, phi)
        if not fxr < fsim[0] and fxr < fsim[-2]:  # scipy's order of tests, NaN included: accept the reflection
            sim[-1], fsim[-1] = xr, fxr
            _sort(sim, fsim)
            continue
        if fxr < fsim[0]:
            trial, kind = (1 + RHO * CHI) * xbar - RHO * CHI * sim[-1], EXPANSION
        elif fxr < fsim[-1]:
            trial, kind = (1 + PSI * RHO) * xbar - PSI * RHO * sim[-1], OUTSIDE
        else:
            trial, kind = (1 - PSI) * xbar + PSI * sim[-1], INSIDE
        if calls >= maxfev:  # scipy's _MaxFuncCallError: the iteration ends here
            _sort(sim, fsim)
            break
        calls += 1
        f = j_at(trial, phi)
        if kind == EXPANSION:
            if f < fxr:
                sim[-1], fsim[-1] = trial, f
            else:
                sim[-1], fsim[-1] = xr, fxr
        elif (kind == OUTSIDE and f <= fxr) or (kind == INSIDE and f < fsim[-1]):
            sim[-1], fsim[-1] = trial, f
        else:  # shrink towards the best vertex
            for j in range(1, n + 1):
                sim[j] = sim[0] + SIGMA * (sim[j] - sim[0])
                if calls >= maxfev:
                    break
                calls += 1
                fsim[j] = j_at(sim[j], phi)
        _sort(sim, fsim)
    return sim[0].copy(), calls
