"""One configuration object for the whole replication.

Every parameter the paper gives and every choice it leaves open lives here,
with its default, its unit, a one-line reason, where it comes from (``paper``
for values the paper states, ``decision N`` for the numbered decisions of
``docs/decisions.md``, ``ours`` for dimensions and counts the paper does not
give) and what it may be: every field's type comes from its annotation and its
range or choices from :func:`param`, and :meth:`Config.validate` checks them
all, and the fields against each other, before anything runs.  A bad value
gives one line naming the field, the value and what is allowed.  Every value
is stored in one canonical form (:func:`canonical`: Python numbers of the
field's type, 0.0 for -0.0, tuples for lists and arrays), so equal values
however written give equal configurations; a value with no canonical form
(NaN, infinity, true for a number, an integer not exact as a float, a string
with a NUL or a line break, nested lists for a flat list) is refused.  The
configuration serialises to JSON and has a stable hash (:func:`config_hash`)
that stamps every output.  ``Config.quick_config()`` is the same code with
smaller counts, never different code.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import numbers
import typing
import unicodedata
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from replication.params import Section, _kind, allowed, between, check, check_fields, param, shown


class Refused(Exception):
    """A value that has no canonical form; its text says why, to follow what the field allows."""


#: The largest integer magnitude any integer field can hold (all their ranges are far smaller): beyond it an integer
#: is refused before it is compared or shown, so a huge one never reaches ``repr`` (which stops at 4300 digits).
MAX_INT = 2**63
#: Unicode categories a string value may not contain: control characters (NUL, newline, tab, ...), line and
#: paragraph separators, and lone surrogates (which UTF-8 cannot write).
BAD_CHARACTERS = ("Cc", "Zl", "Zp", "Cs")


def canonical(value: Any, annotation: Any, nested: bool = False) -> Any:
    """``value`` in the one form the configuration stores, hashes and serialises for its annotation.

    Numbers however written become Python numbers of the annotated type: a numpy scalar its Python number, an
    integer given for a float field its float (only where that float is exactly it), and -0.0 becomes 0.0; numpy
    arrays and lists become tuples, element by element; numpy strings and bools become Python ones.  What cannot be
    canonical raises :class:`Refused` with the reason: NaN, infinities, true/false for a number, an integer too
    large to be exact as a float (or beyond :data:`MAX_INT` for an integer), a string with a NUL, a line break or
    another control character, nested lists where the field is a flat list, a list where it is one value.  Any
    other value of the wrong type is returned as it is, for the field's own check to refuse.
    """
    kind = type(value)  # the common cases first: configurations are made by the thousand in a build
    if kind is float and annotation is float and math.isfinite(value):
        return value + 0.0
    if kind is int and annotation is int and -MAX_INT < value < MAX_INT:
        return value
    if kind is str and annotation is str and value.isprintable():
        return value
    if isinstance(value, np.ndarray):
        value = value.item() if value.ndim == 0 else value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    origin = typing.get_origin(annotation)
    if isinstance(value, int) and not isinstance(value, bool) and annotation is not float and abs(value) >= MAX_INT:
        raise Refused("an integer this large is beyond every field's range")
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            return value
        args = typing.get_args(annotation)
        if len(args) == 2 and args[1] is Ellipsis:
            args = (args[0],) * len(value)
        return tuple(canonical(v, args[min(k, len(args) - 1)], nested=True) for k, v in enumerate(value))
    if isinstance(value, (list, tuple)) and annotation in (float, int, str, bool):
        raise Refused("a flat list, not nested lists" if nested else "one value, not a list")
    if annotation is float or annotation is int:
        if isinstance(value, bool):
            raise Refused("true and false are not numbers")
        if annotation is float and isinstance(value, numbers.Real) and not isinstance(value, (int, float)):
            value = float(value)  # another kind of real number (a long double, a fraction): its nearest float
        elif isinstance(value, numbers.Integral) and not isinstance(value, int):
            value = int(value)
        if annotation is float and isinstance(value, int):
            try:
                exact = float(value)
            except OverflowError:
                exact = math.inf
            if exact != value:
                raise Refused("an integer too large to be exact as a float")
            value = exact
        if isinstance(value, float):
            if math.isnan(value):
                raise Refused("not NaN")
            if math.isinf(value):
                raise Refused("not infinity")
            return value + 0.0  # -0.0 + 0.0 is 0.0: one zero
        return value
    if annotation is str and isinstance(value, str):
        if any(unicodedata.category(c) in BAD_CHARACTERS for c in value):
            raise Refused("a string with no NUL, line break or other control character")
        return str(value)
    return value


def _shown(value: Any) -> str:
    """:func:`~replication.params.shown`, and a word for an integer too long for ``repr``."""
    try:
        return shown(value)
    except ValueError:  # an integer of more than sys.get_int_max_str_digits() digits
        return "<an integer of thousands of digits>"


@functools.cache
def _annotations(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _allowed(owner: type, f: dataclasses.Field) -> str:
    """What a field may be, in the words of the field checks (its type, range, choices, count, repeats)."""
    meta = f.metadata
    within, choices, count, distinct = (meta.get(k) for k in ("within", "choices", "count", "distinct"))
    text = _kind(_annotations(owner)[f.name]) + (f" in {within}" if within else "") + (
        f" among {', '.join(repr(c) for c in choices)}" if choices else "") + (
        f", exactly {count} of them" if count else "")
    if distinct:
        text += ", none repeated" if distinct is True else f", none equal modulo {float(distinct):g}"
    return text


class CanonicalSection(Section):
    """A :class:`~replication.params.Section` whose fields are first put in their canonical form
    (:func:`canonical`), so equal values, however written, make equal configurations with equal hashes; a value
    that has none is refused in one line, ``section.field=VALUE is not allowed: expected ... (why)``."""

    def __post_init__(self) -> None:
        hints = _annotations(type(self))
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name not in hints or dataclasses.is_dataclass(value):
                continue
            try:
                fixed = canonical(value, hints[f.name])
            except Refused as why:
                name = f"{self.section}.{f.name}" if self.section else f.name
                raise ValueError(f"{name}={_shown(value)} is not allowed: expected {_allowed(type(self), f)} "
                                 f"({why})") from None
            object.__setattr__(self, f.name, fixed)
        super().__post_init__()


#: The colours objects can have (the palm is yellow); their values are :data:`replication.sim.colours.COLOURS`.
OBJECT_COLOURS = ("red", "green", "blue")
LENGTH = between(0, 5, low_open=True)
OFFSET = between(-2, 2)


@dataclass(frozen=True)
class SceneConfig(CanonicalSection):
    """Geometry of the table scene of Sec. III-A and Fig. 3 (all in one place).

    World frame: z up, table centre at the origin, the demonstrator stands on
    the -y side facing +y, so its right hand is +x.  Robot lengths are given
    for the demonstrator (scale 1) and scale with ``Robot.scale``.
    """

    section = "scene"

    table_radius: float = param(0.55, "m", "round table, so every angle around it is a valid placement (Figs. 6-8)", within=LENGTH)
    table_height: float = param(0.70, "m", "table-top height; a typical table", within=LENGTH)
    table_thickness: float = param(0.04, "m", "visual only", within=between(0, 0.5, low_open=True))
    arm_clearance: float = param(0.03, "m", "arm plane height above the table top; the palm sweeps just above it (Sec. III-A)", within=between(0, 0.5, low_open=True))
    stand_distance: float = param(0.66, "m", "table centre to each robot's base axis; torso clears the table edge", within=LENGTH)
    torso_radius: float = param(0.10, "m", "torso is a capsule; its footprint is used to detect overlapping robots", within=between(0, 1, low_open=True))
    torso_height: float = param(0.40, "m", "torso length below the shoulders", within=LENGTH)
    shoulder_forward: float = param(0.06, "m", "shoulder joint ahead of the torso axis, so the arm reaches over the table", within=between(-0.5, 0.5))
    shoulder_lateral: float = param(0.12, "m", "right shoulder to torso axis", within=between(-0.5, 0.5))
    upper_arm: float = param(0.24, "m", "shoulder-to-elbow length", within=between(0, 2, low_open=True))
    forearm: float = param(0.24, "m", "elbow-to-palm length", within=between(0, 2, low_open=True))
    palm_radius: float = param(0.02, "m", "the demonstrator's palm sphere; 2.5-3 grid cells wide in the images", within=between(0, 0.2, low_open=True))
    palm: str = param("equal", "-", "contact geometry, on which the paper is silent (it scales 'the length of the arm, body and head'): 'equal', both palms have the observer's absolute size, so an observed touch is one the observer's own palm would make; 'scaled', each palm scales with its robot (the paper-literal reading). Chosen by rule (i) of replication.experiments.selection on the selection sets (decision 17)", "decision 17",
                      choices=("equal", "scaled"), evidence="rule (i): selection_palm.csv; objective_minimiser_summary.csv")
    shoulder_range: tuple[float, float] = param((-100.0, 60.0), "deg", "shoulder yaw limits, 0 = straight ahead, + = towards the left", within=between(-180, 180))
    elbow_range: tuple[float, float] = param((5.0, 150.0), "deg", "one elbow branch (bends inwards) so inverse kinematics is unique", within=between(0, 180))
    head_radius: float = param(0.08, "m", "visual only", within=between(0, 0.5, low_open=True))
    camera_height: float = param(0.30, "m", "camera above the arm plane (scales with the robot, so the child's camera is lower)", within=LENGTH)
    camera_forward: float = param(0.06, "m", "camera ahead of the torso axis (the face)", within=between(-0.5, 0.5))
    gaze: str = param("objects", "-", "'objects': the head fixates the objects' centroid (the observer watches the demonstration, Sec. II-A); 'body': the head keeps, relative to the body, the orientation it has in the demonstrator's place", choices=("objects", "body"), evidence="ablation: 'head fixed in the body'")
    head_yaw_deg: float = param(0.0, "deg", "with gaze='body': how far the watching head is turned to the left of the orientation it has in the demonstrator's place (its own view of self keeps that orientation); the footnote-3 reading derives it from footnote 3 and Fig. 5 (decision 19)", "decision 19", within=between(-180, 180), evidence="visibility.csv")
    fovy: float = param(60.0, "deg", "vertical field of view (decision 14)", "decision 14", within=between(1, 179))
    image_width: int = param(320, "px", "camera image width (decision 14); MuJoCo's offscreen framebuffer is 640 x 480", "decision 14", within=between(16, 640))
    image_height: int = param(240, "px", "camera image height (decision 14); MuJoCo's offscreen framebuffer is 640 x 480", "decision 14", within=between(16, 480))
    object_names: tuple[str, ...] = param(("red", "green", "blue"), "-", "three coloured objects (Sec. III-A); the evaluation triangle has a corner on each", "paper", choices=OBJECT_COLOURS, count=3)
    object_xy: tuple[tuple[float, float], ...] = param(
        ((-0.03, -0.46), (0.06, -0.41), (0.16, -0.47)), "m",
        "well inside (3-8 cells from the edge of) the child's reachable area in its own view, and in the demonstrator's reach (decision 1)",
        "decision 1", within=between(-5, 5), count=3)
    object_radius: float = param(0.03, "m", "pucks, about 3 grid cells wide in the self view", within=between(0, 0.2, low_open=True))
    object_height: float = param(0.02, "m", "lower than the arm plane, so pucks do not hide the palm", within=between(0, 0.2, low_open=True))
    observer_scale: float = param(2.0 / 3.0, "-", "the observer is 2/3 the demonstrator's size (Sec. III-A)", "paper", within=between(0, 2, low_open=True))

    def validate(self) -> None:
        super().validate()
        for name in ("shoulder_range", "elbow_range"):
            low, high = getattr(self, name)
            check(low < high, f"scene.{name}", (low, high), "a (low, high) pair of joint limits with low < high")
        check(len(set(self.object_names)) == len(self.object_names), "scene.object_names", self.object_names,
               "distinct colours")
        xy = self.object_xy
        on_table = all(math.hypot(x, y) + self.object_radius <= self.table_radius for x, y in xy)
        check(on_table, "scene.object_xy", xy, "positions on the table: within scene.table_radius - "
               f"scene.object_radius = {self.table_radius - self.object_radius:g} m of its centre")
        apart = all(math.dist(a, b) > 2 * self.object_radius for k, a in enumerate(xy) for b in xy[k + 1:])
        check(apart, "scene.object_xy", xy, "objects that do not overlap: centres more than 2 * scene.object_radius "
               f"= {2 * self.object_radius:g} m apart")
        smallest_palm = self.palm_radius * min(1.0, self.observer_scale)
        check(self.object_height < self.arm_clearance + smallest_palm, "scene.object_height", self.object_height,
               f"pucks that the palm can touch: below scene.arm_clearance + the smaller palm's radius "
               f"(scene.palm_radius x min(1, scene.observer_scale)) = {self.arm_clearance + smallest_palm:g} m")


@dataclass(frozen=True)
class PerceptionConfig(CanonicalSection):
    """Simple colour image processing (Sec. III-A) or its analytic twin."""

    section = "perception"

    mode: str = param("projected", "-", "projected is the tested-equivalent fast path; rendered is the paper's colour processing", choices=("projected", "rendered"), evidence="the rendered check (view_summary.csv)")
    colour_tolerance: float = param(0.1, "-", "a pixel matches a flat colour when every channel is within this of it (0-1 scale)", within=between(0, 0.5, low_open=True, high_open=True))
    min_pixels: int = param(4, "px", "fewer matching pixels than this means not seen", within=between(1, 10000))
    noise_cells: float = param(0.0, "cells", "beyond the paper: Gaussian noise added to every observed palm position the learner sees, standard deviation in grid cells along each axis (0: none)", within=between(0, 10),
                               evidence="robustness.csv")
    drop_fraction: float = param(0.0, "-", "beyond the paper: the share of observed frames the learner loses at random (0: none)", within=between(0, 1, high_open=True),
                                 evidence="robustness.csv")
    ulp_shift: int = param(0, "ulps", "for testing verification only, never a reading: every observed palm position the learner sees is moved this many floating-point steps towards +infinity (numpy.nextafter), a difference of the size two CPUs make; the bitwise level of verification must then fail and the statistical level pass (tests/test_statistical.py). 0 in every run the report states", within=between(0, 16))

    def validate(self) -> None:
        super().validate()


@dataclass(frozen=True)
class ValueConfig(CanonicalSection):
    """State-value learning by TD, eqs. (1)-(4), Sec. III-B."""

    section = "value"

    grid: int = param(30, "slots", "each image coordinate is cut into 30 slots (Sec. III-B); at most 100, and cells at least 2 px", "paper", within=between(2, 100))
    grid_span: str = param("image", "-", "the 30 x 30 grid spans the whole image, the literal reading of Sec. III-B", "decision 14", choices=("image",))
    gamma: float = param(0.9, "-", "discount rate; the paper gives none (decision 5)", "decision 5", within=between(0, 1, low_open=True, high_open=True))
    alpha: float = param(0.5, "-", "update ratio of eq. (3), 0 < alpha <= 1", "decision 6", within=between(0, 1, low_open=True))
    step_cells: float = param(1.0, "cells", "joint increment sized so one step moves the palm about one grid cell", "decision 6", within=between(0, 5, low_open=True))
    epsilon: float = param(0.3, "-", "exploration rate at the start of learning; decays linearly to 0", within=between(0, 1))
    explore_sweeps: int = param(30, "sweeps", "sweeps with decaying exploration before the greedy sweeps", within=between(1, 100000))
    max_sweeps: int = param(400, "sweeps", "upper bound on sweeps; learning stops earlier once V stops changing; more than explore_sweeps", within=between(2, 100000))
    tolerance: float = param(1e-6, "-", "V has converged when no entry changes more than this in one sweep", "decision 6", within=between(0, 0.01, low_open=True))
    max_episode_steps: int = param(200, "steps", "episode cap; far more than the longest path", within=between(1, 100000))

    def validate(self) -> None:
        super().validate()
        check(self.max_sweeps > self.explore_sweeps, "value.max_sweeps", self.max_sweeps,
               f"more than value.explore_sweeps = {self.explore_sweeps}, so greedy sweeps can follow")


@dataclass(frozen=True)
class ViewConfig(CanonicalSection):
    """View estimation by the TD error, eqs. (5)-(9), Sec. II-C to II-E."""

    section = "view"

    coords: str = param("standardised", "-", "the coordinates T acts in: 'standardised', by the mean and covariance of the palm positions observed in the first view.standardise_demos demonstrations, so the six phi are equally scaled for one beta; 'normalised', centred image coordinates in [-1, 1] (the paper-literal reading, decision 3); 'pixels'. Chosen with beta by rule (ii) of replication.experiments.selection (decision 18)", "decisions 3, 18",
                        choices=("standardised", "normalised", "pixels"), evidence="rule (ii): selection_learning.csv; ablation: 'T in normalised coordinates', 'T in pixels'")
    standardise_demos: int = param(100, "demonstrations", "with coords='standardised': demonstrations watched, without learning, to fix the statistics; the learner uses only what it has observed (decision 18)", "decision 18", within=between(2, 10**6))
    beta: float = param(0.01, "-", "update ratio of eq. (7) (Sec. III-B); its scale depends on view.coords, and rule (ii) of replication.experiments.selection chose it with them; above 0.05 per-step learning collapsed in the ablation, 1 bounds it", "paper", within=between(0, 1, low_open=True),
                        evidence="rule (ii): selection_learning.csv; ablation: the beta grid, 'beta=0.05'")
    delta_phi: float = param(1e-3, "T's units", "central-difference step of eq. (9), well under a cell (decision 4): a grid cell is 0.067 normalised units, 8-11 px and about 0.5 standardised units", "decision 4", within=between(1e-8, 0.01),
                             evidence="ablation: 'delta_phi=1e-4', 'delta_phi=1e-2'")
    reward: str = param("observed", "-", "final-step reward: the demonstrator's observed touch (footnote 2) or the literal r(F_hash(d_x)) (decision 8)", "decision 8", choices=("observed", "literal"), evidence="ablation: the 'literal' rows")
    granularity: str = param("step", "-", "eq. (7) after every observed step, the literal reading; the best reading in the ablation (decision 11)", "decision 11", choices=("step", "demo"), evidence="ablation: the '/ demo /' rows")
    demos: int = param(10000, "demonstrations", "'many' (decision 12): the Fig. 6 learning curve levels off by about 8000; at Fig. 5 the error chatters around its level from about 1000 on", "decision 12", within=between(1, 10**6), evidence="the learning curves of Figs. 5-6")
    speed_ratio: float = param(1.0, "-", "rho: demonstrator's palm travel per frame over the observer's own step length (decision 10)", "decision 10", within=between(0, 5, low_open=True), evidence="ablation: 'rho=1.5'; objective_variants.csv: rho 0.8, 0.87")
    demonstrations: str = param("own", "-", "'own': the demonstrator reaches with the greedy policy of its own values (Sec. III-B); 'like_me': it follows the observer's own greedy paths, mapped through the true geometry, one frame per step: a control, the best case for the TD objective", choices=("own", "like_me"), evidence="ablation: 'like-me demonstrations'")
    start_region: str = param("observer", "-", "demonstrations start at reachable positions (Sec. III-B) that the observer could reach too: it has values only there, and starts outside pull T towards the zero-value region (ablation)", choices=("observer", "demonstrator"), evidence="ablation: 'starts anywhere the demonstrator reaches'")
    eval_every: int = param(500, "demonstrations", "the triangle error is recorded every so many demonstrations", within=between(1, 10**6))
    triangle_frames: int = param(20, "frames per side", "frames along each side of the evaluation triangle", within=between(1, 1000))

    def validate(self) -> None:
        super().validate()
        # whatever view.coords is, the rules of decision 18 and the ablation learn in standardised coordinates too
        if self.standardise_demos != _default(ViewConfig, "standardise_demos"):
            check(self.standardise_demos < self.demos, "view.standardise_demos", self.standardise_demos,
                  f"fewer than view.demos = {self.demos}, so some demonstrations are left to learn from")
        check(self.demos > self.standardise_demos, "view.demos", self.demos,
              f"more than view.standardise_demos = {self.standardise_demos} (standardised coordinates watch that many "
              "without learning; the readings and the ablation learn in them whatever view.coords is)")


SEEDS = between(0, 2**32 - 1)
PLACEMENT_OFFSETS = OFFSET
ANGLES = between(-360, 360)


@dataclass(frozen=True)
class EvalConfig(CanonicalSection):
    """Evaluation of Sec. III-B and Figs. 7-8."""

    section = "evaluation"

    success_rms_cells: float = param(1.0, "cells", "success: RMS error of the estimated triangle under one grid cell (decision 15)", "decision 15", within=between(0, 100, low_open=True))
    goal_dilation: int = param(1, "cells", "a vertex is in the goal region if within this many cells of a touching cell (decision 15)", "decision 15", within=between(0, 10))
    area_ratio_range: tuple[float, float] = param((0.5, 2.0), "-", "the shape guard of success: the estimated corners' signed area over the true corners' must lie in this range, so a triangle collapsed onto a line (ratio near 0) or flipped (negative) never succeeds, whatever its RMS error; fixed before the sweep it judges (decision 21)", "decision 21", within=between(0, 100, low_open=True))
    threshold_cells: tuple[float, float, float] = param((0.25, 3.0, 0.05), "cells", "the RMS thresholds (from, to, step) at which success is recomputed for the threshold curve, the chosen one always among them; the paper states no threshold (decision 15)", "decision 15", within=between(0, 100, low_open=True))
    relative_thresholds: tuple[float, float, float] = param((0.05, 1.0, 0.01), "-", "the thresholds (from, to, step) on the corners' RMS error relative to the true triangle's RMS radius, for the threshold curve (decision 15)", "decision 15", within=between(0, 100, low_open=True))
    imitation_bound: float = param(0.8, "-", "success by imitation: a placement succeeds when the lower end of the exact 95% interval of the learned T's imitation success is at least this; fixed before the imitation sweep ran (decision 22)", "decision 22", within=between(0, 1))
    seeds: int = param(10, "seeds", "independent runs per placement (decision 16)", "decision 16", within=between(1, 1000))
    first_seed: int = param(0, "seed", "the first of the consecutive seeds of the sweep, the ablation, the imitation, the studies and the Figs. 5-6 runs; another block (e.g. 10, for seeds 10-19) replicates the experiment on draws disjoint from the archive's, for statistical verification", within=SEEDS)
    parallel_right: tuple[float, ...] = param(
        (0.05, 0.10, 0.15, 0.20, 0.25, 0.30, 0.35, 0.40, 0.45, 0.50, 0.60), "m",
        "parallel series (Figs. 7a, 8a) in 0.05 m steps, then 0.6 m, so that at least three placements lie beyond footnote 3's limit under decision 19's reading (0.353 m right at the default bodies); offsets where the bodies overlap are dropped, so it starts at the first that clears", "decision 19", within=OFFSET, distinct=True)
    parallel_back: float = param(0.1, "m", "the parallel series keeps the Fig. 5 back offset", "paper", within=OFFSET)
    angles: tuple[float, ...] = param(
        tuple(float(a) for a in range(0, 181, 15)), "deg", "rotation series around the table (Figs. 7b, 8b)", within=ANGLES, distinct=360)
    bootstrap: int = param(2000, "resamples", "bootstrap resamples for 95% intervals (decision 16)", "decision 16", within=between(1, 10**6))
    ablation_seeds: int = param(5, "seeds", "seeds per variant and configuration in the ablation of Sec. II-D choices", within=between(1, 1000))
    ablation_demos: int = param(10000, "demonstrations", "demonstrations per ablation run: as many as the default run, whose demonstration sets the ablation then shares", within=between(1, 10**6))
    rendered_check_demos: int = param(300, "demonstrations", "demonstrations rendered and colour-processed to check the projected perception at the Fig. 5 and 6 placements", within=between(1, 10**6))
    map_back: tuple[float, ...] = param((0.0, 0.1, 0.2, 0.3), "m", "success map beyond the paper, parallel series: back offsets", within=OFFSET, distinct=True)
    map_right: tuple[float, ...] = param((0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5), "m",
                                         "success map beyond the paper, parallel series: right offsets (overlapping bodies dropped)", within=OFFSET, distinct=True)
    map_angles: tuple[float, ...] = param(tuple(float(a) for a in range(0, 181, 15)), "deg",
                                          "success map beyond the paper, rotation series: angles around the table", within=ANGLES, distinct=360)
    map_distance: tuple[float, ...] = param((0.0, 0.1, 0.2), "m",
                                            "success map beyond the paper, rotation series: how much farther from the table than the demonstrator the observer stands", within=OFFSET, distinct=True)
    heldout_seed: int = param(999, "seed", "beyond the paper: the held-out sets' seed; the T of learning seed s is tested on the set drawn from (heldout_seed, s), disjoint from every set that learning used", within=SEEDS)
    heldout_demos: int = param(300, "demonstrations", "beyond the paper: demonstrations in each held-out set (one per learning seed)", within=between(1, 10**5))
    imitation_demos: int = param(20, "demonstrations", "held-out demonstrations the observer imitates in composer episodes, per placement, seed and map: with 10 seeds, 200 episodes (decision 22)", within=between(1, 10**4))
    functional_oracle_share: float = param(0.95, "-", "decision 25: the path bound d of the functional criterion is the smallest at which the oracle homography succeeds in at least this share of the episodes at every placement where the triangle is seen whole; calibrated on that baseline only, in every build", "decision 25", within=between(0, 1, low_open=True))
    imitation_policy: str = param("interpolated", "-", "how the imitating observer values a move: 'interpolated', by eq. (8) at the next palm position, moves beyond the joint limits excluded; 'cells', by the next position's cell (0.2.0's policy, which stalls in two-cell cycles from some starts). Chosen by a rule that never looks at the claims: the policy with which imitation through the exact map succeeds most often (decision 23)", "decision 23", choices=("interpolated", "cells"), evidence="imitation_policies.csv")
    imitation_steps: int = param(60, "steps", "beyond the paper: step limit of an imitation episode (greedy paths are at most about 25 steps)", within=between(1, 10**4))
    convergence_demos: int = param(30000, "demonstrations", "the convergence study (nox -s convergence, decision 12): demonstrations per run, three times the sweep's", "decision 12", within=between(1, 10**6))
    convergence_every: int = param(1000, "demonstrations", "the convergence study records the triangle error every so many demonstrations", "decision 12", within=between(1, 10**6))
    convergence_betas: tuple[float, ...] = param((0.003, 0.01), "-", "the convergence study's values of beta (decision 4)", "decision 4", within=between(0, 1, low_open=True), distinct=True)
    multiverse_seeds: int = param(5, "seeds", "the multiverse (nox -s multiverse): seeds per specification and placement", within=between(1, 1000))
    multiverse_demos: tuple[int, ...] = param((10000, 30000), "demonstrations", "the multiverse's levels of view.demos: the sweep's, and the convergence study's (decision 12)", "decision 12", within=between(1, 10**6), distinct=True)
    multiverse_betas: tuple[float, ...] = param((0.003, 0.01), "-", "the multiverse's levels of view.beta: the convergence study's (decision 4)", "decision 4", within=between(0, 1, low_open=True), distinct=True)
    multiverse_coords: tuple[str, ...] = param(("standardised", "normalised"), "-", "the multiverse's levels of view.coords: the default and the paper-literal reading (decisions 3, 18)", "decisions 3, 18", choices=("normalised", "pixels", "standardised"), distinct=True)
    scene_layouts: int = param(3, "layouts", "the scene study (nox -s scenes): layouts drawn by its seeded rule, beside today's and the widest spread (replication.experiments.scenes)", within=between(0, 20))
    scene_layout_seed: int = param(27, "seed", "the scene study: the seed of its drawn layouts", within=SEEDS)
    scene_camera_heights: tuple[float, ...] = param((0.30, 0.45), "m", "the scene study: the camera heights (scene.camera_height, above the arm plane; the observer scales it by its size) each layout is crossed with: today's, and half as high again", within=between(0.05, 1.0), distinct=True)
    noise_levels: tuple[float, ...] = param((0.5, 1.0, 2.0), "cells", "beyond the paper: perception.noise_cells values of the robustness study (0, the default run, is always in it)", within=between(0, 10, low_open=True), distinct=True)
    drop_levels: tuple[float, ...] = param((0.1, 0.3), "-", "beyond the paper: perception.drop_fraction values of the robustness study (0, the default run, is always in it)", within=between(0, 1, low_open=True, high_open=True), distinct=True)

    @property
    def seed_range(self) -> range:
        """The seeds of the sweep and of every study that learns per seed."""
        return range(self.first_seed, self.first_seed + self.seeds)

    @property
    def ablation_seed_range(self) -> range:
        return range(self.first_seed, self.first_seed + self.ablation_seeds)

    def validate(self) -> None:
        super().validate()
        low, high = self.area_ratio_range
        check(low < high, "evaluation.area_ratio_range", (low, high), "a (low, high) pair with low < high")
        check(self.imitation_demos <= self.heldout_demos, "evaluation.imitation_demos", self.imitation_demos,
              f"at most evaluation.heldout_demos = {self.heldout_demos}: imitation replays held-out demonstrations")
        check(self.convergence_every <= self.convergence_demos, "evaluation.convergence_every",
              self.convergence_every, f"at most evaluation.convergence_demos = {self.convergence_demos}")
        for name in ("threshold_cells", "relative_thresholds"):
            low, high, step = getattr(self, name)
            check(low < high and step <= high - low and (high - low) / step <= 10**4, f"evaluation.{name}",
                   (low, high, step), "a (from, to, step) triple with from < to, a step no larger than to - from, "
                   "and at most 10000 steps")


@dataclass(frozen=True)
class MechanismConfig(CanonicalSection):
    """Why view estimation falls short or works: the objective J that eq. (7) descends, and the rules that choose
    the default reading (what the paper leaves open: decisions 17 and 18)."""

    section = "mechanism"

    seeds: tuple[int, ...] = param((100, 101, 102, 103, 104), "seeds", "demonstration sets for the objective tables and the selection rules; disjoint from the sweep's seeds, so the rules are judged on other data", within=SEEDS, distinct=True)
    demos: int = param(2000, "demonstrations", "demonstrations of each set (the first ones, or all if the set has fewer) over which J is evaluated", within=between(1, 10**6))
    starts: int = param(8, "starts", "starts of the search for J's minimiser: the identity, T*, the region affine, then T* perturbed", within=between(3, 100))
    start_spread_cells: float = param(1.5, "cells", "perturbed starts: standard deviation of the shift, and of the linear part's displacement at the triangle's edge", within=between(0, 10, low_open=True))
    max_evaluations: int = param(2000, "evaluations", "Nelder-Mead's budget of J evaluations per start", within=between(10, 10**6))
    slice_points: int = param(41, "points", "points along each one-dimensional slice of J", within=between(3, 1000))
    map_points: int = param(21, "points", "points along each axis of the two-dimensional maps of J", within=between(3, 200))
    translation_cells: float = param(4.0, "cells", "the slices and maps of J shift T* by up to this much", within=between(0, 30, low_open=True))
    scale_range: tuple[float, float] = param((0.5, 1.5), "-", "the slices and maps of J scale T* about the triangle's centre within this range", within=between(0, 10, low_open=True))
    rotation_deg: float = param(30.0, "deg", "the rotation slice of J turns T* by up to this much", within=between(0, 180, low_open=True))
    budget_evaluations: int = param(400, "evaluations", "the error budget (decision 20): Nelder-Mead's budget of J evaluations for each of its two searches (from the learned T and from the region affine)", "decision 20", within=between(10, 10**6))
    budget_simplex: float = param(0.25, "units", "the error budget's initial simplex: a small step (one unit moves a point at the triangle's edge by about one cell), so the search from the learned T finds the minimiser nearest it", "decision 20", within=between(0, 10, low_open=True))
    segment_points: int = param(21, "points", "points along each straight segment of J from the learned T to the region affine and to the oracle (decision 20)", "decision 20", within=between(3, 1000))
    coords_candidates: tuple[str, ...] = param(("normalised", "pixels", "standardised"), "-", "coordinates of T among which rule (ii) chooses", choices=("normalised", "pixels", "standardised"), distinct=True)
    beta_candidates: tuple[float, ...] = param((0.001, 0.003, 0.01), "-", "values of beta among which rule (ii) chooses (decision 4)", "decision 4", within=between(0, 1, low_open=True), distinct=True)

    def validate(self) -> None:
        super().validate()
        check(len(set(self.seeds)) == len(self.seeds), "mechanism.seeds", self.seeds, "distinct seeds")
        low, high = self.scale_range
        check(low < high, "mechanism.scale_range", self.scale_range, "a (low, high) pair with low < high")


@dataclass(frozen=True)
class Config(CanonicalSection):
    """The whole experiment: scene, perception, value learning, view estimation, evaluation.

    A frozen dataclass of sections, each a :class:`~replication.params.Section` that coerces and checks its own
    fields when it is made; :meth:`Config.validate` then checks the fields against each other and the scene's
    geometry.

    Parameters
    ----------
    scene : SceneConfig
        Geometry of the table scene of Sec. III-A and Fig. 3.
    perception : PerceptionConfig
        Simple colour image processing (Sec. III-A) or its analytic twin.
    value : ValueConfig
        State-value learning by TD, eqs. (1)-(4), Sec. III-B.
    view : ViewConfig
        View estimation by the TD error, eqs. (5)-(9), Sec. II-C to II-E.
    evaluation : EvalConfig
        Evaluation of Sec. III-B and Figs. 7-8.
    mechanism : MechanismConfig
        The objective J that eq. (7) descends, and the rules that choose the default reading (decisions 17 and 18).
    seed : int
        Base seed, in [0, 2**32 - 1]; every Generator is derived from it and a stage name.
    quick : bool
        A smaller run for CI and previews; the report shows a banner.

    Raises
    ------
    ValueError
        If a field is not allowed, in one line naming the field, the value and what is allowed.

    Notes
    -----
    ``Config.quick_config()`` is the same experiment with smaller counts (``--quick``), never different code.
    ``Config.replace(**sections)`` copies with some fields replaced; nested sections take dicts, e.g.
    ``view={"beta": 0.003}``.  ``Config.to_json()`` / ``Config.to_dict()`` serialise the configuration and
    ``Config.from_dict(data)`` reads it back, rejecting unknown keys.
    """

    scene: SceneConfig = field(default_factory=SceneConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    value: ValueConfig = field(default_factory=ValueConfig)
    view: ViewConfig = field(default_factory=ViewConfig)
    evaluation: EvalConfig = field(default_factory=EvalConfig)
    mechanism: MechanismConfig = field(default_factory=MechanismConfig)
    seed: int = param(0, "-", "base seed; every Generator is derived from it and a stage name", within=SEEDS)
    quick: bool = param(False, "-", "a smaller run for CI and previews; the report shows a banner")

    def validate(self) -> None:
        """The sections (each checked its own fields when it was made), then the fields against each other and the
        scene's geometry."""
        for name, cls in SECTIONS.items():
            check(isinstance(getattr(self, name), cls), name, getattr(self, name), f"a {cls.__name__}")
        check_fields("", self)
        cells = min(self.scene.image_width, self.scene.image_height) / self.value.grid
        check(cells >= 2, "value.grid", self.value.grid, f"at most {min(self.scene.image_width, self.scene.image_height) // 2}: "
               f"cells of at least 2 px in the scene's images (scene.image_width x scene.image_height = "
               f"{self.scene.image_width} x {self.scene.image_height} px)")
        for name, demos, why in (
                ("evaluation.ablation_demos", self.evaluation.ablation_demos, "the ablation learns in every "
                                                                              "coordinate system"),
                ("mechanism.demos", self.mechanism.demos, "rule (ii) of decision 18 learns in standardised "
                                                          "coordinates over that many"),
                ("evaluation.convergence_demos", self.evaluation.convergence_demos, "the convergence study learns "
                                                                                    "in the default reading's "
                                                                                    "coordinates"),
                ("evaluation.multiverse_demos", min(self.evaluation.multiverse_demos), "the multiverse learns in "
                                                                                      "standardised coordinates")):
            check(demos > self.view.standardise_demos, name, demos,
                  f"more than view.standardise_demos = {self.view.standardise_demos} ({why})")
        check(self.evaluation.rendered_check_demos <= self.view.demos, "evaluation.rendered_check_demos",
              self.evaluation.rendered_check_demos, f"at most view.demos = {self.view.demos}: the rendered check "
                                                    "renders the first demonstrations of a run's set")
        e = self.evaluation
        used = range(e.first_seed, e.first_seed + max(e.seeds, e.ablation_seeds))
        check(not set(self.mechanism.seeds) & set(used), "mechanism.seeds", self.mechanism.seeds,
               f"seeds disjoint from the sweep's and the ablation's ({used[0]} to {used[-1]}: evaluation.first_seed "
               "on, as many as the larger of evaluation.seeds and evaluation.ablation_seeds)")
        check(e.heldout_seed not in used and e.heldout_seed not in self.mechanism.seeds,
               "evaluation.heldout_seed", e.heldout_seed,
               f"a seed that no learning uses: not {used[0]} to {used[-1]} (evaluation.first_seed on, as many as the "
               "larger of evaluation.seeds and evaluation.ablation_seeds) and not among mechanism.seeds")

    @classmethod
    def quick_config(cls, **overrides: Any) -> Config:
        """The same experiment with smaller counts (``--quick``)."""
        base = cls()
        return dataclasses.replace(
            base,
            view=dataclasses.replace(base.view, demos=3000, eval_every=250),
            evaluation=dataclasses.replace(
                base.evaluation, seeds=2, bootstrap=500, ablation_seeds=2, ablation_demos=3000, rendered_check_demos=20,
                multiverse_seeds=2, multiverse_demos=(3000, 9000),
                parallel_right=(0.15, 0.2, 0.3, 0.4), angles=(0.0, 45.0, 90.0, 105.0, 135.0, 180.0),
                map_back=(0.1, 0.3), map_right=(0.15, 0.3, 0.5), map_angles=(0.0, 90.0, 180.0), map_distance=(0.0, 0.2),
                heldout_demos=100, imitation_demos=10, noise_levels=(1.0,), drop_levels=(0.3,), scene_layouts=1),
            mechanism=dataclasses.replace(base.mechanism, seeds=(100, 101), demos=500, max_evaluations=600,
                                          slice_points=21, map_points=11),
            quick=True, **overrides)

    def replace(self, **sections: Any) -> Config:
        """Copy with some fields replaced; nested sections take dicts, e.g. ``view={"beta": 0.003}``."""
        known = {f.name for f in dataclasses.fields(self)}
        changes = {}
        for name, value in sections.items():
            check(name in known, "configuration section", name, f"one of {', '.join(sorted(known))}")
            current = getattr(self, name)
            if dataclasses.is_dataclass(current) and isinstance(value, dict):
                fields = {f.name for f in dataclasses.fields(current)}
                for key in value:
                    check(key in fields, f"{name} field", key, f"one of {', '.join(sorted(fields))}")
                value = dataclasses.replace(current, **value)
            changes[name] = value
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True, indent=2)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Config:
        check(isinstance(data, dict), "configuration", data, "a mapping of sections")
        known = {f.name for f in dataclasses.fields(cls)}
        kwargs = {}
        for name, value in data.items():
            if name not in known:
                raise ValueError(f"unknown configuration key {name!r}: expected one of {sorted(known)}")
            section_cls = SECTIONS.get(name)
            if section_cls is not None:
                check(isinstance(value, dict), name, value, "a mapping of fields")
                fields = {f.name for f in dataclasses.fields(section_cls)}
                unknown = set(value) - fields
                if unknown:
                    raise ValueError(f"unknown keys in {name}: {sorted(unknown)}; expected some of {sorted(fields)}")
                value = section_cls(**value)
            kwargs[name] = value
        return cls(**kwargs)


#: The configuration's sections, by name: each made and checked on its own.
SECTIONS = {"scene": SceneConfig, "perception": PerceptionConfig, "value": ValueConfig, "view": ViewConfig,
            "evaluation": EvalConfig, "mechanism": MechanismConfig}


def _default(cls: type, name: str) -> Any:
    """A field's declared default."""
    return next(f.default for f in dataclasses.fields(cls) if f.name == name)


def stable_hash(obj: Any, length: int = 12) -> str:
    """SHA-256 of the canonical JSON of ``obj`` (dataclasses allowed), shortened."""
    if dataclasses.is_dataclass(obj):
        obj = dataclasses.asdict(obj)
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=_json_default)
    return hashlib.sha256(text.encode()).hexdigest()[:length]


def _json_default(value: Any) -> Any:
    if dataclasses.is_dataclass(value):
        return dataclasses.asdict(value)
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"cannot hash {type(value).__name__}")


def config_hash(config: Config) -> str:
    """The configuration's stable hash; stamps every output."""
    return stable_hash(config)


#: Fields that choose which draws a run takes, or (for testing) its last bits, and not which experiment it is:
#: two configurations equal but for these are replications of one experiment, and verification compares them.
REPLICATION_FIELDS = ("seed", "evaluation.first_seed", "perception.ulp_shift")


def experiment_hash(config: Config) -> str:
    """The hash of the experiment ``config`` replicates: its :func:`config_hash` with every field of
    :data:`REPLICATION_FIELDS` at its default."""
    return config_hash(config.replace(seed=0, evaluation={"first_seed": 0}, perception={"ulp_shift": 0}))


def replication_changes(config: Config, other: Config) -> list[str]:
    """The fields of :data:`REPLICATION_FIELDS` in which ``config`` differs from ``other``, as "name = a (b)"."""
    out = []
    for name in REPLICATION_FIELDS:
        a, b = config, other
        for part in name.split("."):
            a, b = getattr(a, part), getattr(b, part)
        if a != b:
            out.append(f"{name} = {a!r} (the archive: {b!r})")
    return out


def describe(config: Config) -> list[dict[str, Any]]:
    """Every parameter as a row: section, name, value, unit, source, reason, what is allowed, evidence."""
    rows = []
    for section_field in dataclasses.fields(config):
        section = getattr(config, section_field.name)
        if dataclasses.is_dataclass(section):
            for f in dataclasses.fields(section):
                rows.append({"section": section_field.name, "name": f.name, "value": getattr(section, f.name),
                             **f.metadata, "allowed": allowed(type(section), f)})
        else:
            rows.append({"section": "run", "name": section_field.name, "value": section, **section_field.metadata,
                         "allowed": allowed(Config, section_field)})
    return rows
