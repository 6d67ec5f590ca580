"""Small configurations for tests: the same code as the full run, fewer and shorter runs."""

import pytest

from replication.config import Config


def tiny_config(seed: int = 0, **evaluation) -> Config:
    """The quick configuration made smaller still."""
    quick = Config.quick_config(seed=seed)
    return quick.replace(
        view={"demos": 150, "eval_every": 50, "standardise_demos": 20},
        evaluation={"seeds": 2, "bootstrap": 200, "ablation_seeds": 1, "ablation_demos": 150,
                    "rendered_check_demos": 2, "parallel_right": (0.15, 0.3), "angles": (0.0, 105.0),
                    "map_back": (0.1,), "map_right": (0.3, 0.5), "map_angles": (0.0, 105.0), "map_distance": (0.0,),
                    "heldout_demos": 40, "imitation_demos": 2, "noise_levels": (1.0,), "drop_levels": (0.3,),
                    "convergence_demos": 300, "convergence_every": 100, "multiverse_demos": (150, 300),
                    **evaluation},
        mechanism={"seeds": (100,), "demos": 100, "starts": 3, "max_evaluations": 60, "slice_points": 5,
                   "map_points": 3, "coords_candidates": ("normalised", "standardised"), "beta_candidates": (0.01,)})


def refused(change: dict, name: str) -> str:
    """The one-line message with which ``Config().replace(**change)``, or the simulator's check of its scene that
    every build runs first (:func:`replication.sim.geometry.check_scene`), refuses a value of ``name``."""
    from replication.sim.geometry import check_scene

    with pytest.raises(ValueError) as info:
        check_scene(Config().replace(**change))
    message = str(info.value)
    assert message.startswith(f"{name}="), message
    assert "\n" not in message and "expected" in message, message
    return message


def archived_table(version: str, kind: str, table: str):
    """A table of the archive as ``version`` left it, from git history (None where history is not at hand)."""
    import io
    import json
    import subprocess
    from pathlib import Path

    import pandas as pd

    root = Path(__file__).resolve().parents[1]

    def git(*args):
        return subprocess.run(["git", *args], cwd=root, capture_output=True, check=True).stdout

    try:
        for commit in git("log", "--format=%H", "--", f"results/{kind}/MANIFEST.json").decode().split():
            if json.loads(git("show", f"{commit}:results/{kind}/MANIFEST.json"))["version"] == version:
                data = git("show", f"{commit}:results/{kind}/tables/{table}")
                return pd.read_csv(io.BytesIO(data), compression="gzip" if table.endswith(".gz") else None)
    except (subprocess.CalledProcessError, FileNotFoundError, KeyError, ValueError):
        return None
    return None


def sleep_and_report(*args, **kwargs) -> float:
    """A worker's call that writes its pid to ``$REPLICATION_TEST_PID_FILE`` and then sleeps (for a test that
    kills the worker's parent)."""
    import os
    import time

    with open(os.environ["REPLICATION_TEST_PID_FILE"] + ".tmp", "w") as handle:
        handle.write(str(os.getpid()))
    os.replace(os.environ["REPLICATION_TEST_PID_FILE"] + ".tmp", os.environ["REPLICATION_TEST_PID_FILE"])
    time.sleep(120)
    return 0.0


def one_line(message: str, *names: str) -> None:
    """``message`` is one line, no traceback, naming each of ``names``."""
    assert "\n" not in message.strip() and "Traceback" not in message, message
    assert all(name in message for name in names), (names, message)


def cli_refuses(args: list[str], capsys, *names: str) -> None:
    """The command line refuses ``args`` with exit status 2, in one line naming ``names``, and the archive
    (``results/``) is untouched."""
    from pathlib import Path

    from replication import cli

    results = Path(__file__).resolve().parents[1] / "results"
    before = {p: p.stat().st_mtime_ns for p in results.rglob("*")}
    with pytest.raises(SystemExit) as stop:
        cli.main(args)
    assert stop.value.code == 2
    one_line(capsys.readouterr().err, *names)
    assert {p: p.stat().st_mtime_ns for p in results.rglob("*")} == before
