"""Typed results to plain data and back, without pickle: a JSON tree plus named numpy arrays.

:func:`encode` turns a result (dataclasses, dicts, lists, tuples, numbers,
strings, ``None``, numpy arrays and pandas DataFrames, nested) into a
JSON-serialisable tree in which every array is replaced by a reference into a
dict of arrays.  :func:`decode` rebuilds the value from the type the caller
expects, read from the dataclasses' annotations, so nothing in a stored file
names a type or a function to call: a file can only ever produce data of the
shape its reader asked for, and anything else is a :class:`CodecError`.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any

import numpy as np
import pandas as pd


class CodecError(ValueError):
    """Stored data does not have the shape of the type it is read as."""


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
    """Rebuild a value of type ``expected`` from :func:`encode`'s tree and arrays."""
    if expected is Any:
        raise CodecError("cannot decode into Any: the expected type must be explicit")
    origin = typing.get_origin(expected)
    if origin in (typing.Union, types.UnionType):
        options = [t for t in typing.get_args(expected) if t is not type(None)]
        if tree is None and len(options) < len(typing.get_args(expected)):
            return None
        if len(options) != 1:
            raise CodecError(f"cannot decode the union {expected}")
        return decode(options[0], tree, arrays)
    if expected is type(None):
        _require(tree is None, tree, "None")
        return None
    if expected is bool:
        _require(isinstance(tree, bool), tree, "a bool")
        return tree
    if expected is int:
        _require(isinstance(tree, int) and not isinstance(tree, bool), tree, "an int")
        return tree
    if expected is float:
        if isinstance(tree, dict) and set(tree) == {"float"} and tree["float"] in ("nan", "inf", "-inf"):
            return float(tree["float"])
        _require(isinstance(tree, (int, float)) and not isinstance(tree, bool), tree, "a number")
        return float(tree)
    if expected is str:
        _require(isinstance(tree, str), tree, "a string")
        return tree
    if expected is np.ndarray:
        _require(isinstance(tree, dict) and set(tree) == {"array"} and tree["array"] in arrays, tree, "an array")
        return np.asarray(arrays[tree["array"]])
    if expected is pd.DataFrame:
        _require(isinstance(tree, dict) and set(tree) == {"columns", "data"}, tree, "a table")
        columns = tree["columns"]
        _require(isinstance(columns, list) and set(columns) == set(tree["data"]), tree, "a table")
        return pd.DataFrame({c: decode(np.ndarray, tree["data"][c], arrays) for c in columns}, columns=columns)
    if dataclasses.is_dataclass(expected):
        hints = typing.get_type_hints(expected)
        fields = [f for f in dataclasses.fields(expected) if f.init]
        _require(isinstance(tree, dict) and set(tree) == {f.name for f in fields}, tree,
                 f"the fields of {expected.__name__}")
        return expected(**{f.name: decode(hints[f.name], tree[f.name], arrays) for f in fields})
    if origin is dict:
        key_type, value_type = typing.get_args(expected)
        _require(key_type is str and isinstance(tree, dict), tree, "a dict")
        return {k: decode(value_type, v, arrays) for k, v in tree.items()}
    if origin is list:
        (item_type,) = typing.get_args(expected)
        _require(isinstance(tree, list), tree, "a list")
        return [decode(item_type, v, arrays) for v in tree]
    if origin is tuple:
        args = typing.get_args(expected)
        _require(isinstance(tree, list), tree, "a tuple")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(decode(args[0], v, arrays) for v in tree)
        _require(len(tree) == len(args), tree, f"a tuple of {len(args)}")
        return tuple(decode(t, v, arrays) for t, v in zip(args, tree, strict=True))
    raise CodecError(f"cannot decode into {expected}")


def _require(condition: bool, tree: Any, what: str) -> None:
    if not condition:
        shown = repr(tree)
        raise CodecError(f"expected {what}, found {shown[:80]}{'...' if len(shown) > 80 else ''}")
