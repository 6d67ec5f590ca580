"""Every failure path clear (issue 19): the archive read-only to builds and checked against its manifest, damaged
archives that never stop a build, contradictions and repeats refused before anything runs, numbers however they
are written, output folders checked before computing and swapped whole, and signals that stop in one line.

Each table row is one case and says what it must give: ``clear`` (one line naming the parameter, the value and
what is allowed, nothing computed or written) or ``correct`` (the right behaviour, checked).  The cache's own
cases (damaged entries, the fuzz test, the per-entry lock) are in ``tests/test_cache.py`` and
``tests/test_codec.py``.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import cli_refuses, one_line, refused, tiny_config

from replication import cli
from replication.archive import store
from replication.archive.verify import verify
from replication.config import Config, config_hash

ROOT = Path(__file__).resolve().parents[1]


_one_line = one_line


# --- the command line: arguments and folders -------------------------------------------------------------------

LONG = "x" * 300
#: (arguments, what the one line must name, what the case is); ``{tmp}`` is a fresh folder, ``{root}`` the checkout.
CLI_CASES = [
    # 1. an --out into the archive (the tester's first reproduction), and every other protected folder
    (["verify", "--quick", "--out", "{root}/results/quick"], ("--out=", "archived results")),
    (["figures", "--out", "{root}/results"], ("--out=", "archived results")),
    (["figures", "--quick", "--cache-dir", "{root}/results/cache"], ("--cache-dir=", "archived results")),
    (["figures", "--out", "{root}"], ("--out=", "checkout's root")),
    (["figures", "--out", "{root}/figures/out"], ("--out=", "figure scripts")),
    (["figures", "--out", "{root}/replication/out"], ("--out=", "package's source")),
    (["figures", "--out", "{root}/tests/out"], ("--out=", "tests")),
    (["figures", "--out", "{root}/docs"], ("--out=", "documentation")),
    (["figures", "--cache-dir", "{root}/.git/cache"], ("--cache-dir=", "history")),
    # 7. folders that cannot be written, found before anything is computed
    (["figures", "--out", ""], ("--out=''", "empty name")),
    (["figures", "--cache-dir", " "], ("--cache-dir=' '", "empty name")),
    (["figures", "--out", "/proc/x"], ("--out='/proc/x'", "system folder")),
    (["figures", "--out", "/sys/x"], ("--out='/sys/x'", "system folder")),
    (["figures", "--cache-dir", "/proc/x"], ("--cache-dir='/proc/x'", "system folder")),
    (["figures", "--out", "{tmp}/dangling"], ("--out=", "symbolic link")),
    (["figures", "--out", "{tmp}/" + LONG], ("--out=", "bytes long")),
    (["figures", "--cache-dir", "{tmp}/" + LONG + "/c"], ("--cache-dir=", "bytes long")),
    (["figures", "--out", "{tmp}/clash"], ("--out=", "tables is a file")),
    (["figures", "--out", "{tmp}/dirindex"], ("--out=", "index.html is not a file")),
    (["figures", "--cache-dir", "{tmp}/cacheclash"], ("--cache-dir=", "values is a file")),
    (["figures", "--out", "{tmp}/afile/out"], ("--out=", "is a file, not a folder")),
    # the scheduler, named and checked
    (["figures", "--scheduler", ""], ("--scheduler=''", "tcp://HOST:PORT")),
    (["figures", "--scheduler", "bogus"], ("--scheduler='bogus'", "tcp://HOST:PORT")),
    # --set (issue 20): a malformed setting, an unknown field, a value out of range, a replication field
    (["figures", "--set", "first_seed=10"], ("--set", "SECTION.FIELD=VALUE")),
    (["verify", "--set", "evaluation.first_sed=10"], ("--set", "evaluation field")),
    (["verify", "--set", "view.beta=2"], ("--set view.beta=2", "expected")),
    (["figures", "--set", "evaluation.first_seed=-1"], ("--set evaluation.first_seed=-1", "expected")),
    (["figures", "--set", "evaluation.multiverse_demos=[50]"],
     ("evaluation.multiverse_demos", "view.standardise_demos")),
    (["figures", "--scheduler", "tcp://host"], ("--scheduler='tcp://host'", "tcp://HOST:PORT")),
    (["figures", "--seed", "-1"], ("--seed=-1", "expected")),
]


def _fill(args: list[str], tmp: Path) -> list[str]:
    return [a.replace("{tmp}", str(tmp)).replace("{root}", str(ROOT)) for a in args]


def _prepare(tmp: Path) -> None:
    (tmp / "dangling").symlink_to(tmp / "nowhere" / "at-all")
    (tmp / "clash").mkdir()
    (tmp / "clash" / "tables").write_text("")
    (tmp / "dirindex" / "index.html").mkdir(parents=True)
    (tmp / "cacheclash").mkdir()
    (tmp / "cacheclash" / "values").write_text("")
    (tmp / "afile").write_text("")


@pytest.mark.parametrize(("args", "names"), CLI_CASES, ids=[" ".join(a)[:60] for a, _ in CLI_CASES])
def test_a_folder_or_argument_a_build_cannot_use_is_refused_in_one_line(tmp_path, capsys, monkeypatch, args,
                                                                         names):
    """Class: clear.  Exit 2 before anything is computed; the archive and the source are untouched."""
    _prepare(tmp_path)
    monkeypatch.chdir(tmp_path)
    cli_refuses(_fill(args, tmp_path), capsys, *names)
    assert not (ROOT / "results" / "quick" / "index.html").exists()
    assert not list(tmp_path.glob("**/*.npz")) and not [p for p in tmp_path.glob("**/index.html") if p.is_file()]


def test_only_given_twice_makes_both():
    """Class: correct.  ``--only fig3 --only fig4`` is ``--only fig3,fig4`` (argparse kept the last)."""
    assert cli._parser().parse_args(["figures", "--only", "fig3", "--only", "fig4"]).only == "fig3,fig4"


# --- the configuration: contradictions, repeats, numbers -------------------------------------------------------

#: (the change, the field the one line must name): each refused when the configuration is made.
CONFIG_CASES = [
    # 5. contradictions that passed validation and crashed mid-build
    ({"evaluation": {"parallel_right": (0.0, 0.01)}}, "evaluation.parallel_right"),
    ({"evaluation": {"noise_levels": (0.0,)}}, "evaluation.noise_levels"),
    ({"evaluation": {"drop_levels": (0.0,)}}, "evaluation.drop_levels"),
    ({"mechanism": {"demos": 100}}, "mechanism.demos"),
    ({"view": {"coords": "normalised", "demos": 100}}, "view.demos"),
    ({"view": {"demos": 50}}, "view.demos"),
    ({"view": {"standardise_demos": 20000}}, "view.standardise_demos"),
    ({"evaluation": {"convergence_demos": 100, "convergence_every": 50}}, "evaluation.convergence_demos"),
    ({"evaluation": {"convergence_every": 40000}}, "evaluation.convergence_every"),
    ({"evaluation": {"imitation_demos": 400}}, "evaluation.imitation_demos"),
    ({"evaluation": {"rendered_check_demos": 20000}}, "evaluation.rendered_check_demos"),
    ({"evaluation": {"angles": (0.0, 5.0)}}, "evaluation.angles"),  # the observer would stand in the demonstrator
    ({"evaluation": {"map_right": (0.05,), "map_back": (0.0,)}}, "evaluation.map_right"),
    # 6. repeated and equivalent entries
    ({"evaluation": {"angles": (0, 0, 360, -360)}}, "evaluation.angles"),
    ({"evaluation": {"angles": (0.0, 360.0)}}, "evaluation.angles"),
    ({"evaluation": {"angles": (15.0, -345.0)}}, "evaluation.angles"),
    ({"evaluation": {"parallel_right": (0.15, 0.15)}}, "evaluation.parallel_right"),
    ({"evaluation": {"map_angles": (0.0, 90.0, 90.0)}}, "evaluation.map_angles"),
    ({"evaluation": {"map_back": (0.1, 0.1)}}, "evaluation.map_back"),
    ({"evaluation": {"map_distance": (0.0, 0.0)}}, "evaluation.map_distance"),
    ({"evaluation": {"noise_levels": (1.0, 1.0)}}, "evaluation.noise_levels"),
    ({"evaluation": {"drop_levels": (0.3, 0.3)}}, "evaluation.drop_levels"),
    ({"evaluation": {"convergence_betas": (0.01, 0.01)}}, "evaluation.convergence_betas"),
    ({"mechanism": {"beta_candidates": (0.01, 0.01)}}, "mechanism.beta_candidates"),
    ({"mechanism": {"coords_candidates": ("pixels", "pixels")}}, "mechanism.coords_candidates"),
    ({"mechanism": {"seeds": (100, 100)}}, "mechanism.seeds"),
    # messages that read right
    ({"scene": {"object_xy": [[1.0, 2.0]]}}, "scene.object_xy"),
    ({"scene": {"object_xy": np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])}}, "scene.object_xy"),
]


@pytest.mark.parametrize(("change", "name"), CONFIG_CASES, ids=[n for _, n in CONFIG_CASES])
def test_a_contradiction_or_repeat_is_refused_before_anything_runs(change, name):
    """Class: clear."""
    message = refused(change, name)
    _one_line(message, "expected")
    assert "numberss" not in message and "list of list " not in message


def test_repeats_name_the_repeated_values_and_the_modulus():
    message = str(pytest.raises(ValueError, Config().replace, evaluation={"angles": (0, 0, 360, -360)}).value)
    assert "repeated: 0.0, 360.0, -360.0" in message and "modulo 360" in message


#: (a value written another way, the same value as the configuration stores it): class correct.
NUMBER_CASES = [
    ({"value": {"gamma": np.float32(0.5)}}, {"value": {"gamma": float(np.float32(0.5))}}),
    ({"value": {"gamma": np.float64(0.9)}}, {"value": {"gamma": 0.9}}),
    ({"value": {"grid": np.int64(30)}}, {"value": {"grid": 30}}),
    ({"evaluation": {"seeds": np.int32(3)}}, {"evaluation": {"seeds": 3}}),
    ({"seed": np.uint8(7)}, {"seed": 7}),
    ({"evaluation": {"angles": [0, 15]}}, {"evaluation": {"angles": (0.0, 15.0)}}),
    ({"evaluation": {"angles": np.array([0.0, 15.0])}}, {"evaluation": {"angles": (0.0, 15.0)}}),
    ({"evaluation": {"angles": [np.float64(0.0), np.int64(15)]}}, {"evaluation": {"angles": (0.0, 15.0)}}),
    ({"scene": {"object_xy": [[-0.03, -0.46], [0.06, -0.41], [0.16, -0.47]]}},
     {"scene": {"object_xy": ((-0.03, -0.46), (0.06, -0.41), (0.16, -0.47))}}),
    ({"scene": {"object_xy": np.array([[-0.03, -0.46], [0.06, -0.41], [0.16, -0.47]])}},
     {"scene": {"object_xy": ((-0.03, -0.46), (0.06, -0.41), (0.16, -0.47))}}),
    ({"mechanism": {"seeds": np.array([100, 101])}}, {"mechanism": {"seeds": (100, 101)}}),
    ({"evaluation": {"area_ratio_range": [0.5, 2]}}, {"evaluation": {"area_ratio_range": (0.5, 2.0)}}),
]


@pytest.mark.parametrize(("written", "stored"), NUMBER_CASES, ids=[str(i) for i in range(len(NUMBER_CASES))])
def test_numbers_are_numbers_and_lists_are_tuples(written, stored):
    """Class: correct.  numpy scalars and arrays, and lists, make the same configuration, with the same hash."""
    a, b = Config().replace(**written), Config().replace(**stored)
    assert a == b and config_hash(a) == config_hash(b)


def test_validation_builds_the_scene_once_per_distinct_configuration():
    """Class: correct.  The placement checks are cached: derived configurations are made by the thousand in a
    build, and only a new (scene, evaluation) pair builds scenes again."""
    from replication.sim import geometry

    geometry.check_scene(Config())
    before = geometry._check_placements.cache_info()
    for _ in range(50):
        geometry.check_scene(Config())
    after = geometry._check_placements.cache_info()
    assert after.misses == before.misses and after.hits == before.hits + 50


# --- the archive: checked against its manifest; damage never stops a build -------------------------------------

def _damaged(tmp_path: Path, damage) -> Path:
    root = tmp_path / "archive"
    shutil.copytree(ROOT / "results", root, ignore=shutil.ignore_patterns("convergence*"))
    damage(root / "quick")
    return root


def _truncate(path: Path, keep: float = 0.5) -> None:
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * keep)])


def _manifest_edit(edit):
    def damage(quick: Path) -> None:
        manifest = json.loads((quick / "MANIFEST.json").read_text())
        (quick / "MANIFEST.json").write_text(json.dumps(edit(manifest)))
    return damage


#: (what is done to results/quick, the file and the reason the verdict must name).
ARCHIVE_CASES = [
    (lambda q: (q / "tables" / "values.csv").write_text(""), ("values.csv", "changed after")),  # reproduction 2
    (lambda q: _truncate(q / "MANIFEST.json", 0.1), ("MANIFEST.json", "JSONDecodeError")),
    (_manifest_edit(lambda m: {k: v for k, v in m.items() if k != "config_hash"}), ("MANIFEST.json", "config_hash")),
    (lambda q: (q / "tables" / "scene.json").write_bytes(bytes(range(256))), ("scene.json", "changed after")),
    (lambda q: (q / "tables" / "values_summary.csv").unlink(), ("values_summary.csv", "missing")),  # reproduction 3
    (lambda q: _truncate(q / "tables" / "values.csv"), ("values.csv", "changed after")),  # not blamed on the run
    (lambda q: (q / "tables" / "extra.csv").write_text("a\n1\n"), ("extra.csv", "not listed")),
    (lambda q: (q / "MANIFEST.json").write_text("[]"), ("MANIFEST.json", "not a JSON object")),
    (lambda q: (q / "MANIFEST.json").write_bytes(b"\xff\xfe\x00binary"), ("MANIFEST.json", "UnicodeDecodeError")),
    (_manifest_edit(lambda m: {**m, "tables": {k: {} for k in m["tables"]}}), ("MANIFEST.json", "sha256")),
    (_manifest_edit(lambda m: {**m, "tables": "all of them"}), ("MANIFEST.json", "tables")),
    (lambda q: shutil.rmtree(q / "tables"), ("values.csv", "missing")),
    (lambda q: (q / "tables" / "values.csv").unlink() or (q / "tables" / "values.csv").mkdir(),
     ("values.csv", "a folder; an archive holds regular files only")),
]


@pytest.mark.parametrize(("damage", "names"), ARCHIVE_CASES, ids=[n[0] + " " + n[1] for _, n in ARCHIVE_CASES])
def test_a_damaged_archive_is_named_never_raised(tmp_path, damage, names):
    """Class: clear.  The verdict is "archive unreadable: <file>: <reason>", and it fails verification."""
    root = _damaged(tmp_path, damage)
    manifest = json.loads((ROOT / "results" / "quick" / "MANIFEST.json").read_text())
    run = tmp_path / "run"
    shutil.copytree(ROOT / "results" / "quick" / "tables", run)
    checked = verify(manifest["config_hash"], True, run, archive_root=root)
    assert checked.status == "archive unreadable" and not checked.ok
    _one_line(checked.summary(), "archive unreadable: ", *names)


def test_the_intact_archive_verifies_against_itself(tmp_path):
    """Class: correct (the SHA-256 check passes on the archive as committed)."""
    manifest = json.loads((ROOT / "results" / "quick" / "MANIFEST.json").read_text())
    checked = verify(manifest["config_hash"], True, ROOT / "results" / "quick" / "tables")
    assert checked.ok, checked.summary()


@pytest.fixture(scope="module")
def shared_cache(shared_cache_dir):
    """The run's shared cache for this module's quick builds, so each computes only what the others have not."""
    return shared_cache_dir


def _cli_run(args, tmp_path, env=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "replication", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=tmp_path, env={**os.environ, "MUJOCO_GL": "egl", **(env or {})})


@pytest.mark.slow
@pytest.mark.parametrize("case", [0, 1, 2, 3], ids=["empty values.csv", "truncated MANIFEST.json",
                                                    "no config_hash", "binary scene.json"])
def test_a_damaged_archive_never_stops_a_build(tmp_path, shared_cache, case):
    """Class: correct.  Reproduction 2: the build writes its report, which says the archive is unreadable;
    ``verify`` exits 1, naming the file."""
    damage, names = ARCHIVE_CASES[case]
    root = _damaged(tmp_path, damage)
    cache = shared_cache
    env = {"REPLICATION_ARCHIVE": str(root)}
    result = _cli_run(["figures", "--quick", "--only", "fig4", "--out", str(tmp_path / "out"), "--cache-dir",
                       str(cache)], tmp_path, env)
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr
    page = (tmp_path / "out" / "index.html").read_text()
    assert "archive unreadable" in page and names[0] in page
    # verify judges the archive before any table: a partial build (``--only``) is enough to show it, from the cache
    result = _cli_run(["verify", "--quick", "--only", "fig4", "--out", str(tmp_path / "out2"), "--cache-dir",
                       str(cache)], tmp_path, env) if case == 0 else None
    if result is not None:
        assert result.returncode == 1 and "archive unreadable" in result.stdout and "values.csv" in result.stdout


def test_a_damaged_convergence_study_is_stated_not_raised(tmp_path):
    """Class: correct.  The study's table or manifest damaged: the report says which file and why."""
    from replication.studies.convergence import convergence_findings, convergence_summary, read_archived

    for name, damage in (("convergence.csv", lambda p: p.write_bytes(b"\x00\x01")),
                         ("MANIFEST.json", lambda p: p.write_text("{"))):
        folder = tmp_path / name
        shutil.copytree(ROOT / "results" / "convergence", folder)
        damage(folder / name)
        archived = read_archived(folder)
        found = convergence_findings(convergence_summary(archived))
        assert found.study is None and name in found.unreadable, found


# --- the archive's provenance: a dirty tree is refused unless asked, and then recorded --------------------------

def test_archiving_refuses_a_dirty_tree_unless_allowed(monkeypatch, capsys):
    """Class: clear.  Reproduction 10: an untracked figure script makes the tree dirty."""
    import replication.report.provenance as provenance

    monkeypatch.setattr(provenance, "working_tree_changes", lambda repo: ["figures/ext_zz.py"])
    for command in ("archive", "convergence", "scenes"):
        with pytest.raises(SystemExit) as stop:
            cli.main([command, "--quick"])
        assert stop.value.code == 2
        _one_line(capsys.readouterr().err, "figures/ext_zz.py", "--allow-dirty")


def test_untracked_files_make_the_tree_dirty(tmp_path):
    """Class: correct.  ``git status`` with untracked files, the archive (results/) left out."""
    from replication.report.provenance import working_tree_changes

    subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "new.csv").write_text("a\n")
    assert working_tree_changes(tmp_path) == []
    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "ext_zz.py").write_text("")
    assert working_tree_changes(tmp_path) == ["figures/ext_zz.py"]


def test_the_history_records_a_dirty_archive(tmp_path):
    """Class: correct.  ``--allow-dirty`` archives, and results/history.csv says so."""
    build = tmp_path / "build"
    (build / "tables").mkdir(parents=True)
    (build / "tables" / "values.csv").write_text("a\n1\n")
    provenance = {"quick": True, "config_hash": "c0ffee", "git_commit": "abc", "git_dirty": True,
                  "generated_utc": "2026-12-16T00:00:00Z"}
    store.write_archive(build, provenance, "9.9.9", tmp_path / "root")
    (row,) = store.history(tmp_path / "root")
    assert row["git_dirty"] == "true"


# --- output folders: one build's files, swapped whole ----------------------------------------------------------

def test_a_build_replaces_another_builds_files_and_keeps_the_rest(tmp_path):
    """Class: correct.  Reproduction 9: a seed-1 build into a seed-0 folder leaves only its own tables beside its
    provenance; a README in the folder stays (and, tests/test_failure_paths.py, every file no build wrote)."""
    from replication.build import build
    from replication.engine.cache import Cache

    out = tmp_path / "out"
    (out / "tables").mkdir(parents=True)
    (out / "tables" / "sweep_summary.csv").write_text("from another build\n")
    (out / "figures").mkdir()
    (out / "figures" / "fig8_success.svg").write_text("<svg/>")
    (out / "index.html").write_text("old")
    (out / "provenance.json").write_text("{}")  # a build of version 0.8, which kept no list of its files
    (out / "README.md").write_text("mine")
    build(tiny_config(seed=1), out_dir=out, cache=Cache(tmp_path / "cache"), only=["fig4"])
    assert not (out / "tables" / "sweep_summary.csv").exists() and not (out / "figures" / "fig8_success.svg").exists()
    assert (out / "README.md").read_text() == "mine"
    assert json.loads((out / "provenance.json").read_text())["seed"] == 1
    assert sorted(p.name for p in out.iterdir()) == [".build-files.json", "README.md", "figures", "index.html",
                                                     "provenance.json", "tables", "verification.json"]


def test_a_build_that_fails_leaves_its_folder_as_it_was(tmp_path, monkeypatch):
    """Class: correct.  Interrupted (here: a figure script raises KeyboardInterrupt), nothing of it remains."""
    import replication.report.page as page
    from replication.build import build
    from replication.engine.cache import Cache

    out = tmp_path / "out"
    out.mkdir()
    (out / "index.html").write_text("the old report")

    def stop(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(page, "render", stop)
    with pytest.raises(KeyboardInterrupt):
        build(tiny_config(), out_dir=out, cache=Cache(tmp_path / "cache"), only=["fig4"])
    assert sorted(p.name for p in out.iterdir()) == ["index.html"]
    assert (out / "index.html").read_text() == "the old report"


def test_stale_staging_folders_of_dead_builds_are_removed(tmp_path):
    """Class: correct.  A build killed with SIGKILL leaves its staging folder; the next build clears it, and
    never one of a build still running."""
    from replication.engine.output import Output

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / f".staging-{dead.pid}-abcd").mkdir()
    (tmp_path / f".staging-{os.getpid()}-beef").mkdir()
    out = Output(tmp_path, tiny_config())
    (out.out_dir / "tables").mkdir(parents=True)
    out.publish()
    assert not (tmp_path / f".staging-{dead.pid}-abcd").exists()
    assert (tmp_path / f".staging-{os.getpid()}-beef").exists() and (tmp_path / "tables").is_dir()


# --- signals ---------------------------------------------------------------------------------------------------

SIGNAL_CASES = [(signal.SIGINT, 1, 1), (signal.SIGTERM, 1, 1), (signal.SIGHUP, 1, 1), (signal.SIGINT, 2, 1),
                (signal.SIGTERM, 2, 1), (signal.SIGHUP, 2, 1), (signal.SIGINT, 1, 2), (signal.SIGINT, 2, 2)]


@pytest.mark.slow
@pytest.mark.parametrize(("signum", "jobs", "times"), SIGNAL_CASES,
                         ids=[f"{signal.Signals(s).name} jobs={j} x{t}" for s, j, t in SIGNAL_CASES])
def test_a_signal_stops_the_build_in_one_line_with_its_exit_status(tmp_path, signum, jobs, times):
    """Class: correct.  Reproduction 8: one line, exit 128 + the signal, no worker left, the output folder as it
    was (here: absent), a second signal 0.3 s later changing nothing."""
    cache = tmp_path / "cache"
    process = subprocess.Popen([sys.executable, "-m", "replication", "figures", "--quick", "--jobs", str(jobs),
                                "--out", str(tmp_path / "out"), "--cache-dir", str(cache)], cwd=tmp_path,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env={**os.environ, "MUJOCO_GL": "egl"})
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list(cache.glob("*/*.npz")):
        time.sleep(0.1)
    for _ in range(times):
        process.send_signal(signum)
        time.sleep(0.3)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 128 + signum, stderr
    (line,) = stderr.strip().splitlines()
    _one_line(line, "interrupted by", signal.Signals(signum).name)
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
    children = subprocess.run(["pgrep", "-P", str(process.pid)], capture_output=True, text=True).stdout
    assert children.strip() == ""


def test_a_signal_swallowed_by_a_finaliser_still_stops(capsys):
    """Class: correct.  Python swallows an exception raised in ``__del__``; the build asks again between calls,
    and the note Python would print is suppressed."""
    from replication.engine import signals

    previous = {s: signal.getsignal(s) for s in signals.EXIT_STATUS}
    try:
        signals.handle_signals()

        class Finalised:
            def __del__(self):
                os.kill(os.getpid(), signal.SIGTERM)

        Finalised()
        time.sleep(0.05)
        assert "Exception ignored" not in capsys.readouterr().err
        with pytest.raises(signals.Stopped) as stop:
            signals.raise_if_stopped()
        assert stop.value.status == 143
    finally:
        signals._received = None
        for s, handler in previous.items():
            signal.signal(s, handler)


def test_signals_wait_while_a_build_swaps_its_folder():
    """Class: correct.  A signal during the swap arrives after it."""
    from replication.engine import signals

    previous = signal.getsignal(signal.SIGINT)
    try:
        signals.handle_signals()
        done = False
        with pytest.raises(signals.Stopped):
            with signals.deferred_signals():
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)
                done = True
        assert done
    finally:
        signals._received = None
        signal.signal(signal.SIGINT, previous)
        for s in (signal.SIGTERM, signal.SIGHUP):
            signal.signal(s, signal.SIG_DFL)
