"""Every ``--set SECTION.FIELD=VALUE`` value, however written, is refused in one line naming the field whole or
stored in its one canonical form, whose hash is the same however the value was written (issue 19: numbers
however they are written).

The values are what the command line passes: Python objects as ``json.loads`` gives them, the same objects'
JSON text read back by the command line's own parser (``replication.cli._setting``), raw text that is not JSON,
and numpy numbers and arrays as a caller of ``Config.replace`` may give them.  The scene's geometry
(``replication.sim.geometry.check_scene``) is not checked here: it is tested in ``tests/test_geometry.py``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import typing

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from replication.cli import _setting
from replication.config import SECTIONS, Config, config_hash

BASE = Config()


class Field(typing.NamedTuple):
    """One configurable field: its section, name, annotation and declared metadata."""

    section: str
    name: str
    annotation: typing.Any
    meta: typing.Any

    def __repr__(self) -> str:
        return f"{self.section}.{self.name}"


#: Every configurable field of every section of the configuration.
FIELDS = [Field(section, f.name, typing.get_type_hints(cls)[f.name], f.metadata)
          for section, cls in SECTIONS.items() for f in dataclasses.fields(cls)]
FIELD_NAMES = {repr(f) for f in FIELDS}

HUGE = st.one_of(st.integers(2**53 + 1, 10**400), st.integers(-(10**400), -(2**53) - 1),
                 st.sampled_from([10**400, -(10**400), 2**53 + 1, 2**63, 10**20]))
NASTY_TEXT = st.text(alphabet=st.sampled_from(["a", "b", " ", "\x00", "\n", "\r", "\t", "\u2028", "\x85", "é"]),
                     max_size=6)
NUMBER = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6), HUGE,
                   st.sampled_from([math.nan, math.inf, -math.inf, -0.0, 0.0, 0, 1, 1.0]))
#: Values of every class, for any field: NaN, infinities, zeros of both signs, huge integers, bools, floats,
#: integers, strings with NUL or line breaks, nested lists, lists of numbers, None.
ANY = st.one_of(
    NUMBER, st.booleans(), st.none(), NASTY_TEXT, st.text(max_size=8),
    st.lists(st.one_of(NUMBER, st.booleans()), max_size=4),
    st.lists(st.lists(st.one_of(NUMBER, st.just(-0.0)), max_size=3), max_size=3),
    st.lists(st.one_of(NASTY_TEXT, st.sampled_from(["pixels", "normalised", "red", "green", "blue"])), max_size=3),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=2))


def _scalar(annotation, meta) -> st.SearchStrategy:
    """Values of one element that may well be allowed: in the declared range, among the choices, zeros of both
    signs and integers for floats, numpy numbers."""
    within, choices = meta.get("within"), meta.get("choices")
    if choices:
        return st.sampled_from(choices)
    low = within.low if within and within.low is not None else -1e6
    high = within.high if within and within.high is not None else 1e6
    ints = st.integers(math.ceil(low), math.floor(high)) if math.ceil(low) <= math.floor(high) else st.nothing()
    if annotation is int:
        return st.one_of(ints, ints.map(np.int64))
    edges = [x for x in (low, high, 0.0, -0.0) if low <= x <= high]
    return st.one_of(st.floats(low, high), ints, st.sampled_from(edges), st.floats(low, high).map(np.float64),
                     ints.map(np.int32))


def _near(annotation, meta, default) -> st.SearchStrategy:
    """Values of a field that may well be allowed, in the shapes a caller writes them (lists, tuples, arrays)."""
    if typing.get_origin(annotation) is not tuple:
        return _scalar(annotation, meta)
    args = typing.get_args(annotation)
    if typing.get_origin(args[0]) is tuple:  # the objects' positions: today's, written another way
        zeroed = [[-0.0 if k == 0 and x == -0.03 else x for k, x in enumerate(p)] for p in default]
        return st.sampled_from([default, [list(p) for p in default], np.array(default), zeroed,
                                [[np.float64(x) for x in p] for p in default]])
    if len(args) == 2 and args[1] is Ellipsis:
        items = st.lists(_scalar(args[0], meta), min_size=1, max_size=4,
                         unique_by=lambda x: x if isinstance(x, str) else round(float(x), 6))
    else:
        items = st.tuples(*[_scalar(a, meta) for a in args]).map(list)
    return st.one_of(items, st.just(default), st.just(list(default)), items.map(tuple))


def _values(field) -> st.SearchStrategy:
    section, name, annotation, meta = field
    default = getattr(getattr(BASE, section), name)
    near = _near(annotation, meta, default)  # two in three may well be allowed (one_of would flatten the branches)
    return st.tuples(st.just(field), st.integers(0, 2).flatmap(lambda k: near if k else ANY))


SETTINGS = st.sampled_from(FIELDS).flatmap(_values)


def _canonical(value, annotation):
    """The one form the configuration must store ``value`` in (written here again, apart from the package's)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    if typing.get_origin(annotation) is tuple:
        args = typing.get_args(annotation)
        kinds = [args[0]] * len(value) if args[-1] is Ellipsis else list(args)
        return tuple(_canonical(v, a) for v, a in zip(value, kinds, strict=True))
    if annotation is float:
        return 0.0 if value == 0 else float(value)
    return int(value) if annotation is int else value


def _same(a, b) -> bool:
    """Equal, of the same types all the way down, and zeros of the same sign."""
    if type(a) is not type(b):
        return False
    if isinstance(a, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float):
        return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)
    return a == b


def _leaves(tree):
    if isinstance(tree, dict):
        for value in tree.values():
            yield from _leaves(value)
    elif isinstance(tree, (list, tuple)):
        for value in tree:
            yield from _leaves(value)
    else:
        yield tree


def _outcome(field, value) -> str:
    """``value`` set as the command line sets it: refused in one line naming the field, or stored in its canonical
    form with that form's hash.  Gives "refused" or the configuration's hash."""
    section, name, annotation, _ = field
    whole = f"{section}.{name}"
    try:
        config = BASE.replace(**{section: {name: value}})
    except ValueError as error:
        message = str(error)
        assert len(message.splitlines()) == 1 and "\n" not in message and "\r" not in message, message
        assert re.match(r"[a-z_]+\.[a-z_]+=", message) and message.split("=")[0] in FIELD_NAMES, message
        assert re.search(rf"(?<![\w.]){re.escape(whole)}(?![\w])", message), (whole, message)
        assert "expected" in message, message
        return "refused"
    stored = getattr(getattr(config, section), name)
    expected = _canonical(value, annotation)
    assert _same(stored, expected), (whole, value, stored, expected)
    for leaf in _leaves(config.to_dict()):
        assert type(leaf) in (int, float, str, bool), (whole, leaf)
        assert not (isinstance(leaf, float) and (leaf == 0 and math.copysign(1.0, leaf) < 0 or not math.isfinite(leaf)))
    again = Config.from_dict(json.loads(config.to_json()))
    assert again == config and config_hash(again) == config_hash(config)
    assert config_hash(BASE.replace(**{section: {name: expected}})) == config_hash(config)
    return config_hash(config)


@settings(max_examples=1000, deadline=None)
@given(SETTINGS)
def test_a_set_value_is_refused_in_one_line_or_canonical_however_written(setting):
    field, value = setting
    outcome = _outcome(field, value)
    try:
        text = json.dumps(value)
    except (TypeError, ValueError):  # numpy values, and integers too long to write: no JSON text to pass
        return
    section, name, _, _ = field
    parsed_section, parsed_name, parsed = _setting(f"{section}.{name}={text}")
    assert (parsed_section, parsed_name) == (section, name)
    assert _outcome(field, parsed) == outcome  # the command line's text gives the same configuration, or a refusal


@settings(max_examples=500, deadline=None)
@given(st.sampled_from(FIELDS), st.one_of(st.text(max_size=12), NASTY_TEXT,
                                          st.sampled_from(["NaN", "-Infinity", "Infinity", "-0.0", "-0", "1e400",
                                                           "1" + "0" * 400, "1" + "0" * 5000, "[1, [2]]", "true",
                                                           "null", "0.5", "[0.5, 2]", "[-0.0, 15]", "observed"])))
def test_raw_set_text_is_refused_in_one_line_or_canonical(field, text):
    section, name, _, _ = field
    _, _, value = _setting(f"{section}.{name}={text}")
    _outcome(field, value)


#: (the setting as typed, what the one line must say after the field): class clear.
REFUSED = [
    ("view.beta=NaN", "not NaN"), ("view.beta=Infinity", "not infinity"), ("view.beta=-Infinity", "not infinity"),
    ("view.beta=true", "true and false are not numbers"), ("value.grid=true", "true and false are not numbers"),
    ("perception.noise_cells=" + "1" + "0" * 400, "too large to be exact"),
    ("evaluation.seeds=" + "1" + "0" * 400, "an integer in [1, 1000]"),
    ("view.reward=\"obs\\u0000erved\"", "no NUL, line break"), ("view.reward=a\nb", "no NUL, line break"),
    ("evaluation.angles=[[0, 15]]", "a flat list, not nested lists"), ("view.beta=[0.01]", "one value, not a list"),
    ("evaluation.angles=[0, NaN]", "not NaN"), ("mechanism.seeds=[100, true]", "true and false are not numbers"),
    ("scene.object_names=[\"red\", \"gr\\neen\", \"blue\"]", "no NUL, line break"),
    ("evaluation.parallel_back=null", "a finite number"),
]


@pytest.mark.parametrize(("setting", "why"), REFUSED, ids=[s[:40] for s, _ in REFUSED])
def test_a_value_with_no_canonical_form_is_refused_in_one_line(setting, why):
    section, name, value = _setting(setting)
    with pytest.raises(ValueError) as info:
        BASE.replace(**{section: {name: value}})
    message = str(info.value)
    assert message.startswith(f"{section}.{name}=") and "\n" not in message and why in message, message


def test_a_huge_integer_given_from_python_is_refused_in_one_line():
    """Beyond the 4300 digits ``repr`` writes: the one line still names the field."""
    for change in ({"value": {"grid": 10**5000}}, {"view": {"beta": -(10**5000)}}, {"seed": 10**5000}):
        with pytest.raises(ValueError) as info:
            BASE.replace(**change)
        message = str(info.value)
        name = next(iter(change)) if "seed" in change else f"{next(iter(change))}.{next(iter(*change.values()))}"
        assert message.startswith(f"{name}=") and "\n" not in message and "expected" in message, message


@pytest.mark.parametrize(("written", "stored"), [
    ("perception.noise_cells=-0.0", "perception.noise_cells=0.0"),
    ("perception.noise_cells=0", "perception.noise_cells=0.0"),
    ("evaluation.parallel_right=[-0.0, 0.15]", "evaluation.parallel_right=[0.0, 0.15]"),
    ("evaluation.angles=[0, 15, -0.0e0]", None),  # 0 and -0.0 are one angle: refused as repeated
    ("scene.object_xy=[[-0.03, -0.46], [0.06, -0.41], [0.16, -0.47]]", None),
    ("evaluation.area_ratio_range=[0.5, 2]", "evaluation.area_ratio_range=[0.5, 2.0]"),
])
def test_equal_values_written_differently_hash_equally(written, stored):
    """Class: correct.  ``-0.0`` and ``0.0``, ``1`` and ``1.0``: one configuration, one hash."""
    section, name, value = _setting(written)
    if stored is None and "angles" in written:
        with pytest.raises(ValueError, match=r"evaluation\.angles=.*repeated"):
            BASE.replace(**{section: {name: value}})
        return
    a = BASE.replace(**{section: {name: value}})
    b = BASE.replace(**{section: {name: _setting(stored)[2]}}) if stored else BASE
    assert a == b and a.to_dict() == b.to_dict() and config_hash(a) == config_hash(b)
    assert math.copysign(1.0, a.perception.noise_cells) == math.copysign(1.0, a.evaluation.parallel_right[0]) == 1.0
    assert not re.search(r"-0\.0(?![0-9])", a.to_json())


def test_numpy_values_hash_as_their_python_numbers():
    a = BASE.replace(perception={"noise_cells": np.float64(-0.0)}, evaluation={"angles": np.array([0, 15])},
                     view={"beta": np.float32(0.5)})
    b = BASE.replace(perception={"noise_cells": 0.0}, evaluation={"angles": (0.0, 15.0)},
                     view={"beta": float(np.float32(0.5))})
    assert a == b and config_hash(a) == config_hash(b)
