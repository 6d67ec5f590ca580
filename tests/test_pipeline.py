"""The stage graph (replication.engine.pipeline, replication.studies): exact keys, nothing recomputed that need not be."""

import shutil
from pathlib import Path

import pandas as pd
import pytest
from helpers import tiny_config

import replication.engine.codeversion as codeversion_module
from replication.build import make_pipeline
from replication.config import Config
from replication.engine.cache import Cache, CacheEntryWarning
from replication.engine.codeversion import code_version, module_closure
from replication.engine.configview import ConfigView, UndeclaredRead, field_value
from replication.engine.pipeline import Call, Pipeline, Stage, execute
from replication.experiments import sweeps
from replication.experiments.results import RenderedCheckSpec, RunSpec
from replication.sim.geometry import FIG5
from replication.studies import STAGES
from replication.studies import sweeps as summaries

PACKAGE = Path(codeversion_module.__file__).parents[1]
RENDERING = ("viewer-frames", "rendered-check", "view-run")


def rendered_calls(config: Config) -> list[Call]:
    """One call of every stage that renders: Fig. 3's frames, the rendered check, a run on rendered perception."""
    return [Call("viewer-frames", config), Call("rendered-check", config, RenderedCheckSpec(FIG5, 0, (1, 0, 0, 0, 1, 0))),
            Call("view-run", config.replace(perception={"mode": "rendered"}), RunSpec(FIG5, 0))]


@pytest.fixture
def edited(monkeypatch):
    """Pretend a module's source was edited (a comment appended), with the per-process code versions reset."""
    original = codeversion_module.module_source

    def edit(module: str) -> None:
        monkeypatch.setattr(codeversion_module, "module_source",
                            lambda name: original(name) + ("\n# edited\n" if name == module else ""))
        code_version.cache_clear()

    yield edit
    code_version.cache_clear()


def test_every_declared_read_is_a_configuration_field():
    for stage in STAGES.values():
        for path in stage.reads:
            field_value(Config(), path)
        for need in stage.needs:
            assert need in STAGES, (stage.name, need)


def test_a_stage_that_reads_an_undeclared_field_fails_at_once():
    def sneaky(config):
        return config.view.beta

    assert execute(sneaky, "s", ("view.beta",), Config(), [], None, False)[0] == 0.01
    with pytest.raises(UndeclaredRead, match=r"'view\.beta'"):
        execute(sneaky, "s", ("view.demos",), Config(), [], None, False)
    view = ConfigView(Config(), ("scene", "evaluation.seeds"), "s")
    assert view.scene.table_radius == Config().scene.table_radius and view.evaluation.seeds == 10
    with pytest.raises(UndeclaredRead):
        _ = view.evaluation.bootstrap


def test_code_dependencies_are_found_from_the_imports():
    runs = module_closure("replication.experiments.runs")
    for module in ("replication.model.view", "replication.model.fastview", "replication.model.perception", "replication.sim.tasks",
                   "replication.model.demonstrations", "replication.experiments.metrics", "replication.experiments.baselines"):
        assert module in runs
    for module in ("replication.experiments.sweeps", "replication.studies.sweeps", "replication.studies", "replication.config",
                   "replication.engine.cache"):
        assert module not in runs
    assert "replication.model.perception" not in module_closure("replication.model.demonstrations")


@pytest.mark.parametrize("module", sorted(
    [f"replication.sim.{p.stem}" if p.stem != "__init__" else "replication.sim" for p in (PACKAGE / "sim").glob("*.py")]
    + ["replication.model.perception"]))
def test_editing_any_file_under_sim_or_perception_invalidates_every_rendered_result(edited, module):
    config = tiny_config()
    before = [Pipeline(config, STAGES).key(call)[0] for call in rendered_calls(config)]
    edited(module)
    after = [Pipeline(config, STAGES).key(call)[0] for call in rendered_calls(config)]
    assert all(a != b for a, b in zip(before, after, strict=True)), module


@pytest.mark.parametrize("module", ["replication.experiments.sweeps", "replication.studies.sweeps", "replication.studies.runs",
                                    "replication.studies.claims", "replication.report.page"])
def test_editing_labels_summaries_or_the_report_keeps_every_run(edited, module):
    config = tiny_config()
    calls = [Call("view-run", config, RunSpec(FIG5, 0)), Call("demonstrations", config, 0), Call("values", config)]
    before = [Pipeline(config, STAGES).key(call)[0] for call in calls]
    edited(module)
    assert [Pipeline(config, STAGES).key(call)[0] for call in calls] == before


def test_a_run_key_holds_only_what_the_run_reads():
    config = tiny_config()
    key = Pipeline(config, STAGES).key(Call("view-run", config, RunSpec(FIG5, 1)))[0]
    for change in ({"evaluation": {"bootstrap": 999}}, {"evaluation": {"angles": (0.0, 45.0)}},
                   {"evaluation": {"seeds": 7}}, {"evaluation": {"ablation_seeds": 3}}, {"quick": False}):
        other = config.replace(**change)
        assert Pipeline(other, STAGES).key(Call("view-run", other, RunSpec(FIG5, 1)))[0] == key, change
    for change in ({"view": {"beta": 0.003}}, {"value": {"gamma": 0.8}}, {"seed": 3}, {"scene": {"fovy": 55.0}}):
        other = config.replace(**change)
        assert Pipeline(other, STAGES).key(Call("view-run", other, RunSpec(FIG5, 1)))[0] != key, change


@pytest.mark.slow
def test_adding_one_sweep_angle_recomputes_only_that_angles_runs(tmp_path):
    cache = Cache(tmp_path)
    config = tiny_config()
    first = Pipeline(config, STAGES, cache)
    first.result("sweep")
    runs = first.stats["view-run"].computed
    wider = tiny_config(angles=(0.0, 45.0, 105.0))
    second = Pipeline(wider, STAGES, cache)
    sweep = second.result("sweep")
    assert second.stats["view-run"].computed == wider.evaluation.seeds * len(sweeps.readings(wider))
    assert second.stats["view-run"].loaded == runs
    assert second.stats["demonstrations"].computed == 0 and second.stats["values"].computed == 0
    assert [p.angle_deg for s, p in sweep.placements if s == "rotation"] == [0.0, 45.0, 105.0]


@pytest.mark.slow
def test_changing_the_bootstrap_recomputes_only_the_summaries(tmp_path):
    cache = Cache(tmp_path)
    first = Pipeline(tiny_config(), STAGES, cache)
    summary = first.result("sweep-summary")
    changed = tiny_config(bootstrap=333)
    second = Pipeline(changed, STAGES, cache)
    resummarised = second.result("sweep-summary")
    assert second.stats["view-run"].computed == 0 and second.stats["view-run"].loaded == first.stats["view-run"].computed
    assert not STAGES["sweep-summary"].cached and second.stats["sweep-summary"].seconds > 0
    pd.testing.assert_frame_equal(resummarised, summaries.sweep_summary(changed, second.result("sweep")))
    pd.testing.assert_series_equal(summary.median_rms_cells, resummarised.median_rms_cells)


@pytest.mark.slow
def test_a_foreign_or_damaged_entry_is_recomputed_not_served(tmp_path):
    """Another run's result copied under a run's key is caught; so is a damaged byte; both are recomputed."""
    cache, config = Cache(tmp_path), tiny_config()
    calls = [Call("view-run", config, RunSpec(FIG5, seed)) for seed in (0, 1)]
    first = Pipeline(config, STAGES, cache)
    first.compute(calls, "runs")
    paths = [cache.path("view-run", first.key(call)[0]) for call in calls]
    shutil.copy(paths[1], paths[0])  # seed 1's run filed as seed 0's
    second = Pipeline(config, STAGES, cache)
    with pytest.warns(CacheEntryWarning, match="foreign"):
        (run,) = second.compute(calls[:1], "runs")
    assert run.spec.seed == 0 and second.stats["view-run"].computed == 1
    data = bytearray(paths[1].read_bytes())
    data[len(data) // 2] ^= 0x55
    paths[1].write_bytes(bytes(data))
    third = Pipeline(config, STAGES, cache)
    with pytest.warns(CacheEntryWarning, match="damaged"):
        (run,) = third.compute(calls[1:], "runs")
    assert run.spec.seed == 1 and third.stats["view-run"].computed == 1


def test_only_builds_the_stages_the_named_figures_need(tmp_path):
    pipeline = make_pipeline(tiny_config(), tmp_path / "out", Cache(tmp_path / "cache"), only=["fig4"])
    plan = pipeline.plan("report")
    assert "values" in plan and "fig4_values" in plan
    assert not {"demonstrations", "view-run", "sweep", "ablation", "viewer-frames"} & set(plan)
    pipeline.result("report")
    computed = {name for name, s in pipeline.stats.items() if s.computed}
    assert computed == {"values"}


@pytest.mark.parametrize("only", [["fig9"], [""], [" ", "fig4"], ["fig4", "nope"]])
def test_only_refuses_names_that_are_no_figure(tmp_path, only):
    with pytest.raises(ValueError, match="--only"):
        make_pipeline(tiny_config(), tmp_path, only=only)


def test_a_stage_may_only_use_what_it_declares():
    def greedy(ctx):
        return ctx.result("values")

    pipeline = Pipeline(tiny_config(), {**STAGES, "greedy": Stage("greedy", greedy, needs=("scene",))})
    with pytest.raises(KeyError, match="does not declare"):
        pipeline.result("greedy")


def test_profiles_rank_each_stages_own_functions_and_see_only_this_process(tmp_path):
    """StageProfiles (the benchmark's profile): each cached stage's calls under a profile of its own, its top
    functions ranked by their own time; refused with a pool, whose calls it could not see."""
    from replication.engine.executors import LocalExecutor
    from replication.engine.profiling import StageProfiles

    profiles = StageProfiles()
    pipeline = Pipeline(tiny_config(), STAGES, Cache(tmp_path), profiles=profiles)
    pipeline.compute([Call("demonstrations", pipeline.config, seed) for seed in (0, 1)], "demonstrations")
    summary = profiles.summary(["demonstrations", "values", "view-run"], n=5)
    assert set(summary) == {"demonstrations", "values"}  # view-run was never called
    assert summary["demonstrations"]["calls"] == 2 and summary["values"]["calls"] == 1
    top = summary["demonstrations"]["top"]
    assert len(top) == 5 and [row["own_s"] for row in top] == sorted((row["own_s"] for row in top), reverse=True)
    assert all(row["cumulative_s"] >= row["own_s"] >= 0 and row["calls"] >= 1 for row in top)
    assert any("replication/model/" in row["function"] for row in profiles.top("demonstrations", 40))
    with LocalExecutor(1) as pool, pytest.raises(ValueError, match="profiles: .*a local pool"):
        Pipeline(tiny_config(), STAGES, Cache(tmp_path), executor=pool, profiles=StageProfiles())


def test_a_batch_runs_in_its_stages_locality_order_and_returns_in_the_callers(tmp_path):
    """Stage.locality: the missing calls of a batch go to the executor sorted by it (stably), what was cached is
    not recomputed, and the results come back in the order of the calls."""
    ran = []

    def square(config, n):
        ran.append(n)
        return n * n

    stage = Stage("square", square, result=int, params=int, locality=lambda n: (n % 3, -n))
    pipeline = Pipeline(tiny_config(), {**STAGES, "square": stage}, Cache(tmp_path))
    assert pipeline.compute([Call("square", pipeline.config, 4)], "one") == [16]
    calls = [Call("square", pipeline.config, n) for n in (1, 2, 3, 4, 5, 6, 7)]
    assert pipeline.compute(calls, "batch") == [1, 4, 9, 16, 25, 36, 49]
    assert ran == [4, 6, 3, 7, 1, 5, 2]
