"""Beyond the paper: the multiverse of silent choices, as a specification curve (Simonsohn, Simmons & Nelson, 2020).

The multiverse runs apart from the full build (``nox -s multiverse``, ``replication.experiments.multiverse``); this
script draws the archived table.  One column per criterion: on top, every specification's share of the claimed
placements reproduced, sorted; below, which level of each choice the specification takes.
"""

import numpy as np
from style import SMALL, WIDTH, plt, standalone

from replication.studies.claims import CRITERIA
from replication.studies.multiverse import COMMAND, marked_specifications

SCRIPT = "figures/ext_multiverse.py"
SECTION = "multiverse"
NEEDS = ("archived-multiverse", "write-multiverse")
FINDINGS = ("findings-multiverse",)
MARK_STYLE = {"default": ("o", "#d62728"), "paper-literal": ("s", "#1f77b4")}


def make(ctx):
    archived = ctx.result("archived-multiverse")
    tables = None if archived is None else archived[0]
    if tables is None:  # not run, or damaged: the section's text says which
        return
    table, manifest = tables["multiverse"], archived[1]
    names = [str(n) for n in manifest.get("choices", [])]
    marked = marked_specifications(manifest, table)
    levels = [(name, str(level)) for name in names for level in dict.fromkeys(table[name].astype(str))]
    fig, axes = plt.subplots(2, len(CRITERIA), figsize=(WIDTH * 1.4, WIDTH * 0.85), sharex=True, squeeze=False,
                             gridspec_kw={"height_ratios": [1, 1.35]})
    for column, criterion in enumerate(CRITERIA):
        rows = table[table.criterion == criterion].sort_values(["share_reproduced", "specification"],
                                                               ascending=[False, True]).reset_index(drop=True)
        x = np.arange(len(rows))
        top, bottom = axes[0, column], axes[1, column]
        top.plot(x, rows.share_reproduced, "o", ms=2.6, color="#555555", mfc="none", mew=0.7)
        for label, spec in marked.items():
            at = rows.index[rows.specification == spec]
            marker, colour = MARK_STYLE[label]
            top.plot(at, rows.share_reproduced[at], marker, ms=5, color=colour, label=label)
        top.set_ylim(-0.04, 1.04)
        top.set_ylabel("share of claimed\nplacements reproduced")
        top.set_title(f"{criterion} criterion", fontsize=8)
        top.legend(fontsize=SMALL, loc="upper right")
        for i, (name, level) in enumerate(levels):
            on = rows[name].astype(str).to_numpy() == level
            bottom.plot(x[on], np.full(len(x[on]), i), "|", ms=4, color="#333333")
        bottom.set_yticks(range(len(levels)), [f"{n}: {lv}" for n, lv in levels], fontsize=SMALL)
        bottom.set_ylim(len(levels) - 0.5, -0.5)
        bottom.set_xlabel("specifications, by share reproduced")
    fig.tight_layout()
    ctx.out.figure(fig, "multiverse", section=SECTION, script=SCRIPT, tables=("multiverse",),
                   seeds=f"{int(manifest.get('config', {}).get('multiverse_seeds', 0))} seeds per specification and "
                         "placement", caption=(
        "The specification curve, from the archived multiverse made by {{ command }}: for each criterion, every "
        "specification's share of the claimed placements of Fig. 8 reproduced, sorted (top), and the level of each "
        "choice it takes (below). The default and the paper-literal specifications are marked."),
                   values={"command": COMMAND},
                   alt="Specification curve of {{ f.multiverse.study.specifications }} specifications, one column per criterion; "
                       "{% for c, (share, n) in f.multiverse.study.best.items() %}the best reproduce {{ (100 * share) | "
                       "fmt('.0f') }} percent of the claimed placements {{ 'geometrically' if c == 'geometric' else "
                       "'by imitation' }}{{ ' and ' if not loop.last }}"
                       "{% endfor %}.")
    plt.close(fig)


if __name__ == "__main__":
    standalone(make)
