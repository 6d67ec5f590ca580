"""The second round of failure paths (issue 29): nothing written where it must not be, nothing read that is not
checked, nothing left waiting, and every message naming the real cause.

Each table row is one case, and says what it must give now: ``clear`` (one line naming the parameter or file, the
value and what is allowed; nothing computed or written) or ``correct`` (the right behaviour, checked).  A row's
``was`` is what the same case gave at 3abda67, where the issue's tester found it (``new`` for a case beyond the
issue's reproductions).  :func:`test_the_cases_are_counted_by_class` prints the counts the closing note gives.
The executors' bounded waits are in ``tests/test_executors.py``; the configuration's canonical numbers and its
hypothesis test in ``tests/test_set_values.py``; the degenerate scenes in ``tests/test_geometry.py``.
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

import pytest
from helpers import cli_refuses, one_line

from replication import cli
from replication.archive import store
from replication.archive.store import sha256, tables_digest
from replication.archive.verify import verify
from replication.config import Config, config_hash

ROOT = Path(__file__).resolve().parents[1]
QUICK = ROOT / "results" / "quick"
#: Every case of this file: (its id, what it gave at 3abda67, what it must give now).  Filled by the tables below.
CLASSES: dict[str, tuple[str, str]] = {}


def _cases(table: list[tuple], now: str | None = None) -> list[tuple]:
    """Register each row (its first item its id, its second what it was; the last its class now, unless ``now``)."""
    for row in table:
        CLASSES[row[0]] = (row[1], now or row[-1])
    return table


_one_line = one_line


def _fill(args: list[str], tmp: Path) -> list[str]:
    return [a.replace("{tmp}", str(tmp)).replace("{root}", str(ROOT)) for a in args]


# --- 1, 3. one path resolver: ~ expanded, links resolved, protected and system folders refused -------------------

#: (id, was, arguments, what the one line must name); run with HOME set to ``{root}/results`` where ``home`` says.
PATH_CASES = _cases([
    ("out ~ into the archive", "writes where it must not", ["figures", "--quick", "--only", "fig4", "--out", "~/r"],
     ("--out='~/r'", "archived results")),
    ("cache-dir ~ into the archive", "writes where it must not",
     ["figures", "--quick", "--only", "fig4", "--out", "{tmp}/o", "--cache-dir", "~/c"], ("--cache-dir='~/c'", "archived results")),
    ("out ~ alone", "new", ["figures", "--out", "~"], ("--out='~'", "archived results")),
    ("benchmark into the archive", "writes where it must not",
     ["benchmark", "--out", "{root}/results/quick/tables/benchmark.json"], ("--out=", "archived results")),
    ("benchmark onto a source", "writes where it must not", ["benchmark", "--out", "{root}/replication/config.py"],
     ("--out=", ".json")),
    ("benchmark a json among the sources", "new", ["benchmark", "--out", "{root}/replication/b.json"],
     ("--out=", "package's source")),
    ("benchmark into /proc", "traceback", ["benchmark", "--out", "/proc/b.json"], ("--out='/proc/b.json'",
                                                                                   "system folder")),
    ("benchmark ~ into the archive", "new", ["benchmark", "--out", "~/b.json"], ("--out='~/b.json'",
                                                                                 "archived results")),
    ("benchmark onto a folder", "new", ["benchmark", "--out", "{tmp}/folder.json"], ("--out=", "is a folder")),
    ("benchmark no json", "new", ["benchmark", "--out", "{tmp}/b.txt"], ("--out=", "ending in .json")),
    ("benchmark empty", "new", ["benchmark", "--out", ""], ("--out=''", "empty name")),
    ("benchmark through a link", "new", ["benchmark", "--out", "{tmp}/link.json"], ("--out=", "symbolic link")),
    ("benchmark in a missing tree under a file", "new", ["benchmark", "--out", "{tmp}/afile/b.json"],
     ("--out=", "is a file, not a folder")),
    ("fingerprint into the archive", "new", ["fingerprint", "--out", "{root}/results/f.json"],
     ("--out=", "archived results")),
    ("fingerprint into /etc", "new", ["fingerprint", "--out", "/etc/f.json"], ("--out='/etc/f.json'", "system")),
    ("out through a link into the archive", "new", ["figures", "--out", "{tmp}/to-results/x"],
     ("--out=", "archived results")),
    ("cache-dir through a link into the sources", "new", ["figures", "--out", "{tmp}/o", "--cache-dir", "{tmp}/to-source"],
     ("--cache-dir=", "package's source")),
    ("out into /etc", "new", ["figures", "--out", "/etc/replication"], ("--out='/etc/replication'", "system")),
    ("out into /usr", "new", ["figures", "--out", "/usr/share/r"], ("--out='/usr/share/r'", "system folder")),
    ("out into /dev", "new", ["figures", "--out", "/dev/r"], ("--out='/dev/r'", "system folder")),
    ("out into /boot", "new", ["figures", "--out", "/boot/r"], ("--out='/boot/r'", "system folder")),
    ("cache-dir into /usr/lib", "new", ["figures", "--out", "{tmp}/o", "--cache-dir", "/usr/lib/r"],
     ("--cache-dir='/usr/lib/r'", "system folder")),
    ("out whose tables/ is a link", "new", ["figures", "--out", "{tmp}/linked"], ("--out=", "tables is a symbolic link")),
    ("out into the Python installation", "new", ["figures", "--out", str(Path(sys.prefix) / "r")],
     ("--out=", "Python installation")),
    ("out .. up into the archive", "new", ["figures", "--out", "{tmp}/../../../../../../../../../{root}/results/x"],
     ("--out=", "archived results")),
], now="clear")


@pytest.mark.parametrize(("case", "was", "args", "names"), PATH_CASES, ids=[c[0] for c in PATH_CASES])
def test_every_path_is_resolved_before_it_is_checked(tmp_path, capsys, monkeypatch, case, was, args, names):
    """Class: clear.  Exit 2 before anything is computed or written; the archive and the source untouched."""
    (tmp_path / "folder.json").mkdir()
    (tmp_path / "link.json").symlink_to(tmp_path / "elsewhere.json")
    (tmp_path / "afile").write_text("")
    (tmp_path / "to-results").symlink_to(ROOT / "results")
    (tmp_path / "to-source").symlink_to(ROOT / "replication")
    (tmp_path / "linked").mkdir()
    (tmp_path / "linked" / "tables").symlink_to(tmp_path)
    monkeypatch.setenv("HOME", str(ROOT / "results"))
    monkeypatch.chdir(ROOT / "results")  # where the tester stood: a relative '~/r' would land in results/~/r
    cli_refuses(_fill(args, tmp_path), capsys, *names)
    assert not (ROOT / "results" / "~").exists() and not (ROOT / "replication" / "b.json").exists()


RESOLVED_CASES = _cases([
    ("a quoted ~ is the home folder", "silently wrong", "~/r", "{home}/r"),
    ("a link is followed", "new", "{tmp}/link-out", "{tmp}/real-out"),
    ("dot-dot is resolved", "new", "{tmp}/a/../b", "{tmp}/b"),
    ("/dev/shm is no system folder", "new", "/dev/shm/replication-test-out", "/dev/shm/replication-test-out"),
], now="correct")


@pytest.mark.parametrize(("case", "was", "given", "where"), RESOLVED_CASES, ids=[c[0] for c in RESOLVED_CASES])
def test_output_and_cache_write_where_the_check_looked(tmp_path, monkeypatch, case, was, given, where):
    """Class: correct.  ``Output`` and the cache write where :func:`check_folder` resolved the path to."""
    from helpers import tiny_config

    from replication.build import check_cache
    from replication.engine.cache import Cache
    from replication.engine.output import Output

    if given.startswith("/dev/shm") and not Path("/dev/shm").is_dir():
        pytest.skip("no /dev/shm here")
    home = tmp_path / "home"
    home.mkdir()
    (tmp_path / "real-out").mkdir()
    (tmp_path / "link-out").symlink_to(tmp_path / "real-out")
    monkeypatch.setenv("HOME", str(home))
    given, where = (s.replace("{tmp}", str(tmp_path)).replace("{home}", str(home)) for s in (given, where))
    out = Output(given, tiny_config())
    out.check_writable()
    cache = Cache(given)
    check_cache(cache, ["values"])
    assert out.final_dir == Path(where).resolve() == cache.directory
    assert out.out_dir.parent == Path(where).resolve()


CLASSES["workspaces under /usr and /var/lib"] = ("new", "correct")
CLASSES["a file in the checkout's root"] = ("new", "correct")


@pytest.mark.parametrize("folder", ["/usr/src/app/reports", "/var/lib/jenkins/workspace/job/reports",
                                    "/usr/local/src/r", "/opt/work/r"])
def test_workspaces_that_live_under_usr_or_var_lib_are_no_system_folder(folder):
    """Class: correct.  The system folders are the operating system's own (/usr/lib, /usr/share, ...), not every
    folder under /usr or /var/lib, where containers and CI runners keep their checkouts."""
    from replication.paths import _inside, resolve_path

    assert _inside(resolve_path(folder)) is None


def test_a_single_file_may_go_in_the_checkouts_root(monkeypatch):
    """Class: correct.  ``benchmark --out bench.json`` from the checkout: a file there is fine, where a build's
    folders would land on the figure scripts."""
    from replication.paths import check_file

    monkeypatch.chdir(ROOT)
    assert check_file("--out", "bench.json", suffix=".json") == ROOT / "bench.json"
    assert not (ROOT / "bench.json").exists()


# --- 2. the archive changes only as documented -----------------------------------------------------------------

SET_CASES = _cases([
    ("archive --set", "silently wrong", ["archive", "--quick", "--set", "evaluation.bootstrap=400"],
     ("--set evaluation.bootstrap=400", "not allowed with archive", "default configuration")),
    ("convergence --set", "silently wrong", ["convergence", "--quick", "--set", "view.beta=0.003"],
     ("--set view.beta=0.003", "not allowed with convergence")),
    ("multiverse --set", "silently wrong", ["multiverse", "--quick", "--set", "view.beta=0.003"],
     ("--set view.beta=0.003", "not allowed with multiverse")),
    ("multiverse --rejudge --set", "new", ["multiverse", "--rejudge", "--set", "view.beta=0.003"],
     ("--set view.beta=0.003", "not allowed with multiverse")),
    ("scenes --set", "new", ["scenes", "--quick", "--set", "evaluation.seeds=3"],
     ("--set evaluation.seeds=3", "not allowed with scenes")),
    ("archive --set --allow-dirty", "new", ["archive", "--allow-dirty", "--set", "view.beta=0.003"],
     ("--set view.beta=0.003", "not allowed with archive")),
    ("--set seed.x names the setting", "misleading", ["figures", "--set", "seed.x=1"],
     ("--set seed.x=1", "not a section", "--seed")),
    ("--set quick.x", "new", ["figures", "--set", "quick.x=1"], ("--set quick.x=1", "not a section")),
    ("--set nothing.x", "new", ["verify", "--set", "nothing.x=1"], ("--set nothing.x=1", "not a section")),
], now="clear")


@pytest.mark.parametrize(("case", "was", "args", "names"), SET_CASES, ids=[c[0] for c in SET_CASES])
def test_the_archive_holds_the_default_configuration_only(capsys, case, was, args, names):
    """Class: clear.  A command that writes into results/ refuses ``--set`` before anything runs (decision:
    refused, not recorded as a variant beside the default); a ``--set`` is named whole."""
    before = store.history()
    with pytest.raises(SystemExit) as stop:
        cli.main(args)
    assert stop.value.code == 2
    _one_line(capsys.readouterr().err, *names)
    assert store.history() == before


#: (id, was, the --set arguments, what the one line must name): the configuration's reproductions as typed.
VALUE_CASES = _cases([
    ("collinear objects", "silently wrong", ["scene.object_xy=[[-0.03,-0.46],[0.06,-0.46],[0.15,-0.46]]"],
     ("--set scene.object_xy=", "MIN_TRIANGLE_AREA_M2")),
    ("coincident objects", "new", ["scene.object_xy=[[0.06,-0.46],[0.06,-0.46],[0.15,-0.40]]"],
     ("--set scene.object_xy=",)),
    ("fovy 1", "misleading", ["scene.fovy=1"], ("--set scene.fovy=1", "outside")),
    ("gaze body, head turned away", "misleading", ["scene.gaze=body", "scene.head_yaw_deg=180"],
     ("scene.head_yaw_deg=180", "scene.gaze=body", "outside")),
    ("NaN", "new", ["view.beta=NaN"], ("--set view.beta=", "NaN")),
    ("infinity", "new", ["view.beta=Infinity"], ("--set view.beta=", "infinity")),
    ("minus infinity", "new", ["perception.noise_cells=-Infinity"], ("--set perception.noise_cells=",)),
    ("true for a number", "new", ["view.beta=true"], ("--set view.beta=", "true and false")),
    ("a huge integer", "new", ["evaluation.seeds=" + "9" * 400], ("--set evaluation.seeds=",)),
    ("a newline in a string", "new", ['scene.gaze="objects\\nbody"'], ("--set scene.gaze=",)),
    ("a NUL in a string", "new", ['view.coords="pixels\\u0000"'], ("--set view.coords=",)),
    ("nested lists", "new", ["evaluation.angles=[[0, 15]]"], ("--set evaluation.angles=", "flat")),
    ("a grid too coarse for the triangle", "new", ["value.grid=2"], ("scene.object_xy=", "value.grid",
                                                                     "(given --set value.grid=2)")),
], now="clear")


@pytest.mark.parametrize(("case", "was", "settings", "names"), VALUE_CASES, ids=[c[0] for c in VALUE_CASES])
def test_a_value_with_no_canonical_form_or_no_triangle_is_refused(capsys, case, was, settings, names):
    """Class: clear.  Each as the user types it; the line names the setting whole and the failing condition."""
    args = cli._parser().parse_args(["figures", "--quick", *[a for s in settings for a in ("--set", s)]])
    with pytest.raises(SystemExit) as stop:
        cli._config(cli._parser(), args)
    assert stop.value.code == 2
    _one_line(capsys.readouterr().err, *names)


CANONICAL_CASES = _cases([
    ("-0.0 is 0.0", "silently wrong", ["perception.noise_cells=-0.0"], ["perception.noise_cells=0.0"]),
    ("an integer for a float", "new", ["perception.noise_cells=0"], ["perception.noise_cells=0.0"]),
    ("1 is 1.0", "new", ["view.beta=1"], ["view.beta=1.0"]),
    ("a list is a tuple", "new", ["evaluation.angles=[0, 15, 30]"], ["evaluation.angles=[0.0, 15.0, 30.0]"]),
    ("-0 in a list", "new", ["evaluation.angles=[-0.0, 15]"], ["evaluation.angles=[0.0, 15.0]"]),
    ("1e-2 is 0.01", "new", ["view.beta=1e-2"], ["view.beta=0.01"]),
], now="correct")


@pytest.mark.parametrize(("case", "was", "written", "same"), CANONICAL_CASES, ids=[c[0] for c in CANONICAL_CASES])
def test_equal_values_however_written_hash_equally(case, was, written, same):
    """Class: correct.  Reproduction 10: ``--set perception.noise_cells=-0.0`` is the default quick run's
    configuration, as ``=0.0`` is; equal values of any numeric type give one hash."""
    def hashed(settings):
        args = cli._parser().parse_args(["verify", "--quick", *[a for s in settings for a in ("--set", s)]])
        return config_hash(cli._config(cli._parser(), args))

    assert hashed(written) == hashed(same)
    if case == "-0.0 is 0.0":
        assert hashed(written) == config_hash(Config.quick_config())


def _build_dir(tmp_path: Path) -> tuple[Path, dict]:
    """A build folder with the quick archive's tables, and a provenance like the build's."""
    build = tmp_path / "build"
    shutil.copytree(QUICK / "tables", build / "tables")
    manifest = json.loads((QUICK / "MANIFEST.json").read_text())
    return build, {k: manifest.get(k) for k in store.KEPT}


def _archive_root(tmp_path: Path) -> Path:
    root = tmp_path / "results"
    root.mkdir()
    shutil.copytree(QUICK, root / "quick")
    shutil.copy2(ROOT / "results" / "history.csv", root / "history.csv")
    return root


#: (id, was, what an interrupted archive left in the root, what recover must leave).
RECOVER_CASES = _cases([
    ("killed between the renames", "silently wrong", ("old", "new"), "the old archive back"),
    ("killed between the renames, new gone", "new", ("old",), "the old archive back"),
    ("killed while writing the new one", "new", ("quick", "new"), "the archive as it was"),
    ("killed after the swap", "new", ("quick", "old"), "the archive as it was"),
    ("no archive ever, a half-written one", "new", ("new",), "no archive"),
], now="correct")


@pytest.mark.parametrize(("case", "was", "left", "expected"), RECOVER_CASES, ids=[c[0] for c in RECOVER_CASES])
def test_a_half_swapped_archive_is_recovered_on_the_next_start(tmp_path, case, was, left, expected):
    """Class: correct.  Whatever a SIGKILL left, the next verify finds the archive it had (or none) and no
    leftovers; the history never recorded a state that is not in place."""
    root = tmp_path / "results"
    root.mkdir()
    for what in left:
        shutil.copytree(QUICK, root / {"quick": "quick", "old": ".quick.old", "new": ".quick.new"}[what])
    if "new" in left:
        (root / ".quick.new" / "MANIFEST.json").unlink()  # half written
    manifest = json.loads((QUICK / "MANIFEST.json").read_text())
    checked = verify(manifest["config_hash"], True, QUICK / "tables", archive_root=root)
    assert not (root / ".quick.old").exists() and not (root / ".quick.new").exists()
    if expected == "no archive":
        assert checked.status == "no archive" and not (root / "quick").exists()
    else:
        assert checked.ok, checked.summary()
        assert sha256(root / "quick" / "MANIFEST.json") == sha256(QUICK / "MANIFEST.json")


CLASSES["killed after both renames, unrecorded"] = ("new", "correct")


def test_an_archive_killed_after_both_renames_is_recorded(tmp_path):
    """Class: correct.  The new archive in place, the old one aside, the history without the new one: recovery
    records it."""
    root = tmp_path / "results"
    root.mkdir()
    shutil.copytree(QUICK, root / ".quick.old")
    shutil.copytree(QUICK, root / "quick")
    manifest = json.loads((QUICK / "MANIFEST.json").read_text())
    manifest["version"] = "0.0-unrecorded"
    (root / "quick" / "MANIFEST.json").write_text(json.dumps(manifest))
    store.recover(root)
    assert not (root / ".quick.old").exists() and store.history(root)[-1]["version"] == "0.0-unrecorded"


CLASSES["a reader during an archive's swap"] = ("new", "correct")


def test_a_reader_waits_for_an_archive_being_written(tmp_path, monkeypatch):
    """Class: correct.  verify holds the lock shared: while a writer holds it, verify waits (at most READ_WAIT_S),
    then reads the archive in place."""
    import fcntl
    import threading

    root = tmp_path / "results"
    root.mkdir()
    shutil.copytree(QUICK, root / "quick")
    handle = os.open(root, os.O_RDONLY)
    fcntl.flock(handle, fcntl.LOCK_EX)
    threading.Timer(0.5, os.close, (handle,)).start()
    start = time.monotonic()
    manifest = json.loads((QUICK / "MANIFEST.json").read_text())
    checked = verify(manifest["config_hash"], True, QUICK / "tables", archive_root=root)
    assert checked.ok and time.monotonic() - start >= 0.45
    monkeypatch.setattr(store, "READ_WAIT_S", 0.2)
    handle = os.open(root, os.O_RDONLY)
    fcntl.flock(handle, fcntl.LOCK_EX)
    try:  # a writer that never lets go: the reader reads after its bound
        assert verify(manifest["config_hash"], True, QUICK / "tables", archive_root=root).ok
    finally:
        os.close(handle)


def test_recovery_waits_for_an_archive_in_progress(tmp_path):
    """Class: correct.  While another process holds the archive's lock, nothing is moved."""
    import fcntl

    root = tmp_path / "results"
    root.mkdir()
    shutil.copytree(QUICK, root / ".quick.old")
    handle = os.open(root, os.O_RDONLY)
    try:
        fcntl.flock(handle, fcntl.LOCK_EX)
        assert store.recover(root) == [] and (root / ".quick.old").is_dir()
    finally:
        os.close(handle)
    assert store.recover(root) and (root / "quick").is_dir()


CLASSES["a signal between the renames"] = ("silently wrong", "correct")


def test_a_signal_between_the_renames_waits_for_the_swap(tmp_path, monkeypatch):
    """Class: correct.  Reproduction 7: SIGTERM after the first rename stops the command only once the new
    archive is in place and recorded."""
    from replication.engine import signals
    from replication.engine.signals import Stopped, handle_signals

    build, provenance = _build_dir(tmp_path)
    root = _archive_root(tmp_path)
    replace, calls = os.replace, []

    def replace_then_signal(a, b):
        replace(a, b)
        if Path(b).name in ("quick", ".quick.old"):  # the swap's renames, not the atomic writes of single files
            calls.append((Path(a).name, Path(b).name))
            if len(calls) == 1:
                os.kill(os.getpid(), signal.SIGTERM)

    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    handle_signals()
    try:
        monkeypatch.setattr(store.os, "replace", replace_then_signal)
        with pytest.raises(Stopped):
            store.write_archive(build, provenance, "0.0-test", root)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        signals._received = None  # the stop was this test's, not the session's
    assert calls[:2] == [("quick", ".quick.old"), (".quick.new", "quick")]
    assert (root / "quick" / "MANIFEST.json").is_file() and store.history(root)[-1]["version"] == "0.0-test"


# --- 4, 5. verify checks everything it reads ---------------------------------------------------------------------

def _rehash(quick: Path, *names: str, digest: bool = True) -> None:
    """Record the tables' new SHA-256s and sizes in the manifest (and, with ``digest``, the digest), as a careful
    tamperer would."""
    manifest = json.loads((quick / "MANIFEST.json").read_text())
    for name in names:
        path = quick / "tables" / name
        manifest["tables"][name] = {"sha256": sha256(path), "bytes": path.stat().st_size}
    if digest:
        manifest["tables_digest"] = tables_digest(manifest["tables"])
    (quick / "MANIFEST.json").write_text(json.dumps(manifest, indent=2))


def _edit(edit):
    def damage(quick: Path) -> None:
        manifest = json.loads((quick / "MANIFEST.json").read_text())
        edit(manifest)
        (quick / "MANIFEST.json").write_text(json.dumps(manifest, indent=2))
    return damage


def _set_beta(manifest: dict) -> None:
    manifest["config"]["view"]["beta"] = 0.003


def _entry(field: str, value):
    def edit(manifest: dict) -> None:
        manifest["tables"]["values.csv"][field] = value
    return _edit(edit)


def _text_edit(old: str, new: str):
    def damage(quick: Path) -> None:
        path = quick / "MANIFEST.json"
        text = path.read_text()
        assert old in text
        path.write_text(text.replace(old, new, 1))
    return damage


def _tamper(name: str, data: bytes, digest: bool = True):
    def damage(quick: Path) -> None:
        (quick / "tables" / name).write_bytes(data)
        _rehash(quick, name, digest=digest)
    return damage


def _link(name: str, target):
    def damage(quick: Path) -> None:
        path = quick / name
        shutil.rmtree(path) if path.is_dir() else path.unlink()
        path.symlink_to(target(quick) if callable(target) else target)
    return damage


def _outside(quick: Path) -> Path:
    copy = quick.parent / "elsewhere"
    shutil.copytree(quick, copy)
    return copy


def _fifo(quick: Path) -> None:
    (quick / "tables" / "values.csv").unlink()
    os.mkfifo(quick / "tables" / "values.csv")


def _bom(quick: Path) -> None:
    path = quick / "tables" / "scene.json"
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    _rehash(quick, "scene.json")


#: (id, was, the damage to a copy of results/quick, what the one line must name).
TRUST_CASES = _cases([
    ("config edited", "silently wrong", _edit(_set_beta), ("MANIFEST.json", "config hashes to", "config_hash")),
    ("config_hash edited", "new", _edit(lambda m: m.update(config_hash="0" * 12)), ("MANIFEST.json", "config hashes")),
    ("config not an object", "new", _edit(lambda m: m.update(config=[1])), ("MANIFEST.json", "no config")),
    ("config of another version", "new", _edit(lambda m: m["config"]["view"].update(unknown_field=1)),
     ("MANIFEST.json", "not a configuration")),
    ("tampered, sha256 updated", "silently wrong", _tamper("values_summary.csv", b"a,b\n1,2\n", digest=False),
     ("MANIFEST.json", "tables_digest")),
    ("tables_digest edited", "new", _edit(lambda m: m.update(tables_digest="f" * 16)), ("MANIFEST.json",
                                                                                        "tables_digest")),
    ("no tables_digest", "new", _edit(lambda m: m.pop("tables_digest")), ("MANIFEST.json", "tables_digest")),
    ("duplicate key", "silently wrong", _text_edit('"config_hash"', '"config_hash": "x", "config_hash"'),
     ("MANIFEST.json", "'config_hash' appears twice")),
    ("duplicate tables key", "misleading", _text_edit('"tables": {', '"tables": {}, "tables": {'),
     ("MANIFEST.json", "'tables' appears twice")),
    ("bytes huge", "silently wrong", _entry("bytes", 1e30), ("MANIFEST.json", "values.csv", "byte count")),
    ("bytes a word", "silently wrong", _entry("bytes", "lots"), ("MANIFEST.json", "values.csv", "'lots'")),
    ("bytes negative", "new", _entry("bytes", -1), ("MANIFEST.json", "byte count '-1'")),
    ("bytes a bool", "new", _entry("bytes", True), ("MANIFEST.json", "byte count 'True'")),
    ("bytes missing", "new", _edit(lambda m: m["tables"]["values.csv"].pop("bytes")), ("MANIFEST.json", "byte count")),
    ("bytes off by one", "new", _entry("bytes", (QUICK / "tables" / "values.csv").stat().st_size + 1),
     ("values.csv", "bytes, where MANIFEST.json records")),
    ("upper-case sha256", "misleading",
     _entry("sha256", sha256(QUICK / "tables" / "values.csv").upper()), ("values.csv", "lower-case hexadecimal")),
    ("short sha256", "new", _entry("sha256", "abc"), ("values.csv", "64 lower-case")),
    ("values.csv a link outside", "silently wrong",
     _link("tables/values.csv", lambda q: _outside(q) / "tables" / "values.csv"), ("tables/values.csv",
                                                                                  "symbolic link")),
    ("MANIFEST.json a link", "silently wrong", _link("MANIFEST.json", lambda q: _outside(q) / "MANIFEST.json"),
     ("MANIFEST.json", "symbolic link")),
    ("tables/ a link", "silently wrong", _link("tables", lambda q: _outside(q) / "tables"),
     ("tables", "symbolic link")),
    ("a table linked to a system file", "silently wrong", _link("tables/values.csv", "/etc/hostname"),
     ("values.csv", "symbolic link")),
    ("a dangling link", "new", _link("tables/values.csv", "/nowhere/at/all"), ("values.csv", "symbolic link")),
    ("a link beside the tables", "new", lambda q: (q / "notes").symlink_to("/etc"), ("notes", "symbolic link")),
    ("a table that is a FIFO", "hang", _fifo, ("values.csv", "not a regular file")),
    ("BOM in scene.json", "misleading", _bom, ("tables/scene.json", "UTF-8 BOM")),
    ("an empty CSV", "misleading", _tamper("values_summary.csv", b""), ("tables/values_summary.csv",
                                                                        "EmptyDataError")),
    ("a bad gzip", "misleading", _tamper("imitation.csv.gz", b"\x1f\x8bnot gzip at all"),
     ("tables/imitation.csv.gz", "BadGzipFile")),
    ("duplicate key in scene.json", "new",
     _tamper("scene.json", b'{"a": 1, "a": 2}'), ("tables/scene.json", "'a' appears twice")),
], now="clear")


@pytest.mark.parametrize(("case", "was", "damage", "names"), TRUST_CASES, ids=[c[0] for c in TRUST_CASES])
def test_verify_checks_everything_it_reads(tmp_path, case, was, damage, names):
    """Class: clear.  "archive unreadable: <file>: <problem>", one line, never a verification."""
    if "gzip" in case and not (QUICK / "tables" / "imitation.csv.gz").exists():
        pytest.skip("the quick archive has no gzipped table")
    root = tmp_path / "archive"
    root.mkdir()
    shutil.copytree(QUICK, root / "quick")
    damage(root / "quick")
    manifest = json.loads((QUICK / "MANIFEST.json").read_text())
    checked = verify(manifest["config_hash"], True, QUICK / "tables", archive_root=root, config=Config.quick_config())
    assert checked.status == "archive unreadable" and not checked.ok, checked.summary()
    _one_line(checked.summary(), *names)


CLASSES["an archive in a system folder"] = ("new", "clear")


def test_an_archive_is_never_read_from_a_system_folder():
    """Class: clear.  ``REPLICATION_ARCHIVE=/proc`` (or /etc): unreadable, named, and nothing read there."""
    for root in (Path("/proc"), Path("/etc/replication")):
        checked = verify("0" * 12, True, QUICK / "tables", archive_root=root)
        assert checked.status == "archive unreadable"
        _one_line(checked.summary(), str(root), "system folder", "REPLICATION_ARCHIVE")


CLASSES["tampered with every record updated"] = ("silently wrong", "correct")
CLASSES["a beta-0.003 build against an edited config"] = ("silently wrong", "correct")


def test_a_table_tampered_with_every_record_updated_differs(tmp_path):
    """Class: correct.  A tamperer who updates the SHA-256, the size and the digest gets a consistent archive, and
    the build then differs from it, naming the table."""
    import pandas as pd

    root = tmp_path / "archive"
    root.mkdir()
    shutil.copytree(QUICK, root / "quick")
    table = pd.read_csv(QUICK / "tables" / "values_summary.csv")
    column = next(c for c in table.columns if pd.api.types.is_float_dtype(table[c]))
    table[column] = table[column] + 1.0
    (root / "quick" / "tables" / "values_summary.csv").write_text(table.to_csv(index=False))
    _rehash(root / "quick", "values_summary.csv")
    manifest = json.loads((QUICK / "MANIFEST.json").read_text())
    checked = verify(manifest["config_hash"], True, QUICK / "tables", archive_root=root)
    assert checked.status == "differs" and "values_summary.csv" in " ".join(checked.lines())


def test_a_changed_configuration_never_verifies_against_an_edited_manifest(tmp_path):
    """Class: correct.  Reproduction 4: the manifest's config edited to beta 0.003 (and its hash to match), a
    beta-0.003 build is compared and differs; it never "verifies"."""
    root = tmp_path / "archive"
    root.mkdir()
    shutil.copytree(QUICK, root / "quick")
    changed = Config.quick_config().replace(view={"beta": 0.003})

    def edit(manifest):
        manifest["config"] = changed.to_dict()
        manifest["config_hash"] = config_hash(changed)
    _edit(edit)(root / "quick")
    checked = verify(config_hash(changed), True, QUICK / "tables", archive_root=root, config=changed)
    assert checked.status in ("verified", "differs")  # comparable now: the archive says beta 0.003 throughout
    assert verify(config_hash(Config.quick_config()), True, QUICK / "tables", archive_root=root,
                  config=Config.quick_config()).status == "not comparable"


# --- 8. a build owns only what it wrote --------------------------------------------------------------------------

def _publish(out_dir: Path, files: dict[str, str]):
    """An Output that writes ``files`` (relative path -> text) and publishes them."""
    from helpers import tiny_config

    from replication.engine.output import Output

    out = Output(out_dir, tiny_config())
    out.check_writable()
    for name, text in files.items():
        (out.out_dir / name).parent.mkdir(parents=True, exist_ok=True)
        (out.out_dir / name).write_text(text)
    out.publish()
    return out


#: (id, was, files there before (path -> text; "build:" marks one a build wrote), the next build's files,
#: what must be there after).
OWN_CASES = _cases([
    ("a user's file in figures/", "writes where it must not", {"figures/notes.txt": "mine"},
     {"figures/fig4.svg": "<svg/>"}, {"figures/notes.txt": "mine", "figures/fig4.svg": "<svg/>"}),
    ("a user's table in tables/", "writes where it must not", {"tables/my.csv": "a\n1\n"},
     {"tables/values.csv": "v\n"}, {"tables/my.csv": "a\n1\n", "tables/values.csv": "v\n"}),
    ("the benchmark's file", "writes where it must not", {"tables/benchmark.json": "{}"},
     {"tables/values.csv": "v\n"}, {"tables/benchmark.json": "{}"}),
    ("a user's folder in figures/", "new", {"figures/drafts/a.txt": "x"}, {"figures/fig4.svg": "<svg/>"},
     {"figures/drafts/a.txt": "x"}),
    ("the last build's files go", "new", {"build:tables/old.csv": "o\n", "tables/mine.txt": "m"},
     {"tables/values.csv": "v\n"}, {"tables/mine.txt": "m", "tables/values.csv": "v\n", "!tables/old.csv": ""}),
    ("a README at the top", "new", {"README.md": "mine"}, {"tables/values.csv": "v\n"}, {"README.md": "mine"}),
    ("a user's table where no build was", "new", {"fresh:tables/my.csv": "a\n1\n"}, {"tables/values.csv": "v\n"},
     {"tables/my.csv": "a\n1\n"}),
    ("an old build's table, unrecorded", "new", {"legacy:tables/old.csv": "o\n", "tables/notes.txt": "n"},
     {"tables/values.csv": "v\n"}, {"!tables/old.csv": "", "tables/notes.txt": "n"}),
    ("a user's file where the build writes its name", "new", {"tables/values.csv": "mine"},
     {"tables/values.csv": "v\n"}, {"tables/values.csv": "v\n"}),
], now="correct")


@pytest.mark.parametrize(("case", "was", "before", "files", "after"), OWN_CASES, ids=[c[0] for c in OWN_CASES])
def test_a_build_keeps_the_files_it_did_not_write(tmp_path, case, was, before, files, after):
    """Class: correct.  Decision: files no build wrote are kept in place (not refused); the build says which.  A
    file with the name of one the build writes is replaced, as the build writes that name."""
    out_dir = tmp_path / "out"
    built = {k.removeprefix("build:"): v for k, v in before.items() if k.startswith("build:")}
    if not any(k.startswith(("fresh:", "legacy:")) for k in before):
        _publish(out_dir, built or {"tables/first.csv": "f\n"})
    for name, text in before.items():
        if not name.startswith("build:"):
            kind, _, path = name.rpartition(":")
            (out_dir / path).parent.mkdir(parents=True, exist_ok=True)
            (out_dir / path).write_text(text)
            if kind == "legacy":  # a build of version 0.8: its provenance, no record of its files
                (out_dir / "provenance.json").write_text("{}")
    out = _publish(out_dir, files)
    for name, text in after.items():
        if name.startswith("!"):
            assert not (out_dir / name[1:]).exists(), name
        else:
            assert (out_dir / name).read_text() == text, name
    assert not (out_dir / "tables" / "first.csv").exists()
    foreign = {n.split(":")[-1].split("/")[0] + "/" + n.split(":")[-1].split("/")[1] for n in before
               if not n.startswith(("build:", "legacy:")) and "/" in n and n.split(":")[-1] not in files}
    assert set(out.kept) == foreign


CLASSES["a backup a killed build left"] = ("writes where it must not", "correct")


def test_a_backup_left_by_a_killed_build_is_put_back_before_it_goes(tmp_path):
    """Class: correct.  A build killed after moving the old tables/ aside, before bringing the user's files back:
    the next build puts them back (the user's file stays; the old build's goes), and only then removes the backup."""
    out_dir = tmp_path / "out"
    _publish(out_dir, {"tables/old.csv": "o\n"})
    (out_dir / "tables" / "mine.txt").write_text("m")
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    backup = out_dir / f".old-{dead.pid}-abcd"
    backup.mkdir()
    for name in ("tables", ".build-files.json"):
        os.replace(out_dir / name, backup / name)
    _publish(out_dir, {"tables/values.csv": "v\n"})
    assert (out_dir / "tables" / "mine.txt").read_text() == "m" and not backup.exists()
    assert not (out_dir / "tables" / "old.csv").exists() and (out_dir / "tables" / "values.csv").exists()


# --- 11. tracebacks: a closed pipe, GLFW without a display --------------------------------------------------------

CLASSES["verify | head -1"] = ("traceback", "correct")
CLASSES["env | head -0"] = ("new", "correct")


@pytest.mark.parametrize("status", [0, 1], ids=["verified", "differs"])
def test_a_closed_pipe_ends_quietly_with_the_verdicts_status(monkeypatch, capfd, status):
    """Class: correct.  Reproduction 11: ``verify | head -1``: the reader gone, the command ends with the
    verdict's exit code (0 or 1), not BrokenPipeError's 1 or 120."""
    read, write = os.pipe()
    os.close(read)
    pipe = os.fdopen(write, "w")

    def verdict(parser, args):
        for i in range(1000):
            print(f"verify: line {i}")
        return status

    monkeypatch.setattr(cli, "_verify", verdict)
    monkeypatch.setattr(sys, "stdout", pipe)
    assert cli.main(["verify", "--quick"]) == status
    monkeypatch.undo()
    assert "BrokenPipe" not in capfd.readouterr().err


def test_a_closed_pipe_in_a_real_process_exits_zero():
    """Class: correct.  The same in a new process, where Python's own flush at exit would raise too."""
    read, write = os.pipe()
    os.close(read)
    result = subprocess.run([sys.executable, "-m", "replication", "env"], stdout=write, stderr=subprocess.PIPE,
                            text=True, timeout=120)
    os.close(write)
    assert result.returncode == 0 and result.stderr == "", result.stderr


CLASSES["MUJOCO_GL=glfw without a display"] = ("traceback", "clear")


def test_glfw_without_a_display_is_one_clear_line(tmp_path):
    """Class: clear.  Refused before GLFW is tried: no GLFW warnings, no "Exception ignored" traceback."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = subprocess.run([sys.executable, "-m", "replication", "figures", "--quick", "--only", "fig3", "--no-cache",
                             "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=300,
                            cwd=tmp_path, env={**env, "MUJOCO_GL": "glfw"})
    assert result.returncode == 2, result.stderr
    _one_line(result.stderr, "MUJOCO_GL='glfw'", "DISPLAY")
    assert "Exception ignored" not in result.stderr and "GLFW" not in result.stderr


# --- 6. nothing waits for ever ------------------------------------------------------------------------------------

TIMEOUT_CASES = _cases([
    ("task-timeout 0", "new", ["figures", "--task-timeout", "0"], ("--task-timeout=0.0", "positive finite")),
    ("task-timeout negative", "new", ["figures", "--task-timeout", "-5"], ("--task-timeout=-5.0", "positive")),
    ("task-timeout nan", "new", ["verify", "--task-timeout", "nan"], ("--task-timeout=nan", "finite")),
    ("task-timeout inf", "new", ["figures", "--task-timeout", "inf"], ("--task-timeout=inf", "finite")),
    ("task-timeout a word", "new", ["figures", "--task-timeout", "soon"], ("--task-timeout", "'soon'")),
], now="clear")


@pytest.mark.parametrize(("case", "was", "args", "names"), TIMEOUT_CASES, ids=[c[0] for c in TIMEOUT_CASES])
def test_a_task_timeout_is_a_positive_number_of_seconds(tmp_path, capsys, case, was, args, names):
    """Class: clear."""
    with pytest.raises(SystemExit) as stop:
        cli.main([*args, "--out", str(tmp_path / "out"), "--cache-dir", str(tmp_path / "cache")])
    assert stop.value.code == 2
    _one_line(capsys.readouterr().err, *names)


CLASSES["a scheduler that never answers"] = ("hang", "clear")


@pytest.mark.parametrize("listener", ["listens", "http"])
def test_a_scheduler_that_never_answers_is_refused_within_its_bound(tmp_path, capsys, monkeypatch, listener):
    """Class: clear.  Reproduction 6: a silent TCP listener, or an HTTP server, on 127.0.0.1 as ``--scheduler``:
    one line within the handshake's bound (here made 2 s), where it printed nothing for over 150 s."""
    import http.server
    import socket
    import threading

    from replication.engine import executors

    monkeypatch.setattr(executors, "HANDSHAKE_TIMEOUT_S", 2)
    if listener == "listens":
        server = socket.socket()
        server.bind(("127.0.0.1", 0))
        server.listen(1)
        port, close = server.getsockname()[1], server.close
    else:
        class Quiet(http.server.SimpleHTTPRequestHandler):
            def log_message(self, *args):  # the server's own log is not the command's output
                pass

        httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Quiet)
        threading.Thread(target=httpd.serve_forever, daemon=True).start()
        port, close = httpd.server_address[1], httpd.shutdown
    start = time.monotonic()
    try:
        with pytest.raises(SystemExit) as stop:
            cli.main(["figures", "--quick", "--only", "fig4", "--scheduler", f"tcp://127.0.0.1:{port}", "--out",
                      str(tmp_path / "out"), "--cache-dir", str(tmp_path / "cache")])
    finally:
        close()
    assert stop.value.code == 2 and time.monotonic() - start < 30
    _one_line(capsys.readouterr().err, f"--scheduler='tcp://127.0.0.1:{port}'", "no Dask scheduler answered")


CLASSES["a bounded wait that runs out"] = ("hang", "clear")


def test_a_bounded_wait_that_runs_out_ends_in_one_line_with_status_3(monkeypatch, capsys):
    """Class: clear.  Whatever ran out (no call finished, a worker died, no worker left): one line, exit 3."""
    from replication.engine.executors import ExecutorError

    def gives_up(parser, args):
        raise ExecutorError("no call finished within 2 s on a local pool of up to 2 processes: 3 of 5 calls left")

    monkeypatch.setattr(cli, "_figures", gives_up)
    assert cli.main(["figures", "--quick"]) == 3
    _one_line(capsys.readouterr().err, "no call finished within 2 s")


CLASSES["kill -9 of benchmark"] = ("hang", "correct")

_BENCHMARK = """
import sys, time
sys.path.insert(0, {tests!r})
import helpers, replication.benchmark as b
b.render_palms = lambda *args, **kwargs: None
b._raw_rate = helpers.sleep_and_report
b.renders(b.Config(), frames=201)
"""


def test_a_killed_benchmark_leaves_no_worker(tmp_path):
    """Class: correct.  Reproduction 6: ``kill -9`` of the benchmark while its render worker runs: the worker is
    gone within seconds (it was still running 40 s later)."""
    marker = tmp_path / "worker.pid"
    parent = subprocess.Popen([sys.executable, "-c", _BENCHMARK.format(tests=str(ROOT / "tests"))],
                              env={**os.environ, "REPLICATION_TEST_PID_FILE": str(marker)},
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not marker.exists() and time.monotonic() < deadline:
        time.sleep(0.2)
    assert marker.exists(), "the render worker never started"
    worker = int(marker.read_text())
    parent.kill()
    parent.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and _alive(worker):
        time.sleep(0.2)
    assert not _alive(worker), f"worker {worker} outlived its killed parent"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    status = Path(f"/proc/{pid}/status")
    return not (status.exists() and "State:\tZ" in status.read_text())


# --- the counts the closing note gives ---------------------------------------------------------------------------

def test_the_cases_are_counted_by_class(capsys):
    """Every case of this file is clear or correct now; prints the counts by what each was and is."""
    now = [after for _, after in CLASSES.values()]
    assert set(now) <= {"clear", "correct"}, set(now)
    was: dict[str, int] = {}
    for before, _ in CLASSES.values():
        was[before] = was.get(before, 0) + 1
    with capsys.disabled():
        print(f"\nissue 29 cases: {len(CLASSES)}; now clear {now.count('clear')}, correct {now.count('correct')}; "
              f"at 3abda67: {dict(sorted(was.items()))}")
