"""Declared parameters: a dataclass field that knows its unit, reason, source and what it may be, and the checks and
coercions that hold every configuration section to its declaration (as scikit-learn keeps its parameter
validation apart from its estimators).

A section (:class:`Section`) coerces its fields to their annotated types when it is made: integers given for
float fields become floats, lists become tuples, numpy scalars become Python numbers.  So equal configurations
are equal, and hash equally, however their values were written.  Then it checks every field against its type and
its declared range or choices; a bad value gives one line naming the field, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import typing
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Within:
    """A closed or open interval of numbers, as a parameter's allowed range."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False

    def __contains__(self, value: float) -> bool:
        if self.low is not None and (value < self.low or (self.low_open and value == self.low)):
            return False
        return not (self.high is not None and (value > self.high or (self.high_open and value == self.high)))

    def __str__(self) -> str:
        low = "-inf" if self.low is None else _number(self.low)
        high = "inf" if self.high is None else _number(self.high)
        return f"{'(' if self.low_open or self.low is None else '['}{low}, {high}{')' if self.high_open or self.high is None else ']'}"


def _number(x: float) -> str:
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


def between(low: float | None, high: float | None, *, low_open: bool = False, high_open: bool = False) -> Within:
    return Within(low, high, low_open, high_open)


POSITIVE = between(0, None, low_open=True)


def param(default: Any, unit: str, reason: str, source: str = "ours", *, within: Within | None = None,
          choices: tuple | None = None, count: int | None = None, evidence: str | None = None,
          distinct: bool | float = False) -> Any:
    """A dataclass field with its unit, reason, source, allowed values and (for open choices) evidence.

    ``within`` bounds every number (a scalar, or each element of a tuple); ``choices`` lists the allowed values
    (of a scalar, or of each element); ``count`` fixes a tuple's length; ``distinct`` makes a tuple a set of
    values, none repeated (a number: none equal modulo it, as angles modulo 360); ``evidence`` says where the
    report shows what a choice of this field does.
    """
    if isinstance(default, (list, dict)):
        raise TypeError("use tuples for sequence defaults so configs stay hashable")
    metadata = {"unit": unit, "reason": reason, "source": source, "within": within, "choices": choices,
                "count": count, "evidence": evidence, "distinct": distinct}
    return field(default=default, metadata=metadata)


def shown(value: Any) -> str:
    """A value's repr on one line (a numpy array's spans several), cut at 200 characters."""
    text = " ".join(repr(value).split())
    return text if len(text) <= 200 else text[:197] + "..."


def check(condition: bool, name: str, value: Any, allowed: str) -> None:
    if not condition:
        raise ValueError(f"{name}={shown(value)} is not allowed: expected {allowed}")


def repeated(values: tuple, modulo: float | None = None) -> list:
    """The values of a tuple that repeat an earlier one (equal, or equal modulo ``modulo``), in order."""
    seen, out = set(), []
    for value in values:
        key = round(value % modulo, 9) if modulo else value
        if key in seen:
            out.append(value)
        seen.add(key)
    return out


def _kind(annotation: Any, plural: bool = False) -> str:
    """What a value of this annotation is, in words (``plural``: what several of them are)."""
    words = {float: ("a finite number", "finite numbers"), int: ("an integer", "integers"),
             str: ("a string", "strings"), bool: ("true or false", "true or false values")}
    if annotation in words:
        return words[annotation][plural]
    args = typing.get_args(annotation)
    if typing.get_origin(annotation) is tuple:
        items = _kind(args[0], plural=True)
        what = items if len(args) == 2 and args[1] is Ellipsis else f"{len(args)} {items}"
        return f"lists of {what}" if plural else f"a list of {what}"
    return str(annotation)


def _is(value: Any, annotation: Any) -> bool:
    """Whether ``value`` has the annotated type (bools are not numbers; integers are numbers)."""
    if annotation is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if annotation is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if annotation in (str, bool):
        return isinstance(value, annotation)
    if typing.get_origin(annotation) is tuple:
        args = typing.get_args(annotation)
        if not isinstance(value, tuple):
            return False
        if len(args) == 2 and args[1] is Ellipsis:
            return all(_is(v, args[0]) for v in value)
        return len(value) == len(args) and all(_is(v, a) for v, a in zip(value, args, strict=True))
    return True


def _scalars(value: Any) -> list:
    if isinstance(value, tuple):
        return [x for v in value for x in _scalars(v)]
    return [value]


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def check_fields(section: str, obj: Any) -> None:
    """Every field of a configuration section against its annotated type and its declared range or choices."""
    hints = _hints(type(obj))
    for f in dataclasses.fields(obj):
        value, meta, name = getattr(obj, f.name), f.metadata, f"{section}.{f.name}" if section else f.name
        if dataclasses.is_dataclass(value):  # a section of Config: checked by its own validate()
            continue
        within, choices, count = meta.get("within"), meta.get("choices"), meta.get("count")
        distinct = meta.get("distinct")
        kind = _kind(hints[f.name])
        allowed = kind + (f" in {within}" if within else "") + (
            f" among {', '.join(repr(c) for c in choices)}" if choices else "") + (
            f", exactly {count} of them" if count else "")
        check(_is(value, hints[f.name]), name, value, allowed)
        check(count is None or len(value) == count, name, value, allowed)
        if isinstance(value, tuple) and not value:
            check(False, name, value, allowed + ", at least one")
        scalars = _scalars(value)
        check(within is None or all(x in within for x in scalars), name, value, allowed)
        check(choices is None or all(x in choices for x in scalars), name, value, allowed)
        if distinct and isinstance(value, tuple):
            modulo = None if distinct is True else float(distinct)
            again = repeated(value, modulo)
            check(not again, name, value, allowed + f", none repeated (repeated: {', '.join(map(repr, again))}"
                  + (f"; values equal modulo {modulo:g} are the same" if modulo else "") + ")")




def coerce(value: Any, annotation: Any) -> Any:
    """``value`` as its annotation's type where it is a number or a sequence of them written another way (an
    integer for a float, a list for a tuple, a numpy scalar for a Python number); anything else unchanged, for
    :func:`check_fields` to refuse."""
    if isinstance(value, bool) or value is None:
        return value
    if isinstance(value, np.ndarray) and typing.get_origin(annotation) is tuple:
        value = value.tolist()  # an array given for a list: its elements, as Python numbers
    if annotation is float and isinstance(value, numbers.Real):
        return float(value)
    if annotation is int and isinstance(value, numbers.Integral):
        return int(value)
    if annotation is str and isinstance(value, str):
        return str(value)
    if typing.get_origin(annotation) is tuple and isinstance(value, (list, tuple)):
        args = typing.get_args(annotation)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(coerce(v, args[0]) for v in value)
        if len(args) == len(value):
            return tuple(coerce(v, a) for v, a in zip(value, args, strict=True))
        return tuple(value)
    return value


class Section:
    """A frozen dataclass of declared parameters: coerced to their annotations, then checked, when made."""

    #: The section's name in the configuration (``scene``, ``view``, ...), for messages.
    section = ""

    def __post_init__(self) -> None:
        hints = _hints(type(self))
        for f in dataclasses.fields(self):
            if f.name in hints and not dataclasses.is_dataclass(getattr(self, f.name)):
                object.__setattr__(self, f.name, coerce(getattr(self, f.name), hints[f.name]))
        self.validate()

    def validate(self) -> None:
        check_fields(self.section, self)


def allowed(owner: type, f: dataclasses.Field) -> str:
    """What a field may be, in words (its type, range, choices and count)."""
    meta, kind = f.metadata, _kind(_hints(owner)[f.name])
    parts = [kind]
    if meta.get("within"):
        parts.append(f"in {meta['within']}")
    if meta.get("choices"):
        parts.append("among " + ", ".join(repr(c) for c in meta["choices"]))
    if meta.get("count"):
        parts.append(f"exactly {meta['count']}")
    if meta.get("distinct"):
        distinct = meta["distinct"]
        parts.append("none repeated" if distinct is True else f"none equal modulo {float(distinct):g}")
    return " ".join(parts)
