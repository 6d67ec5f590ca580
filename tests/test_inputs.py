"""Bad input never fails silently: one line naming the parameter, the value and what is allowed, no traceback,
exit status 2 at the command line, and nothing written to the output or the cache."""

import json
import math
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from helpers import refused

from replication.config import Config

ROOT = Path(__file__).resolve().parents[1]
FAR = ((-0.03, -0.46), (0.06, -0.41), (0.5, -0.1))
OVERLAPPING = ((0.0, -0.46), (0.01, -0.46), (0.0, -0.45))

#: (the change, the field the message must name) for Config.replace.
CONFIG_CASES = [
    ({"value": {"gamma": "0.9"}}, "value.gamma"),
    ({"value": {"gamma": 1.0}}, "value.gamma"),
    ({"value": {"gamma": math.nan}}, "value.gamma"),
    ({"value": {"explore_sweeps": 0}}, "value.explore_sweeps"),
    ({"value": {"max_sweeps": 0}}, "value.max_sweeps"),
    ({"value": {"max_sweeps": 30}}, "value.max_sweeps"),  # not above explore_sweeps
    ({"value": {"grid": 1000}}, "value.grid"),
    ({"value": {"grid": 30.0}}, "value.grid"),
    ({"value": {"grid": 60}, "scene": {"image_height": 100}}, "value.grid"),  # cells under 2 px
    ({"value": {"alpha": 0}}, "value.alpha"),
    ({"scene": {"object_names": "rgb"}}, "scene.object_names"),
    ({"scene": {"object_names": ("red", "green"), "object_xy": FAR[:2]}}, "scene.object_names"),
    ({"scene": {"object_names": ("red", "red", "blue")}}, "scene.object_names"),
    ({"scene": {"object_names": ("red", "purple", "blue")}}, "scene.object_names"),
    ({"scene": {"object_xy": OVERLAPPING}}, "scene.object_xy"),
    ({"scene": {"object_xy": ((0.0, -0.6), (0.06, -0.41), (0.16, -0.47))}}, "scene.object_xy"),  # off the table
    ({"scene": {"object_xy": FAR}}, "scene.object_xy"),  # out of reach
    ({"scene": {"image_width": 2000}}, "scene.image_width"),
    ({"scene": {"image_height": 8}}, "scene.image_height"),
    ({"scene": {"shoulder_range": (60.0, -100.0)}}, "scene.shoulder_range"),
    ({"scene": {"palm": "big"}}, "scene.palm"),
    ({"scene": {"fovy": 200.0}}, "scene.fovy"),
    ({"view": {"delta_phi": math.inf}}, "view.delta_phi"),
    ({"view": {"delta_phi": 1e6}}, "view.delta_phi"),
    ({"view": {"delta_phi": 0.0}}, "view.delta_phi"),
    ({"view": {"beta": 0.0}}, "view.beta"),
    ({"view": {"beta": 5.0}}, "view.beta"),
    ({"view": {"beta": math.inf}}, "view.beta"),
    ({"view": {"triangle_frames": 0}}, "view.triangle_frames"),
    ({"view": {"granularity": "each"}}, "view.granularity"),
    ({"view": {"coords": "polar"}}, "view.coords"),
    ({"view": {"demos": 0}}, "view.demos"),
    ({"view": {"demos": 50}}, "view.demos"),  # nothing left to learn from after 100 watched: names the field set
    ({"view": {"standardise_demos": 20000}}, "view.standardise_demos"),
    ({"view": {"speed_ratio": -1.0}}, "view.speed_ratio"),
    ({"perception": {"mode": "x-ray"}}, "perception.mode"),
    ({"evaluation": {"bootstrap": 0}}, "evaluation.bootstrap"),
    ({"evaluation": {"bootstrap": -5}}, "evaluation.bootstrap"),
    ({"evaluation": {"seeds": 0}}, "evaluation.seeds"),
    ({"evaluation": {"angles": ()}}, "evaluation.angles"),
    ({"evaluation": {"ablation_demos": 50}}, "evaluation.ablation_demos"),
    ({"mechanism": {"seeds": (0, 1)}}, "mechanism.seeds"),
    ({"mechanism": {"starts": 1}}, "mechanism.starts"),
    ({"seed": -1}, "seed"),
    ({"quick": "yes"}, "quick"),
    ({"view": {"betta": 0.1}}, "view field"),
    ({"viewpoint": {}}, "configuration section"),
]


@pytest.mark.parametrize(("change", "name"), CONFIG_CASES, ids=[name for _, name in CONFIG_CASES])
def test_a_bad_configuration_value_is_named_in_one_line(change, name):
    refused(change, name)


@pytest.mark.parametrize(("data", "name"), [
    ({"view": {"betta": 0.1}}, "view"),
    ({"optimizer": {}}, "optimizer"),
    ({"value": {"gamma": "0.9"}}, "value.gamma"),
    ({"value": []}, "value"),
    ({"scene": {"object_xy": [[0.0, -0.46], [0.0, -0.46], [0.01, -0.46]]}}, "scene.object_xy"),
    ([1, 2], "configuration"),
])
def test_a_bad_configuration_file_is_named_in_one_line(data, name):
    with pytest.raises(ValueError) as info:
        Config.from_dict(json.loads(json.dumps(data)))
    assert name in str(info.value) and "\n" not in str(info.value)


def test_the_defaults_and_the_quick_configuration_are_allowed():
    assert Config().validate() is None and Config.quick_config().validate() is None


def _cli(args, tmp_path, env=None, timeout=120):
    out, cache = tmp_path / "out", tmp_path / "cache"
    command = [sys.executable, "-m", "replication", *args]
    if args and args[0] == "figures" and "--out" not in args:
        command += ["--out", str(out), "--cache-dir", str(cache)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=timeout, cwd=tmp_path,
                            env={**os.environ, **(env or {})})
    return result, out, cache


FILE = "a-file"
CLI_CASES = [
    (["figures", "--only", "fig9"], "--only"),
    (["figures", "--only", ","], "--only"),
    (["figures", "--only", "fig4,nope"], "--only"),
    (["figures", "--jobs", "0"], "--jobs=0"),
    (["figures", "--jobs", "-1"], "--jobs=-1"),
    (["figures", "--jobs", "500"], "--jobs=500"),
    (["figures", "--jobs", "500", "--oversubscribe"], "--jobs=500"),
    (["figures", "--jobs", "x"], "--jobs"),
    (["figures", "--seed", "-1"], "seed=-1"),
    (["figures", "--seed", "1.5"], "--seed"),
    (["figures", "--frobnicate"], "--frobnicate"),
    (["figures", "--out", f"{FILE}/out"], "--out"),
    (["figures", "--quick", "--out", "out", "--cache-dir", f"{FILE}/cache"], "--cache-dir"),
    (["benchmark", "--out", f"{FILE}/benchmark.json"], "--out"),
    ([], "command"),
]


@pytest.mark.slow
@pytest.mark.parametrize(("args", "name"), CLI_CASES, ids=[" ".join(a) or "nothing" for a, _ in CLI_CASES])
def test_a_command_line_mistake_is_one_line_and_exit_2(tmp_path, args, name):
    (tmp_path / FILE).write_text("")
    result, out, cache = _cli(args, tmp_path)
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, result.stderr
    assert len(lines) == 1 and name in lines[0] and "Traceback" not in result.stderr, result.stderr
    assert not out.exists() and not cache.exists() and not (tmp_path / "out").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [FILE]


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["bogus", "osmesa"])
def test_a_missing_or_invalid_gl_backend_is_one_line_where_something_renders(tmp_path, backend):
    if backend == "osmesa" and subprocess.run(["sh", "-c", "ldconfig -p | grep -q libOSMesa"]).returncode == 0:
        pytest.skip("OSMesa is installed here, so MUJOCO_GL=osmesa works")
    result, out, cache = _cli(["figures", "--quick", "--only", "fig3"], tmp_path, {"MUJOCO_GL": backend})
    assert result.returncode == 2 and "Traceback" not in result.stderr
    line, = result.stderr.strip().splitlines()
    assert f"MUJOCO_GL='{backend}'" in line and "egl, osmesa, glfw" in line
    assert not out.exists() and not cache.exists()


@pytest.mark.slow
def test_a_build_that_renders_nothing_needs_no_gl_backend(tmp_path):
    result, out, _ = _cli(["figures", "--quick", "--only", "fig4"], tmp_path, {"MUJOCO_GL": "bogus"})
    assert result.returncode == 0, result.stderr
    assert (out / "index.html").exists()


@pytest.mark.slow
def test_ctrl_c_stops_in_one_line_with_a_consistent_cache(tmp_path):
    cache = tmp_path / "cache"
    process = subprocess.Popen([sys.executable, "-m", "replication", "figures", "--quick", "--out",
                                str(tmp_path / "out"), "--cache-dir", str(cache)], cwd=tmp_path,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(cache.glob("*/*.npz"))) < 3:
        time.sleep(0.2)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr
    line, = stderr.strip().splitlines()
    assert "interrupted" in line
    entries = list(cache.glob("*/*.npz"))
    assert len(entries) >= 3 and not list(cache.glob("*/.*.tmp"))
    for entry in entries:  # every entry is whole: each member's CRC checks, and its header reads
        with zipfile.ZipFile(entry) as archive:
            assert archive.testzip() is None
        with np.load(entry, allow_pickle=False) as data:
            assert json.loads(str(data["__header__"][()]))["key"] == entry.stem
