"""The layers of the package, in one declared order, from the bottom up.

A module may import from its own layer and from any layer below it, never from one above, and no two modules
import each other, even for types.  ``tests/test_architecture.py`` checks every import of every module against
:data:`LAYERS`, lazy imports and those under ``TYPE_CHECKING`` included; ``docs/architecture.md`` shows the same
table (:func:`layers_markdown`).  Data flows upwards: from the configuration through the paper's model and the
experiments to the studies that the engine runs, their findings, the report, the archive and the figures, and the
commands on top.
"""

from __future__ import annotations

from pathlib import Path

#: (layer, the modules or packages it holds, what it is), from the bottom up.
LAYERS: tuple[tuple[str, tuple[str, ...], str], ...] = (
    ("base", ("replication", "replication.layers", "replication.cpu", "replication.params", "replication.paths",
              "replication.seeding"),
     "the package's face; this order; the arithmetic pins, set before numpy is imported (`cpu.py`, standard "
     "library only); how every parameter is declared; where the package's own files are; the seeded generators"),
    ("configuration", ("replication.config",), "the one configuration object, each parameter with its unit, "
                                               "reason, source and allowed values"),
    ("sim", ("replication.sim",), "the simulator of Sec. III-A as dm_control composer code; `geometry.py` is the "
                                  "single source of every pose, and checks what only the geometry can tell"),
    ("model", ("replication.model",), "the paper's model: values by TD, view estimation by the TD error and its "
                                      "compiled twin, the objective J, perception, the demonstrator"),
    ("experiments", ("replication.experiments",), "one run and its triangle test, the baselines, the placements "
                                                  "and readings, visibility, J's landscape and the error budget, "
                                                  "the selection rules, recognition and imitation, the multiverse"),
    ("engine", ("replication.engine",), "generic stage machinery: the declared stage, the pipeline, exact keys, "
                                        "the cache and its codec, executors, signals, the output writer, study "
                                        "folders; it knows no study"),
    ("studies", ("replication.studies",), "one module per study: its stages and loops, its summary tables, its "
                                          "findings and its report section; the claims and their verdict rules; "
                                          "the section list and the stage graph, assembled from the modules"),
    ("report", ("replication.report",), "the page: its prose, templates, provenance and citation; it receives "
                                        "the verification as a value and imports no archive"),
    ("archive", ("replication.archive",), "the archived results and their verification at the bitwise and the "
                                          "statistical level"),
    ("figures", ("replication.figures",), "one script per figure: it receives the results it names in `NEEDS` "
                                          "and draws; no statistics, no table, no sentence"),
    ("commands", ("replication.build", "replication.cli", "replication.emulate", "replication.benchmark",
                  "replication.__main__"),
     "a build (the figures chosen, their stages, the verification and the report); the command line; other CPUs "
     "emulated on this one; the benchmarks"),
)

#: Layers that may import only these layers below them, not every one: the engine is generic, and knows nothing of
#: the simulator, the model or the experiments, let alone a study.
ONLY = {"engine": ("base", "configuration")}

#: Where a module prefix lives in the repository, where that is not its dotted name (figure scripts ship as
#: ``replication.figures`` from ``figures/``; the package's face is its ``__init__.py``).
PATHS = {"replication": "replication/__init__.py", "replication.figures": "figures/"}


def path_of(prefix: str) -> str:
    """The file or folder (with a trailing slash) that a module prefix names, relative to the repository."""
    if prefix in PATHS:
        return PATHS[prefix]
    path = prefix.replace(".", "/")
    return f"{path}/" if (Path(__file__).resolve().parent.parent / path).is_dir() else f"{path}.py"


def layer_of(module: str) -> int:
    """The index in :data:`LAYERS` of ``module`` (a dotted name under ``replication``): the layer of its longest
    declared prefix.  Raises ValueError for a module no layer holds."""
    best, index = -1, None
    for i, (_, prefixes, _) in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".") and prefix != "replication") and len(prefix) > best:
                best, index = len(prefix), i
    if index is None:
        raise ValueError(f"module={module!r} is not allowed: expected a module that a layer of "
                         "replication/layers.py holds")
    return index


def layers_markdown() -> str:
    """The layers as ``docs/architecture.md`` shows them (a test holds the two together), from the bottom up."""
    rows = ["| layer | modules | what | may import |", "| --- | --- | --- | --- |"]
    for i, (name, prefixes, what) in enumerate(LAYERS):
        where = ", ".join(f"`{path_of(p)}`" for p in prefixes)
        below = ", ".join(ONLY[name]) if name in ONLY else f"layers 1-{i}" if i else "nothing of the package"
        rows.append(f"| {i + 1}. {name} | {where} | {what} | {below} |")
    return "\n".join(rows)


def modules_of(root: Path | None = None) -> list[Path]:
    """Every module of the package and every figure script, as files relative to the repository ``root``."""
    root = root or Path(__file__).resolve().parent.parent
    files = [*(root / "replication").rglob("*.py"), *(root / "figures").glob("*.py")]
    return sorted(p.relative_to(root) for p in files if "__pycache__" not in p.parts)


def _module_name(path: Path) -> str:
    parts = list(path.with_suffix("").parts)
    if parts[0] == "figures":
        parts = ["replication", "figures", *parts[1:]]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


#: Abbreviations after which a full stop ends no sentence.
_ABBREVIATIONS = ("Sec", "Secs", "Fig", "Figs", "eq", "eqs", "e.g", "i.e", "cf")


def _first_sentence(text: str) -> str:
    import re

    for match in re.finditer(r"(\S+)\. (?=[A-Z(])", text):
        if match.group(1).lstrip("(") not in _ABBREVIATIONS:
            return text[:match.end() - 1]
    return text


def tree_markdown(root: Path | None = None) -> str:
    """Every module, layer by layer from the bottom up, with the first line of its docstring: the tree as
    ``docs/architecture.md`` shows it (a test holds the two together, and both against ``git ls-files``)."""
    import ast

    root = root or Path(__file__).resolve().parent.parent
    lines = []
    for i, (name, _, _) in enumerate(LAYERS):
        here = [p for p in modules_of(root) if layer_of(_module_name(p)) == i]
        lines.append(f"- **{i + 1}. {name}**")
        for path in here:
            doc = ast.get_docstring(ast.parse((root / path).read_text())) or ""
            first = _first_sentence(" ".join(doc.split("\n\n")[0].split()))
            lines.append(f"  - `{path.as_posix()}`: {first}")
    return "\n".join(lines)
