"""The arithmetic pins (replication/cpu.py): every table-making stage gives the same bits under what other CPUs'
libraries would choose (replication/emulate.py), and the pins are in effect wherever the package computes."""

import json
import os
import subprocess
import sys

import pytest

from replication import cpu, emulate

#: A BLAS product and libm's exp, the two things the pins fix that this machine can show changing.
PROBE = """
import hashlib, json, numpy as np
from replication import cpu
rng = np.random.default_rng(0)
a, b, x = rng.normal(size=(3, 3)), rng.normal(size=(3, 1000)), rng.uniform(-5, 5, 100000)
print(json.dumps({"product": hashlib.sha256((a @ b).tobytes()).hexdigest(),
                  "exp": hashlib.sha256(np.exp(x).tobytes()).hexdigest(), "pinned": cpu.in_effect()["pinned"]}))
"""


def _probe(env: dict) -> dict:
    """The probe in a fresh process started as ``python -m replication`` starts (the pins set before numpy)."""
    base = {k: v for k, v in os.environ.items() if k not in cpu.PINS and k != cpu.UNPINNED}
    code = f"from replication import cpu; cpu.restart_pinned()\n{PROBE}"
    done = subprocess.run([sys.executable, "-c", code], env={**base, **env}, capture_output=True, text=True,
                          timeout=120, check=True)
    return json.loads(done.stdout)


def test_this_test_run_computes_with_the_pins():
    state = cpu.in_effect()
    assert state["pinned"], cpu.problems(state)
    assert state["openblas"] and all(kernel == f"{cpu.OPENBLAS_KERNEL} x1" for kernel in state["openblas"])
    assert state["numpy_dispatched"] == [] and state["numba_cpu"] == "generic"


def test_pinned_environment_sets_every_pin_and_keeps_other_glibc_tunables():
    env = cpu.pinned_environment({"GLIBC_TUNABLES": "glibc.malloc.check=3:glibc.cpu.hwcaps=-AVX", "OTHER": "x"})
    assert env["GLIBC_TUNABLES"] == f"glibc.malloc.check=3:glibc.cpu.hwcaps={cpu.GLIBC_HWCAPS}"
    assert all(env[name] == value for name, (value, _) in cpu.PINS.items() if name != "GLIBC_TUNABLES")
    assert env["OTHER"] == "x"
    assert cpu.pinned_environment({cpu.UNPINNED: "1", "OPENBLAS_CORETYPE": "Haswell"})["OPENBLAS_CORETYPE"] == "Haswell"


def test_shell_exports_are_the_pins():
    lines = cpu.shell_exports().splitlines()
    assert [line.split("=", 1)[0] for line in lines] == [f"export {name}" for name in cpu.PINS]


def test_isa_levels_from_flags():
    v2 = {"sse4_2", "popcnt", "ssse3", "sse4_1"}
    v3 = v2 | {"avx", "avx2", "fma", "bmi1", "bmi2", "f16c", "movbe"}
    assert cpu.isa_level(v2) == "x86-64-v2"
    assert cpu.isa_level(v3) == "x86-64-v3 (AVX2, FMA)"
    assert cpu.isa_level(v3 | {"avx512f", "avx512bw", "avx512cd", "avx512dq", "avx512vl"}) == "x86-64-v4 (AVX-512)"
    assert cpu.isa_level(set()) == "unknown"


def test_without_the_pins_another_kernel_or_libm_changes_the_bits_and_with_them_nothing_does():
    """The emulation's knobs are real: on this machine each changes a result, unless the pins are in place."""
    flags = cpu.cpu_flags()
    if not {"avx2", "fma"} <= flags:
        pytest.skip("this CPU runs neither OpenBLAS's Haswell kernel nor glibc's FMA variants")
    # numpy's own AVX-512 exp (on a CPU that has AVX-512) never calls libm, so numpy is held at its baseline
    # loops in these probes: np.exp is then libm's, and only the knob under test changes
    unpinned = {cpu.UNPINNED: "1", "NPY_DISABLE_CPU_FEATURES": cpu.NUMPY_DISABLED}
    fast = _probe({**unpinned, "OPENBLAS_CORETYPE": "Haswell"})
    assert not fast["pinned"]
    slow_blas = _probe({**unpinned, "OPENBLAS_CORETYPE": "Sandybridge"})
    no_fma = _probe({**unpinned, "OPENBLAS_CORETYPE": "Haswell", "GLIBC_TUNABLES": f"glibc.cpu.hwcaps={cpu.GLIBC_HWCAPS}"})
    assert fast["product"] != slow_blas["product"]
    assert fast["exp"] != no_fma["exp"]
    pinned = [_probe({"OPENBLAS_CORETYPE": kernel}) for kernel in ("Haswell", "Sandybridge")]
    assert all(p["pinned"] for p in pinned)
    assert pinned[0] == pinned[1]


def test_digests_see_every_bit_and_ignore_wall_time():
    import numpy as np
    import pandas as pd

    a = np.array([1.0, 2.0])
    assert emulate.digest(a) != emulate.digest(np.array([1.0, np.nextafter(2.0, 3.0)]))
    assert emulate.digest({"x": a}) != emulate.digest({"y": a})
    frame = pd.DataFrame({"v": [0.1, 0.2], "seconds": [1.0, 2.0]})
    assert emulate.digest(frame) == emulate.digest(frame.assign(seconds=[3.0, 4.0]))
    assert emulate.digest(frame) != emulate.digest(frame.assign(v=[0.1, np.nextafter(0.2, 1.0)]))


def test_combined_settings_make_every_choice_once_and_no_library_choose_twice():
    chosen = emulate.settings()
    packed = emulate.combined(chosen)
    first = next(iter(chosen))
    assert next(iter(packed)) == first and packed[first] == chosen[first]
    names = [name for group in list(packed)[1:] for name in group.split(" + ")]
    assert sorted(names) == sorted(list(chosen)[1:])  # every setting, once
    for group, env in list(packed.items())[1:]:
        members = group.split(" + ")
        assert sum(len(chosen[name]) for name in members) == len(env)  # no variable set by two of its settings
        assert all(env[k] == v for name in members for k, v in chosen[name].items())
    assert len(packed) < len(chosen)


@pytest.mark.slow
def test_every_emulated_cpu_gives_the_same_bits(gl):
    """Item 2 of issue 25: every table-making stage (values, demonstrations, projected and rendered perception,
    view runs and baselines, imitation, the budget's search, the objective's maps) under each other CPU's choices,
    each in a fresh process, with the pins in place.  The settings are combined (:func:`emulate.combined`): each
    process is a CPU whose every library chooses otherwise at once, and every setting is made in one of them."""
    comparison = emulate.compare(pinned=True, jobs=2, combine=True)
    assert all(result["arithmetic"]["pinned"] for result in comparison.results.values()), comparison.lines()
    assert comparison.identical, "\n".join(comparison.lines())
    digests = next(iter(comparison.results.values()))["digests"]
    for stage in ("values (cached)", "demonstrations (cached)", "view-run (cached)", "rendered-check (cached)",
                  "imitation (cached)", "budget (cached)", "objective (cached)", "viewer-frames (cached)"):
        assert stage in digests, sorted(digests)
