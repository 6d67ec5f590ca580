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
