"""Beyond the paper: success of the TD method, the oracle affine and the identity over a grid of placements.

Parallel series: back x right offsets; rotation series: angle around the table x how much farther from the table
than the demonstrator the observer stands. The default reading, ``evaluation.seeds`` seeds per placement.
"""

import numpy as np
from style import SMALL, WIDTH, plt, standalone

from replication.studies.stats import seeds_text

SCRIPT = "figures/ext_map.py"
SECTION = "map"
NEEDS = ("map-summary", "write-map")
FINDINGS = ("findings-map",)
METHODS = {"td": "TD (default reading)", "oracle_affine": "oracle affine", "identity": "identity"}
GRIDS = (("parallel", "right_m", "back_m", "right offset [m]", "back offset [m]"),
         ("rotation", "angle_deg", "back_m", "angle around the table [deg]", "farther from the table [m]"))


def make(ctx):
    config = ctx.config
    summary = ctx.result("map-summary")
    fig, axes = plt.subplots(len(GRIDS), len(METHODS), figsize=(WIDTH * 1.45, WIDTH * 0.85), squeeze=False)
    for r, (series, xname, yname, xlabel, ylabel) in enumerate(GRIDS):
        sub = summary[summary.series == series]
        xs, ys = np.unique(sub[xname]), np.unique(sub[yname])
        for c, (method, title) in enumerate(METHODS.items()):
            ax = axes[r, c]
            rate, count = np.full((len(ys), len(xs)), np.nan), np.zeros((len(ys), len(xs)), int)
            m = sub[sub.method == method]
            for row in m.itertuples():
                at = np.searchsorted(ys, getattr(row, yname)), np.searchsorted(xs, getattr(row, xname))
                rate[at], count[at] = row.success_rate, row.successes
            ax.pcolormesh(np.arange(len(xs)), np.arange(len(ys)), rate, vmin=0, vmax=1, cmap="RdYlGn", shading="nearest")
            for (i, j), value in np.ndenumerate(rate):
                if np.isfinite(value):
                    ax.text(j, i, str(count[i, j]), ha="center", va="center", fontsize=SMALL)
            ax.set_xticks(np.arange(len(xs)), [f"{x:g}" for x in xs], fontsize=SMALL)
            ax.set_yticks(np.arange(len(ys)), [f"{y:g}" for y in ys], fontsize=SMALL)
            ax.set_xlabel(xlabel, fontsize=SMALL)
            ax.set_ylabel(ylabel, fontsize=SMALL)
            ax.set_title(f"{series}: {title}", fontsize=8)
    fig.tight_layout()
    ctx.out.figure(fig, "map_success", section=SECTION, script=SCRIPT, tables=("map", "map_summary"),
                   seeds=seeds_text(config.evaluation.seed_range, "per placement"), caption=(
        "Success over {{ config.evaluation.seeds }} seeds at each placement of the map: each cell gives how many "
        "seeds succeed, its colour the rate (green: all; red: none), for the TD method under the default reading, "
        "the oracle affine (the best any affine map can do on the triangle) and the identity. Empty cells: "
        "placements where the bodies overlap."),
                   alt="Seeds that succeed at each placement of the map, for the TD method, the oracle affine and "
                       "the identity: the TD method succeeds at {% for g in f.map.grids %}{{ g.succeeding.td }} of "
                       "{{ g.placements }} {{ g.series }} placements{{ ' and ' if not loop.last }}{% endfor %}.")
    plt.close(fig)


if __name__ == "__main__":
    standalone(make)
