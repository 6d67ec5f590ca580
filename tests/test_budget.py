"""The error budget of decision 20 and the traps, on the tests' tiny configuration."""

import numpy as np
import pandas as pd
import pytest
from helpers import tiny_config

from replication.engine.cache import Cache
from replication.engine.pipeline import Pipeline
from replication.studies import STAGES
from replication.studies.budget import BUDGET_PARTS, BUDGET_READINGS, BUDGET_SEARCHES


@pytest.fixture(scope="module")
def pipeline(shared_cache_dir):
    return Pipeline(tiny_config(), STAGES, Cache(shared_cache_dir))


def test_the_search_from_the_learned_t_never_ends_above_where_it_started(pipeline):
    budgets = pipeline.result("budgets")
    seen = [budget for _, budget in budgets.values() if budget.seen]
    assert seen
    for budget in seen:
        assert budget.from_learned.end.j <= budget.from_learned.j_start + 1e-15
        assert budget.from_learned.start == "learned" and budget.from_learned.j_start == budget.j_learned
        assert budget.from_region.end.j <= budget.from_region.j_start + 1e-15
        assert budget.segment_j[0, 0] == pytest.approx(budget.j_learned)  # the segments start at the learned T


def test_the_budgets_j_is_the_compiled_objective_and_the_reference(pipeline):
    """J at the learned T, its segments and the searches' ends come from one compiled evaluation of J over the run's
    set (Objective), equal within a relative 1e-12 to the numpy reference, and recomputed bit for bit."""
    from replication.engine.pipeline import Call
    from replication.experiments import mechanism
    from replication.experiments.sweeps import readings
    from replication.model.objective import objective_reference

    (reading, _, placement, seed), (run, budget) = next((key, item) for key, item in pipeline.result("budgets").items()
                                                         if item[1].seen)
    config = readings(pipeline.config)[reading]
    values = pipeline.compute([Call("values", config)], "check")[0]
    demos = pipeline.compute([Call("demonstrations", config, seed)], "check")[0]
    at = mechanism._Setting(config, values, demos, placement, "abs")
    assert at.j.one(np.asarray(run.phi_px, float)) == budget.j_learned
    for end in (budget.from_learned.end, budget.from_region.end):
        assert at.j.one(end.phi_px) == end.j
        assert end.j == pytest.approx(objective_reference(at.landscape, at.frames, end.phi_px, config.view.reward),
                                      rel=1e-12, abs=0)
    again = mechanism.error_budget(config, values, demos, run, mechanism.BudgetSpec(placement, seed))
    np.testing.assert_array_equal(again.segment_j, budget.segment_j)
    np.testing.assert_array_equal(again.from_learned.end.phi_px, budget.from_learned.end.phi_px)
    assert again.from_region.evaluations == budget.from_region.evaluations


def test_the_budget_is_computed_for_every_placement_and_its_order_is_measured(pipeline):
    tables = pipeline.result("budget-tables")
    sweep = pipeline.result("sweep")
    assert len(tables.summary) == len(BUDGET_READINGS) * len(sweep.placements)
    assert set(tables.runs.part) == {*BUDGET_PARTS, *BUDGET_SEARCHES}
    for row in tables.summary.itertuples():
        values = {part: getattr(row, f"{part}_rms_cells") for part in BUDGET_PARTS}
        if all(np.isfinite(list(values.values()))):
            assert row.order == " < ".join(sorted(values, key=values.get))
            steps = [getattr(row, f"step_{part}") for part in BUDGET_PARTS]
            assert sum(steps) == pytest.approx(values["learned"])
            assert row.dominant == list(BUDGET_PARTS)[int(np.argmax(steps))]
    runs = tables.runs.pivot_table(index=["reading", "series", "right_m", "angle_deg", "seed"], columns="part",
                                   values="j")
    best = runs[list(BUDGET_SEARCHES)].min(axis=1)
    pd.testing.assert_series_equal(runs.minimiser, best, check_names=False)


def test_the_convergence_study_ends_where_its_runs_end(pipeline):
    """Each run's last checkpoint is its final triangle error; the study covers the claimed placements only."""
    from replication.engine.pipeline import Call
    from replication.experiments.results import RunSpec
    from replication.sim.geometry import Placement

    config = pipeline.config
    table = pipeline.result("convergence")
    e = config.evaluation
    assert set(table.beta) == set(e.convergence_betas)
    last = table.sort_values("demos").groupby(["series", "right_m", "angle_deg", "back_m", "beta", "seed"]).tail(1)
    for row in last.itertuples():
        run_config = config.replace(view={"demos": e.convergence_demos, "eval_every": e.convergence_every,
                                          "beta": row.beta})
        spec = RunSpec(Placement(row.angle_deg, row.back_m, row.right_m), row.seed)
        run = pipeline.compute([Call("view-run", run_config, spec)], "check")[0]
        assert row.rms_cells == run.scores["td"].rms_cells
    assert not ((table.series == "rotation") & (table.angle_deg == 0)).any()  # the control is no claim


def test_a_cross_seen_in_full_is_not_put_down_to_visibility():
    """Where the footnote-3 view watches the whole triangle in every seed and learning ends worse than the
    identity, the findings name the budget's largest step there, not visibility; a placement not watched whole,
    one where learning beats the identity, or one where the TD method succeeds (here a control-like placement
    whose identity is exact) is not listed (hand-made tables)."""
    from replication.studies.budget import in_view_failures

    keys = {"series": "parallel", "back_m": 0.1, "angle_deg": 0.0}
    visible = pd.DataFrame([{"reading": "footnote-3 view", **keys, "right_m": r, "seeds": 10, "triangle_whole": w}
                            for r, w in ((0.2, 10), (0.25, 10), (0.3, 10), (0.4, 7))])
    sweep = pd.DataFrame([{"reading": "footnote-3 view", **keys, "right_m": r, "method": m, "median_rms_cells": e,
                           "success_rate": rate if m == "td" else 0.0}
                          for r, td, ident, rate in ((0.2, 0.3, 0.0, 1.0), (0.25, 10.8, 9.0, 0.0), (0.3, 2.0, 9.5, 0.0),
                                                     (0.4, 14.6, 10.0, 0.0))
                          for m, e in (("td", td), ("identity", ident))])
    budget = pd.DataFrame([{"reading": "footnote-3 view", **keys, "right_m": r, "dominant": "learned",
                            "trapped_seeds": 6, "seeds": 10} for r in (0.2, 0.25, 0.3, 0.4)])
    found = in_view_failures(visible, sweep, budget)
    assert [(p.where, p.learned_rms, p.identity_rms, p.cause, p.trapped) for p in found] == [
        ("0.25 m", 10.8, 9.0, "the learning's gap", 6)]
