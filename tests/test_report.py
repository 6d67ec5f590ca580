"""The pipeline and the report: built from stored results, self-contained, deterministic, resumable, citable."""

import html
import json
import os
import re
import subprocess
from pathlib import Path

import browser
import pandas as pd
import pytest
from helpers import tiny_config

from replication.build import build, make_pipeline
from replication.config import Config
from replication.engine.cache import Cache
from replication.engine.output import Output
from replication.engine.pipeline import Call, Pipeline
from replication.experiments.results import RunSpec
from replication.experiments.sweeps import readings, sweep_placements
from replication.report.page import FOLD_ROWS, THUMBNAIL, element_id, render
from replication.report.provenance import collect
from replication.studies import STAGES

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_report_has_every_figure_claim_and_provenance(built):
    index, _, out = built
    text = index.read_text()
    for name in ("fig3_viewer", "fig4_values", "fig5_view", "fig6_view", "view_ablation", "fig7_trajectories",
                 "fig8_success", "fig8_thresholds", "purpose_recognition", "purpose_recognition_sweep",
                 "purpose_robustness", "in-short", "threshold-pattern"):
        assert f'id="{name}"' in text, name
    for section in ("claims", "decisions", "provenance", "cite", "method"):
        assert f'id="{section}"' in text
    assert "Fig. 4: shape of the value functions" in text
    assert "Rotation around the table: success up to 105 degrees" in text
    assert 'id="quick-banner"' in text
    for table in ("scene.json", "values.csv", "fig5_learning.csv", "fig6_learning.csv", "view_ablation.csv",
                  "sweep.csv", "sweep_summary.csv", "recognition.csv.gz", "imitation.csv.gz", "imitation_summary.csv",
                  "threshold_curve.csv", "threshold_pattern.csv", "robustness.csv"):
        assert (out / "tables" / table).exists(), table
    assert (out / "provenance.json").exists()


@pytest.mark.slow
def test_report_rebuilds_from_stored_results_without_recomputing(built, tmp_path):
    _, cache, _ = built
    pipeline = make_pipeline(tiny_config(), tmp_path, cache)
    assert Path(pipeline.result("report")).exists()
    cached = {name: s for name, s in pipeline.stats.items() if STAGES.get(name) and STAGES[name].cached}
    assert {"values", "view-run", "rendered-check", "viewer-frames"} <= set(cached)
    assert all(s.computed == 0 and s.loaded > 0 for s in cached.values()), cached


@pytest.mark.slow
def test_a_report_shows_only_what_its_own_build_made(tmp_path):
    """A sweep built into the same folder by an earlier build, with another seed, is not in the report."""
    out, cache = tmp_path / "R", Cache(tmp_path / "cache")
    build(tiny_config(), out_dir=out, cache=cache, only=["fig7"])
    assert (out / "tables" / "sweep_summary.csv").exists()
    index = build(tiny_config(seed=7), out_dir=out, cache=cache, only=["fig4"])
    text = index.read_text()
    assert "Fig. 4: shape of the value functions" in text
    assert "Rotation around the table: success up to 105 degrees" not in text and "fig8_success" not in text
    provenance = (out / "provenance.json").read_text()
    assert '"seed": 7' in provenance and '"sweep"' not in provenance


@pytest.mark.slow
def test_report_is_self_contained(built):
    """Figures are embedded; the only links out of the page go to the tables and full-size figures this build
    wrote beside it."""
    index, _, out = built
    text = index.read_text()
    sources = re.findall(r'\b(?:src|href)="([^"]*)"', text)
    assert any(s.startswith("data:image/") for s in sources), "no images found"
    outside = [s for s in sources if not (s.startswith(("data:", "#")) or s.startswith(("tables/", "figures/")))]
    assert outside == []
    missing = [s for s in sources if s.startswith(("tables/", "figures/")) and not (out / s).is_file()]
    assert missing == []
    assert "http://" not in re.sub(r"http://www\.w3\.org[^\"' ]*", "", text.split("</style>", 1)[1]).split("<pre>")[0]


@pytest.mark.slow
def test_every_internal_link_and_decision_resolves(built):
    text = built[0].read_text()
    ids = set(re.findall(r'\bid="([^"]+)"', text))
    targets = set(re.findall(r'href="#([^"]+)"', text))
    assert targets - ids == set(), sorted(targets - ids)
    assert {f"decision-{n}" for n in range(1, 24)} <= ids
    # no "decision N" is left without its link (outside links, code and listings)
    from replication.report.page import link_decisions

    assert link_decisions(text) == text
    assert len(re.findall(r'href="#decision-\d+"', text)) >= 10


def _in_chromium(page: Path, width: int, script: str, tmp_path: Path) -> str:
    """Open ``page`` at a window ``width`` px wide; ``script`` sets ``document.title`` on load, which is returned."""
    if browser.chromium() is None:
        pytest.skip("Chromium is not installed (.ci/run installs Debian's chromium package)")
    return browser.run_in_chromium(page, width, script, tmp_path)


@pytest.mark.slow
def test_every_figure_loads_in_headless_chromium(built, tmp_path):
    title = _in_chromium(built[0], 1280, """
  const imgs = Array.from(document.images);
  const bad = imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.alt);
  document.title = 'IMAGES ' + imgs.length + ' BAD ' + bad.length + ' ' + bad.join(',');""", tmp_path)
    images, bad = re.match(r"IMAGES (\d+) BAD (\d+)", title).groups()
    assert int(images) >= 7 and int(bad) == 0, title


@pytest.mark.slow
@pytest.mark.parametrize("width", [1280, 390])
def test_the_page_is_never_wider_than_the_window(built, tmp_path, width):
    """At a desktop and a phone width, nothing makes the page scroll sideways (wide tables scroll in their box),
    and figures use the content width. The page is opened in a frame exactly ``width`` CSS px wide (headless
    Chromium does not open windows narrower than 500 px), with every folded table opened."""
    frame = tmp_path / f"frame-{width}.html"
    frame.write_text(f'<!DOCTYPE html><html><head><title>probe</title></head><body style="margin:0">'
                     f'<iframe id="f" src="{built[0].as_uri()}" style="border:0;width:{width}px;height:900px">'
                     "</iframe></body></html>")
    title = _in_chromium(frame, 1300, """
  const w = document.getElementById('f').contentWindow, d = w.document;
  d.querySelectorAll('details').forEach(x => x.open = true);
  const content = d.body.clientWidth;
  const narrow = Array.from(d.querySelectorAll('figure img')).filter(i => i.clientWidth < 0.9 * (content - 40));
  document.title = JSON.stringify({page: d.documentElement.scrollWidth, window: w.innerWidth,
                                   content: content, narrow: narrow.map(i => i.alt)});""", tmp_path)
    measured = json.loads(title)
    assert measured["window"] == width, measured
    assert measured["page"] <= width, measured
    assert measured["narrow"] == [], measured


@pytest.mark.slow
def test_long_tables_are_folded_with_their_csv(built):
    text = built[0].read_text()
    for block in re.findall(r'<div class="table" id="[^"]+">.*?</div></div>', text, flags=re.S):
        assert block.count("<tr") <= FOLD_ROWS + 1, block[:200]
    folded = re.findall(r'<details class="table" id="([^"]+)"><summary>.*?<a href="(tables/[^"]+\.csv)">', text)
    assert folded, "no table was long enough to fold"


@pytest.mark.slow
def test_the_text_follows_the_configuration(built, tmp_path):
    """Flip defaults (eq. 7's granularity, the number of demonstrations): the report's text follows them."""
    _, cache, _ = built
    flipped = tiny_config().replace(view={"granularity": "demo", "demos": 140})
    index = build(flipped, out_dir=tmp_path, cache=cache, only=["fig4", "fig5_6_a"])
    text = index.read_text()
    row = re.search(r"<code>view\.granularity</code></td><td>(\w+)</td>", text)
    assert row and row.group(1) == "demo"
    assert re.search(r"<code>view\.demos</code></td><td>140</td>", text)
    assert "after 140 demonstrations" not in text  # the standardised learner watched some without learning
    learned = re.findall(r"TD [0-9.]+ cells after (\d+) demonstrations", text)
    assert learned and all(int(n) == 140 - flipped.view.standardise_demos for n in learned), learned


def test_quick_run_is_marked_and_full_run_is_not(tmp_path):
    for config, marked in ((Config.quick_config(), True), (Config(), False)):
        html = render(config, Output(tmp_path, config), collect(config, {}, ROOT), [], [])
        assert ('id="quick-banner"' in html) is marked


def _sweep_table(config: Config, cache: Cache) -> pd.DataFrame:
    return Pipeline(config, STAGES, cache).result("sweep").table().drop(columns=["seconds"])


@pytest.mark.slow
def test_same_seeds_write_identical_tables(tmp_path):
    """Two runs from scratch (separate caches) give the same tables, apart from wall-time columns."""
    config = tiny_config(seed=3)
    pd.testing.assert_frame_equal(_sweep_table(config, Cache(tmp_path / "a")), _sweep_table(config, Cache(tmp_path / "b")))


@pytest.mark.slow
def test_interrupted_sweep_resumes_to_the_same_table(tmp_path):
    config = tiny_config(seed=1)
    uninterrupted = _sweep_table(config, Cache(tmp_path / "fresh"))
    cache = Cache(tmp_path / "resumed")
    calls = [Call("view-run", c, RunSpec(p, s)) for c in readings(config).values() for _, p in sweep_placements(config)
             for s in range(config.evaluation.seeds)]
    Pipeline(config, STAGES, cache).compute(calls[: len(calls) // 2], "half")  # the run stopped half way
    finished = {path.name for path in (cache.directory / "view-run").glob("*.npz")}
    resumed = Pipeline(config, STAGES, cache)
    table = resumed.result("sweep").table().drop(columns=["seconds"])
    assert resumed.stats["view-run"].loaded == len(finished) == len(calls) // 2
    assert resumed.stats["view-run"].computed == len(calls) - len(calls) // 2
    pd.testing.assert_frame_equal(uninterrupted, table)


def test_citation_file_is_valid_cff():
    result = subprocess.run(["cffconvert", "--validate", "-i", str(ROOT / "CITATION.cff")],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Takahashi" in (ROOT / "CITATION.cff").read_text()


@pytest.mark.slow
def test_the_learned_T_scores_alike_on_rendered_and_projected_triangles(built):
    """Perception agrees within 0.5 px, so the learned T's triangle error must agree within a small fraction of a
    cell whether the triangle is rendered or projected (it did not when the check misread T's coordinates)."""
    _, _, out = built
    summary = pd.read_csv(out / "tables" / "view_summary.csv")
    assert len(summary) == 2
    gap = (summary.td_rms_cells_rendered_triangle - summary.td_rms_cells).abs()
    assert (gap < 0.1).all(), summary[["configuration", "td_rms_cells", "td_rms_cells_rendered_triangle"]]


@pytest.mark.slow
def test_the_purpose_section_states_the_tables_numbers(built):
    """The recognition and imitation numbers in the "Beyond the paper" section are those of its CSV tables."""
    index, _, out = built
    text = index.read_text()
    section = text[text.index('id="purpose"'):text.index('id="deviations"')]
    summary = pd.read_csv(out / "tables" / "recognition_summary.csv")
    half = summary[(summary.reading == "default") & (summary.fraction == "0.5") & (summary.angle_deg == 105.0)
                   & (summary["map"] == "learned") & (summary["rule"] == "rising")].iloc[0]
    assert f"{half.accuracy:.0%} ({half.accuracy_lo:.0%}-{half.accuracy_hi:.0%})" in section
    imitation = pd.read_csv(out / "tables" / "imitation_summary.csv")
    row = imitation[(imitation.reading == "default") & (imitation.configuration == "fig6")
                    & (imitation["map"] == "learned")].iloc[0]
    assert f"{row.success_rate:.0%} ({row.success_lo:.0%}-{row.success_hi:.0%})" in section
    assert f"<td>{row.start_error_median_cells:.1f}</td>" in section
    config = tiny_config()
    assert f"held-out set of {config.evaluation.heldout_demos} demonstrations" in section


@pytest.mark.slow
def test_the_report_states_its_verification_and_both_citations(built):
    from replication.report.citation import citations

    index, _, out = built
    text = html.unescape(index.read_text())
    status = re.search(r'id="verification-status">(.*?)</p>', text, flags=re.S)
    assert status and "not comparable" in status.group(1)  # the tests' tiny configuration is not archived
    assert json.loads((out / "verification.json").read_text())["status"] == "not comparable"
    cff = citations()
    assert cff.package_bibtex in text and cff.paper_bibtex in text
    assert f"(version {cff.version})" in text


@pytest.mark.slow
def test_the_first_screen_says_in_words_whether_each_claim_holds(built):
    """One sentence per claim of Figs. 5-8 before the claims table, whose verdicts are the table's; no verdict
    softens a claim that does not hold."""
    from replication.studies.claims import CLAIMS

    index, _, out = built
    text = index.read_text()
    first = text[text.index('id="in-short"'):text.index('class="list claims"')]
    table = text[text.index('class="list claims"'):text.index("</table>", text.index('class="list claims"'))]
    for claim in CLAIMS:
        sentence = re.search(rf'id="sentence-{claim.key}">(.*?)</p>', first, flags=re.S).group(1)
        assert f"The paper claims {claim.claimed}" in sentence
        assert sentence.count("geometrically") >= 1 and sentence.count("by imitation") >= 1
    assert "partly reproduced" not in text
    sweep = pd.read_csv(out / "tables" / "sweep_summary.csv")
    # the header, Fig. 4, and each claim under each reading
    assert table.count("<tr>") == 1 + 1 + len(CLAIMS) * sweep.reading.nunique()
    parallel = sweep[(sweep.method == "td") & (sweep.series == "parallel") & (sweep.reading == "default")]
    rate = parallel.iloc[0]
    assert f"{rate.successes:.0f} of {rate.seeds:.0f} seeds ({rate.success_lo:.0%}-{rate.success_hi:.0%})" in table


def _numbers_of(value, out: list) -> None:
    """Every number in a result, a finding or the configuration, however nested."""
    import dataclasses

    import numpy as np

    if isinstance(value, bool) or value is None or isinstance(value, str):
        return
    if isinstance(value, int | float | np.integer | np.floating):
        out.append(float(value))
    elif dataclasses.is_dataclass(value):
        for f in dataclasses.fields(value):
            _numbers_of(getattr(value, f.name), out)
    elif isinstance(value, dict):
        for k, v in value.items():
            _numbers_of(k, out)
            _numbers_of(v, out)
    elif isinstance(value, list | tuple | set):
        for v in value:
            _numbers_of(v, out)
    elif isinstance(value, np.ndarray) and value.dtype.kind in "iuf":
        out.extend(value.astype(float).ravel().tolist())
    elif isinstance(value, pd.DataFrame):
        out.extend(value.select_dtypes("number").to_numpy(float).ravel().tolist())


@pytest.mark.slow
def test_every_number_in_the_reports_prose_is_a_finding_a_table_or_the_configuration(built, tmp_path):
    """The sentences and captions state no number that the build did not compute: each is, at its printed
    precision, a value of a finding, of a table the build wrote, or of the configuration (or a hundred times one,
    for percentages)."""
    import numpy as np

    from replication.studies.claims import claims

    index, cache, out = built
    # the findings and summaries again, from the build's cache (no figure is drawn): the numbers its report states
    pipeline = make_pipeline(tiny_config(), tmp_path, cache)
    known: list[float] = []
    for name in [n for n in pipeline.stages if n.startswith("findings-")] + [
            "sweep-summary", "imitation-tables", "threshold-tables", "values-summary", "view-summary",
            "mechanism-summaries"]:
        _numbers_of(pipeline.result(name), known)
    _numbers_of(claims(pipeline.products["values-summary"], pipeline.products["sweep-summary"],
                       pipeline.products["imitation-tables"].summary), known)
    _numbers_of(pipeline.config, known)
    for path in (out / "tables").iterdir():
        if path.suffix in (".csv", ".gz"):
            _numbers_of(pd.read_csv(path), known)
    values = np.unique(np.abs(np.array([v for v in known if np.isfinite(v)])))
    values = np.unique(np.concatenate([values, 100 * values]))
    page = index.read_text()
    body = page[page.index('<h2 id="claims"'):page.index('<h2 id="deviations"')]
    body = re.sub(r"<(table|pre|code|script|style)\b.*?</\1>", " ", body, flags=re.S)
    prose = html.unescape(re.sub(r"<[^>]+>", " ", body))
    prose = re.sub(r"\d{4}-\d{2}-\d{2}T[\d:]+Z", " ", prose)  # when an archived study was made
    # labels, not measurements: figure, section, equation and decision numbers, rule names
    prose = re.sub(r"\b(Figs?\.|Sec\.|eqs?\.|decisions?|rule|Rule|seeds?|[Ss]ection)\s*[\d(][\w().,\- ]*?(?=[;:,.)]?\s|$)",
                   " ", prose)
    prose = re.sub(r"\b\d+(?:\.\d+)?-\d+(?:\.\d+)?\b", lambda m: m.group(0).replace("-", " "), prose)
    unknown, tokens = [], re.findall(r"(?<![\w.])-?\d[\d,]*(?:\.\d+)?(?:e[-+]?\d+)?%?", prose)
    assert len(tokens) > 200  # the report's prose states hundreds of numbers; every one is checked
    for token in tokens:
        number = token.rstrip("%").replace(",", "")
        decimals = len(number.split(".")[1].split("e")[0]) if "." in number else 0
        x = abs(float(number))
        tolerance = (0.5 * x if "e" in number else 0.5 * 10**-decimals) * (1 + 1e-9) + 1e-12
        i = np.searchsorted(values, x - tolerance)
        if not (i < len(values) and values[i] <= x + tolerance):
            unknown.append(token)
    assert not unknown, f"numbers in the prose that nothing computed: {sorted(set(unknown))[:30]}"


# --- A report readers can use on a laptop and on a phone (issue 18) ---------------------------------------------

def _log_figure(values, scale="y"):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([1.0, 2.0, 3.0][: len(values)], values) if scale == "y" else ax.plot(values, [1.0, 2.0, 3.0][: len(values)])
    ax.axhline(0.5 if scale == "y" else 0.0)  # across the axes: its other coordinate is the axes', not data
    ax.axvline(0.0 if scale == "y" else 0.5)
    getattr(ax, f"set_{scale}scale")("log")
    ax.tick_params(which="both", labelsize=11)  # the powers of ten's superscripts above the smallest text a figure may have
    return fig


@pytest.mark.parametrize(("values", "refused"), [
    ([1.0, 2.0, 3.0], False), ([0.0, 2.0, 3.0], True), ([1.0, float("nan"), 3.0], True),
    ([1.0, float("inf"), 3.0], True), ([-1.0, 2.0, 3.0], True)])
@pytest.mark.parametrize("scale", ["x", "y"])
def test_no_zero_negative_or_non_finite_value_reaches_a_log_axis(tmp_path, values, refused, scale):
    """Output.figure refuses such a figure, naming it; lines across the axes are data on one axis only. Every
    figure of the build passes through the same check (the built report in the other tests)."""
    import matplotlib.pyplot as plt

    out = Output(tmp_path / "out", tiny_config())
    fig = _log_figure(values, scale)
    try:
        if refused:
            with pytest.raises(ValueError, match=rf"figure 'probe'.*log {scale} axis"):
                out.figure(fig, "probe", section="view", caption="c", script="s", tables=(), seeds="s")
            assert not (tmp_path / "out" / "figures" / "probe.svg").exists()
        else:
            out.figure(fig, "probe", section="view", caption="c", script="s", tables=(), seeds="s")
    finally:
        plt.close(fig)


def test_a_band_on_a_log_axis_is_checked_by_its_drawn_vertices(tmp_path):
    """fill_between's closing vertex and a collection's default offset (0, 0) are not data."""
    import matplotlib.pyplot as plt

    out = Output(tmp_path / "out", tiny_config())
    fig, ax = plt.subplots()
    ax.fill_between([1.0, 2.0], [0.5, 0.6], [1.0, 2.0])
    ax.set_yscale("log")
    ax.tick_params(which="both", labelsize=11)
    out.figure(fig, "band", section="view", caption="c", script="s", tables=(), seeds="s")
    ax.fill_between([1.0, 2.0], [0.0, 0.6], [1.0, 2.0])
    with pytest.raises(ValueError, match="figure 'band'"):
        out.figure(fig, "band", section="view", caption="c", script="s", tables=(), seeds="s")
    plt.close(fig)


def test_a_figure_drawn_aside_is_the_figure_drawn_here_and_refused_alike(tmp_path, monkeypatch):
    """Output.draw_aside (a build whose calls run elsewhere): the same bytes as drawn in this process; a figure that
    breaks a rule is refused when the build collects its figures, by name; one that cannot be pickled (a lambda in
    an artist), or that the figures' process cannot load, is drawn here."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    from replication.engine import output

    def probe(title_pt=10.0, formatter=None):
        fig, ax = plt.subplots(figsize=(3, 2))
        ax.plot([0, 1, 2], [1, 3, 2], "o-")
        ax.set_title("probe", fontsize=title_pt)
        if formatter is not None:
            ax.yaxis.set_major_formatter(formatter)
        return fig

    def save(out, fig, name):
        return out.figure(fig, name, section="view", caption="c", script="s", tables=(), seeds="s")

    here, aside = Output(tmp_path / "here", tiny_config()), Output(tmp_path / "aside", tiny_config())
    aside.draw_aside = True
    # this process's settings go with each figure: a salt of SVG ids other than matplotlib's random one is drawn there
    monkeypatch.setitem(plt.rcParams, "svg.hashsalt", "probe")
    try:
        for out in (here, aside):
            save(out, probe(), "plain")
            save(out, probe(formatter=FuncFormatter(lambda value, _: f"{value:g}")), "lambda")
        assert [a.data is None for a in aside.artifacts] == [True, False]  # the lambda's figure, drawn at once here
        aside.drawn()
        assert all(a.data == b.data == b.path.read_bytes() for a, b in zip(here.artifacts, aside.artifacts,
                                                                           strict=True))
        drawer = next(iter(aside._drawer._processes))  # it yields the CPU to the build's calls
        assert os.getpriority(os.PRIO_PROCESS, drawer) == output.DRAWER_NICENESS
        save(aside, probe(title_pt=5.0), "small")
        with pytest.raises(ValueError, match=r"figure 'small': text 'probe' is 5 pt"):
            aside.drawn()
        monkeypatch.setattr(output, "_pickled", lambda figure: b"not a figure")  # the other process cannot load it
        drawn = save(aside, probe(), "unloadable")
        aside.drawn()
        assert drawn.data == here.artifacts[0].data
    finally:
        here.discard()
        aside.discard()
        plt.close("all")


@pytest.mark.slow
def test_every_table_file_the_build_writes_is_linked_from_the_page(built):
    index, _, out = built
    text = index.read_text()
    files = sorted(p.relative_to(out).as_posix() for p in (out / "tables").iterdir())
    unlinked = [f for f in files if f'href="{f}"' not in text]
    assert files and unlinked == [], unlinked


@pytest.mark.slow
def test_every_image_has_alt_text_of_at_least_four_words_with_its_headline_number(built):
    text = built[0].read_text()
    alts = re.findall(r'<img [^>]*?alt="([^"]*)"', text)
    images = re.findall(r"<img ", text)
    assert len(alts) == len(images) >= 10
    for alt in map(html.unescape, alts):
        assert len(alt.split()) >= 4, alt
        assert re.search(r"\d", alt), alt  # the computed headline number
        assert "&#" not in alt and "{{" not in alt and "{%" not in alt, alt


@pytest.mark.slow
def test_every_figure_is_numbered_indexed_and_linked_to_its_full_size_file(built):
    index, _, out = built
    text = index.read_text()
    names = re.findall(r'<figure id="([^"]+)"><div class="frame"><a href="(figures/[^"]+)"><img ', text)
    written = {element_id("figure", p.stem) for p in (out / "figures").iterdir()} - {THUMBNAIL}
    assert {name for name, _ in names} == written
    assert all((out / path).is_file() and element_id("figure", Path(path).stem) == name for name, path in names)
    index_part = text[text.index('id="figure-index"'):text.index("</ul>", text.index('id="figure-index"'))]
    indexed = re.findall(r'<a href="#([^"]+)">(Fig\. [^<]+)</a>', index_part)
    assert {name for name, _ in indexed} == written
    extra = [number for _, number in indexed if number.startswith("Fig. S")]
    assert extra == [f"Fig. S{k}" for k in range(1, len(extra) + 1)]
    for name, number in indexed:  # the number is printed with the figure too
        block = text[text.index(f'<figure id="{name}">'):text.index("</figure>", text.index(f'<figure id="{name}">'))]
        assert number in block, name


def test_the_verification_line_names_the_archive_commit_and_the_build_commit():
    from replication.archive.verify import Verification
    from replication.report.page import commits_line

    archive, build_commit = "3dafe48" + "0" * 33, "d77cf70" + "1" * 33
    line = commits_line(Verification("verified", "results/full", manifest={"git_commit": archive}), build_commit)
    assert "archive made at commit <code>3dafe4800000</code>" in line.lower()
    assert "this build is commit <code>d77cf7011111</code>" in line
    assert "changed none of the archived tables" in line
    differs = commits_line(Verification("differs", "results/full", manifest={"git_commit": archive}), build_commit)
    assert "changed none" not in differs and "3dafe4800000" in differs and "d77cf7011111" in differs
    same = commits_line(Verification("verified", "results/full", manifest={"git_commit": archive}), archive)
    assert same.count("3dafe4800000") == 2 and "changed none" not in same
    none = commits_line(Verification("not comparable", "results/full"), build_commit)
    assert "No archive" in none and "d77cf7011111" in none


@pytest.mark.slow
def test_the_built_verification_line_names_this_build_s_commit(built):
    index, _, out = built
    status = re.search(r'id="verification-status">(.*?)</div>', index.read_text(), flags=re.S).group(1)
    commit = json.loads((out / "provenance.json").read_text()).get("git_commit") or "unknown"
    assert f"this build is commit <code>{commit[:12]}</code>" in status


@pytest.mark.slow
def test_at_390_px_every_verdict_is_within_the_window(built, tmp_path):
    """Below 600 px the claims are cards with the verdict first; none is cut off or scrolled out of sight."""
    width = 390
    frame = tmp_path / "frame-verdicts.html"
    frame.write_text(f'<!DOCTYPE html><html><head><title>probe</title></head><body style="margin:0">'
                     f'<iframe id="f" src="{built[0].as_uri()}" style="border:0;width:{width}px;height:900px">'
                     "</iframe></body></html>")
    title = _in_chromium(frame, 1300, """
  const w = document.getElementById('f').contentWindow, d = w.document;
  const verdicts = Array.from(d.querySelectorAll('table.claims .verdict'));
  const out = verdicts.filter(v => { const r = v.getBoundingClientRect(); return r.left < 0 || r.right > w.innerWidth; });
  const first = Array.from(d.querySelectorAll('table.claims tr')).slice(1).map(tr => {
    const cells = Array.from(tr.children).filter(c => getComputedStyle(c).display !== 'none');
    cells.sort((a, b) => a.getBoundingClientRect().top - b.getBoundingClientRect().top);
    return cells.length > 1 ? cells[1].className : ''; });
  document.title = JSON.stringify({window: w.innerWidth, verdicts: verdicts.length,
                                   out: out.map(v => v.textContent), first: first});""", tmp_path)
    measured = json.loads(title)
    assert measured["window"] == width, measured
    assert measured["verdicts"] > 0 and measured["out"] == [], measured
    # in every card, the claim's name comes first and its verdicts right after it
    assert all(name == "answer" for name in measured["first"]), measured
