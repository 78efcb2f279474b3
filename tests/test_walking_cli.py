"""`python -m mahru_gym.walking`: outputs and error messages."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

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
    # step heights survive too (they were dropped on writing)
    raised = [dataclasses.replace(s, z=0.01 * k) for k, s in enumerate(path.footsteps)]
    doc = json.loads(
        json.dumps(footsteps_to_json(path.gait, path.start_left, path.start_right, raised))
    )
    assert parse_footstep_file(doc).footsteps == raised


HUGE = 10**400  # json.dumps writes it as a 401-digit integer literal


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d["footsteps"][0].update(x=HUGE), "footsteps[0].x: expected a finite number"),
        (lambda d: d["footsteps"][1].update(yaw=-HUGE), "footsteps[1].yaw: expected a finite"),
        (lambda d: d["start"].update(right=[0, HUGE, 0]), "start.right[1]: expected a finite"),
        (lambda d: d["gait"].update(ssp_duration=HUGE), "gait.ssp_duration = 100000"),
        (lambda d: d.update(gait=[1, 2]), "gait: expected an object of GaitConfig keys"),
        (lambda d: d.update(gait="fast"), "gait: expected an object of GaitConfig keys"),
        (lambda d: d.update(gait=0), "gait: expected an object of GaitConfig keys"),
        (lambda d: d.update(gait=None), "gait: expected an object of GaitConfig keys"),
        (
            lambda d: d["start"].update(right=[0.0, -4.9, 0.0]),
            "start (right foot seen from the left): lateral distance 4.990 m is out of range",
        ),
        (lambda d: d["start"].update(right=[0.0, 0.05, 0.0]), "soles overlap (gap -0.080 m)"),
        (
            lambda d: d["footsteps"][1].update(z=5.0),
            "footsteps[1] (left): step height 5.000 m is out of range; allowed [-0.15, 0.15] m",
        ),
        (
            lambda d: d["footsteps"][0].update(z=-5.0),
            "footsteps[0] (right): step height -5.000 m",
        ),
    ],
)
def test_more_bad_footstep_files_are_one_line_errors(tmp_path, capsys, mutate, message):
    doc = json.loads(json.dumps(EXAMPLE))
    mutate(doc)
    out = tmp_path / "x.npz"
    assert main(["--json", str(write(tmp_path, doc)), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1 and len(err) < 300
    assert not out.exists()


def test_omitted_gait_still_means_the_defaults(tmp_path):
    doc = {k: v for k, v in EXAMPLE.items() if k != "gait"}
    assert main(["--json", str(write(tmp_path, doc)), "--out", str(tmp_path / "x.npz")]) == 0


@pytest.mark.parametrize("option", ["--json", "--config"])
@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "is a directory"),
        (b'{"start": \xff\xfe}', "not UTF-8 text (byte 10)"),
        (b'{"footsteps": [1' + b"0" * 5000 + b"]}", "Exceeds the limit (4300 digits)"),
        (b"[" * 100_000, "nested too deeply"),
    ],
)
def test_unreadable_input_files_exit_2_with_one_line(tmp_path, capsys, option, content, message):
    path = tmp_path / "input"
    if content is None:
        path.mkdir()
    else:
        path.write_bytes(content)
    assert main([option, str(path), "--out", str(tmp_path / "x.npz")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.startswith("error: ") and err.count("\n") == 1


def test_config_with_mixed_key_types_exits_2(tmp_path, capsys):
    cfg = tmp_path / "walking.yaml"
    cfg.write_text("1: 2\nfoo: 3\n")
    assert main(["--config", str(cfg), "--out", str(tmp_path / "x.npz")]) == 2
    assert "error: 1: unknown key (not a string); allowed keys are gait, limits" in (
        capsys.readouterr().err
    )


def test_contradicting_limits_in_the_config_exit_2(tmp_path, capsys):
    cfg = tmp_path / "walking.yaml"
    for text, keys in (
        ("limits: {min_step_width: 0.4}", ("limits.min_step_width", "gait.step_width")),
        ("limits: {foot_length: 0.5}", ("limits.foot_length", "limits.max_turn")),
    ):
        cfg.write_text(text)
        assert main(["--config", str(cfg), "--out", str(tmp_path / "x.npz")]) == 2
        err = capsys.readouterr().err
        assert all(k in err for k in keys), err


def test_missing_output_folders_are_created(tmp_path, capsys):
    out, png = tmp_path / "a" / "b" / "p.npz", tmp_path / "c" / "d" / "p.png"
    assert main(["--path", "straight", "--steps", "3", "--out", str(out), "--plot", str(png)]) == 0
    assert out.is_file() and png.is_file()
    assert capsys.readouterr().out.splitlines()[-1] == f"wrote {png}"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--out", "{tmp}"], "--out: expected a file name ending in .npz, got '{tmp}'"),
        (["--out", "{tmp}/x"], "--out: expected a file name ending in .npz, got '{tmp}/x'"),
        (["--out", "{tmp}/x.txt"], "--out: expected a file name ending in .npz"),
        (["--out", "{tmp}/dir.npz"], "--out: '{tmp}/dir.npz' is a folder"),
        (
            ["--out", "{tmp}/file/x.npz"],
            "--out: cannot write '{tmp}/file/x.npz': '{tmp}/file' is not",
        ),
        (["--plot", "{tmp}"], "--plot: expected a file name ending in .png, got '{tmp}'"),
        (["--plot", "{tmp}/x.pdf"], "--plot: expected a file name ending in .png"),
        (["--plot", "{tmp}/file/x.png"], "--plot: cannot write '{tmp}/file/x.png'"),
        (["--plot", "--out", "{tmp}/file/x.npz"], "--out: cannot write"),
    ],
)
def test_bad_output_paths_exit_2_before_anything_is_written(tmp_path, capsys, args, message):
    (tmp_path / "file").write_text("")
    (tmp_path / "dir.npz").mkdir()
    args = [a.format(tmp=tmp_path) for a in args]
    if "--out" not in args:
        args += ["--out", str(tmp_path / "ok.npz")]
    assert main(["--path", "straight", "--steps", "3", *args]) == 2
    err = capsys.readouterr().err
    assert message.format(tmp=tmp_path) in err and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir.npz", "file"]  # nothing written


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into read-only folders")
def test_unwritable_output_folder_exits_2(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        assert main(["--path", "straight", "--out", str(ro / "x.npz")]) == 2
    finally:
        ro.chmod(0o755)
    assert "--out: cannot write" in capsys.readouterr().err


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
def test_output_where_no_file_can_be_created_exits_2_before_computing(tmp_path, capsys):
    out = tmp_path / "ok.npz"
    assert main(["--path", "straight", "--out", str(out), "--plot", "/proc/mahru.png"]) == 2
    assert "--plot: cannot write '/proc/mahru.png'" in capsys.readouterr().err
    assert not out.exists()


def test_clipped_footsteps_of_a_velocity_command_get_a_note(tmp_path, capsys):
    out = str(tmp_path / "v.npz")
    assert main(["--velocity", "-0.2", "0.075", "-0.2", "--duration", "5", "--out", out]) == 0
    err = capsys.readouterr().err
    # the walk's own landings: the two closing ones are not clipped (the count was of every
    # landing planned ahead, re-planned ones too: "7 of 6" at another command)
    assert "note: 4 of 6 footsteps clipped to the step limits" in err
    assert main(["--velocity", "0.1", "0.0", "0.0", "--duration", "4", "--out", out]) == 0
    assert capsys.readouterr().err == ""
    for vel, dur in ((("-0.2", "-0.075", "-0.2"), "5"), (("-0.2", "-0.075", "-0.2"), "1e-9")):
        assert main(["--velocity", *vel, "--duration", dur, "--out", out]) == 0
        n, of = (int(w) for w in capsys.readouterr().err.split()[1:4:2])
        assert 0 < n <= of


def test_the_walked_command_is_the_summarys_and_steps_only_go_with_a_path(tmp_path, capsys):
    out = str(tmp_path / "v.npz")
    assert main(["--velocity", "0.5", "0.0", "0.0", "--duration", "2", "--out", out]) == 0
    cap = capsys.readouterr()
    assert "note: command clipped to (0.3, 0.0, 0.0)" in cap.err
    assert cap.out.startswith("velocity (0.3, 0.0, 0.0) for 2.0 s:")
    assert (
        main(["--velocity", "0.1", "0", "0", "--duration", "2", "--steps", "4", "--out", out]) == 2
    )
    assert "--steps: only with --path" in capsys.readouterr().err
    assert main(["--path", "side_left", "--steps", "2", "--out", out]) == 2
    assert "path 'side_left' with steps = 2 makes 2 footsteps" in capsys.readouterr().err


def test_a_pattern_whose_zmp_leaves_the_soles_gets_a_note(tmp_path, capsys):
    """The generator assumes its way-points reachable; gait settings inside their ranges can
    still put the ZMP outside the soles (here 2.9 cm in the start transient): the CLI says so."""
    out = str(tmp_path / "p.npz")
    fast = {**EXAMPLE, "gait": {**EXAMPLE["gait"], "ssp_duration": 0.4, "dsp_duration": 0.1}}
    assert main(["--json", str(write(tmp_path, fast)), "--out", out]) == 0
    assert "note: the planned ZMP leaves the planned support polygon by up to 2.9 cm" in (
        capsys.readouterr().err
    )
    for args in (["--json", str(write(tmp_path, EXAMPLE))], ["--path", "square"], []):
        assert main([*args, "--out", out]) == 0
        assert "planned ZMP leaves" not in capsys.readouterr().err
    steep = {**EXAMPLE, "gait": {**EXAMPLE["gait"], "zmp_slope": 0.3}}
    assert main(["--json", str(write(tmp_path, steep)), "--out", out]) == 2
    assert "gait.zmp_slope = 0.3 m/s over gait.ssp_duration = 0.8 s" in capsys.readouterr().err


def test_the_files_foot_yaw_is_continuous_through_a_turn_past_pi(tmp_path):
    out = tmp_path / "sq.npz"
    assert main(["--path", "square", "--out", str(out)]) == 0
    d = np.load(out)
    for side in ("left_foot", "right_foot"):
        assert np.abs(np.diff(d[side][:, 3])).max() < 0.01  # a 2 pi jump at a touchdown before
        assert d[side][-1, 3] == pytest.approx(2 * np.pi)  # a full turn


def test_the_preview_files_zmp_rate_is_its_own(tmp_path):
    """`--method preview` wrote the analytic pattern's ZMP rate beside the preview ZMP."""
    out = tmp_path / "pv.npz"
    assert main(["--method", "preview", "--out", str(out)]) == 0
    d = np.load(out)
    fwd = np.diff(d["zmp"], axis=0) / np.diff(d["t"])[:, None]
    assert np.abs(fwd - d["zmp_vel"][:-1]).max() < 0.005  # m/s (the analytic one: 0.63)


def test_footstep_heights_get_a_note(tmp_path, capsys):
    steps = [dict(f) for f in EXAMPLE["footsteps"]]
    steps[1]["z"] = 0.03
    assert (
        main(
            [
                "--json",
                str(write(tmp_path, {**EXAMPLE, "footsteps": steps})),
                "--out",
                str(tmp_path / "z.npz"),
            ]
        )
        == 0
    )
    assert "note: 1 footstep at ground heights other than 0" in capsys.readouterr().err


def test_too_large_outputs_are_refused_before_sampling(tmp_path, capsys, monkeypatch):
    from mahru_gym.walking import cli

    def no_sampling(*_a, **_k):
        raise AssertionError("sampled")

    out = tmp_path / "big.npz"
    with monkeypatch.context() as m:
        m.setattr(cli, "sample_reference", no_sampling)
        args = ["--path", "straight", "--steps", "500", "--dt", "0.0001", "--out", str(out)]
        assert main(args) == 2
    err = capsys.readouterr().err
    assert "the limit of 256 MiB" in err and "raise --dt to at least 0.00062 s" in err
    assert "5,033,001 samples x 41 values x 8 bytes" in err
    assert not out.exists()
    ref = cli.reference_for_path("straight", steps=500)
    assert cli.check_output_size(ref, 0.00062) <= cli.MAX_OUTPUT_BYTES  # the hint fits
    small = cli.reference_for_path("straight", steps=3)
    arrays = cli.sample_reference(small, 0.005)
    m = len(arrays["t"])
    per_sample = sum(
        a.size // m for k, a in arrays.items() if k not in ("boundary_times", "waypoints")
    )
    assert cli.check_output_size(small, 0.005) == m * per_sample * 8  # the estimate is exact


def test_internal_errors_exit_3_with_one_line(tmp_path, capsys, monkeypatch):
    from mahru_gym.walking import cli

    def broken(*_a, **_k):
        raise RuntimeError("sampling broke\nsecond line")

    monkeypatch.setattr(cli, "sample_reference", broken)
    assert main(["--path", "straight", "--out", str(tmp_path / "x.npz")]) == 3
    err = capsys.readouterr().err
    assert err == "internal error (RuntimeError): sampling broke second line\n"


def test_help_documents_exit_codes_and_output_rules(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    assert "exit status:" in text and "3  internal error" in text and "2  bad input" in text
    assert "must end in .npz" in text and "256 MiB" in text


def test_a_key_given_twice_is_refused_in_footstep_files_and_configs(tmp_path, capsys):
    """JSON and PyYAML keep the last of two equal keys silently; a typo'd copy won silently."""
    steps = tmp_path / "steps.json"
    steps.write_text(json.dumps(EXAMPLE).replace('"gait": {', '"gait": {"ssp_duration": 0.5, ', 1))
    assert main(["--json", str(steps), "--out", str(tmp_path / "x.npz")]) == 2
    assert "key 'ssp_duration' is given twice in one object" in capsys.readouterr().err
    cfg = tmp_path / "walking.yaml"
    cfg.write_text("gait:\n  ssp_duration: 0.8\n  ssp_duration: 0.5\n")
    assert main(["--config", str(cfg), "--out", str(tmp_path / "x.npz")]) == 2
    assert "key 'ssp_duration' is given twice" in capsys.readouterr().err
    cfg.write_text("base: &b {ssp_duration: 0.8}\ngait:\n  <<: *b\n  ssp_duration: 0.7\n")
    from mahru_gym.config import load_yaml

    assert load_yaml(cfg)["gait"] == {"ssp_duration": 0.7}  # a merge's key may be overridden
