import replication.config as config_module
from replication.cache import Cache


def test_cache_stores_and_reloads(tmp_path):
    cache = Cache(tmp_path)
    calls = []
    compute = lambda: calls.append(1) or {"x": [1, 2, 3]}  # noqa: E731
    first = cache.get_or_compute("stage", {"a": 1}, (config_module,), compute)
    second = cache.get_or_compute("stage", {"a": 1}, (config_module,), compute)
    assert first == second == {"x": [1, 2, 3]} and len(calls) == 1


def test_different_inputs_do_not_collide(tmp_path):
    cache = Cache(tmp_path)
    a = cache.get_or_compute("stage", {"a": 1}, (config_module,), lambda: "one")
    b = cache.get_or_compute("stage", {"a": 2}, (config_module,), lambda: "two")
    assert (a, b) == ("one", "two")


def test_damaged_entry_is_detected_and_recomputed(tmp_path):
    cache = Cache(tmp_path)
    cache.get_or_compute("stage", {"a": 1}, (config_module,), lambda: "good")
    (path,) = (tmp_path / "stage").glob("*.pkl")
    data = bytearray(path.read_bytes())
    data[-3] ^= 0xFF
    path.write_bytes(bytes(data))
    import pytest

    with pytest.warns(UserWarning, match="damaged"):
        value = cache.get_or_compute("stage", {"a": 1}, (config_module,), lambda: "recomputed")
    assert value == "recomputed"
    assert cache.get_or_compute("stage", {"a": 1}, (config_module,), lambda: "again") == "recomputed"


def test_truncated_entry_is_detected(tmp_path):
    cache = Cache(tmp_path)
    cache.get_or_compute("stage", {"a": 1}, (config_module,), lambda: list(range(1000)))
    (path,) = (tmp_path / "stage").glob("*.pkl")
    path.write_bytes(path.read_bytes()[:50])
    import pytest

    with pytest.warns(UserWarning):
        assert cache.get_or_compute("stage", {"a": 1}, (config_module,), lambda: "fresh") == "fresh"
