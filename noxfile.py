"""Sessions: ``nox -s tests``, ``nox -s figures [-- --quick]``, ``nox -s verify [-- --quick]``, ``nox -s archive``,
``nox -s convergence``, ``nox -s lint``, ``nox -s benchmark``.

Every session installs the package with the exact versions in
``constraints.txt``, so a rerun next year gets the same environment.
"""

import os
import runpy

import nox

nox.options.sessions = ["lint", "tests"]
nox.options.reuse_existing_virtualenvs = True

CONSTRAINTS = ("-c", "constraints.txt")
#: The arithmetic pins of replication/cpu.py (the one place they are set), so that every session's processes start
#: with them: the same bits on any x86-64 CPU.
_CPU = runpy.run_path("replication/cpu.py")
ENV = {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
       **{name: value for name, value in _CPU["pinned_environment"](os.environ).items() if name in _CPU["PINS"]}}


def install(session, extras=""):
    session.install(*CONSTRAINTS, "-e", f".{extras}")


#: pytest's workers (pytest-xdist): one a core.  The tests share their builds through one cache folder
#: (tests/conftest.py), so a second worker loads what the first computed.
WORKERS = ("-n", "auto")


@nox.session
def tests(session):
    """The test suite (pytest, on every core through pytest-xdist), rendering through EGL; the fifteen slowest
    tests are listed at the end."""
    install(session, "[test]")
    session.run("pytest", *WORKERS, "--durations=15", *session.posargs, env=ENV)


@nox.session
def figures(session):
    """The figure pipeline and the HTML report: ``python -m replication figures``."""
    install(session)
    session.run("python", "-m", "replication", "figures", *session.posargs, env=ENV)


@nox.session
def verify(session):
    """Rebuild the full run (``-- --quick``: the quick run) and compare every table with the archive in results/;
    fails on any difference: ``python -m replication verify``."""
    install(session)
    session.run("python", "-m", "replication", "verify", *session.posargs, env=ENV)


@nox.session
def archive(session):
    """Replace results/full and results/quick with this version's tables (commit first): ``python -m replication
    archive``."""
    install(session)
    session.run("python", "-m", "replication", "archive", *session.posargs, env=ENV)
    session.run("python", "-m", "replication", "archive", "--quick", *session.posargs, env=ENV)


@nox.session
def lint(session):
    """Ruff over the package, figures, tests and this file."""
    session.install(*CONSTRAINTS, "ruff")
    session.run("ruff", "check", ".")


@nox.session
def benchmark(session):
    """Learning, rendering and pipeline throughput, written to reports/tables/benchmark.json (``-- --quick``)."""
    install(session)
    session.run("python", "-m", "replication", "benchmark", *session.posargs, env=ENV)


@nox.session
def convergence(session):
    """The convergence study (learned error against demonstrations, decision 12), which takes longer than the full
    build may; writes results/convergence/, which every report shows: ``python -m replication convergence``."""
    install(session)
    session.run("python", "-m", "replication", "convergence", *session.posargs, env=ENV)


@nox.session
def scenes(session):
    """The scene study (the verdict under other object layouts and camera heights), into results/scenes/, which
    every report shows: ``python -m replication scenes``."""
    install(session)
    session.run("python", "-m", "replication", "scenes", *session.posargs, env=ENV)


@nox.session
def multiverse(session):
    """The multiverse of silent choices (a specification curve), into results/multiverse/ (about 20 minutes on two
    cores; pass --scheduler tcp://HOST:PORT to run it on a Dask cluster)."""
    install(session)
    session.run("python", "-m", "replication", "multiverse", *session.posargs, env=ENV)
