"""The pipeline and the report: built from stored results, self-contained, deterministic, resumable, citable."""

import re
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from replication.cache import Cache
from replication.config import Config
from replication.evaluation import run_many, run_sweep, sweep_placements
from replication.report import build

ROOT = Path(__file__).resolve().parents[1]


def tiny_config(seed: int = 0) -> Config:
    """The quick configuration made smaller still: the same code, fewer runs."""
    quick = Config.quick_config(seed=seed)
    return quick.replace(
        view={"demos": 150, "eval_every": 50},
        evaluation={"seeds": 2, "bootstrap": 200, "ablation_seeds": 1, "ablation_demos": 60,
                    "rendered_check_demos": 2, "parallel_right": (0.15, 0.3), "angles": (0.0, 105.0)})


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("reports")
    cache = Cache(tmp_path_factory.mktemp("cache"))
    index = build(tiny_config(), out_dir=out, cache=cache, jobs=1)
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
def test_report_rebuilds_from_stored_results_without_recomputing(built, tmp_path, monkeypatch):
    _, cache, _ = built

    def forbidden(*args, **kwargs):
        raise AssertionError("a stage was recomputed")

    import replication.evaluation as evaluation
    import replication.scene_views as scene_views
    import replication.value as value

    monkeypatch.setattr(evaluation, "run_view_estimation", forbidden)
    monkeypatch.setattr(value, "learn_values", forbidden)
    monkeypatch.setattr(scene_views, "viewer_frames", forbidden)
    index = build(tiny_config(), out_dir=tmp_path, cache=cache, jobs=1)
    assert index.exists()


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
    from replication.pipeline import Run
    from replication.provenance import collect
    from replication.report import render

    for config, marked in ((Config.quick_config(), True), (Config(), False)):
        run = Run(config, tmp_path)
        html = render(run, collect(config, {}, ROOT))
        assert ('id="quick-banner"' in html) is marked


@pytest.mark.slow
def test_same_seeds_write_identical_tables(tmp_path):
    """Two runs from scratch (separate caches) give the same tables, apart from wall-time columns."""
    config = tiny_config(seed=3)
    tables = []
    for name in ("a", "b"):
        table, _ = run_sweep(Cache(tmp_path / name), config, jobs=1)
        tables.append(table.drop(columns=["seconds"]))
    pd.testing.assert_frame_equal(tables[0], tables[1])


@pytest.mark.slow
def test_interrupted_sweep_resumes_to_the_same_table(tmp_path):
    config = tiny_config(seed=1)
    uninterrupted, _ = run_sweep(Cache(tmp_path / "fresh"), config, jobs=1)
    cache = Cache(tmp_path / "resumed")
    specs = [(config, p, s, None, False) for _, p in sweep_placements(config) for s in range(config.evaluation.seeds)]
    run_many(cache, specs[: len(specs) // 2], jobs=1)  # the run stopped half way
    finished = {path.name for path in (cache.directory / "view-run").glob("*.pkl")}
    resumed, _ = run_sweep(cache, config, jobs=1)
    assert finished <= {path.name for path in (cache.directory / "view-run").glob("*.pkl")}
    # the first half comes back from the cache with its original timings; everything else is identical
    pd.testing.assert_frame_equal(uninterrupted.drop(columns=["seconds"]), resumed.drop(columns=["seconds"]))


def test_citation_file_is_valid_cff():
    result = subprocess.run(["cffconvert", "--validate", "-i", str(ROOT / "CITATION.cff")],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Takahashi" in (ROOT / "CITATION.cff").read_text()
