"""Mend after a review of the evaluation (`mahru_gym.evaluation`, `training.evaluate`) and the
classic stabilizer's batched state. Each test was seen failing on the code before the mend."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import mahru_gym  # noqa: F401
from mahru_gym import evaluation
from mahru_gym.errors import ConfigError, MahruGymError
from mahru_gym.policies import ClassicStabilizer
from mahru_gym.policies.loading import SHIPPED_DIR
from training.evaluate import build_parser
from training.evaluate import main as evaluate_main

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "configs" / "eval" / "tiny.yaml"


@pytest.fixture
def no_trials(monkeypatch):
    """`evaluation._pool_map` replaced: a trial job reaching it fails the test."""

    def refuse(fn, jobs, workers, progress):
        raise AssertionError(f"a trial ran: {fn.__name__} with {len(jobs)} jobs")

    monkeypatch.setattr(evaluation, "_pool_map", refuse)


def _copy(name: str, dst: Path, **flags) -> Path:
    """A copy of a shipped policy with its `policy.json` flags changed (no checksums)."""
    shutil.copytree(SHIPPED_DIR / name, dst)
    (dst / "checksums.json").unlink()
    meta = json.loads((dst / "policy.json").read_text())
    (dst / "policy.json").write_text(json.dumps({**meta, **flags}))
    return dst


# 1 --------------------------------------------------------------------------------------------
def test_a_controller_given_twice_is_refused_before_any_trial(no_trials, capsys, monkeypatch):
    """`zero` twice merged into one result (terrain counts added up: [2, 2] of 1 seed); a
    shipped name and its folder, or two spellings of one folder, are one controller too."""
    monkeypatch.chdir(ROOT)  # the relative folder below
    protocol = evaluation.load_protocol(TINY)
    with pytest.raises(ConfigError, match=r"^zero: given twice; give each controller once"):
        evaluation.evaluate(["zero", "zero"], "MahruWalk-v0", {}, protocol, ("terrain",), False)
    folder = str(SHIPPED_DIR / "default")
    rel = str((SHIPPED_DIR / "default").relative_to(ROOT))
    for a, b in (
        ("default", folder),
        ("stabilized:default", f"stabilized:{rel}/"),
        ("mean:default+symmetric", f"mean:{folder} + symmetric"),
        ("stabilized:zero", "stabilized:zero"),
    ):
        with pytest.raises(ConfigError, match="the same controller as|given twice"):
            evaluation.check_distinct([a, "stabilizer", b])
    evaluation.check_distinct(["zero", "stabilizer", "stabilized:zero", "default", "symmetric"])
    # the command line names both options, before loading or running anything
    args = ["--policy", "default", "--policy", rel, "--protocol", str(TINY), "--parts", "push"]
    assert evaluate_main(args) == 2
    err = capsys.readouterr().err
    assert f"--policy {rel}: the same controller as --policy default ({folder})" in err


# 2 --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("latched:zero", "no torso residual"),
        ("latched-sagittal:stabilizer", "no torso residual"),
        ("mirrored:stabilizer", "keeps a state over the steps"),
        ("stabilized:", "expected a policy folder"),
        ("mean:default", "at least 2 policies"),
    ],
)
def test_a_bad_wrapper_spec_fails_before_any_job(no_trials, spec, message):
    """Built only in the workers, a bad spec failed after the baselines' trials (on the default
    protocol, all 64 of their bisections); now every spec is built once up front, in an env of
    the protocol, with the worker's error."""
    protocol = evaluation.load_protocol(TINY)
    with pytest.raises(MahruGymError, match=message) as up_front:
        evaluation.evaluate(["zero", "stabilizer", spec], "MahruWalk-v0", {}, protocol, ("push",))
    env = gym.make("MahruWalk-v0", **evaluation.push_env_kwargs({}, protocol))
    with pytest.raises(MahruGymError) as in_worker:
        evaluation.make_controller(spec, env)
    assert str(up_front.value) == str(in_worker.value)


def test_the_command_line_refuses_a_bad_wrapper_before_any_job(no_trials, capsys):
    args = ["--policy", "latched:calm", "--protocol", str(TINY), "--parts", "push"]
    assert evaluate_main(args) == 2
    assert "error: LatchedLeanPolicy: the env has no torso residual" in capsys.readouterr().err


# 3 --------------------------------------------------------------------------------------------
def test_a_second_stabilizer_anywhere_down_the_wrapper_chain_is_refused(tmp_path):
    """Only one wrapper deep was looked at: `stabilized:latched:stabilized:X`, a run trained
    stabilized under `latched:`, and an ensemble of stabilized runs got a second stabilizer."""
    torso = gym.make("MahruWalk-v1", torso_residual=True)
    assert evaluation.make_controller("stabilized:latched:zero", torso)  # one stabilizer: fine
    for spec in ("stabilized:latched:stabilized:zero", "stabilized:stabilizer"):
        with pytest.raises(ConfigError, match=r"the policy acts with the stabilizer already"):
            evaluation.make_controller(spec, torso)
    off = {"latched": False, "latched_sagittal": False}
    run = _copy("lean", tmp_path / "lean_stab", stabilized=True, **off)  # trained stabilized
    env = gym.make(
        "MahruWalkRobust-v1", **json.loads((run / "policy.json").read_text())["env_kwargs"]
    )
    evaluation.make_controller(f"latched:{run}", env)  # its own stabilizer only: fine
    with pytest.raises(ConfigError, match=r"^stabilized:latched:.*stabilizer already"):
        evaluation.make_controller(f"stabilized:latched:{run}", env)
    a = _copy("symmetric", tmp_path / "a", stabilized=True)
    b = _copy("symmetric", tmp_path / "b", stabilized=True)
    env = gym.make(
        "MahruWalkRobust-v0", **json.loads((a / "policy.json").read_text())["env_kwargs"]
    )
    evaluation.make_controller(f"mean:{a}+{b}", env)  # each member one stabilizer: fine
    with pytest.raises(ConfigError, match=r"^stabilized:mean:.*stabilizer already"):
        evaluation.make_controller(f"stabilized:mean:{a}+{b}", env)


# 4 --------------------------------------------------------------------------------------------
def test_the_flat_parts_zero_the_training_envs_slope(monkeypatch):
    """The flat push and nominal walks (and the terrain walks, on the protocol's ground) zero
    `terrain_slope_rad` as the env's own calm episodes do; no shipped policy has a slope, so
    none of their numbers moves."""
    for meta in SHIPPED_DIR.glob("*/policy.json"):
        assert "terrain_slope_rad" not in json.loads(meta.read_text())["env_kwargs"], meta
    sloped = {"terrain_slope_rad": 0.03, "foothold_residual": True}
    protocol = evaluation.load_protocol(TINY)
    assert evaluation.flat_env_kwargs(sloped)["terrain_slope_rad"] == 0.0
    assert evaluation.push_env_kwargs(sloped, protocol)["terrain_slope_rad"] == 0.0
    assert evaluation.terrain_env_kwargs(sloped, protocol, 0.01)["terrain_slope_rad"] == 0.0
    seen: list = []
    monkeypatch.setattr(evaluation, "_pool_map", lambda fn, jobs, *a: seen.extend(jobs) or [])
    for kwargs in (sloped, {"terrain_slope_rad": 0.03}):  # velocity commands and named paths
        evaluation.evaluate(["zero"], "MahruWalk-v0", kwargs, protocol, ("terrain", "nominal"))
    assert len(seen) == 4 and all(job[1]["terrain_slope_rad"] == 0.0 for job in seen)


# 5 --------------------------------------------------------------------------------------------
def test_a_batched_stabilizer_call_leaves_the_single_observation_state_alone():
    """A batch wrote its last row's filter state into the single-observation state (8e-4 in the
    next single action); the single observations' walk and each row's are now apart."""
    env = gym.make("MahruWalk-v0")
    obs, _ = env.reset(seed=0)
    walk = [obs]
    zero = np.zeros(env.action_space.shape, np.float32)
    for _ in range(101):
        obs, *_ = env.step(zero)
        walk.append(obs)
    alone, batched = ClassicStabilizer(env), ClassicStabilizer(env)
    for o in walk[:100]:
        np.testing.assert_array_equal(alone.predict(o)[0], batched.predict(o)[0])
    rows = np.stack([walk[3], walk[60]])
    row_a, row_b = ClassicStabilizer(env), ClassicStabilizer(env)  # one per row
    for _ in range(2):
        got = batched.predict(rows)[0]
        np.testing.assert_array_equal(got[0], row_a.predict(rows[0])[0])
        np.testing.assert_array_equal(got[1], row_b.predict(rows[1])[0])
    np.testing.assert_array_equal(alone.predict(walk[100])[0], batched.predict(walk[100])[0])


# 6 --------------------------------------------------------------------------------------------
def test_the_seed_is_documented_as_what_it_reaches():
    """`--seed` said it chose the randomized robot only; it seeds the push and terrain trials
    (their ground and sensor noise too), and the nominal walks are always seeded 0."""
    seed = next(a for a in build_parser()._actions if a.dest == "seed")
    for words in ("push trial", "terrain walks", "sensor noise", "nominal walks are always"):
        assert words in seed.help, words
    assert "seeded 0" in seed.help
    assert "nominal walks always reset\nwith seed 0" in evaluation.__doc__
    assert "nominal walks are always seeded 0" in evaluation.evaluate.__doc__


def test_the_json_output_is_standard_json(tmp_path):
    """A foothold env's velocity-command walks have no final position error (NaN): `--json`
    writes it as null, so a strict parser reads the file (it held `NaN` tokens)."""
    from training.evaluate import json_safe

    assert json_safe({"a": [1.0, float("nan"), (float("inf"), 2)], "b": "x"}) == {
        "a": [1.0, None, [None, 2]],
        "b": "x",
    }
    out = tmp_path / "e.json"
    argv = ["--policy", "foothold", "--no-baselines", "--protocol", str(TINY), "--parts", "nominal"]
    assert evaluate_main([*argv, "--json", str(out)]) == 0

    def refuse(token):
        raise ValueError(f"non-standard JSON token {token}")

    res = json.loads(out.read_text(), parse_constant=refuse)
    (walks,) = (c["nominal"] for c in res["controllers"].values())
    walk = walks["forward"]
    assert walk["final_position_error_m"] is None and walk["com_rms_error_m"] > 0.0


def test_a_policy_trained_on_a_slope_is_evaluated_on_the_flat_protocols():
    """The protocols zero the slope, which `make_env` refused as a key a protocol may not
    change: a policy trained on an incline could not be evaluated at all."""
    from mahru_gym.policies import load_policy

    p = load_policy("calm")
    p.env_kwargs = {**p.env_kwargs, "terrain_slope_rad": 0.02}
    env = p.make_env(terrain_slope_rad=0.0, pushes=False)
    assert env.unwrapped.config.terrain_slope_rad == 0.0
    env.close()


class _Recorder(gym.Wrapper):
    """Records every observation and `qpos` the env hands out."""

    def __init__(self, env):
        super().__init__(env)
        self.log = []

    def reset(self, **kw):
        obs, info = self.env.reset(**kw)
        self.log = [(obs.copy(), self.env.unwrapped.data.qpos.copy())]
        return obs, info

    def step(self, action):
        out = self.env.step(action)
        self.log.append((out[0].copy(), self.env.unwrapped.data.qpos.copy()))
        return out


@pytest.mark.parametrize("spec", ["zero", "stabilizer", "default"])
def test_a_push_trial_is_the_same_after_other_trials_in_its_env_and_controller(spec):
    """The protocol reuses one env and controller for every trial of a worker (the bisection,
    the cells): a trial must not depend on what ran before it. One trial in a fresh env and
    controller against the same trial after a survived push and a fall elsewhere in the same
    env and controller: the same observations and `qpos` bit for bit, the same outcome (the
    zero residual, the stabilizer with its integrators, `default` with its gate and latches).
    Without the gate's reset at a new episode, `default`'s trial differs."""
    from mahru_gym.envs.scenarios import push_trial
    from mahru_gym.evaluation import (
        DIRECTIONS,
        controller_env_kwargs,
        load_protocol,
        make_controller,
        push_env_kwargs,
        push_trial_kwargs,
    )
    from mahru_gym.policies import load_policy

    p = load_protocol(ROOT / "configs" / "eval" / "default.yaml")
    pol = load_policy("default")
    kw = controller_env_kwargs(spec, push_env_kwargs(pol.env_kwargs, p))
    tk = push_trial_kwargs(p)
    runs = []
    # the fall last: a controller's state at a fall (the gate open, a latch playing, the
    # stabilizer's integrators wound up) is what a missing reset would carry into the trial
    for before in ([], [(5.0, "forward", 0.75), (40.0, "left", 0.5)]):
        env = _Recorder(gym.make(pol.env_id, **kw))
        ctl = make_controller(spec, env)
        outcomes = [push_trial(env, ctl, i, DIRECTIONS[d], ph, **tk) for i, d, ph in before]
        assert outcomes in ([], [True, False])  # a survived push, then a fall, before it
        ok = push_trial(env, ctl, 12.0, DIRECTIONS["left"], 0.25, **tk)
        runs.append((ok, env.log))
        env.close()
    (ok_a, log_a), (ok_b, log_b) = runs
    assert ok_a == ok_b and len(log_a) == len(log_b) > 200
    for (oa, qa), (ob, qb) in zip(log_a, log_b, strict=True):
        assert np.array_equal(oa, ob) and np.array_equal(qa, qb)


def test_a_nominal_walk_ended_by_a_non_finite_first_action_is_a_fall_not_a_crash(monkeypatch):
    """A controller whose first action is NaN ends the walk at its start (the env's
    "non-finite action"): its nominal row says it fell, with no plan rate (a division by the
    walk's zero duration ended the whole evaluation)."""

    class NanController:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.full(6, np.nan, dtype=np.float32), None

    env = gym.make("MahruWalk-v0", path="straight")
    monkeypatch.setattr(evaluation, "_setup", lambda env_id, kwargs, spec: (env, NanController()))
    spec, path, m = evaluation._nominal_job(
        ("MahruWalk-v0", {"path": "straight"}, "nan", "straight")
    )
    assert (spec, path, m["fell"], m["duration_s"]) == ("nan", "straight", True, 0.0)
    assert np.isnan(m["plan_rate"])


def test_a_terrain_walk_too_long_for_the_terrain_names_the_protocols_key(no_trials):
    """The env refuses an episode that may walk off its terrain by its own key, `episode_s`,
    which a protocol does not have: the error names `terrain_episode_s`, before any trial."""
    protocol = dataclasses.replace(evaluation.load_protocol(TINY), terrain_episode_s=300.0)
    want = (
        r"^the protocol's terrain walks \(their episode_s is terrain_episode_s = 300 s, at the "
        r"protocol's command\): "
        r"episode_s = 300.0 s: .*allowed episode_s"
    )
    with pytest.raises(ConfigError, match=want):
        evaluation.evaluate(["zero"], "MahruWalk-v0", {}, protocol, ("terrain",), False)


@pytest.mark.parametrize("target", [0.0, 0.25, 0.5, 0.75])
def test_a_push_starts_at_its_phase_not_one_policy_step_later(target):
    """The quarter strides lie on the 50 Hz policy grid, so a push trial's push starts at the
    policy step whose gait phase is its target (to float rounding). The env's phase lands a
    hair short of them (0.24999999999998535) or holds at `1 - 1e-9` of a half stride until the
    lift-off shows, and the push came one step (0.01 of a stride) late."""
    from mahru_gym.envs.scenarios import push_trial
    from mahru_gym.policies import ZeroResidual

    env = gym.make("MahruWalk-v0", command=(0.2, 0.0, 0.0))
    u = env.unwrapped
    at = []
    real = u.schedule_push

    def recorded(*a, **k):
        at.append(u.gait_phase)
        return real(*a, **k)

    u.schedule_push = recorded
    assert push_trial(env, ZeroResidual(env), 1.0, 0.0, target, warmup_s=4.0, settle_s=0.1)
    assert len(at) == 1
    off = (at[0] - target) % 1.0
    assert min(off, 1.0 - off) < 1e-6, f"pushed at phase {at[0]!r} for {target}"


def test_phase_crossed_counts_one_crossing_once_through_holds_and_wraps():
    """`phase_crossed(prev, now, target)`: forward modulo 1, `prev` excluded and `now` included,
    both to 1e-6 of a stride, so a reading a hair short of the target counts as there and the
    next step does not count it again (a second hit re-pushed in scripts that loop on it)."""
    from mahru_gym.envs.scenarios import phase_crossed

    h = 1.0 - 5e-10  # the env's hold just short of the next lift-off
    short = 0.24999999999998535  # the env's float phase at a quarter stride
    hits = [
        ((0.24, short, 0.25), True),  # a hair short counts as there
        ((short, 0.26, 0.25), False),  # ... once
        ((0.99, h, 0.0), True),  # the hold before the lift-off is the wrap
        ((h, h, 0.0), False),
        ((h, 0.005, 0.0), False),
        ((0.99, 0.005, 0.0), True),  # wrapping past it
        ((0.3, 0.3, 0.3), False),  # no motion, no crossing
        ((0.0, 0.0, 0.0), False),
        ((0.11, 0.12, 0.125), False),
        ((0.12, 0.13, 0.125), True),
        ((0.9, 0.95, 0.5), False),
        ((0.95, 0.05, 0.99), True),
        ((0.24, 0.26, 1.25), True),  # targets read modulo 1
        ((0.74, 0.76, -0.25), True),
    ]
    for (prev, now, target), want in hits:
        assert phase_crossed(prev, now, target) is want, (prev, now, target)


def test_trials_run_in_this_process_give_its_torch_threads_back(monkeypatch):
    """With one worker the trials run in the calling process at one torch thread (`_env`); the
    caller's thread count comes back after them (a `--video` or a training after an in-process
    evaluation ran single-threaded)."""
    import torch

    from mahru_gym import evaluation

    monkeypatch.setattr(evaluation, "_ENVS", {})  # the first use in this process
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        seen = evaluation._pool_map(
            lambda job: (
                evaluation._env("MahruWalk-v1", {"episode_s": 1.0}),
                torch.get_num_threads(),
            )[1],
            [0, 1],
            1,
            None,
        )
        assert seen == [1, 1]  # the trials at one thread
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
        for env in evaluation._ENVS.values():
            env.close()
