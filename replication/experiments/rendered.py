"""The paper's perception checked where learning used its analytic twin (Sec. III-A; decision in the report).

At a placement, the first ``evaluation.rendered_check_demos`` demonstrations
and the evaluation triangle are rendered and colour-processed, the palm
centroids are compared with the projected ones, and the learned T is scored
on the triangle as colour processing sees it.
"""

from __future__ import annotations

import time

import numpy as np

from replication.config import Config
from replication.experiments.metrics import score_triangle
from replication.experiments.results import RenderedCheck, RenderedCheckSpec
from replication.model.demonstrations import DemonstrationSet, triangle
from replication.model.perception import perceive_frames
from replication.model.value import Values
from replication.model.view import apply_affine


def rendered_check(config: Config, values: Values, demos: DemonstrationSet, spec: RenderedCheckSpec) -> RenderedCheck:
    """Rendered colour processing against the projected perception over the same frames, and the learned T on it."""
    subset = demos.head(config.evaluation.rendered_check_demos).then(
        DemonstrationSet.from_paths([triangle(config)], [-1]))
    start = time.perf_counter()
    rendered = perceive_frames(config, spec.placement, subset, "rendered")
    render_seconds = time.perf_counter() - start
    projected = perceive_frames(config, spec.placement, subset, "projected")
    both = rendered.visible & projected.visible
    diff = np.linalg.norm(rendered.observed[both] - projected.observed[both], axis=-1)
    tri = rendered.segment == len(subset) - 1
    estimate = apply_affine(np.asarray(spec.phi_px), rendered.observed[tri])
    score = score_triangle(config, values.observer.mdp, estimate, rendered.truth[tri], rendered.visible[tri])
    nan = float("nan")
    return RenderedCheck(
        frames=int(len(rendered.q)), compared=int(both.sum()),
        visible_agree=float(np.mean(rendered.visible == projected.visible)),
        max_px=float(diff.max()) if diff.size else nan, median_px=float(np.median(diff)) if diff.size else nan,
        p99_px=float(np.percentile(diff, 99)) if diff.size else nan,
        triangle_rendered=rendered.observed[tri], triangle_estimate=estimate,
        td_rms_cells_rendered=score.rms_cells, td_success_rendered=score.success, render_seconds=render_seconds)
