"""Typed results to plain data and back, without pickle: a JSON tree plus named numpy arrays.

:func:`encode` turns a result (dataclasses, dicts, lists, tuples, numbers,
strings, ``None``, numpy arrays and pandas DataFrames, nested) into a
JSON-serialisable tree in which every array is replaced by a reference into a
dict of arrays.  :func:`decode` rebuilds the value from the type the caller
expects, read from the dataclasses' annotations, so nothing in a stored file
names a type or a function to call: a file can only ever produce data of the
shape its reader asked for, and anything else is a :class:`CodecError`.

An array field says what it holds with an :class:`Array` in its annotation,
or the same two values as plain data (the form the model and experiments use,
which may not import the engine)::

    observed: Annotated[np.ndarray, Array("f", ("n", 2))]  # (n, 2) floats
    visible: Annotated[np.ndarray, "b", ("n",)]  # (n,) bools, the same n: Array("b", ("n",))
    transit: Annotated[np.ndarray, "f", ("rows", "n", 2)] | None  # or None
    image: Annotated[np.ndarray, "u"]  # unsigned integers of any shape

``kind`` is the numpy dtype kinds allowed (``"f"`` float, ``"b"`` bool, ``"iu"``
integers, ``"fiu"`` any real number, ``"U"`` text); ``shape`` is one entry per
dimension, a fixed length (an int) or a name (a str, optionally ``"name+k"``
for a length of that name plus ``k``), or ``None`` for any shape.  Within one
dataclass instance (its fields, and the dicts, lists and tuples in them, but
not the dataclasses nested in it, which have their own) every use of a name
must have the same length.  :func:`decode` checks both and refuses an array
that does not fit, naming the field (``RunResult.triangle.observed``), what
was expected and what was found.  A plain ``np.ndarray`` takes any array.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
import types
import typing
from typing import Annotated, Any

import numpy as np
import pandas as pd


class CodecError(ValueError):
    """Stored data does not have the shape of the type it is read as."""


#: The words for numpy's dtype kinds, in messages.
KINDS = {"b": "bool", "i": "int", "u": "unsigned int", "f": "float", "c": "complex", "U": "text", "S": "bytes",
         "m": "timedelta", "M": "datetime"}
_NAMED = re.compile(r"([A-Za-z_]\w*)(?:\+(\d+))?")


@dataclasses.dataclass(frozen=True)
class Array:
    """What an array field holds, for ``Annotated[np.ndarray, Array(kind, shape)]`` (see the module docstring)."""

    kind: str  # the dtype kinds allowed, e.g. "f", "b", "iu", "fiu", "U"
    shape: tuple[int | str, ...] | None = None  # a length or a name per dimension; None: any shape

    def __post_init__(self) -> None:
        if not isinstance(self.kind, str) or not self.kind or set(self.kind) - set(KINDS):
            raise ValueError(f"Array kind={self.kind!r} is not allowed: expected some of {''.join(KINDS)!r}")
        if self.shape is not None:
            if not isinstance(self.shape, tuple):
                raise ValueError(f"Array shape={self.shape!r} is not allowed: expected a tuple or None")
            for dim in self.shape:
                ok = (isinstance(dim, int) and not isinstance(dim, bool) and dim >= 0) or (
                    isinstance(dim, str) and _NAMED.fullmatch(dim))
                if not ok:
                    raise ValueError(f"Array shape={self.shape!r} is not allowed: {dim!r} is neither a length >= 0 "
                                     "nor a name")

    def describe(self) -> str:
        """E.g. ``a float array of shape (n, 2)``."""
        kinds = " or ".join(KINDS[k] for k in self.kind)
        article = "an" if kinds[0] in "aeiou" else "a"
        if self.shape is None:
            return f"{article} {kinds} array"
        dims = ", ".join(map(str, self.shape)) + ("," if len(self.shape) == 1 else "")
        return f"{article} {kinds} array of shape ({dims})"


def array_spec(metadata: typing.Sequence[Any], path: str = "") -> Array | None:
    """The :class:`Array` that an ``Annotated`` type's metadata gives: an ``Array``, or its kind and (optionally) its
    shape as plain data (``Annotated[np.ndarray, "f", ("n", 2)]``); None if it gives none."""
    given = [m for m in metadata if isinstance(m, Array)]
    if given:
        if len(metadata) > 1:
            raise CodecError(f"{path}: an Array annotation has other metadata too: {list(metadata)}")
        return given[0]
    if not metadata or not isinstance(metadata[0], str):
        return None
    if len(metadata) > 2:
        raise CodecError(f"{path}: an array annotation holds a kind and a shape, not {list(metadata)}")
    try:
        return Array(*metadata)
    except ValueError as error:
        raise CodecError(f"{path}: {error}") from None


def _check_array(array: np.ndarray, spec: Array, path: str, dims: dict[str, tuple[int, str]]) -> None:
    """Refuse ``array`` unless it has the kind and shape of ``spec``; bind the names of its dimensions in ``dims``
    (name -> length and the field that set it)."""
    found = f"found {array.dtype} of shape {array.shape}"
    if array.dtype.kind not in spec.kind:
        raise CodecError(f"{path}: expected {spec.describe()}, {found}")
    if spec.shape is None:
        return
    if array.ndim != len(spec.shape):
        raise CodecError(f"{path}: expected {spec.describe()}, {found} ({array.ndim} dimensions, not "
                         f"{len(spec.shape)})")
    bound: dict[str, tuple[int, str]] = {}
    for axis, (want, got) in enumerate(zip(spec.shape, array.shape, strict=True)):
        if isinstance(want, int):
            if got != want:
                raise CodecError(f"{path}: expected {spec.describe()}, {found} (dimension {axis} is {got}, not {want})")
            continue
        name, offset = _NAMED.fullmatch(want).groups()
        length = got - int(offset or 0)
        if length < 0:
            raise CodecError(f"{path}: expected {spec.describe()}, {found} (dimension {axis} is {got}, below {offset})")
        known = dims.get(name) or bound.get(name)
        if known is None:
            bound[name] = (length, path)
        elif known[0] != length:
            raise CodecError(f"{path}: expected {spec.describe()}, {found} ({name} is {length} here but {known[0]} "
                             f"at {known[1]})")
    dims.update(bound)


def encode(value: Any) -> tuple[Any, dict[str, np.ndarray]]:
    """The JSON tree of ``value`` and the arrays it refers to (named ``a0``, ``a1``, ...)."""
    arrays: dict[str, np.ndarray] = {}
    return _encode(value, arrays), arrays


def _encode(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, np.integer)) and not isinstance(value, np.bool_):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        return value if math.isfinite(value) else {"float": repr(value)}
    if isinstance(value, np.ndarray):
        if value.dtype.hasobject:
            raise CodecError(f"cannot store an array of Python objects (dtype {value.dtype})")
        name = f"a{len(arrays)}"
        arrays[name] = value
        return {"array": name}
    if isinstance(value, pd.DataFrame):
        columns = [str(c) for c in value.columns]
        if len(set(columns)) != len(columns):
            raise CodecError("cannot store a table with repeated column names")
        data = {}
        for column in value.columns:
            series = value[column]
            array = series.to_numpy(dtype=str if _is_text(series) else None)
            data[str(column)] = _encode(np.asarray(array), arrays)
        return {"columns": columns, "data": data}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _encode(getattr(value, f.name), arrays) for f in dataclasses.fields(value) if f.init}
    if isinstance(value, dict):
        if not all(isinstance(k, str) for k in value):
            raise CodecError("cannot store a dict with keys that are not strings")
        return {k: _encode(v, arrays) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_encode(v, arrays) for v in value]
    raise CodecError(f"cannot store a value of type {type(value).__name__}")


def _is_text(series: pd.Series) -> bool:
    return pd.api.types.is_string_dtype(series.dtype) or series.dtype == object


def decode(expected: Any, tree: Any, arrays: typing.Mapping[str, np.ndarray]) -> Any:
    """Rebuild a value of type ``expected`` from :func:`encode`'s tree and arrays, checking every :class:`Array`."""
    root = expected.__name__ if dataclasses.is_dataclass(expected) else "result"
    return _decode(expected, tree, arrays, root, {}, None)


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls, include_extras=True)


def _decode(expected: Any, tree: Any, arrays: typing.Mapping[str, np.ndarray], path: str,
            dims: dict[str, tuple[int, str]], spec: Array | None) -> Any:
    """:func:`decode` at ``path``; ``dims``: the named lengths of the dataclass instance it is in; ``spec``: the
    :class:`Array` an annotation gave an array here."""
    if expected is Any:
        raise CodecError(f"{path}: cannot decode into Any: the expected type must be explicit")
    origin = typing.get_origin(expected)
    if origin is Annotated:
        base, *extras = typing.get_args(expected)
        return _decode(base, tree, arrays, path, dims, array_spec(extras, path) or spec)
    if origin in (typing.Union, types.UnionType):
        options = [t for t in typing.get_args(expected) if t is not type(None)]
        if tree is None and len(options) < len(typing.get_args(expected)):
            return None
        if len(options) != 1:
            raise CodecError(f"{path}: cannot decode the union {expected}")
        return _decode(options[0], tree, arrays, path, dims, spec)
    if spec is not None and expected is not np.ndarray:
        raise CodecError(f"{path}: an Array annotation on {expected}, which is not np.ndarray")
    if expected is type(None):
        _require(tree is None, tree, "None", path)
        return None
    if expected is bool:
        _require(isinstance(tree, bool), tree, "a bool", path)
        return tree
    if expected is int:
        _require(isinstance(tree, int) and not isinstance(tree, bool), tree, "an int", path)
        return tree
    if expected is float:
        if isinstance(tree, dict) and set(tree) == {"float"} and tree["float"] in ("nan", "inf", "-inf"):
            return float(tree["float"])
        _require(isinstance(tree, (int, float)) and not isinstance(tree, bool), tree, "a number", path)
        return float(tree)
    if expected is str:
        _require(isinstance(tree, str), tree, "a string", path)
        return tree
    if expected is np.ndarray:
        _require(isinstance(tree, dict) and set(tree) == {"array"} and isinstance(tree["array"], str)
                 and tree["array"] in arrays, tree, "an array", path)
        array = np.asarray(arrays[tree["array"]])
        if spec is not None:
            _check_array(array, spec, path, dims)
        return array
    if expected is pd.DataFrame:
        _require(isinstance(tree, dict) and set(tree) == {"columns", "data"}, tree, "a table", path)
        columns = tree["columns"]
        _require(isinstance(columns, list) and isinstance(tree["data"], dict) and set(columns) == set(tree["data"]),
                 tree, "a table", path)
        return pd.DataFrame({c: _decode(np.ndarray, tree["data"][c], arrays, f"{path}[{c!r}]", dims, None)
                             for c in columns}, columns=columns)
    if dataclasses.is_dataclass(expected):
        hints = _hints(expected)
        fields = [f for f in dataclasses.fields(expected) if f.init]
        _require(isinstance(tree, dict) and set(tree) == {f.name for f in fields}, tree,
                 f"the fields of {expected.__name__}", path)
        scope: dict[str, tuple[int, str]] = {}  # each instance names its own dimensions
        return expected(**{f.name: _decode(hints[f.name], tree[f.name], arrays, f"{path}.{f.name}", scope, None)
                           for f in fields})
    if origin is dict:
        key_type, value_type = typing.get_args(expected)
        _require(key_type is str and isinstance(tree, dict), tree, "a dict", path)
        return {k: _decode(value_type, v, arrays, f"{path}[{k!r}]", dims, None) for k, v in tree.items()}
    if origin is list:
        (item_type,) = typing.get_args(expected)
        _require(isinstance(tree, list), tree, "a list", path)
        return [_decode(item_type, v, arrays, f"{path}[{i}]", dims, None) for i, v in enumerate(tree)]
    if origin is tuple:
        args = typing.get_args(expected)
        _require(isinstance(tree, list), tree, "a tuple", path)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_decode(args[0], v, arrays, f"{path}[{i}]", dims, None) for i, v in enumerate(tree))
        _require(len(tree) == len(args), tree, f"a tuple of {len(args)}", path)
        return tuple(_decode(t, v, arrays, f"{path}[{i}]", dims, None)
                     for i, (t, v) in enumerate(zip(args, tree, strict=True)))
    raise CodecError(f"{path}: cannot decode into {expected}")


def _require(condition: bool, tree: Any, what: str, path: str) -> None:
    if not condition:
        shown = repr(tree)
        raise CodecError(f"{path}: expected {what}, found {shown[:80]}{'...' if len(shown) > 80 else ''}")
