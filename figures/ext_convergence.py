"""Beyond the paper: how many demonstrations is "many" (decision 12), from the archived convergence study.

The study runs apart from the full build (``nox -s convergence``, ``replication.experiments.convergence``); this script draws
the archived table: the median triangle error over the seeds against the number of demonstrations, at each
placement where the paper claims success, for each beta.
"""

from style import WIDTH, legend_outside, plt, standalone

from replication.experiments.convergence import KEYS
from replication.studies.convergence import COMMAND, archived_seeds_text

SCRIPT = "figures/ext_convergence.py"
SECTION = "budget"
NEEDS = ("convergence-summary", "write-convergence")
FINDINGS = ("findings-convergence",)


def make(ctx):
    summarised = ctx.result("convergence-summary")
    if summarised is None or summarised[0] is None:  # not run, or damaged: the section's text says which
        return
    medians = summarised[0]
    betas = sorted(medians.beta.unique())
    fig, axes = plt.subplots(1, len(betas), figsize=(WIDTH * 1.3, WIDTH * 0.42 + 0.6), sharey=True, squeeze=False,
                             layout="constrained")
    cmap = plt.get_cmap("viridis")
    placements = medians.drop_duplicates(KEYS[:-1])
    for ax, beta in zip(axes[0], betas, strict=True):
        for i, p in enumerate(placements.itertuples()):
            rows = medians[(medians.beta == beta) & (medians.series == p.series) & (medians.right_m == p.right_m)
                           & (medians.angle_deg == p.angle_deg)].sort_values("demos")
            where = f"{p.right_m:g} m" if p.series == "parallel" else f"{p.angle_deg:g} deg"
            ax.plot(rows.demos, rows.median_rms_cells, color=cmap(i / max(len(placements) - 1, 1)), lw=1.1,
                    label=where)
        ax.set_xlabel("demonstrations")
        ax.set_title(f"beta = {beta:g}", fontsize=8)
    axes[0, 0].set_ylabel("median triangle RMS error [cells]")
    legend_outside(fig, [axes[0, 0]], ncol=6)
    ctx.out.figure(fig, "convergence", section=SECTION, script=SCRIPT, tables=("convergence_summary",),
                   seeds=archived_seeds_text(summarised), caption=(
        "Convergence (decision 12), from the archived study made by {{ command }}: the median triangle error "
        "over the seeds against the number of demonstrations learned from, at the placements where the paper "
        "claims success, default reading, for each beta."), values={"command": COMMAND},
                   alt="Median triangle error against the number of demonstrations at the placements the paper claims, "
                       "one panel per beta{% if f.convergence.study %}; {% for beta, rows in "
                       "f.convergence.study.plateaus.items() %}at beta {{ beta | fmt('g') }} the placements' errors "
                       "plateau after {{ rows | map(attribute='demos') | min }} to {{ rows | map(attribute='demos') | "
                       "max }} demonstrations{{ ' and ' if not loop.last }}{% endfor %}, of the {{ "
                       "f.convergence.study.final_demos }} the study runs{% endif %}.")
    plt.close(fig)


if __name__ == "__main__":
    standalone(make)
