"""The shared look of every figure: fonts, sizes and the paper's colours (Fig. 7 caption).

Red is the observation, green the estimation, blue the imitation (the true view of self).
"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.backends import backend_agg  # noqa: E402, F401  loaded with the scripts, not inside a stage a signal can stop

OBSERVATION = "#d62728"
ESTIMATION = "#2ca02c"
IMITATION = "#1f77b4"
OBJECT_COLOURS = {"red": "#e41a1c", "green": "#4daf4a", "blue": "#377eb8"}
METHOD_COLOURS = {"td": ESTIMATION, "identity": OBSERVATION, "oracle_affine": "#9467bd",
                  "oracle_homography": "#8c564b", "three_touch": "#ff7f0e", "region_affine": "#17becf",
                  "collapsed": "#7f7f7f"}

#: A marker per method (and map), so that the methods can be told apart in greyscale too.
METHOD_MARKERS = {"td": "o", "identity": "s", "oracle_affine": "^", "oracle_homography": "*", "three_touch": "D",
                  "region_affine": "P", "collapsed": "X"}

from replication.engine.legibility import MAX_WIDTH_IN, MIN_FONT_PT  # noqa: E402, F401  (MAX_WIDTH_IN: for the scripts)

#: The size of the smallest texts (annotations, dense tick labels, legends in a crowded panel) [pt]: the minimum
#: every saved figure is checked against (the report never shows a figure below its natural size, so 10 CSS px).
SMALL = MIN_FONT_PT

plt.rcParams.update({
    "font.size": 9, "axes.titlesize": 9, "axes.labelsize": 9, "legend.fontsize": 8,
    "xtick.labelsize": 8, "ytick.labelsize": 8, "figure.dpi": 110, "svg.hashsalt": "replication",
    "axes.spines.top": False, "axes.spines.right": False,
})

WIDTH = 7.0  # inches, a two-column page
#: Line styles of the readings (decisions 17-19): the default, the paper-literal one, and the footnote-3 view.
READING_STYLE = {"default": "-", "paper-literal": "--", "footnote-3 view": ":"}
#: The file-name suffix of a reading's own figures.
READING_SUFFIX = {"default": "", "paper-literal": "_literal", "footnote-3 view": "_footnote"}


def finite_runs(x, *ys):
    """The runs of consecutive points where every one of ``ys`` is finite, each as a tuple (x, *ys): a line drawn
    per run leaves a gap where a value is missing, and never hands a log axis a NaN."""
    import numpy as np

    x, ys = np.asarray(x, float), [np.asarray(y, float) for y in ys]
    good = np.logical_and.reduce([np.isfinite(y) for y in ys])
    edges = np.flatnonzero(np.diff(np.concatenate([[0], good.astype(int), [0]])))
    return [(x[a:b], *(y[a:b] for y in ys)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def image_axes(ax, width: int, height: int) -> None:
    """Axes in image pixels: u to the right, v down, the frame of the camera image."""
    ax.set_xlim(0, width)
    ax.set_ylim(height, 0)
    ax.set_aspect("equal")
    ax.set_xlabel("u [px]")
    ax.set_ylabel("v [px]")


def standalone(make) -> None:
    """Run a figure script by itself, with the stages it needs: ``python figures/figN_*.py [--quick]`` is
    ``python -m replication figures --only figN_* [--quick]`` (the build loads the scripts; the scripts never
    import the build)."""
    import inspect
    import subprocess
    import sys
    from pathlib import Path

    name = Path(inspect.getfile(make)).stem
    command = [sys.executable, "-m", "replication", "figures", "--only", name, *sys.argv[1:]]
    raise SystemExit(subprocess.run(command, check=False).returncode)


def legend_outside(fig, axes=None, where: str = "lower center", ncol: int = 3, **kwargs):
    """One legend for the whole figure, outside its panels, where it covers no data: the labelled artists of
    ``axes`` (every panel by default), each label once. The figure must use the constrained layout
    (``layout="constrained"``), which makes room for it."""
    handles, labels = [], []
    for ax in (fig.axes if axes is None else axes):
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            if label not in labels:
                handles.append(handle)
                labels.append(label)
    return fig.legend(handles, labels, loc=f"outside {where}", ncol=ncol, frameon=False, **kwargs)


def log_axis(ax, axis: str = "y") -> None:
    """A log scale on ``axis`` whose tick labels are plain numbers (0.01, 0.1, 1) rather than powers of ten: a
    superscript is drawn at 70% of its label's size, under the smallest text every figure is held to."""
    from matplotlib.ticker import NullFormatter, StrMethodFormatter

    getattr(ax, f"set_{axis}scale")("log")
    target = ax.yaxis if axis == "y" else ax.xaxis
    target.set_major_formatter(StrMethodFormatter("{x:g}"))  # f"{value:g}", and a figure that pickles
    target.set_minor_formatter(NullFormatter())


#: Where :func:`place_labels` tries a label, in points from its point: below, above, right, left, then farther.
LABEL_OFFSETS = ((0, -11), (0, 11), (16, 0), (-16, 0), (0, -24), (0, 24), (28, -11), (-28, 11))


def place_labels(ax, labels, **style) -> None:
    """Annotate ``ax`` with ``labels`` (``(text, xy, colour)``), each at the first of :data:`LABEL_OFFSETS` where
    its box overlaps no label placed before it (the last offset where every one does)."""
    figure = ax.figure
    renderer = figure.canvas.get_renderer()
    placed = []
    for text, xy, colour in labels:
        for dx, dy in LABEL_OFFSETS:
            note = ax.annotate(text, xy, xytext=(dx, dy), textcoords="offset points", color=colour,
                               ha="center" if dx == 0 else ("left" if dx > 0 else "right"),
                               va="center" if dy == 0 else ("bottom" if dy > 0 else "top"), **style)
            box = note.get_window_extent(renderer)
            if not any(box.overlaps(other) for other in placed) or (dx, dy) == LABEL_OFFSETS[-1]:
                placed.append(box)
                break
            note.remove()
