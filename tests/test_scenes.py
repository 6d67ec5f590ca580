"""The scene study's rules (replication.experiments.scenes, replication.studies.scenes): its layouts, and what it
states per scene, on small hand-made tables."""

import dataclasses

import numpy as np
import pandas as pd
import pytest

from replication.config import Config
from replication.experiments import scenes
from replication.sim.geometry import check_objects
from replication.studies.scenes import _scene_rows


def test_the_layouts_are_within_both_robots_reach_and_the_spread_is_the_widest():
    """Each layout passes the geometry's own reach check; the drawn ones are apart and at least as large as today's;
    the widest spread fits, and the next factor up fits with no shift tried."""
    config = Config()
    found = scenes.layouts(config)
    today = np.asarray(config.scene.object_xy)
    assert list(found)[0] == "today's" and len(found) == 2 + config.evaluation.scene_layouts
    for name, xy in found.items():
        check_objects(dataclasses.replace(config.scene, object_xy=xy))
        if name.startswith("drawn"):
            assert scenes.triangle_area(xy) >= scenes.triangle_area(today)
            points = np.asarray(xy)
            assert min(np.linalg.norm(points[i] - points[j]) for i, j in ((0, 1), (1, 2), (0, 2))) >= \
                4 * config.scene.object_radius
    spread, shift, xy = scenes.widest_spread(config)
    assert spread > 1.0 and np.allclose(np.asarray(xy) - np.mean(xy, axis=0), spread * (today - today.mean(0)),
                                        atol=1e-3)
    centre = today.mean(axis=0)
    wider = round(spread + 0.01, 2)
    assert not any(scenes._fits(config, centre + np.asarray(s) + wider * (today - centre))
                   for s in np.array(np.meshgrid(scenes.SHIFTS, scenes.SHIFTS)).reshape(2, -1).T)
    assert scenes.layouts(config) == found  # seeded: the same every time


def _summary(td, identity, ratio):
    """A scene summary: the TD method's and the identity's median error and the TD area ratio, by angle."""
    rows = []
    for angle in (0.0, 30.0, 45.0, 90.0, 135.0):
        for method, error in (("td", td(angle)), ("identity", identity), ("region_affine", 0.5)):
            rows.append({"reading": "s", "series": "rotation", "back_m": 0.0, "right_m": 0.0, "angle_deg": angle,
                         "method": method, "median_rms_cells": error, "success_rate": 0.0,
                         "median_area_ratio": ratio(angle) if method == "td" else 1.0})
    return pd.DataFrame(rows)


@pytest.mark.parametrize("td, ratio, trap, flat", [
    (lambda a: 4.0 if a in (30.0, 45.0) else 1.0, lambda a: 0.1 if a >= 90 else 1.0, True, True),
    (lambda a: 4.0 if a == 30.0 else 1.0, lambda a: 0.1 if a >= 90 else 1.0, False, True),
    (lambda a: 1.0, lambda a: 0.1 if a == 90 else 1.0, False, False)])
def test_the_trap_and_the_flattening_persist_only_where_their_rules_say(td, ratio, trap, flat):
    config = Config()
    budgets = pd.DataFrame({"reading": ["s"], "rms_cells": [0.4], "area_ratio": [0.6]})
    rows = _scene_rows(config, {"s": config}, _summary(td, 3.0, ratio), budgets, {"s": 2.0})
    assert (bool(rows.trap_persists[0]), bool(rows.flattening_persists[0])) == (trap, flat)
    assert rows.minimiser_median_rms_cells[0] == 0.4 and rows.d_cells[0] == 2.0
