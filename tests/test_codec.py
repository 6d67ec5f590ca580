"""Results to JSON and arrays and back (replication.engine.codec): exact round trips, and nothing else gets through."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from replication.engine.codec import CodecError, decode, encode
from replication.experiments.results import RunSpec, TriangleScore
from replication.sim.geometry import Placement


@dataclass(frozen=True)
class Inner:
    name: str
    weights: np.ndarray
    count: int


@dataclass(frozen=True)
class Outer:
    inner: Inner
    by_name: dict[str, float]
    pair: tuple[float, float]
    many: tuple[int, ...]
    items: list[Inner]
    maybe: np.ndarray | None
    flag: bool


def round_trip(expected, value):
    tree, arrays = encode(value)
    import json

    tree = json.loads(json.dumps(tree, allow_nan=False))  # what the cache writes and reads
    return decode(expected, tree, arrays)


arrays = hnp.arrays(st.sampled_from([np.float64, np.int64, np.bool_]), hnp.array_shapes(max_dims=3, max_side=4))
floats = st.floats(allow_nan=True, allow_infinity=True)


@settings(max_examples=150, deadline=None)
@given(st.text(max_size=8), arrays, st.integers(-10**12, 10**12), st.dictionaries(st.text(max_size=5), floats, max_size=4),
       st.tuples(floats, floats), st.lists(st.integers(-5, 5), max_size=4), st.one_of(st.none(), arrays), st.booleans())
def test_nested_dataclasses_round_trip_exactly(name, weights, count, by_name, pair, many, maybe, flag):
    value = Outer(Inner(name, weights, count), by_name, pair, tuple(many), [Inner(name, weights, 1)], maybe, flag)
    back = round_trip(Outer, value)
    np.testing.assert_array_equal(back.inner.weights, weights)
    assert back.inner.weights.dtype == weights.dtype
    assert back.inner.name == name and back.inner.count == count and back.flag == flag
    assert back.many == tuple(many) and isinstance(back.pair, tuple)
    assert all(np.isnan(a) if np.isnan(b) else a == b for a, b in zip(back.pair, pair, strict=True))
    assert set(back.by_name) == set(by_name)
    assert (back.maybe is None) == (maybe is None)


def test_results_and_tables_round_trip():
    spec = RunSpec(Placement(105.0, 0.1, -0.2), 3, True)
    assert round_trip(RunSpec, spec) == spec
    score = TriangleScore(float("nan"), 1.5, 2.0, 3, False, 0.25, 1.2, 0.26, -0.4, 0.05, False)
    back = round_trip(TriangleScore, score)
    assert np.isnan(back.rms_px) and back.rms_cells == 1.5 and back.vertices_in_goal == 3
    assert back.area_ratio == -0.4 and back.shape_ok is False
    table = pd.DataFrame({"series": ["a", "b"], "x": [0.1, np.nan], "n": [1, 2], "ok": [True, False]})
    pd.testing.assert_frame_equal(round_trip(pd.DataFrame, table), table)


@pytest.mark.parametrize(("expected", "tree"), [
    (Inner, {"name": "x", "weights": {"array": "a0"}}),  # a missing field
    (Inner, {"name": "x", "weights": {"array": "a0"}, "count": 1, "extra": 2}),  # an unknown field
    (Inner, {"name": 3, "weights": {"array": "a0"}, "count": 1}),  # a wrong type
    (Inner, {"name": "x", "weights": {"array": "a9"}, "count": 1}),  # an array that is not there
    (Inner, ["x", {"array": "a0"}, 1]),  # not an object
    (int, True),  # bool is not int
    (float, {"float": "os.system('x')"}),
])
def test_data_of_the_wrong_shape_is_refused(expected, tree):
    with pytest.raises(CodecError):
        decode(expected, tree, {"a0": np.zeros(2)})


def test_dicts_keep_their_order():
    value = {"td": 1.0, "identity": 2.0, "oracle_affine": 3.0}
    assert list(round_trip(dict[str, float], value)) == ["td", "identity", "oracle_affine"]


def test_arrays_of_python_objects_are_not_stored():
    with pytest.raises(CodecError, match="objects"):
        encode(np.array([object()], dtype=object))
