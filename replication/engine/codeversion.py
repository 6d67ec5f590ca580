"""Which code made a result: the source of a stage's module and of every module of this package it imports, hashed
(:func:`code_version`), so that editing a module recomputes exactly the stages whose code it is."""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
from pathlib import Path

#: Modules left out of code versions: the package root (it only names the GL backend and the version), the
#: configuration module, whose values already enter every key through the fields a stage reads, and the parameter
#: declarations, which check values and never change one that passes.
UNVERSIONED = frozenset({"replication", "replication.config", "replication.params"})


def module_source(name: str) -> str:
    """The source text of a module of this package, read from its file (the module itself is not imported)."""
    spec = importlib.util.find_spec(name)
    if spec is None or spec.origin is None:
        raise ValueError(f"module {name!r} not found")
    return Path(spec.origin).read_text()


@functools.cache
def _imports(name: str, source: str) -> frozenset[str]:
    """Modules of this package that ``source`` (module ``name``) imports, anywhere in the file; parsed once per
    process for each source text (the closures of a build's stages share most of their modules)."""
    package = name if _is_package(name) else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            candidates = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                base = f"{parent}.{base}" if base else parent
            candidates = [base] + [f"{base}.{alias.name}" for alias in node.names]
        else:
            continue
        for candidate in candidates:
            if candidate.split(".")[0] != "replication":
                continue
            try:
                if importlib.util.find_spec(candidate) is None:
                    continue
            except (ModuleNotFoundError, ValueError):  # an attribute, not a module
                continue
            parts = candidate.split(".")
            found.update(".".join(parts[:i]) for i in range(1, len(parts) + 1))  # parents run on import too
    return frozenset(found)


def _is_package(name: str) -> bool:
    spec = importlib.util.find_spec(name)
    return spec is not None and spec.submodule_search_locations is not None


def module_closure(name: str) -> list[str]:
    """``name`` and every module of this package it imports, directly or not (less :data:`UNVERSIONED`)."""
    seen, stack = set(), [name]
    while stack:
        current = stack.pop()
        if current in seen:
            continue
        seen.add(current)
        stack.extend(_imports(current, module_source(current)) - seen)
    return sorted(seen - UNVERSIONED)


@functools.cache
def code_version(module: str) -> str:
    """Hash of the source of a stage's module and of its :func:`module_closure`.

    Read once per process, so editing a file during a run cannot file results
    of the old code under the new code's key.
    """
    digest = hashlib.sha256()
    for name in module_closure(module):
        digest.update(name.encode() + b"\0" + module_source(name).encode() + b"\0")
    return digest.hexdigest()[:16]
