"""The objective that eq. (7) descends, as a function of the map T: J(T), the mean |TD error| (Sec. II-D).

Eq. (7) moves phi down the gradient of |Delta V_t| one observed step at a
time; over many demonstrations that is, on average, a descent of

    J(T) = mean over the valid steps t of every demonstration of |Delta V_t(T)|,

eq. (6) evaluated at the estimated positions T o_x with V interpolated by eq.
(8).  Whether the true view of self minimises J decides whether the method can
find it at all; whether per-step descent reaches J's minimum is a separate
question (conditioning, local minima).  J is computed for maps of pixels, so
it does not depend on the coordinates T is learned in.

Forms, to test whether another objective would have its minimum nearer the
truth: ``abs`` (eq. 7's), ``squared``, ``monte_carlo`` (|gamma^(steps to the
touch) - V_t|, no bootstrapping), ``touch`` (the last step only) and
``interior`` (every step but the last).

:class:`Objective` is the one compiled evaluation of J that the landscapes, the
minimiser searches and the error budget share, and :meth:`Objective.step_errors`
the compiled twin of :func:`step_errors` (the landscape's per-step terms); both
repeat the numpy reference's operations (:func:`objective_reference`, within a
relative 1e-12 because its mean sums pairwise; :func:`step_errors`, bit for bit).
:func:`j_ratio` times them side by side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from replication.model import fastview
from replication.model.fastview import FORM_CODES
from replication.model.perception import Frames
from replication.model.view import Coordinates, ValueLandscape, step_validity, td_errors

FORMS = tuple(FORM_CODES)


def pixel_landscape(landscape: ValueLandscape) -> ValueLandscape:
    """The same values with T acting on pixels."""
    return ValueLandscape(landscape.grid, landscape.values, landscape.goals, landscape.gamma, Coordinates.pixels())


class Objective:
    """J over every demonstration of ``frames``, for affines of pixels (compiled; the values padded once).

    One compiled evaluation serves the landscapes, the minimiser searches and the budget: eq. (5) maps each frame,
    eq. (8) interpolates V bilinearly, eq. (6) forms the TD error, and J is the mean of ``form`` of it over the
    valid steps (:func:`replication.model.fastview.objective_maps`).  It repeats the operations of
    :func:`replication.model.fastview.objective` one for one and in the same order, so the two agree bit for bit
    (``tests/test_objective.py`` checks equality); against the numpy reference :func:`objective_reference` the
    tests allow a relative difference of 1e-12 (they agree bit for bit in practice).
    """

    def __init__(self, landscape: ValueLandscape, frames: Frames, reward: str = "observed", form: str = "abs"):
        if form not in FORM_CODES:
            raise ValueError(f"form={form!r} is not allowed: expected one of {FORMS}")
        if form == "monte_carlo" and reward != "observed":
            raise ValueError("form='monte_carlo' needs reward='observed': its target is the observed touch")
        grid = landscape.grid
        padded, goals = grid.pad(landscape.values), np.asarray(landscape.goals, bool)
        obs, visible = np.asarray(frames.observed, float), np.asarray(frames.visible, bool)
        starts, objects = np.asarray(frames.starts, np.int64), np.asarray(frames.objects, np.int64)
        self._args = (padded, goals, obs, visible, starts, objects)  # fastview.objective's (the kernel before)
        self._rest = (landscape.gamma, *grid.cell_px, grid.grid, reward == "literal", FORM_CODES[form])
        layout = fastview.frame_layout(visible, starts, objects, float(landscape.gamma), FORM_CODES[form])
        self._frames = (padded, goals, obs, *layout)
        self._steps = (padded, goals)
        self._step_rest = self._rest[:-1]
        self.evaluations = 0

    def __call__(self, phis_px: np.ndarray) -> np.ndarray:
        """J for each affine of pixels in ``phis_px`` (k, 6), or one (6,)."""
        phis = np.atleast_2d(np.asarray(phis_px, float))
        self.evaluations += len(phis)
        return fastview.objective_maps(*self._frames, phis, *self._rest)

    def one(self, phi_px: np.ndarray) -> float:
        """J at one affine of pixels (6,) as a float, the same value as ``self(phi_px)[0]`` (for the searches)."""
        self.evaluations += 1
        return fastview.objective_map(*self._frames, phi_px, *self._rest)

    @property
    def kernel(self) -> tuple[tuple, tuple]:
        """The arguments of :func:`replication.model.fastview.objective_map` before ``phi`` and after it, for
        compiled code that evaluates J itself (:func:`replication.experiments.fastsearch.nelder_mead`)."""
        return self._frames, self._rest

    def step_errors(self, frames: Frames, positions_px: np.ndarray) -> StepErrors:
        """:func:`step_errors` of these values and this reward at ``positions_px`` (n, 2) of ``frames``, compiled
        (:func:`replication.model.fastview.step_errors`): the same operations, bit for bit in the tests."""
        arrays = fastview.step_errors(*self._steps, np.asarray(positions_px, float), np.asarray(frames.visible, bool),
                                      np.asarray(frames.starts, np.int64), np.asarray(frames.objects, np.int64),
                                      *self._step_rest)
        return StepErrors(*arrays)


@dataclass(frozen=True)
class StepErrors:
    """Eq. (6) at every valid step of a set of demonstrations, at given positions (pixels)."""

    error: np.ndarray  # (n,) TD error; NaN where the step is not valid
    value: np.ndarray  # (n,) V at the frame
    next_value: np.ndarray  # (n,) V at the next frame (NaN at the touch)
    touch: np.ndarray  # (n,) bool: the demonstration's last frame


def step_errors(landscape: ValueLandscape, frames: Frames, positions_px: np.ndarray, reward: str = "observed") -> StepErrors:
    """The reference: :func:`replication.model.view.td_errors` over each demonstration, at ``positions_px``."""
    land = pixel_landscape(landscape)
    n = len(positions_px)
    error, value, next_value = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    touch = np.zeros(n, bool)
    for d, k in enumerate(frames.objects):
        a, b = frames.starts[d], frames.starts[d + 1]
        x = np.where(frames.visible[a:b, None], positions_px[a:b], np.nan)
        valid = step_validity(frames.visible[a:b])
        errors = td_errors(land, int(k), x, reward)
        v = land.value(int(k), x)
        error[a:b] = np.where(valid, errors, np.nan)
        value[a:b] = v
        next_value[a:b - 1] = v[1:]
        touch[b - 1] = True
    return StepErrors(error, value, next_value, touch)


def objective_reference(landscape: ValueLandscape, frames: Frames, phi_px: np.ndarray, reward: str = "observed",
                        form: str = "abs") -> float:
    """J for one affine of pixels, from :func:`step_errors` (numpy), for testing :func:`objective`."""
    x = np.stack([frames.observed[:, 0] * phi_px[0] + frames.observed[:, 1] * phi_px[1] + phi_px[2],
                  frames.observed[:, 0] * phi_px[3] + frames.observed[:, 1] * phi_px[4] + phi_px[5]], axis=-1)
    steps = step_errors(landscape, frames, x, reward)
    valid = np.isfinite(steps.error)
    if form == "monte_carlo":
        to_touch = np.concatenate([np.arange(b - a)[::-1] for a, b in zip(frames.starts[:-1], frames.starts[1:],
                                                                           strict=True)])
        terms = np.abs(landscape.gamma ** to_touch - steps.value)
    elif form == "squared":
        terms = steps.error**2
    else:
        terms = np.abs(steps.error)
    if form == "touch":
        valid &= steps.touch
    elif form == "interior":
        valid &= ~steps.touch
    return float(terms[valid].mean()) if valid.any() else float("nan")


def j_ratio(landscape: ValueLandscape, frames: Frames, n: int = 200, reward: str = "observed", form: str = "abs",
            reference_n: int = 3, rounds: int = 5) -> dict[str, float]:
    """Side-by-side timings of J, in one process, on ``n`` fixed maps of pixels near the identity (no randomness).

    Times per evaluation (seconds, the best of ``rounds`` interleaved rounds) of: the numpy reference
    :func:`objective_reference` (over ``reference_n`` maps), the :class:`Objective` call as the searches made it
    before (``float(fastview.objective(..., np.atleast_2d(phi), ...)[0])``), :meth:`Objective.one` (the searches
    now), a batch through :meth:`Objective.__call__`, and the per-step terms by :func:`step_errors` and by
    :meth:`Objective.step_errors`; their ratios (old over new); and whether the fast values equal the old ones bit
    for bit (and the reference's largest relative difference).
    """
    from time import perf_counter

    j = Objective(landscape, frames, reward, form)
    steps = np.linspace(-1.0, 1.0, n)[:, None] * np.array([0.05, 0.02, 3.0, -0.02, 0.05, -3.0])
    phis = np.array([1.0, 0.0, 0.0, 0.0, 1.0, 0.0]) + steps
    positions = frames.observed * 1.02 - 1.0

    def before():
        return [float(_objective_before(j, phi)) for phi in phis]

    def one():
        return [j.one(phi) for phi in phis]

    def batch():
        return j(phis)

    def reference():
        return [objective_reference(landscape, frames, phi, reward, form) for phi in phis[:reference_n]]

    def terms_reference():
        return step_errors(landscape, frames, positions, reward)

    def terms_fast():
        return j.step_errors(frames, positions)

    cases = {"reference": (reference, reference_n), "before": (before, n), "one": (one, n), "batch": (batch, n),
             "terms_reference": (terms_reference, 1), "terms_fast": (terms_fast, 1)}
    for f, _ in cases.values():
        f()  # compile, warm
    best = dict.fromkeys(cases, float("inf"))
    for _ in range(rounds):
        for name, (f, count) in cases.items():
            start = perf_counter()
            f()
            best[name] = min(best[name], (perf_counter() - start) / count)
    old, new, ref = np.array(before()), np.array(one()), np.array(reference())
    slow, fast = terms_reference(), terms_fast()
    same_terms = all(np.array_equal(getattr(slow, f), getattr(fast, f), equal_nan=True)
                     for f in ("error", "value", "next_value", "touch"))
    return {**{f"{name}_s": t for name, t in best.items()},
            "reference_over_one": best["reference"] / best["one"], "before_over_one": best["before"] / best["one"],
            "before_over_batch": best["before"] / best["batch"],
            "terms_reference_over_fast": best["terms_reference"] / best["terms_fast"],
            "bitwise_one": bool(np.array_equal(old, new, equal_nan=True)),
            "bitwise_batch": bool(np.array_equal(old, j(phis), equal_nan=True)), "bitwise_terms": same_terms,
            "reference_max_rel": float(np.max(np.abs(ref - old[:reference_n]) / np.abs(ref)))}


def _objective_before(j: Objective, phi_px: np.ndarray) -> float:
    """J at one map as the searches computed it before :meth:`Objective.one` (for :func:`j_ratio`)."""
    return fastview.objective(*j._args, np.atleast_2d(np.asarray(phi_px, float)), *j._rest)[0]
