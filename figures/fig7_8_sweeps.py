"""Figs. 7 and 8: view estimation over the parallel and the rotation series (Sec. III-B).

Fig. 7: for every placement, the final trajectories of the median seed
(observation red, estimation green, imitation blue).  Fig. 8: success
(circle) or failure (cross) per placement with the success rate over seeds,
and the error against offset and angle for the TD method and the baselines,
with bootstrap 95% bands.  Writes ``sweep.csv`` and ``sweep_summary.csv``.
"""

import numpy as np
from matplotlib.patches import Rectangle
from style import ESTIMATION, IMITATION, METHOD_COLOURS, OBSERVATION, WIDTH, image_axes, plt, standalone

from replication.results import METHODS
from replication.sweeps import parallel_offsets

SCRIPT = "figures/fig7_8_sweeps.py"
NEEDS = ("sweep", "sweep-summary")


def _label(series, placement):
    return f"{placement.right:.2f} m" if series == "parallel" else f"{placement.angle_deg:g} deg"


READING_STYLE = {"default": "-", "paper-literal": "--"}


def _trajectories(ctx, sweep, reading: str, seeds: int):
    """Fig. 7 for one reading: the median seed's final trajectories at every placement, in image pixels."""
    config = ctx.config
    placements, by_placement = sweep.placements, sweep.runs[reading]
    cols = 5
    rows = int(np.ceil(len(placements) / cols))
    w, h = config.scene.image_width, config.scene.image_height
    fig, axes = plt.subplots(rows, cols, figsize=(WIDTH * 1.4, WIDTH * 0.24 * rows + 0.5), squeeze=False,
                             sharex=True, sharey=True)
    representative = []
    for index, (ax, (series, placement), group) in enumerate(zip(axes.ravel(), placements, by_placement,
                                                                 strict=False)):
        errors = np.array([r.scores["td"].rms_cells for r in group])
        order = np.argsort(np.where(np.isfinite(errors), errors, np.inf))
        pick = group[order[len(order) // 2]]
        representative.append({"series": series, "placement": _label(series, placement), "seed": pick.spec.seed})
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
        score = pick.scores["td"]
        ax.set_title(f"{series[:3]}. {_label(series, placement)}, seed {pick.spec.seed}: "
                     f"{score.rms_cells:.1f} cells", fontsize=7)
    for ax in axes.ravel()[len(placements):]:
        ax.axis("off")
    handles, labels = axes.ravel()[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    suffix = "" if reading == "default" else "_literal"
    ctx.out.figure(fig, f"fig7_trajectories{suffix}", section="sweeps", script=SCRIPT, tables=("sweep",),
                   seeds=f"the median of seeds 0-{seeds - 1} at each placement, named in its title",
                   caption=f"Fig. 7 regenerated, {reading} reading: final trajectories at every placement, in the "
                           f"observer's {w} x {h} px image frame (grey box). Red: observation; green: estimation; "
                           "blue: imitation (the true view of self).")
    plt.close(fig)
    return representative


def make(ctx):
    config = ctx.config
    sweep, summary = ctx.result("sweep"), ctx.result("sweep-summary")
    ctx.out.table(sweep.table(), "sweep", section="sweeps", script=SCRIPT, show=False,
                  caption="Every reading, placement, seed and method (sweep.csv).")
    td = summary[summary.method == "td"]
    ctx.out.table(summary, "sweep_summary", section="sweeps", script=SCRIPT, show=False,
                  caption="Per reading, series, placement and method: success rate and median RMS error with "
                          "bootstrap 95% intervals.")
    ctx.out.table(td[["reading", "series", "right_m", "angle_deg", "seeds", "success_rate", "success_lo",
                      "success_hi", "median_rms_cells", "median_lo", "median_hi"]],
                  "sweep_summary_td", section="sweeps", script=SCRIPT,
                  caption="The TD method per reading and placement (the full table, all methods, is "
                          "sweep_summary.csv).")
    seeds = config.evaluation.seeds
    representative = {reading: _trajectories(ctx, sweep, reading, seeds) for reading in sweep.runs}
    readings = list(sweep.runs)

    # Fig. 8: success markers with rates per reading, and errors with bands
    fig, axes = plt.subplots(2, 2, figsize=(WIDTH * 1.3, WIDTH * 0.8), gridspec_kw={"height_ratios": [1.2, 2.2]})
    back = f"{config.evaluation.parallel_back:g} m back"
    for column, (series, xname, xlabel) in enumerate((("parallel", "right_m", f"offset to the right [m] ({back})"),
                                                      ("rotation", "angle_deg", "angle around the table [deg]"))):
        sub = summary[summary.series == series]
        ax = axes[0, column]
        for level, reading in enumerate(readings):
            tds = sub[(sub.method == "td") & (sub.reading == reading)]
            for _, row in tds.iterrows():
                marker = "o" if row.success_rate >= 0.5 else "x"
                ax.plot(row[xname], -level, marker, ms=8, mfc="none", mec="black", mew=1.3)
                ax.annotate(f"{row.success_rate:.0%}", (row[xname], -level), xytext=(0, 7),
                            textcoords="offset points", ha="center", fontsize=6)
        ax.set_yticks(-np.arange(len(readings)), readings, fontsize=7)
        ax.set_ylim(-len(readings) + 0.4, 0.8)
        ax.set_title(f"({'a' if column == 0 else 'b'}) {series}: success (circle) / failure (cross), rate over seeds")
        ax = axes[1, column]
        for method in METHODS:
            for reading in (readings if method == "td" else ["default"]):
                m = sub[(sub.method == method) & (sub.reading == reading)].sort_values(xname)
                finite = np.isfinite(m.median_rms_cells)
                label = method.replace("_", " ") + (f" ({reading})" if method == "td" else "")
                ax.plot(m[xname][finite], m.median_rms_cells[finite], READING_STYLE[reading], marker="o", ms=3,
                        color=METHOD_COLOURS[method], label=label)
                ax.fill_between(m[xname][finite], m.median_lo[finite].clip(upper=1e3),
                                m.median_hi[finite].clip(upper=1e3), color=METHOD_COLOURS[method], alpha=0.12, lw=0)
        ax.axhline(config.evaluation.success_rms_cells, color="black", ls=":", lw=0.8)
        ax.set_yscale("log")
        ax.set_ylim(bottom=0.01)  # the exact homography sits near 1e-4: shown on the floor
        ax.set_xlabel(xlabel)
        ax.set_ylabel("median RMS error [cells]")
        if column == 0:
            ax.legend(fontsize=6)
    fig.tight_layout()
    ctx.out.figure(fig, "fig8_success", section="sweeps", script=SCRIPT, tables=("sweep_summary", "sweep_summary_td"),
                   seeds=f"seeds 0-{seeds - 1} per placement",
                   caption=f"Fig. 8 regenerated for the {' and the '.join(readings)} reading"
                           f"{'s' if len(readings) > 1 else ''}. Top: a circle where the TD method succeeds in at "
                           f"least half of {seeds} seeds, a cross otherwise, annotated with the success rate. "
                           f"Success: RMS error under {config.evaluation.success_rms_cells:g} cell and every corner in "
                           "its goal region (decision 15). Bottom: median error of the TD method (solid: default "
                           "reading; dashed: paper-literal) and of the four baselines (default reading), shaded "
                           "bootstrap 95% intervals; dotted, the success bound; the oracle homography (exact up to "
                           f"about 1e-4 cells) lies on the axis floor. Perception: {config.perception.mode}.")
    plt.close(fig)
    first = parallel_offsets(config)
    ctx.out.text("sweeps", (
        f"<p>Parallel series: the observer {config.evaluation.parallel_back:g} m back (Fig. 5) and {first[0]:.2f} "
        f"to {first[-1]:.2f} m to the right; it starts at {first[0]:.2f} m because closer offsets put the two torsos "
        f"(radii {config.scene.torso_radius:g} and {config.scene.torso_radius * config.scene.observer_scale:.3f} m) "
        f"inside each other. Rotation series: {config.evaluation.angles[0]:g} to {config.evaluation.angles[-1]:g} "
        "degrees around the table at the demonstrator's distance; 0 degrees is the observer in the demonstrator's "
        "own place (not physically possible, the control where T = I is right). Representative seeds ("
        + "; ".join(f"{reading}: " + ", ".join(f"{r['placement']}: {r['seed']}" for r in rows)
                    for reading, rows in representative.items()) + ").</p>"))


if __name__ == "__main__":
    standalone(make)
