"""Evaluation of Sec. III-B and Figs. 5-8: the triangle test, the baselines that bracket the method, and runs.

The demonstrator moves its palm to the three objects one by one (the
triangle).  The estimated trajectory T o_x is compared with the true
trajectory in the view of self (the observer's own camera in the
demonstrator's place, decision 2): RMS and largest error in pixels and in
grid cells, and whether each corner lands in the goal region of the right
object.  Success (decision 15): RMS under ``success_rms_cells`` cells and every
corner in its goal region.

Baselines (notes, section 5): identity (what the observer sees); the oracle
least-squares affine from true correspondences (the best any affine T can
do); the oracle homography by DLT (the best of the true model class); the
affine fixed by the three touched objects.
"""

from __future__ import annotations

import time
from dataclasses import asdict

import numpy as np

from replication.config import Config
from replication.demonstrations import (
    Frames,
    OwnSteps,
    generate_demonstrations,
    perceive_frames,
    triangle,
    triangle_vertices,
)
from replication.sim.geometry import Placement, normalise
from replication.value import CellMDP, stage_rng
from replication.view import IDENTITY, ValueLandscape, ViewEstimator, apply_affine

METHODS = ("td", "identity", "oracle_affine", "oracle_homography", "three_touch")


def goal_regions(mdp: CellMDP, dilation: int) -> np.ndarray:
    """Goal cells of each object, grown by ``dilation`` cells (Chebyshev), as (n_objects, n_states) masks."""
    g = mdp.grid.grid
    out = []
    for goal in mdp.goals:
        m = goal.reshape(g, g)
        grown = m.copy()
        for dr in range(-dilation, dilation + 1):
            for dc in range(-dilation, dilation + 1):
                shifted = np.zeros_like(m)
                rs, cs = slice(max(dr, 0), g + min(dr, 0)), slice(max(dc, 0), g + min(dc, 0))
                rd, cd = slice(max(-dr, 0), g + min(-dr, 0)), slice(max(-dc, 0), g + min(-dc, 0))
                shifted[rs, cs] = m[rd, cd]
                grown |= shifted
        out.append(grown.ravel())
    return np.stack(out)


def score_triangle(config: Config, mdp: CellMDP, estimated_px: np.ndarray, truth_px: np.ndarray,
                   visible: np.ndarray) -> dict:
    """Errors of an estimated triangle against the true self view (pixels and grid cells), and success."""
    cell = mdp.grid.cell_px
    seen = visible & np.all(np.isfinite(estimated_px), axis=-1)
    if seen.mean() < 0.5:  # too little of the triangle is seen to judge it
        return {"rms_px": np.nan, "rms_cells": np.nan, "max_cells": np.nan, "vertices_in_goal": 0,
                "success": False, "visible_fraction": float(visible.mean())}
    err_px = np.linalg.norm(estimated_px[seen] - truth_px[seen], axis=-1)
    err_cells = np.linalg.norm((estimated_px[seen] - truth_px[seen]) / cell, axis=-1)
    regions = goal_regions(mdp, config.evaluation.goal_dilation)
    corners = estimated_px[triangle_vertices(config)]
    states = mdp.grid.hash(corners)
    in_goal = [bool(s >= 0 and regions[k][s]) for k, s in enumerate(states)]
    rms_cells = float(np.sqrt(np.mean(err_cells**2)))
    return {"rms_px": float(np.sqrt(np.mean(err_px**2))), "rms_cells": rms_cells,
            "max_cells": float(err_cells.max()), "vertices_in_goal": int(sum(in_goal)),
            "success": bool(rms_cells < config.evaluation.success_rms_cells and all(in_goal)),
            "visible_fraction": float(visible.mean())}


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
    out["oracle_affine"] = _pixels(apply_affine(fit_affine(src, dst), obs_n), w, h) if enough else nan
    out["oracle_homography"] = _pixels(apply_homography(fit_homography(src, dst), obs_n), w, h) if enough else nan
    corners = triangle_vertices(config)
    if tri.visible[corners].all():
        phi = fit_affine(obs_n[corners], normalise(tri.truth[corners], w, h))
        out["three_touch"] = _pixels(apply_affine(phi, obs_n), w, h)
    else:
        out["three_touch"] = nan
    return out


def region_affine(config: Config, demos: Frames) -> np.ndarray | None:
    """Least-squares affine over every demonstrated frame: the best single affine for the whole valued region."""
    both = demos.visible & demos.truth_visible
    if both.sum() < 4:
        return None
    w, h = config.scene.image_width, config.scene.image_height
    return fit_affine(normalise(demos.observed[both], w, h), normalise(demos.truth[both], w, h))


def _pixels(x: np.ndarray, w: int, h: int) -> np.ndarray:
    half = np.array([w, h]) / 2
    return x * half + half


def demonstration_set(config: Config, seed: int, learned: dict, cache=None) -> tuple[list[np.ndarray], np.ndarray]:
    """The seed's demonstrations (joint-angle frames, objects); they do not depend on the placement (cached)."""
    obs_mdp, _ = learned["observer"]
    demo_mdp, demo_values = learned["demonstrator"]

    def compute():
        rng = stage_rng(config, "demonstrations", seed)
        return generate_demonstrations(config, demo_mdp, demo_values.values, obs_mdp, config.view.demos, rng)

    if cache is None:
        return compute()
    import replication.demonstrations as demonstrations
    import replication.sim.geometry as geometry
    import replication.value as value

    inputs = {"scene": config.scene, "value": config.value, "demos": config.view.demos,
              "speed_ratio": config.view.speed_ratio, "start_region": config.view.start_region, "seed": seed,
              "base_seed": config.seed}
    return cache.get_or_compute("demonstrations", inputs, (demonstrations, geometry, value), compute)


def run_view_estimation(config: Config, placement: Placement, seed: int, learned: dict,
                        mode: str | None = None, snapshots: bool = False, cache=None) -> dict:
    """One view-estimation run: demonstrations, learning of T, the triangle test and the baselines."""
    start = time.perf_counter()
    obs_mdp, obs_values = learned["observer"]
    q_list, objects = demonstration_set(config, seed, learned, cache)
    mode = mode or config.perception.mode
    demos = perceive_frames(config, placement, q_list, objects, mode)
    tri = perceive_frames(config, placement, [triangle(config)], np.array([-1]), mode)
    w, h = config.scene.image_width, config.scene.image_height
    coords = config.view.coords
    to_t = (lambda uv: normalise(uv, w, h)) if coords == "normalised" else (lambda uv: np.asarray(uv, float))
    to_px = (lambda x: _pixels(x, w, h)) if coords == "normalised" else (lambda x: x)
    landscape = ValueLandscape(obs_mdp.grid, obs_values.values, obs_mdp.goals, config.value.gamma, coords)
    # T starts at the identity (Sec. III-B), which is the same map in either coordinate system
    estimator = ViewEstimator(landscape, config.view, IDENTITY.copy())
    tri_obs = to_t(tri.observed)
    curve, transit = [], []

    def record(mean_td: float) -> None:
        est = to_px(apply_affine(estimator.phi, tri_obs))
        score = score_triangle(config, obs_mdp, est, tri.truth, tri.visible)
        curve.append({"demos": estimator.demos_seen, "td_steps": estimator.td_steps, "mean_abs_td": mean_td,
                      **{k: score[k] for k in ("rms_px", "rms_cells", "max_cells", "vertices_in_goal")},
                      **{f"phi{i + 1}{j + 1}": float(estimator.phi[3 * i + j]) for i in range(2) for j in range(3)}})
        if snapshots:
            transit.append(est)

    record(float("nan"))
    block = []
    for demo_index, segment in enumerate(demos.split()):
        block.append(estimator.observe(int(objects[demo_index]), to_t(demos.observed[segment]),
                                       demos.visible[segment]))
        if (demo_index + 1) % config.view.eval_every == 0 or demo_index + 1 == len(q_list):
            record(float(np.nanmean(block)) if np.isfinite(block).any() else float("nan"))
            block = []
    final_est = to_px(apply_affine(estimator.phi, tri_obs))
    methods = {"td": final_est, **baseline_estimates(config, tri)}
    phi_region = region_affine(config, demos)
    region_est = to_px(apply_affine(phi_region, tri_obs)) if phi_region is not None and coords == "normalised" else None
    scores = {name: score_triangle(config, obs_mdp, est, tri.truth, tri.visible) for name, est in methods.items()}
    rho = OwnSteps(config, obs_mdp).rho(demos.truth, demos.segment)
    return {
        "placement": asdict(placement), "seed": seed, "mode": mode, "phi": estimator.phi.tolist(),
        "demos": estimator.demos_seen, "td_steps": estimator.td_steps, "scores": scores,
        "curve": curve, "transit": np.array(transit) if snapshots else None,
        "triangle": {"observed": tri.observed, "truth": tri.truth, "visible": tri.visible,
                     "estimates": methods},
        "rho_median": float(np.median(rho)), "rho_iqr": [float(np.percentile(rho, 25)), float(np.percentile(rho, 75))],
        "region_affine_rms_cells": (score_triangle(config, obs_mdp, region_est, tri.truth, tri.visible)["rms_cells"]
                                    if region_est is not None else float("nan")),
        "visible_fraction_demos": float(demos.visible.mean()),
        "frames_per_demo": float(len(demos.segment) / max(len(q_list), 1)),
        "seconds": time.perf_counter() - start,
    }


# --- many runs: cached, parallel, resumable ------------------------------------------------------------------

def run_key(config: Config, placement: Placement, seed: int, mode: str, snapshots: bool) -> dict:
    """What a view-estimation run depends on (the cache key's inputs)."""
    return {"config": config.to_dict(), "placement": asdict(placement), "seed": seed, "mode": mode,
            "snapshots": snapshots}


def _modules():
    import replication.demonstrations as demonstrations
    import replication.evaluation as evaluation
    import replication.sim.geometry as geometry
    import replication.value as value
    import replication.view as view

    return (demonstrations, evaluation, geometry, value, view)


def cached_run(cache, config: Config, placement: Placement, seed: int, mode: str | None = None,
               snapshots: bool = False) -> dict:
    """One run through the disk cache: computed once, then read back."""
    from replication.pipeline import Run
    from replication.value import observer_and_demonstrator_values

    mode = mode or config.perception.mode

    def compute():
        learned = observer_and_demonstrator_values(Run(config, cache=cache))
        return run_view_estimation(config, placement, seed, learned, mode, snapshots, cache)

    return cache.get_or_compute("view-run", run_key(config, placement, seed, mode, snapshots), _modules(), compute)


def _worker(args):
    cache_dir, config_dict, placement, seed, mode, snapshots = args
    from replication.cache import Cache

    return cached_run(Cache(cache_dir), Config.from_dict(config_dict), Placement(**placement), seed, mode, snapshots)


def run_many(cache, specs: list[tuple[Config, Placement, int, str | None, bool]], jobs: int = 1,
             desc: str = "runs") -> list[dict]:
    """Many runs over ``jobs`` processes, with a progress bar; finished runs come from the cache.

    Each run is stored as soon as it finishes, so an interrupted batch resumes
    where it stopped and recomputes nothing that finished.
    """
    from concurrent.futures import ProcessPoolExecutor

    from tqdm import tqdm

    args = [(str(cache.directory), c.to_dict(), asdict(p), s, m or c.perception.mode, snap)
            for c, p, s, m, snap in specs]
    if jobs <= 1 or len(args) <= 1:
        return [_worker(a) for a in tqdm(args, desc=desc, leave=False, disable=None)]
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        return list(tqdm(pool.map(_worker, args), total=len(args), desc=desc, leave=False, disable=None))


# --- the ablation of the choices that decide whether it works (decisions 3-4, 8, 10-11) ---------------------

def ablation_variants(config: Config) -> dict[str, dict]:
    """Named variants: the issue's grid (final-step reward x granularity x beta) and one-at-a-time extras.

    Each value is a ``Config.replace`` argument applied on top of the run's configuration,
    with ``view.demos`` set to ``evaluation.ablation_demos``.
    """
    grid = {}
    for reward in ("observed", "literal"):
        for granularity in ("step", "demo"):
            for beta in (0.001, 0.003, 0.01):
                grid[f"{reward} / {granularity} / beta={beta:g}"] = {
                    "view": {"reward": reward, "granularity": granularity, "beta": beta}}
    extras = {
        "default, beta=0.05 (beyond the paper)": {"view": {"beta": 0.05}},
        "default, head fixed in the body": {"scene": {"gaze": "body"}},
        "default, rho=1.5 (demonstrator 1.5x faster)": {"view": {"speed_ratio": 1.5}},
        "default, starts anywhere the demonstrator reaches": {"view": {"start_region": "demonstrator"}},
        "default, T in pixels": {"view": {"coords": "pixels"}},
        "default, delta_phi=1e-4": {"view": {"delta_phi": 1e-4}},
        "default, delta_phi=1e-2": {"view": {"delta_phi": 1e-2}},
    }
    return {**grid, **extras}


def variant_config(config: Config, change: dict) -> Config:
    merged = {section: dict(values) for section, values in change.items()}
    merged.setdefault("view", {})["demos"] = config.evaluation.ablation_demos
    merged["view"].setdefault("eval_every", max(config.evaluation.ablation_demos // 10, 1))
    return config.replace(**merged)


def is_grid_variant(name: str) -> bool:
    return not name.startswith("default")


def rendered_check(cache, config: Config, placement: Placement, seed: int, phi: list[float]) -> dict:
    """Colour processing of rendered images against the projected perception, at one placement (cached).

    Renders the evaluation triangle and the first ``rendered_check_demos``
    demonstrations, compares the palm centroids with the projected ones, and
    scores the learned T on the triangle as seen through colour processing.
    """
    from replication.pipeline import Run
    from replication.value import observer_and_demonstrator_values

    def compute():
        learned = observer_and_demonstrator_values(Run(config, cache=cache))
        q_list, objects = demonstration_set(config, seed, learned, cache)
        n = config.evaluation.rendered_check_demos
        subset = q_list[:n] + [triangle(config)]
        rendered = perceive_frames(config, placement, subset, np.r_[objects[:n], -1], "rendered")
        projected = perceive_frames(config, placement, subset, np.r_[objects[:n], -1], "projected")
        both = rendered.visible & projected.visible
        diff = np.linalg.norm(rendered.observed[both] - projected.observed[both], axis=-1)
        tri = rendered.segment == len(subset) - 1
        w, h = config.scene.image_width, config.scene.image_height
        est = _pixels(apply_affine(np.asarray(phi), normalise(rendered.observed[tri], w, h)), w, h)
        obs_mdp = learned["observer"][0]
        score = score_triangle(config, obs_mdp, est, rendered.truth[tri], rendered.visible[tri])
        return {"frames": int(len(rendered.segment)), "compared": int(both.sum()),
                "visible_agree": float(np.mean(rendered.visible == projected.visible)),
                "max_px": float(diff.max()) if diff.size else float("nan"),
                "median_px": float(np.median(diff)) if diff.size else float("nan"),
                "p99_px": float(np.percentile(diff, 99)) if diff.size else float("nan"),
                "triangle_rendered": rendered.observed[tri], "triangle_estimate": est,
                "td_rms_cells_rendered": score["rms_cells"], "td_success_rendered": score["success"]}

    inputs = {"config": config.to_dict(), "placement": asdict(placement), "seed": seed, "phi": list(phi)}
    return cache.get_or_compute("rendered-check", inputs, _modules(), compute)


# --- sweeps over placements (Figs. 7-8) ------------------------------------------------------------------------

def parallel_offsets(config: Config) -> list[float]:
    """The parallel series' right offsets: ``evaluation.parallel_right``, from the first at which bodies clear."""
    from replication.sim.geometry import Scene

    offsets = []
    for right in config.evaluation.parallel_right:
        try:
            Scene(config.scene, Placement(0.0, config.evaluation.parallel_back, right), allow_self=False)
        except ValueError:
            continue
        offsets.append(float(right))
    return offsets


def sweep_placements(config: Config) -> list[tuple[str, Placement]]:
    """Both series of Figs. 7-8: parallel translation at the Fig. 5 back offset, and rotation around the table.

    Angle 0 is the observer in the demonstrator's own place: not physically
    possible (the bodies overlap), it is the control where T = I is right.
    """
    series = [("parallel", Placement(0.0, config.evaluation.parallel_back, r)) for r in parallel_offsets(config)]
    series += [("rotation", Placement(float(a))) for a in config.evaluation.angles]
    return series


def sweep_rows(config: Config, series: str, placement: Placement, result: dict) -> list[dict]:
    rows = []
    for method, score in result["scores"].items():
        rows.append({"series": series, "back_m": placement.back, "right_m": placement.right,
                     "angle_deg": placement.angle_deg, "seed": result["seed"], "method": method,
                     "rms_px": score["rms_px"], "rms_cells": score["rms_cells"], "max_cells": score["max_cells"],
                     "vertices_in_goal": score["vertices_in_goal"], "success": score["success"],
                     "visible_fraction": score["visible_fraction"],
                     "demos": result["demos"] if method == "td" else 0,
                     "td_steps": result["td_steps"] if method == "td" else 0,
                     "seconds": round(result["seconds"], 3) if method == "td" else 0.0})
    return rows


def run_sweep(cache, config: Config, jobs: int = 1):
    """Every placement of both series, every seed: the TD method and the baselines, as one table."""
    import pandas as pd

    placements = sweep_placements(config)
    specs = [(config, placement, seed, None, False) for _, placement in placements
             for seed in range(config.evaluation.seeds)]
    results = run_many(cache, specs, jobs=jobs, desc="sweep")
    rows = []
    labels = [(series, placement) for series, placement in placements for _ in range(config.evaluation.seeds)]
    for (series, placement), result in zip(labels, results, strict=True):
        rows += sweep_rows(config, series, placement, result)
    return pd.DataFrame(rows), results


def bootstrap_ci(values: np.ndarray, statistic, n: int, rng: np.random.Generator) -> tuple[float, float]:
    """Percentile bootstrap 95% interval of ``statistic`` over ``values`` (seeded, so it reproduces)."""
    values = np.asarray(values, float)
    if values.size == 0:
        return float("nan"), float("nan")
    draws = rng.integers(0, values.size, size=(n, values.size))
    stats = np.apply_along_axis(statistic, 1, values[draws])
    return float(np.nanpercentile(stats, 2.5)), float(np.nanpercentile(stats, 97.5))


def summarise_sweep(config: Config, table):
    """Per series, placement and method: success rate and median error, each with a bootstrap 95% interval."""
    import pandas as pd

    rng = stage_rng(config, "bootstrap")
    rows = []
    keys = ["series", "back_m", "right_m", "angle_deg", "method"]
    for key, group in table.groupby(keys, sort=False):
        success = group["success"].to_numpy(float)
        # an unseen triangle (NaN error) counts as failure and as an infinite error for the median
        errors = group["rms_cells"].fillna(np.inf).to_numpy(float)
        s_lo, s_hi = bootstrap_ci(success, np.mean, config.evaluation.bootstrap, rng)
        e_lo, e_hi = bootstrap_ci(errors, np.median, config.evaluation.bootstrap, rng)
        rows.append({**dict(zip(keys, key, strict=True)), "seeds": len(group), "success_rate": success.mean(),
                     "success_lo": s_lo, "success_hi": s_hi, "median_rms_cells": float(np.median(errors)),
                     "median_lo": e_lo, "median_hi": e_hi})
    return pd.DataFrame(rows)
