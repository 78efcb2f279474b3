"""`python -m mahru_gym.walking`: outputs and error messages."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from mahru_gym.walking.cli import main

EXAMPLE = {
    "gait": {
        "com_height": 0.65,
        "ssp_duration": 0.8,
        "dsp_duration": 0.2,
        "first_dsp_duration": 1.0,
        "last_dsp_duration": 1.0,
        "zmp_slope": 0.0,
        "ssp_weight": 100.0,
        "dsp_weight": 1.0,
    },
    "start": {"left": [0.0, 0.09, 0.0], "right": [0.0, -0.09, 0.0]},
    "footsteps": [
        {"foot": "right", "x": 0.2, "y": -0.09, "yaw": 0.0},
        {"foot": "left", "x": 0.4, "y": 0.09, "yaw": 0.0},
        {"foot": "right", "x": 0.6, "y": -0.09, "yaw": 0.0},
        {"foot": "left", "x": 0.6, "y": 0.09, "yaw": 0.0},
    ],
}
KEYS = {"t": 1, "com": 3, "com_vel": 3, "com_acc": 3, "zmp": 2, "left_foot": 4, "right_foot": 4}


def write(tmp_path, doc):
    path = tmp_path / "steps.json"
    path.write_text(json.dumps(doc))
    return path


def test_json_footsteps_to_npz(tmp_path):
    out = tmp_path / "ref.npz"
    assert main(["--json", str(write(tmp_path, EXAMPLE)), "--out", str(out), "--dt", "0.002"]) == 0
    data = np.load(out)
    m = len(data["t"])
    for k, width in KEYS.items():
        assert data[k].shape == ((m,) if width == 1 else (m, width)), k
    assert np.allclose(np.diff(data["t"]), 0.002)
    assert set(np.unique(data["support"])) == {0, 1, 2}
    np.testing.assert_allclose(data["com"][-1, :2], [0.6, 0.0], atol=1e-9)
    np.testing.assert_allclose(data["left_foot"][-1], [0.6, 0.09, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize(
    "args",
    [
        ["--path", "zigzag", "--plot"],
        ["--velocity", "0.1", "0.0", "0.2", "--duration", "4"],
        ["--path", "straight", "--method", "preview"],
    ],
)
def test_paths_velocity_and_preview_write_outputs(tmp_path, args):
    out = tmp_path / "p.npz"
    assert main([*args, "--out", str(out)]) == 0
    assert np.load(out)["com"].shape[1] == 3
    if "--plot" in args:
        assert out.with_suffix(".png").stat().st_size > 10_000


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d.update(extra=1), "extra: unknown key"),
        (lambda d: d["gait"].update(ssp_duration=-0.8), "gait.ssp_duration = -0.8 is out of range"),
        (lambda d: d["gait"].update(speed=1), "gait.speed: unknown key"),
        (lambda d: d["footsteps"][1].update(x=1.4), "footsteps[1] (left): forward step"),
        (lambda d: d["footsteps"][2].update(foot="middle"), "footsteps[2].foot"),
        (lambda d: d["footsteps"][0].pop("yaw"), "footsteps[0].yaw: missing"),
        (lambda d: d.update(footsteps=d["footsteps"][:2]), "needs at least 3 footsteps"),
        (lambda d: d["start"].update(left=[0, 1]), "start.left: expected [x, y, yaw]"),
    ],
)
def test_bad_input_names_the_field_and_exits_nonzero(tmp_path, capsys, mutate, message):
    doc = json.loads(json.dumps(EXAMPLE))
    mutate(doc)
    assert main(["--json", str(write(tmp_path, doc)), "--out", str(tmp_path / "x.npz")]) == 2
    assert message in capsys.readouterr().err


def test_module_entry_point_runs(tmp_path):
    out = tmp_path / "m.npz"
    cmd = [sys.executable, "-m", "mahru_gym.walking", "--path", "turn_left", "--out", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "footsteps" in proc.stdout and out.exists()
    bad = subprocess.run(
        [sys.executable, "-m", "mahru_gym.walking", "--dt", "-1"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert bad.returncode == 2 and "--dt" in bad.stderr


def test_footstep_file_round_trip():
    from mahru_gym.walking.footstep_file import footsteps_to_json, parse_footstep_file
    from mahru_gym.walking.paths import named_path

    path = named_path("zigzag")
    doc = json.loads(
        json.dumps(footsteps_to_json(path.gait, path.start_left, path.start_right, path.footsteps))
    )
    back = parse_footstep_file(doc)
    assert back.gait == path.gait
    assert back.footsteps == path.footsteps
    assert (back.start_left, back.start_right) == (path.start_left, path.start_right)
