"""The choices that decide whether view estimation works (Sec. II-D, decisions 3-4, 8, 10-11).

Draws the runs of every variant of ``replication.experiments.sweeps.ablation_variants`` at
the Fig. 5 and Fig. 6 placements (the ``ablation`` stage), writes
``view_ablation.csv`` and its summary, and states which reading of the paper
works, computed from the table.
"""

import numpy as np
from style import WIDTH, plt, standalone

from replication.experiments.sweeps import is_grid_variant

SCRIPT = "figures/fig5_6_b_ablation.py"
NEEDS = ("ablation", "ablation-summary")
FIGURES = ("fig5", "fig6")
COLOURS = {"control": "#2ca02c", "fig5": "#444444", "fig6": "#1f77b4"}


def collapsed(table, pattern: str) -> str:
    """How many grid runs whose variant contains ``pattern`` end at more than twice the identity's error."""
    rows = table[table.variant.str.contains(pattern, regex=False) & table.variant.map(is_grid_variant)
                 & table.configuration.isin(FIGURES)]
    bad = (rows.final_rms_cells.fillna(np.inf) > 2 * rows.identity_rms_cells).sum()
    return f"{bad}/{len(rows)}"


def make(ctx):
    config = ctx.config
    ablation, summary = ctx.result("ablation"), ctx.result("ablation-summary")
    variants = ablation.variants
    table = ablation.table()
    ctx.out.table(table, "view_ablation", section="view", script=SCRIPT, show=False,
                  caption="Ablation: one row per variant, configuration and seed.")
    wide = summary.pivot(index="variant", columns="configuration", values="median_rms_cells").loc[variants]
    ctx.out.table(summary, "view_ablation_summary", section="view", script=SCRIPT,
                  caption=f"Ablation summary over {config.evaluation.ablation_seeds} seeds, "
                          f"{config.evaluation.ablation_demos} demonstrations per run: median final RMS error "
                          "(cells), range, the identity's error, success rate and corners in their goal regions.")
    fig, ax = plt.subplots(figsize=(WIDTH, 0.24 * len(variants) + 1))
    y = np.arange(len(variants))
    for offset, (key, colour) in zip((-0.2, 0.0, 0.2), COLOURS.items(), strict=True):
        for i, name in enumerate(variants):
            values = table[(table.variant == name) & (table.configuration == key)]["final_rms_cells"]
            ax.plot(values, np.full(len(values), i + offset), "o", ms=3, color=colour, alpha=0.7,
                    label=key if i == 0 else None)
        if key in FIGURES:
            ident = table[table.configuration == key]["identity_rms_cells"].median()
            ax.axvline(ident, color=colour, ls="--", lw=0.8)
    ax.axvline(config.evaluation.success_rms_cells, color="black", ls=":", lw=0.8)
    ax.set_yticks(y, list(variants), fontsize=7)
    ax.invert_yaxis()
    ax.set_xscale("log")
    ax.set_xlabel("final triangle RMS error [cells] (dashed: identity; dotted: success bound)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    ctx.out.figure(fig, "view_ablation", section="view", script=SCRIPT,
                   tables=("view_ablation", "view_ablation_summary"),
                   seeds=f"seeds 0-{config.evaluation.ablation_seeds - 1} per variant and placement",
                   caption="Final errors of every ablation variant at the control (green: the observer in the "
                           "demonstrator's own place, where T = I is right), Fig. 5 (grey) and Fig. 6 (blue) "
                           "placements, one dot per seed; dashed, the identity's error at Figs. 5 and 6.")
    plt.close(fig)
    grid = wide.loc[[v for v in variants if is_grid_variant(v)], list(FIGURES)]
    best = grid.mean(axis=1).idxmin()
    at_paper_beta = grid.loc[[v for v in grid.index if v.endswith(f"beta={config.view.beta:g}")]]
    best_at_beta = at_paper_beta.mean(axis=1).idxmin()
    literal = summary[summary.variant.str.startswith("literal")]
    observed = summary[summary.variant.str.startswith("observed")]
    step = summary[summary.variant.str.contains("/ step /")]
    demo = summary[summary.variant.str.contains("/ demo /")]
    default_name = (f"{config.view.reward} / {config.view.granularity} / beta={config.view.beta:g}")
    text = (
        f"<p><strong>Which reading works.</strong> Over the issue's grid (final-step reward x granularity x beta, "
        f"{config.evaluation.ablation_seeds} seeds, {config.evaluation.ablation_demos} demonstrations), the lowest "
        f"mean of the two configurations' median errors is <code>{best}</code> "
        f"({grid.loc[best, 'fig5']:.2f} cells at Fig. 5, {grid.loc[best, 'fig6']:.2f} at Fig. 6; the identity: "
        f"{summary[summary.configuration == 'fig5'].identity_rms.median():.2f} and "
        f"{summary[summary.configuration == 'fig6'].identity_rms.median():.2f}); at the paper's beta = "
        f"{config.view.beta:g}, which the default keeps, it is <code>{best_at_beta}</code>. The default is "
        f"<code>{default_name}</code>{' (the same)' if best_at_beta == default_name else ''}. "
        f"Literal reward r(F_hash(d_x)): median {literal.median_rms_cells.median():.2f} cells over its variants, "
        f"against {observed.median_rms_cells.median():.2f} with the observed touch; runs that end at more than "
        f"twice the identity's error at Figs. 5 and 6 (called collapsed here): "
        f"{collapsed(table, 'literal')} of the literal runs, {collapsed(table, 'observed')} of the observed ones. "
        f"Per observed step: median {step.median_rms_cells.median():.2f} cells, {collapsed(table, '/ step /')} "
        f"collapsed; per demonstration: {demo.median_rms_cells.median():.2f}, {collapsed(table, '/ demo /')} collapsed. "
        f"Success rate over the whole grid at Figs. 5 and 6: "
        f"{table[table.variant.map(is_grid_variant) & table.configuration.isin(FIGURES)].success.mean():.0%}.</p>")
    ctx.out.text("view", text)
    controls = [name for name in variants if "like-me" in name] + [default_name]
    ctx.out.text("view", "<p><strong>Controls.</strong> " + " ".join(
        f"<code>{name}</code>: median {wide.loc[name, 'control']:.2f} cells with the observer in the demonstrator's "
        f"own place (where T = I is right), {wide.loc[name, 'fig5']:.2f} at Fig. 5, {wide.loc[name, 'fig6']:.2f} "
        "at Fig. 6." for name in controls if name in wide.index) + "</p>")


if __name__ == "__main__":
    standalone(make)
