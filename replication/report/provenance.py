"""Where a result came from: commit, dirty flag, package versions, platform, CPU, configuration, timings."""

from __future__ import annotations

import importlib.metadata
import os
import platform
import subprocess
import sys
from datetime import UTC, datetime
from pathlib import Path

from replication import cpu
from replication.config import Config, config_hash

PACKAGES = ("dm-control", "mujoco", "numpy", "scipy", "numba", "pandas", "matplotlib", "jinja2", "tqdm", "threadpoolctl")


def _git(*args: str, cwd: Path) -> str | None:
    try:
        return subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, check=True).stdout.strip("\n")
    except (OSError, subprocess.CalledProcessError):
        return None


def working_tree_changes(repo: Path) -> list[str] | None:
    """The paths that differ from the commit: modified, staged, deleted and untracked files (an untracked figure
    script makes tables too), ignored files and the archive (``results/``, what a build writes, not what makes
    it) left out; None outside a git checkout."""
    status = _git("status", "--porcelain", "--untracked-files=all", "--", ".", ":(exclude)results", cwd=repo)
    if status is None:
        return None
    return [line[3:] for line in status.splitlines() if line.strip()]


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def collect(config: Config, stats: dict, repo: Path, executor: str | None = None) -> dict:
    """Everything a reader needs to know where this build's results came from.

    ``stats`` are the pipeline's :class:`~replication.engine.pipeline.StageStats` by stage name.
    """
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = None
    changes = working_tree_changes(repo)
    return {
        "generated_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "git_commit": _git("rev-parse", "HEAD", cwd=repo),
        "git_dirty": None if changes is None else bool(changes),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpu": cpu_name(),
        "cpu_level": cpu.isa_level(),
        "cpu_count": os.cpu_count(),
        "arithmetic": cpu.in_effect(),
        "mujoco_gl": os.environ.get("MUJOCO_GL"),
        "packages": versions,
        "config_hash": config_hash(config),
        "quick": config.quick,
        "seed": config.seed,
        "config": config.to_dict(),
        "executor": executor,
        "stages": {name: {"seconds": round(s.seconds, 2), "cached": bool(s.computed or s.loaded),
                          "computed": s.computed, "loaded": s.loaded, "compute_seconds": round(s.compute_seconds, 2)}
                   for name, s in stats.items()},
    }
