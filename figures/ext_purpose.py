"""Beyond the paper: what the learned view is for. Recognising the observed behaviour (Sec. II-C, step 4),
imitating it (Sec. II-A, process 3), and how both hold up when perception is noisy or loses frames
(``replication.experiments.recognition``).

Figures: recognition accuracy against the fraction of a held-out demonstration observed, at the Figs. 5-6
placements (bands: bootstrap 95% intervals over the learning seeds); accuracy at half the trajectory over the
sweep placements; the triangle error and recognition under noise and dropped frames. Tables: ``recognition.csv.gz``,
``imitation.csv.gz``, ``robustness.csv`` and their summaries. Every sentence of the section is computed from them.
"""

import numpy as np
from style import METHOD_COLOURS, WIDTH, plt, standalone

from replication.build import FULL_RUN_TARGET_S
from replication.experiments.recognition import RULES
from replication.experiments.sweeps import FIGURE_PLACEMENTS
from replication.report.summaries import IMITATION_OUTCOMES

SCRIPT = "figures/ext_purpose.py"
NEEDS = ("purpose-tables", "imitation-tables", "view-runs", "rendered-checks")
MAPS = {"learned": ("learned T", METHOD_COLOURS["td"]), "identity": ("identity", METHOD_COLOURS["identity"]),
        "oracle_affine": ("oracle affine", METHOD_COLOURS["oracle_affine"])}
READINGS = {"default": "default reading", "paper-literal": "paper-literal reading"}
PLACEMENTS = {"fig5": "Fig. 5 placement", "fig6": "Fig. 6 placement"}
RULE_TEXT = {"highest": "highest value now", "rising": "value rising most often"}
IMITATION_MAPS = {**{name: title for name, (title, _) in MAPS.items()}, "oracle_homography": "oracle homography"}
HALF = 0.5


def _figure_rows(summary, reading, label):
    """The recognition summary's rows at one of the Figs. 5-6 placements (matched by position)."""
    placement = dict(FIGURE_PLACEMENTS)[label]
    return summary[(summary.reading == reading) & np.isclose(summary.back_m, placement.back)
                   & np.isclose(summary.right_m, placement.right) & np.isclose(summary.angle_deg, placement.angle_deg)]


def _interval(value, lo, hi, percent=True):
    if percent:
        return f"{value:.0%} ({lo:.0%}-{hi:.0%})"
    return f"{value:.2f} ({lo:.2f}-{hi:.2f})"


def _recognition_figure(ctx, summary, readings, seeds):
    curves = summary[summary.fraction != "earliness"].astype({"fraction": float})
    columns = [(reading, label) for reading in readings for label in PLACEMENTS]
    fig, axes = plt.subplots(len(RULES), len(columns), figsize=(WIDTH * 1.5, WIDTH * 0.55), sharex=True, sharey=True,
                             squeeze=False)
    for r, rule in enumerate(RULES):
        for c, (reading, label) in enumerate(columns):
            ax, rows = axes[r, c], _figure_rows(curves, reading, label)
            for name, (title, colour) in MAPS.items():
                line = rows[(rows["rule"] == rule) & (rows["map"] == name)].sort_values("fraction")
                ax.plot(line.fraction, line.accuracy, color=colour, lw=1.2, label=title)
                ax.fill_between(line.fraction, line.accuracy_lo, line.accuracy_hi, color=colour, alpha=0.2, lw=0)
            ax.axhline(1 / 3, color="#999999", ls=":", lw=0.8)
            ax.set_ylim(0, 1.02)
            ax.set_title(f"{READINGS[reading]}, {PLACEMENTS[label]}", fontsize=7)
            if r == len(RULES) - 1:
                ax.set_xlabel("fraction observed")
            if c == 0:
                ax.set_ylabel(f"rule: {RULE_TEXT[rule]}\naccuracy")
    axes[0, 0].legend(fontsize=6, loc="upper left")
    fig.tight_layout()
    ctx.out.figure(fig, "purpose_recognition", section="purpose", script=SCRIPT,
                   tables=("recognition", "recognition_summary"), seeds=seeds, caption=(
        "Recognition (beyond the paper): the share of held-out demonstrations whose object the observer names "
        "right after each fraction of the demonstration, mapping what it sees through its learned T (green), "
        "through the identity (red) and through the oracle affine (purple). Rows: the two recognition rules; "
        "columns: the two readings at the Figs. 5 and 6 placements. Lines: the mean over the learning seeds, each "
        "tested on its own held-out set; bands: bootstrap 95% intervals over the seeds. Dotted: chance (1/3)."))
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
            ax.set_title(f"{name} series", fontsize=7)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="lower center", ncol=3, fontsize=7, frameon=False)
    ctx.out.figure(fig, "purpose_recognition_sweep", section="purpose", script=SCRIPT,
                   tables=("recognition_summary",), seeds=seeds, caption=(
        "Recognition after half of each held-out demonstration at every placement of the Figs. 7-8 sweeps: mean "
        "over the seeds with bootstrap 95% intervals, for the learned T, the identity and the oracle affine "
        "(solid: default reading; dashed: paper-literal). Dotted: chance."))
    plt.close(fig)


def _robustness_figure(ctx, rob, readings, seeds):
    kinds = (("noise", "noise_cells", "noise sigma [cells]"), ("drop", "drop_fraction", "frames dropped"))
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
                    ax.set_ylabel(f"accuracy at half\n(rule: {RULE_TEXT[RULES[-1]]})", fontsize=7)
            ax.set_xlabel(xlabel)
            ax.set_title(PLACEMENTS[label], fontsize=7)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="lower center", ncol=4, fontsize=7, frameon=False)
    ctx.out.figure(fig, "purpose_robustness", section="purpose", script=SCRIPT,
                   tables=("robustness", "robustness_summary"), seeds=seeds, caption=(
        "Robustness (beyond the paper): T learned from observed palm positions with Gaussian noise (top) or with "
        "frames lost at random (bottom), at the Figs. 5 and 6 placements. Left: the triangle error of the learned T "
        "(median over the seeds, bootstrap 95% interval) and of the identity; right: recognition after half of each "
        "held-out demonstration, by the rule of the rising value. Solid: default reading; dashed: paper-literal."))
    plt.close(fig)


def _tables(ctx, tables):
    for name, table, caption, show in (
            ("recognition", tables.recognition, "Recognition per reading, placement, seed, rule and map: accuracy "
             "after each fraction observed; rows with no fraction give the accuracy at the end and the earliness.",
             False),
            ("recognition_summary", tables.recognition_summary, "Recognition accuracy (and earliness) over the seeds: "
             "mean and bootstrap 95% interval.", False),
            ("robustness", tables.robustness, "Learning with noisy or lost observations, per reading, condition, "
             "placement and seed: triangle error and recognition at half the trajectory.", False),
            ("robustness_summary", tables.robustness_summary, "Robustness over the seeds: median triangle error "
             "(bootstrap 95% interval) against the identity's, and recognition at half the trajectory.", False)):
        ctx.out.table(table, name, section="purpose", script=SCRIPT, caption=caption, show=show,
                      compressed=name == "recognition")


def _text(ctx, tables, imitation, views, checks, readings, config):
    e, summary = config.evaluation, tables.recognition_summary
    out = ctx.out
    out.text("purpose", (
        "<p>The paper learns the view so that the observer can recognise and imitate what it sees (Sec. I; Sec. II-A, "
        "processes 2 and 3; Sec. II-C, steps 3 and 4), and measures neither. This section measures both with the "
        "package's own learned T, beside the identity (what the observer sees) and the oracle affine (the best "
        "affine map for the evaluation triangle). Every learning seed's T is tested on its own held-out set of "
        f"{e.heldout_demos} demonstrations, drawn from (seed {e.heldout_seed}, learning seed), which no learning "
        f"used; {e.seeds} seeds per placement. The paper states no recognition rule; two, fixed before any result, "
        "are both reported: <em>highest value now</em> names the object whose value is highest at the latest frame "
        "seen; <em>value rising most often</em> names the object whose value rose over the most steps between seen "
        "frames so far (eq. (6) with r = 0: a behaviour aimed at an object raises its value each step). A missing "
        "name counts as wrong.</p>"))
    rows = []
    for reading in readings:
        for label in PLACEMENTS:
            here = _figure_rows(summary, reading, label)
            half = here[here.fraction.astype(str) == str(HALF)]
            early = here[here.fraction == "earliness"]
            for rule in RULES:
                cells = [_interval(r.accuracy, r.accuracy_lo, r.accuracy_hi) for r in
                         (half[(half["rule"] == rule) & (half["map"] == name)].iloc[0] for name in MAPS)]
                cells += [f"{early[(early['rule'] == rule) & (early['map'] == name)].accuracy.iloc[0]:.2f}"
                          for name in MAPS]
                rows.append(f"<tr><td>{READINGS[reading]}</td><td>{PLACEMENTS[label]}</td><td>{RULE_TEXT[rule]}</td>"
                            + "".join(f"<td>{cell}</td>" for cell in cells) + "</tr>")
    heads = "".join(f"<th>{title}</th>" for title, _ in MAPS.values())
    paragraphs = [
        "<p><strong>Recognition.</strong> After half of each held-out demonstration, the share whose object is "
        "named right (mean over the seeds, bootstrap 95% interval; chance is 33%), and the earliness: the mean "
        "fraction observed after which the answer is right and stays right, over the demonstrations named right at "
        "the end.</p><div class='scroll'><table class='list'><tr><th rowspan='2'>reading</th>"
        "<th rowspan='2'>placement</th><th rowspan='2'>rule</th><th colspan='3'>accuracy at half</th>"
        f"<th colspan='3'>earliness</th></tr><tr>{heads}{heads}</tr>" + "".join(rows) + "</table></div>"]
    for reading in readings:
        paragraphs.append(_sweep_comparison(summary, reading))
    out.text("purpose", "".join(paragraphs))
    out.text("purpose", _imitation_text(imitation, readings, config))
    out.text("purpose", _robustness_text(tables.robustness_summary, readings))
    out.text("purpose", _rendered_text(views, checks, config))
    out.text("purpose", _adds_text(tables, imitation, readings))


def _sweep_comparison(summary, reading):
    """Over the sweep placements: accuracy at the end, and how often the learned T beats the identity at half."""
    mine = summary[(summary.reading == reading) & (summary.series != "figure")]
    keys = ["series", "back_m", "right_m", "angle_deg", "rule"]
    half = mine[mine.fraction.astype(str) == str(HALF)].pivot_table(index=keys, columns="map",
                                                                    values="accuracy").reset_index()
    end = mine[(mine.fraction.astype(str) == "1.0") & (mine["map"] == "learned")]
    placements = end.groupby(keys[:-1]).ngroups
    per_rule = "; ".join(
        f"rule <em>{RULE_TEXT[rule]}</em>: right at the end in a mean "
        f"{end[end['rule'] == rule].accuracy.mean():.0%}, and at half at least as often as the identity at "
        f"{int((w.learned >= w.identity).sum())} of {len(w)}" for rule, w in half.groupby("rule", sort=False))
    return (f"<p>Over the {placements} sweep placements ({READINGS[reading]}), the learned T is, by {per_rule} "
            "placements (per-placement curves in the figure below and in <code>recognition_summary.csv</code>).</p>")


def _imitation_text(imitation, readings, config):
    imitation = imitation[imitation.configuration.isin(list(PLACEMENTS))]
    failures = _failures(imitation)
    rows = []
    for reading in readings:
        for label in PLACEMENTS:
            here = imitation[(imitation.reading == reading) & (imitation.configuration == label)].set_index("map")
            rows += [f"<tr><td>{READINGS[reading]}</td><td>{PLACEMENTS[label]}</td><td>{title}</td>"
                     f"<td>{_interval(here.success_rate[name], here.success_lo[name], here.success_hi[name])}</td>"
                     f"<td>{here.recognised_right[name]:.0%}</td>"
                     + "".join(f"<td>{here['share_' + o.replace(' ', '_')][name]:.0%}</td>" for o in failures)
                     + f"<td>{here.start_error_median_cells[name]:.1f}</td>"
                     f"<td>{here.path_distance_median_cells[name]:.1f}</td></tr>" for name, title in IMITATION_MAPS.items()]
    episodes = int(imitation.episodes.iloc[0]) if len(imitation) else 0
    return (
        "<p><strong>Imitation.</strong> Here at the Figs. 5 and 6 placements; at every placement of the sweeps it is "
        "Fig. 8's second criterion (decision 22). In its own composer <code>ReachTask</code>, the observer puts its palm where "
        "the map says the demonstration started, then reaches the object it names from the whole demonstration (rule "
        f"<em>{RULE_TEXT[RULES[0]]}</em>) by the greedy policy of its own values (read "
        f"<code>{config.evaluation.imitation_policy}</code>, decision 23), for at most "
        f"{config.evaluation.imitation_steps} steps; an episode succeeds when it touches the demonstrated object. "
        f"{episodes} episodes per placement and map ({config.evaluation.imitation_demos} held-out demonstrations "
        f"for each of {config.evaluation.seeds} seeds). Success: the share of the episodes, with its exact 95% "
        "interval (the episodes of one seed share its T, so this interval is narrower than one over seeds would be: "
        "<code>imitation_summary.csv</code> gives each placement's range of the seeds' own rates); start "
        "error and path distance (the mean distance from each point of the path to the nearest point of the true "
        "view of self, both ways): medians, in cells. The failures that occur, as shares of all episodes: "
        + "; ".join(f"<em>{o}</em>, {FAILURE_TEXT[o]}" for o in failures) + ".</p><div class='scroll'><table class='list'><tr><th>reading</th><th>placement</th><th>map</th>"
        "<th>success</th><th>named right</th>" + "".join(f"<th>{o}</th>" for o in failures)
        + "<th>start error</th><th>path distance</th></tr>" + "".join(rows) + "</table></div>"
        + _failure_text(imitation, readings))


FAILURE_TEXT = {"never seen": "the observer saw no frame of the demonstration",
                "nothing named": "the rule named no object",
                "unreachable start": "the start the map gives lies outside the observer's own reach, so no episode runs",
                "wrong object": "it touched another object", "out of steps": "it ran out of steps without a touch",
                "other": "any other end"}


def _failures(imitation) -> list[str]:
    """The ways of failing that some episode took, in the order of ``summaries.IMITATION_OUTCOMES``."""
    return [o for o in (*IMITATION_OUTCOMES[1:], "other")
            if f"share_{o.replace(' ', '_')}" in imitation and imitation[f"share_{o.replace(' ', '_')}"].max() > 0]


def _failure_text(imitation, readings):
    """For each map, the commonest way its episodes fail under the first reading, over both placements."""
    here = imitation[imitation.reading == readings[0]]
    parts = []
    for name, title in IMITATION_MAPS.items():
        rows = here[here["map"] == name]
        failed = 1 - rows.share_success.mean()
        if failed <= 0:
            parts.append(f"the {title} never fails")
            continue
        shares = {o: rows[f"share_{o.replace(' ', '_')}"].mean() for o in _failures(imitation)}
        worst = max(shares, key=shares.get)
        parts.append(f"{shares[worst] / failed:.0%} of the {title}'s failures are <em>{worst}</em>")
    return (f"<p>Over both placements ({READINGS[readings[0]]}), " + "; ".join(parts)
            + " (shares of the failed episodes).</p>")


def _condition(row) -> str:
    if row.noise_cells == 0 and row.drop_fraction == 0:
        return "none"
    return f"noise sigma {row.noise_cells:g} cells" if row.kind == "noise" else f"{row.drop_fraction:.0%} of frames lost"


def _robustness_text(rob, readings):
    verdicts, rows = [], []
    for reading in readings:
        for label in PLACEMENTS:
            here = rob[(rob.reading == reading) & (rob.configuration == label)]
            clean = here[(here.noise_cells == 0) & (here.drop_fraction == 0)].iloc[0]
            for r in here.itertuples():
                rows.append(f"<tr><td>{READINGS[reading]}</td><td>{PLACEMENTS[label]}</td><td>{_condition(r)}</td>"
                            f"<td>{_interval(r.median_rms_cells, r.median_lo, r.median_hi, percent=False)}</td>"
                            f"<td>{r.identity_rms_cells:.2f}</td><td>{'yes' if r.beats_identity else 'no'}</td>"
                            + "".join(f"<td>{_interval(*(getattr(r, f'accuracy_half_{rule}{x}') for x in ('', '_lo', '_hi')))}"
                                      "</td>" for rule in RULES) + "</tr>")
            for kind, x in (("noise", "noise_cells"), ("drop", "drop_fraction")):
                series = here[(here.kind == kind) & (here[x] > 0)].sort_values(x)
                failing = series[~series.beats_identity]
                if not clean.beats_identity:
                    verdict = "does not beat the identity even without degradation"
                elif failing.empty:
                    verdict = f"beats the identity at every level tested, up to {_condition(series.iloc[-1])}"
                else:
                    verdict = f"first fails to beat the identity at {_condition(failing.iloc[0])}"
                verdicts.append(f"<li>{READINGS[reading]}, {PLACEMENTS[label]}, {kind}: learning {verdict}</li>")
    heads = "".join(f"<th>accuracy at half, {RULE_TEXT[rule]}</th>" for rule in RULES)
    return ("<p><strong>Robustness.</strong> T learned from observations with Gaussian noise on the palm position, or "
            "with frames lost at random. The learned T beats the identity when its median triangle error over the "
            "seeds is below the identity's.</p><ul>" + "".join(verdicts) + "</ul>"
            f"<details><summary>The robustness table ({len(rows)} rows; also <code>robustness_summary.csv</code>)"
            "</summary><div class='scroll'><table class='list'>"
            "<tr><th>reading</th><th>placement</th><th>degradation</th><th>median error [cells]</th>"
            f"<th>identity [cells]</th><th>beats the identity</th>{heads}</tr>" + "".join(rows)
            + "</table></div></details>")


def _rendered_text(views, checks, config):
    frames = np.mean([run.demos * run.frames_per_demo for run in views.values()])
    rate = np.mean([check.frames / check.render_seconds for check in checks.values()])
    one_seed = frames * len(PLACEMENTS) / rate
    every_seed = one_seed * config.evaluation.seeds
    fits = every_seed <= FULL_RUN_TARGET_S
    return (
        "<p><strong>Learning from rendered images.</strong> Learning from the paper's colour processing instead of "
        f"its analytic twin (<code>perception.mode = \"rendered\"</code>) renders every learning frame: "
        f"{frames:,.0f} frames per placement and seed here. At the {rate:.0f} frames/s that one process of this "
        f"build's rendered checks ran, the Figs. 5 and 6 placements would take about {one_seed / 60:.0f} minutes of "
        f"rendering for one seed and {every_seed / 60:.0f} minutes for {config.evaluation.seeds} seeds, per reading, "
        f"against a target of {FULL_RUN_TARGET_S / 60:.0f} minutes for the whole full run. "
        + ("It fits, but is not yet part of the run." if fits else
           "It does not fit, so the full run learns from the projection, which the rendered checks compare with "
           "colour processing frame by frame (Figs. 5-6 section); <code>perception.mode = \"rendered\"</code> runs "
           "it where time allows.") + "</p>")


def _adds_text(tables, imitation, readings):
    summary, rob = tables.recognition_summary, tables.robustness_summary
    reading = readings[0]
    half = {}
    for label in PLACEMENTS:
        rows = _figure_rows(summary, reading, label)
        rows = rows[(rows.fraction.astype(str) == str(HALF)) & (rows["rule"] == RULES[-1])].set_index("map")
        half[label] = rows.accuracy
    at_figures = imitation[(imitation.reading == reading) & imitation.configuration.isin(list(PLACEMENTS))]
    success = at_figures.groupby("map").success_rate.mean()
    learned_vs_identity = all(half[label]["learned"] > half[label]["identity"] for label in PLACEMENTS)
    noise = rob[(rob.reading == reading) & (rob.kind == "noise") & (rob.noise_cells > 0)]
    failing = noise[~noise.beats_identity].noise_cells
    clean = rob[(rob.reading == reading) & (rob.noise_cells == 0) & (rob.drop_fraction == 0)]
    drops = rob[(rob.reading == reading) & (rob.kind == "drop")]
    if not clean.beats_identity.all():
        robust = "learning does not beat the identity at every placement even without noise"
    elif failing.empty:
        robust = f"learning beats the identity at both placements up to noise of {noise.noise_cells.max():g} cells"
    else:
        robust = (f"learning still beats the identity at both placements with noise of "
                  f"{noise[noise.noise_cells < failing.min()].noise_cells.max():g} cells, but not at every placement "
                  f"with {failing.min():g} cells" if (noise.noise_cells < failing.min()).any()
                  else f"noise of {failing.min():g} cells already undoes learning at a placement")
    robust += ("; losing up to " f"{drops.drop_fraction.max():.0%} of the frames leaves it beating the identity"
               if len(drops) and drops.beats_identity.all() else "")
    return (
        "<p><strong>What this adds to the paper's claims.</strong> The paper's claims stop at the triangle; its "
        f"purpose is tested here. Under the {READINGS[reading]}, at the Figs. 5 and 6 placements, the learned T "
        + ("recognises the demonstrated object after half a demonstration better than the identity"
           if learned_vs_identity else "does not recognise the demonstrated object after half a demonstration better "
           "than the identity at both placements")
        + f" (rule <em>{RULE_TEXT[RULES[-1]]}</em>: "
        + ", ".join(f"{half[label]['learned']:.0%} against {half[label]['identity']:.0%}" for label in PLACEMENTS)
        + f"); imitation succeeds in a mean {success.get('learned', np.nan):.0%} of episodes with it, against "
        f"{success.get('identity', np.nan):.0%} with the identity and {success.get('oracle_affine', np.nan):.0%} "
        f"with the oracle affine; and {robust}. These are measurements beyond the paper, which reports none to "
        "compare with.</p>")


def make(ctx):
    config, tables, imitation = ctx.config, ctx.result("purpose-tables"), ctx.result("imitation-tables").summary
    views, checks = ctx.result("view-runs"), ctx.result("rendered-checks")
    readings = [r for r in READINGS if r in set(tables.recognition_summary.reading)]
    seeds = f"seeds 0-{config.evaluation.seeds - 1}, each on its own held-out set"
    _tables(ctx, tables)
    _recognition_figure(ctx, tables.recognition_summary, readings, seeds)
    _sweep_figure(ctx, tables.recognition_summary, readings, seeds)
    _robustness_figure(ctx, tables.robustness_summary, readings, seeds)
    _text(ctx, tables, imitation, views, checks, readings, config)

if __name__ == "__main__":
    standalone(make)
