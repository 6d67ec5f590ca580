"""The choices that decide whether view estimation works (Sec. II-D, decisions 3-4, 8, 10-11).

Draws the runs of every variant of ``replication.experiments.sweeps.ablation_variants`` at
the Fig. 5 and Fig. 6 placements (the ``ablation`` stage), draws on
``view_ablation.csv`` and its summary, and names the findings that state which reading of the paper
works (the view section's findings, ``replication.studies.view``).
"""

import numpy as np
from style import SMALL, WIDTH, legend_outside, log_axis, plt, standalone

from replication.studies.stats import seeds_text
from replication.studies.view import identity_median

SCRIPT = "figures/fig5_6_b_ablation.py"
SECTION = "view"
NEEDS = ("ablation", "write-view")
FINDINGS = ("findings-view",)
FIGURES = ("fig5", "fig6")
COLOURS = {"control": "#2ca02c", "fig5": "#444444", "fig6": "#1f77b4"}
PLACEMENT_NAMES = {"control": "control (the demonstrator's own place)", "fig5": "Fig. 5 placement",
                   "fig6": "Fig. 6 placement"}
WORDS = {"observed": "observed touch", "literal": "literal reward", "step": "per step", "demo": "per demonstration"}


def variant_label(name: str) -> str:
    """A variant's name in words: the grid's 'reward / granularity / beta=b' spelled out."""
    if len(name.split(" / ")) == 3:
        reward, granularity, beta = name.split(" / ")
        return f"{WORDS[reward]}, {WORDS[granularity]}, beta {beta.split('=')[1]}"
    return name.removeprefix("default, ")


def make(ctx):
    config = ctx.config
    ablation = ctx.result("ablation")
    variants = ablation.variants
    table = ablation.table()
    fig, ax = plt.subplots(figsize=(WIDTH, 0.26 * len(variants) + 1.3), layout="constrained")
    y = np.arange(len(variants))
    for offset, (key, colour) in zip((-0.2, 0.0, 0.2), COLOURS.items(), strict=True):
        for i, name in enumerate(variants):
            values = table[(table.variant == name) & (table.configuration == key)]["final_rms_cells"]
            values = values[np.isfinite(values) & (values > 0)]  # a log axis takes no zero and no infinity
            ax.plot(values, np.full(len(values), i + offset), "o", ms=3, color=colour, alpha=0.7,
                    label=PLACEMENT_NAMES[key] if i == 0 else None)
        if key in FIGURES:
            ax.axvline(identity_median(table, key), color=colour, ls="--", lw=0.8)
    ax.axvline(config.evaluation.success_rms_cells, color="black", ls=":", lw=0.8)
    ax.set_yticks(y, [variant_label(v) for v in variants], fontsize=SMALL)
    ax.invert_yaxis()
    log_axis(ax, "x")
    ax.set_xlabel("final triangle RMS error [cells]")
    legend_outside(fig)
    ctx.out.figure(fig, "view_ablation", section=SECTION, script=SCRIPT,
                   tables=("view_ablation", "view_ablation_summary"),
                   seeds=seeds_text(config.evaluation.ablation_seed_range, "per variant and placement"),
                   caption="At Figs. 5 and 6 the median final error is {{ f.view.literal_median | fmt('.2f') }} "
                           "cells with the literal reward and {{ f.view.observed_median | fmt('.2f') }} with the "
                           "observed touch, against the identity's {{ f.view.identity_fig5 | fmt('.2f') }} and {{ "
                           "f.view.identity_fig6 | fmt('.2f') }}. Final errors of every ablation variant at the control (green: the observer in the "
                           "demonstrator's own place, where T = I is right), Fig. 5 (grey) and Fig. 6 (blue) "
                           "placements, one dot per seed; dashed, the identity's error at Figs. 5 and 6; dotted, "
                           "the success bound. The grid's "
                           "variants are named by the final step's reward (the observed touch or the literal "
                           "r(F_hash(d_x))), when eq. (7) updates (per step or per demonstration) and beta.",
                   values={"runs": len(table)},
                   alt="The final triangle error of every ablation variant at the control and the Figs. 5 and 6 "
                       "placements, {{ runs }} runs in all, against the identity's error; at Figs. 5 and 6 the "
                       "median is {{ f.view.literal_median | fmt('.2f') }} cells with the literal reward and {{ "
                       "f.view.observed_median | fmt('.2f') }} with the observed touch.")
    plt.close(fig)


if __name__ == "__main__":
    standalone(make)
