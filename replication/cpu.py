"""The arithmetic pins: the same floating-point operations, and so the same bits, on every x86-64 CPU.

Every library that decides a table picks its code by the CPU it runs on, and the per-step descent of eq. (7)
amplifies a last-bit difference into a different learned T.  Each choice is pinned here, in the process's
environment, before any of those libraries is loaded (``replication/__init__.py`` calls :func:`apply` before it
imports anything else, as it sets ``MUJOCO_GL``):

=========================  ==========================  =====================================================
library                    variable                    what the CPU would otherwise choose
=========================  ==========================  =====================================================
OpenBLAS (numpy's, scipy's) ``OPENBLAS_CORETYPE``       the kernel of every product, inverse, SVD and norm
                           ``OPENBLAS_NUM_THREADS``    how a long reduction is split into partial sums
numpy                      ``NPY_DISABLE_CPU_FEATURES`` its AVX2/AVX-512 loops (``tanh``, ``sin``, ``exp`` ...)
numba                      ``NUMBA_CPU_NAME``          the machine code of the compiled eq. (7) (fastview)
glibc's libm               ``GLIBC_TUNABLES``          its FMA variants of ``exp``, ``log``, ``sin``, ``pow``
Mesa llvmpipe (rendering)  ``GALLIUM_OVERRIDE_CPU_CAPS`` the JIT's vector width and fused multiply-adds
                           ``LP_NATIVE_VECTOR_WIDTH``
=========================  ==========================  =====================================================

Each pin is the baseline that every CPU numpy 2.4 runs on has (x86-64-v2: SSE4.2, no AVX), so no CPU is
excluded.  glibc reads ``GLIBC_TUNABLES`` only when a process starts: ``python -m replication`` (and the test
suite's ``conftest.py``) therefore start themselves again with the pins in their environment
(:func:`restart_pinned`), and every worker process inherits them.  :func:`in_effect` reads what each library
actually chose, for the provenance and for the checks that refuse to archive unpinned results.

``REPLICATION_UNPINNED=1`` turns the pins off, for the test that shows they matter; it is recorded, and such a
build is never archived.

This module imports nothing but the standard library, so that it can run before numpy and be read by the
noxfile.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

#: The OpenBLAS kernel: SSE2-SSE4.2 code that every x86-64-v2 CPU runs (Haswell, SkylakeX and Zen kernels use
#: FMA and wider registers, and round differently).
OPENBLAS_KERNEL = "Nehalem"
#: numpy's dispatch targets above its x86-64-v2 baseline, all turned off.
NUMPY_DISABLED = "X86_V3 X86_V4 AVX512_ICL AVX512_SPR"
#: glibc's CPU features whose libm variants round differently from its SSE2 code (tested: its AVX variants do not).
GLIBC_HWCAPS = "-AVX2,-FMA,-FMA4"

#: Every pin: variable -> (value, why).
PINS: dict[str, tuple[str, str]] = {
    "OPENBLAS_CORETYPE": (OPENBLAS_KERNEL, "one BLAS/LAPACK kernel on every CPU"),
    "OPENBLAS_NUM_THREADS": ("1", "one thread, so one order of partial sums"),
    "NPY_DISABLE_CPU_FEATURES": (NUMPY_DISABLED, "numpy's baseline loops only"),
    "NUMBA_CPU_NAME": ("generic", "compiled code for the generic x86-64 CPU, not the host"),
    "GLIBC_TUNABLES": (f"glibc.cpu.hwcaps={GLIBC_HWCAPS}", "glibc's libm without its FMA variants"),
    "GALLIUM_OVERRIDE_CPU_CAPS": ("sse4.1", "llvmpipe's JIT without AVX or FMA"),
    "LP_NATIVE_VECTOR_WIDTH": ("128", "llvmpipe's vectors 128 bits wide on every CPU"),
}
#: Set to ``1`` to leave every library to choose by the CPU (testing only; such a build is never archived).
UNPINNED = "REPLICATION_UNPINNED"
_RESTARTED = "REPLICATION_PINNED_RESTART"


def unpinned(environ=os.environ) -> bool:
    return environ.get(UNPINNED, "") == "1"


def pinned_environment(environ=os.environ) -> dict[str, str]:
    """``environ`` with the pins set (unless :data:`UNPINNED`).  Other glibc tunables a user set are kept."""
    env = dict(environ)
    if unpinned(env):
        return env
    for name, (value, _) in PINS.items():
        if name == "GLIBC_TUNABLES":
            others = [t for t in env.get(name, "").split(":") if t and not t.startswith("glibc.cpu.hwcaps=")]
            value = ":".join([*others, value])
        env[name] = value
    return env


#: Whether this process is the one :func:`restart_pinned` started (its marker is taken out of the environment at
#: once, so that the processes this one starts do not inherit it).
_restarted = os.environ.pop(_RESTARTED, None) == "1"


def apply() -> None:
    """Set the pins in this process's environment: effective for every library not yet loaded, and for every
    process started from here."""
    os.environ.update(pinned_environment())


def _start_environment() -> dict[str, str] | None:
    """The environment this process started with (glibc read its tunables from it), or None where unknown."""
    try:
        raw = Path("/proc/self/environ").read_bytes()
    except OSError:
        return None
    return dict(item.split("=", 1) for item in raw.decode(errors="replace").split("\0") if "=" in item)


def started_pinned() -> bool:
    """Whether this process started with every pin in its environment (what glibc needs)."""
    start = _start_environment()
    if start is None:
        return True  # not Linux: nothing reads the environment only at start
    wanted = pinned_environment(start)
    return all(start.get(name) == wanted.get(name) for name in PINS) or unpinned(start)


def restart_pinned() -> None:
    """Start this process again, with the same command line, if it did not start with the pins; a no-op where it
    did, where the pins are off, or where the restart already happened once."""
    if _restarted or unpinned() or started_pinned():
        return
    env = {**pinned_environment(), _RESTARTED: "1"}
    sys.stdout.flush()
    sys.stderr.flush()
    os.execve(sys.executable, [sys.executable, *sys.orig_argv[1:]], env)


def shell_exports() -> str:
    """The pins as shell ``export`` lines (``eval "$(python -m replication env)"`` before starting Python)."""
    return "\n".join(f"export {name}='{value}'" for name, value in pinned_environment().items() if name in PINS)


def cpu_flags() -> set[str]:
    """This CPU's feature flags (``/proc/cpuinfo``; empty where unknown)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


#: The x86-64 micro-architecture levels, each with the flags it adds (as ``/proc/cpuinfo`` names them).
LEVELS = (("x86-64-v2", {"sse4_2", "popcnt", "ssse3", "sse4_1"}),
          ("x86-64-v3", {"avx", "avx2", "fma", "bmi1", "bmi2", "f16c", "movbe"}),
          ("x86-64-v4", {"avx512f", "avx512bw", "avx512cd", "avx512dq", "avx512vl"}))


def isa_level(flags: set[str] | None = None) -> str:
    """The highest x86-64 level this CPU has (what its libraries would choose by): "x86-64-v4 (AVX-512)" etc."""
    flags = cpu_flags() if flags is None else flags
    level = "x86-64" if flags else "unknown"
    for name, needed in LEVELS:
        if not needed <= flags:
            break
        level = name
    return level + {"x86-64-v3": " (AVX2, FMA)", "x86-64-v4": " (AVX-512)"}.get(level, "")


def in_effect() -> dict:
    """What each library chose in this process, beside what the pins ask for; ``pinned`` is true when all match.

    Reads numpy's dispatch table, the OpenBLAS libraries loaded (through threadpoolctl), numba's target, and the
    environment glibc and Mesa read.
    """
    import numpy as np
    from threadpoolctl import threadpool_info

    features = np.__config__.CONFIG.get("SIMD Extensions", {})
    from numpy._core import _multiarray_umath as umath  # numpy's table of the CPU features it dispatches to

    dispatched = [f for f in umath.__cpu_dispatch__ if umath.__cpu_features__.get(f)]
    blas = sorted({(lib.get("internal_api"), lib.get("architecture"), lib.get("num_threads"))
                   for lib in threadpool_info() if lib.get("internal_api") == "openblas"}, key=str)
    numba_cpu = None
    if "numba" in sys.modules or _can_import("numba"):
        from numba.core import config as numba_config

        numba_cpu = numba_config.CPU_NAME or "host"
    start = _start_environment() or dict(os.environ)
    glibc = start.get("GLIBC_TUNABLES", "")
    mesa = {name: os.environ.get(name) for name in ("GALLIUM_OVERRIDE_CPU_CAPS", "LP_NATIVE_VECTOR_WIDTH")}
    checks = {
        "openblas": bool(blas) and all(arch == OPENBLAS_KERNEL and threads == 1 for _, arch, threads in blas),
        "numpy": not dispatched,
        "numba": numba_cpu == "generic",
        "glibc": f"glibc.cpu.hwcaps={GLIBC_HWCAPS}" in glibc.split(":"),
        "mesa": all(mesa[name] == PINS[name][0] for name in mesa),
    }
    return {
        "pinned": all(checks.values()),
        "unpinned_on_request": unpinned(),
        "checks": checks,
        "openblas": [f"{arch} x{threads}" for _, arch, threads in blas],
        "numpy_baseline": list(umath.__cpu_baseline__),
        "numpy_dispatched": dispatched,
        "numpy_simd": features.get("baseline"),
        "numba_cpu": numba_cpu,
        "glibc_tunables": glibc,
        "mesa": mesa,
    }


def _can_import(name: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(name) is not None


def problems(state: dict | None = None) -> list[str]:
    """What is not pinned in this process, one phrase each (empty when everything is)."""
    state = in_effect() if state is None else state
    if state["unpinned_on_request"]:
        return [f"the pins are off ({UNPINNED}=1)"]
    what = {
        "openblas": f"OpenBLAS runs {', '.join(state['openblas']) or 'no known kernel'} (wanted {OPENBLAS_KERNEL} x1)",
        "numpy": f"numpy dispatches to {', '.join(state['numpy_dispatched'])} (numpy was imported before the pins)",
        "numba": f"numba compiles for {state['numba_cpu']} (wanted generic)",
        "glibc": "glibc's libm chose its variants before the pins (the process started without GLIBC_TUNABLES)",
        "mesa": "Mesa's llvmpipe is not pinned",
    }
    return [what[name] for name, ok in state["checks"].items() if not ok]
