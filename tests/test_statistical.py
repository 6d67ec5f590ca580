"""The statistical level of verification (replication.archive.statistical) and the multiverse
(replication.experiments.multiverse): the rule on made-up tables, the two tests of the level on real builds (a run
moved by one ulp; a run on another block of seeds), and a small multiverse against the ordinary runs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import tiny_config

from replication.archive.statistical import (
    ATOL,
    RTOL,
    compare_claims,
    interval_columns,
    judge_table,
    verify_statistically,
)
from replication.archive.store import archive_dir
from replication.archive.verify import verification_from_json, verify
from replication.config import Config, config_hash, experiment_hash


def _summary(rate, lo, hi, median=1.0):
    return pd.DataFrame({"reading": ["default"], "series": ["parallel"], "right_m": [0.15], "method": ["td"],
                         "seeds": [10], "successes": [int(10 * rate)], "success_rate": [rate], "success_lo": [lo],
                         "success_hi": [hi], "median_rms_cells": [median], "median_lo": [median - 0.1],
                         "median_hi": [median + 0.1]})


def test_interval_columns_pair_each_statistic_with_its_bounds():
    columns = _summary(0.5, 0.2, 0.8).columns
    assert interval_columns(columns) == {"success_rate": ("success_lo", "success_hi"),
                                         "median_rms_cells": ("median_lo", "median_hi")}
    assert interval_columns(["accuracy", "accuracy_lo", "accuracy_hi", "x"]) == {"accuracy": ("accuracy_lo",
                                                                                               "accuracy_hi")}
    # a rate over episodes with a seed-clustered interval is judged by that one (decision 26)
    clustered = [*columns, "success_cluster_lo", "success_cluster_hi"]
    assert interval_columns(clustered)["success_rate"] == ("success_cluster_lo", "success_cluster_hi")


@pytest.mark.parametrize(("found", "status", "places"), [
    (_summary(0.6, 0.3, 0.9), "statistically equal", (2, 0, 0)),  # inside
    (_summary(0.85, 0.6, 1.0, 1.05), "statistically equal", (1, 1, 0)),  # 0.85 outside [0.2, 0.8], intervals overlap
    (_summary(1.0, 0.9, 1.0, 3.0), "differs", (0, 0, 2)),  # neither
])
def test_each_statistic_is_inside_overlapping_or_outside(found, status, places):
    judged = judge_table("t.csv", _summary(0.5, 0.2, 0.8), found, None)
    assert judged.status == status
    assert (judged.inside, judged.overlapping, len(judged.outside)) == places
    if judged.outside:
        assert "success_rate at reading=default" in judged.line("cpu") and "DIFFERS on cpu" in judged.line("cpu")


def test_a_deterministic_statistic_is_equal_within_rounding_or_outside():
    """A zero-width archived interval (a baseline, the same for every seed) is compared within rounding: the
    16th-digit difference two CPUs' unpinned arithmetic make is not "outside", a real one is."""
    archived = _summary(0.0, 0.0, 0.0, 2.443102811451377).assign(median_lo=2.443102811451377,
                                                                 median_hi=2.443102811451377)
    rounded = archived.assign(median_rms_cells=2.4431028114513773, median_lo=2.4431028114513773,
                              median_hi=2.4431028114513773)
    judged = judge_table("t.csv", archived, rounded, None)
    assert judged.status == "statistically equal" and judged.rounding == 2 and not judged.outside
    assert "equal within rounding" in judged.line("cpu")
    tiny = archived.assign(median_rms_cells=3.5e-15, median_lo=3.5e-15, median_hi=3.5e-15)
    assert judge_table("t.csv", tiny, tiny.assign(median_rms_cells=4.2e-15), None).rounding == 2  # within ATOL
    moved = rounded.assign(median_rms_cells=2.443102811451377 * (1 + 100 * RTOL) + ATOL)
    judged = judge_table("t.csv", archived, moved, None)
    assert judged.status == "differs" and [o.statistic for o in judged.outside] == ["median_rms_cells"]


def test_a_row_that_is_another_placement_differs_and_a_table_without_intervals_is_not_judged():
    moved = _summary(0.5, 0.2, 0.8).assign(right_m=0.2)
    assert judge_table("t.csv", _summary(0.5, 0.2, 0.8), moved, None).problem.startswith("key right_m differs")
    plain = pd.DataFrame({"x": [1.0]})
    assert judge_table("t.csv", plain, plain.assign(x=2.0), None).status == "not judged"
    assert judge_table("t.csv", plain, plain, "bitwise equal").status == "bitwise equal"
    assert judge_table("t.csv", plain, plain, "equal within rounding").status == "equal within rounding"


def _answers(changes: dict | None = None) -> pd.DataFrame:
    rows = [{"key": "parallel", "reading": "default", "question": q, "verdict": "reproduced", "passed": 2,
             "placements": 2, "margin": 3, "margin_unit": "seeds", "other_share": 0.0, "decided": True}
            for q in ("geometric", "imitation")]
    table = pd.DataFrame(rows)
    for (question, column), value in (changes or {}).items():
        table.loc[table.question == question, column] = value
    return table


def test_a_decided_answer_that_changes_fails_and_an_undecided_one_is_only_named(tmp_path):
    """Decision 26: an answer that differs counts as changed only where both sides decided it."""
    compared, undecided, changes = compare_claims(_answers(), _answers({("geometric", "verdict"): "not reproduced"}))
    assert (compared, undecided) == (2, 0) and [(c.criterion, c.decided) for c in changes] == [("geometric", True)]
    loose = _answers({("imitation", "decided"): False, ("imitation", "other_share"): 0.3})
    compared, undecided, changes = compare_claims(loose, loose.assign(verdict="not reproduced"))
    assert undecided == 1 and {(c.criterion, c.decided) for c in changes} == {("geometric", True),
                                                                               ("imitation", False)}
    archive, run = tmp_path / "archive", tmp_path / "run"
    for folder, answers in ((archive, _answers()),
                            (run, _answers({("imitation", "verdict"): "not reproduced",
                                            ("imitation", "decided"): False}))):
        folder.mkdir()
        answers.to_csv(folder / "claims.csv", index=False)
    moved = verify_statistically(archive, run, {}, ["claims.csv"], "cpu", "cpu")
    assert moved.ok and len(moved.moved_undecided) == 1 and not moved.changed
    assert any("undecided, reproduced in the archive, not reproduced here" in line for line in moved.lines())
    _answers({("geometric", "verdict"): "not reproduced"}).to_csv(run / "claims.csv", index=False)
    changed = verify_statistically(archive, run, {}, ["claims.csv"], "cpu", "cpu")
    assert not changed.ok and [c.claim for c in changed.changed] == ["parallel"]


def test_replications_compare_and_other_experiments_do_not():
    base = Config()
    assert experiment_hash(base.replace(evaluation={"first_seed": 10})) == experiment_hash(base)
    assert experiment_hash(base.replace(perception={"ulp_shift": 1})) == experiment_hash(base)
    assert experiment_hash(base.replace(view={"beta": 0.003})) != experiment_hash(base)
    manifest = json.loads((archive_dir(False) / "MANIFEST.json").read_text())
    other = verify(config_hash(base.replace(view={"beta": 0.003})), False, archive_dir(False) / "tables",
                   config=base.replace(view={"beta": 0.003}))
    assert other.status == "not comparable"
    shifted = base.replace(perception={"ulp_shift": 1})
    replica = verify(config_hash(shifted), False, archive_dir(False) / "tables", config=shifted)
    assert replica.status == "verified" and "perception.ulp_shift = 1" in replica.reason, replica.reason
    assert replica.statistical.ok and manifest["config_hash"] != config_hash(shifted)


def _build(tmp_path: Path, cache: Path, *settings: str) -> Path:
    out = tmp_path / "out"
    command = [sys.executable, "-m", "replication", "figures", "--quick", "--out", str(out), "--cache-dir",
               str(cache)] + [arg for s in settings for arg in ("--set", s)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    return out


@pytest.fixture(scope="module")
def quick_cache(shared_cache_dir):
    return shared_cache_dir


@pytest.fixture(scope="module")
def shifted(tmp_path_factory, quick_cache):
    """(a): the quick build with every observed palm position one ulp up (perception.ulp_shift = 1), a difference
    of the size two CPUs make."""
    out = _build(tmp_path_factory.mktemp("ulp"), quick_cache, "perception.ulp_shift=1")
    return verification_from_json((out / "verification.json").read_text())


@pytest.mark.slow
def test_a_run_moved_by_one_ulp_fails_bitwise_and_is_judged_statistically(shifted):
    """(a), the half that holds: the bitwise level fails, naming tables, and the statistical level judges every
    table with intervals and every claim, naming each statistic outside."""
    assert shifted.status == "differs" and not shifted.level_ok("bitwise"), shifted.summary()
    assert any(v.status == "differs" for v in shifted.verdicts)
    st = shifted.statistical
    assert st is not None and st.claims_compared > 0 and sum(st.counts().values()) > 0
    assert all(o.statistic in o.text() for v in st.verdicts for o in v.outside)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="measured in 0.6.0 (CHANGELOG.md, results/statistical/), under decision 26's "
                   "rule fixed before the measurement: a one-ulp change still fails the statistical level, at the quick "
                   "scale (52 of 7357 statistics outside both intervals; 0 decided claim answers changed) and the full "
                   "scale (5 of 14557 outside: a paper-literal seed at the control that the shift sends from 1.16 to "
                   "15.7 cells, which no interval of the archive's ten seeds covers, and rates of 200 of 200 episodes "
                   "whose seed-clustered bootstrap interval [1, 1] has zero width and so counts as deterministic)")
def test_a_run_moved_by_one_ulp_passes_statistically(shifted):
    """(a), the half the issue asks for and the measurement refutes; strict, so it fails once it passes."""
    assert shifted.statistical is not None and shifted.statistical.ok, "\n".join(shifted.statistical.lines())


@pytest.mark.slow
def test_a_run_on_another_block_of_seeds_is_judged_by_its_intervals_and_claims(tmp_path, quick_cache):
    """(b) at the quick scale (seeds 10-11 against the archive's 0-1): every interval table and claim is compared,
    the share inside the archived intervals is reported, and a decided claim answer that moves fails the level.
    Measured in 0.6.0: at this scale (two seeds) two decided answers move ("parallel-beyond", default, imitation
    and paper-literal, beats), so the level says "differs"; at the full scale (seeds 10-19) none does (CHANGELOG.md)."""
    checked = verification_from_json((_build(tmp_path, quick_cache, "evaluation.first_seed=10")
                                      / "verification.json").read_text())
    st = checked.statistical
    assert st is not None and st.claims_compared > 0
    judged = [v for v in st.verdicts if v.status != "not judged"]
    assert {"sweep_summary.csv", "imitation_summary.csv", "recognition_summary.csv"} <= {v.table for v in judged}
    assert 0.0 <= st.share_inside <= 1.0 and sum(st.counts().values()) > 0
    assert "evaluation.first_seed = 10" in checked.reason
    # a decided answer that moved is a difference, whatever the intervals say, and is named in the printed lines
    assert st.ok == (not st.changed and not any(v.status == "differs" for v in st.verdicts)), st.summary()
    assert all(f"claim {c.text()}" in st.lines() for c in st.claim_changes)


def test_a_small_multiverse_equals_the_ordinary_runs_bit_for_bit(tmp_path):
    """2 specifications x 1 placement x 2 seeds through the multiverse's stages, against each configuration's
    ordinary run made directly (no pipeline, no cache)."""
    from replication.engine.cache import Cache
    from replication.engine.executors import make_executor
    from replication.engine.pipeline import Call, Pipeline
    from replication.experiments import multiverse, recognition
    from replication.experiments.results import RunSpec
    from replication.experiments.runs import run_view_estimation
    from replication.model.demonstrations import demonstration_set
    from replication.model.value import learn_robot_values
    from replication.sim.geometry import FIG5
    from replication.studies import STAGES

    config = tiny_config(multiverse_seeds=2)
    every = multiverse.specifications(config)
    assert len(every) == 64 and len({s.name for s in every}) == 64
    specs = [every[0], every[-1]]  # they differ in every choice
    placed = [("parallel", FIG5)]  # watched under both views
    with make_executor(1, None, False) as executor:
        pipeline = Pipeline(config, STAGES, Cache(tmp_path / "cache"), executor)
        pipeline.progress = False
        table = multiverse.run(lambda name, calls, desc=None: pipeline.compute(
            [Call(name, c, p) for c, p in calls], desc or name), config, placed, specs, range(2))
    assert len(table) == 4
    rows = iter(table.itertuples())
    for spec in specs:
        values = learn_robot_values(spec.config)
        for seed in range(2):
            row = next(rows)
            run = run_view_estimation(spec.config, values, demonstration_set(spec.config, values, seed),
                                      RunSpec(FIG5, seed))
            held = recognition.heldout_demonstrations(spec.config, values, seed)
            imitated = recognition.imitate(spec.config, values, held, run, recognition.ImitationSpec(FIG5, seed))
            assert (row.specification, row.seed) == (spec.name, seed)
            assert np.isfinite(run.scores["td"].rms_cells)
            assert row.td_rms_cells == run.scores["td"].rms_cells  # bit for bit
            assert row.td_success == run.scores["td"].success
            assert (row.imitation_successes, row.episodes) == (int(imitated.success["learned"].sum()),
                                                               len(imitated.success["learned"]))


def test_the_multiverse_is_judged_and_archived_as_the_full_run_is(tmp_path):
    """Made-up runs in which the palm alone decides imitation: the verdicts follow the claims' rule, the palm moves
    the imitation outcome most, and the archived study reads back into the same findings."""
    from replication.experiments.multiverse import specifications
    from replication.studies import multiverse as archived
    from replication.studies.multiverse import multiverse_findings

    config = tiny_config()
    names = ["palm", "coordinates", "beta", "demonstrations", "granularity", "visibility"]
    rows = []
    for spec in specifications(config):
        levels = dict(spec.levels)
        # 0.15 m within the paper's limit (decision 19: 0.353 m right), 0.4 m beyond it
        for series, right, angle in (("parallel", 0.15, 0.0), ("parallel", 0.4, 0.0), ("rotation", 0.0, 150.0)):
            for seed in range(2):
                good = levels["palm"] == "equal" and right == 0.15
                rows.append({"specification": spec.name, **levels, "series": series, "back_m": 0.1 * (angle == 0),
                             "right_m": right, "angle_deg": angle, "seed": seed, "td_rms_cells": 0.5,
                             "td_success": seed == 0, "episodes": 20, "imitation_successes": 20 if good else 0})
    runs = pd.DataFrame(rows)
    provenance = {"config": config.to_dict(), "git_commit": "abc", "generated_utc": "now"}
    from replication.experiments.multiverse import marked

    labels = marked(config, specifications(config))
    assert set(labels) == {"default", "paper-literal"} and labels["default"].startswith("palm=equal, coordinates=standardised")
    from replication.studies.claims import paper_limits

    folder = archived.write(runs, names, provenance, 12.0, "here", paper_limits(config), tmp_path / "multiverse",
                            labels)
    found = multiverse_findings(archived.read_archived(folder)).study
    assert found.specifications == 64 and found.placements == 3 and found.seeds == 2
    by = {(c.claim, c.criterion): c.reproduced for c in found.counts}
    # imitation: equal palms succeed at 0.15 m only (the boundary shown), scaled palms nowhere (outcomes 3/3 and 2/3
    # of the placements); a series that fails on both sides of its limit reproduces no failure claim (decision 27)
    assert by["parallel", "imitation"] == 32 and by["parallel-beyond", "imitation"] == 32
    # the rotation series has no placement within its limit here: its pair is not covered, so its verdicts stand
    assert by["rotation-beyond", "imitation"] == 64 and by["rotation", "imitation"] == 0
    # geometric: one seed of two passes, 50% >= SUCCESS_RATE, so every placement succeeds: the parallel series
    # succeeds on both sides of its limit, which reproduces neither of its claims (decision 27)
    assert by["parallel", "geometric"] == 0 and by["parallel-beyond", "geometric"] == 0
    assert by["rotation-beyond", "geometric"] == 0
    (top,) = found.moves_most["imitation"]
    assert top.choice == "palm" and top.best_level == "equal" and top.effect == pytest.approx(1.0 / 3)
    assert {m.name for m in found.marked} == {"default", "paper-literal"}
