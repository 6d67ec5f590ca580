"""The package's structure: layers without import cycles, the stage graph as documented, figure scripts that only
draw, equal configurations that hash equally, and an installed wheel that builds a report."""

import ast
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from replication.config import Config, config_hash
from replication.studies import STAGES, graph_markdown

ROOT = Path(__file__).resolve().parents[1]


def _module(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[0] == "figures":
        parts = ["replication", "figures", *parts[1:]]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _graph() -> dict[str, set[str]]:
    """Every import between the package's modules and the figure scripts: lazy ones and those under
    ``if TYPE_CHECKING`` included."""
    paths = {_module(p): p for p in [*(ROOT / "replication").rglob("*.py"), *(ROOT / "figures").glob("*.py")]}
    graph = {}
    for name, path in paths.items():
        tree = ast.parse(path.read_text())
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        edges = set()
        for node in ast.walk(tree):
            if not isinstance(node, ast.Import | ast.ImportFrom):
                continue
            if isinstance(node, ast.Import):
                candidates = [a.name for a in node.names]
            else:
                base = node.module or ""
                if node.level:
                    base = f"{package.rsplit('.', node.level - 1)[0]}.{base}".rstrip(".")
                if name.startswith("replication.figures") and base == "style":
                    base = "replication.figures.style"
                candidates = [base, *(f"{base}.{a.name}" for a in node.names)]
            # a submodule named in the import is the edge; its package only where nothing more precise is named
            found = {c for c in candidates if c in paths and c != name}
            edges |= {c for c in found if not any(o.startswith(c + ".") for o in found)}
        graph[name] = edges
    return graph


def test_the_import_graph_has_no_cycle():
    graph, state, cycle = _graph(), {}, []

    def visit(node, trail):
        state[node] = "open"
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                cycle.extend([*trail, node, nxt])
                return True
            if nxt not in state and visit(nxt, [*trail, node]):
                return True
        state[node] = "done"
        return False

    assert not any(visit(n, []) for n in sorted(graph) if n not in state), " -> ".join(cycle)


def _violations(graph: dict[str, set[str]]) -> list[str]:
    """Every import that runs from a lower layer to a higher one, or that a layer of ``ONLY`` may not make."""
    from replication.layers import LAYERS, ONLY, layer_of

    names = [name for name, _, _ in LAYERS]
    bad = []
    for module, edges in sorted(graph.items()):
        here = layer_of(module)
        allowed = {names.index(n) for n in ONLY.get(names[here], names[:here])} | {here}
        bad += [f"{module} ({names[here]}) imports {edge} ({names[layer_of(edge)]})" for edge in sorted(edges)
                if layer_of(edge) not in allowed]
    return bad


def test_every_import_runs_downwards_in_the_declared_order_of_layers():
    """Every module of the package and every figure script belongs to one layer of ``replication/layers.py``, and
    each of its imports, lazy ones and those for types included, goes to its own layer or one below it (the
    engine: only to the base and the configuration)."""
    assert _violations(_graph()) == []


def test_the_layer_check_catches_a_planted_upward_import():
    """The check above can fail: an import of the report from the model, of the build from a figure script, of a
    study from the engine, and of the simulator from the configuration are each named."""
    graph = _graph()
    planted = {"replication.model.view": "replication.report.page", "replication.figures.fig4_values":
               "replication.build", "replication.engine.pipeline": "replication.studies.sweeps",
               "replication.config": "replication.sim.geometry", "replication.engine.cache": "replication.experiments.runs"}
    for module, edge in planted.items():
        graph[module] = {*graph[module], edge}
    bad = _violations(graph)
    assert len(bad) == len(planted) and all(any(m in b and e in b for b in bad) for m, e in planted.items()), bad


def test_the_documented_layers_are_the_declared_ones():
    from replication.layers import layers_markdown

    doc = (ROOT / "docs" / "architecture.md").read_text()
    block = re.search(r"<!-- layers:begin -->\n(.*?)\n<!-- layers:end -->", doc, flags=re.S).group(1)
    assert block == layers_markdown(), "regenerate the table in docs/architecture.md from layers_markdown()"


def _tracked() -> set[str] | None:
    """The files git tracks (None outside a checkout, where the test that needs it is skipped)."""
    try:
        out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    return set(out.split())


def test_the_documented_tree_is_the_tree_git_tracks():
    """``docs/architecture.md`` lists every module with its layer, generated from the files
    (:func:`replication.layers.tree_markdown`), and the files are the modules git tracks."""
    from replication.layers import modules_of, tree_markdown

    doc = (ROOT / "docs" / "architecture.md").read_text()
    block = re.search(r"<!-- tree:begin -->\n(.*?)\n<!-- tree:end -->", doc, flags=re.S).group(1)
    assert block == tree_markdown(), "regenerate the tree in docs/architecture.md from tree_markdown()"
    tracked = _tracked()
    if tracked is None:
        pytest.skip("not a git checkout")
    python = {f for f in tracked if f.endswith(".py") and f.startswith(("replication/", "figures/"))}
    assert {p.as_posix() for p in modules_of(ROOT)} == python


def test_the_readme_layout_names_every_part_and_only_what_exists():
    """Every path the README's layout table names exists, and every file and folder at the top of the package
    (and every folder of the repository the user meets) is named in it."""
    readme = (ROOT / "README.md").read_text()
    table = readme[readme.index("## Layout"):]
    table = table[:table.index("\n\n", table.index("| ---"))]
    named = set()
    for row in table.splitlines()[2:]:
        first, *_ = row.strip("|").split("|")
        paths = re.findall(r"`([^`]+)`", first)
        folder = Path(paths[0]).parent if paths and not paths[0].endswith("/") else Path(paths[0]) if paths else None
        for path in paths:
            full = path if "/" in path else (folder / path).as_posix()
            assert (ROOT / full).exists(), f"the README's layout names {full}, which does not exist"
            named.add(full.rstrip("/"))
    parts = {f"replication/{p.name}" for p in (ROOT / "replication").iterdir() if p.name != "__pycache__"
             and (p.suffix == ".py" or (p.is_dir() and (p / "__init__.py").exists()))}
    parts |= {"figures", "results", "tests", "docs"}
    assert parts - named == set(), f"the README's layout leaves out {sorted(parts - named)}"


def test_the_documented_stage_graph_is_the_declared_one():
    doc = (ROOT / "docs" / "architecture.md").read_text()
    block = re.search(r"<!-- stages:begin -->\n(.*?)\n<!-- stages:end -->", doc, flags=re.S).group(1)
    assert block == graph_markdown(), "regenerate the list in docs/architecture.md from graph_markdown()"
    assert all(f"- `{name}` (" in block for name in STAGES)


#: Calls that aggregate (pandas, numpy, scipy): a figure script draws what the studies computed.
AGGREGATIONS = {"groupby", "agg", "aggregate", "median", "mean", "quantile", "percentile", "nanmedian", "nanmean",
                "nanpercentile", "nanquantile", "std", "var", "describe", "pivot_table", "value_counts", "cumsum",
                "sum", "count", "nunique", "bootstrap", "binomtest", "resample", "rolling"}
#: Calls that write a file: tables are written by the studies (``replication.engine.tables``), figures by
#: ``out.figure`` alone.
WRITES = {"to_csv", "to_json", "to_parquet", "write_text", "write_bytes", "savefig", "dump", "open"}
#: Keyword arguments of ``out.figure`` that are templates of the report (or their inputs), where sentences belong.
TEMPLATE_ARGUMENTS = {"caption", "alt", "seeds", "perception", "values"}


def _words(text: str) -> int:
    return len(re.findall(r"[A-Za-z][A-Za-z'-]*", text))


def drawing_problems(source: str) -> list[str]:
    """What a figure script does beyond drawing: an aggregation, a write, a table or text added to the report, or
    a sentence (a string of six or more words) outside a template (a caption, an alt text, their inputs, a
    constant named ``*_CAPTION`` or ``*_ALT``) and outside a docstring."""
    tree, problems, allowed = ast.parse(source), [], set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(node, ast.Module | ast.FunctionDef | ast.ClassDef) and body and isinstance(body[0], ast.Expr):
            allowed.add(id(body[0].value))
        if isinstance(node, ast.Call):
            allowed |= {id(sub) for kw in node.keywords if kw.arg in TEMPLATE_ARGUMENTS for sub in ast.walk(kw.value)}
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id.endswith(("_CAPTION", "_ALT"))
                                                for t in node.targets):
            allowed |= {id(sub) for sub in ast.walk(node.value)}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
            receiver = ast.unparse(func.value) if isinstance(func, ast.Attribute) else ""
            if name in AGGREGATIONS:
                problems.append(f"line {node.lineno}: aggregates ({name})")
            if name in WRITES or (name in ("table", "json", "text") and receiver.endswith("out")):
                problems.append(f"line {node.lineno}: writes ({receiver + '.' if receiver else ''}{name})")
        if id(node) in allowed:
            continue
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and _words(node.value) >= 6:
            problems.append(f"line {node.lineno}: a sentence ({node.value[:40]!r})")
        if isinstance(node, ast.JoinedStr) and _words(" ".join(v.value for v in node.values
                                                                if isinstance(v, ast.Constant))) >= 6:
            problems.append(f"line {node.lineno}: a sentence (an f-string)")
    return problems


@pytest.mark.parametrize("path", sorted((ROOT / "figures").glob("*.py")), ids=lambda p: p.name)
def test_figure_scripts_only_draw(path):
    """A figure script calls no aggregation, writes no file or table, adds no text to the report and holds no
    sentence outside its templates: the studies compute, summarise and state; the script draws."""
    assert drawing_problems(path.read_text()) == []


def test_the_drawing_check_catches_planted_violations():
    """The check above can fail: each planted violation is named, and the same script without them passes."""
    clean = 'def make(ctx):\n    """Draw."""\n    ctx.out.figure(fig, "f", caption="A caption of many words here, as a template.")\n'
    assert drawing_problems(clean) == []
    planted = {"aggregates (median)": "    x = table.groupby('a').j.median()\n",
               "writes (ctx.out.table)": "    ctx.out.table(t, 'name', section='s', caption='c', script='s')\n",
               "writes (path.write_text)": "    path.write_text('x')\n",
               "a sentence": "    ax.set_title('this title is a sentence of words')\n",
               "a sentence (an f-string)": "    ax.set_xlabel(f'{n} runs of the learned map at every seed')\n"}
    for problem, line in planted.items():
        found = drawing_problems(clean + line)
        assert any(problem in f for f in found), (problem, found)


@pytest.mark.parametrize("change", [
    {"view": {"speed_ratio": 1}}, {"view": {"beta": np.float64(0.01)}}, {"evaluation": {"seeds": np.int64(10)}},
    {"evaluation": {"angles": list(Config().evaluation.angles)}}, {"scene": {"object_xy": [list(p) for p in
                                                                                        Config().scene.object_xy]}}])
def test_equal_configurations_hash_equally(change):
    changed = Config().replace(**change)
    assert changed == Config() and config_hash(changed) == config_hash(Config())
    assert Config.from_dict(changed.to_dict()) == Config()


@pytest.mark.slow
def test_an_installed_wheel_builds_a_report_from_anywhere(tmp_path):
    """``pip install`` of the wheel (not editable) into a fresh environment, then ``--quick --only fig4`` from a
    folder outside the checkout: the figure scripts, templates, decisions and citation all ship."""
    source, wheels = tmp_path / "source", tmp_path / "wheels"
    source.mkdir()
    # a copy of what the wheel is built from, so no build folder of an earlier build can leak into it
    for name in ("pyproject.toml", "README.md", "CITATION.cff", "replication", "figures", "docs"):
        copy = shutil.copytree if (ROOT / name).is_dir() else shutil.copy2
        copy(ROOT / name, source / name, **({"symlinks": True, "ignore": shutil.ignore_patterns("__pycache__")}
                                            if (ROOT / name).is_dir() else {}))
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(wheels), str(source)],
                   check=True, capture_output=True)
    env_dir = tmp_path / "env"
    subprocess.run([sys.executable, "-m", "venv", str(env_dir)], check=True)
    python = env_dir / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import site; print(site.getsitepackages()[0])"], check=True,
                          capture_output=True, text=True).stdout.strip()
    import site as ours

    # the dependencies come from this environment's site-packages, read as a plain path (not its .pth files, so
    # not the editable install of the checkout)
    (Path(site) / "dependencies.pth").write_text(ours.getsitepackages()[0] + "\n")
    wheel = next(wheels.glob("*.whl"))
    subprocess.run([str(python), "-m", "pip", "install", "-q", "--no-deps", str(wheel)], check=True,
                   capture_output=True)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    run = subprocess.run([str(python), "-m", "replication", "figures", "--quick", "--only", "fig4", "--out",
                          str(elsewhere / "out"), "--cache-dir", str(elsewhere / "cache")], cwd=elsewhere,
                         capture_output=True, text=True, env={**os.environ, "MUJOCO_GL": "egl"})
    assert run.returncode == 0, run.stderr[-2000:]
    located = subprocess.run([str(python), "-c", "import replication; print(replication.__file__)"], cwd=elsewhere,
                             capture_output=True, text=True).stdout
    assert str(env_dir) in located
    page = (elsewhere / "out" / "index.html").read_text()
    assert 'id="fig4_values"' in page and 'id="decisions"' in page and "@inproceedings{takahashi2009" in page


def test_the_public_api_has_numpydoc_docstrings():
    """The public API the README shows has numpydoc docstrings: a Parameters section, and for functions Returns."""
    import inspect

    from replication.archive.verify import verify
    from replication.engine.pipeline import Pipeline
    from replication.experiments.runs import run_view_estimation
    from replication.model.demonstrations import demonstration_set
    from replication.model.value import learn_robot_values
    from replication.sim.tasks import ObservationTask, ReachTask

    parameters = re.compile(r"\n\s*Parameters\n\s*-{10}")
    returns = re.compile(r"\n\s*Returns\n\s*-{7}")
    classes = (Config, ReachTask, ObservationTask, Pipeline)
    functions = (run_view_estimation, learn_robot_values, demonstration_set, verify)
    for obj in (*classes, *functions):
        doc = inspect.getdoc(obj) or ""
        assert parameters.search(doc), f"{obj.__qualname__}: no numpydoc Parameters section"
    for fn in functions:
        assert returns.search(inspect.getdoc(fn) or ""), f"{fn.__qualname__}: no numpydoc Returns section"
