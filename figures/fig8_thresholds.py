"""Fig. 8 judged at every threshold: the TD method's success rate at each placement as a function of the threshold
on the RMS error and on the corners' RMS error relative to the triangle's size (decisions 15, 21).

One heat map per reading and measure: placements down (the paper's mark beside each), thresholds across, the
success rate over the seeds as colour. Marked on each row: the TD method's median (white dot), and the floors
of the oracle affine (the best affine on the triangle) and the region affine (the best affine the demonstrations
could teach); the vertical line is the chosen threshold. Draws on ``threshold_curve.csv``.
"""

import numpy as np
import pandas as pd
from style import METHOD_COLOURS, SMALL, WIDTH, legend_outside, plt, standalone

from replication.studies.claims import paper_limits
from replication.studies.stats import PLACEMENT_KEYS, seeds_text
from replication.studies.thresholds import MEASURE_TEXT

SCRIPT = "figures/fig8_thresholds.py"
SECTION = "sweeps"
NEEDS = ("threshold-tables", "sweep-summary", "write-thresholds")
FLOORS = {"td": ("o", "white", "TD median"), "oracle_affine": ("|", METHOD_COLOURS["oracle_affine"], "oracle affine"),
          "region_affine": ("|", METHOD_COLOURS["region_affine"], "region affine")}
MEDIAN = {"rms_cells": "median_rms_cells", "relative_corner_rms": "median_relative_corner_rms"}


def _row_label(row, limits) -> str:
    where = f"{row.right_m:g} m" if row.series == "parallel" else f"{row.angle_deg:g} deg"
    mark = "o" if limits.mark(row.series, row.right_m, row.angle_deg) == "success" else "x"
    return f"{row.series[:3]}. {where} [{mark}]"


def make(ctx):
    config = ctx.config
    tables, summary = ctx.result("threshold-tables"), ctx.result("sweep-summary")
    curve = tables.curve
    readings = list(dict.fromkeys(curve.reading))
    measures = list(MEASURE_TEXT)
    placements = curve[(curve.reading == readings[0]) & (curve.measure == measures[0])].drop_duplicates(PLACEMENT_KEYS)
    is_control = (placements.series == "rotation") & (placements.angle_deg == 0)
    placements = pd.concat([placements[~is_control], placements[is_control]], ignore_index=True)
    fig, axes = plt.subplots(len(readings), len(measures), figsize=(WIDTH * 1.3, WIDTH * 0.55 * len(readings) + 1.0),
                             squeeze=False, layout="constrained")
    image = None
    for r, reading in enumerate(readings):
        for c, measure in enumerate(measures):
            ax = axes[r, c]
            here = curve[(curve.reading == reading) & (curve.measure == measure)]
            xs = np.unique(here.threshold)
            rate = np.full((len(placements), len(xs)), np.nan)
            for i, p in placements.iterrows():
                row = here[(here.series == p.series) & np.isclose(here.right_m, p.right_m)
                           & np.isclose(here.angle_deg, p.angle_deg) & np.isclose(here.back_m, p.back_m)]
                rate[i, np.searchsorted(xs, row.threshold)] = row.success_rate
                medians = summary[(summary.reading == reading) & (summary.series == p.series)
                                  & np.isclose(summary.right_m, p.right_m) & np.isclose(summary.angle_deg, p.angle_deg)
                                  & np.isclose(summary.back_m, p.back_m)].set_index("method")[MEDIAN[measure]]
                outside = {}  # edge -> the values beyond it, drawn hollow on that edge and written beside it
                for method, (marker, colour, label) in FLOORS.items():
                    value = medians.get(method, np.nan)
                    if not np.isfinite(value):
                        continue
                    inside = xs[0] <= value <= xs[-1]
                    edge = int(value > xs[-1])
                    if inside:
                        ax.plot(value, i, marker, color=colour, mec="black" if marker == "o" else colour, ms=4,
                                mew=1.4 if marker == "|" else 0.6, label=label if i == 0 else None)
                    else:  # a hollow head on the edge, pointing to where the value lies
                        ax.plot(xs[-edge], i, ">" if edge else "<", mfc="none", ms=5, mew=1.1, clip_on=False,
                                zorder=3, mec="black" if marker == "o" else colour)
                    if not inside:
                        outside.setdefault(edge, []).append(f"{label.split()[0]} {value:.3g}")
                for edge, words in outside.items():
                    ax.annotate(", ".join(words), (xs[-edge], i), xytext=(-6 if edge else 6, 0),
                                textcoords="offset points", ha="right" if edge else "left", va="center",
                                fontsize=SMALL, bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none",
                                                      "alpha": 0.85})
            image = ax.pcolormesh(xs, np.arange(len(placements)), rate, vmin=0, vmax=1, cmap="RdYlGn",
                                  shading="nearest", edgecolors="none", rasterized=True)
            if measure == "rms_cells":
                ax.axvline(config.evaluation.success_rms_cells, color="black", lw=1, ls="--", label="chosen threshold")
            ax.set_yticks(np.arange(len(placements)), [_row_label(p, paper_limits(config)) for p in placements.itertuples()], fontsize=SMALL)
            ax.set_ylim(len(placements) - 0.5, -0.5)
            name, unit = MEASURE_TEXT[measure]
            ax.set_xlabel(f"{name}" + (f" [{unit}]" if unit else " [corner RMS / triangle radius]"), fontsize=SMALL)
            ax.set_title(f"({'abcdefgh'[r * len(measures) + c]}) {reading} reading", fontsize=8)
    # every marker's kind once, below the panels; a hollow marker on an edge is a median beyond the range
    for marker, colour, label in FLOORS.values():
        axes[0, 0].plot([], [], marker, color=colour, mec="black" if marker == "o" else colour, ms=4, ls="none",
                        label=label if label not in axes[0, 0].get_legend_handles_labels()[1] else None)
    legend_outside(fig, [axes[0, 0]], ncol=4)
    fig.colorbar(image, ax=axes, label="success rate over the seeds", shrink=0.5)
    ctx.out.figure(fig, "fig8_thresholds", section=SECTION, script=SCRIPT, tables=("threshold_curve", "sweep_summary"),
                   seeds=seeds_text(config.evaluation.seed_range, "per placement"), caption=(
        "Success against threshold: the TD method's success rate over the seeds at each placement (rows; the paper's "
        "mark in brackets, o success, x failure) as the threshold on the triangle's RMS error (left) or on its "
        "corners' RMS error relative to the true triangle's RMS radius (right) varies, every corner in its goal and "
        "the area ratio in [{{ config.evaluation.area_ratio_range[0] | fmt('g') }}, {{ "
        "config.evaluation.area_ratio_range[1] | fmt('g') }}] held. Dashed: the chosen threshold ({{ "
        "config.evaluation.success_rms_cells | fmt('g') }} cell, decision 15); white dots: the TD method's median; "
        "bars: the "
        "medians of the oracle affine (the best affine map on the triangle: no affine map does better on it) and of "
        "the region affine (the least-squares affine of the demonstrations' true correspondences: what they could "
        "teach an affine map). A median beyond the range of thresholds is drawn as a hollow head on the edge it lies "
        "beyond, pointing outwards, its value written beside it. The control (rotation 0) is the last row."),
                   alt="The TD method's success rate at every placement as the error threshold varies, for each "
                       "reading; at the chosen threshold of {{ config.evaluation.success_rms_cells | fmt('g') }} cell"
                       "{% if plain %} it succeeds at {{ plain.geometric[0] }} of the {{ plain.geometric[1] }} "
                       "placements where the paper claims success ({{ plain.reading }} reading){% endif %}.")
    plt.close(fig)


if __name__ == "__main__":
    standalone(make)
