"""One configuration object for the whole replication.

Every parameter the paper gives and every choice it leaves open lives here,
with its default, its unit, a one-line reason and where it comes from
(``paper`` for values the paper states, ``decision N`` for the numbered
decisions of ``shared/notes/replication-decisions.md``, ``ours`` for scene
dimensions the paper does not give).  The configuration serialises to JSON and
has a stable hash (:func:`config_hash`) that keys every cache and stamps every
output.  ``Config.quick()`` is the same code with smaller counts, never
different code.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import Any


def param(default: Any, unit: str, reason: str, source: str = "ours") -> Any:
    """A dataclass field carrying its unit, reason and source as metadata."""
    kwargs = {"metadata": {"unit": unit, "reason": reason, "source": source}}
    if isinstance(default, (list, dict)):
        raise TypeError("use tuples for sequence defaults so configs stay hashable")
    return field(default=default, **kwargs)


def _check(condition: bool, name: str, value: Any, allowed: str) -> None:
    if not condition:
        raise ValueError(f"{name}={value!r} is not allowed: expected {allowed}")


@dataclass(frozen=True)
class SceneConfig:
    """Geometry of the table scene of Sec. III-A and Fig. 3 (all in one place).

    World frame: z up, table centre at the origin, the demonstrator stands on
    the -y side facing +y, so its right hand is +x.  Robot lengths are given
    for the demonstrator (scale 1) and scale with ``Robot.scale``.
    """

    table_radius: float = param(0.55, "m", "round table, so every angle around it is a valid placement (Figs. 6-8)")
    table_height: float = param(0.70, "m", "table-top height; a typical table")
    table_thickness: float = param(0.04, "m", "visual only")
    arm_clearance: float = param(0.03, "m", "arm plane height above the table top; the palm sweeps just above it (Sec. III-A)")
    stand_distance: float = param(0.66, "m", "table centre to each robot's base axis; torso clears the table edge")
    torso_radius: float = param(0.10, "m", "torso is a capsule; its footprint is used to detect overlapping robots")
    torso_height: float = param(0.40, "m", "torso length below the shoulders")
    shoulder_forward: float = param(0.06, "m", "shoulder joint ahead of the torso axis, so the arm reaches over the table")
    shoulder_lateral: float = param(0.12, "m", "right shoulder to torso axis")
    upper_arm: float = param(0.24, "m", "shoulder-to-elbow length")
    forearm: float = param(0.24, "m", "elbow-to-palm length")
    palm_radius: float = param(0.02, "m", "the demonstrator's palm sphere; 2.5-3 grid cells wide in the images")
    palm: str = param("equal", "-", "contact geometry, on which the paper is silent (it scales 'the length of the arm, body and head'): 'equal', both palms have the observer's absolute size, so an observed touch is one the observer's own palm would make; 'scaled', each palm scales with its robot (the paper-literal reading). Chosen by rule (i) of replication.selection on the selection sets (decision 17)", "decision 17")
    shoulder_range: tuple[float, float] = param((-100.0, 60.0), "deg", "shoulder yaw limits, 0 = straight ahead, + = towards the left")
    elbow_range: tuple[float, float] = param((5.0, 150.0), "deg", "one elbow branch (bends inwards) so inverse kinematics is unique")
    head_radius: float = param(0.08, "m", "visual only")
    camera_height: float = param(0.30, "m", "camera above the arm plane (scales with the robot, so the child's camera is lower)")
    camera_forward: float = param(0.06, "m", "camera ahead of the torso axis (the face)")
    gaze: str = param("objects", "-", "'objects': the head fixates the objects' centroid (the observer watches the demonstration, Sec. II-A); 'body': the head keeps, relative to the body, the orientation it has in the demonstrator's place")
    fovy: float = param(60.0, "deg", "vertical field of view (decision 14)", "decision 14")
    image_width: int = param(320, "px", "camera image width (decision 14)", "decision 14")
    image_height: int = param(240, "px", "camera image height (decision 14)", "decision 14")
    object_names: tuple[str, ...] = param(("red", "green", "blue"), "-", "three coloured objects (Sec. III-A)", "paper")
    object_xy: tuple[tuple[float, float], ...] = param(
        ((-0.03, -0.46), (0.06, -0.41), (0.16, -0.47)), "m",
        "well inside (3-8 cells from the edge of) the child's reachable area in its own view, and in the demonstrator's reach (decision 1)",
        "decision 1")
    object_radius: float = param(0.03, "m", "pucks, about 3 grid cells wide in the self view")
    object_height: float = param(0.02, "m", "lower than the arm plane, so pucks do not hide the palm")
    observer_scale: float = param(2.0 / 3.0, "-", "the observer is 2/3 the demonstrator's size (Sec. III-A)", "paper")

    def validate(self) -> None:
        for name in ("table_radius", "table_height", "stand_distance", "torso_radius", "upper_arm",
                     "forearm", "palm_radius", "camera_height", "object_radius", "object_height"):
            value = getattr(self, name)
            _check(value > 0, f"scene.{name}", value, "a positive length in metres")
        _check(0 < self.fovy < 180, "scene.fovy", self.fovy, "degrees in (0, 180)")
        _check(self.image_width >= 16 and self.image_height >= 16, "scene.image_size",
               (self.image_width, self.image_height), "at least 16 x 16 pixels")
        _check(len(self.object_names) == len(self.object_xy) >= 1, "scene.object_xy", self.object_xy,
               "one (x, y) per object name")
        _check(self.observer_scale > 0, "scene.observer_scale", self.observer_scale, "a scale > 0")
        _check(self.gaze in ("objects", "body"), "scene.gaze", self.gaze, "'objects' or 'body'")
        _check(self.palm in ("scaled", "equal"), "scene.palm", self.palm, "'scaled' or 'equal'")
        _check(self.object_height < self.arm_clearance + self.palm_radius, "scene.object_height",
               self.object_height, "pucks that the palm can touch")


@dataclass(frozen=True)
class PerceptionConfig:
    """Simple colour image processing (Sec. III-A) or its analytic twin."""

    mode: str = param("projected", "-", "projected is the tested-equivalent fast path; rendered is the paper's colour processing")
    colour_tolerance: float = param(0.1, "-", "a pixel matches a flat colour when every channel is within this of it (0-1 scale)")
    min_pixels: int = param(4, "px", "fewer matching pixels than this means not seen")

    def validate(self) -> None:
        _check(self.mode in ("projected", "rendered"), "perception.mode", self.mode, "'projected' or 'rendered'")
        _check(0 < self.colour_tolerance < 0.5, "perception.colour_tolerance", self.colour_tolerance, "a level in (0, 0.5)")


@dataclass(frozen=True)
class ValueConfig:
    """State-value learning by TD, eqs. (1)-(4), Sec. III-B."""

    grid: int = param(30, "slots", "each image coordinate is cut into 30 slots (Sec. III-B)", "paper")
    grid_span: str = param("image", "-", "the 30 x 30 grid spans the whole image, the literal reading of Sec. III-B", "decision 14")
    gamma: float = param(0.9, "-", "discount rate; the paper gives none (decision 5)", "decision 5")
    alpha: float = param(0.5, "-", "update ratio of eq. (3), 0 < alpha <= 1", "decision 6")
    step_cells: float = param(1.0, "cells", "joint increment sized so one step moves the palm about one grid cell", "decision 6")
    epsilon: float = param(0.3, "-", "exploration rate at the start of learning; decays linearly to 0")
    explore_sweeps: int = param(30, "sweeps", "sweeps with decaying exploration before the greedy sweeps")
    max_sweeps: int = param(400, "sweeps", "upper bound on sweeps; learning stops earlier once V stops changing")
    tolerance: float = param(1e-6, "-", "V has converged when no entry changes more than this in one sweep", "decision 6")
    max_episode_steps: int = param(200, "steps", "episode cap; far more than the longest path")

    def validate(self) -> None:
        _check(isinstance(self.grid, int) and self.grid >= 2, "value.grid", self.grid, "an integer >= 2")
        _check(self.grid_span == "image", "value.grid_span", self.grid_span, "'image'")
        _check(0 < self.gamma < 1, "value.gamma", self.gamma, "0 < gamma < 1 (eq. 1)")
        _check(0 < self.alpha <= 1, "value.alpha", self.alpha, "0 < alpha <= 1 (eq. 3)")
        _check(self.step_cells > 0, "value.step_cells", self.step_cells, "a positive number of cells")
        _check(0 <= self.epsilon <= 1, "value.epsilon", self.epsilon, "a probability in [0, 1]")
        _check(self.tolerance > 0, "value.tolerance", self.tolerance, "a positive number")


@dataclass(frozen=True)
class ViewConfig:
    """View estimation by the TD error, eqs. (5)-(9), Sec. II-C to II-E."""

    coords: str = param("standardised", "-", "the coordinates T acts in: 'standardised', by the mean and covariance of the palm positions observed in the first view.standardise_demos demonstrations, so the six phi are equally scaled for one beta; 'normalised', centred image coordinates in [-1, 1] (the paper-literal reading, decision 3); 'pixels'. Chosen with beta by rule (ii) of replication.selection (decision 18)", "decisions 3, 18")
    standardise_demos: int = param(100, "demonstrations", "with coords='standardised': demonstrations watched, without learning, to fix the statistics; the learner uses only what it has observed (decision 18)", "decision 18")
    beta: float = param(0.01, "-", "update ratio of eq. (7) (Sec. III-B); its scale depends on view.coords, and rule (ii) of replication.selection chose it with them", "paper")
    delta_phi: float = param(1e-3, "normalised units", "central-difference step of eq. (9), well under a cell (decision 4)", "decision 4")
    reward: str = param("observed", "-", "final-step reward: the demonstrator's observed touch (footnote 2) or the literal r(F_hash(d_x)) (decision 8)", "decision 8")
    granularity: str = param("step", "-", "eq. (7) after every observed step, the literal reading; the best reading in the ablation (decision 11)", "decision 11")
    demos: int = param(10000, "demonstrations", "'many' (decision 12): the Fig. 6 learning curve levels off by about 8000; at Fig. 5 the error chatters around its level from about 1000 on", "decision 12")
    speed_ratio: float = param(1.0, "-", "rho: demonstrator's palm travel per frame over the observer's own step length (decision 10)", "decision 10")
    demonstrations: str = param("own", "-", "'own': the demonstrator reaches with the greedy policy of its own values (Sec. III-B); 'like_me': it follows the observer's own greedy paths, mapped through the true geometry, one frame per step: a control, the best case for the TD objective")
    start_region: str = param("observer", "-", "demonstrations start at reachable positions (Sec. III-B) that the observer could reach too: it has values only there, and starts outside pull T towards the zero-value region (ablation)")
    eval_every: int = param(500, "demonstrations", "the triangle error is recorded every so many demonstrations")
    triangle_frames: int = param(20, "frames per side", "frames along each side of the evaluation triangle")

    def validate(self) -> None:
        _check(self.coords in ("normalised", "pixels", "standardised"), "view.coords", self.coords,
               "'normalised', 'pixels' or 'standardised'")
        _check(isinstance(self.standardise_demos, int) and self.standardise_demos >= 2, "view.standardise_demos",
               self.standardise_demos, "an integer >= 2")
        if self.coords == "standardised":
            _check(self.standardise_demos < self.demos, "view.standardise_demos", self.standardise_demos,
                   f"fewer than view.demos = {self.demos}, so some demonstrations are left to learn from")
        _check(self.demonstrations in ("own", "like_me"), "view.demonstrations", self.demonstrations,
               "'own' or 'like_me'")
        _check(self.beta > 0, "view.beta", self.beta, "a positive update ratio")
        _check(self.delta_phi > 0, "view.delta_phi", self.delta_phi, "a positive step")
        _check(self.reward in ("observed", "literal"), "view.reward", self.reward, "'observed' or 'literal'")
        _check(self.granularity in ("step", "demo"), "view.granularity", self.granularity, "'step' or 'demo'")
        _check(isinstance(self.demos, int) and self.demos >= 1, "view.demos", self.demos, "an integer >= 1")
        _check(self.speed_ratio > 0, "view.speed_ratio", self.speed_ratio, "a positive ratio")
        _check(self.start_region in ("demonstrator", "observer"), "view.start_region", self.start_region,
               "'demonstrator' or 'observer'")
        _check(self.eval_every >= 1, "view.eval_every", self.eval_every, "an integer >= 1")


@dataclass(frozen=True)
class EvalConfig:
    """Evaluation of Sec. III-B and Figs. 7-8."""

    success_rms_cells: float = param(1.0, "cells", "success: RMS error of the estimated triangle under one grid cell (decision 15)", "decision 15")
    goal_dilation: int = param(1, "cells", "a vertex is in the goal region if within this many cells of a touching cell (decision 15)", "decision 15")
    seeds: int = param(10, "seeds", "independent runs per placement (decision 16)", "decision 16")
    parallel_right: tuple[float, ...] = param(
        (0.05, 0.10, 0.15, 0.20, 0.25, 0.30, 0.35, 0.40), "m",
        "parallel series (Figs. 7a, 8a) in 0.05 m steps; offsets where the bodies overlap are dropped, so it starts at the first that clears")
    parallel_back: float = param(0.1, "m", "the parallel series keeps the Fig. 5 back offset", "paper")
    angles: tuple[float, ...] = param(
        tuple(float(a) for a in range(0, 181, 15)), "deg", "rotation series around the table (Figs. 7b, 8b)")
    bootstrap: int = param(2000, "resamples", "bootstrap resamples for 95% intervals (decision 16)", "decision 16")
    ablation_seeds: int = param(5, "seeds", "seeds per variant and configuration in the ablation of Sec. II-D choices")
    ablation_demos: int = param(10000, "demonstrations", "demonstrations per ablation run: as many as the default run, whose demonstration sets the ablation then shares")
    rendered_check_demos: int = param(300, "demonstrations", "demonstrations rendered and colour-processed to check the projected perception at the Fig. 5 and 6 placements")
    map_back: tuple[float, ...] = param((0.0, 0.1, 0.2, 0.3), "m", "success map beyond the paper, parallel series: back offsets")
    map_right: tuple[float, ...] = param((0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5), "m",
                                         "success map beyond the paper, parallel series: right offsets (overlapping bodies dropped)")
    map_angles: tuple[float, ...] = param(tuple(float(a) for a in range(0, 181, 15)), "deg",
                                          "success map beyond the paper, rotation series: angles around the table")
    map_distance: tuple[float, ...] = param((0.0, 0.1, 0.2), "m",
                                            "success map beyond the paper, rotation series: how much farther from the table than the demonstrator the observer stands")

    def validate(self) -> None:
        _check(self.success_rms_cells > 0, "evaluation.success_rms_cells", self.success_rms_cells, "a positive number of cells")
        _check(self.seeds >= 1, "evaluation.seeds", self.seeds, "an integer >= 1")


@dataclass(frozen=True)
class MechanismConfig:
    """Why view estimation falls short or works: the objective J that eq. (7) descends, and the rules that choose
    the default reading (what the paper leaves open: decisions 17 and 18)."""

    seeds: tuple[int, ...] = param((100, 101, 102, 103, 104), "seeds", "demonstration sets for the objective tables and the selection rules; disjoint from the sweep's seeds, so the rules are judged on other data")
    demos: int = param(2000, "demonstrations", "demonstrations of each set (the first ones) over which J is evaluated")
    starts: int = param(8, "starts", "starts of the search for J's minimiser: the identity, T*, the region affine, then T* perturbed")
    start_spread_cells: float = param(1.5, "cells", "perturbed starts: standard deviation of the shift, and of the linear part's displacement at the triangle's edge")
    max_evaluations: int = param(2000, "evaluations", "Nelder-Mead's budget of J evaluations per start")
    slice_points: int = param(41, "points", "points along each one-dimensional slice of J")
    map_points: int = param(21, "points", "points along each axis of the two-dimensional maps of J")
    translation_cells: float = param(4.0, "cells", "the slices and maps of J shift T* by up to this much")
    scale_range: tuple[float, float] = param((0.5, 1.5), "-", "the slices and maps of J scale T* about the triangle's centre within this range")
    rotation_deg: float = param(30.0, "deg", "the rotation slice of J turns T* by up to this much")
    coords_candidates: tuple[str, ...] = param(("normalised", "pixels", "standardised"), "-", "coordinates of T among which rule (ii) chooses")
    beta_candidates: tuple[float, ...] = param((0.001, 0.003, 0.01), "-", "values of beta among which rule (ii) chooses (decision 4)", "decision 4")

    def validate(self) -> None:
        _check(len(self.seeds) >= 1 and len(set(self.seeds)) == len(self.seeds), "mechanism.seeds", self.seeds,
               "distinct seeds")
        _check(self.demos >= 1, "mechanism.demos", self.demos, "an integer >= 1")
        _check(self.starts >= 3, "mechanism.starts", self.starts, "at least 3 (the identity, T*, the region affine)")
        _check(self.slice_points >= 3 and self.map_points >= 3, "mechanism.slice_points",
               (self.slice_points, self.map_points), "at least 3 points per slice and map axis")
        _check(set(self.coords_candidates) <= {"normalised", "pixels", "standardised"}, "mechanism.coords_candidates",
               self.coords_candidates, "coordinates among 'normalised', 'pixels', 'standardised'")
        _check(all(b > 0 for b in self.beta_candidates), "mechanism.beta_candidates", self.beta_candidates,
               "positive update ratios")


@dataclass(frozen=True)
class Config:
    """The whole experiment: scene, perception, value learning, view estimation, evaluation."""

    scene: SceneConfig = field(default_factory=SceneConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    value: ValueConfig = field(default_factory=ValueConfig)
    view: ViewConfig = field(default_factory=ViewConfig)
    evaluation: EvalConfig = field(default_factory=EvalConfig)
    mechanism: MechanismConfig = field(default_factory=MechanismConfig)
    seed: int = param(0, "-", "base seed; every Generator is derived from it and a stage name")
    quick: bool = param(False, "-", "a smaller run for CI and previews; the report shows a banner")

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        for section in (self.scene, self.perception, self.value, self.view, self.evaluation, self.mechanism):
            section.validate()
        _check(isinstance(self.seed, int) and self.seed >= 0, "seed", self.seed, "an integer >= 0")
        _check(self.evaluation.ablation_demos > self.view.standardise_demos, "evaluation.ablation_demos",
               self.evaluation.ablation_demos,
               f"more than view.standardise_demos = {self.view.standardise_demos} (the ablation learns in every "
               "coordinate system)")
        overlap = set(self.mechanism.seeds) & set(range(max(self.evaluation.seeds, self.evaluation.ablation_seeds)))
        _check(not overlap, "mechanism.seeds", self.mechanism.seeds,
               f"seeds disjoint from the sweep's and the ablation's (0 to {max(self.evaluation.seeds, self.evaluation.ablation_seeds) - 1})")

    @classmethod
    def quick_config(cls, **overrides: Any) -> Config:
        """The same experiment with smaller counts (``--quick``)."""
        base = cls()
        return dataclasses.replace(
            base,
            view=dataclasses.replace(base.view, demos=3000, eval_every=250),
            evaluation=dataclasses.replace(
                base.evaluation, seeds=2, bootstrap=500, ablation_seeds=2, ablation_demos=3000, rendered_check_demos=20,
                parallel_right=(0.15, 0.2, 0.3, 0.4), angles=(0.0, 45.0, 90.0, 105.0, 135.0, 180.0),
                map_back=(0.1, 0.3), map_right=(0.15, 0.3, 0.5), map_angles=(0.0, 90.0, 180.0), map_distance=(0.0, 0.2)),
            mechanism=dataclasses.replace(base.mechanism, seeds=(100, 101), demos=500, max_evaluations=600,
                                          slice_points=21, map_points=11),
            quick=True, **overrides)

    def replace(self, **sections: Any) -> Config:
        """Copy with some fields replaced; nested sections take dicts, e.g. ``view={"beta": 0.003}``."""
        changes = {}
        for name, value in sections.items():
            current = getattr(self, name)
            if dataclasses.is_dataclass(current) and isinstance(value, dict):
                value = dataclasses.replace(current, **value)
            changes[name] = value
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True, indent=2)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Config:
        sections = {f.name: f.type for f in dataclasses.fields(cls)}
        kwargs = {}
        for name, value in data.items():
            if name not in sections:
                raise ValueError(f"unknown configuration key {name!r}: expected one of {sorted(sections)}")
            section_cls = {"scene": SceneConfig, "perception": PerceptionConfig, "value": ValueConfig,
                           "view": ViewConfig, "evaluation": EvalConfig, "mechanism": MechanismConfig}.get(name)
            if section_cls is not None:
                known = {f.name for f in dataclasses.fields(section_cls)}
                unknown = set(value) - known
                if unknown:
                    raise ValueError(f"unknown keys in {name}: {sorted(unknown)}; expected some of {sorted(known)}")
                value = section_cls(**{k: _tuplify(v) for k, v in value.items()})
            kwargs[name] = value
        return cls(**kwargs)


def _tuplify(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tuplify(v) for v in value)
    return value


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


def describe(config: Config) -> list[dict[str, Any]]:
    """Every parameter as a row: section, name, value, unit, source, reason (for the report)."""
    rows = []
    for section_field in dataclasses.fields(config):
        section = getattr(config, section_field.name)
        if dataclasses.is_dataclass(section):
            for f in dataclasses.fields(section):
                rows.append({"section": section_field.name, "name": f.name, "value": getattr(section, f.name),
                             **f.metadata})
        else:
            rows.append({"section": "run", "name": section_field.name, "value": section, **section_field.metadata})
    return rows


class UndeclaredRead(AttributeError):
    """A stage read a configuration field that it does not declare (its cache key would not cover it)."""


def field_value(config: Config, path: str) -> Any:
    """The value at a dotted configuration path such as ``"view.beta"`` or ``"scene"``."""
    value: Any = config
    for name in path.split("."):
        if not dataclasses.is_dataclass(value) or name not in {f.name for f in dataclasses.fields(value)}:
            raise ValueError(f"configuration field {path!r} does not exist")
        value = getattr(value, name)
    return value


class ConfigView:
    """The part of a configuration that a stage declares it reads; reading anything else raises.

    A stage's cache key hashes the values of the fields it declares, so a
    stage that could read an undeclared field would have a key that misses one
    of its inputs.  Stages are computed with a view, which makes that mistake
    an immediate :class:`UndeclaredRead` instead of a stale result.
    """

    def __init__(self, target: Any, reads: tuple[str, ...], stage: str, prefix: str = ""):
        self._target, self._reads, self._stage, self._prefix = target, tuple(reads), stage, prefix

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        path = self._prefix + name
        if path in self._reads or any(path.startswith(r + ".") for r in self._reads):
            return getattr(self._target, name)
        if any(r.startswith(path + ".") for r in self._reads):
            return ConfigView(getattr(self._target, name), self._reads, self._stage, path + ".")
        raise UndeclaredRead(f"stage {self._stage!r} read the configuration field {path!r}, which it does not "
                             f"declare (it reads {', '.join(self._reads) or 'nothing'})")

    def __repr__(self) -> str:
        return f"ConfigView({self._stage!r}, reads={self._reads})"
