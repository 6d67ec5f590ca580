"""Why view estimation falls short, or works: the landscape of J around the best affine map (beyond the paper).

For one demonstration set seen from one placement this measures, with the
objective J of :mod:`replication.model.objective`:

- J along one-dimensional slices through T*, the oracle affine (the least-
  squares affine of the triangle's true correspondences), and over two
  two-dimensional maps.  Each slice composes T* with one change P of the
  estimated view, made in the self view about the triangle's centre c:
  a shift (tx, ty, in grid cells), a scale along u or v or both, a rotation;
- J's minimiser, by Nelder-Mead (derivative-free: J is piecewise linear in T)
  from several starts: the identity, T*, the region affine (the best affine
  over every demonstrated frame) and T* perturbed at random;
- J at the truth (the exact self-view positions) split into the touch term
  |1 - V(touch)| and the interior terms, the values at the observed touch, and
  the per-frame rise of V along the true path against 1/gamma, which is what
  a consistent trajectory needs (eq. 2).

Every map is placed on the slices by its *shape* relative to T*: the shift of
c, the diagonal of its linear part, the square root of its determinant, and
the angle of its nearest rotation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np
from scipy.optimize import minimize

from replication.config import Config
from replication.experiments import fastsearch
from replication.experiments.baselines import fit_affine
from replication.experiments.metrics import goal_regions, score_triangle
from replication.experiments.results import TriangleScore
from replication.model.demonstrations import DemonstrationSet, triangle
from replication.model.objective import Objective
from replication.model.perception import perceive_frames
from replication.model.value import Values
from replication.model.view import IDENTITY, ValueLandscape, affine_matrix, apply_affine
from replication.seeding import stage_rng
from replication.sim.geometry import Placement

#: The one-dimensional slices through T*, in the order of the figure.
SLICES = ("tx", "ty", "sx", "sy", "scale", "rotation")
#: The two-dimensional maps: (first axis, second axis).
MAPS = (("tx", "ty"), ("sx", "sy"))
#: The shape of a map relative to T*, in the order of :attr:`Marker.shape`.
SHAPE = ("tx", "ty", "sx", "sy", "scale", "rotation")


@dataclass(frozen=True)
class ObjectiveSpec:
    """Which demonstration set (seed), seen from where, under which label (control, fig5, fig6), which form of J,
    and whether to map the landscape (slices, maps, every start) or only search from the three named starts."""

    label: str
    placement: Placement
    seed: int
    form: str = "abs"
    landscape: bool = True


@dataclass(frozen=True)
class MapsSpec:
    """J at given maps of pixels, named (e.g. each learner's final T), for one set seen from one placement."""

    label: str
    placement: Placement
    seed: int
    maps: tuple[tuple[str, tuple[float, ...]], ...]


@dataclass(frozen=True)
class Marker:
    """One map on J's landscape: itself (an affine of pixels), J there, its triangle error, its shape."""

    phi_px: Annotated[np.ndarray, "f", (6,)]
    j: float
    rms_cells: float
    shape: Annotated[np.ndarray, "f", (6,)]  # SHAPE: tx, ty [cells], sx, sy, scale [-], rotation [deg], relative to T*


@dataclass(frozen=True)
class Minimum:
    """Where one start of the search for J's minimiser ended."""

    start: str
    j_start: float
    evaluations: int
    end: Marker


@dataclass(frozen=True)
class Terms:
    """J at given positions split into its parts, and what the values do along the demonstrations."""

    j: float
    j_touch: float  # mean |1 - V| over the touch steps
    j_interior: float  # mean |gamma V_{t+1} - V_t| over the other steps
    touch_share: float  # the touch steps' share of the sum of |TD error|
    steps: int
    touches: int
    v_touch_mean: float
    v_touch_quantiles: Annotated[np.ndarray, "f", (3,)]  # 10%, 50%, 90%
    v_touch_at_one: float  # share of touches where V >= 0.999
    rise_median: float  # median V_{t+1} / V_t over interior valid steps with V_t > 0
    rise_mean: float


@dataclass(frozen=True)
class ObjectiveResult:
    spec: ObjectiveSpec
    centre_px: Annotated[np.ndarray, "f", (2,)]  # c, the triangle's centre in the self view
    slice_values: Annotated[np.ndarray, "f", ("slices", "slice_points")]  # (len(SLICES), points); empty without the landscape
    slice_j: Annotated[np.ndarray, "f", ("slices", "slice_points")]  # (len(SLICES), points)
    map_values: Annotated[np.ndarray, "f", ("maps", 2, "map_points")]  # (len(MAPS), 2, points)
    map_j: Annotated[np.ndarray, "f", ("maps", "map_points", "map_points")]  # (len(MAPS), points, points): J[i, j] at (first[i], second[j])
    markers: dict[str, Marker]  # identity, oracle (T*), region, minimiser
    minima: list[Minimum]
    terms: dict[str, Terms]  # at the truth, and at T*


class Shapes:
    """Maps of pixels T = P o T*, with P a change about c described by the six numbers of :data:`SHAPE`."""

    def __init__(self, oracle_px: np.ndarray, points: np.ndarray, cell: np.ndarray):
        self.oracle = affine_matrix(oracle_px)
        self.centre, self.cell = np.asarray(points, float).mean(axis=0), np.asarray(cell, float)
        self.radius = float(np.max(np.linalg.norm(points - self.centre, axis=-1)))  # the points' extent, pixels

    def change(self, tx=0.0, ty=0.0, sx=1.0, sy=1.0, rotation=0.0, linear: np.ndarray | None = None) -> np.ndarray:
        """T = P o T* (phi of pixels) for P: scale by (sx, sy), rotate, about c, then shift by (tx, ty) cells."""
        if linear is None:
            angle = np.deg2rad(rotation)
            rotate = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
            linear = rotate @ np.diag([sx, sy])
        p = np.eye(3)
        p[:2, :2] = linear
        p[:2, 2] = self.centre - linear @ self.centre + np.array([tx, ty]) * self.cell
        return (p @ self.oracle)[:2].reshape(6)

    def shape(self, phi_px: np.ndarray) -> np.ndarray:
        """The six numbers of :data:`SHAPE` for a map of pixels (relative to T*)."""
        p = affine_matrix(phi_px) @ np.linalg.inv(self.oracle)
        linear = p[:2, :2]
        shift = (linear @ self.centre + p[:2, 2] - self.centre) / self.cell
        angle = np.rad2deg(np.arctan2(linear[1, 0] - linear[0, 1], linear[0, 0] + linear[1, 1]))
        return np.array([*shift, linear[0, 0], linear[1, 1], np.sqrt(abs(np.linalg.det(linear))), angle])

    def slice(self, name: str, values: np.ndarray) -> np.ndarray:
        keyword = {"scale": None}.get(name, name)
        if keyword is None:
            return np.array([self.change(sx=v, sy=v) for v in values])
        return np.array([self.change(**{keyword: v}) for v in values])


def _terms(steps, gamma: float) -> Terms:
    valid = np.isfinite(steps.error)
    touch, interior = valid & steps.touch, valid & ~steps.touch
    magnitude = np.abs(steps.error)
    v_touch = steps.value[touch]
    rising = interior & (steps.value > 0)
    rise = steps.next_value[rising] / steps.value[rising]
    return Terms(
        j=float(magnitude[valid].mean()), j_touch=float(magnitude[touch].mean()),
        j_interior=float(magnitude[interior].mean()),
        touch_share=float(magnitude[touch].sum() / magnitude[valid].sum()), steps=int(valid.sum()),
        touches=int(touch.sum()), v_touch_mean=float(v_touch.mean()),
        v_touch_quantiles=np.percentile(v_touch, [10, 50, 90]), v_touch_at_one=float(np.mean(v_touch >= 0.999)),
        rise_median=float(np.median(rise)), rise_mean=float(np.mean(rise)))


def landscape_of(config: Config, values: Values) -> ValueLandscape:
    mdp, learned = values.observer.mdp, values.observer.learned
    return ValueLandscape(mdp.grid, learned.values, mdp.goals, config.value.gamma)


class _Setting:
    """What every measurement of J at one placement needs: the frames, T*, the region affine, J itself."""

    def __init__(self, config: Config, values: Values, demos: DemonstrationSet, placement: Placement, form: str):
        self.config = config
        self.frames = perceive_frames(config, placement, demos.head(config.mechanism.demos))
        self.tri = perceive_frames(config, placement, DemonstrationSet.from_paths([triangle(config)], [-1]))
        self.landscape = landscape_of(config, values)
        self.mdp = values.observer.mdp
        self.regions = goal_regions(self.mdp, config.evaluation.goal_dilation)
        seen = self.tri.visible & self.tri.truth_visible
        self.oracle = fit_affine(self.tri.observed[seen], self.tri.truth[seen])
        both = self.frames.visible & self.frames.truth_visible
        self.region = fit_affine(self.frames.observed[both], self.frames.truth[both])
        self.shapes = Shapes(self.oracle, self.tri.truth[seen], self.mdp.grid.cell_px)
        self.j = Objective(self.landscape, self.frames, config.view.reward, form)

    def marker(self, phi_px: np.ndarray) -> Marker:
        estimate = apply_affine(phi_px, self.tri.observed)
        score = score_triangle(self.config, self.mdp, estimate, self.tri.truth, self.tri.visible, self.regions)
        return Marker(np.asarray(phi_px, float), float(self.j(phi_px)[0]), score.rms_cells, self.shapes.shape(phi_px))


def objective_landscape(config: Config, values: Values, demos: DemonstrationSet,
                        spec: ObjectiveSpec) -> ObjectiveResult:
    """J around T* for the first ``mechanism.demos`` demonstrations of a set seen from ``spec.placement``."""
    mech = config.mechanism
    at = _Setting(config, values, demos, spec.placement, spec.form)
    shapes, j_of = at.shapes, at.j
    t, (s_lo, s_hi), r = mech.translation_cells, mech.scale_range, mech.rotation_deg
    ranges = {"tx": (-t, t), "ty": (-t, t), "sx": (s_lo, s_hi), "sy": (s_lo, s_hi), "scale": (s_lo, s_hi),
              "rotation": (-r, r)}
    if spec.landscape:
        slice_values = np.array([np.linspace(*ranges[name], mech.slice_points) for name in SLICES])
        slice_j = np.array([j_of(shapes.slice(name, v)) for name, v in zip(SLICES, slice_values, strict=True)])
        map_values = np.array([[np.linspace(*ranges[a], mech.map_points), np.linspace(*ranges[b], mech.map_points)]
                               for a, b in MAPS])
        map_j = np.array([j_of(np.array([shapes.change(**{a: x, b: y}) for x in first for y in second]))
                          .reshape(len(first), len(second))
                          for (a, b), (first, second) in zip(MAPS, map_values, strict=True)])
    else:
        slice_values, slice_j = np.zeros((0, 0)), np.zeros((0, 0))
        map_values, map_j = np.zeros((0, 2, 0)), np.zeros((0, 0, 0))
    named = {"identity": IDENTITY, "oracle": at.oracle, "region": at.region}
    minima = _minima(config, spec, at, named, mech.starts if spec.landscape else len(named))
    best = min(minima, key=lambda m: m.end.j)
    markers = {"identity": at.marker(IDENTITY), "oracle": at.marker(at.oracle), "region": at.marker(at.region),
               "minimiser": best.end}
    gamma = config.value.gamma
    # eq. (6) at every step, compiled (Objective.step_errors: objective.step_errors' operations, bit for bit)
    terms = {"truth": _terms(at.j.step_errors(at.frames, at.frames.truth), gamma),
             "oracle": _terms(at.j.step_errors(at.frames, apply_affine(at.oracle, at.frames.observed)), gamma)}
    return ObjectiveResult(spec, shapes.centre, slice_values, slice_j, map_values, map_j, markers, minima, terms)


def objective_at(config: Config, values: Values, demos: DemonstrationSet, spec: MapsSpec) -> dict[str, Marker]:
    """J, the triangle error and the shape of each named map (e.g. a learner's final T) at one placement."""
    at = _Setting(config, values, demos, spec.placement, "abs")
    return {name: at.marker(np.array(phi)) for name, phi in spec.maps}


def _scaled(shapes: Shapes):
    """The searches' coordinates theta -> T: ``unit`` and the map of pixels P o T* for theta, P a shift of c by
    (theta_0, theta_1) cells and the linear part I + unit * theta_2:6 about c.

    ``to_phi`` is :meth:`Shapes.change` with ``linear`` given, its operations one for one (the same identity
    matrices, the same products in the same order), with the constants made once instead of at every evaluation:
    Nelder-Mead follows the last bit of each J, so any other arithmetic would move the searches' end points.
    """
    unit = float(np.mean(shapes.cell)) / shapes.radius
    eye2, frame, centre, cell, oracle = np.eye(2), np.eye(3), shapes.centre, shapes.cell, shapes.oracle

    def to_phi(theta: np.ndarray) -> np.ndarray:
        linear = eye2 + unit * theta[2:].reshape(2, 2)
        p = frame.copy()
        p[:2, :2] = linear
        p[:2, 2] = centre - linear @ centre + theta[:2] * cell
        return (p @ oracle)[:2].reshape(6)

    return unit, to_phi


def _minima(config: Config, spec: ObjectiveSpec, at: _Setting, named: dict, starts: int) -> list[Minimum]:
    """Nelder-Mead from the named starts and from T* perturbed (seeded), in well-scaled coordinates.

    A start's coordinates are the shift of c in cells and the linear part's change, scaled so that one unit
    moves a point at the triangle's edge by about one cell.
    """
    mech, shapes, j_of = config.mechanism, at.shapes, at.j
    unit, to_phi = _scaled(shapes)

    def to_theta(phi_px: np.ndarray) -> np.ndarray:
        p = affine_matrix(phi_px) @ np.linalg.inv(shapes.oracle)
        linear = p[:2, :2]
        shift = (linear @ shapes.centre + p[:2, 2] - shapes.centre) / shapes.cell
        return np.r_[shift, ((linear - np.eye(2)) / unit).ravel()]

    rng = stage_rng(config, "objective-starts", spec.label, spec.seed)
    thetas = [(name, to_theta(phi)) for name, phi in named.items()]
    theta_oracle = to_theta(named["oracle"])
    thetas += [(f"perturbed {i + 1}", theta_oracle + rng.normal(0.0, mech.start_spread_cells, 6))
               for i in range(starts - len(named))]
    out = []
    for name, theta0 in thetas:
        x, evaluations = nelder_mead(j_of, shapes, theta0, 0.5, mech.max_evaluations)
        out.append(Minimum(name, float(j_of(to_phi(theta0))[0]), evaluations, at.marker(to_phi(x))))
    return out


#: The engines of the minimiser searches (:func:`nelder_mead`): the compiled loop
#: (:func:`replication.experiments.fastsearch.nelder_mead`, the default) and scipy's, its reference.
SEARCH_ENGINES = ("fast", "scipy")
#: The searches' stopping rule (scipy's ``xatol`` and ``fatol``): every vertex within 0.01 units of the best (a
#: hundredth of a cell at the triangle's edge) and every J within 1e-7 of the best's.
XATOL, FATOL = 1e-2, 1e-7


def nelder_mead(j_of: Objective, shapes: Shapes, theta0: np.ndarray, step: float, evaluations: int,
                engine: str = "fast") -> tuple[np.ndarray, int]:
    """Nelder-Mead on J in the searches' scaled coordinates (:func:`_scaled`) from ``theta0``, with an initial simplex
    of ``step`` units along each axis, at most ``evaluations`` evaluations of J and the stopping rule
    :data:`XATOL`, :data:`FATOL`: scipy's ``minimize(method="Nelder-Mead")`` (``engine="scipy"``) or its compiled
    twin, bit for bit the same (``"fast"``, ``tests/test_fastsearch.py``).  Returns the end point (theta) and the
    number of evaluations of J it made, which ``j_of.evaluations`` counts either way."""
    simplex = theta0 + np.vstack([np.zeros(6), step * np.eye(6)])
    unit, to_phi = _scaled(shapes)
    if engine == "scipy":
        result = minimize(lambda th: j_of.one(to_phi(th)), theta0, method="Nelder-Mead",
                          options={"maxfev": evaluations, "xatol": XATOL, "fatol": FATOL, "initial_simplex": simplex})
        return result.x, int(result.nfev)
    if engine != "fast":
        raise ValueError(f"engine={engine!r} is not allowed: expected one of {', '.join(SEARCH_ENGINES)}")
    before, after = j_of.kernel
    x, made = fastsearch.nelder_mead(*before, *after, unit, shapes.centre, shapes.cell, shapes.oracle, simplex,
                                     evaluations, XATOL, FATOL)
    j_of.evaluations += made
    return x, int(made)


def _search(config: Config, at: _Setting, name: str, phi_px: np.ndarray, evaluations: int, step: float) -> Minimum:
    """Nelder-Mead on J from ``phi_px``, in the scaled coordinates of :func:`_minima` (one unit moves a point at
    the triangle's edge by about one cell), with an initial simplex of ``step`` units.  It returns the best map it
    evaluated, the start among them, so J never ends above where it started."""
    shapes, j_of = at.shapes, at.j
    unit, to_phi = _scaled(shapes)
    p = affine_matrix(phi_px) @ np.linalg.inv(shapes.oracle)
    linear = p[:2, :2]
    theta0 = np.r_[(linear @ shapes.centre + p[:2, 2] - shapes.centre) / shapes.cell, ((linear - np.eye(2)) / unit).ravel()]
    x, made = nelder_mead(j_of, shapes, theta0, step, evaluations)
    return Minimum(name, float(j_of(phi_px)[0]), made, at.marker(to_phi(x)))


#: The straight segments of the error budget, from the learned T towards each of these maps.
SEGMENT_ENDS = ("region", "oracle")


@dataclass(frozen=True)
class BudgetSpec:
    """The error budget of one sweep run (decision 20): where the observer stands and which set (seed)."""

    placement: Placement
    seed: int


@dataclass(frozen=True)
class Budget:
    """Decision 20 for one run: J's minimiser searched from the learned T and from the region affine, J along the
    straight segments from the learned T to the region affine and to the oracle, and the learned T's shape
    relative to the oracle (with its shear).  ``seen`` is False where too little of the triangle is watched to
    judge it (decision 19); then nothing else is measured."""

    seen: bool
    j_learned: float
    from_learned: Minimum | None
    from_region: Minimum | None
    segment_t: Annotated[np.ndarray, "f", ("points",)]  # (points,) from 0 (the learned T) to 1 (the end)
    segment_j: Annotated[np.ndarray, "f", (2, "points")]  # (len(SEGMENT_ENDS), points)
    learned_shape: Annotated[np.ndarray, "f", (6,)]  # SHAPE of the learned T relative to the oracle
    learned_stretch: Annotated[np.ndarray, "f", (2,)]  # (2,) the singular values of its linear part relative to the oracle's
    learned_shear: float  # the symmetric stretch's off-diagonal over its determinant's square root
    scores: dict[str, TriangleScore]  # the triangle scores of the two minimisers ("from_learned", "from_region")


def shear(phi_px: np.ndarray, oracle_px: np.ndarray) -> float:
    """The shear of a map relative to another: in the polar decomposition L = R U of the linear part of
    T o T*^-1, U's off-diagonal over the square root of its determinant (0 for a similarity)."""
    linear = (affine_matrix(phi_px) @ np.linalg.inv(affine_matrix(oracle_px)))[:2, :2]
    u, s, vt = np.linalg.svd(linear)
    stretch = vt.T @ np.diag(s) @ vt
    return float(stretch[0, 1] / np.sqrt(abs(np.linalg.det(stretch))))


def error_budget(config: Config, values: Values, demos: DemonstrationSet, run, spec: BudgetSpec) -> Budget:
    """Decision 20 for one sweep run: from the learned T (``run``), J's nearest minimiser and the one reached
    from the region affine, and J along the segments to the region affine and the oracle, on the first
    ``mechanism.demos`` demonstrations of the run's own set."""
    mech = config.mechanism
    points = np.linspace(0.0, 1.0, mech.segment_points)
    tri = run.triangle
    if np.mean(tri.visible) < 0.5:
        return Budget(False, float("nan"), None, None, points, np.full((len(SEGMENT_ENDS), len(points)), np.nan),
                      np.full(len(SHAPE), np.nan), np.full(2, np.nan), float("nan"), {})
    at = _Setting(config, values, demos, spec.placement, "abs")
    learned = np.asarray(run.phi_px, float)
    ends = {"region": at.region, "oracle": at.oracle}
    segment_j = np.array([at.j(learned[None] + points[:, None] * (ends[name] - learned)[None])
                          for name in SEGMENT_ENDS])
    searches = {name: _search(config, at, name, phi, mech.budget_evaluations, mech.budget_simplex)
                for name, phi in (("learned", learned), ("region", at.region))}
    scores = {f"from_{name}": score_triangle(config, at.mdp, apply_affine(m.end.phi_px, at.tri.observed), at.tri.truth,
                                             at.tri.visible, at.regions) for name, m in searches.items()}
    relative = (affine_matrix(learned) @ np.linalg.inv(affine_matrix(at.oracle)))[:2, :2]
    return Budget(True, float(at.j(learned)[0]), searches["learned"], searches["region"], points, segment_j,
                  at.shapes.shape(learned), np.linalg.svd(relative, compute_uv=False), shear(learned, at.oracle),
                  scores)
