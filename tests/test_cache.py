"""The on-disk cache (replication.engine.cache): no pickle, entries verified against their key inputs, atomic writes."""

import json
import os
import shutil
from dataclasses import dataclass

import numpy as np
import pytest

from replication.engine.cache import MISSING, Cache, CacheEntryWarning, key_of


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
    with pytest.warns(CacheEntryWarning, match="damaged"):
        assert cache.load("stage", key, inputs(), Payload) is MISSING
    assert not marker.exists()


def test_writes_are_atomic_and_leave_no_temporary_files(tmp_path):
    cache, key = stored(tmp_path)
    assert [p.name for p in (tmp_path / "stage").iterdir()] == [f"{key}.npz"]


def test_an_unwritable_cache_directory_is_refused_before_anything_runs(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(ValueError, match="--cache-dir.*not a directory"):
        Cache(blocker / "cache").check_writable()


def test_a_disabled_cache_stores_and_reads_nothing(tmp_path):
    cache = Cache(tmp_path, enabled=False)
    cache.store("stage", "k", inputs(), Payload(np.zeros(1), 0))
    assert cache.load("stage", "k", inputs(), Payload) is MISSING
    assert not any(tmp_path.iterdir())
