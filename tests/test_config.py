import dataclasses
import json

import pytest

from replication.config import Config, config_hash, describe


def test_defaults_follow_the_paper_where_it_is_explicit():
    c = Config()
    assert c.value.grid == 30
    assert c.view.beta == 0.01
    assert len(c.scene.object_names) == 3
    assert c.scene.observer_scale == pytest.approx(2 / 3)


def test_json_round_trip_keeps_the_hash():
    c = Config.quick_config(seed=3)
    again = Config.from_dict(json.loads(c.to_json()))
    assert again == c
    assert config_hash(again) == config_hash(c)


def test_hash_changes_with_any_parameter():
    base = Config()
    assert config_hash(base) != config_hash(base.replace(view={"beta": 0.003}))
    assert config_hash(base) != config_hash(base.replace(seed=1))
    assert config_hash(base) == config_hash(Config())


def test_quick_changes_counts_only():
    full, quick = Config(), Config.quick_config()
    assert quick.quick and not full.quick
    assert quick.scene == full.scene and quick.value == full.value
    assert dataclasses.replace(quick.view, demos=full.view.demos, eval_every=full.view.eval_every) == full.view


def test_every_parameter_is_documented():
    for row in describe(Config()):
        assert row["unit"] and row["reason"], row["name"]


@pytest.mark.parametrize(("section", "change", "name"), [
    ("value", {"gamma": 1.0}, "value.gamma"),
    ("value", {"gamma": 0.0}, "value.gamma"),
    ("value", {"alpha": 0.0}, "value.alpha"),
    ("value", {"alpha": 1.5}, "value.alpha"),
    ("value", {"grid": 1}, "value.grid"),
    ("scene", {"observer_scale": 0.0}, "scene.observer_scale"),
    ("view", {"reward": "maybe"}, "view.reward"),
    ("perception", {"mode": "x-ray"}, "perception.mode"),
])
def test_bad_values_name_the_parameter(section, change, name):
    with pytest.raises(ValueError, match=name.replace(".", r"\.")):
        Config().replace(**{section: change})


def test_unknown_keys_are_rejected():
    with pytest.raises(ValueError, match="unknown"):
        Config.from_dict({"view": {"betta": 0.1}})


def test_a_file_and_a_change_store_numbers_in_one_form():
    """-0.0 and 0, numpy numbers and lists: stored as the field's Python type, hashed as one configuration."""
    import numpy as np

    written = Config.from_dict({"perception": {"noise_cells": -0.0}, "evaluation": {"angles": np.array([0, 15])},
                                "view": {"beta": np.float64(0.01)}, "seed": np.int64(0)})
    assert written == Config().replace(evaluation={"angles": (0.0, 15.0)})
    assert str(written.perception.noise_cells) == "0.0" and type(written.evaluation.angles[1]) is float
    assert config_hash(written) == config_hash(Config().replace(evaluation={"angles": (0, 15)}))


@pytest.mark.parametrize(("section", "change", "says"), [
    ("view", {"beta": float("nan")}, "view.beta=nan is not allowed: expected a finite number in (0, 1] (not NaN)"),
    ("view", {"beta": True}, "(true and false are not numbers)"),
    ("value", {"grid": 10**400}, "value.grid=1000"),
    ("perception", {"noise_cells": 2**53 + 1}, "(an integer too large to be exact as a float)"),
    ("view", {"reward": "observed\x00"}, "view.reward='observed\\x00' is not allowed"),
    ("scene", {"palm": "equal\n"}, "(a string with no NUL, line break or other control character)"),
    ("evaluation", {"noise_levels": [[1.0]]}, "(a flat list, not nested lists)"),
])
def test_a_value_with_no_canonical_form_names_the_field_and_why(section, change, says):
    with pytest.raises(ValueError) as info:
        Config().replace(**{section: change})
    message = str(info.value)
    assert message.startswith(f"{section}.{next(iter(change))}=") and "\n" not in message and says in message, message
