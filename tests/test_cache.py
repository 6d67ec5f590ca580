"""The on-disk cache (replication.engine.cache): no pickle, entries verified against their key inputs, atomic writes."""

import json
import multiprocessing
import os
import re
import shutil
import socket
import struct
import subprocess
import sys
import threading
import time
import warnings
import zipfile
from dataclasses import dataclass, fields, is_dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import replication.engine.cache as cache_module
from replication.config import Config
from replication.engine.cache import (
    MISSING,
    Cache,
    CacheEntryWarning,
    array_digest,
    install_one_line_warnings,
    key_of,
)
from replication.engine.codec import Array, CodecError
from replication.engine.pipeline import Call, Pipeline, Stage
from replication.experiments.results import LearningCurve, Triangle
from replication.model.view import Coordinates


@dataclass(frozen=True)
class Payload:
    values: np.ndarray
    seed: int


def inputs(seed=1, code="c0"):
    return {"stage": "stage", "code": code, "reads": {"view.beta": 0.01}, "params": seed, "inputs": []}


def stored(tmp_path, seed=1):
    cache = Cache(tmp_path)
    key = key_of(inputs(seed))
    cache.store("stage", key, inputs(seed), Payload(np.arange(5.0) * seed, seed))
    return cache, key


def test_an_entry_reads_back_as_stored(tmp_path):
    cache, key = stored(tmp_path)
    value = cache.load("stage", key, inputs(), Payload)
    np.testing.assert_array_equal(value.values, np.arange(5.0))
    assert value.seed == 1
    assert cache.load("stage", key_of(inputs(2)), inputs(2), Payload) is MISSING


def test_an_entry_keeps_the_order_of_its_dicts(tmp_path):
    cache = Cache(tmp_path)
    value = {"td": 1.0, "identity": 2.0, "oracle_affine": 3.0}
    cache.store("stage", "k", inputs(), value)
    assert list(cache.load("stage", "k", inputs(), dict[str, float])) == list(value)


def test_a_damaged_entry_is_reported_in_one_line_and_recomputed(tmp_path):
    cache, key = stored(tmp_path)
    path = cache.path("stage", key)
    data = bytearray(path.read_bytes())
    data[len(data) // 3] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.warns(CacheEntryWarning, match="damaged") as record:
        assert cache.load("stage", key, inputs(), Payload) is MISSING
    assert "\n" not in str(record[0].message)
    assert not path.exists()


def test_a_truncated_entry_is_damaged(tmp_path):
    cache, key = stored(tmp_path)
    path = cache.path("stage", key)
    path.write_bytes(path.read_bytes()[:100])
    with pytest.warns(CacheEntryWarning, match="damaged"):
        assert cache.load("stage", key, inputs(), Payload) is MISSING


def test_another_runs_entry_copied_under_a_key_is_foreign(tmp_path):
    cache, key1 = stored(tmp_path, seed=1)
    _, key2 = stored(tmp_path, seed=2)
    shutil.copy(cache.path("stage", key2), cache.path("stage", key1))
    with pytest.warns(CacheEntryWarning, match="foreign"):
        assert cache.load("stage", key1, inputs(1), Payload) is MISSING


def test_an_entry_whose_header_is_edited_to_match_is_still_caught_by_its_inputs(tmp_path):
    """Rename the key in the header of seed 2's entry: the stored inputs still say seed 2."""
    cache, key1 = stored(tmp_path, seed=1)
    _, key2 = stored(tmp_path, seed=2)
    with np.load(cache.path("stage", key2), allow_pickle=False) as entry:
        header = json.loads(str(entry["__header__"][()]))
        arrays = {k: entry[k] for k in entry.files if k != "__header__"}
    header["key"] = key1
    with open(cache.path("stage", key1), "wb") as handle:
        np.savez(handle, __header__=np.array(json.dumps(header)), **arrays)
    with pytest.warns(CacheEntryWarning, match="foreign.*params"):
        assert cache.load("stage", key1, inputs(1), Payload) is MISSING


def test_an_entry_of_other_code_is_stale(tmp_path):
    cache, key = stored(tmp_path)
    with pytest.warns(CacheEntryWarning, match="stale"):
        assert cache.load("stage", key, inputs(code="c1"), Payload) is MISSING


def test_an_entry_of_an_earlier_cache_format_is_stale(tmp_path):
    cache, key = stored(tmp_path)
    header, arrays = read_entry(cache.path("stage", key))
    write_entry(cache.path("stage", key), {**header, "format": cache_module.FORMAT - 1}, arrays)
    with pytest.warns(CacheEntryWarning, match=rf"stale \(cache format {cache_module.FORMAT - 1}, expected "
                                               rf"{cache_module.FORMAT}\)"):
        assert cache.load("stage", key, inputs(), Payload) is MISSING


def test_a_pickle_in_an_entry_is_never_run(tmp_path):
    """An entry holding a pickled object array (which would run code on loading) is refused, not unpickled."""
    cache, key = stored(tmp_path)
    marker = tmp_path / "ran"

    class Evil:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    with np.load(cache.path("stage", key), allow_pickle=False) as entry:
        header = str(entry["__header__"][()])
    evil = np.empty(1, dtype=object)
    evil[0] = Evil()
    with open(cache.path("stage", key), "wb") as handle:
        np.savez(handle, __header__=np.array(header), a0=evil)
    with pytest.warns(CacheEntryWarning, match="damaged.*it holds Python objects") as record:
        assert cache.load("stage", key, inputs(), Payload) is MISSING
    assert not marker.exists()
    assert len(record) == 1 and "allow_pickle" not in str(record[0].message)


def test_writes_are_atomic_and_leave_no_temporary_files(tmp_path):
    cache, key = stored(tmp_path)
    assert [p.name for p in (tmp_path / "stage").iterdir()] == [f"{key}.npz"]


def test_an_unwritable_cache_directory_is_refused_before_anything_runs(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(ValueError, match="--cache-dir.*not a directory"):
        Cache(blocker / "cache").check_writable()


@pytest.mark.parametrize("make", [lambda p: p.write_text(""), lambda p: os.mkfifo(p),
                                  lambda p: p.symlink_to(p.parent / "nowhere")], ids=["file", "fifo", "dangling-link"])
def test_a_stage_folder_that_is_no_folder_is_refused_before_anything_runs(tmp_path, make):
    cache = Cache(tmp_path)
    make(tmp_path / "view-run")
    cache.check_writable()  # the directory alone is fine
    cache.check_writable(["values"])
    with pytest.raises(ValueError, match=r"^--cache-dir=.*view-run exists and is not a directory[^\n]*$"):
        cache.check_writable(["values", "view-run"])
    Cache(tmp_path, enabled=False).check_writable(["view-run"])  # nothing is written without a cache


def test_a_disabled_cache_stores_and_reads_nothing(tmp_path):
    cache = Cache(tmp_path, enabled=False)
    cache.store("stage", "k", inputs(), Payload(np.zeros(1), 0))
    assert cache.load("stage", "k", inputs(), Payload) is MISSING
    assert not any(tmp_path.iterdir())


# --- a result like a run's, of the real result types, and a toy stage that makes it ----------------------------


@dataclass(frozen=True)
class Run:
    """A small RunResult: the real coordinates, learning curve and triangle, and an optional array."""

    label: str
    coords: Coordinates
    curve: LearningCurve
    triangle: Triangle
    transit: Annotated[np.ndarray, Array("f", ("rows", "n", 2))] | None
    seed: int


def run_like(seed: int, snapshots: bool = True) -> Run:
    rng = np.random.default_rng(seed)
    rows, n = 3, 4
    curve = LearningCurve(demos=np.array([0, 5, 9]), td_steps=np.array([0, 50, 90]),
                          mean_abs_td=np.array([np.nan, 0.2, 0.1]), rms_px=rng.random(rows), rms_cells=rng.random(rows),
                          max_cells=rng.random(rows), vertices_in_goal=np.array([0, 1, 3]), phi=rng.random((rows, 6)))
    triangle = Triangle(rng.random((n, 2)), rng.random((n, 2)), np.array([True, True, False, True]),
                        {"td": rng.random((n, 2)), "identity": np.full((n, 2), np.nan)})
    return Run(f"seed {seed}", Coordinates("pixels", np.eye(2), np.zeros(2)), curve, triangle,
               rng.random((rows, n, 2)) if snapshots else None, seed)


def same(a, b) -> bool:
    """Equal as results: the same tree, arrays of the same dtype and values (NaN equal to NaN)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.dtype == b.dtype
                and np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"))
    if is_dataclass(a):
        return type(a) is type(b) and all(same(getattr(a, f.name), getattr(b, f.name)) for f in fields(a))
    if isinstance(a, dict):
        return isinstance(b, dict) and list(a) == list(b) and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and np.isnan(a):
        return isinstance(b, float) and np.isnan(b)
    return type(a) is type(b) and a == b


def toy_run(config, seed: int) -> Run:
    if log := os.environ.get("TOY_LOG"):
        with open(log, "a") as handle:
            handle.write(f"toy-run {seed} {os.getpid()}\n")
        time.sleep(float(os.environ.get("TOY_SLEEP", "0")))
    return run_like(seed + config.seed)


def toy_total(config, run: Run) -> dict[str, float]:
    if log := os.environ.get("TOY_LOG"):
        with open(log, "a") as handle:
            handle.write(f"toy-total {run.seed} {os.getpid()}\n")
        time.sleep(float(os.environ.get("TOY_SLEEP", "0")))
    return {"rms": float(run.curve.rms_cells.sum()), "seed": float(run.seed)}


TOY = {"toy-run": Stage("toy-run", toy_run, reads=("seed",), result=Run, params=int),
       "toy-total": Stage("toy-total", toy_total, needs=("toy-run",), result=dict[str, float], params=int,
                          inputs=lambda seed: [("toy-run", seed)], given_params=False)}


def toy_pipeline(directory, enabled: bool = True) -> Pipeline:
    return Pipeline(Config(), TOY, Cache(directory, enabled), progress=False)


def toy_entry(tmp_path, seed: int = 0) -> tuple[Pipeline, Path]:
    """A pipeline that has computed and stored seed's toy run, and the path of the entry."""
    pipeline = toy_pipeline(tmp_path)
    (value,) = pipeline.compute([Call("toy-run", Config(), seed)], "toy")
    assert same(value, run_like(seed))
    return pipeline, pipeline.cache.path("toy-run", pipeline.key(Call("toy-run", Config(), seed))[0])


def read_entry(path: Path) -> tuple[dict, dict[str, np.ndarray]]:
    with np.load(path, allow_pickle=False) as entry:
        return (json.loads(str(entry["__header__"][()])),
                {name: entry[name] for name in entry.files if name != "__header__"})


def write_entry(path: Path, header: dict, arrays: dict[str, np.ndarray], digests: bool = False) -> None:
    """Rewrite an entry: the given header (its digests made anew from the arrays with ``digests``) and arrays."""
    if digests:
        header = {**header, "digests": {name: array_digest(a) for name, a in arrays.items()}}
    with open(path, "wb") as handle:
        np.savez(handle, __header__=np.array(json.dumps(header)), **arrays)


def replace_floats(path: Path, make, digests: bool) -> None:
    header, arrays = read_entry(path)
    write_entry(path, header, {k: make(a) if a.dtype.kind == "f" else a for k, a in arrays.items()}, digests)


def flip_header_length(path: Path, mask: int, byte: int = 0) -> None:
    """XOR one byte of the npy header length of the ``__header__`` member (stored, so its bytes are in the file)."""
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as archive:
        offset = archive.getinfo("__header__.npy").header_offset
    name_length, extra_length = struct.unpack("<HH", data[offset + 26:offset + 30])
    start = offset + 30 + name_length + extra_length
    assert data[start:start + 6] == b"\x93NUMPY"
    data[start + 8 + byte] ^= mask
    path.write_bytes(bytes(data))


def drop_array(path: Path) -> None:
    header, arrays = read_entry(path)
    arrays.pop(sorted(arrays)[0])
    write_entry(path, header, arrays)


def add_array(path: Path) -> None:
    header, arrays = read_entry(path)
    write_entry(path, header, {**arrays, "extra": np.zeros(1)})


#: The tester's rewrites of an entry, and what the one warning says of each.
TAMPERINGS = [
    ("floats-as-(1,)-under-its-own-header", lambda p: replace_floats(p, lambda a: np.zeros(1), False),
     r"damaged \(array 'a\d+' does not match its digest"),
    ("floats-as-(1,)-with-matching-digests", lambda p: replace_floats(p, lambda a: np.zeros(1), True),
     r"damaged \(CodecError: Run\.\w+(\.\w+)*: expected a float array of shape"),
    ("strings-for-floats-under-its-own-header", lambda p: replace_floats(p, lambda a: a.astype(str), False),
     r"damaged \(array 'a\d+' does not match its digest"),
    ("strings-for-floats-with-matching-digests", lambda p: replace_floats(p, lambda a: a.astype(str), True),
     r"damaged \(CodecError: Run\.\w+(\.\w+)*: expected a float array .* found <U"),
    ("header-length-byte-xor-01", lambda p: flip_header_length(p, 0x01), "damaged"),
    ("header-length-byte-xor-10", lambda p: flip_header_length(p, 0x10), "damaged"),
    ("header-length-byte-xor-ff", lambda p: flip_header_length(p, 0xFF), "damaged"),
    ("header-length-high-byte-xor-01", lambda p: flip_header_length(p, 0x01, byte=1), "damaged"),
    ("an-array-missing", drop_array, r"damaged \(it lacks arrays its header lists: a0\)"),
    ("an-array-too-many", add_array, r"damaged \(it holds arrays its header does not list: extra\)"),
    ("a-directory", lambda p: (p.unlink(), p.mkdir(), (p / "x").write_text("x")),
     r"not a regular file \(a directory\)"),
    ("a-fifo", lambda p: (p.unlink(), os.mkfifo(p)), r"not a regular file \(a FIFO\)"),
    ("a-symlink-to-a-good-entry", lambda p: (p.rename(p.with_suffix(".kept")), p.symlink_to(p.with_suffix(".kept"))),
     r"not a regular file \(a symbolic link\)"),
]


def within(seconds: float, fn):
    """``fn()`` in a thread, with the warnings it gives; fails (never hangs) if it takes longer than ``seconds``."""
    out = {}

    def target():
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            try:
                out["value"] = fn()
            except BaseException as error:  # noqa: BLE001 - handed to the test
                out["error"] = error
        out["warnings"] = seen

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), f"still running after {seconds} s"
    if "error" in out:
        raise out["error"]
    return out["value"], out["warnings"]


@pytest.mark.parametrize(("change", "message"), [(c, m) for _, c, m in TAMPERINGS], ids=[i for i, _, _ in TAMPERINGS])
def test_a_tampered_entry_gives_one_warning_and_is_recomputed(tmp_path, change, message):
    _, path = toy_entry(tmp_path)
    change(path)
    pipeline = toy_pipeline(tmp_path)
    (value,), seen = within(30, lambda: pipeline.compute([Call("toy-run", Config(), 0)], "toy"))
    assert [w.category for w in seen] == [CacheEntryWarning], [str(w.message) for w in seen]
    text = str(seen[0].message)
    assert re.search(message, text), text
    assert "\n" not in text and "allow_pickle" not in text and text.endswith("; recomputing")
    assert pipeline.stats["toy-run"].computed == 1 and pipeline.stats["toy-run"].loaded == 0
    assert same(value, run_like(0))
    assert path.is_file() and not path.is_symlink()  # the recomputed entry, a regular file
    again = toy_pipeline(tmp_path)
    (value,), seen = within(30, lambda: again.compute([Call("toy-run", Config(), 0)], "toy"))
    assert not seen and again.stats["toy-run"].loaded == 1 and same(value, run_like(0))
    if path.with_suffix(".kept").exists():  # a link is removed, never what it points to
        assert same(toy_pipeline(tmp_path).cache.load("toy-run", path.stem, again.key(Call("toy-run", Config(), 0))[1],
                                                      Run), run_like(0))


def test_a_socket_at_an_entry_path_is_not_read(tmp_path):
    cache, key = stored(tmp_path)
    path = cache.path("stage", key)
    path.unlink()
    short = Path(f"/tmp/cache-test-{os.getpid()}.sock")  # a socket's path must be short
    with socket.socket(socket.AF_UNIX) as server:
        server.bind(str(short))
        try:
            short.rename(path)
        except OSError:
            pytest.skip("cannot move a socket into the test folder")
        finally:
            short.unlink(missing_ok=True)
        value, seen = within(10, lambda: cache.load("stage", key, inputs(), Payload))
    assert value is MISSING and [w.category for w in seen] == [CacheEntryWarning]
    assert "not a regular file (a socket)" in str(seen[0].message) and not os.path.lexists(path)


@pytest.mark.parametrize("make", [lambda p: p.mkdir(), lambda p: os.mkfifo(p), lambda p: p.symlink_to("/dev/null")],
                         ids=["directory", "fifo", "symlink"])
def test_storing_replaces_whatever_is_at_the_path(tmp_path, make):
    cache = Cache(tmp_path)
    path = cache.path("stage", "k")
    path.parent.mkdir()
    make(path)
    within(10, lambda: cache.store("stage", "k", inputs(), Payload(np.arange(3.0), 1)))
    assert path.is_file() and not path.is_symlink()
    value, seen = within(10, lambda: cache.load("stage", "k", inputs(), Payload))
    assert not seen and value.seed == 1


def test_loading_never_swallows_keyboard_interrupt(tmp_path, monkeypatch):
    cache, key = stored(tmp_path)

    def interrupted(handle):
        raise KeyboardInterrupt

    monkeypatch.setattr(cache_module, "_read_members", interrupted)
    with pytest.raises(KeyboardInterrupt):
        cache.load("stage", key, inputs(), Payload)
    assert cache.path("stage", key).exists()


def test_a_result_that_does_not_fit_its_type_is_refused_when_stored(tmp_path):
    cache = Cache(tmp_path)
    run = run_like(0)
    bad = Run(run.label, run.coords, run.curve, Triangle(run.triangle.observed, run.triangle.truth[:2],
                                                         run.triangle.visible, run.triangle.estimates), None, 0)
    with pytest.raises(CodecError, match=r"^Run\.triangle\.truth: .*\(n is 2 here but 4 at Run\.triangle\.observed\)$"):
        cache.store("toy-run", "k", inputs(), bad, Run)
    assert not cache.path("toy-run", "k").exists()
    cache.store("toy-run", "k", inputs(), run, Run)
    assert same(cache.load("toy-run", "k", inputs(), Run), run)


# --- the fuzz test: no byte of an entry can make loading raise or serve altered data --------------------------


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    """A real entry (the toy run's), its bytes, and how to load it."""
    directory = tmp_path_factory.mktemp("fuzz")
    pipeline, path = toy_entry(directory, seed=3)
    key, key_inputs = pipeline.key(Call("toy-run", Config(), 3))
    return pipeline.cache, key, key_inputs, path, path.read_bytes()


@settings(max_examples=6000, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(how=st.sampled_from(["flip"] * 12 + ["cut"]), where=st.integers(0, 2**20), mask=st.integers(1, 255))
def test_no_single_byte_flip_or_truncation_raises_or_serves_altered_data(pristine, how, where, mask):
    cache, key, key_inputs, path, original = pristine
    data = bytearray(original)
    if how == "flip":
        data[where % len(data)] ^= mask
    else:
        del data[where % len(data):]
    path.write_bytes(bytes(data))
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        value = cache.load("toy-run", key, key_inputs, Run)
    assert all(w.category is CacheEntryWarning for w in seen), [str(w.message) for w in seen]
    if value is MISSING:
        assert len(seen) == 1 and "\n" not in str(seen[0].message) and not path.exists()
    else:
        assert not seen and same(value, run_like(3))


# --- builds that share a cache ------------------------------------------------------------------------------------


def _shared_build(directory: str, log: str, seeds: list[int], start, results) -> None:
    """One build of the toy stages over ``seeds`` (a process of the test below)."""
    os.environ.update(TOY_LOG=log, TOY_SLEEP="0.1")
    pipeline = toy_pipeline(directory)
    calls = [Call("toy-total", Config(), seed) for seed in seeds]
    for call in calls:
        pipeline.key(call)  # the code versions, before the race starts
    start.wait(60)
    totals = pipeline.compute(calls, "toy")
    runs = pipeline.compute([Call("toy-run", Config(), seed) for seed in seeds], "toy")
    results.put((os.getpid(), dict(zip(seeds, totals, strict=True)),
                 {seed: run.curve.rms_cells.tolist() for seed, run in zip(seeds, runs, strict=True)},
                 {name: (s.computed, s.loaded) for name, s in pipeline.stats.items()}))


def test_two_builds_that_share_a_cache_compute_each_entry_once(tmp_path):
    context = multiprocessing.get_context("spawn")
    start, results = context.Barrier(2), context.Queue()
    log = tmp_path / "log"
    seeds = list(range(6))
    builds = [context.Process(target=_shared_build, args=(str(tmp_path / "cache"), str(log), order, start, results))
              for order in (seeds, seeds[::-1])]
    for build in builds:
        build.start()
    try:
        got = [results.get(timeout=120) for _ in builds]
    finally:
        for build in builds:
            build.join(30)
            if build.is_alive():
                build.kill()
    assert all(build.exitcode == 0 for build in builds)
    lines = [line.split() for line in log.read_text().splitlines()]
    made = sorted((stage, int(seed)) for stage, seed, _ in lines)
    assert made == sorted((stage, seed) for stage in TOY for seed in seeds), made  # each entry once, overall
    (_, totals_a, runs_a, stats_a), (_, totals_b, runs_b, stats_b) = got
    assert totals_a == totals_b and runs_a == runs_b
    assert totals_a == {seed: toy_total(Config(), run_like(seed)) for seed in seeds}
    for stage in TOY:
        assert stats_a[stage][0] + stats_b[stage][0] == len(seeds)


def test_a_build_releases_its_locks_when_interrupted(tmp_path, monkeypatch):
    pipeline = toy_pipeline(tmp_path)

    def interrupted(config, seed):
        raise KeyboardInterrupt

    monkeypatch.setitem(pipeline.stages, "toy-run", Stage("toy-run", interrupted, reads=("seed",), result=Run,
                                                          params=int))
    with pytest.raises(KeyboardInterrupt):
        pipeline.compute([Call("toy-run", Config(), 0)], "toy")
    lock = pipeline.cache.lock("toy-run", pipeline.key(Call("toy-run", Config(), 0))[0])
    assert lock.acquire(blocking=False)
    lock.release()


def test_a_disabled_cache_takes_no_locks(tmp_path):
    pipeline = toy_pipeline(tmp_path, enabled=False)
    (value,) = pipeline.compute([Call("toy-total", Config(), 1)], "toy")
    assert value == toy_total(Config(), run_like(1)) and not any(tmp_path.iterdir())


# --- the warning on screen ------------------------------------------------------------------------------------


ONE_LINE_SCRIPT = """
import sys, warnings
from replication.engine.cache import Cache, install_one_line_warnings
install_one_line_warnings()
install_one_line_warnings()  # twice is once
cache = Cache(sys.argv[1])
inputs = {"code": "c0"}
cache.store("stage", "k", inputs, {"x": 1.0})
cache.path("stage", "k").write_bytes(b"not a zip")
cache.load("stage", "k", inputs, dict[str, float])
warnings.warn("something else", UserWarning, stacklevel=1)
"""


def test_a_cache_warning_is_shown_on_one_line(tmp_path):
    """By Python's own warnings machinery (a fresh interpreter, not pytest's capture): one line for a cache entry,
    the usual two for any other warning."""
    script = tmp_path / "show.py"
    script.write_text(ONE_LINE_SCRIPT)
    run = subprocess.run([sys.executable, str(script), str(tmp_path)], capture_output=True, text=True, timeout=120,
                         check=True)
    lines = run.stderr.splitlines()
    path = Cache(tmp_path).path("stage", "k")
    assert lines[0] == f"warning: cache entry {path} is damaged (BadZipFile: File is not a zip file); recomputing"
    assert lines[1].endswith("UserWarning: something else") and "warnings.warn(" in lines[2] and len(lines) == 3, lines


def test_recording_cache_warnings_works_as_before(tmp_path, monkeypatch):
    monkeypatch.setattr(warnings, "formatwarning", warnings.formatwarning)  # put back after the test
    install_one_line_warnings()
    assert warnings.formatwarning("cache entry x is damaged (y\nz); recomputing", CacheEntryWarning, "f.py", 3) == (
        "warning: cache entry x is damaged (y z); recomputing\n")
    assert warnings.formatwarning("other", UserWarning, "f.py", 3, "") == "f.py:3: UserWarning: other\n"
    cache, key = stored(tmp_path)
    cache.path("stage", key).write_bytes(b"not a zip")
    with pytest.warns(CacheEntryWarning, match="damaged") as record:
        assert cache.load("stage", key, inputs(), Payload) is MISSING
    assert len(record) == 1
