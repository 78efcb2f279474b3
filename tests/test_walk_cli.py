"""`python -m mahru_gym.walk`: every input and output is checked before simulating; exit codes."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import mahru_gym.sim.runner as runner
import mahru_gym.sim.session as session_mod
from mahru_gym.errors import ConfigError
from mahru_gym.sim.config import MAX_WALK_S
from mahru_gym.sim.runner import CommandChange, WalkResult, check_walk, run_walk
from mahru_gym.sim.session import Ending, EndReason
from mahru_gym.walk import EXIT_BAD_INPUT, EXIT_FELL, EXIT_INTERNAL, EXIT_WALKED, main
from mahru_gym.walking.build import reference_for_path, reference_for_velocity

README = Path(__file__).resolve().parents[1] / "README.md"


@pytest.fixture
def no_sim(monkeypatch):
    """Fail (an internal error, exit 3) if the CLI gets as far as building a simulation."""

    def refuse(*args, **kwargs):
        raise AssertionError("simulated")

    monkeypatch.setattr(session_mod.WalkSession, "__init__", refuse)


def run_cli(capsys, argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def assert_bad_input(rc, err, *words):
    assert rc == EXIT_BAD_INPUT, err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    for w in words:
        assert w in err, err


# -- 11: the whole schedule is checked up front -------------------------------------------------
def test_nan_in_a_later_velocity_is_refused_before_simulating(tmp_path, capsys, no_sim):
    js, mp4 = tmp_path / "m.json", tmp_path / "v.mp4"
    argv = ["--velocity", 0.1, 0, 0, "--duration", 1, "--velocity", "nan", 0, 0, "--duration", 1]
    rc, out, err = run_cli(capsys, [*argv, "--json", js, "--video", mp4])
    assert_bad_input(rc, err, "--velocity #2", "finite")
    assert out == "" and not js.exists() and not mp4.exists()


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--velocity", 0.1, 0, "inf", "--duration", 1], ["--velocity #1", "finite"]),
        (["--velocity", 0.1, 0, 0, "--duration", "nan"], ["--duration #1", "(0, 600] s"]),
        (["--velocity", 0.1, 0, 0, "--duration", 0], ["--duration #1", "(0, 600] s"]),
        (["--velocity", 0.1, 0, 0, "--duration", -2], ["--duration #1", "(0, 600] s"]),
        (
            ["--velocity", 0.1, 0, 0, "--duration", 1, "--velocity", 0, 0, 0, "--duration", "inf"],
            ["--duration #2"],
        ),
        (["--velocity", 0.1, 0, 0, "--velocity", 0, 0, 0, "--duration", 2], ["one duration"]),
        (["--duration", 3], ["--duration", "only with --velocity"]),
    ],
)
def test_bad_schedules_exit_2_with_one_line(capsys, no_sim, argv, words):
    rc, _, err = run_cli(capsys, argv)
    assert_bad_input(rc, err, *words)


def test_run_walk_checks_the_whole_schedule_before_simulating():
    ref = reference_for_velocity((0.1, 0.0, 0.0))
    bad = [
        [CommandChange(0.0, (0.1, 0.0, 0.0)), CommandChange(1.0, (float("nan"), 0, 0))],
        [CommandChange(float("inf"), None)],
        [CommandChange(2.0, None), CommandChange(3.0, (0.1, 0.0, 0.0))],
    ]
    for schedule in bad:
        with pytest.raises(ConfigError, match=r"schedule"):
            run_walk(object(), ref, schedule)  # refused before the session is touched
    with pytest.raises(ConfigError, match="velocity reference"):
        check_walk(reference_for_path("straight", steps=3), [CommandChange(1.0, None)])


# -- 12: one documented limit on the walk's length ----------------------------------------------
def test_the_longest_walk_is_one_documented_limit(capsys, no_sim):
    assert MAX_WALK_S == runner.MAX_WALK_S == 600.0
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "at most 600 s" in " ".join(capsys.readouterr().out.split())
    too_long = ["--velocity", 0.1, 0, 0, "--duration", 400, "--velocity", 0, 0, 0.1]
    rc, _, err = run_cli(capsys, [*too_long, "--duration", 300])
    assert_bad_input(rc, err, "--duration", "700 s", "at most 600 s")
    rc, _, err = run_cli(capsys, ["--velocity", 0.1, 0, 0, "--duration", 601])
    assert_bad_input(rc, err, "--duration #1", "(0, 600] s")
    rc, _, err = run_cli(capsys, ["--path", "straight", "--steps", 700])
    assert_bad_input(rc, err, "lasts", "at most 600 s")


def test_run_walk_refuses_a_schedule_beyond_its_limit_instead_of_cutting_it():
    ref = reference_for_velocity((0.1, 0.0, 0.0))
    ok = [CommandChange(0.0, (0.1, 0.0, 0.0)), CommandChange(450.0, None)]  # > the old 300 s
    assert check_walk(ref, ok) == ok
    with pytest.raises(ConfigError, match=r"schedule\[1\]\.t = 601.*allowed \[0, 600\] s"):
        run_walk(object(), ref, [CommandChange(0.0, (0.1, 0.0, 0.0)), CommandChange(601.0, None)])
    with pytest.raises(ConfigError, match="max_s"):
        run_walk(object(), ref, ok, max_s=1200.0)


# -- 13: output paths are checked before simulating ---------------------------------------------
@pytest.mark.parametrize(
    "option, name, words",
    [
        ("--video", "walk", [".mp4"]),  # used to crash at the first frame (KeyError: None)
        ("--video", "walk.avi", [".mp4"]),
        ("--json", "m.txt", [".json"]),
        ("--plot", "p.jpg", [".png"]),
        ("--json", "folder.json/", ["is a folder"]),
        ("--video", "afile/v.mp4", ["is not a folder"]),
        ("--plot", "afile/sub/p.png", ["is not a folder"]),
    ],
)
def test_bad_output_paths_exit_2_before_simulating(tmp_path, capsys, no_sim, option, name, words):
    (tmp_path / "folder.json").mkdir()
    (tmp_path / "afile").write_text("a file")
    rc, _, err = run_cli(capsys, ["--path", "straight", "--steps", 3, option, tmp_path / name])
    assert_bad_input(rc, err, option, *words)


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only folder")
def test_an_unwritable_folder_exits_2_before_simulating(tmp_path, capsys, no_sim):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        rc, _, err = run_cli(capsys, ["--json", ro / "m.json"])
    finally:
        ro.chmod(0o700)
    assert_bad_input(rc, err, "--json", "cannot write")


def test_a_short_walk_writes_its_outputs_into_new_folders(tmp_path, capsys):
    js, png = tmp_path / "a" / "b" / "m.json", tmp_path / "c" / "p.png"
    rc, out, _ = run_cli(capsys, ["--path", "straight", "--steps", 3, "--json", js, "--plot", png])
    assert rc == EXIT_WALKED
    metrics = json.loads(js.read_text())
    assert metrics == json.loads(out) and metrics["end_reason"] == "done"
    assert png.stat().st_size > 0


def test_a_walk_whose_planned_zmp_leaves_the_soles_gets_the_walking_clis_note(tmp_path, capsys):
    """Short steps with a 50 ms double support plan the ZMP far outside the soles: the walk CLI
    says so, as the walking CLI does (it said nothing); the default gait gets no note."""
    cfg = tmp_path / "fast.yaml"
    cfg.write_text("gait:\n  ssp_duration: 0.3\n  dsp_duration: 0.05\n")
    _, _, err = run_cli(capsys, ["--path", "straight", "--steps", 3, "--walking-config", cfg])
    assert "note: the planned ZMP leaves the planned support polygon by up to" in err
    _, _, err = run_cli(capsys, ["--path", "straight", "--steps", 3])
    assert "planned ZMP leaves" not in err


# -- exit codes --------------------------------------------------------------------------------
def fake_run_walk(ending, fell):
    def fake(session, reference, schedule=(), recorder=None, **kwargs):
        session.end = ending
        metrics = {"fell": fell, "end_reason": str(ending or "time_limit: 600 s")}
        return WalkResult({}, metrics)

    return fake


def test_a_fall_exits_1_and_still_writes_the_metrics(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(runner, "run_walk", fake_run_walk(Ending(EndReason.FELL, "tilt"), True))
    js = tmp_path / "m.json"
    rc, _, _ = run_cli(capsys, ["--path", "straight", "--steps", 3, "--json", js])
    assert rc == EXIT_FELL
    assert json.loads(js.read_text())["fell"] is True


def test_a_walk_that_does_not_end_is_an_internal_error_not_a_success(capsys, monkeypatch):
    monkeypatch.setattr(runner, "run_walk", fake_run_walk(None, False))
    rc, out, err = run_cli(capsys, ["--path", "straight", "--steps", 3])
    assert rc == EXIT_INTERNAL and out == ""
    assert err.startswith("internal error") and err.count("\n") == 1, err


def test_internal_errors_exit_3_with_one_line(capsys, monkeypatch):
    def boom(*args, **kwargs):
        raise RuntimeError("boom\nsecond line")

    monkeypatch.setattr(runner, "run_walk", boom)
    rc, _, err = run_cli(capsys, ["--path", "straight", "--steps", 3])
    assert rc == EXIT_INTERNAL
    assert err == "internal error (RuntimeError): boom second line\n"


def test_exit_codes_are_documented_in_help_and_readme(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    help_text = capsys.readouterr().out
    text = README.read_text()
    section = text[text.index("## Nominal walking (open loop)") :]
    section = section.split("\n## ", 1)[0]
    for code, word in ((0, "walked"), (1, "fell"), (2, "bad input"), (3, "internal error")):
        assert re.search(rf"\n  {code}  {word}", help_text), (code, help_text)
        assert re.search(rf"{code}\W+{word}", section), (code, word)


# -- 16: gaits and sim configs that cannot be walked are refused before walking ----------------
def test_a_fall_height_above_the_start_pelvis_is_refused(tmp_path, capsys):
    cfg = tmp_path / "sim.yaml"
    cfg.write_text("fall_height_m: 1.0\n")
    rc, out, err = run_cli(capsys, ["--path", "straight", "--steps", 3, "--sim-config", cfg])
    assert_bad_input(rc, err, "fall_height_m = 1.0", "pelvis height")
    assert out == ""


def test_a_swing_height_of_zero_is_refused(tmp_path, capsys, no_sim):
    cfg = tmp_path / "walking.yaml"
    cfg.write_text("gait:\n  swing_height: 0.0\n")
    rc, _, err = run_cli(capsys, ["--walking-config", cfg])
    assert_bad_input(rc, err, "swing_height", "[0.01, 0.15] m")


# -- MUJOCO_GL: set by the CLI before MuJoCo is imported ----------------------------------------
@pytest.mark.slow
def test_video_renders_headless_without_mujoco_gl_in_the_environment(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    code = "import sys, mahru_gym.walk; print('mujoco' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert proc.stdout.strip() == "False", proc.stderr  # the CLI can still choose MUJOCO_GL
    mp4 = tmp_path / "v" / "walk.mp4"
    argv = ["--path", "straight", "--steps", "3", "--video", str(mp4)]
    proc = subprocess.run(
        [sys.executable, "-m", "mahru_gym.walk", *argv], env=env, capture_output=True, text=True
    )
    assert proc.returncode == EXIT_WALKED, proc.stderr
    assert mp4.stat().st_size > 10_000


# -- library errors on user input are the project's classes (still ValueError) ------------------
def test_walking_layer_input_errors_are_mahru_gym_errors():
    import numpy as np

    from mahru_gym.errors import MahruGymError
    from mahru_gym.walking import lipm, wls

    calls = [
        lambda: lipm.omega_of(0.0),
        lambda: wls.build_operator(3.0, (0.8, 0.2), (1.0,)),
        lambda: wls.build_operator(3.0, (0.8, -0.2), (1.0, 1.0)),
        lambda: reference_for_path("straight", steps=3).sample_arrays(np.array([])),
    ]
    for call in calls:
        with pytest.raises(MahruGymError) as info:
            call()
        assert isinstance(info.value, ValueError)  # callers catching ValueError still work


def test_planner_soles_other_than_the_models_are_refused(tmp_path, capsys):
    """The walking config's sole size is the planner's; the MJCF's is the robot's (one source of
    truth): smaller ones planned the soles into each other, and the walk still exited 0."""
    cfg = tmp_path / "fl.yaml"
    cfg.write_text(
        "limits:\n  foot_length: 0.12\n  foot_width: 0.06\n  min_step_width: 0.12\n"
        "  min_foot_clearance: 0\ngait:\n  step_width: 0.12\n"
    )
    assert main(["--walking-config", str(cfg), "--steps", "3"]) == EXIT_BAD_INPUT
    assert "differ from the model's soles 0.220/0.120 m" in capsys.readouterr().err


def test_a_bad_mujoco_gl_is_bad_input():
    env = {**os.environ, "MUJOCO_GL": "bogus"}
    out = subprocess.run(
        [sys.executable, "-m", "mahru_gym.walk", "--steps", "3"],
        capture_output=True, text=True, env=env, timeout=120,
    )  # fmt: skip
    assert out.returncode == EXIT_BAD_INPUT, out.stderr
    assert out.stderr.startswith("error: invalid value for environment variable MUJOCO_GL")


def test_a_push_before_reset_or_in_the_past_is_refused():
    """`reset` clears the pushes, so one scheduled before it was dropped without a word; one
    whose window had passed was accepted and never applied; the world body moves nowhere."""
    from mahru_gym.errors import SessionError
    from mahru_gym.sim.session import WalkSession

    s = WalkSession()
    with pytest.raises(SessionError, match="call reset"):
        s.push(1, [200.0, 0.0, 0.0], 0.2, 0.1)
    s.reset(reference_for_path("straight", steps=3))
    for _ in range(25):
        s.step()
    with pytest.raises(SessionError, match="the current simulated time"):
        s.push(1, [200.0, 0.0, 0.0], 0.1, 0.2)
    with pytest.raises(SessionError, match="0 is the world"):
        s.push(0, [200.0, 0.0, 0.0], 1.0, 0.1)
    s.push(1, [200.0, 0.0, 0.0], s.sim_time, 0.1)  # from now: accepted


def test_a_video_plays_in_real_time_when_captured_less_often_than_its_frame_rate(tmp_path):
    """A 25 fps recorder called at 20 Hz (a 20 Hz policy) repeats frames to keep the clock (it
    wrote one frame per call: 1.25x fast); at 50 Hz it keeps one frame per period."""
    code = (
        "import mujoco, numpy as np, sys\n"
        "from mahru_gym.robot import load_mujoco\n"
        "from mahru_gym.sim.video import VideoRecorder\n"
        "model = load_mujoco(); data = mujoco.MjData(model)\n"
        "for hz in (20, 50):\n"
        "    rec = VideoRecorder(sys.argv[1] + f'/{hz}.mp4', model, width=64, height=48)\n"
        "    for k in range(2 * hz + 1):\n"
        "        rec.maybe_capture(model, data, k / hz)\n"
        "    rec.close(); print(rec.frames)\n"
    )
    env = {**os.environ, "MUJOCO_GL": "egl"}
    proc = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path)], env=env, capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split() == ["51", "51"]  # frames at 0, 0.04, ..., 2.0 s
