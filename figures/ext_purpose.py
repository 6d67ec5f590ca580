"""Beyond the paper: what the learned view is for. Recognising the observed behaviour (Sec. II-C, step 4),
imitating it (Sec. II-A, process 3), and how both hold up when perception is noisy or loses frames
(``replication.experiments.recognition``).

Figures: recognition accuracy against the fraction of a held-out demonstration observed, at the Figs. 5-6
placements (bands: bootstrap 95% intervals over the learning seeds); accuracy at half the trajectory over the
sweep placements; the triangle error and recognition under noise and dropped frames. Tables: ``recognition.csv.gz``,
``robustness.csv`` and their summaries. The section's sentences are its findings
(``replication.studies.purpose``).
"""

from style import METHOD_COLOURS, SMALL, WIDTH, plt, standalone

from replication.experiments.recognition import RULES
from replication.studies.purpose import HALF, PLACEMENTS, READINGS, RULE_TEXT, figure_rows, seeds_line

SCRIPT = "figures/ext_purpose.py"
SECTION = "purpose"
NEEDS = ("purpose-tables", "write-purpose")
FINDINGS = ("findings-purpose",)
MAPS = {"learned": ("learned T", METHOD_COLOURS["td"]), "identity": ("identity", METHOD_COLOURS["identity"]),
        "oracle_affine": ("oracle affine", METHOD_COLOURS["oracle_affine"])}


def _recognition_figure(ctx, summary, readings, seeds):
    curves = summary[summary.fraction != "earliness"].astype({"fraction": float})
    columns = [(reading, label) for reading in readings for label in PLACEMENTS]
    fig, axes = plt.subplots(len(RULES), len(columns), figsize=(WIDTH * 1.5, WIDTH * 0.55), sharex=True, sharey=True,
                             squeeze=False)
    for r, rule in enumerate(RULES):
        for c, (reading, label) in enumerate(columns):
            ax, rows = axes[r, c], figure_rows(curves, reading, label)
            for name, (title, colour) in MAPS.items():
                line = rows[(rows["rule"] == rule) & (rows["map"] == name)].sort_values("fraction")
                ax.plot(line.fraction, line.accuracy, color=colour, lw=1.2, label=title)
                ax.fill_between(line.fraction, line.accuracy_lo, line.accuracy_hi, color=colour, alpha=0.2, lw=0)
            ax.axhline(1 / 3, color="#999999", ls=":", lw=0.8)
            ax.set_ylim(0, 1.02)
            ax.set_title(f"{READINGS[reading]}, {PLACEMENTS[label]}", fontsize=SMALL)
            if r == len(RULES) - 1:
                ax.set_xlabel("fraction observed")
            if c == 0:
                ax.set_ylabel(f"rule: {RULE_TEXT[rule]}\naccuracy")
    axes[0, 0].legend(fontsize=SMALL, loc="upper left")
    fig.tight_layout()
    ctx.out.figure(fig, "purpose_recognition", section=SECTION, script=SCRIPT,
                   tables=("recognition", "recognition_summary"), seeds=seeds,
                   values={"rules": len(RULES), "readings": list(readings)}, caption=(
        "Recognition (beyond the paper): the share of held-out demonstrations whose object the observer names "
        "right after each fraction of the demonstration, mapping what it sees through its learned T (green), "
        "through the identity (red) and through the oracle affine (purple). Rows: the {{ rules }} recognition rules; "
        "columns: the {{ readings | join(' and the ') }} reading{{ 's' if readings | length > 1 }} at the Figs. 5 and 6 placements. Lines: the mean over the learning seeds, each "
        "tested on its own held-out set; bands: bootstrap 95% intervals over the seeds. Dotted: chance (1/3)."),
                   alt="Recognition accuracy against the fraction of each held-out demonstration observed, through "
                       "the learned T, the identity and the oracle affine; {% for a in f.purpose.adds.half %}"
                       "{{ a[0] | fmt('.0%') }} against {{ a[1] | fmt('.0%') }} for the identity at half"
                       "{{ ' and ' if not loop.last }}{% endfor %} ({{ f.purpose.adds.reading }}, Figs. 5 and 6).")
    plt.close(fig)


def _sweep_figure(ctx, summary, readings, seeds):
    half = summary[summary.fraction.astype(str) == str(HALF)]
    series = {"parallel": ("right_m", "right offset [m]"), "rotation": ("angle_deg", "angle around the table [deg]")}
    fig, axes = plt.subplots(len(RULES), len(series), figsize=(WIDTH * 1.5, WIDTH * 0.65), sharey=True, squeeze=False)
    for r, rule in enumerate(RULES):
        for c, (name, (x, xlabel)) in enumerate(series.items()):
            ax = axes[r, c]
            for reading, style in zip(readings, ("-", "--"), strict=False):
                for key, (title, colour) in MAPS.items():
                    line = half[(half.series == name) & (half.reading == reading) & (half["rule"] == rule)
                                & (half["map"] == key)].sort_values(x)
                    ax.errorbar(line[x], line.accuracy, yerr=[line.accuracy - line.accuracy_lo,
                                                              line.accuracy_hi - line.accuracy],
                                color=colour, ls=style, lw=1, marker="o", ms=2.5, capsize=1.5,
                                label=f"{title}, {READINGS[reading]}")
            ax.axhline(1 / 3, color="#999999", ls=":", lw=0.8)
            ax.set_ylim(0, 1.02)
            if r == len(RULES) - 1:
                ax.set_xlabel(xlabel)
            if c == 0:
                ax.set_ylabel(f"rule: {RULE_TEXT[rule]}\naccuracy at half")
            ax.set_title(f"{name} series", fontsize=SMALL)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="lower center", ncol=3, fontsize=SMALL, frameon=False)
    ctx.out.figure(fig, "purpose_recognition_sweep", section=SECTION, script=SCRIPT,
                   tables=("recognition_summary",), seeds=seeds, caption=(
        "Recognition after half of each held-out demonstration at every placement of the Figs. 7-8 sweeps: mean "
        "over the seeds with bootstrap 95% intervals, for the learned T, the identity and the oracle affine "
        "(solid: default reading; dashed: paper-literal). Dotted: chance."),
                   alt="Recognition after half of each demonstration at every sweep placement, for the learned T, "
                       "the identity and the oracle affine{% for s in f.purpose.sweep %}{% set r = s.rules[-1] %}; "
                       "{{ s.reading }}: the learned T at least matches the identity at {{ r.at_least_identity }} of "
                       "{{ r.placements }} placements{% endfor %}.")
    plt.close(fig)


def _robustness_figure(ctx, rob, readings, seeds):
    kinds = (("noise", "noise_cells", "noise sigma [cells]"), ("drop", "drop_fraction", "share of frames lost [0-1]"))
    panels = [(label, what) for what in ("error", "accuracy") for label in PLACEMENTS]
    fig, axes = plt.subplots(len(kinds), len(panels), figsize=(WIDTH * 1.5, WIDTH * 0.5), squeeze=False)
    clean = rob[(rob.noise_cells == 0) & (rob.drop_fraction == 0)]
    for r, (kind, x, xlabel) in enumerate(kinds):
        for c, (label, what) in enumerate(panels):
            ax = axes[r, c]
            for reading, style in zip(readings, ("-", "--"), strict=False):
                rows = rob[(rob.reading == reading) & (rob.configuration == label)
                           & ((rob.kind == kind) | (rob.index.isin(clean.index)))].sort_values(x)
                if what == "error":
                    ax.errorbar(rows[x], rows.median_rms_cells, yerr=[rows.median_rms_cells - rows.median_lo,
                                                                      rows.median_hi - rows.median_rms_cells],
                                color=METHOD_COLOURS["td"], ls=style, marker="o", ms=3, capsize=2,
                                label=f"learned T, {READINGS[reading]}")
                    ax.plot(rows[x], rows.identity_rms_cells, color=METHOD_COLOURS["identity"], ls=style, lw=0.9,
                            label=f"identity, {READINGS[reading]}")
                    ax.set_ylabel("triangle error [cells]")
                else:
                    column = f"accuracy_half_{RULES[-1]}"
                    ax.errorbar(rows[x], rows[column], yerr=[rows[column] - rows[f"{column}_lo"],
                                                             rows[f"{column}_hi"] - rows[column]],
                                color=METHOD_COLOURS["td"], ls=style, marker="o", ms=3, capsize=2)
                    ax.plot(rows[x], rows[f"identity_{column}"], color=METHOD_COLOURS["identity"], ls=style, lw=0.9)
                    ax.set_ylim(0, 1.02)
                    ax.set_ylabel(f"accuracy at half\n(rule: {RULE_TEXT[RULES[-1]]})", fontsize=SMALL)
            ax.set_xlabel(xlabel)
            ax.set_title(PLACEMENTS[label], fontsize=SMALL)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="lower center", ncol=4, fontsize=SMALL, frameon=False)
    ctx.out.figure(fig, "purpose_robustness", section=SECTION, script=SCRIPT,
                   tables=("robustness", "robustness_summary"), seeds=seeds, caption=(
        "Robustness (beyond the paper): T learned from observed palm positions with Gaussian noise (top) or with "
        "frames lost at random (bottom), at the Figs. 5 and 6 placements. Left: the triangle error of the learned T "
        "(median over the seeds, bootstrap 95% interval) and of the identity; right: recognition after half of each "
        "held-out demonstration, by the rule of the rising value. Solid: default reading; dashed: paper-literal. "
        "The section's text says what makes the widest interval wide."),
                   alt="Triangle error and recognition of the learned T against the identity as noise grows or "
                       "frames are lost, at the Figs. 5 and 6 placements{% set w = f.purpose.widest %}{% if w %}; "
                       "the widest interval, {{ w.error.lo | fmt('.1f') }}-{{ w.error.hi | fmt('.1f') }} cells, is "
                       "the {{ w.reading }} at the {{ w.placement }} {{ 'without degradation' if w.condition == 'none' else "
                       "'with ' ~ w.condition }}{% endif %}.")
    plt.close(fig)


def make(ctx):
    config, tables = ctx.config, ctx.result("purpose-tables")
    readings = [r for r in READINGS if r in set(tables.recognition_summary.reading)]
    seeds = seeds_line(config)
    _recognition_figure(ctx, tables.recognition_summary, readings, seeds)
    _sweep_figure(ctx, tables.recognition_summary, readings, seeds)
    _robustness_figure(ctx, tables.robustness_summary, readings, seeds)


if __name__ == "__main__":
    standalone(make)
