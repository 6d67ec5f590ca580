"""Figs. 7 and 8: view estimation over the parallel and the rotation series (Sec. III-B).

Fig. 7: for every placement, the final trajectories of the median seed
(observation red, estimation green, imitation blue).  Fig. 8: success
(circle) or failure (cross) per placement under both criteria of the claims
(geometric, decisions 15 and 21; imitation, decision 22) beside the paper's
marks, the error against offset and angle for the TD method and the
baselines with bootstrap 95% bands, and imitation success with exact 95%
intervals.  Draws on ``sweep.csv``, ``sweep_summary.csv``, ``imitation.csv.gz``
and ``imitation_summary.csv``.
"""

import numpy as np
from matplotlib.patches import Rectangle
from style import (
    ESTIMATION,
    IMITATION,
    METHOD_COLOURS,
    METHOD_MARKERS,
    OBSERVATION,
    READING_STYLE,
    READING_SUFFIX,
    WIDTH,
    finite_runs,
    image_axes,
    plt,
    standalone,
)

from replication.experiments.results import METHODS
from replication.studies.claims import SUCCESS_RATE, criteria_text, limits_text, paper_limits
from replication.studies.stats import median_run, seeds_text
from replication.studies.sweeps import placement_label

SCRIPT = "figures/fig7_8_sweeps.py"
SECTION = "sweeps"
NEEDS = ("sweep", "sweep-summary", "imitation-tables", "write-sweeps", "write-imitation")
FINDINGS = ("findings-sweeps",)


def _trajectories(ctx, sweep, reading: str, seeds: range):
    """Fig. 7 for one reading: the median seed's final trajectories at every placement, in image pixels."""
    config = ctx.config
    placements, by_placement = sweep.placements, sweep.runs[reading]
    cols = 5
    rows = int(np.ceil(len(placements) / cols))
    w, h = config.scene.image_width, config.scene.image_height
    fig, axes = plt.subplots(rows, cols, figsize=(WIDTH * 1.4, WIDTH * 0.24 * rows + 0.5), squeeze=False,
                             sharex=True, sharey=True)
    for index, (ax, (series, placement), group) in enumerate(zip(axes.ravel(), placements, by_placement,
                                                                 strict=False)):
        pick = median_run(group)
        tri = pick.triangle
        seen = tri.visible
        ax.add_patch(Rectangle((0, 0), w, h, fill=False, ec="#888888", lw=0.8))
        ax.plot(*tri.observed[seen].T, color=OBSERVATION, lw=1, label="observation")
        ax.plot(*tri.estimates["td"][seen].T, color=ESTIMATION, lw=1, label="estimation")
        ax.plot(*tri.truth.T, color=IMITATION, lw=1, label="imitation (true self view)")
        image_axes(ax, w, h)
        ax.set_xticks([0, w // 2, w])
        ax.set_yticks([0, h // 2, h])
        if index % cols:
            ax.set_ylabel("")
        if index < len(placements) - cols:
            ax.set_xlabel("")
        else:  # the lowest panel of its column: shared ticks are hidden on every panel above another
            ax.xaxis.set_tick_params(labelbottom=True)
        score = pick.scores["td"]
        ax.set_title(f"{series[:3]}. {placement_label(series, placement)}, seed {pick.spec.seed}: "
                     f"{score.rms_cells:.1f} cells", fontsize=7)
    for ax in axes.ravel()[len(placements):]:
        ax.axis("off")
    handles, labels = axes.ravel()[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    suffix = READING_SUFFIX[reading]
    ctx.out.figure(fig, f"fig7_trajectories{suffix}", section=SECTION, script=SCRIPT, tables=("sweep",),
                   seeds="the median of " + seeds_text(seeds, "at each placement, named in its title"),
                   values={"reading": reading},
                   caption="Fig. 7 regenerated, {{ reading }} reading: final trajectories at every placement, in the "
                           "observer's {{ config.scene.image_width }} x {{ config.scene.image_height }} px image "
                           "frame (grey box). Red: observation; green: estimation; blue: imitation (the true view of "
                           "self).",
                   alt="The observed, estimated and true triangles at every placement, {{ reading }} reading; the median seed's error ranges from {{ f.sweeps.drawn[reading] | map(attribute="
                       "'rms') | min | fmt('.1f') }} to {{ f.sweeps.drawn[reading] | map(attribute='rms') | max | "
                       "fmt('.1f') }} cells.")
    plt.close(fig)


def make(ctx):
    config = ctx.config
    sweep, summary, imitation = ctx.result("sweep"), ctx.result("sweep-summary"), ctx.result("imitation-tables")
    seeds = config.evaluation.seed_range
    for reading in sweep.runs:
        _trajectories(ctx, sweep, reading, seeds)
    readings = list(sweep.runs)
    fig = _fig8(config, summary, imitation.summary, readings)
    episodes = int(imitation.summary.episodes.max()) if len(imitation.summary) else 0
    ctx.out.figure(fig, "fig8_success", section=SECTION, script=SCRIPT,
                   tables=("sweep_summary", "sweep_summary_td", "imitation_summary"),
                   seeds=seeds_text(seeds, "per placement"),
                   values={"readings": readings, "episodes": episodes, "limits": limits_text(paper_limits(config)), "criteria": criteria_text(config, html=False), "floor": LOG_FLOOR,
                           "styles": [(reading, LINE_WORDS[READING_STYLE[reading]]) for reading in readings]},
                   caption="Fig. 8 regenerated, under both criteria and for the {{ readings | join(' and the ') }} "
                           "reading{{ 's' if readings | length > 1 }}. (a, b) A circle where a placement succeeds, a "
                           "cross where it fails; the top row is the paper's claim: {{ limits }} {{ criteria }} Each mark is "
                           "annotated with its success rate, over the seeds or, by imitation, over {{ episodes }} "
                           "episodes. (c, d) "
                           "Median RMS error over the seeds, with bootstrap 95% bands, of the TD method ({% for r, w in "
                           "styles %}{{ w }}: {{ r }}{{ '; ' if not loop.last }}{% endfor %}) and of the baselines "
                           "({{ readings[0] }} reading), each method with its own marker; a value under {{ floor | "
                           "fmt('g') }} cell (a map exact up to rounding) is drawn hollow on the floor, as no zero "
                           "can be drawn on a log axis; dotted, the success bound. (e, f) Imitation success "
                           "with exact 95% intervals for the learned T and the identity and oracle maps; dotted, the "
                           "bound of decision 22. Perception: {{ config.perception.mode }}.",
                   alt="Success or failure at each placement beside the paper's marks, with the triangle errors and "
                       "imitation success; {% if plain %}under the {{ plain.reading }} reading the TD estimate "
                       "succeeds geometrically at {{ plain.geometric[0] }} of the {{ plain.geometric[1] }} placements "
                       "that test can judge where the paper claims success, and by imitation at "
                       "{{ plain.imitation[0] }} of the {{ plain.imitation[1] }} it can judge.{% endif %}")
    plt.close(fig)


#: The floor of Fig. 8's log axis of errors [cells]; smaller values are drawn on it.
LOG_FLOOR = 0.05
#: Matplotlib's line styles, in words for the captions.
LINE_WORDS = {"-": "solid", "--": "dashed", ":": "dotted"}
SERIES = (("parallel", "right_m", "right offset [m]"), ("rotation", "angle_deg", "angle around the table [deg]"))
IMITATION_STYLE = {"learned": ("learned T", "td"), "identity": ("identity", "identity"),
                   "oracle_affine": ("oracle affine", "oracle_affine"),
                   "oracle_homography": ("oracle homography", "oracle_homography")}


def _marks(ax, levels, sub, imi, placements, xname, limits) -> None:
    """(a, b): a circle or a cross per placement and row, its success rate just above it."""
    for level, (_, reading, criterion) in enumerate(levels):
        if reading is None:
            marks = [(row[xname], limits.mark(row.series, row.right_m, row.angle_deg) == "success", "")
                     for _, row in placements.iterrows()]
        elif criterion == "geometric":
            rows = sub[(sub.method == "td") & (sub.reading == reading)]
            marks = [(row[xname], row.success_rate >= SUCCESS_RATE, f"{row.success_rate:.0%}")
                     for _, row in rows.iterrows()]
        else:
            rows = imi[(imi["map"] == "learned") & (imi.reading == reading)]
            marks = [(row[xname], bool(row.criterion_met), f"{row.success_rate:.0%}") for _, row in rows.iterrows()]
        for x, good, text in marks:
            ax.plot(x, -level, "o" if good else "x", ms=6, mfc="none", mec="black", mew=1.1)
            if text:
                ax.annotate(text, (x, -level), xytext=(0, 4.5), textcoords="offset points", ha="center",
                            fontsize=4.8, color="#444444")
    ax.set_yticks(-np.arange(len(levels)), [name for name, _, _ in levels], fontsize=6.5)
    ax.set_ylim(-len(levels) + 0.5, 0.6)


def _errors(ax, config, sub, readings, xname) -> None:
    """(c, d): median error per method on a log axis; values under LOG_FLOOR (none is ever plotted below it) are
    drawn hollow on the floor."""
    top = LOG_FLOOR
    for method in METHODS:
        for reading in (readings if method == "td" else readings[:1]):
            m = sub[(sub.method == method) & (sub.reading == reading)].sort_values(xname)
            x, y = m[xname].to_numpy(float), m.median_rms_cells.to_numpy(float)
            lo, hi = m.median_lo.to_numpy(float), m.median_hi.to_numpy(float)
            label = method.replace("_", " ") + (f" ({reading})" if method == "td" else "")
            colour, marker = METHOD_COLOURS[method], METHOD_MARKERS[method]
            above = np.isfinite(y) & (y >= LOG_FLOOR)
            below = np.isfinite(y) & (y < LOG_FLOOR)
            if above.any():
                for i, (xs, ys) in enumerate(finite_runs(x, np.where(above, y, np.nan))):
                    ax.plot(xs, ys, READING_STYLE[reading], marker=marker, ms=3.5, color=colour, lw=1.1,
                            label=None if i else label)
                band = above & np.isfinite(lo) & np.isfinite(hi)
                for xs, low, high in finite_runs(x, np.where(band, lo, np.nan), np.where(band, hi, np.nan)):
                    ax.fill_between(xs, np.maximum(low, LOG_FLOOR), np.maximum(high, LOG_FLOOR), color=colour,
                                    alpha=0.12, lw=0)
                top = max(top, float(np.nanmax(np.where(band, hi, y)[above])))
            if below.any():
                ax.plot(x[below], np.full(len(x[below]), LOG_FLOOR), marker, ms=4, mfc="white", mec=colour,
                        mew=1, ls="none", clip_on=False, zorder=3,
                        label=None if above.any() else label + f" (< {LOG_FLOOR:g})")
    ax.axhline(config.evaluation.success_rms_cells, color="black", ls=":", lw=0.8)
    ax.set_yscale("log")
    ax.set_ylim(LOG_FLOOR, top * 10 ** 1.2)  # headroom above the data for the legend
    ax.set_ylabel("median RMS error [cells]")
    ax.legend(fontsize=5.3, ncol=3, loc="upper left", handlelength=2.6, columnspacing=1.0)


def _imitation(ax, config, imi, readings, xname) -> None:
    """(e, f): imitation success with its exact interval per map; the legend sits under 0, where no rate falls."""
    for name, (title, method) in IMITATION_STYLE.items():
        for reading in (readings if name == "learned" else readings[:1]):
            m = imi[(imi["map"] == name) & (imi.reading == reading)].sort_values(xname)
            if m.empty:
                continue
            ax.errorbar(m[xname], m.success_rate, yerr=[m.success_rate - m.success_lo, m.success_hi - m.success_rate],
                        color=METHOD_COLOURS[method], ls=READING_STYLE[reading], marker=METHOD_MARKERS[method], ms=3.5,
                        capsize=1.5, lw=1, label=title + (f" ({reading})" if name == "learned" else ""))
    ax.axhline(config.evaluation.imitation_bound, color="black", ls=":", lw=0.8)
    ax.axhline(0, color="#bbbbbb", lw=0.6)
    ax.set_ylim(-0.45, 1.04)
    ax.set_yticks(np.linspace(0, 1, 6))
    ax.set_ylabel("imitation success")
    ax.legend(fontsize=5.3, ncol=3, loc="lower left", handlelength=2.6, columnspacing=1.0)


def _fig8(config, summary, imitation, readings):
    """Fig. 8: the marks under both criteria beside the paper's, the errors, and imitation success."""
    back = f"{config.evaluation.parallel_back:g} m back"
    fig, axes = plt.subplots(3, 2, figsize=(WIDTH * 1.3, WIDTH * 1.45), gridspec_kw={"height_ratios": [1.9, 2, 1.9]})
    levels = [("the paper", None, None)] + [(f"{reading}, {criterion}", reading, criterion)
                                            for reading in readings for criterion in ("geometric", "imitation")]
    for column, (series, xname, xlabel) in enumerate(SERIES):
        xlabel = xlabel + (f" ({back})" if series == "parallel" else "")
        sub, imi = summary[summary.series == series], imitation[imitation.series == series]
        placements = sub[(sub.method == "td") & (sub.reading == readings[0])]
        _marks(axes[0, column], levels, sub, imi, placements, xname, paper_limits(config))
        _errors(axes[1, column], config, sub, readings, xname)
        _imitation(axes[2, column], config, imi, readings, xname)
        for row, title in enumerate(("success (circle) or failure (cross)", "triangle error", "imitation")):
            ax = axes[row, column]
            ax.set_xlabel(xlabel)
            ax.set_title(f"({'abcdef'[2 * row + column]}) {series}: {title}")
    fig.tight_layout()
    return fig


if __name__ == "__main__":
    standalone(make)
