"""A review's findings (2026-12-25), each seen failing before its fix: a push acts on whole
physics steps, so a duration off them applied another impulse than asked for; NumPy seeds and
bad seeds at `reset`; the step that ends in MuJoCo's reset on a warning; pushes scheduled after
the episode or past its end; empty config files that start long jobs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import mahru_gym  # noqa: F401
from mahru_gym.config import load_yaml
from mahru_gym.envs.config import EnvConfig
from mahru_gym.envs.perturbations import draw_push
from mahru_gym.errors import ConfigError, SessionError
from mahru_gym.evaluation import Protocol, evaluate
from mahru_gym.sim.session import physics_steps
from training.evaluate import main as evaluate_main
from training.train import main as train_main


def _impulse_counter(s, body_id: int):
    """Count on session `s` the force x time its physics steps really get on `body_id` [N s]
    (world frame), from each segment's `xfrc_applied` and its step count; the returned
    function gives the sum so far."""
    h = float(s.model.opt.timestep)
    total = np.zeros(3)
    real = s._advance

    def counted(k, last):
        total[:] += s.data.xfrc_applied[body_id, :3] * k * h
        real(k, last)

    s._advance = counted
    return lambda: total.copy()


def _applied_impulse(env, steps: int, action=None) -> tuple[np.ndarray, list]:
    """Step `env`: the impulse its physics steps got on the torso (`_impulse_counter`) and the
    push records the env reported."""
    total = _impulse_counter(env.unwrapped.session, env.unwrapped.torso_id)
    records = []
    a = np.zeros(env.action_space.shape) if action is None else action
    for _ in range(steps):
        env.step(a)
        last = env.unwrapped.last_push  # also a push shorter than a step (info["push"]: not)
        if last is not None and last not in records:
            records.append(last)
    return total(), records


def test_physics_steps_takes_whole_steps_only():
    assert physics_steps(0.1, 0.001) == 100
    assert physics_steps(0.001, 0.001) == 1
    assert physics_steps(0.0005, 0.001) is None
    assert physics_steps(0.0015, 0.001) is None
    assert physics_steps(1e-10, 0.001) is None
    assert physics_steps(0.0101, 0.001) is None


def test_a_scheduled_push_applies_force_times_duration_from_an_off_grid_start():
    env = gym.make("MahruWalk-v1", episode_s=2.0)
    env.reset(seed=0)
    env.step(np.zeros(6))
    # 13 whole steps, from a start between two physics steps
    env.unwrapped.schedule_push((30.0, -20.0, 0.0), 0.013, start_s=0.5004, frame="world")
    total, records = _applied_impulse(env, 40)
    np.testing.assert_allclose(total, [30.0 * 0.013, -20.0 * 0.013, 0.0], rtol=1e-12, atol=1e-12)
    assert len(records) == 1
    assert records[0]["impulse_ns"] == pytest.approx(np.hypot(30.0, 20.0) * 0.013, rel=1e-12)


@pytest.mark.parametrize("duration", [0.0005, 0.0015, 1e-10, 0.0101])
def test_a_push_duration_off_the_physics_steps_is_refused(duration):
    env = gym.make("MahruWalk-v1", episode_s=2.0)
    env.reset(seed=0)
    with pytest.raises(ConfigError, match=r"whole number of physics steps of 0\.001 s"):
        env.unwrapped.schedule_push((0.0, 100.0, 0.0), duration)
    s = env.unwrapped.session
    with pytest.raises(SessionError, match=r"whole number of physics steps of 0\.001 s"):
        s.push(env.unwrapped.torso_id, (0.0, 100.0, 0.0), s.sim_time, duration)


def test_random_push_durations_are_rounded_to_whole_steps_and_apply_their_impulse():
    c = EnvConfig(push_duration_min_s=0.0102, push_duration_max_s=0.0197)
    rng = np.random.default_rng(3)
    draws = [draw_push(rng, c, 0.0, 0.001) for _ in range(200)]
    assert all(physics_steps(d.duration_s, 0.001) is not None for d in draws)
    assert {round(d.duration_s * 1000) for d in draws} >= {11, 15, 19}
    for d in draws:  # force x duration: the impulse drawn
        assert np.linalg.norm(d.force_heading_n) * d.duration_s == pytest.approx(d.impulse_ns)
    # a duration on the steps stays as drawn (the default 0.1 s: seeded runs unchanged)
    d0 = draw_push(np.random.default_rng(1), EnvConfig(), 0.0, 0.001)
    assert d0.duration_s == 0.1
    # one a hair off them, which the session applies for the whole steps (10 here), is rounded
    # too: drawn as it was, its force x 10 ms fell 9e-5 short of the impulse recorded
    hair = EnvConfig(push_duration_min_s=0.0100009, push_duration_max_s=0.0100009)
    d1 = draw_push(np.random.default_rng(1), hair, 0.0, 0.001)
    assert np.linalg.norm(d1.force_heading_n) * 10 * 0.001 == pytest.approx(d1.impulse_ns, 1e-12)
    # in the env: what the physics steps got is what the push records say
    env = gym.make(
        "MahruWalk-v1",
        pushes=True,
        push_duration_min_s=0.0102,
        push_duration_max_s=0.0197,
        push_interval_min_s=0.3,
        push_interval_max_s=0.5,
        push_impulse_min_ns=1.0,
        push_impulse_max_ns=2.0,
        episode_s=4.0,
    )
    env.reset(seed=4)
    total, records = _applied_impulse(env, 150)
    assert len(records) >= 4
    assert all(physics_steps(r["duration_s"], 0.001) is not None for r in records)
    expect = sum(np.array(r["force_n"]) * r["duration_s"] for r in records)
    np.testing.assert_allclose(total, expect, rtol=1e-9, atol=1e-12)


def test_the_protocol_push_duration_must_be_whole_physics_steps():
    p = Protocol(push_duration_s=0.0005, terrain_amplitudes_m=(), nominal_paths=(), workers=1)
    with pytest.raises(ConfigError, match=r"push_duration_s = 0\.0005: expected a whole number"):
        evaluate(["zero"], "MahruWalk-v1", {}, p, ("push",), progress=False)


def test_reset_takes_numpy_seeds_and_names_a_bad_one():
    env = gym.make("MahruWalkRobust-v1", episode_s=1.0)
    a, _ = env.reset(seed=3)
    b, _ = env.reset(seed=np.int64(3))
    np.testing.assert_array_equal(a, b)
    for bad in (-1, 1.5, "1", True, np.float64(2.0)):
        with pytest.raises(ConfigError, match="reset: seed: expected None or an integer >= 0"):
            env.reset(seed=bad)
    for bad in ([], 0, "x"):
        with pytest.raises(ConfigError, match="reset: options are not used by this env"):
            env.reset(options=bad)
    env.reset(options={})  # what wrappers pass


def test_a_step_that_mujoco_resets_reports_the_time_reached_and_the_fall_term_only():
    env = gym.make("MahruWalk-v1", episode_s=3.0)
    env.reset(seed=0)
    for _ in range(10):
        env.step(np.zeros(6))
    before = env.unwrapped.sim_time
    env.unwrapped.schedule_push((0.0, 1e7, 0.0), 0.1)
    _, reward, terminated, truncated, info = env.step(np.zeros(6))
    assert terminated and not truncated
    assert info["failure"] == "diverged" and "MuJoCo warning" in info["failure_detail"]
    assert info["sim_time"] == pytest.approx(before + 0.02, abs=1e-9)
    w_fall = env.unwrapped.config.w_fall
    assert reward == -w_fall
    assert info["reward_terms"]["fall"] == -w_fall
    assert all(v == 0.0 for k, v in info["reward_terms"].items() if k != "fall")


def test_a_push_after_the_episode_or_past_its_end_is_refused():
    env = gym.make("MahruWalk-v1", episode_s=0.5)
    env.reset(seed=0)
    with pytest.raises(ConfigError, match=r"start_s = 0\.5: after the episode's end"):
        env.unwrapped.schedule_push((0.0, 10.0, 0.0), 0.1, start_s=0.5)
    env.unwrapped.schedule_push((0.0, 10.0, 0.0), 0.1, start_s=0.45)  # inside: accepted
    done = False
    while not done:
        *_, term, trunc, _ = env.step(np.zeros(6))
        done = term or trunc
    with pytest.raises(SessionError, match=r"schedule_push: the episode has ended \(time_limit"):
        env.unwrapped.schedule_push((0.0, 10.0, 0.0), 0.1)


def test_an_empty_config_file_that_starts_a_long_job_is_refused(tmp_path, capsys):
    empty = tmp_path / "empty.yaml"
    empty.write_text("# nothing set\n")
    assert load_yaml(empty) == {}  # the env's sectioned files: empty means the defaults
    with pytest.raises(ConfigError, match="empty.yaml: empty"):
        load_yaml(empty, allow_empty=False)
    braces = tmp_path / "braces.yaml"
    braces.write_text("{}\n")
    assert load_yaml(braces, allow_empty=False) == {}  # all the defaults, said so
    assert train_main(["--config", str(empty), "--run-dir", str(tmp_path / "run")]) == 2
    assert "empty.yaml: empty (no key set)" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()
    argv = ["--policy", "default", "--protocol", str(empty), "--no-baselines"]
    assert evaluate_main(argv) == 2
    assert "empty.yaml: empty (no key set)" in capsys.readouterr().err


def test_a_baseline_given_as_policy_says_it_runs_anyway(capsys):
    for spec in ("zero", "stabilized:stabilizer"):
        assert evaluate_main(["--policy", spec, "--protocol", "configs/eval/tiny.yaml"]) == 2
        err = capsys.readouterr().err
        assert f"--policy {spec}: zero, stabilizer are the baselines" in err
        assert "unless --no-baselines" in err


def test_a_float32_duration_acts_on_its_whole_steps():
    """float32(0.1) is 1.5e-6 steps longer than 100 steps of 1 ms: the window holds 100."""
    env = gym.make("MahruWalk-v1", episode_s=2.0)
    env.reset(seed=0)
    env.step(np.zeros(6))
    env.unwrapped.schedule_push((0.0, 50.0, 0.0), np.float32(0.1), start_s=0.5, frame="world")
    total, _ = _applied_impulse(env, 40)
    np.testing.assert_allclose(total, [0.0, 5.0, 0.0], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("physics_hz", [500.0, 1000.0])
def test_a_push_window_holds_its_whole_steps_at_other_physics_rates(physics_hz):
    """The window's end is set in seconds against the steps' 1e-9 s shift: at 500 Hz a float32
    0.1 s (1.5e-9 s longer) once got 51 steps instead of 50."""
    from mahru_gym.sim.config import SimConfig
    from mahru_gym.sim.session import WalkSession
    from mahru_gym.walking.build import reference_for_path

    s = WalkSession(config=SimConfig(physics_hz=physics_hz, control_hz=50.0))
    s.reset(reference_for_path("straight", steps=3))
    h = float(s.model.opt.timestep)
    torso = s.model.body("torso").id
    total = _impulse_counter(s, torso)
    s.push(torso, (0.0, 40.0, 0.0), 0.2, np.float32(0.1))
    s.push(torso, (0.0, 0.0, 30.0), 0.5 + 0.3 * h, 0.1 + 3e-9)
    while s.sim_time < 0.8:
        s.step()
    np.testing.assert_allclose(total(), [0.0, 4.0, 3.0], rtol=1e-9, atol=1e-12)


def test_the_push_limit_is_the_episode_s_real_end():
    """The episode ends at the first policy step at or after episode_s: at 5 Hz, 0.5 s ends at
    0.6 s, so a push at 0.55 s acts and is accepted; 0.6 s is refused."""
    env = gym.make("MahruWalk-v1", episode_s=0.5, policy_hz=5.0)
    env.reset(seed=0)
    env.unwrapped.schedule_push((0.0, 10.0, 0.0), 0.02, start_s=0.55)
    with pytest.raises(ConfigError, match=r"start_s = 0\.6: after the episode's end"):
        env.unwrapped.schedule_push((0.0, 10.0, 0.0), 0.02, start_s=0.6)
    steps = 0
    while True:
        *_, term, trunc, _ = env.step(np.zeros(6))
        steps += 1
        if term or trunc:
            break
    assert steps == 3 and env.unwrapped.last_push["start_s"] == pytest.approx(0.55)


def test_the_trainer_writes_a_config_that_reads_back_as_written(tmp_path):
    """`yaml.safe_dump` quoted only what YAML 1.1 re-types: `08` and `1e5` came back as
    numbers from `--resume`."""
    from mahru_gym.config import dump_yaml

    data = {"a": "08", "b": "1e5", "c": "0o17", "d": "yes", "e": "1:30", "f": 1e-5, "g": None}
    text = dump_yaml(data)
    (tmp_path / "c.yaml").write_text(text)
    assert load_yaml(tmp_path / "c.yaml") == data
    assert list(load_yaml(tmp_path / "c.yaml")) == list(data)  # the keys in their order


def test_a_pinned_trainer_thread_refuses_more_torch_threads_and_gets_its_cpus_back(
    tmp_path, monkeypatch
):
    import os

    import training.train as tt
    from mahru_gym.errors import MahruGymError
    from training.config import train_config_from_mapping

    base = {"vec_env": "batched", "pin_cpus": True, "torch_threads": 2}
    with pytest.raises(ConfigError, match="torch_threads = 2 would share that CPU"):
        train_config_from_mapping(base)
    train_config_from_mapping({**base, "step_in_main": False})  # the workers only: fine
    if not hasattr(os, "sched_getaffinity") or len(os.sched_getaffinity(0)) < 2:
        pytest.skip("needs two CPUs and an affinity call")
    mine = os.sched_getaffinity(0)
    monkeypatch.delenv("MAHRU_GYM_PIN_CPUS", raising=False)
    pinned = []

    def failing_model(*args, **kwargs):  # a run that fails after its envs are built (pinned)
        pinned.append(os.sched_getaffinity(0))
        raise MahruGymError("the model could not be built")

    monkeypatch.setattr(tt, "new_model", failing_model)
    argv = ["--config", "configs/train/smoke.yaml", "--run-dir", str(tmp_path / "r")]
    argv += ["--set", "vec_env=batched", "--set", "pin_cpus=true", "--set", "n_workers=2"]
    assert train_main([*argv, "--no-progress"]) == 2
    assert len(pinned) == 1 and len(pinned[0]) == 1  # this thread was pinned to one CPU
    assert os.sched_getaffinity(0) == mine  # and has its CPUs back


def test_empty_folder_arguments_and_zero_counts_are_usage_errors(capsys):
    """`--run-dir ''` is `Path('.')`: a run written into the current folder; `--repeats 0` an
    empty median (StatisticsError) after the envs were built."""
    import subprocess
    import sys
    from pathlib import Path

    from training.ship import main as ship_main

    for main, argv in (
        (train_main, ["--config", "configs/train/smoke.yaml", "--run-dir", ""]),
        (train_main, ["--resume", ""]),
        (ship_main, ["", "--name", "x"]),
        (ship_main, ["calm", "--name", "x", "--plots", ""]),
        (evaluate_main, ["--policy", "default", "--plot", ""]),
    ):
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 2
        assert "expected a folder path, got ''" in capsys.readouterr().err
    root = Path(__file__).resolve().parents[1]
    for argv in (["bench_pinning.py", "--repeats", "0"], ["bench_env.py", "--steps", "-1"]):
        out = subprocess.run(
            [sys.executable, str(root / "benchmarks" / argv[0]), *argv[1:]],
            capture_output=True,
            text=True,
            cwd="/",
            timeout=120,
        )
        assert out.returncode == 2 and "expected an integer >= 1" in out.stderr, out.stderr


def test_the_probes_default_protocol_is_the_checkouts_wherever_they_run(tmp_path, monkeypatch):
    import argparse
    from pathlib import Path

    from mahru_gym.evaluation import add_probe_arguments, load_protocol

    monkeypatch.chdir(tmp_path)  # not the repository root
    p = argparse.ArgumentParser()
    add_probe_arguments(p, "forward")
    default = Path(p.parse_args([]).protocol)
    assert default.is_absolute() and default.parts[-3:] == ("configs", "eval", "default.yaml")
    load_protocol(default)


def test_a_bool_inside_an_action_list_is_refused():
    """NumPy casts [True, 0.0, ...] to numbers: the bool was taken as 1.0."""
    env = gym.make("MahruWalk-v1", episode_s=1.0)
    env.reset(seed=0)
    for bad in (
        [True, 0, 0, 0, 0, 0],
        (0.0, np.bool_(False), 0, 0, 0, 0),
        [0.0, 0, np.array(True), 0, 0, 0],  # a 0-d bool array: NumPy casts it too
    ):
        with pytest.raises(SessionError, match="got a bool among them"):
            env.step(bad)
    env.step([0.0, 0, 0, 0, 0, 0])  # numbers in a list: fine


@pytest.mark.parametrize(
    "argv, message",
    [
        (["timing_rule.py", "--gains", "abc"], "--gains: expected comma-separated numbers"),
        (["step_timing.py", "--rates", "1,nan"], "--rates: expected finite numbers"),
        (["push_failure.py", "--eval", "/nonexistent.json"], "--eval /nonexistent.json: cannot"),
        (["walk_all_paths.py", "--json", "/proc/x/y.json"], "--json: cannot write"),
        (["push_failure.py", "--eval", "x.json", "--phases", "abc"], "--phases: expected"),
        (["tune_stabilizer.py", "--passes", "0"], "--passes: expected an integer >= 1"),
    ],
)
def test_benchmark_arguments_are_usage_errors_before_any_run(argv, message):
    """ValueError / FileNotFoundError tracebacks before, and walk_all_paths ran every walk first."""
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / argv[0]
    out = subprocess.run(
        [sys.executable, str(script), *argv[1:]], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 2 and message in out.stderr, out.stderr
    assert "Traceback" not in out.stderr


def test_a_push_shorter_than_a_policy_step_is_in_that_steps_info():
    """info["push"] was set only while a push acted at the step's end: a 5 ms push inside a
    20 ms policy step acted on the robot and never appeared (only `last_push` had it)."""
    env = gym.make("MahruWalk-v1", episode_s=2.0)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, np.float32)
    env.step(zero)  # t = 0.02 s
    env.unwrapped.schedule_push((40.0, 0.0, 0.0), 0.005, start_s=0.025, frame="world")
    pushes = [env.step(zero)[4]["push"] for _ in range(3)]
    assert pushes[0] is not None and pushes[0]["start_s"] == pytest.approx(0.025)
    assert pushes[0]["impulse_ns"] == pytest.approx(0.2)
    assert pushes[1] is None and pushes[2] is None  # over: not reported again
    # one across a step's end: in the step it acts at the end of, as before (not in the next,
    # where it ends 5 ms in)
    env.unwrapped.schedule_push((40.0, 0.0, 0.0), 0.01, start_s=0.095, frame="world")
    assert [env.step(zero)[4]["push"] is not None for _ in range(3)] == [True, False, False]


def test_a_push_released_for_a_start_the_step_never_reached_is_not_reported():
    """A step that ends diverged (a non-finite servo command) before a push released in it
    begins: the push never acted, so it is not the step's info["push"]."""
    env = gym.make("MahruWalk-v1", episode_s=2.0)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, np.float32)
    env.step(zero)
    u = env.unwrapped
    u.schedule_push((40.0, 0.0, 0.0), 0.005, start_s=0.035, frame="world")
    compute_at = u.session.controller.compute_at

    def non_finite(*args, **kwargs):
        out = compute_at(*args, **kwargs)
        out.ctrl[:] = np.nan
        return out

    u.session.controller.compute_at = non_finite
    _, _, terminated, _, info = env.step(zero)
    assert terminated and info["failure"] == "diverged"
    assert info["sim_time"] < 0.035 and info["push"] is None
