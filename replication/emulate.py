"""Other CPUs emulated on this one: the same computations under the choices another CPU's libraries would make.

A CPU changes the arithmetic only through what its libraries choose by it (:mod:`replication.cpu`): OpenBLAS's
kernel, numpy's dispatch level, numba's target, glibc's libm variants and llvmpipe's JIT.  Each of those choices
can be forced on this machine by an environment variable, so each :data:`SETTINGS` entry is another CPU as far
as the arithmetic can tell.  :func:`compare` runs :func:`fingerprint` (every stage that makes a table, on a small
configuration, one digest per stage) in a fresh process under each setting and reports which stages differ from
the first.  With the pins in place every setting must give the same digests (``tests/test_cpu.py``); with
``REPLICATION_UNPINNED=1`` they do not, which shows that the comparison can fail.

``python -m replication emulate [--quick]`` runs it from the command line (``--quick``: the quick build's stages
instead of the small configuration, minutes per setting).
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass, fields, is_dataclass
from pathlib import Path

#: Another CPU, as its libraries would choose: name -> environment.  A CPU with AVX-512 cannot be emulated on
#: one without it (OpenBLAS's SkylakeX kernel would stop at its first instruction), so it is added only where
#: this CPU has AVX-512 (:func:`settings`).
SETTINGS: dict[str, dict[str, str]] = {
    "as this CPU chooses": {},
    "OpenBLAS Haswell": {"OPENBLAS_CORETYPE": "Haswell"},
    "OpenBLAS Sandybridge": {"OPENBLAS_CORETYPE": "Sandybridge"},
    "OpenBLAS Nehalem": {"OPENBLAS_CORETYPE": "Nehalem"},
    "OpenBLAS 2 threads": {"OPENBLAS_NUM_THREADS": "2"},
    "numpy without AVX-512": {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR"},
    "numpy without X86_V3": {"NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR"},
    "numba for this CPU": {"NUMBA_CPU_NAME": "host"},
    "numba for a generic CPU": {"NUMBA_CPU_NAME": "generic"},
    "libm without FMA": {"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-FMA4"},
    "llvmpipe with SSE4.1": {"GALLIUM_OVERRIDE_CPU_CAPS": "sse4.1", "LP_NATIVE_VECTOR_WIDTH": "128"},
    "llvmpipe 256 bits wide": {"LP_NATIVE_VECTOR_WIDTH": "256"},
}
AVX512_SETTING = ("OpenBLAS SkylakeX", {"OPENBLAS_CORETYPE": "SkylakeX"})

#: Fields that measure the machine's wall time, not the method (verification does not compare them either).
WALL_TIME_FIELDS = ("seconds", "render_seconds")

#: The stages whose results make every table: values, demonstrations, perception (projected and rendered, and the
#: rendered panels of Fig. 3), view runs and their baselines, imitation, the error budget's search, the objective's landscapes and the selection
#: rules, recognition and robustness, and their summaries.
STAGES = ("values-summary", "view-summary", "ablation-summary", "sweep-summary", "map-summary", "selection",
          "mechanism-summaries", "purpose-tables", "imitation-tables", "budget-tables", "threshold-tables",
          "visibility-summary", "scene", "viewer-frames")


def settings() -> dict[str, dict[str, str]]:
    """:data:`SETTINGS`, with OpenBLAS's AVX-512 kernel where this CPU can run it."""
    from replication.cpu import cpu_flags

    return {**SETTINGS, **(dict([AVX512_SETTING]) if "avx512f" in cpu_flags() else {})}


def combined(chosen: dict[str, dict[str, str]]) -> dict[str, dict[str, str]]:
    """The settings of ``chosen`` after its first (the baseline, alone), packed into as few processes as can hold
    them: a setting joins the first process whose settings set none of its variables, so each process is one other
    CPU whose libraries each make one of their choices (a real CPU makes all of them at once), and every setting
    is still made in a fresh process.  Names are the settings' names joined by " + "."""
    baseline, *others = chosen
    groups: list[list[str]] = []
    for name in others:
        group = next((g for g in groups if not any(chosen[name].keys() & chosen[other].keys() for other in g)), None)
        if group is None:
            groups.append(group := [])
        group.append(name)
    return {baseline: chosen[baseline],
            **{" + ".join(group): {k: v for name in group for k, v in chosen[name].items()} for group in groups}}


def digest(value) -> str:
    """A SHA-256 of a result's every bit: arrays by dtype, shape and bytes, tables by their columns' arrays, floats
    by their exact hexadecimal form, containers in a fixed order."""
    h = hashlib.sha256()
    _feed(h, value)
    return h.hexdigest()[:16]


def _feed(h, value) -> None:
    import numpy as np
    import pandas as pd

    if isinstance(value, np.ndarray):
        h.update(f"array {value.dtype.str} {value.shape}".encode())
        h.update(np.ascontiguousarray(value).tobytes() if not value.dtype.hasobject else repr(value.tolist()).encode())
    elif isinstance(value, pd.DataFrame):
        h.update(f"frame {list(map(str, value.columns))} {len(value)}".encode())
        for column in (c for c in value.columns if c not in WALL_TIME_FIELDS):
            _feed(h, value[column].to_numpy())
    elif isinstance(value, pd.Series):
        _feed(h, value.to_numpy())
    elif is_dataclass(value) and not isinstance(value, type):
        h.update(type(value).__name__.encode())
        for f in fields(value):
            if f.name in WALL_TIME_FIELDS:
                continue
            h.update(f.name.encode())
            _feed(h, getattr(value, f.name))
    elif isinstance(value, dict):
        h.update(b"dict")
        for key in sorted(value, key=repr):
            h.update(repr(key).encode())
            _feed(h, value[key])
    elif isinstance(value, (list, tuple)):
        h.update(f"seq {len(value)}".encode())
        for item in value:
            _feed(h, item)
    elif isinstance(value, float | np.floating):
        h.update(float(value).hex().encode())
    else:
        h.update(repr(value).encode())


def small_config():
    """The configuration of the emulation test: the quick one, smaller, still running every path once."""
    from replication.config import Config

    return Config.quick_config().replace(
        view={"demos": 120, "eval_every": 60, "standardise_demos": 20},
        evaluation={"seeds": 2, "bootstrap": 50, "ablation_seeds": 1, "ablation_demos": 120,
                    "rendered_check_demos": 1, "parallel_right": (0.3,), "angles": (0.0, 105.0),
                    "map_back": (0.1,), "map_right": (0.3,), "map_angles": (105.0,), "map_distance": (0.0,),
                    "heldout_demos": 20, "imitation_demos": 1, "noise_levels": (1.0,), "drop_levels": (0.3,)},
        mechanism={"seeds": (100,), "demos": 60, "starts": 3, "max_evaluations": 30, "slice_points": 3,
                   "map_points": 3, "budget_evaluations": 30, "segment_points": 3,
                   "coords_candidates": ("normalised", "standardised"), "beta_candidates": (0.01,)})


def fingerprint(quick: bool = False) -> dict:
    """Every table-making stage computed here from nothing (no cache), one digest per stage and per cached stage's
    results, with what the libraries chose (:func:`replication.cpu.in_effect`)."""
    from replication import cpu
    from replication.config import Config
    from replication.engine.cache import Cache
    from replication.engine.pipeline import Pipeline
    from replication.studies import STAGES as GRAPH

    config = Config.quick_config() if quick else small_config()
    pipeline = Pipeline(config, GRAPH, Cache(enabled=False), progress=False)
    for name in STAGES:
        pipeline.result(name)
    stage_of = {key: call.stage for call, (key, _) in pipeline._keys.items()}
    cached: dict[str, list[tuple[str, str]]] = {}
    for key, value in pipeline._memo.items():
        cached.setdefault(stage_of[key], []).append((key, digest(value)))
    digests = {name: digest(value) for name, value in sorted(pipeline.products.items())}
    digests.update({f"{name} (cached)": digest(sorted(entries)) for name, entries in sorted(cached.items())})
    return {"digests": digests, "arithmetic": cpu.in_effect()}


@dataclass(frozen=True)
class Comparison:
    """Each setting's digests against the first setting's."""

    baseline: str
    results: dict[str, dict]

    def differing(self, setting: str) -> list[str]:
        base, mine = self.results[self.baseline]["digests"], self.results[setting]["digests"]
        return sorted(name for name in base.keys() | mine.keys() if base.get(name) != mine.get(name))

    @property
    def identical(self) -> bool:
        return not any(self.differing(name) for name in self.results)

    def lines(self) -> list[str]:
        out = []
        for name, result in self.results.items():
            differ = self.differing(name)
            state = "pinned" if result["arithmetic"]["pinned"] else "unpinned"
            out.append(f"{name} ({state}): " + (f"{len(differ)} of {len(result['digests'])} stages differ: "
                                                  + ", ".join(differ) if differ else
                                                  f"all {len(result['digests'])} stages identical"))
        return out


def compare(names: list[str] | None = None, pinned: bool = True, quick: bool = False, jobs: int = 1,
            timeout: float = 3600, combine: bool = False) -> Comparison:
    """:func:`fingerprint` in a fresh process under each setting (``names``, default all of :func:`settings`),
    with the pins on or off; ``jobs`` processes at a time.  ``combine``: the settings after the first packed into
    as few processes as hold them (:func:`combined`), one CPU whose every library chooses otherwise at once; by
    default one setting a process, which says which library's choice a difference comes from."""
    from concurrent.futures import ThreadPoolExecutor

    from replication import cpu

    chosen = settings()
    names = list(chosen) if names is None else names
    if combine:
        chosen = combined({name: chosen[name] for name in names})
        names = list(chosen)
    base = {k: v for k, v in os.environ.items() if k not in cpu.PINS and k != cpu.UNPINNED}

    def one(name: str) -> dict:
        env = {**base, **chosen[name]}
        if not pinned:
            env[cpu.UNPINNED] = "1"
        with tempfile.TemporaryDirectory(prefix="emulate-") as folder:
            out = Path(folder) / "fingerprint.json"
            command = [sys.executable, "-m", "replication", "fingerprint", "--out", str(out)] + (
                ["--quick"] if quick else [])
            done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=timeout)
            if done.returncode != 0:
                raise RuntimeError(f"emulating {name!r} failed ({done.returncode}): {done.stderr.strip()[-2000:]}")
            return json.loads(out.read_text())

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        results = dict(zip(names, pool.map(one, names), strict=True))
    return Comparison(names[0], results)
