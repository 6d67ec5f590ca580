"""Beyond the paper: the objective J that eq. (7) descends, around the best affine map, and the rules that chose
the default reading (``replication.experiments.mechanism``, ``replication.experiments.selection``).

Figures: J along one-dimensional slices through T* (median over the selection sets, with the interquartile
band), and two-dimensional maps of J's median, at the control, Fig. 5 and Fig. 6 placements. Tables: the slices
and maps, the minimiser search, the named maps (T*, the identity, the region affine, each learner's final T,
J's minimiser), J's parts at the truth, the objective variants, and the two rules' tables. The sections'
sentences are their findings (``replication.report.findings.mechanism``).
"""

import numpy as np
from style import ESTIMATION, WIDTH, plt, standalone

from replication.experiments.mechanism import MAPS, SLICES

SCRIPT = "figures/ext_mechanism.py"
NEEDS = ("mechanism-tables", "mechanism-summaries", "selection")
FINDINGS = ("findings-readings", "findings-mechanism")
READING_COLOURS = {"palm scaled": "#d62728", "palm equal": ESTIMATION, "like-me, palm scaled": "#9467bd"}
PLACEMENTS = {"control": "control (self place)", "fig5": "Fig. 5 placement", "fig6": "Fig. 6 placement"}
AXIS = {"tx": "shift tx [cells]", "ty": "shift ty [cells]", "sx": "scale sx", "sy": "scale sy",
        "scale": "uniform scale", "rotation": "rotation [deg]"}
#: Both figures' alt text: what is drawn, then where J's minimiser lies under the first objective reading.
ALT_MINIMISER = ("{{ what }}; under the {{ f.mechanism.readings[0].reading }} objective J's minimiser lies "
                 "{% for w in f.mechanism.readings[0].minimisers %}{{ w.rms | fmt('.2f') }} cells ({{ w.label }})"
                 "{{ ', ' if not loop.last }}{% endfor %} from the true view.")
ORIGIN = {"tx": 0.0, "ty": 0.0, "sx": 1.0, "sy": 1.0, "scale": 1.0, "rotation": 0.0}


def _sets(tables) -> str:
    return "selection sets " + ", ".join(str(s) for s in sorted(tables.markers.seed.unique()))


def _inside(value: float, low: float, high: float) -> tuple[float, bool]:
    """A marker's coordinate kept inside the drawn range [low, high], and whether it was (outside it the marker
    is drawn hollow at the edge)."""
    return float(np.clip(value, low, high)), bool(low <= value <= high)


def _slices(ctx, tables, learner: str):
    slices, markers = tables.slices, tables.markers
    fig, axes = plt.subplots(3, len(SLICES), figsize=(WIDTH * 1.6, WIDTH * 0.75), sharex="col", squeeze=False)
    for row, label in enumerate(PLACEMENTS):
        for column, name in enumerate(SLICES):
            ax = axes[row, column]
            values = slices[slices.slice == name].value
            low, high = float(values.min()), float(values.max())
            for reading, colour in READING_COLOURS.items():
                rows = slices[(slices.reading == reading) & (slices.configuration == label) & (slices.slice == name)]
                if rows.empty:
                    continue
                q = rows.groupby("value").j.quantile([0.25, 0.5, 0.75]).unstack()
                ax.plot(q.index, q[0.5], color=colour, lw=1.1, label=reading if row == column == 0 else None)
                ax.fill_between(q.index, q[0.25], q[0.75], color=colour, alpha=0.18, lw=0)
                at = markers[(markers.reading == reading) & (markers.configuration == label)]
                for marker, symbol in (("minimiser", "v"), (f"learned, {learner}", "D")):
                    x, inside = _inside(at[at.marker == marker][name].median(), low, high)
                    y = float(np.interp(x, q.index.to_numpy(float), q[0.5].to_numpy(float)))
                    ax.plot(x, y, symbol, ms=4.5, mec=colour, mfc=colour if inside else "white", mew=1,
                            clip_on=False, zorder=3)
            ax.axvline(ORIGIN[name], color="#999999", lw=0.8)
            identity = markers[(markers.configuration == label) & (markers.marker == "identity")][name].median()
            x, inside = _inside(identity, low, high)
            ax.axvline(x, color="black", ls=":" if inside else (0, (1, 4)), lw=0.8)
            ax.set_xlim(low, high)
            ax.set_yscale("log")
            if row == 2:
                ax.set_xlabel(AXIS[name])
            if column == 0:
                ax.set_ylabel(f"{PLACEMENTS[label]}\nJ (mean |TD error|)")
    axes[0, 0].legend(fontsize=6, loc="lower left")
    fig.tight_layout()
    ctx.out.figure(fig, "objective_slices", section="mechanism", script=SCRIPT,
                   tables=("objective_slices", "objective_markers"), seeds=_sets(tables), caption=(
        "J, the mean |TD error| that eq. (7) descends, along slices through T* (grey line: the oracle affine, the "
        "best affine for the evaluated triangle), one per change of the estimated view made about the triangle's "
        "centre: shifts in grid cells, scales, rotation, each over the range the slices cover. Lines: the median "
        "over the {{ config.mechanism.seeds | length }} selection demonstration sets; bands: their interquartile "
        "range. Colours: the objective readings (palm scaled with the body, palms of equal size, like-me "
        "demonstrations). On each curve, triangles: J's minimiser (median of its coordinate); diamonds: the {{ "
        "learner }} learner's final T; dotted line: the identity. A marker or line outside the slice's range is "
        "drawn at its edge, hollow or sparsely dotted."), alt=ALT_MINIMISER,
                   values={"learner": learner, "what": "The objective J along one-dimensional slices through the best "
                                                       "affine map at the control and the Figs. 5 and 6 placements"})
    plt.close(fig)


def _maps(ctx, tables, learner: str):
    maps, markers = tables.maps, tables.markers
    readings = [r for r in ("palm scaled", "palm equal") if r in set(maps.reading)]
    rows = [(reading, name) for reading in readings for name in (f"{a} x {b}" for a, b in MAPS)]
    fig, axes = plt.subplots(len(rows), 3, figsize=(WIDTH * 1.3, WIDTH * 0.36 * len(rows)), squeeze=False)
    for r, (reading, name) in enumerate(rows):
        a, b = name.split(" x ")
        for c, label in enumerate(PLACEMENTS):
            ax = axes[r, c]
            grid = maps[(maps.reading == reading) & (maps.configuration == label) & (maps["map"] == name)]
            first, second = np.unique(grid["first"]), np.unique(grid["second"])
            j = grid.pivot(index="second", columns="first", values="j_median").loc[second, first].to_numpy()
            image = ax.pcolormesh(first, second, np.log10(j), shading="nearest", cmap="viridis")
            ax.contour(first, second, np.log10(j), levels=8, colors="white", linewidths=0.4)
            at = markers[(markers.reading == reading) & (markers.configuration == label)]
            for marker, symbol, colour in (("oracle", "+", "white"), ("minimiser", "v", "#ff7f0e"),
                                           (f"learned, {learner}", "D", "#e377c2"), ("identity", "x", "black")):
                point = at[at.marker == marker][[a, b]].median()
                x, x_inside = _inside(point[a], first[0], first[-1])
                y, y_inside = _inside(point[b], second[0], second[-1])
                filled = symbol in "vD" and x_inside and y_inside
                ax.plot(x, y, symbol, mec=colour, mfc=colour if filled else "none", ms=6, mew=1.5, clip_on=False,
                        zorder=3)
            ax.set_xlim(first[0], first[-1])
            ax.set_ylim(second[0], second[-1])
            ax.set_xlabel(AXIS[a], fontsize=7)
            ax.set_ylabel(AXIS[b], fontsize=7)
            ax.set_title(f"{reading}, {PLACEMENTS[label]}", fontsize=7)
            fig.colorbar(image, ax=ax, label="log10 J")
    fig.tight_layout()
    ctx.out.figure(fig, "objective_maps", section="mechanism", script=SCRIPT,
                   tables=("objective_maps", "objective_markers"), seeds=_sets(tables), caption=(
        "The median of J over the selection sets, on two-dimensional maps about T* (white cross): shifts (tx, ty) "
        "and scales (sx, sy). Orange triangle: J's minimiser; pink diamond: the {{ learner }} learner's final T; "
        "black cross: the identity. A marker outside the map is drawn on its edge, hollow."), alt=ALT_MINIMISER,
                   values={"learner": learner, "what": "Maps of the median objective J over shifts and over scales "
                                                       "about the best affine map at the control and the Figs. 5 and 6 "
                                                       "placements"})
    plt.close(fig)


def _tables(ctx, tables, mechanism, selection):
    out = ctx.out
    for name, table, caption in (
            ("objective_slices", tables.slices, "J along each slice, every set (reading, configuration, seed, slice, value, J)."),
            ("objective_maps", tables.maps, "The median of J over the sets on each two-dimensional map."),
            ("objective_minima", tables.minima, "The search for J's minimiser: every start, its J, where it ended, "
                                                "that map's triangle error and its shape relative to T*."),
            ("objective_markers", tables.markers, "J, triangle error and shape of the named maps (identity, T*, "
                                                  "region affine, each learner's final T, J's minimiser)."),
            ("objective_terms", tables.terms, "J at the truth and at T* split into the touch and interior terms; the "
                                              "values at the observed touch; the per-frame rise of V."),
            ("objective_variants", tables.variants, "J's minimiser under other forms of the objective and other "
                                                    "demonstrator speeds (paper-literal palm)."),
            ("selection_palm", selection.palm_table, "Rule (i): J's minimiser at the control, per palm reading and set."),
            ("selection_learning", selection.learning_table, "Rule (ii): per candidate coordinates and beta, "
                                                             "placement and set, J at the learned T against J_min.")):
        out.table(table, name, section="mechanism", script=SCRIPT, caption=caption, show=False)
    out.table(mechanism.minima, "objective_minimiser_summary", section="mechanism", script=SCRIPT, caption=(
        "Where J's minimiser lies (median over the sets; triangle RMS error against the truth, cells; its shift ty "
        "and vertical scale sy relative to T*), J there, at T* and at the identity, and each learner's final T."))
    out.table(mechanism.terms, "objective_terms_summary", section="mechanism", script=SCRIPT, caption=(
        "J's parts (median over the sets) at the truth and at T*: the touch term |1 - V(touch)|, the interior "
        "terms, the touch steps' share of J, V at the observed touch, and the per-frame rise of V."))
    out.table(mechanism.variants, "objective_variants_summary", section="mechanism", script=SCRIPT,
              caption="J's minimiser under each objective variant: median and largest triangle error over the sets.")


def make(ctx):
    tables, selection = ctx.result("mechanism-tables"), ctx.result("selection")
    learner = "default"
    _slices(ctx, tables, learner)
    _maps(ctx, tables, learner)
    _tables(ctx, tables, ctx.result("mechanism-summaries"), selection)

if __name__ == "__main__":
    standalone(make)
