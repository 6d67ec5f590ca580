"""Beyond the paper: the scene's part in the verdict. Per scene of the archived scene study (object layouts crossed
with camera heights), the TD method's median triangle error and median area ratio at every placement, beside the
paper's limits. Draws on the archived ``scenes_summary.csv``.
"""

import matplotlib as mpl
import numpy as np
from style import SMALL, WIDTH, log_axis, plt, standalone

from replication.studies.claims import paper_limits
from replication.studies.stats import seeds_text

SCRIPT = "figures/ext_scenes.py"
SECTION = "scenes"
NEEDS = ("archived-scenes", "write-scenes")
FINDINGS = ("findings-scenes",)
SERIES = (("parallel", "right_m", "right offset [m]"), ("rotation", "angle_deg", "angle around the table [deg]"))
ROWS = (("median_rms_cells", "median error [cells]", "log"), ("median_area_ratio", "median area ratio", "linear"))


def make(ctx):
    archived = ctx.result("archived-scenes")
    if archived is None or archived[0] is None:
        return
    config, (tables, manifest) = ctx.config, archived
    summary, scenes = tables["scenes_summary"], tables["scenes"]
    limits = paper_limits(config)
    td = summary[summary.method == "td"]
    colours = mpl.colormaps["tab10"](np.linspace(0, 1, 10))
    layouts = list(dict.fromkeys(scenes.layout))
    fig, axes = plt.subplots(len(ROWS), len(SERIES), figsize=(WIDTH * 1.3, WIDTH * 1.05), squeeze=False)
    for c, (series, xname, xlabel) in enumerate(SERIES):
        for r, (column, ylabel, scale) in enumerate(ROWS):
            ax = axes[r, c]
            for row in scenes.itertuples():
                rows = td[(td.reading == row.scene) & (td.series == series)].sort_values(xname)
                style = "-" if row.camera_height_m == scenes.camera_height_m.min() else "--"
                ax.plot(rows[xname], rows[column], style, marker="o", ms=3, lw=1.0,
                        color=colours[layouts.index(row.layout) % 10], label=row.scene)
            ax.axvline(limits.parallel_right_m if series == "parallel" else limits.rotation_deg, color="grey",
                       ls=":", lw=0.8)
            if column == "median_area_ratio":
                ax.axhline(config.evaluation.area_ratio_range[0], color="black", ls=":", lw=0.8)
            log_axis(ax) if scale == "log" else ax.set_yscale(scale)
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            ax.set_title(f"({'abcd'[2 * r + c]}) {series}")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=SMALL, frameon=False)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    ctx.out.figure(fig, "scenes", section=SECTION, script=SCRIPT, tables=("scenes", "scenes_summary"),
                   seeds=seeds_text(range(int(manifest["config"]["first_seed"]), int(manifest["config"]["first_seed"])
                                          + int(manifest["config"]["seeds"])), "per placement"),
                   values={"scenes": len(scenes)},
                   caption="The TD method's median triangle error (a, b) and median area ratio (c, d) at every "
                           "placement, in each of the {{ scenes }} scenes of the archived scene study (colour: the "
                           "object layout; solid and dashed: the two camera heights). Dotted vertical: the paper's "
                           "limit (decision 19); dotted horizontal: the shape guard's lower end (decision 21).",
                   alt="The TD method's median error and area ratio per placement in each of the {{ scenes }} "
                       "scenes of the scene study.")
    plt.close(fig)


if __name__ == "__main__":
    standalone(make)
