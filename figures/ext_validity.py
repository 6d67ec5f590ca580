"""Beyond the paper: imitation by decision 22 (from the mapped start) and by decision 25 (from the nearest reachable
start, the path within d cells of the true one), per placement, for the learned T and the baselines of the
validity check (decision 24), default reading; a hollow mark where the criterion cannot judge the placement.
Draws on ``functional_summary.csv`` and ``criteria_validity.csv``.
"""

import numpy as np
from style import METHOD_COLOURS, METHOD_MARKERS, WIDTH, plt, standalone

from replication.studies.claims import paper_limits
from replication.studies.stats import seeds_text

SCRIPT = "figures/ext_validity.py"
SECTION = "validity"
NEEDS = ("validity-tables", "write-validity")
FINDINGS = ("findings-validity",)
MAPS = {"learned": ("learned T", "td"), "oracle_homography": ("oracle homography", "oracle_homography"),
        "oracle_affine": ("oracle affine", "oracle_affine"), "collapsed": ("collapsed", "collapsed"),
        "identity": ("identity", "identity")}
CRITERIA = (("registered", "imitation", "decision 22"), ("functional", "functional", "decision 25"))
SERIES = (("parallel", "right_m", "right offset [m]"), ("rotation", "angle_deg", "angle around the table [deg]"))
READING = "default"


def make(ctx):
    config = ctx.config
    tables = ctx.result("validity-tables")
    summary, validity = tables.summary, tables.validity
    limits = paper_limits(config)
    fig, axes = plt.subplots(len(CRITERIA), len(SERIES), figsize=(WIDTH * 1.3, WIDTH * 0.95), squeeze=False,
                             sharey=True)
    for r, (prefix, criterion, title) in enumerate(CRITERIA):
        for c, (series, xname, xlabel) in enumerate(SERIES):
            ax = axes[r, c]
            here = summary[(summary.reading == READING) & (summary.series == series)]
            judge = validity[(validity.reading == READING) & (validity.criterion == criterion)
                             & (validity.series == series)].set_index(xname).judgeable
            for name, (label, style) in MAPS.items():
                rows = here[here["map"] == name].sort_values(xname)
                if rows.empty:
                    continue
                x, y = rows[xname].to_numpy(float), rows[prefix].to_numpy(float)
                lo, hi = rows[f"{prefix}_cluster_lo"].to_numpy(float), rows[f"{prefix}_cluster_hi"].to_numpy(float)
                colour = METHOD_COLOURS[style]
                ax.plot(x, y, "-", color=colour, lw=1.0, alpha=0.8)
                if name == "learned":
                    ax.fill_between(x, lo, hi, color=colour, alpha=0.2, lw=0)
                judged = np.array([bool(judge.get(v, False)) for v in x])
                ax.plot(x[judged], y[judged], METHOD_MARKERS[style], color=colour, ms=5, label=label)
                ax.plot(x[~judged], y[~judged], METHOD_MARKERS[style], mfc="none", mec=colour, ms=5)
            ax.axhline(config.evaluation.imitation_bound, color="black", ls=":", lw=0.8)
            ax.axvline(limits.parallel_right_m if series == "parallel" else limits.rotation_deg, color="grey",
                       ls="--", lw=0.8)
            ax.set_ylim(-0.03, 1.03)
            ax.set_xlabel(xlabel)
            ax.set_ylabel("success")
            ax.set_title(f"({'abcd'[2 * r + c]}) {series}: {title}")
    axes[0, 0].legend(fontsize=8, loc="lower left", ncol=2)
    fig.tight_layout()
    ctx.out.figure(fig, "validity_imitation", section=SECTION, script=SCRIPT,
                   tables=("functional_summary", "criteria_validity", "functional_calibration"),
                   seeds=seeds_text(config.evaluation.seed_range, "per placement"),
                   values={"d": tables.d_cells, "reading": READING},
                   caption="Imitation success at each placement ({{ reading }} reading) under decision 22 (a, b: "
                           "from where the map puts the start, an unreachable start failing) and decision 25 (c, d: "
                           "from the nearest reachable pose, the path within d = {{ d | fmt('.2f') }} cells of the "
                           "true one), for the learned T (with its seed-clustered 95% band) and the baselines of "
                           "the validity check. A filled mark where the criterion can judge the placement "
                           "(decision 24: the oracle affine passes, the collapsed map and the identity fail), a "
                           "hollow one where it cannot. Dotted: the bound of decision 22; dashed: the paper's limit "
                           "(decision 19).",
                   alt="Imitation success per placement under decisions 22 and 25 for the learned T and the "
                       "baselines; d is {{ d | fmt('.2f') }} cells.")
    plt.close(fig)


if __name__ == "__main__":
    standalone(make)
