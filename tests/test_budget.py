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
def pipeline(tmp_path_factory):
    return Pipeline(tiny_config(), STAGES, Cache(tmp_path_factory.mktemp("cache")))


def test_the_search_from_the_learned_t_never_ends_above_where_it_started(pipeline):
    budgets = pipeline.result("budgets")
    seen = [budget for _, budget in budgets.values() if budget.seen]
    assert seen
    for budget in seen:
        assert budget.from_learned.end.j <= budget.from_learned.j_start + 1e-15
        assert budget.from_learned.start == "learned" and budget.from_learned.j_start == budget.j_learned
        assert budget.from_region.end.j <= budget.from_region.j_start + 1e-15
        assert budget.segment_j[0, 0] == pytest.approx(budget.j_learned)  # the segments start at the learned T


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
