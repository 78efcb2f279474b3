"""Bad input gets an error naming the field and its range: evaluation protocols and outputs,
policies' `predict` and loading, env keyword arguments, named walks."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import mahru_gym  # noqa: F401
from mahru_gym.envs.scenarios import max_impulse
from mahru_gym.errors import ConfigError, ObservationError, PlanningError
from mahru_gym.evaluation import (
    Protocol,
    add_probe_arguments,
    evaluate,
    probe_protocol,
    protocol_from_mapping,
)
from mahru_gym.policies import ClassicStabilizer, PolicyError, ZeroResidual, load_policy
from mahru_gym.policies.loading import SHIPPED_DIR
from mahru_gym.walking.paths import named_path
from training.evaluate import main as evaluate_main

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "configs" / "eval" / "tiny.yaml"


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("push_phases", 0.25, "push_phases: expected a list"),
        ("push_phases", ["0.25"], "push_phases: expected a list"),
        ("push_phases", [0.25, 0.25], "two phases are equal"),
        ("push_directions", "left", "push_directions: expected a list of names"),
        ("push_directions", ["left", "left"], "listed twice"),
        ("terrain_amplitudes_m", 0.01, "terrain_amplitudes_m: expected a list"),
        ("command", [0.2, 0.0], "command: expected a list of 3 numbers"),
        ("command", "fast", "command: expected a list of 3 numbers"),
        ("push_tol_ns", float("nan"), "push_tol_ns = nan is out of range"),
        ("push_tol_ns", 1e-20, "push_tol_ns = 1e-20 is out of range"),  # bisected forever
        ("push_tol_ns", "4", "push_tol_ns: expected a number"),
        ("push_duration_s", 0, "push_duration_s = 0 is out of range"),
        ("push_settle_s", 1000, "push_settle_s = 1000 is out of range"),
        ("push_warmup_s", -5, "push_warmup_s = -5 is out of range"),
        ("terrain_seeds", 0, "terrain_seeds = 0 is out of range"),
        ("terrain_seeds", 1.5, "terrain_seeds: expected an integer"),
        ("workers", "2", "workers: expected a number"),
        ("nominal_paths", "turn_left", "nominal_paths: expected a list of names"),
        ("nominal_commands", [["forward", "fast", 0, 0]], "nominal_commands: each entry"),
        ("seed", 2**70, "seed: expected an integer in [0, 2**63)"),
    ],
)
def test_a_bad_protocol_value_is_refused_by_name_when_loaded(key, value, message):
    with pytest.raises(ConfigError) as exc:
        protocol_from_mapping({key: value})
    assert message in str(exc.value)


def test_every_shipped_protocol_and_evaluation_loads():
    from mahru_gym.evaluation import load_protocol

    for f in sorted((ROOT / "configs" / "eval").glob("*.yaml")):
        load_protocol(f)

    def refuse(token):  # NaN / Infinity: Python's json reads them, strict JSON parsers do not
        raise ValueError(f"non-standard JSON token {token}")

    for f in sorted(SHIPPED_DIR.glob("*/evaluation.json")):
        protocol_from_mapping(json.loads(f.read_text(), parse_constant=refuse)["protocol"])


def test_an_empty_push_list_skips_the_push_part():
    """`push_phases: []` used to end in `KeyError: 'push'`; empty lists skip a part, as the
    held-out protocol's `terrain_amplitudes_m: []` does."""
    p = Protocol(push_phases=(), terrain_amplitudes_m=(), nominal_paths=(), workers=1)
    res = evaluate(["zero"], "MahruWalk-v0", {}, p, ("push", "terrain"), progress=False)
    assert res["controllers"] == {"zero": {}}


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--phases", "1.5"], "push_phases: expected a list"),
        (["--directions", "up"], "push_directions"),
        (["--tol", "0"], "push_tol_ns"),
        (["--phases", "a"], "could not convert"),
    ],
)
def test_a_push_probe_names_its_bad_option_as_a_usage_error(capsys, argv, message):
    """The benchmarks' push probes (`evaluation.add_probe_arguments`, `probe_protocol`): a bad
    value is the parser's error, exit status 2 with the key named, not a traceback."""
    import argparse

    ap = argparse.ArgumentParser(prog="probe")
    add_probe_arguments(ap, "forward")
    with pytest.raises(SystemExit) as exc:
        probe_protocol(ap, ap.parse_args(argv))
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_the_bisection_refuses_a_tolerance_below_the_impulses_float_spacing():
    # it bisected forever: hi - lo stops shrinking at adjacent floats (no env is needed to see it)
    with pytest.raises(ConfigError, match="tol_ns"):
        max_impulse(None, None, 0.0, 0.0, hi_ns=40.0, tol_ns=1e-20)
    with pytest.raises(ConfigError, match="hi_ns"):
        max_impulse(None, None, 0.0, 0.0, hi_ns=float("inf"))


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--json", "DIR"], "--json: expected a file name ending in .json"),
        (["--json", "FILE/x.json"], "is not a folder"),
        (["--plot", "FILE"], "--plot: cannot create the folder"),
        (["--video", "x.txt"], "--video: expected a file name ending in .mp4"),
        (["--video", "x.mp4", "--video-impulse", "nan"], "--video-impulse: expected a number"),
        (["--parts", ","], "--parts: no part given"),
    ],
)
def test_evaluate_refuses_bad_outputs_before_it_evaluates(tmp_path, capsys, argv, message):
    """The output paths were used only after the whole evaluation (minutes on the default
    protocol): an `IsADirectoryError` at the end lost it."""
    (tmp_path / "FILE").write_text("")
    argv = [
        str(tmp_path / a) if a in ("DIR", "FILE", "FILE/x.json", "x.txt", "x.mp4") else a
        for a in argv
    ]
    rc = evaluate_main(["--policy", "calm", "--protocol", str(TINY), *argv])
    assert rc == 2
    err = capsys.readouterr().err
    assert message in err and "wall time" not in err


@pytest.fixture(scope="module")
def env():
    return gym.make("MahruWalkRobust-v0")


@pytest.mark.parametrize(
    ("observation", "message"),
    [
        (np.zeros(76), "expected shape (77,) or (batch, 77), got (76,)"),
        (np.zeros((77, 1)), "got (77, 1)"),  # used to return a (77, 6) batch of actions
        (np.full(77, np.nan), "non-finite value at index [0]"),
        (None, "expected real numbers"),
        ("abc", "expected real numbers"),
        # taken before as their numbers: the imaginary part dropped with a warning, 0/1, "1.5"
        (
            np.zeros(77, complex),
            "expected real numbers of shape (77,) or (batch, 77), got ndarray (complex128 values)",
        ),
        (np.zeros(77, bool), "(bool values)"),
        (["1.5"] * 77, "expected real numbers"),
        ([True] + [0.5] * 76, "expected real numbers"),  # a bool NumPy would make 1.0
    ],
)
def test_predict_refuses_a_bad_observation_by_name(env, observation, message):
    for policy in (load_policy("calm"), ZeroResidual(env), ClassicStabilizer(env)):
        with pytest.raises(ObservationError) as exc:
            policy.predict(observation)
        assert message in str(exc.value), type(policy).__name__


def test_predict_takes_real_numbers_in_any_form(env):
    """What the checks above refuse is not numbers; these are, and give the float32 action."""
    z = np.zeros(77)
    policy = load_policy("calm")
    want = policy.predict(z)[0]
    for obs in (z.astype(object), z.astype(np.float16), z.astype(np.int64), list(z),
                [np.float32(0)] * 77, [np.array(0.0)] * 77):  # fmt: skip
        np.testing.assert_array_equal(policy.predict(obs)[0], want)


def test_a_baseline_needs_a_mahru_gym_env():
    with pytest.raises(ObservationError, match="expected a mahru_gym env"):
        ClassicStabilizer(gym.make("CartPole-v1"))


def test_a_wrapper_needs_the_env_its_policy_was_trained_in():
    """Every wrapper refuses, when built, an env whose observations are not its policy's (the
    gate and the stabilizer failed only at their first predict)."""
    from mahru_gym.policies import MirroredPolicy
    from mahru_gym.policies.gate import GatedPolicy
    from mahru_gym.policies.stabilized import StabilizedPolicy

    calm, other = load_policy("calm"), gym.make("MahruWalkRobust-v0", foothold_residual=True)
    for wrapper in (MirroredPolicy, GatedPolicy, StabilizedPolicy):
        with pytest.raises(ObservationError, match=f"{wrapper.__name__}: the policy's obs"):
            wrapper(calm, other)


@pytest.mark.parametrize("name", [None, 123, "", "  "])
def test_load_policy_refuses_a_name_that_is_not_one(name):
    with pytest.raises(PolicyError, match="expected a policy folder"):
        load_policy(name)


@pytest.mark.parametrize(
    ("file", "text", "message"),
    [
        ("checksums.json", "{bad", "checksums.json: unreadable or not JSON"),
        ("checksums.json", "[1]", "expected an object of file name -> SHA-256"),
        (
            "policy.json",
            '{"env_id": "MahruWalkRobust-v0", "env_kwargs": []}',
            "env_kwargs an object",
        ),
        (
            "policy.json",
            '{"env_id": "Nope-v0", "env_kwargs": {}}',
            "'Nope-v0' is not one of this project's envs",
        ),
        (  # a misspelt flag would load the policy without its rule
            "policy.json",
            '{"env_id": "MahruWalkRobust-v0", "env_kwargs": {}, "gatd": true}',
            "unknown key 'gatd' (did you mean 'gated'?); allowed: env_id, env_kwargs",
        ),
    ],
)
def test_a_broken_policy_folder_file_is_refused_by_name(tmp_path, file, text, message):
    d = tmp_path / "p"
    shutil.copytree(SHIPPED_DIR / "calm", d)
    if file == "policy.json":
        (d / "checksums.json").unlink()  # an edited policy.json: no checksums to stop it first
    (d / file).write_text(text)
    with pytest.raises(PolicyError) as exc:
        load_policy(d)
    assert message in str(exc.value)


def test_env_kwargs_take_numpy_numbers_and_refuse_bad_render_sizes():
    e = gym.make("MahruWalkRobust-v0", terrain_amplitude_m=np.float32(0.01))
    assert isinstance(e.unwrapped.config.terrain_amplitude_m, float)
    for kw, message in (
        ({"width": 0}, "width: expected an integer in [16, 4096] px"),
        ({"height": 1.5}, "height: expected an integer"),
        ({"path": ["square"]}, "path: unknown walk"),
        ({"episode_s": 10**400}, "episode_s = "),
        ({"command_vy_max": 0.1}, "[-0.075, 0.075]"),
    ):
        with pytest.raises(ConfigError) as exc:
            gym.make("MahruWalk-v0", **kw)
        assert message in str(exc.value)


def test_reset_refuses_options_it_would_ignore():
    e = gym.make("MahruWalk-v0")
    e.reset(seed=0, options={})  # what wrappers pass
    with pytest.raises(ConfigError, match="reset: options are not used"):
        e.reset(options={"command": (0.1, 0.0, 0.0)})


def test_a_named_walks_step_count_is_checked_by_name():
    with pytest.raises(PlanningError, match=r"steps: expected an integer in \[2, 10000\], got -3"):
        named_path("straight", steps=-3)
    with pytest.raises(PlanningError, match="'square' does not"):
        named_path("square", steps=4)
    assert len(named_path("straight", steps=2).footsteps) >= 3


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--duration", "3"], "--duration: only with --velocity"),
        (["--velocity", "0.1", "0", "0", "--duration", "-1"], "--duration = -1 s is out of range"),
        (["--path", "straight", "--steps", "-3"], "steps: expected an integer in [2, 10000]"),
    ],
)
def test_the_pattern_cli_names_the_bad_option(tmp_path, capsys, argv, message):
    from mahru_gym.walking.cli import main

    assert main([*argv, "--out", str(tmp_path / "p.npz")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "p.npz").exists()


def test_the_walk_cli_refuses_a_named_path_with_a_velocity_command(capsys):
    from mahru_gym.walk import main

    # --path used to be ignored silently
    assert main(["--path", "square", "--velocity", "0.1", "0", "0", "--duration", "2"]) == 2
    assert "--path: a named walk, not with --velocity" in capsys.readouterr().err


def test_a_protocol_takes_numpy_values_and_tuples_of_lists():
    p = Protocol(
        push_tol_ns=np.float32(0.5),
        terrain_seeds=np.int64(3),
        push_phases=np.array([0.25, 0.5]),
        nominal_commands=(["forward", 0.2, 0.0, 0.0],),
    )
    assert p.terrain_seeds == 3 and isinstance(p.terrain_seeds, int)
    assert p.push_phases == (0.25, 0.5) and p.nominal_commands == (("forward", 0.2, 0.0, 0.0),)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"terrain_amplitudes_m": (0.01, 0.01)}, "terrain_amplitudes_m: two are equal"),
        ({"push_phases": (0.1234, 0.1231)}, "push_phases: two phases are equal to 3 decimals"),
        (
            {"nominal_commands": (("a", 0.1, 0, 0), ("a", 0.2, 0, 0))},
            "nominal_commands: a name is listed twice",
        ),
    ],
)
def test_entries_that_would_share_a_result_key_are_refused(kwargs, message):
    # their results were stored under one key ("0.010", "0.123"): merged or overwritten
    with pytest.raises(ConfigError, match=message):
        Protocol(**kwargs)


def test_a_terrain_walk_longer_than_the_terrain_is_refused_before_any_trial():
    p = Protocol(push_phases=(), terrain_episode_s=60.0, nominal_paths=(), workers=1)
    with pytest.raises(ConfigError, match="allowed episode_s <="):
        evaluate(["zero"], "MahruWalk-v0", {}, p, ("push", "terrain"), progress=False)


def test_the_wrapping_policies_check_their_observations_too(env):
    from mahru_gym.policies import MirroredPolicy, StabilizedPolicy

    for policy in (
        MirroredPolicy(ZeroResidual(env), env),
        StabilizedPolicy(ZeroResidual(env), env),
    ):
        with pytest.raises(ObservationError, match="expected real numbers"):
            policy.predict("abc")


def test_predict_is_sb3s_predict_bit_for_bit():
    """`TrainedPolicy.predict` skips SB3's per-call overhead, not its arithmetic: the same
    actions as `model.predict` on the normalized observation, single and batched,
    deterministic and (same torch seed) sampled, and in evaluation mode even after the model
    was put in training mode."""
    import torch

    from mahru_gym.policies.latch import unlatched

    policy = unlatched(load_policy("lean"))  # the shipped `lean` is latched: its network
    rng = np.random.default_rng(0)
    n = policy.observation_space.shape[0]

    def sb3(obs, deterministic=True):
        a, _ = policy.model.predict(policy.normalize(obs), deterministic=deterministic)
        return np.clip(a, -1.0, 1.0).astype(np.float32)

    for scale in (0.1, 1.0, 5.0):
        obs = rng.standard_normal(n) * scale
        batch = rng.standard_normal((4, n)) * scale
        assert np.array_equal(policy.predict(obs)[0], sb3(obs))
        assert np.array_equal(policy.predict(batch)[0], sb3(batch))
        assert policy.predict(batch)[0].shape == (4, *policy.action_space.shape)
        torch.manual_seed(3)
        sampled = policy.predict(obs, deterministic=False)[0]
        torch.manual_seed(3)
        assert np.array_equal(sampled, sb3(obs, deterministic=False))
    policy.model.policy.set_training_mode(True)
    obs = rng.standard_normal(n)
    ours = policy.predict(obs)[0]
    assert not policy.model.policy.training  # (SB3's predict below would set it too)
    assert np.array_equal(ours, sb3(obs))
