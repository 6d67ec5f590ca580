"""What every figure must be before it is saved: legible at the size the report shows it, without a "nan" in its
words, its legends clear of the data, its labels clear of each other, and no wider than the report's column.

The report shows a figure at least at its natural size (a phone scrolls it in its box; a laptop scales it up to
the column), so a text of :data:`MIN_FONT_PT` points is never drawn smaller than ``MIN_FONT_PT * 4/3`` CSS px
(10 px), above the 9 px a reader needs. :func:`check_figure` runs on every figure a build saves
(:meth:`replication.engine.output.Output.figure`) and refuses one that breaks a rule, naming the figure, the
artist and what is wrong.
"""

from __future__ import annotations

import re

import numpy as np

#: The smallest text of any figure [pt]: at the natural size, 1 pt is 4/3 CSS px, so 10 px.
MIN_FONT_PT = 7.5
#: The widest figure [in]: 96 CSS px to the inch, so at most 1056 px, inside the report's 1068 px column at a
#: 1280 px window, where it is never scaled down.
MAX_WIDTH_IN = 11.0
#: "nan", "NaN", "inf" as words (not inside another word such as "finance").
_NOT_A_NUMBER = re.compile(r"(?<![A-Za-z])(nan|inf)(?![A-Za-z])", re.IGNORECASE)


def _texts(figure):
    from matplotlib.text import Text

    return [t for t in figure.findobj(Text) if t.get_visible() and t.get_text().strip() and t.get_figure()]


def _box(artist, renderer):
    return artist.get_window_extent(renderer)


def _data_points(ax) -> np.ndarray:
    """The display coordinates of every plotted point of ``ax`` inside it: line vertices and markers, scatter and
    errorbar points; lines across the axes (axhline, axvline) and filled bands are not points."""
    from matplotlib.collections import LineCollection, PathCollection

    blended = (ax.get_xaxis_transform(), ax.get_yaxis_transform())
    points = []
    for line in ax.lines:
        if not line.get_visible() or line.get_transform() in blended:
            continue
        xy = np.asarray(line.get_xydata(), float).reshape(-1, 2)
        points.append(line.get_transform().transform(xy[np.isfinite(xy).all(axis=1)]))
    for collection in ax.collections:
        if not collection.get_visible():
            continue
        if isinstance(collection, PathCollection):  # a scatter
            offsets = np.asarray(collection.get_offsets(), float).reshape(-1, 2)
            points.append(collection.get_offset_transform().transform(offsets[np.isfinite(offsets).all(axis=1)]))
        elif isinstance(collection, LineCollection):  # error bars
            for segment in collection.get_segments():
                xy = np.asarray(segment, float).reshape(-1, 2)
                points.append(collection.get_transform().transform(xy[np.isfinite(xy).all(axis=1)]))
    if not points:
        return np.empty((0, 2))
    xy = np.concatenate(points)
    box = ax.get_window_extent()
    inside = (xy[:, 0] >= box.x0) & (xy[:, 0] <= box.x1) & (xy[:, 1] >= box.y0) & (xy[:, 1] <= box.y1)
    return xy[inside]


def legend_overlaps(figure, drawn: bool = False) -> list[str]:
    """Each legend (of an axes or of the figure) whose box covers a plotted point of any axes: ``"<legend> covers
    N points of <panel>"``.  The figure is drawn first, unless ``drawn`` says it was, unchanged since."""
    renderer = figure.canvas.get_renderer()
    if not drawn:
        figure.draw_without_rendering()
    legends = [(ax.get_legend(), ax) for ax in figure.axes if ax.get_legend()] + [(lg, None) for lg in figure.legends]
    found = []
    for legend, owner in legends:
        if not legend.get_visible():
            continue
        box = _box(legend, renderer)
        for ax in figure.axes:
            xy = _data_points(ax)
            covered = ((xy[:, 0] > box.x0) & (xy[:, 0] < box.x1) & (xy[:, 1] > box.y0) & (xy[:, 1] < box.y1)).sum()
            if covered:
                where = repr(owner.get_title()) if owner is not None else "the figure"
                found.append(f"the legend of {where} covers {int(covered)} points of the panel {ax.get_title()!r}")
    return found


def label_overlaps(figure, drawn: bool = False) -> list[str]:
    """Each pair of annotations (``ax.text``, ``ax.annotate``) of one panel whose boxes overlap.  The figure is drawn
    first, unless ``drawn`` says it was, unchanged since."""
    renderer = figure.canvas.get_renderer()
    if not drawn:
        figure.draw_without_rendering()
    found = []
    for ax in figure.axes:
        texts = [t for t in ax.texts if t.get_visible() and t.get_text().strip()]
        boxes = [_box(t, renderer) for t in texts]
        for i in range(len(texts)):
            for j in range(i + 1, len(texts)):
                if boxes[i].overlaps(boxes[j]):
                    found.append(f"the labels {texts[i].get_text()!r} and {texts[j].get_text()!r} of the panel "
                                 f"{ax.get_title()!r} overlap")
    return found


#: Matplotlib's mathtext draws a superscript or subscript at 70% of its text's size.
SCRIPT_SHRINK = 0.7
_SCRIPTED = re.compile(r"\$[^$]*[\^_][^$]*\$")


def _smallest_glyph(text) -> float:
    """A text's smallest glyph [pt]: its size, or 70% of it where mathtext raises or lowers a part."""
    return text.get_fontsize() * (SCRIPT_SHRINK if _SCRIPTED.search(text.get_text()) else 1.0)


def small_texts(figure) -> list[str]:
    """Each text with a glyph smaller than :data:`MIN_FONT_PT` (superscripts and subscripts included)."""
    return [f"{t.get_text()!r} is {_smallest_glyph(t):.3g} pt" for t in _texts(figure)
            if _smallest_glyph(t) < MIN_FONT_PT]


def not_a_number_texts(figure) -> list[str]:
    """Each text that shows "nan" or "inf" where a number or words should be."""
    return [repr(t.get_text()) for t in _texts(figure) if _NOT_A_NUMBER.search(t.get_text())]


def check_figure(figure, name: str) -> None:
    """Refuse a figure that breaks a rule of this module, with every break named.  The figure is drawn once, and
    every rule reads that drawing (a draw is most of a figure's time)."""
    figure.draw_without_rendering()  # tick labels get their text, and every artist its place, when drawn
    problems = [*(f"text {p}, under the {MIN_FONT_PT:g} pt minimum" for p in small_texts(figure)),
                *(f"text {p} shows a missing number" for p in not_a_number_texts(figure)),
                *legend_overlaps(figure, drawn=True), *label_overlaps(figure, drawn=True)]
    if problems:
        shown = "; ".join(problems[:6]) + (f"; and {len(problems) - 6} more" if len(problems) > 6 else "")
        raise ValueError(f"figure {name!r}: {shown}")


def check_width(width_in: float, name: str) -> None:
    """Refuse a saved figure wider than :data:`MAX_WIDTH_IN`."""
    if width_in > MAX_WIDTH_IN + 1e-9:
        raise ValueError(f"figure {name!r} is {width_in:.2f} in wide, more than the {MAX_WIDTH_IN:g} in that the "
                         "report's column shows unscaled")
