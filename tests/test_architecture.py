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
from replication.engine.stages import STAGES, graph_markdown

ROOT = Path(__file__).resolve().parents[1]


def _module(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[0] == "figures":
        parts = ["replication", "figures", *parts[1:]]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _graph() -> dict[str, set[str]]:
    """Every import between the package's modules and the figure scripts, lazy ones included, those under
    ``if TYPE_CHECKING`` left out."""
    paths = {_module(p): p for p in [*(ROOT / "replication").rglob("*.py"), *(ROOT / "figures").glob("*.py")]}
    graph = {}
    for name, path in paths.items():
        tree = ast.parse(path.read_text())
        typing_only = {id(n) for node in ast.walk(tree) if isinstance(node, ast.If)
                       and "TYPE_CHECKING" in ast.unparse(node.test) for n in ast.walk(node)}
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        edges = set()
        for node in ast.walk(tree):
            if id(node) in typing_only or not isinstance(node, ast.Import | ast.ImportFrom):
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
            edges |= {c for c in candidates if c in paths and c != name}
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


def test_the_layers_import_downwards_only():
    """The model knows nothing of experiments, the engine or the report; experiments nothing of the engine or the
    report; the report nothing of the build; figure scripts nothing of the engine's stages or the build."""
    forbidden = {"replication.model": ("replication.experiments", "replication.engine", "replication.report"),
                 "replication.sim": ("replication.model", "replication.experiments", "replication.engine"),
                 "replication.experiments": ("replication.engine", "replication.report"),
                 "replication.report": ("replication.build", "replication.cli"),
                 "replication.figures": ("replication.build", "replication.engine.stages", "replication.cli")}
    for name, edges in _graph().items():
        for layer, banned in forbidden.items():
            if name.startswith(layer):
                bad = sorted(e for e in edges if e.startswith(banned))
                assert not bad, f"{name} imports {bad}"


def test_the_documented_stage_graph_is_the_declared_one():
    doc = (ROOT / "docs" / "architecture.md").read_text()
    block = re.search(r"<!-- stages:begin -->\n(.*?)\n<!-- stages:end -->", doc, flags=re.S).group(1)
    assert block == graph_markdown(), "regenerate the list in docs/architecture.md from graph_markdown()"
    assert all(f"- `{name}` (" in block for name in STAGES)


def test_figure_scripts_only_draw():
    """No sentence is written by a figure script: at most three f-strings of six or more words (the hook's count),
    no call that adds text to the report, and no summary statistics computed in a script."""
    sentences = 0
    for path in (ROOT / "figures").glob("*.py"):
        text = path.read_text()
        sentences += len(re.findall(r'f"[^"]*( [a-z]+){6,}', text))
        assert ".out.text(" not in text and "out.text(" not in text, path.name
        assert not re.search(r"\bsummaries\.[a-z_]+\(", text), path.name
    assert sentences <= 3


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
