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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from replication.model.fastview import FORM_CODES
from replication.model.fastview import objective as _objective
from replication.model.perception import Frames
from replication.model.view import Coordinates, ValueLandscape, step_validity, td_errors

FORMS = tuple(FORM_CODES)


def pixel_landscape(landscape: ValueLandscape) -> ValueLandscape:
    """The same values with T acting on pixels."""
    return ValueLandscape(landscape.grid, landscape.values, landscape.goals, landscape.gamma, Coordinates.pixels())


class Objective:
    """J over every demonstration of ``frames``, for affines of pixels (compiled; the values padded once)."""

    def __init__(self, landscape: ValueLandscape, frames: Frames, reward: str = "observed", form: str = "abs"):
        if form not in FORM_CODES:
            raise ValueError(f"form={form!r} is not allowed: expected one of {FORMS}")
        if form == "monte_carlo" and reward != "observed":
            raise ValueError("form='monte_carlo' needs reward='observed': its target is the observed touch")
        grid = landscape.grid
        self._args = (grid.pad(landscape.values), landscape.goals, np.asarray(frames.observed, float),
                      np.asarray(frames.visible, bool), np.asarray(frames.starts, np.int64),
                      np.asarray(frames.objects, np.int64))
        self._rest = (landscape.gamma, *grid.cell_px, grid.grid, reward == "literal", FORM_CODES[form])
        self.evaluations = 0

    def __call__(self, phis_px: np.ndarray) -> np.ndarray:
        """J for each affine of pixels in ``phis_px`` (k, 6), or one (6,)."""
        phis = np.atleast_2d(np.asarray(phis_px, float))
        self.evaluations += len(phis)
        return _objective(*self._args, phis, *self._rest)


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
