"""Beyond the paper: how many demonstrations is "many" (decision 12), from the archived convergence study.

The study runs apart from the full build (``nox -s convergence``, ``replication.experiments.convergence``); this script draws
the archived table: the median triangle error over the seeds against the number of demonstrations, at each
placement where the paper claims success, for each beta.
"""

from style import WIDTH, plt, standalone

from replication.archive.convergence import COMMAND
from replication.experiments.convergence import KEYS, plateaus, summary

SCRIPT = "figures/ext_convergence.py"
NEEDS = ("archived-convergence",)
FINDINGS = ("findings-convergence",)


def make(ctx):
    archived = ctx.result("archived-convergence")
    table = None if archived is None else archived[0]
    if table is None:  # not run, or damaged: the section's text says which
        return
    medians = summary(table)
    flat = plateaus(medians)
    ctx.out.table(medians, "convergence_summary", section="budget", script=SCRIPT, show=False, archived=True,
                  caption="The archived convergence study: the median, lowest and highest triangle error over the "
                          "seeds at each checkpoint, per placement and beta.")
    ctx.out.table(flat, "convergence_plateaus", section="budget", script=SCRIPT, archived=True,
                  caption="Where each placement's median error reaches its plateau, per beta.")
    betas = sorted(medians.beta.unique())
    fig, axes = plt.subplots(1, len(betas), figsize=(WIDTH * 1.3, WIDTH * 0.42), sharey=True, squeeze=False)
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
    axes[0, 0].legend(fontsize=5.5, ncol=2)
    fig.tight_layout()
    ctx.out.figure(fig, "convergence", section="budget", script=SCRIPT, tables=("convergence_summary",),
                   seeds=f"seeds 0-{int(medians.seeds.max()) - 1} per placement", caption=(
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
