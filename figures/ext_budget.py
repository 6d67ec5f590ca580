"""Beyond the paper: why Fig. 8's crosses fall where they fall (decisions 19, 20).

Visibility: the derivation of the footnote-3 view and what it watches at every placement. The error budget at
every sweep placement, under both views of the default reading: the median triangle error of the oracle affine
(the model class at its best), the region affine (what the demonstrations can teach), J's minimiser (the
objective's bias) and the learned T. The traps: J along the straight segments from the learned T
to the region affine and to the oracle. Draws on ``error_budget_summary.csv`` and ``budget_segments.csv``.
"""

import numpy as np
from style import METHOD_COLOURS, WIDTH, finite_runs, legend_outside, log_axis, plt, standalone

from replication.studies.budget import PART_LEGEND, TRAPS, trap_curves
from replication.studies.stats import seeds_text

SCRIPT = "figures/ext_budget.py"
SECTION = "budget"
NEEDS = ("budget-tables", "write-budget")
FINDINGS = ("findings-budget",)
PART_STYLE = {"oracle_affine": (METHOD_COLOURS["oracle_affine"], "-"), "region_affine": (METHOD_COLOURS["region_affine"], "-"),
              "minimiser": ("#000000", "--"), "minimiser_from_learned": ("#7f7f7f", ":"),
              "minimiser_from_region": ("#bcbd22", ":"), "learned": (METHOD_COLOURS["td"], "-")}
#: The floor of the budget's log axis [cells]: the control's oracle fits are exact to rounding, drawn on it.
FLOOR = 0.05
SERIES = (("parallel", "right_m", "right offset [m]"), ("rotation", "angle_deg", "angle around the table [deg]"))


def _budget_figure(ctx, summary, seeds):
    readings = list(dict.fromkeys(summary.reading))
    top = 1.5 * float(np.nanmax(summary[[f"{part}_rms_cells" for part in PART_STYLE]].to_numpy(float)))
    fig, axes = plt.subplots(len(readings), 2, figsize=(WIDTH * 1.3, WIDTH * 0.42 * len(readings) + 0.9),
                             squeeze=False, sharey=True, layout="constrained")
    for r, reading in enumerate(readings):
        for c, (series, x, xlabel) in enumerate(SERIES):
            ax = axes[r, c]
            rows = summary[(summary.reading == reading) & (summary.series == series)].sort_values(x)
            for part, (colour, style) in PART_STYLE.items():
                label = PART_LEGEND[part]
                values = rows[f"{part}_rms_cells"].to_numpy(float)
                above = np.where(values >= FLOOR, values, np.nan)  # joined by lines: real values
                for i, (xs, ys) in enumerate(finite_runs(rows[x], above)):
                    ax.plot(xs, ys, style, marker="o", ms=3, color=colour, label=None if i else label)
                below = np.isfinite(values) & (values < FLOOR)  # exact fits: hollow on the floor, not joined
                if below.any():
                    xs = rows[x].to_numpy(float)[below]
                    ax.plot(xs, np.full_like(xs, FLOOR), "o", ms=4, mfc="white",
                            mec=colour, mew=1, ls="none", clip_on=False, zorder=3,
                            label=None if np.isfinite(above).any() else label)
            log_axis(ax)
            ax.set_ylim(FLOOR, top)
            ax.set_xlabel(xlabel)
            ax.set_ylabel("median RMS error [cells]")
            ax.set_title(f"({'abcd'[2 * r + c]}) {reading}: {series}", fontsize=8)
    legend_outside(fig)
    ctx.out.figure(fig, "error_budget", section=SECTION, script=SCRIPT, tables=("error_budget_summary",),
                   seeds=seeds, caption=(
        "The error budget (decision 20) at every sweep placement, under the default reading with the wide view and "
        "with the footnote-3 view: the median triangle error, over the seeds, of the oracle affine (the best affine "
        "map on the triangle: the model class at its best), the region affine (the least-squares affine of the "
        "demonstrations' true correspondences: what they can teach an affine map), J's minimiser (the lower-J end of "
        "two searches, from the learned T and from the region affine, each drawn too: the objective's bias), and the "
        "learned T (the learning's gap). Values under {{ floor | fmt('g') }} cell (exact fits) are drawn hollow on the floor, not joined to the line; "
        "placements where the triangle is not watched have no point."), values={"floor": FLOOR},
                   alt="The error budget at every sweep placement, for each view of the default reading: the errors "
                       "of the best affine map, the demonstrations' affine, J's minimiser and the learned T; "
                       "{% for r in f.budget.budget.readings %}{{ r.reading }}: the largest step is "
                       "{% for d in r.dominant %}{{ d.words }} at {{ d.placements | length }}{{ ', ' if not loop.last }}"
                       "{% endfor %} of {{ r.judged }} placements{{ '; ' if not loop.last }}{% endfor %}.")
    plt.close(fig)


def _segments_figure(ctx, segments, seeds):
    curves = trap_curves(segments)
    angles = list(dict.fromkeys(angle for segment in curves.values() for angle in segment))
    fig, axes = plt.subplots(1, 2, figsize=(WIDTH * 1.3, WIDTH * 0.4 + 0.5), sharey=True, layout="constrained")
    cmap = plt.get_cmap("viridis")
    for ax, segment in zip(axes, ("learned to region", "learned to oracle"), strict=True):
        for i, angle in enumerate(angles):
            relative = curves[segment][angle]
            ax.plot(relative.index, relative.to_numpy(), color=cmap(i / max(len(angles) - 1, 1)), lw=1.2,
                    label=f"{angle:g} deg")
        ax.axhline(1.0, color="#999999", lw=0.6, ls=":")
        ax.set_xlabel(f"along the segment, {segment.replace('learned', 'learned T')} (0 to 1)")
        ax.set_title(segment.replace("learned", "learned T"), fontsize=8)
    axes[0].set_ylabel("J / J(learned T), median")
    legend_outside(fig, [axes[0]], ncol=6)
    ctx.out.figure(fig, "budget_segments", section=SECTION, script=SCRIPT, tables=("budget_segments",), seeds=seeds,
                   caption=(
        "The traps: J along the straight segments (in the affine's parameters, pixels) from the learned T to the "
        "region affine (left) and to the oracle affine (right), relative to J at the learned T, median over the "
        "seeds, default reading, at the rotations where the learned error stays high ({{ traps[0] }}) and where "
        "the learned triangles flatten ({{ traps[1] }}). A curve that rises above 1 before it falls is a "
        "barrier between the learned T and the segment's end."), values={"traps": list(TRAPS)},
                   alt="J along straight segments from the learned T to the demonstrations' affine and to the best "
                       "affine, at the trapped rotations; {% for t in f.budget.budget.traps %}at {{ t.name }} the learned T "
                       "ends {{ t.learned_rms | fmt('.1f') }} cells from the truth{{ '; ' if not loop.last }}"
                       "{% endfor %}.")
    plt.close(fig)


def make(ctx):
    config = ctx.config
    budget = ctx.result("budget-tables")
    seeds = seeds_text(config.evaluation.seed_range, "per placement")
    _budget_figure(ctx, budget.summary, seeds)
    _segments_figure(ctx, budget.segments, seeds)

if __name__ == "__main__":
    standalone(make)
