"""View estimation by the TD error: Sec. II-C to II-E of the paper, eqs. (5)-(9).

The observer watches a demonstration and maps each observed palm position
o_x to an estimate of the view of self d_x = T o_x (eq. 5), with T the affine
matrix of Sec. II-E whose six parameters phi_ij start at the identity.  It
looks up its own (fixed) value function of the behaviour shown, interpolated
linearly (eq. 8), forms the estimated TD error (eq. 6) and moves each phi_ij
down the central-difference gradient of |TD error| (eqs. 7, 9).

Which value function: the one of the object whose touch the observer sees
(footnote 2, decision 9).  Reward at the final step: the observed touch
(``reward="observed"``, decision 8) or the literal r(F_hash(d_x))
(``reward="literal"``).  Updates per observed step (the literal eq. 7) or
once per demonstration with the mean gradient (decision 11).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated

import numpy as np

from replication.config import ViewConfig
from replication.model.value import StateGrid

#: The six free parameters (i, j) of T, in the order of phi's flat vector.
PARAMETERS = ((0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2))
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0, 1.0, 0.0])


def affine_matrix(phi: np.ndarray) -> np.ndarray:
    """Sec. II-E: the 3 x 3 view estimation matrix with last row (0, 0, 1)."""
    phi = np.asarray(phi, float)
    return np.concatenate([phi.reshape(phi.shape[:-1] + (2, 3)),
                           np.broadcast_to([0.0, 0.0, 1.0], phi.shape[:-1] + (1, 3))], axis=-2)


def apply_affine(phi: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Eq. (5): d_x = T o_x, for parameters (..., 6) and points (n, 2); broadcasts over leading axes of phi."""
    phi = np.asarray(phi, float)
    a = phi[..., None, [0, 1]]
    b = phi[..., None, [3, 4]]
    x = np.asarray(x, float)
    return np.stack([np.sum(a * x, -1) + phi[..., None, 2], np.sum(b * x, -1) + phi[..., None, 5]], axis=-1)


def invert_affine(phi: np.ndarray) -> np.ndarray:
    inverse = np.linalg.inv(affine_matrix(phi))
    return inverse[:2].reshape(6)


def perturbations(phi: np.ndarray, delta: float) -> np.ndarray:
    """The 12 parameter vectors of eq. (9): each phi_ij plus and minus delta (shape (2, 6, 6))."""
    steps = delta * np.eye(6)
    return np.stack([phi + steps, phi - steps])


_ROWS = np.array([i for i, _ in PARAMETERS])
_COLS = np.array([j for _, j in PARAMETERS])


def perturbed_points(phi: np.ndarray, obs: np.ndarray, delta: float) -> np.ndarray:
    """T o for phi and its 12 perturbations of eq. (9) at once: (13, n, 2), centre first, then +delta, -delta.

    Equal to ``apply_affine(perturbations(phi, delta), obs)`` (a test checks it): perturbing phi_ij moves
    output i by delta * o_j (o_3 = 1), so the twelve trajectories are the centre plus fixed offsets.
    The centre is written out as multiply-adds rather than a matrix product: a BLAS product may fuse
    them (FMA) differently on different CPUs, and the per-step descent of eq. (7) amplifies such
    last-bit differences into different trajectories.  Elementwise arithmetic is the same everywhere,
    and :mod:`replication.model.fastview` repeats it operation for operation.
    """
    n = len(obs)
    x, y = obs[:, 0], obs[:, 1]
    centre = np.stack([x * phi[0] + y * phi[1] + phi[2], x * phi[3] + y * phi[4] + phi[5]], axis=-1)
    homogeneous = np.ones((n, 3))
    homogeneous[:, :2] = obs
    offsets = np.zeros((6, n, 2))
    offsets[np.arange(6), :, _ROWS] = delta * homogeneous[:, _COLS].T
    points = np.empty((13, n, 2))
    points[0] = centre
    points[1:7] = centre + offsets
    points[7:] = centre - offsets
    return points


@dataclass(frozen=True)
class Coordinates:
    """The coordinates T acts in: pixels u = M x + b for T's coordinates x (decisions 3 and 18).

    ``normalised``: centred image coordinates in [-1, 1]; ``pixels``; ``standardised``: x = L^-1 (u - m) with m
    and L L^T the mean and covariance of observed palm positions, so the demonstrated region is a unit disc
    whatever its size and tilt, and the six phi_ij are equally scaled for one beta.  The identity in any of them
    is the identity in pixels, so T starts at the same map (Sec. III-B).
    """

    kind: str
    matrix: Annotated[np.ndarray, "f", (2, 2)]  # (2, 2) M
    offset: Annotated[np.ndarray, "f", (2,)]  # (2,) b

    @classmethod
    def normalised(cls, width: int, height: int) -> Coordinates:
        half = np.array([width, height]) / 2
        return cls("normalised", np.diag(half), half)

    @classmethod
    def pixels(cls) -> Coordinates:
        return cls("pixels", np.eye(2), np.zeros(2))

    @classmethod
    def standardised(cls, observed_px: np.ndarray) -> Coordinates:
        """From observed positions (n, 2): their mean, and the Cholesky factor of their covariance."""
        observed_px = np.asarray(observed_px, float)
        if len(observed_px) < 3:
            raise ValueError(f"standardised coordinates need at least 3 observed frames, got {len(observed_px)}")
        return cls("standardised", np.linalg.cholesky(np.cov(observed_px.T)), observed_px.mean(axis=0))

    def to_pixels(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, float)
        if self.kind == "pixels":
            return x
        if self.kind == "normalised":
            return x * self.offset + self.offset
        m, b = self.matrix, self.offset
        u = x[..., 0] * m[0, 0] + x[..., 1] * m[0, 1] + b[0]
        v = x[..., 0] * m[1, 0] + x[..., 1] * m[1, 1] + b[1]
        return np.stack([u, v], axis=-1)

    def from_pixels(self, uv: np.ndarray) -> np.ndarray:
        uv = np.asarray(uv, float)
        if self.kind == "pixels":
            return uv
        if self.kind == "normalised":
            return (uv - self.offset) / self.offset
        m, b = self.matrix, self.offset
        z0 = (uv[..., 0] - b[0]) / m[0, 0]
        z1 = ((uv[..., 1] - b[1]) - m[1, 0] * z0) / m[1, 1]
        return np.stack([z0, z1], axis=-1)

    def phi_in_pixels(self, phi: np.ndarray) -> np.ndarray:
        """The same map as ``phi`` (in these coordinates), as an affine of pixels."""
        h = np.eye(3)
        h[:2, :2], h[:2, 2] = self.matrix, self.offset
        return (h @ affine_matrix(phi) @ np.linalg.inv(h))[:2].reshape(6)

    def phi_from_pixels(self, phi_px: np.ndarray) -> np.ndarray:
        h = np.eye(3)
        h[:2, :2], h[:2, 2] = self.matrix, self.offset
        return (np.linalg.inv(h) @ affine_matrix(phi_px) @ h)[:2].reshape(6)


@dataclass
class ValueLandscape:
    """The observer's fixed value functions (one per object), its state grid, and T's coordinates."""

    grid: StateGrid
    values: np.ndarray  # (n_objects, n_states)
    goals: np.ndarray  # (n_objects, n_states) bool
    gamma: float
    coords: Coordinates | None = None  # default: normalised image coordinates

    def __post_init__(self) -> None:
        if self.coords is None:
            self.coords = Coordinates.normalised(self.grid.width, self.grid.height)
        self._padded = [self.grid.pad(v) for v in self.values]

    def to_pixels(self, x: np.ndarray) -> np.ndarray:
        return self.coords.to_pixels(x)

    def value(self, k: int, x: np.ndarray) -> np.ndarray:
        """Eq. (8): V_k at estimated positions x (in T's coordinates), linearly interpolated."""
        return self.grid.interpolate(self.values[k], self.to_pixels(x), self._padded[k])

    def reward(self, k: int, x: np.ndarray) -> np.ndarray:
        """r(F_hash(d_x)) of eq. (6): 1 where the estimated state is a goal state of object k."""
        s = self.grid.hash(self.to_pixels(x))
        return np.where(s >= 0, self.goals[k][np.maximum(s, 0)], False).astype(float)


def td_errors(landscape: ValueLandscape, k: int, x: np.ndarray, reward: str) -> np.ndarray:
    """Eq. (6) along one estimated trajectory x = (..., n, 2) whose last frame is the observed touch.

    Delta V_t = r_t + gamma V_{t+1} - V_t for t < n - 1, and r_n - V_n at the touch (the episode ends).
    ``reward="observed"``: r = 1 at the touch and 0 before (footnote 2).  ``"literal"``: r_t = r(F_hash(d_x_t)),
    and an estimated goal state ends the episode as it does in value learning.
    """
    v = landscape.value(k, x)
    if reward == "observed":
        r = np.zeros(v.shape)
        r[..., -1] = 1.0
        terminal = np.zeros(v.shape, bool)
    else:
        r = landscape.reward(k, x)
        terminal = r > 0
    terminal[..., -1] = True
    v_next = np.concatenate([v[..., 1:], np.zeros(v.shape[:-1] + (1,))], axis=-1)
    return r + landscape.gamma * np.where(terminal, 0.0, v_next) - v


def step_gradients(landscape: ValueLandscape, k: int, phi: np.ndarray, obs: np.ndarray, valid: np.ndarray,
                   config: ViewConfig) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (9) for every step of one demonstration at once: d|Delta V_t| / d phi_ij by central differences.

    ``obs`` (n, 2) are the observed frames in T's coordinates, the last one the
    touch; ``valid`` (n,) marks the steps whose TD error is defined.  The
    trajectory under phi and its twelve perturbations is evaluated in one
    vectorised call.  Returns the gradients (n, 6) and the TD errors (n,) at phi.
    """
    errors = td_errors(landscape, k, perturbed_points(phi, obs, config.delta_phi), config.reward)  # (13, n)
    magnitude = np.abs(errors[1:])
    grads = ((magnitude[:6] - magnitude[6:]) / (2 * config.delta_phi)).T  # (n, 6)
    grads[~valid] = 0.0
    return grads, errors[0]


def update(phi: np.ndarray, gradient: np.ndarray, beta: float) -> np.ndarray:
    """Eq. (7): phi_ij <- phi_ij - beta d|Delta V_t| / d phi_ij."""
    return phi - beta * gradient


def step_validity(visible: np.ndarray) -> np.ndarray:
    """A step's TD error needs its frame and the next one seen; the touch frame needs only itself (decision 13)."""
    valid = visible.copy()
    valid[:-1] &= visible[1:]
    return valid


@dataclass
class ViewEstimator:
    """Learns T from demonstrations by descending |TD error| (eqs. 5-9); phi starts at the identity."""

    landscape: ValueLandscape
    config: ViewConfig
    phi: np.ndarray = field(default_factory=lambda: IDENTITY.copy())
    td_steps: int = 0
    demos_seen: int = 0

    def observe(self, k: int, obs: np.ndarray, visible: np.ndarray) -> float:
        """Learn from one demonstration of object k: frames ``obs`` (n, 2) in T's coordinates, last = touch.

        Returns the mean |TD error| of the demonstration before its update.
        """
        if len(obs) == 0:
            raise ValueError("demonstration is empty: expected at least one observed frame (the touch)")
        visible = np.asarray(visible, bool)
        if not np.isfinite(obs[visible]).all():
            raise ValueError("observations contain non-finite values in frames marked visible")
        valid = step_validity(visible)
        if not valid.any():
            return float("nan")
        if self.config.granularity == "demo":
            grads, errors = step_gradients(self.landscape, k, self.phi, obs, valid, self.config)
            self.phi = update(self.phi, grads[valid].mean(axis=0), self.config.beta)
            mean_error = float(np.abs(errors[valid]).mean())
        else:
            total = 0.0
            for t in np.flatnonzero(valid):
                # the steps t and t + 1 (or the touch alone) are all eq. (6) needs
                window = slice(t, min(t + 2, len(obs)))
                grads, errors = step_gradients(self.landscape, k, self.phi, obs[window], valid[window], self.config)
                total += abs(errors[0])
                self.phi = update(self.phi, grads[0], self.config.beta)
            mean_error = total / valid.sum()
        self.td_steps += int(valid.sum())
        self.demos_seen += 1
        if not np.all(np.isfinite(self.phi)):
            raise FloatingPointError(f"view estimation diverged: phi={self.phi.tolist()} is not finite")
        return mean_error


#: How :func:`learn` runs eq. (7): ``reference`` calls :meth:`ViewEstimator.observe` per demonstration;
#: ``fast`` runs the same operations compiled (:mod:`replication.model.fastview`), with the same phi after every one.
ENGINES = ("fast", "reference")


@dataclass(frozen=True)
class LearningTrace:
    """What eq. (7) did over a set of demonstrations, one row per demonstration."""

    phis: np.ndarray  # (n_demos, 6) phi after the demonstration
    steps: np.ndarray  # (n_demos,) its valid steps; 0: it did not update T
    mean_abs_td: np.ndarray  # (n_demos,) its mean |TD error| before its update (NaN where it did not count)

    @property
    def counted(self) -> np.ndarray:
        """The demonstrations that updated T."""
        return self.steps > 0


def learn(landscape: ValueLandscape, config: ViewConfig, obs: np.ndarray, visible: np.ndarray, starts: np.ndarray,
          objects: np.ndarray, phi0: np.ndarray = IDENTITY, engine: str = "fast") -> LearningTrace:
    """Learn T from a set of demonstrations, in order (eqs. 5-9), starting from ``phi0``.

    ``obs`` (n, 2) and ``visible`` (n,) hold every frame in T's coordinates;
    demonstration d is ``starts[d]:starts[d + 1]`` (its last frame the touch)
    and shows object ``objects[d]``.
    """
    if engine not in ENGINES:
        raise ValueError(f"engine={engine!r} is not allowed: expected one of {ENGINES}")
    obs, visible = np.asarray(obs, float), np.asarray(visible, bool)
    starts, objects = np.asarray(starts, np.int64), np.asarray(objects, np.int64)
    if engine == "reference":
        return _learn_reference(landscape, config, obs, visible, starts, objects, phi0)
    from replication.model import fastview

    if np.any(np.diff(starts) <= 0):
        raise ValueError("demonstration is empty: expected at least one observed frame (the touch)")
    if not np.isfinite(obs[visible]).all():
        raise ValueError("observations contain non-finite values in frames marked visible")
    grid, coords = landscape.grid, landscape.coords
    phis, steps, means, errors, diverged = fastview.learn(
        grid.pad(landscape.values), landscape.goals, obs, visible, starts, objects, np.array(phi0, float),
        landscape.gamma, config.beta, config.delta_phi, coords.matrix, coords.offset, coords.kind == "standardised",
        *grid.cell_px, grid.grid, config.reward == "literal", config.granularity == "step")
    if diverged >= 0:
        raise FloatingPointError(f"view estimation diverged: phi={phis[diverged].tolist()} is not finite")
    if config.granularity == "demo":  # the reference's numpy mean (pairwise summation), compiled, demonstration by demonstration
        fastview.demonstration_means(errors, starts, steps, means)
    return LearningTrace(phis, steps, means)


def _learn_reference(landscape, config, obs, visible, starts, objects, phi0) -> LearningTrace:
    estimator = ViewEstimator(landscape, config, np.array(phi0, float))
    n = len(objects)
    phis, steps, means = np.empty((n, 6)), np.zeros(n, np.int64), np.full(n, np.nan)
    for d in range(n):
        before = estimator.td_steps
        frames = slice(starts[d], starts[d + 1])
        means[d] = estimator.observe(int(objects[d]), obs[frames], visible[frames])
        phis[d], steps[d] = estimator.phi, estimator.td_steps - before
    return LearningTrace(phis, steps, means)
