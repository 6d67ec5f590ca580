"""Beyond the paper: the objective J that eq. (7) descends, around the best affine map, and the rules that chose
the default reading (``replication.experiments.mechanism``, ``replication.experiments.selection``).

Figures: J along one-dimensional slices through T* (median over the selection sets, with the interquartile
band), and two-dimensional maps of J's median, at the control, Fig. 5 and Fig. 6 placements, from the tables that
``replication.studies.mechanism`` writes; the sections' sentences are its findings.
"""

import numpy as np
from style import ESTIMATION, SMALL, WIDTH, legend_outside, log_axis, plt, standalone

from replication.experiments.mechanism import MAPS, SLICES
from replication.studies.mechanism import marker_median, slice_band

SCRIPT = "figures/ext_mechanism.py"
SECTION = "mechanism"
NEEDS = ("mechanism-tables", "write-mechanism")
FINDINGS = ("findings-readings", "findings-mechanism")
READING_COLOURS = {"palm scaled": "#d62728", "palm equal": ESTIMATION, "like-me, palm scaled": "#9467bd"}
PLACEMENTS = {"control": "control (self place)", "fig5": "Fig. 5 placement", "fig6": "Fig. 6 placement"}
AXIS = {"tx": "shift tx [cells]", "ty": "shift ty [cells]", "sx": "scale sx", "sy": "scale sy",
        "scale": "uniform scale", "rotation": "rotation [deg]"}
#: Both figures' alt text: what is drawn, then where J's minimiser lies under the first objective reading.
MINIMISER_ALT = ("{{ what }}; under the {{ f.mechanism.readings[0].reading }} objective J's minimiser lies "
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
    fig, axes = plt.subplots(3, len(SLICES), figsize=(WIDTH * 1.5, WIDTH * 0.8 + 0.5), sharex="col", squeeze=False,
                             layout="constrained")
    for row, label in enumerate(PLACEMENTS):
        for column, name in enumerate(SLICES):
            ax = axes[row, column]
            values = slices[slices.slice == name].value
            low, high = float(values.min()), float(values.max())
            for reading, colour in READING_COLOURS.items():
                if (q := slice_band(slices, reading, label, name)) is None:
                    continue
                ax.plot(q.index, q[0.5], color=colour, lw=1.1, label=reading if row == column == 0 else None)
                ax.fill_between(q.index, q[0.25], q[0.75], color=colour, alpha=0.18, lw=0)
                for marker, symbol in (("minimiser", "v"), (f"learned, {learner}", "D")):
                    x, inside = _inside(marker_median(markers, label, marker, [name], reading)[name], low, high)
                    y = float(np.interp(x, q.index.to_numpy(float), q[0.5].to_numpy(float)))
                    ax.plot(x, y, symbol, ms=4.5, mec=colour, mfc=colour if inside else "white", mew=1,
                            clip_on=False, zorder=3)
            ax.axvline(ORIGIN[name], color="#999999", lw=0.8)
            x, inside = _inside(marker_median(markers, label, "identity", [name])[name], low, high)
            ax.axvline(x, color="black", ls=":" if inside else (0, (1, 4)), lw=0.8)
            ax.set_xlim(low, high)
            log_axis(ax)
            if row == 2:
                ax.set_xlabel(AXIS[name])
            if column == 0:
                ax.set_ylabel(f"{PLACEMENTS[label]}\nJ (mean |TD error|)")
    legend_outside(fig, [axes[0, 0]])
    ctx.out.figure(fig, "objective_slices", section=SECTION, script=SCRIPT,
                   tables=("objective_slices", "objective_markers"), seeds=_sets(tables), caption=(
        "J, the mean |TD error| that eq. (7) descends, along slices through T* (grey line: the oracle affine, the "
        "best affine for the evaluated triangle), one per change of the estimated view made about the triangle's "
        "centre: shifts in grid cells, scales, rotation, each over the range the slices cover. Lines: the median "
        "over the {{ config.mechanism.seeds | length }} selection demonstration sets; bands: their interquartile "
        "range. Colours: the objective readings (palm scaled with the body, palms of equal size, like-me "
        "demonstrations). On each curve, triangles: J's minimiser (median of its coordinate); diamonds: the {{ "
        "learner }} learner's final T; dotted line: the identity. A marker or line outside the slice's range is "
        "drawn at its edge, hollow or sparsely dotted."), alt=MINIMISER_ALT,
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
            for marker, symbol, colour in (("oracle", "+", "white"), ("minimiser", "v", "#ff7f0e"),
                                           (f"learned, {learner}", "D", "#e377c2"), ("identity", "x", "black")):
                point = marker_median(markers, label, marker, [a, b], reading)
                x, x_inside = _inside(point[a], first[0], first[-1])
                y, y_inside = _inside(point[b], second[0], second[-1])
                filled = symbol in "vD" and x_inside and y_inside
                ax.plot(x, y, symbol, mec=colour, mfc=colour if filled else "none", ms=6, mew=1.5, clip_on=False,
                        zorder=3)
            ax.set_xlim(first[0], first[-1])
            ax.set_ylim(second[0], second[-1])
            ax.set_xlabel(AXIS[a], fontsize=SMALL)
            ax.set_ylabel(AXIS[b], fontsize=SMALL)
            ax.set_title(f"{reading}, {PLACEMENTS[label]}", fontsize=SMALL)
            fig.colorbar(image, ax=ax, label="log10 J")
    fig.tight_layout()
    ctx.out.figure(fig, "objective_maps", section=SECTION, script=SCRIPT,
                   tables=("objective_maps", "objective_markers"), seeds=_sets(tables), caption=(
        "The median of J over the selection sets, on two-dimensional maps about T* (white cross): shifts (tx, ty) "
        "and scales (sx, sy). Orange triangle: J's minimiser; pink diamond: the {{ learner }} learner's final T; "
        "black cross: the identity. A marker outside the map is drawn on its edge, hollow."), alt=MINIMISER_ALT,
                   values={"learner": learner, "what": "Maps of the median objective J over shifts and over scales "
                                                       "about the best affine map at the control and the Figs. 5 and 6 "
                                                       "placements"})
    plt.close(fig)


def make(ctx):
    tables, learner = ctx.result("mechanism-tables"), "default"
    _slices(ctx, tables, learner)
    _maps(ctx, tables, learner)


if __name__ == "__main__":
    standalone(make)
