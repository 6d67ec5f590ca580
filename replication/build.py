"""A build: the figure scripts chosen, the stages they need, and the report (``python -m replication figures``)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

from replication.archive.verify import verify
from replication.config import Config
from replication.engine.cache import Cache
from replication.engine.executors import Executor
from replication.engine.output import Output
from replication.engine.pipeline import Pipeline, Stage
from replication.paths import FIGURES_DIR, REPO_ROOT, check_folder
from replication.report.page import write_report
from replication.report.provenance import collect
from replication.sim import check_gl
from replication.sim.geometry import check_scene
from replication.studies import STAGES, STUDIES, figure_stage
from replication.studies import claims as claims_module

#: The engine's time target for the full run from an empty cache on a 2-core machine, seconds (what a study that
#: wants to be part of ``nox -s figures`` must fit in).
FULL_RUN_TARGET_S = 300


def figure_scripts(directory: Path = FIGURES_DIR) -> list[Path]:
    """The figure scripts: the paper's figures in their order (``fig*.py``), then those beyond it (``ext_*.py``)."""
    return sorted(directory.glob("fig*.py")) + sorted(directory.glob("ext_*.py"))


def select_figures(only: list[str] | None, directory: Path = FIGURES_DIR) -> list[Path]:
    """The scripts named by ``--only`` (each name a script or the start of one, e.g. ``fig5``), or all of them."""
    scripts = figure_scripts(directory)
    if only is None:
        return scripts
    names = [name.strip() for name in only]
    allowed = ", ".join(p.stem for p in scripts)
    if not names or any(not name for name in names):
        raise ValueError(f"--only={','.join(only)!r} names no figure: expected comma-separated names from {allowed}")
    chosen = []
    for name in names:
        matches = [p for p in scripts if p.stem == name or p.stem.startswith(name)]
        if not matches:
            raise ValueError(f"--only: no figure script is named {name!r}: expected names from {allowed} "
                             "(or their start, e.g. fig5)")
        chosen += [p for p in matches if p not in chosen]
    return [p for p in scripts if p in chosen]


def load_script(path: Path) -> ModuleType:
    if str(path.parent) not in sys.path:
        sys.path.insert(0, str(path.parent))  # for the scripts' shared ``style`` module
    spec = importlib.util.spec_from_file_location(f"figures.{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def make_pipeline(config: Config, out_dir: Path | str = "reports", cache: Cache | None = None,
                  executor: Executor | None = None, only: list[str] | None = None,
                  progress: bool | None = None) -> Pipeline:
    """The pipeline of a build: every stage, the chosen figures, and the report that needs them."""
    check_scene(config)
    paths = select_figures(only)
    modules = [load_script(path) for path in paths]
    figures = [figure_stage(module) for module in modules]
    stages = {**STAGES, **{f.name: f for f in figures}}
    pipeline = Pipeline(config, stages, cache, executor, Output(out_dir, config), progress)
    scripts = {f"figures/{path.name}": path.read_text() for path in [*paths, FIGURES_DIR / "style.py"]}
    # the studies that write the tables, and the claims' module (claims.csv), as the tables name them
    scripts |= {module.SCRIPT: Path(module.__file__).read_text() for module in (*STUDIES, claims_module)
                if hasattr(module, "SCRIPT")}
    partial = set(paths) != set(figure_scripts())
    findings = [name for module in modules for name in getattr(module, "FINDINGS", ())]

    def check(config_hash, tables, written, archived):
        return verify(config_hash, config.quick, tables, written, partial, config=config, archived=archived)

    stages["report"] = Stage("report", lambda ctx: write_report(
        ctx, lambda: collect(config, pipeline.stats, REPO_ROOT, pipeline.executor.description), check, scripts),
                             needs=("scene", *(f.name for f in figures), *findings))
    return pipeline


def build(config: Config, out_dir: Path | str = "reports", cache: Cache | None = None,
          executor: Executor | None = None, only: list[str] | None = None, progress: bool | None = None) -> Path:
    """Make the chosen figures (all by default) and the report; returns ``index.html``'s path.

    Runs in this process unless an ``executor`` is given (which the caller closes).
    """
    pipeline = make_pipeline(config, out_dir, cache, executor, only, progress)
    check_environment(pipeline)
    return run(pipeline)


def run(pipeline: Pipeline) -> Path:
    """Build the report; a build that fails or is stopped leaves its output folder as it was."""
    pipeline.out.draw_aside = pipeline.executor.elsewhere
    try:
        return Path(pipeline.result("report"))
    finally:
        pipeline.out.discard()


def check_environment(pipeline: Pipeline) -> None:
    """Before anything is computed: the output and cache folders can be written (:func:`check_folder`), and GL
    works if the build renders."""
    pipeline.out.check_writable()
    check_cache(pipeline.cache, [name for name, stage in pipeline.stages.items() if stage.cached])
    if pipeline.renders("report"):
        check_gl()


def check_cache(cache: Cache, stages: list[str]) -> None:
    """The cache folder can hold the stages' entries (nothing to check with the cache off)."""
    if cache.enabled:
        cache.directory = check_folder("--cache-dir", cache.given, folders=stages,
                                       what="choose another, or run with --no-cache")
