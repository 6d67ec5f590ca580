"""The artefact a reader cites: the archived results, their verification, the changelog and the citation."""

import dataclasses
import json
import re
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import archived_table

import replication
from replication.archive.store import (
    ARCHIVE_ROOT,
    archive_dir,
    history,
    read_manifest,
    sha256,
    tables_digest,
    write_archive,
)
from replication.archive.verify import ATOL, RTOL, verification_from_json, verify
from replication.config import Config, config_hash
from replication.report.citation import citations

ROOT = Path(__file__).resolve().parents[1]
KINDS = {"full": Config(), "quick": Config.quick_config()}


def _version() -> str:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]


@pytest.mark.parametrize("kind", KINDS)
def test_the_archive_is_of_the_current_defaults_and_version(kind):
    """Change a default without regenerating the archive (``nox -s archive``) and this fails."""
    manifest = read_manifest(archive_dir(kind == "quick"))
    assert manifest is not None, f"no archive in results/{kind}: run nox -s archive"
    assert manifest["config_hash"] == config_hash(KINDS[kind]), (
        f"results/{kind} was made with configuration {manifest['config_hash']}, the defaults are now "
        f"{config_hash(KINDS[kind])}: regenerate it with nox -s archive")
    assert manifest["version"] == _version() == replication.__version__
    assert manifest["git_dirty"] is False, "the archive was made from a modified working tree"
    assert manifest["quick"] is (kind == "quick")
    for key in ("git_commit", "cpu", "python"):
        assert manifest[key]
    assert manifest["packages"]["mujoco"] and manifest["packages"]["numpy"]


@pytest.mark.parametrize("kind", KINDS)
def test_the_archive_was_made_with_the_arithmetic_pins_and_names_what_decides_its_bits(kind):
    """A manifest records what each library chose and every package whose version decides the arithmetic, so
    that ``verify --level auto`` can tell when every bit must agree (replication/cpu.py)."""
    from replication.archive.verify import ARITHMETIC_PACKAGES
    from replication.report.provenance import PACKAGES

    assert set(ARITHMETIC_PACKAGES) <= set(PACKAGES)
    manifest = read_manifest(archive_dir(kind == "quick"))
    assert manifest["arithmetic"]["pinned"], manifest["arithmetic"]
    assert all(manifest["packages"].get(name) for name in ARITHMETIC_PACKAGES), manifest["packages"]


@pytest.mark.parametrize("kind", KINDS)
def test_the_archived_tables_are_whole(kind):
    directory = archive_dir(kind == "quick")
    manifest = read_manifest(directory)
    files = {p.name for p in (directory / "tables").iterdir()}
    assert files == set(manifest["tables"])
    for name, table in manifest["tables"].items():
        assert sha256(directory / "tables" / name) == table["sha256"], name
    assert tables_digest(manifest["tables"]) == manifest["tables_digest"]
    assert not any(name.endswith((".svg", ".png")) for name in files)


def _copy_archive(tmp_path: Path) -> tuple[Path, Path, dict]:
    """A copy of the quick archive to perturb, and a copy of its tables to verify as if a build wrote them."""
    root = tmp_path / "results"
    shutil.copytree(archive_dir(True), root / "quick")
    run = tmp_path / "run"
    shutil.copytree(archive_dir(True) / "tables", run)
    return root, run, read_manifest(root / "quick")


def _perturb(path: Path, column: str, change) -> int:
    table = pd.read_csv(path)
    row = int(table[column].notna().to_numpy().nonzero()[0][0])
    table.loc[row, column] = change(table.loc[row, column])
    table.to_csv(path, index=False)
    return row


def test_the_same_tables_verify(tmp_path):
    root, run, manifest = _copy_archive(tmp_path)
    checked = verify(manifest["config_hash"], True, run, archive_root=root)
    assert checked.ok and checked.status == "verified"
    assert all(v.status == "match" and v.kind == "bitwise equal" for v in checked.verdicts)
    assert len(checked.verdicts) == len(manifest["tables"])
    assert checked.verdict_sentence("bitwise").startswith("This build reproduces the archive bit for bit")


def test_a_number_perturbed_beyond_its_tolerance_is_named_by_table_and_column(tmp_path):
    root, run, manifest = _copy_archive(tmp_path)
    # the run differs (the archive, checked against its manifest first, is intact)
    row = _perturb(run / "sweep_summary.csv", "median_rms_cells", lambda x: x * (1 + 100 * RTOL))
    checked = verify(manifest["config_hash"], True, run, archive_root=root)
    assert not checked.ok and checked.status == "differs"
    bad = [v for v in checked.verdicts if v.status == "differs"]
    assert [v.table for v in bad] == ["sweep_summary.csv"]
    assert [(d.column, d.first_row, d.rows) for d in bad[0].differences] == [("median_rms_cells", row, 1)]
    assert "sweep_summary.csv: DIFFERS: column median_rms_cells" in bad[0].line()
    n = len(manifest["tables"])
    assert checked.summary().startswith(f"differs: {n - 1} of {n} tables bitwise equal and 0 equal within rounding")
    assert checked.tally("bitwise") == {**checked.tally("bitwise"), "bitwise equal": n - 1, "differs": 1}


def test_a_difference_within_the_tolerance_is_not_one(tmp_path):
    root, run, manifest = _copy_archive(tmp_path)
    _perturb(run / "sweep_summary.csv", "median_rms_cells", lambda x: x * (1 + RTOL / 10) + ATOL / 10)
    checked = verify(manifest["config_hash"], True, run, archive_root=root)
    assert checked.ok
    kinds = {v.table: v.kind for v in checked.verdicts}
    assert kinds.pop("sweep_summary.csv") == "equal within rounding"
    assert set(kinds.values()) == {"bitwise equal"}


def test_tables_copied_from_an_archived_study_are_named_and_not_counted(tmp_path):
    root, run, manifest = _copy_archive(tmp_path)
    checked = verify(manifest["config_hash"], True, run, archive_root=root, archived=["multiverse.csv"])
    verdict = next(v for v in checked.verdicts if v.table == "multiverse.csv")
    assert verdict.kind == "archived, not recomputed" and checked.ok
    assert checked.tally("bitwise")["archived, not recomputed"] == 1
    assert checked.tally("bitwise")["bitwise equal"] == len(manifest["tables"]) - 1


def test_counts_are_exact_and_wall_time_is_not_compared(tmp_path):
    root, run, manifest = _copy_archive(tmp_path)
    _perturb(run / "sweep.csv", "seconds", lambda x: x + 100.0)
    checked = verify(manifest["config_hash"], True, run, archive_root=root)
    assert checked.ok
    assert "seconds" in next(v for v in checked.verdicts if v.table == "sweep.csv").ignored
    _perturb(run / "sweep.csv", "td_steps", lambda x: x + 1)
    checked = verify(manifest["config_hash"], True, run, archive_root=root)
    verdict = next(v for v in checked.verdicts if v.table == "sweep.csv")
    assert verdict.status == "differs" and verdict.differences[0].column == "td_steps"
    assert verdict.differences[0].rule == "exact"


def test_shape_json_and_missing_tables_are_differences(tmp_path):
    root, run, manifest = _copy_archive(tmp_path)
    table = pd.read_csv(run / "values.csv")
    table.iloc[:-1].to_csv(run / "values.csv", index=False)
    scene = json.loads((run / "scene.json").read_text())
    scene["table"]["radius"] = scene["table"]["radius"] + 0.01
    (run / "scene.json").write_text(json.dumps(scene))
    (run / "fig3_detections.csv").unlink()
    checked = verify(manifest["config_hash"], True, run, archive_root=root)
    status = {v.table: v for v in checked.verdicts}
    assert status["values.csv"].status == "differs" and "rows where the archive has" in status["values.csv"].line()
    assert status["scene.json"].differences[0].column == "table.radius"
    assert status["fig3_detections.csv"].status == "missing" and not checked.ok
    written = [p.name for p in run.iterdir()]
    partial = verify(manifest["config_hash"], True, run, written, partial=True, archive_root=root)
    assert partial.status == "differs"  # the two real differences remain; the missing table alone would not count


def test_another_configuration_is_not_compared(tmp_path):
    root, run, _ = _copy_archive(tmp_path)
    checked = verify("0123456789ab", True, run, archive_root=root)
    assert checked.status == "not comparable" and not checked.ok and not checked.verdicts
    assert verify("0123456789ab", False, run, archive_root=root).status == "no archive"


def test_a_verification_reads_back_from_its_json(tmp_path):
    root, run, manifest = _copy_archive(tmp_path)
    _perturb(run / "values.csv", "V", lambda x: x + 1)
    checked = verify(manifest["config_hash"], True, run, archive_root=root)
    assert verification_from_json(checked.to_json()) == checked


def test_an_archive_replaces_the_old_one_whole_and_records_its_history(tmp_path):
    root, run, manifest = _copy_archive(tmp_path)
    build = tmp_path / "build"
    shutil.copytree(run, build / "tables")
    (build / "tables" / "benchmark.json").write_text("{}")
    provenance = {**manifest, "generated_utc": "2026-12-14T00:00:00Z"}
    write_archive(build, provenance, "9.9.9", root)
    again = read_manifest(root / "quick")
    assert again["version"] == "9.9.9" and "benchmark.json" not in again["tables"]
    assert again["tables_digest"] == manifest["tables_digest"]
    assert [r["version"] for r in history(root)] == ["9.9.9"]
    write_archive(build, provenance, "9.9.9", root)  # the same state again: no new row
    assert len(history(root)) == 1
    assert not list(root.glob(".*"))


def _changelog_sections() -> dict[str, str]:
    text = (ROOT / "CHANGELOG.md").read_text()
    parts = re.split(r"^## \[(\d+\.\d+\.\d+)\] - (\d{4}-\d{2}-\d{2})$", text, flags=re.M)
    return {parts[i]: (parts[i + 1], parts[i + 2]) for i in range(1, len(parts), 3)}


def test_the_changelog_names_every_archived_state():
    """Each state of the archive's history appears under its version, by configuration hash and tables digest;
    the current archive is the last state of its kind."""
    sections = _changelog_sections()
    rows = history(ARCHIVE_ROOT)
    assert rows, "results/history.csv is empty"
    for row in rows:
        assert row["version"] in sections, f"CHANGELOG.md has no section for version {row['version']}"
        body = sections[row["version"]][1]
        assert f"`{row['config_hash']}`" in body and f"`{row['tables_digest']}`" in body, row
    for kind in KINDS:
        manifest = read_manifest(archive_dir(kind == "quick"))
        last = [r for r in rows if r["kind"] == kind][-1]
        assert (last["version"], last["config_hash"], last["tables_digest"]) == (
            manifest["version"], manifest["config_hash"], manifest["tables_digest"])
    assert next(iter(sections)) == _version()


def _changelog_rows(version: str) -> list[list[str]]:
    """The cells of the Figs. 7-8 table of a version's entry."""
    body = _changelog_sections()[version][1]
    return [[c.strip() for c in line.strip("|").split("|")] for line in body.splitlines()
            if re.match(r"^\| (parallel|rotation) \|", line)]


def test_the_changelogs_numbers_for_this_version_are_the_archives():
    """The Figs. 7-8 table of this version's entry: success rates, medians and imitation are the archive's."""
    summary = pd.read_csv(archive_dir(False) / "tables" / "sweep_summary.csv")
    imitation = pd.read_csv(archive_dir(False) / "tables" / "imitation_summary.csv")
    td = summary[summary.method == "td"]
    rows = _changelog_rows(_version())
    assert len(rows) == td.groupby(["series", "right_m", "angle_deg"]).ngroups
    for series, where, *cells in rows:
        x = "right_m" if series == "parallel" else "angle_deg"
        at = td[(td.series == series) & (td[x] == float(where))]
        for offset, reading in ((0, "default"), (2, "paper-literal")):
            row = at[at.reading == reading].iloc[0]
            assert cells[offset] == f"{row.success_rate:.0%}", (series, where, reading)
            assert cells[offset + 1] == f"{row.median_rms_cells:.2f}", (series, where, reading)
        for offset, reading in ((4, "default"), (5, "paper-literal")):
            row = imitation[(imitation.reading == reading) & (imitation["map"] == "learned")
                            & (imitation.series == series) & (imitation[x] == float(where))].iloc[0]
            assert cells[offset] == f"{row.success_rate:.1%} [{row.success_lo:.3f}]", (series, where, reading)


def _previous_version() -> str:
    versions = list(_changelog_sections())
    return versions[versions.index(_version()) + 1]


def test_the_changelogs_sentences_follow_its_table():
    """The count this version's entry states is that of its own table against the previous version's."""
    body = " ".join(_changelog_sections()[_version()][1].split())
    previous = _previous_version()
    now, before = _changelog_rows(_version()), {tuple(r[:2]): r for r in _changelog_rows(previous)}
    same = sum(tuple(r[:2]) in before and r[2:8] == before[tuple(r[:2])][2:8] for r in now)  # new placements differ
    assert f"{previous}'s at {same} of the {len(now)} placements" in body


def test_the_0_4_0_entrys_footnote_sentences_follow_its_archive():
    """The footnote-3 view's numbers that 0.4.0's entry states, as 0.4.0's archive holds them (from git history:
    0.6.0's pins changed the imitation tables, and 0.8.0 added placements to the sweep)."""
    body = " ".join(_changelog_sections()["0.4.0"][1].split())
    now = _changelog_rows("0.4.0")
    imitation = archived_table("0.4.0", "full", "imitation_summary.csv")
    if imitation is None:
        pytest.skip("the 0.4.0 archive is not in this checkout's git history")
    learned = imitation[(imitation["map"] == "learned") & (imitation.series != "figure")]
    met = learned.groupby("reading").criterion_met.sum()
    assert f"succeeds at {met['footnote-3 view']} of the {len(now)} placements under the footnote-3 view" in body
    visible = archived_table("0.4.0", "full", "visibility_summary.csv")  # 0.8.0 added placements
    footnote = visible[visible.reading == "footnote-3 view"]
    whole = int((footnote.triangle_whole == footnote.seeds).sum())
    assert f"It watches it at {whole} of the {len(footnote)} sweep placements" in body
    table = pd.read_csv(archive_dir(False) / "tables" / "visibility.csv")
    chosen = table[table.chosen].iloc[0]
    assert f"limit falls at {chosen.limit_right_m:.3f} m right" in body and f"turned {chosen.head_yaw_deg:.1f} degrees" in body


def test_the_citation_follows_the_release():
    cff = citations()
    assert cff.version == _version() == replication.__version__
    assert cff.date_released == _changelog_sections()[_version()][0]
    text = (ROOT / "CITATION.cff").read_text()
    assert "Takahashi" in text and ("# doi:" in text or "\ndoi:" in text)
    assert "repository-code:" in text


def test_the_bibtex_of_both_is_well_formed():
    cff = citations()
    for entry in (cff.package_bibtex, cff.paper_bibtex):
        assert entry.count("{") == entry.count("}")
        assert re.match(r"^@\w+\{[a-z0-9]+,\n", entry)
        assert entry.endswith("\n}")
    assert cff.package_bibtex.startswith("@misc{") and f"note = {{Version {_version()}}}" in cff.package_bibtex
    assert "author = {{The view-estimation replication team}}" in cff.package_bibtex
    assert cff.paper_bibtex.startswith("@inproceedings{takahashi2009")
    assert "author = {Takahashi, Yasutake and Shimada, Kouichi and Asada, Minoru}" in cff.paper_bibtex
    assert "year = {2009}" in cff.paper_bibtex and "booktitle = {Proceedings of the IEEE" in cff.paper_bibtex


def test_verify_exits_non_zero_and_prints_each_verdict_on_a_difference(tmp_path, monkeypatch, capsys):
    """The command line's verdict lines and exit status, over a build whose verification found a difference."""
    from types import SimpleNamespace

    from replication import cli

    root, run, manifest = _copy_archive(tmp_path)
    _perturb(run / "values.csv", "V", lambda x: x + 1)
    checked = verify(manifest["config_hash"], True, run, archive_root=root)
    (tmp_path / "verification.json").write_text(checked.to_json())
    pipeline = SimpleNamespace(out=SimpleNamespace(out_dir=tmp_path))
    monkeypatch.setattr(cli, "_build", lambda parser, args, out: (None, pipeline, tmp_path / "index.html", 1.0, "here"))
    assert cli.main(["verify", "--quick", "--level", "bitwise"]) == 1
    printed = capsys.readouterr().out.splitlines()
    assert any(line.startswith("verify: values.csv: DIFFERS: column V") for line in printed)
    # one line per table, the summary and the level's own line, whatever this machine's CPU
    assert sum(line.startswith("verify: ") for line in printed) == len(manifest["tables"]) + 2
    assert cli.main(["verify", "--quick"]) == 1  # auto, on whichever level this machine resolves it to
    level = checked.resolve("auto")
    printed = capsys.readouterr().out.splitlines()
    assert any(line.startswith(f"verify: level {level} (auto: ") for line in printed)
    intact = root / "quick" / "tables"
    (tmp_path / "verification.json").write_text(verify(manifest["config_hash"], True, intact, archive_root=root).to_json())
    assert cli.main(["verify", "--quick", "--level", "bitwise"]) == 0


def test_the_0_2_0_entrys_sentences_follow_its_table():
    """The counts and bounds the 0.2.0 entry states are those of its own Figs. 7-8 table."""
    body = _changelog_sections()["0.2.0"][1]
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in body.splitlines()
            if re.match(r"^\| (parallel|rotation) \|", line)]
    number = lambda cell: float(cell.rstrip("%"))  # noqa: E731
    fell = sum(number(r[5]) < number(r[3]) for r in rows)
    assert f"fell at {fell} of the {len(rows)} placements" in body
    median_change = max(abs(number(r[7]) - number(r[3])) for r in rows)
    success_change = max(abs(number(r[6]) - number(r[2])) for r in rows)
    assert f"at most {median_change:.2f} cells" in body
    assert f"at most {success_change:.0f} points" in body


def test_the_readme_states_the_verification_tolerance():
    short = lambda x: f"{x:g}".replace("e-0", "e-")  # noqa: E731
    assert f"within {short(ATOL)} + {short(RTOL)} relative" in " ".join((ROOT / "README.md").read_text().split())


@pytest.mark.parametrize("kind", KINDS)
def test_the_collapsed_baseline_fails_at_every_archived_placement(kind):
    """The true triangle collapsed onto its principal axis never succeeds, whatever its RMS error (decision 21)."""
    sweep = pd.read_csv(archive_dir(kind == "quick") / "tables" / "sweep.csv")
    line = sweep[sweep.method == "collapsed"]
    assert len(line) == len(sweep[sweep.method == "td"]) > 0
    assert not line.success.any() and not line.shape_ok.any()
    judged = line[line.area_ratio.notna()]  # where too little of the triangle is watched, nothing is scored
    assert len(judged) and (judged.area_ratio.abs() < 1e-9).all()
    curve = pd.read_csv(archive_dir(kind == "quick") / "tables" / "threshold_curve.csv")
    assert curve.threshold.max() >= line.rms_cells.max()  # the curve reaches past the collapsed triangle's error


@pytest.mark.parametrize("kind", KINDS)
def test_the_threshold_curve_at_the_chosen_threshold_is_the_sweep_summarys_success(kind):
    tables = archive_dir(kind == "quick") / "tables"
    curve, summary = pd.read_csv(tables / "threshold_curve.csv"), pd.read_csv(tables / "sweep_summary.csv")
    chosen = curve[curve.chosen]
    assert (chosen.measure == "rms_cells").all() and (chosen.threshold == KINDS[kind].evaluation.success_rms_cells).all()
    keys = ["reading", "series", "back_m", "right_m", "angle_deg"]
    both = chosen.merge(summary[summary.method == "td"], on=keys, suffixes=("", "_summary"))
    assert len(both) == len(chosen) == len(summary[summary.method == "td"])
    assert (both.successes == both.successes_summary).all()
    np.testing.assert_array_equal(both.success_rate, both.success_rate_summary)
    np.testing.assert_array_equal(both.success_lo, both.success_lo_summary)


def test_the_archived_convergence_study_is_of_the_current_defaults():
    """``nox -s convergence`` made results/convergence/ from a clean tree with today's defaults."""
    from replication.studies import convergence

    archived = convergence.read_archived()
    assert archived is not None, "no convergence study in results/convergence: run nox -s convergence"
    table, manifest = archived
    config = Config()
    assert manifest["config_hash"] == config_hash(config), "regenerate it with nox -s convergence"
    assert manifest["git_dirty"] is False
    assert set(table.beta) == set(config.evaluation.convergence_betas)
    assert table.demos.max() == config.evaluation.convergence_demos - config.view.standardise_demos
    assert table.groupby(["series", "right_m", "angle_deg", "beta"]).seed.nunique().eq(config.evaluation.seeds).all()
    from replication.experiments.sweeps import sweep_placements
    from replication.studies.claims import covered, paper_limits

    placed = sweep_placements(config)
    claimed = {(series, round(p.right, 9), round(p.angle_deg, 9)) for (series, p), keep
               in zip(placed, covered(placed, paper_limits(config), ("success",)), strict=True) if keep}
    assert set(zip(table.series, table.right_m.round(9), table.angle_deg.round(9), strict=True)) == claimed


def test_the_archived_scene_study_is_of_the_current_defaults():
    """``nox -s scenes`` made results/scenes/ from a clean tree with today's defaults: every scene at every sweep
    placement with every seed, judged by the claims' rules."""
    from replication.experiments import scenes
    from replication.experiments.sweeps import sweep_placements
    from replication.studies import scenes as archived

    found = archived.read_archived()
    assert found is not None, "no scene study in results/scenes: run nox -s scenes"
    tables, manifest = found
    assert tables is not None, manifest
    config = Config()
    assert manifest["config_hash"] == config_hash(config), "regenerate it with nox -s scenes"
    assert manifest["git_dirty"] is False
    names = list(scenes.scene_configs(config))
    assert list(tables["scenes"].scene) == names
    runs = tables["scenes_runs"]
    assert len(runs[runs.method == "td"]) == len(names) * len(sweep_placements(config)) * config.evaluation.seeds
    assert set(tables["scenes_claims"].reading) == set(names)


def test_the_archived_multiverse_is_of_the_current_defaults():
    """``nox -s multiverse`` made results/multiverse/ from a clean tree with today's defaults: every specification
    at every claimed placement with every seed, judged under both criteria."""
    from replication.experiments import multiverse
    from replication.experiments.sweeps import sweep_placements
    from replication.studies import multiverse as archived
    from replication.studies.claims import covered, paper_limits

    found = archived.read_archived()
    assert found is not None, "no multiverse in results/multiverse: run nox -s multiverse"
    tables, manifest = found
    assert tables is not None, manifest
    config = Config()
    assert manifest["config_hash"] == config_hash(config), "regenerate it with nox -s multiverse"
    assert manifest["git_dirty"] is False
    specs = multiverse.specifications(config)
    runs, verdicts = tables["multiverse_runs"], tables["multiverse"]
    assert list(dict.fromkeys(runs.specification)) == [s.name for s in specs]
    claimed = sum(covered(sweep_placements(config), paper_limits(config)))
    assert len(runs) == len(specs) * claimed * config.evaluation.multiverse_seeds
    assert len(verdicts) == 2 * len(specs) and set(verdicts.criterion) == {"geometric", "imitation"}
    assert manifest["marked"] == multiverse.marked(config, specs)


def test_the_archived_multiverse_is_judged_by_todays_rules():
    """Its verdicts are today's rules applied to its archived placements (``multiverse --rejudge`` after a rule
    changes; decision 27 came after the multiverse ran)."""
    from replication.studies import multiverse as archived

    found = archived.read_archived()
    assert found is not None and found[0] is not None, found
    tables, manifest = found
    from replication.experiments.visibility import PaperLimits, paper_limits

    assert manifest["limits"] == dataclasses.asdict(paper_limits(Config())), "the multiverse used other limits"
    judged = archived.verdicts(tables["multiverse_placements"], [str(n) for n in manifest["choices"]],
                               PaperLimits(**manifest["limits"]))
    pd.testing.assert_frame_equal(judged.reset_index(drop=True), tables["multiverse"].reset_index(drop=True),
                                  check_dtype=False)
