"""The pipeline and the report: built from stored results, self-contained, deterministic, resumable, citable."""

import re
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest
from helpers import tiny_config

from replication.build import build, make_pipeline
from replication.cache import Cache
from replication.config import Config
from replication.pipeline import Call, Output, Pipeline
from replication.provenance import collect
from replication.report import render
from replication.results import RunSpec
from replication.stages import STAGES
from replication.sweeps import readings, sweep_placements

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("reports")
    cache = Cache(tmp_path_factory.mktemp("cache"))
    index = build(tiny_config(), out_dir=out, cache=cache)
    return index, cache, out


@pytest.mark.slow
def test_report_has_every_figure_claim_and_provenance(built):
    index, _, out = built
    text = index.read_text()
    for name in ("fig3_viewer", "fig4_values", "fig5_view", "fig6_view", "view_ablation", "fig7_trajectories",
                 "fig8_success"):
        assert f'id="{name}"' in text, name
    for section in ("claims", "decisions", "provenance", "cite", "method"):
        assert f'id="{section}"' in text
    assert "Fig. 4: shape of the value functions" in text
    assert "Rotation around the table up to 105 degrees" in text
    assert 'id="quick-banner"' in text
    for table in ("scene.json", "values.csv", "fig5_learning.csv", "fig6_learning.csv", "view_ablation.csv",
                  "sweep.csv", "sweep_summary.csv"):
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
    assert "Rotation around the table up to 105 degrees" not in text and "fig8_success" not in text
    provenance = (out / "provenance.json").read_text()
    assert '"seed": 7' in provenance and '"sweep"' not in provenance


@pytest.mark.slow
def test_report_is_self_contained(built):
    text = built[0].read_text()
    sources = re.findall(r'\b(?:src|href)="([^"]*)"', text)
    assert sources, "no images found"
    outside = [s for s in sources if not (s.startswith("data:") or s.startswith("#"))]
    assert outside == []
    assert "http://" not in re.sub(r"http://www\.w3\.org[^\"' ]*", "", text.split("</style>", 1)[1]).split("<pre>")[0]


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if path := shutil.which(name):
            return path
    return None


@pytest.mark.slow
def test_every_figure_loads_in_headless_chromium(built, tmp_path):
    browser = _chromium()
    if browser is None:
        pytest.skip("Chromium is not installed (.ci/run installs Debian's chromium package)")
    probe = built[0].read_text().replace("</body>", """<script>
window.addEventListener('load', () => {
  const imgs = Array.from(document.images);
  const bad = imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.alt);
  document.title = 'IMAGES ' + imgs.length + ' BAD ' + bad.length + ' ' + bad.join(',');
});
</script></body>""")
    page = tmp_path / "probe.html"
    page.write_text(probe)
    result = subprocess.run(
        [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=10000", "--dump-dom", page.as_uri()],
        capture_output=True, text=True, timeout=120)
    title = re.search(r"<title>(.*?)</title>", result.stdout)
    assert title, result.stderr[-2000:]
    images, bad = re.match(r"IMAGES (\d+) BAD (\d+)", title.group(1)).groups()
    assert int(images) >= 7 and int(bad) == 0, title.group(1)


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
