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
    SMALL,
    WIDTH,
    finite_runs,
    image_axes,
    legend_outside,
    log_axis,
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
        error = f"{score.rms_cells:.1f} cells" if np.isfinite(score.rms_cells) else "triangle unseen"
        ax.set_title(f"{series[:3]}. {placement_label(series, placement)}, seed {pick.spec.seed}: {error}",
                     fontsize=SMALL)
    for ax in axes.ravel()[len(placements):]:
        ax.axis("off")
    handles, labels = axes.ravel()[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    suffix = READING_SUFFIX[reading]
    ctx.out.figure(fig, f"fig7_trajectories{suffix}", section=SECTION, script=SCRIPT, tables=("sweep",),
                   seeds="the median of " + seeds_text(seeds, "at each placement, named in its title"),
                   values={"reading": reading},
                   caption="{{ reading | capitalize }} reading: the median seed's estimated triangle ends "
                           "{{ f.sweeps.drawn[reading] | map(attribute='rms') | select('finite') | min | fmt('.1f') }} "
                           "to {{ f.sweeps.drawn[reading] | map(attribute='rms') | select('finite') | max | fmt('.1f') }}"
                           " cells from the true one across the placements{% if f.sweeps.drawn[reading] | map("
                           "attribute='rms') | reject('finite') | list %}, and the triangle is unseen at {{ "
                           "f.sweeps.drawn[reading] | map(attribute='rms') | reject('finite') | list | length }}{% endif "
                           "%}. Final trajectories at every placement, in the observer's {{ config.scene.image_width }} x {{ config.scene.image_height }} px image "
                           "frame (grey box). Red: observation; green: estimation; blue: imitation (the true view of "
                           "self).",
                   alt="The observed, estimated and true triangles at every placement, {{ reading }} reading; the median seed's error ranges from {{ f.sweeps.drawn[reading] | map(attribute="
                       "'rms') | select('finite') | min | fmt('.1f') }} to {{ f.sweeps.drawn[reading] | "
                       "map(attribute='rms') | select('finite') | max | fmt('.1f') }} cells.")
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
                   caption="{% if plain %}Under the {{ plain.reading }} reading, where the paper claims success, "
                           "the TD estimate succeeds geometrically at {{ plain.geometric[0] }} of the {{ "
                           "plain.geometric[1] }} placements that criterion can judge and by imitation at {{ "
                           "plain.imitation[0] }} of the {{ plain.imitation[1] }} it can judge. {% endif %}Fig. 8 "
                           "under both criteria and for the {{ readings | join(', the ') }} reading{{ 's' if readings "
                           "| length > 1 }}. (a, b) A circle where a placement succeeds, a "
                           "cross where it fails; the top row is the paper's claim: {{ limits }} {{ criteria }} Each mark is "
                           "annotated with its success rate in percent, over the seeds or, by imitation, over {{ episodes }} "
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
    fig = _marks_figure(config, summary, imitation.summary, readings)
    ctx.out.figure(fig, "fig8_marks", section=SECTION, script=SCRIPT, tables=("sweep_summary", "imitation_summary"),
                   seeds=seeds_text(seeds, "per placement"), caption="Fig. 8 (a, b), small: circle success, cross "
                   "failure, the paper's marks on top.",
                   alt="Fig. 8 (a, b): success (circle) or failure (cross) at each placement, the paper's marks on "
                       "top, then each reading under both criteria.")
    plt.close(fig)


#: The floor of Fig. 8's log axis of errors [cells]; smaller values are drawn on it.
LOG_FLOOR = 0.05
#: Matplotlib's line styles, in words for the captions.
LINE_WORDS = {"-": "solid", "--": "dashed", ":": "dotted"}
SERIES = (("parallel", "right_m", "right offset [m]"), ("rotation", "angle_deg", "angle around the table [deg]"))
IMITATION_STYLE = {"learned": ("learned T", "td"), "identity": ("identity", "identity"),
                   "oracle_affine": ("oracle affine", "oracle_affine"),
                   "oracle_homography": ("oracle homography", "oracle_homography")}


def _marks(ax, levels, sub, imi, placements, xname, limits, rates: bool = True, labels: bool = True) -> None:
    """(a, b): a circle or a cross per placement and row, with ``rates`` its success rate [%] just above it."""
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
            ax.plot(x, -level, "o" if good else "x", ms=5, mfc="none", mec="black", mew=1.1)
            if text and rates:
                ax.annotate(text.rstrip("%"), (x, -level), xytext=(0, 4), textcoords="offset points", ha="center",
                            fontsize=SMALL, color="#444444")
    ax.set_yticks(-np.arange(len(levels)), [name for name, _, _ in levels] if labels else [])
    ax.set_ylim(-len(levels) + 0.5, 0.75 if rates else 0.5)


def _errors(ax, config, sub, readings, xname) -> None:
    """(c, d): median error per method on a log axis; values under LOG_FLOOR (none is ever plotted below it) are
    drawn hollow on the floor."""
    top = LOG_FLOOR
    for method in METHODS:
        for reading in (readings if method == "td" else readings[:1]):
            m = sub[(sub.method == method) & (sub.reading == reading)].sort_values(xname)
            x, y = m[xname].to_numpy(float), m.median_rms_cells.to_numpy(float)
            lo, hi = m.median_lo.to_numpy(float), m.median_hi.to_numpy(float)
            label = _label(method, reading)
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
    log_axis(ax)
    ax.set_ylim(LOG_FLOOR, top * 1.5)
    ax.set_ylabel("median RMS error [cells]")


def _label(method: str, reading: str) -> str:
    """A method's name in the legend that (c-f) share: the TD method's with its reading."""
    return "learned T (TD, " + reading + ")" if method == "td" else method.replace("_", " ")


def _imitation(ax, config, imi, readings, xname) -> None:
    """(e, f): imitation success with its exact interval per map."""
    for name, (_, method) in IMITATION_STYLE.items():
        for reading in (readings if name == "learned" else readings[:1]):
            m = imi[(imi["map"] == name) & (imi.reading == reading)].sort_values(xname)
            if m.empty:
                continue
            ax.errorbar(m[xname], m.success_rate, yerr=[m.success_rate - m.success_lo, m.success_hi - m.success_rate],
                        color=METHOD_COLOURS[method], ls=READING_STYLE[reading], marker=METHOD_MARKERS[method], ms=3.5,
                        capsize=1.5, lw=1, label=_label(method, reading))
    ax.axhline(config.evaluation.imitation_bound, color="black", ls=":", lw=0.8)
    ax.axhline(0, color="#bbbbbb", lw=0.6)
    ax.set_ylim(-0.04, 1.04)
    ax.set_yticks(np.linspace(0, 1, 6))
    ax.set_ylabel("imitation success")


def _levels(readings):
    return [("the paper", None, None)] + [(f"{reading}, {criterion}", reading, criterion)
                                          for reading in readings for criterion in ("geometric", "imitation")]


def _fig8(config, summary, imitation, readings):
    """Fig. 8: the marks under both criteria beside the paper's, the errors, and imitation success; one legend for
    (c-f), below the panels."""
    back = f"{config.evaluation.parallel_back:g} m back"
    fig, axes = plt.subplots(3, 2, figsize=(WIDTH * 1.45, WIDTH * 1.55), layout="constrained",
                             gridspec_kw={"height_ratios": [1.9, 2, 1.9]})
    levels = _levels(readings)
    for column, (series, xname, xlabel) in enumerate(SERIES):
        xlabel = xlabel + (f" ({back})" if series == "parallel" else "")
        sub, imi = summary[summary.series == series], imitation[imitation.series == series]
        placements = sub[(sub.method == "td") & (sub.reading == readings[0])]
        _marks(axes[0, column], levels, sub, imi, placements, xname, paper_limits(config), labels=column == 0)
        _errors(axes[1, column], config, sub, readings, xname)
        _imitation(axes[2, column], config, imi, readings, xname)
        for row, title in enumerate(("success (o) or failure (x)", "triangle error", "imitation")):
            ax = axes[row, column]
            ax.set_xlabel(xlabel)
            ax.set_title(f"({'abcdef'[2 * row + column]}) {series}: {title}")
    legend_outside(fig, list(axes[1:].ravel()), ncol=3)
    return fig


def _marks_figure(config, summary, imitation, readings):
    """Fig. 8 (a, b) alone and small, for the top of the report: the marks without their rates, one panel above
    the other."""
    fig, axes = plt.subplots(2, 1, figsize=(3.6, 0.2 * len(_levels(readings)) * 2 + 1.2), layout="constrained")
    for ax, (series, xname, xlabel) in zip(axes, SERIES, strict=True):
        sub, imi = summary[summary.series == series], imitation[imitation.series == series]
        placements = sub[(sub.method == "td") & (sub.reading == readings[0])]
        _marks(ax, _levels(readings), sub, imi, placements, xname, paper_limits(config), rates=False)
        ax.set_xlabel(xlabel.replace("angle around the table", "angle"))
        ax.set_title(f"Fig. 8 ({'ab'[SERIES.index((series, xname, xlabel))]}) {series}")
    return fig


if __name__ == "__main__":
    standalone(make)
