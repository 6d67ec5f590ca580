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
