"""The report a reader can use: the verdict on the first screen, every figure's text legible at a phone's and a
laptop's width, a page of bounded length whose folded parts open from their links, unique ids, no "nan", legends
and labels clear of the data, and build outputs that never make the checkout dirty."""

import base64
import html
import re
import subprocess
from collections import Counter
from pathlib import Path

import browser
import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from replication.engine.legibility import (  # noqa: E402
    MIN_FONT_PT,
    check_figure,
    check_width,
    label_overlaps,
    legend_overlaps,
    not_a_number_texts,
    small_texts,
)

ROOT = Path(__file__).resolve().parents[1]
#: The smallest text a reader is asked to read [CSS px], and the page's longest with everything folded [CSS px].
MIN_TEXT_PX = 9.0
MAX_FOLDED_PX = 25_000


def _measure(built, width, script, tmp_path):
    if browser.chromium() is None:
        pytest.skip("Chromium is not installed (.ci/run installs Debian's chromium package)")
    return browser.measure(built[0], width, script, tmp_path)


# --- the checks every saved figure passes -------------------------------------------------------------------


def test_a_legend_over_the_data_is_found_and_one_beside_it_is_not():
    fig, ax = plt.subplots(figsize=(4, 3))
    ax.plot(np.linspace(0, 1, 50), np.linspace(0, 1, 50), "o-", label="rising")
    ax.legend(loc="upper left")  # the line passes under the upper left corner? no: it rises to the upper right
    assert legend_overlaps(fig) == []
    ax.get_legend().remove()
    ax.legend(loc="center")  # the line runs through the middle
    found = legend_overlaps(fig)
    assert len(found) == 1 and "covers" in found[0]
    plt.close(fig)


def test_overlapping_labels_small_text_nan_and_too_wide_figures_are_refused():
    fig, ax = plt.subplots(figsize=(4, 3))
    ax.plot([0, 1], [0, 1])
    ax.annotate("first", (0.5, 0.5))
    ax.annotate("second", (0.5, 0.5))
    assert len(label_overlaps(fig)) == 1
    ax.set_title("seed 5: nan cells", fontsize=MIN_FONT_PT - 1)
    fig.draw_without_rendering()
    assert small_texts(fig) == [f"'seed 5: nan cells' is {MIN_FONT_PT - 1:g} pt"]
    assert not_a_number_texts(fig) == ["'seed 5: nan cells'"]
    with pytest.raises(ValueError, match="figure 'probe': .*under the 7.5 pt minimum.*missing number.*overlap"):
        check_figure(fig, "probe")
    ax.set_title(r"$10^{-3}$", fontsize=MIN_FONT_PT)  # a superscript is drawn at 70% of its label
    assert small_texts(fig) and "finance" not in " ".join(not_a_number_texts(fig))
    with pytest.raises(ValueError, match="12.00 in wide"):
        check_width(12.0, "probe")
    check_width(11.0, "probe")
    plt.close(fig)


def _threshold_figure(monkeypatch, median: float):
    """Fig. 8's threshold figure for one placement whose TD median is ``median`` cells."""
    import sys
    from types import SimpleNamespace

    import pandas as pd

    from replication.config import Config

    sys.path.insert(0, str(ROOT / "figures"))
    import fig8_thresholds

    config = Config.quick_config()
    curve = pd.DataFrame([{"reading": "default", "measure": measure, "series": "rotation", "angle_deg": 45.0,
                           "back_m": 0.0, "right_m": 0.0, "threshold": t, "success_rate": float(t > 1)}
                          for measure in ("rms_cells", "relative_corner_rms") for t in (0.25, 0.5, 1.0, 2.0, 3.0)])
    summary = pd.DataFrame([{"reading": "default", "series": "rotation", "angle_deg": 45.0, "back_m": 0.0,
                             "right_m": 0.0, "method": method, "median_rms_cells": value,
                             "median_relative_corner_rms": value}
                            for method, value in (("td", median), ("oracle_affine", 0.5), ("region_affine", 0.7))])
    saved = {}
    out = SimpleNamespace(figure=lambda fig, name, **kw: saved.setdefault(name, fig))
    ctx = SimpleNamespace(config=config, out=out,
                          result=lambda name: {"threshold-tables": SimpleNamespace(curve=curve),
                                               "sweep-summary": summary}[name])
    monkeypatch.setattr(fig8_thresholds.plt, "close", lambda fig: None)
    fig8_thresholds.make(ctx)
    return saved["fig8_thresholds"]


def test_a_median_beyond_the_thresholds_is_drawn_hollow_on_the_edge_with_its_value(monkeypatch):
    fig = _threshold_figure(monkeypatch, 4.02)
    ax = fig.axes[0]
    words = [t.get_text() for t in ax.texts]
    assert any("4.02" in w for w in words), words
    heads = [line for line in ax.lines if line.get_marker() == ">"]
    assert heads and all(line.get_markerfacecolor() == "none" for line in heads)
    assert np.isclose(heads[0].get_xdata()[0], 3.0)  # on the right edge of the range
    inside = _threshold_figure(monkeypatch, 1.5)
    assert not any("1.5" in t.get_text() for t in inside.axes[0].texts)


# --- the built report ---------------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("width", browser.WIDTHS)
def test_every_figure_text_is_at_least_9_px_at_a_phone_s_and_a_laptop_s_width(built, tmp_path, width):
    figures = _measure(built, width, browser.TEXT_SIZES, tmp_path)["figures"]
    assert len(figures) >= 10
    assert [f["name"] for f in figures if not f["svg"]] == []  # every figure's text can be measured
    small = {f["name"]: (f["min"], f["small"]) for f in figures if f["min"] < MIN_TEXT_PX}
    assert small == {}, small
    # the page never shows a figure below its natural size: a phone scrolls it in its box
    assert all(f["shown"] >= f["natural"] - 1 for f in figures), figures


@pytest.mark.slow
def test_the_page_folded_is_short_and_never_wider_than_the_window(built, tmp_path):
    size = _measure(built, 1280, browser.PAGE_SIZE, tmp_path)
    assert size["folded"] <= MAX_FOLDED_PX and size["width"] <= 1280, size


@pytest.mark.slow
@pytest.mark.parametrize("width", browser.WIDTHS)
def test_the_verdict_box_fits_the_first_screen_at_1280_and_the_first_two_at_390(built, tmp_path, width):
    first = _measure(built, width, browser.FIRST_SCREEN, tmp_path)
    screens = 1 if width == 1280 else 2
    assert first["lines"] >= 3 and first["image"] is not None, first
    assert first["bottom"] <= screens * browser.SCREEN[width], first
    assert first["width"] <= width, first


@pytest.mark.slow
def test_every_figure_opens_with_one_click_from_the_figure_index(built, tmp_path):
    """Each link of the figure index shows its figure, opening the folded section around it."""
    measured = _measure(built, 1280, r"""
const links = Array.from(d.querySelectorAll('#figure-index + ul > li > a:first-child'));
const shown = [];
for (const a of links) {
  d.querySelectorAll('details').forEach(x => x.open = false);
  a.click();
  const target = d.getElementById(a.getAttribute('href').slice(1));
  const img = target && target.querySelector('img');
  const box = img ? img.getBoundingClientRect() : null;
  shown.push([a.getAttribute('href'), !!box && box.height > 0 && box.top < w.innerHeight && box.bottom > 0]);
}
document.title = JSON.stringify({links: shown});""", tmp_path)
    assert len(measured["links"]) >= 10
    assert [href for href, ok in measured["links"] if not ok] == []


@pytest.mark.slow
def test_every_id_on_the_page_is_unique(built):
    ids = Counter(re.findall(r'\bid="([^"]+)"', built[0].read_text()))
    assert [i for i, n in ids.items() if n > 1] == []


def _svg_texts(text: str) -> list[str]:
    """Every text drawn in the page's SVG figures (matplotlib writes each as a comment in its text group)."""
    found = []
    for data in re.findall(r'src="data:image/svg\+xml;base64,([^"]+)"', text):
        svg = base64.b64decode(data).decode()
        found += re.findall(r'<g id="text_\d+">\s*<!-- (.*?) -->', svg, flags=re.S)
    return found


@pytest.mark.slow
def test_no_figure_title_or_caption_shows_nan(built):
    text = built[0].read_text()
    drawn = _svg_texts(text)
    assert len(drawn) > 100
    captions = [html.unescape(re.sub(r"<[^>]+>", "", c)) for c in re.findall(r"<figcaption>(.*?)</figcaption>", text,
                                                                            flags=re.S)]
    shows_nan = re.compile(r"(?<![A-Za-z])(nan|inf)(?![A-Za-z])", re.IGNORECASE)
    assert [t for t in drawn + captions if shows_nan.search(t)] == []


@pytest.mark.slow
def test_no_text_of_the_page_is_escaped_twice(built):
    """A caption's words reach the reader as written: an apostrophe is not shown as &#39; (a template's value
    escaped when the caption is rendered, and again when the page places it)."""
    text = built[0].read_text()
    twice = re.findall(r".{0,40}&amp;(?:#\d+|#x[0-9a-fA-F]+|amp|lt|gt|quot);.{0,20}", text)
    assert twice == []
    captions = " ".join(re.findall(r"<figcaption>(.*?)</figcaption>", text, flags=re.S))
    assert "&#39;" in captions or "'" in captions  # the captions do hold apostrophes, so the test can fail


@pytest.mark.slow
def test_every_caption_begins_with_what_its_figure_shows(built):
    """No caption starts by naming a figure ("Fig. 8 regenerated ..."); those of Figs. 3, 4, 7, 8 and the ablation
    begin with a sentence carrying a number of this build."""
    text = built[0].read_text()
    captions = dict(re.findall(r'<figure id="([^"]+)">.*?<figcaption><strong>[^<]*</strong>\s*(.*?)</figcaption>',
                               text, flags=re.S))
    assert captions
    assert [name for name, c in captions.items() if re.match(r"(Fig\.|Figure)\s*\d", c)] == []
    for name in ("fig3_viewer", "fig4_values", "fig5_view", "fig7_trajectories", "fig8_success", "view_ablation"):
        words = re.sub(r"\bFigs?\. (?=\d)", "Fig ", html.unescape(re.sub(r"<[^>]+>", "", captions[name])))
        first = words.split(". ")[0]
        assert not first.startswith("Fig"), (name, first)
        assert re.search(r"\d", first), (name, first)


@pytest.mark.slow
def test_claim_cards_carry_their_reading_in_their_title(built):
    text = built[0].read_text()
    rows = re.findall(r'<td data-label="claim" class="claim-name">(.*?)</td><td data-label="reading" '
                      r'class="claim-reading">(.*?)</td>', text, flags=re.S)
    assert rows
    assert all(f'<span class="card-reading"> ({reading} reading{"s" if reading == "both" else ""})</span>' in name
               for name, reading in rows)


@pytest.mark.slow
def test_the_readings_section_defines_each_reading_the_claims_name(built):
    text = built[0].read_text()
    section = text[text.index('<h2 id="readings"'):text.index("<h2", text.index('<h2 id="readings"') + 5)]
    claimed = set(re.findall(r'class="claim-reading">(.*?)</td>', text)) - {"both"}
    defined = set(re.findall(r"<li><strong>(.*?)</strong>:", section[section.index('id="three-readings"'):]))
    assert claimed and claimed <= defined, (claimed, defined)


def _paragraphs(text: str) -> list[str]:
    text = re.sub(r"<(table|pre|code|script|style|ul)\b.*?</\1>", " ", text, flags=re.S)
    return [html.unescape(re.sub(r"<[^>]+>", " ", p)) for p in re.findall(r"<p\b[^>]*>(.*?)</p>", text, flags=re.S)]


#: The words a repeated phrase must carry besides function words to count as repeated.
_FUNCTION = set("a an the of in on at to by and or is are be its it as with for from that this which than under "
                "over each every one two three per where when not no".split())


@pytest.mark.slow
def test_no_phrase_is_repeated_within_a_paragraph(built):
    """No phrase (a run of six words, four of them content words: not function words, not numbers) appears twice in
    one paragraph."""
    repeated = []
    for paragraph in _paragraphs(built[0].read_text()):
        words = re.findall(r"[\w.=/-]+", paragraph.lower())
        grams = Counter(tuple(words[i:i + 6]) for i in range(len(words) - 5))
        repeated += [" ".join(g) for g, n in grams.items()
                     if n > 1 and sum(w not in _FUNCTION and not re.fullmatch(r"[\d.]+", w) for w in g) >= 4]
    assert repeated == []


@pytest.mark.slow
def test_a_build_in_a_fresh_clone_leaves_its_tree_clean(tmp_path):
    """Everything a build writes into a checkout (reports/, its staging folder while it runs, the cache) is ignored
    by git: a fresh clone's own build records git_dirty false, and leaves git status empty."""
    import json
    import os
    import sys

    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    # the clone's own package (the current folder comes first on sys.path), default output and cache folders
    subprocess.run([sys.executable, "-m", "replication", "figures", "--quick", "--only", "fig4"], cwd=clone,
                   check=True, capture_output=True, env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")})
    provenance = json.loads((clone / "reports" / "provenance.json").read_text())
    assert provenance["git_dirty"] is False, provenance.get("git_changes")
    assert (clone / "reports" / "verification.json").exists() and (clone / ".cache").is_dir()
    status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"], cwd=clone,
                            capture_output=True, text=True, check=True).stdout
    assert status == ""
