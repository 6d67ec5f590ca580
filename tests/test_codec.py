"""Results to JSON and arrays and back (replication.engine.codec): exact round trips, and nothing else gets through."""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass
from typing import Annotated

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from replication.engine.codec import Array, CodecError, array_spec, decode, encode
from replication.experiments.results import RunSpec, TriangleScore
from replication.sim.geometry import Placement
from replication.studies import STAGES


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


# --- arrays of the kind and shape their annotation says ------------------------------------------------------------


@dataclass(frozen=True)
class Track:
    observed: Annotated[np.ndarray, Array("f", ("n", 2))]
    visible: Annotated[np.ndarray, "b", ("n",)]  # the same as Array("b", ("n",)), as the model writes it
    estimates: dict[str, Annotated[np.ndarray, Array("f", ("n", 2))]]
    transit: Annotated[np.ndarray, Array("f", ("rows", "n", 2))] | None
    starts: Annotated[np.ndarray, "iu", ("demos+1",)]
    objects: Annotated[np.ndarray, "iu", ("demos",)]
    names: Annotated[np.ndarray, "U"]  # text of any shape


@dataclass(frozen=True)
class Run:
    label: str
    track: Track
    phi: Annotated[np.ndarray, "f", (6,)]
    others: list[Track]
    raw: np.ndarray  # no annotation: any array


def track(n: int = 3, **changes) -> Track:
    values = dict(observed=np.zeros((n, 2)), visible=np.ones(n, bool), estimates={"td": np.ones((n, 2))},
                  transit=np.zeros((4, n, 2)), starts=np.array([0, 2, n]), objects=np.array([1, 2]),
                  names=np.array(["a", "b"]))
    return Track(**{**values, **changes})


def run(**changes) -> Run:
    return Run(**{**dict(label="r", track=track(), phi=np.zeros(6), others=[track(5), track(1)], raw=np.zeros(7)),
                  **changes})


def test_arrays_of_the_annotated_kind_and_shape_round_trip():
    back = round_trip(Run, run())
    assert back.track.observed.shape == (3, 2) and back.others[0].observed.shape == (5, 2)  # a scope per instance
    assert round_trip(Run, run(track=track(transit=None))).track.transit is None  # an Optional array may be None
    assert round_trip(Run, run(raw=np.array([["x"]]))).raw.dtype.kind == "U"  # a plain np.ndarray takes any array


@pytest.mark.parametrize(("value", "message"), [
    (run(phi=np.zeros(6, int)), r"^Run\.phi: expected a float array of shape \(6,\), found int64 of shape \(6,\)$"),
    (run(track=track(observed=np.zeros((3, 2), np.float32).astype(str))),
     r"^Run\.track\.observed: expected a float array of shape \(n, 2\), found <U\d+ of shape \(3, 2\)$"),
    (run(track=track(visible=np.ones(3))), r"^Run\.track\.visible: expected a bool array .* found float64"),
    (run(track=track(objects=np.array([1.0, 2.0]))), r"^Run\.track\.objects: expected an int or unsigned int array"),
    (run(track=track(observed=np.zeros(6))),
     r"^Run\.track\.observed: expected a float array of shape \(n, 2\), found float64 of shape \(6,\) "
     r"\(1 dimensions, not 2\)$"),
    (run(phi=np.zeros(5)), r"^Run\.phi: .* found float64 of shape \(5,\) \(dimension 0 is 5, not 6\)$"),
    (run(phi=np.zeros((1,))), r"^Run\.phi: .*\(dimension 0 is 1, not 6\)$"),
    (run(track=track(visible=np.ones(4, bool))),
     r"^Run\.track\.visible: expected a bool array of shape \(n,\), found bool of shape \(4,\) "
     r"\(n is 4 here but 3 at Run\.track\.observed\)$"),
    (run(track=track(estimates={"td": np.ones((3, 2)), "oracle": np.ones((2, 2))})),
     r"^Run\.track\.estimates\['oracle'\]: .*\(n is 2 here but 3 at Run\.track\.observed\)$"),
    (run(track=track(transit=np.zeros((4, 2, 2)))), r"^Run\.track\.transit: .*\(n is 2 here but 3 at"),
    (run(track=track(starts=np.array([0, 3]))), r"^Run\.track\.objects: .*\(demos is 2 here but 1 at Run\.track\.starts\)"),
    (run(track=track(starts=np.array([], int))), r"^Run\.track\.starts: .*\(dimension 0 is 0, below 1\)$"),
    (run(others=[track(5), track(2, visible=np.ones(3, bool))]), r"^Run\.others\[1\]\.visible: .*n is 3 here but 2"),
    (run(track=track(names=np.zeros(2))), r"^Run\.track\.names: expected a text array, found float64"),
], ids=["kind-int-for-float", "kind-text-for-float", "kind-float-for-bool", "kind-float-for-int", "ndim",
        "fixed-dimension", "fixed-dimension-(1,)", "named-dimension", "named-dimension-in-a-dict",
        "named-dimension-optional", "named-dimension-offset", "offset-below-zero", "named-dimension-in-a-list-item",
        "kind-any-shape"])
def test_an_array_of_another_kind_or_shape_is_refused_naming_its_field(value, message):
    with pytest.raises(CodecError, match=message) as raised:
        round_trip(Run, value)
    assert "\n" not in str(raised.value)


@pytest.mark.parametrize(("annotation", "problem"), [
    (Annotated[np.ndarray, "x"], "kind='x' is not allowed"),
    (Annotated[np.ndarray, "f", ("n-1",)], "is neither a length"),
    (Annotated[np.ndarray, "f", [2]], "expected a tuple"),
    (Annotated[np.ndarray, "f", (2,), "extra"], "a kind and a shape"),
    (Annotated[int, Array("f")], "not np.ndarray"),
])
def test_a_malformed_array_annotation_is_refused(annotation, problem):
    with pytest.raises(CodecError, match=problem):
        decode(annotation, {"array": "a0"} if typing.get_args(annotation)[0] is np.ndarray else 1, {"a0": np.zeros(2)})


def test_the_plain_form_is_an_array():
    assert array_spec(("f", ("n", 2))) == Array("f", ("n", 2)) and array_spec(("U",)) == Array("U")
    assert array_spec(()) is None and array_spec((Array("b"),)) == Array("b")


def _array_fields(kind, path, seen):
    """Every array inside a type, as (path, its Array or None)."""
    origin = typing.get_origin(kind)
    if origin is typing.Annotated:
        base, *extras = typing.get_args(kind)
        if base is np.ndarray:
            yield path, array_spec(extras)
            return
        kind, origin = base, typing.get_origin(base)
    if kind is np.ndarray:
        yield path, None
    elif dataclasses.is_dataclass(kind) and kind not in seen:
        seen.add(kind)
        hints = typing.get_type_hints(kind, include_extras=True)
        for f in dataclasses.fields(kind):
            yield from _array_fields(hints[f.name], f"{kind.__name__}.{f.name}", seen)
    elif origin is not None:
        for arg in typing.get_args(kind):
            if arg is not Ellipsis:
                yield from _array_fields(arg, path, seen)


def test_every_array_of_a_cached_result_says_its_kind_and_shape():
    found = dict(field for stage in STAGES.values() if stage.cached
                 for field in _array_fields(stage.result, stage.name, set()))
    assert len(found) >= 50 and "RunResult.transit" in found and "Triangle.estimates" in found
    plain = sorted(path for path, spec in found.items() if spec is None or spec.shape is None)
    assert not plain, f"annotate these arrays with their kind and shape: {plain}"
