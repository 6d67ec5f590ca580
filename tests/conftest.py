import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


def pytest_configure(config):
    """Start the test run again with the arithmetic pins in its environment if it lacked them (glibc reads its
    tunables only when a process starts; replication/cpu.py), so that the tests see the same bits on any CPU."""
    from replication import cpu

    if not cpu.unpinned() and not cpu.started_pinned():
        capture = config.pluginmanager.getplugin("capturemanager")
        if capture is not None:
            capture.stop_global_capturing()  # give the new process the terminal, not pytest's capture files
        cpu.restart_pinned()
    _warm_kernels(config)


def _kernels_cold() -> bool:
    """Whether a numba kernel of the package has nothing in numba's on-disk cache (a fresh clone, or its source
    edited since): every process would then compile it for itself."""
    import importlib
    from pathlib import Path

    import numba

    import replication

    root = Path(replication.__file__).parent
    for path in root.rglob("*.py"):
        if "numba" not in path.read_text():
            continue
        module = importlib.import_module(".".join(("replication", *path.relative_to(root).with_suffix("").parts)))
        for kernel in vars(module).values():
            if not isinstance(kernel, numba.core.registry.CPUDispatcher) or kernel._cache is None:
                continue
            try:  # numba's own index of what it cached (its internals, pinned by constraints.txt)
                if not kernel._cache._cache_file._load_index():
                    return True
            except AttributeError:  # another numba: warm up, which costs one fingerprint at most
                return True
    return False


def _warm_kernels(config) -> None:
    """Before pytest-xdist starts its workers, compile the package's numba kernels once, in one process, by one
    fingerprint (replication/emulate.py: every table-making stage on a small configuration), so that the workers and
    the builds they start load them from numba's cache instead of each compiling them (about 16 s a process on a
    fresh clone).  Only for speed: where it cannot run, every process compiles as before."""
    import subprocess
    import sys
    import tempfile
    import time

    if os.environ.get("PYTEST_XDIST_WORKER") or not getattr(config.option, "numprocesses", None) or \
            not _kernels_cold():
        return
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="warm-kernels-") as folder:
        done = subprocess.run([sys.executable, "-m", "replication", "fingerprint", "--out", f"{folder}/f.json"],
                              capture_output=True, text=True)
    outcome = "compiled" if done.returncode == 0 else f"not compiled (exit {done.returncode})"
    config.stash[_WARMED] = f"numba kernels {outcome} before the workers started, in {time.perf_counter() - start:.1f} s"


_WARMED = pytest.StashKey[str]()


def pytest_report_header(config):
    return config.stash.get(_WARMED, None)


@pytest.fixture(scope="session")
def gl():
    """Skip rendering tests only where no GL backend exists at all, and say so."""
    from replication.sim import GLUnavailableError, check_gl

    try:
        check_gl()
    except GLUnavailableError as error:
        pytest.skip(f"no OpenGL backend on this machine: {error}")


@pytest.fixture(scope="session")
def values():
    """Both robots' value functions under the default scene and value learning (Sec. III-B)."""
    from replication.config import Config
    from replication.model.value import learn_robot_values

    return learn_robot_values(Config())


@pytest.fixture(scope="session")
def demonstration_sets(values):
    """Demonstration sets of the default values, made once per (configuration, seed) for the whole session."""
    from replication.model.demonstrations import demonstration_set

    made = {}

    def of(config, seed: int):
        if (config, seed) not in made:
            made[config, seed] = demonstration_set(config, values, seed)
        return made[config, seed]

    return of


@pytest.fixture(scope="session")
def shared_cache_dir(tmp_path_factory):
    """One cache folder for the tests that only read results, shared by every pytest-xdist worker of the run: the
    cache's locks make each entry once (replication.engine.pipeline), so what one test computes, every other test
    of the run loads.  Tests that count what a build computes, or damage entries, keep caches of their own."""
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):  # each worker has its own basetemp, under one folder of the run
        root = root.parent
    folder = root / "shared-cache"
    folder.mkdir(exist_ok=True)
    return folder


@pytest.fixture(scope="session")
def built(shared_cache_dir):
    """The tiny configuration's whole build, once for the whole run: the first pytest-xdist worker to ask builds it,
    under a file lock, and every other worker reads the same folder, which no test writes to:
    (index.html, its cache, its output folder)."""
    import fcntl
    from pathlib import Path

    from helpers import tiny_config

    from replication.build import build
    from replication.engine.cache import Cache

    root, cache = shared_cache_dir.parent, Cache(shared_cache_dir)
    out, done = root / "built-reports", root / "built-index"
    with open(root / "built.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file is closed, also when the build fails
        if not done.exists():
            done.write_text(str(build(tiny_config(), out_dir=out, cache=cache)))
    return Path(done.read_text()), cache, out
