"""The disturbance gate around a policy (`policies.gate`): the zero residual until the robot is
disturbed, the policy after."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest

from mahru_gym.envs.scenarios import phase_crossed
from mahru_gym.errors import ConfigError
from mahru_gym.evaluation import make_controller
from mahru_gym.policies import ZeroResidual, load_policy
from mahru_gym.policies.gate import GATE, DisturbanceGate, GatedPolicy, GateRule
from mahru_gym.policies.latch import LatchedLeanPolicy
from mahru_gym.policies.loading import FILES, resolve
from tests.conftest import recording


@pytest.fixture(scope="module")
def lean():
    return load_policy("lean")


@pytest.fixture(scope="module")
def flat_env(lean):
    env = lean.make_env(pushes=False, terrain_amplitude_m=0.0, randomize=False, episode_s=12.0)
    yield env
    env.close()


def _obs(layout, err=(0.0, 0.0), phase=(1.0, 0.0), plan=0.2):
    """A synthetic observation: the CoM velocity error `err` [m/s] (x, y) on a planned CoM
    velocity `plan` [m/s] (each horizontal component), a gait phase."""
    o = np.zeros(layout.size)
    o[layout.slices["com_vel_plan"]] = plan
    o[layout.slices["com_vel_meas"].start] = plan + err[0]
    o[layout.slices["com_vel_meas"].start + 1] = plan + err[1]
    o[layout.slices["gait_phase"]] = phase
    return o


def test_the_gate_opens_on_the_error_norm_holds_fades_and_rearms(flat_env):
    layout = flat_env.unwrapped.observation_layout
    dt = 1.0 / flat_env.unwrapped.config.policy_hz
    gate = DisturbanceGate(trigger_ms=0.15, hold_s=0.2, fade_s=0.1)
    rule = GateRule(layout, gate, dt)
    hold, fade = round(0.2 / dt), round(0.1 / dt)
    assert rule.weight(_obs(layout, (0.149, 0.0))) == 0.0 and rule.opened == 0
    assert rule.weight(_obs(layout, (0.0, 0.15), plan=0.0)) == 0.0  # exactly the trigger: not past
    # each component below the trigger, their norm above it: open
    assert rule.weight(_obs(layout, (0.11, -0.11))) == 1.0 and rule.opened == 1
    w = [rule.weight(_obs(layout)) for _ in range(hold + fade + 2)]
    assert w[:hold] == [1.0] * hold  # held while the error stays small
    fading = w[hold : hold + fade]
    assert fading == [1.0 - i / (fade + 1) for i in range(1, fade + 1)]  # METHOD §16
    assert w[hold + fade :] == [0.0, 0.0]  # closed
    # a new pass during the hold restarts it; the count is of openings
    rule.weight(_obs(layout, (-0.3, 0.0)))
    for _ in range(hold - 1):
        rule.weight(_obs(layout))
    assert rule.weight(_obs(layout, (0.0, 0.2))) == 1.0 and rule.opened == 2
    assert [rule.weight(_obs(layout)) for _ in range(hold)] == [1.0] * hold
    # a reset's observation (gait phase exactly 0 before the first lift-off, the plan at rest)
    # closes it: a new episode; while the phase stays there (the first second, the plan
    # moving) the gate holds as anywhere else
    start = (0.0, 1.0)
    assert rule.weight(_obs(layout, phase=start)) > 0.0  # the phase alone: still fading
    assert rule.weight(_obs(layout, phase=start, plan=0.0)) == 0.0 and rule.since is None
    assert rule.weight(_obs(layout, (0.2, 0.0), phase=start)) == 1.0 and rule.opened == 3
    assert [rule.weight(_obs(layout, phase=start)) for _ in range(hold)] == [1.0] * hold


def test_the_gate_closes_at_a_reset_after_an_episode_that_ended_before_lift_off():
    """The gate reset only on *entering* the state before the first lift-off: after an episode
    that ended in that state with the gate open (a fall, a short episode), the next episode
    started with it open, without `episode_start`."""
    p = load_policy("default")
    env = p.make_env(episode_s=0.8, pushes=False)
    try:
        o, _ = env.reset(seed=0)
        env.unwrapped.schedule_push((150.0, 0.0, 0.0), 0.1, start_s=0.3)
        done = False
        while not done:
            a, _ = p.predict(o)
            o, _, term, trunc, _ = env.step(a)
            done = term or trunc
        assert p.opened == 1  # the push opened it before the first lift-off, once
        o, _ = env.reset(seed=1)
        a, _ = p.predict(o)
        assert not a.any()  # closed: the nominal gait
    finally:
        env.close()


def test_bad_gate_settings_are_named():
    for kwargs, field in (
        ({"trigger_ms": -0.1}, "trigger_ms"),
        ({"hold_s": math.nan}, "hold_s"),
        ({"fade_s": True}, "fade_s"),
        ({"trigger_ms": "0.15"}, "trigger_ms"),
        ({"hold_s": 61.0}, "hold_s"),
    ):
        with pytest.raises(ConfigError, match=rf"DisturbanceGate\.{field}: expected a number in"):
            DisturbanceGate(**kwargs)
    assert GATE == DisturbanceGate(0.15, 3.0, 1.0)
    DisturbanceGate(trigger_ms=np.float32(0.2), hold_s=np.int64(2))  # numpy numbers are numbers


def _pushed_walk(ctrl, env, steps, push=None):
    """(observations seen, actions taken, the step of the push) along a walk of `ctrl`;
    `push`: (impulse N s, direction rad), 0.1 s at the first gait phase 0 after 4 s."""
    u = env.unwrapped
    obs, info = env.reset(seed=0)
    prev, pushed = info["gait_phase"], None
    seen, acted = [], []
    for k in range(steps):
        seen.append(obs)
        a, _ = ctrl.predict(obs)
        acted.append(np.asarray(a))
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
        if push is not None and pushed is None and u.sim_time >= 4.0:
            if phase_crossed(prev, info["gait_phase"], 0.0):
                f = push[0] / 0.1
                u.schedule_push((f * math.cos(push[1]), f * math.sin(push[1]), 0.0), 0.1)
                pushed = k + 1
        prev = info["gait_phase"]
    return np.array(seen), np.array(acted), pushed


def test_closed_the_gate_walks_the_nominal_gait_bit_for_bit_and_a_push_opens_it(lean, flat_env):
    gated = GatedPolicy(lean, flat_env)
    obs_g, act_g, _ = _pushed_walk(gated, flat_env, 300)
    obs_z, act_z, _ = _pushed_walk(ZeroResidual(flat_env), flat_env, 300)
    assert gated.opened == 0 and len(obs_g) == 300
    np.testing.assert_array_equal(obs_g, obs_z)  # the same walk: the zero residual's
    assert not act_g.any() and not np.signbit(act_g).any()  # zeros, not -0.0
    # 15 N s forward at phase 0: the gate opens within 0.2 s of the push, and from then on the
    # actions are the wrapped policy's own for the observations it was given
    gated.reset()
    obs, act, pushed = _pushed_walk(gated, flat_env, 400, push=(15.0, 0.0))
    assert gated.opened >= 1 and len(act) == 400  # survived
    k0 = int(np.flatnonzero(np.abs(act).sum(1))[0])
    assert pushed < k0 <= pushed + 10, (pushed, k0)
    lean.reset()  # its latches, fed the same observations again (the gate calls it every step)
    own = [lean.predict(o)[0] for o in obs]
    np.testing.assert_array_equal(act[k0 : k0 + 100], np.array(own)[k0 : k0 + 100])


def test_a_batch_keeps_one_gate_per_row_and_episode_start_closes_it(flat_env):
    layout = flat_env.unwrapped.observation_layout
    n = len(flat_env.unwrapped.observation_layout.action_names)

    class Ones:  # a policy acting 0.5 everywhere (-0.5: negative), counting its calls
        def __init__(self, value=0.5):
            self.value, self.calls, self.resets = value, 0, 0

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            self.calls += 1
            return np.full((*np.shape(obs)[:-1], n), self.value, np.float32), state

        def reset(self):
            self.resets += 1

    errs = [(0.0, 0.0), (0.3, 0.0), (0.0, 0.0), (0.0, 0.0)] + [(0.0, 0.0)] * 250
    rows = [[_obs(layout, e) for e in errs], [_obs(layout) for _ in errs]]
    inner = Ones(-0.5)
    batched = GatedPolicy(inner, flat_env)
    singles = [GatedPolicy(Ones(-0.5), flat_env) for _ in rows]
    for k in range(len(errs)):
        got, _ = batched.predict(np.stack([rows[0][k], rows[1][k]]))
        assert not np.signbit(got[got == 0.0]).any()  # closed: zeros, not -0.0
        for b in range(2):
            np.testing.assert_array_equal(got[b], singles[b].predict(rows[b][k])[0])
    assert singles[0].opened == 1 and singles[1].opened == 0
    assert inner.calls == len(errs)  # called at every step, the gate open or not
    assert got[0, 0] == 0.0 and got[1, 0] == 0.0  # the first row's gate closed again
    batched.reset()  # every row's gate and the wrapped policy's state
    assert inner.resets == 1
    g = GatedPolicy(Ones(), flat_env)
    assert g.predict(_obs(layout, (0.3, 0.0)))[0][0] == 0.5  # acting from the passing step on
    assert g.predict(_obs(layout))[0][0] == 0.5
    assert g.predict(_obs(layout), episode_start=np.array([True]))[0][0] == 0.0
    g.predict(np.stack([_obs(layout, (0.3, 0.0))] * 2))
    a, _ = g.predict(np.stack([_obs(layout)] * 2), episode_start=np.array([True, False]))
    assert a[0, 0] == 0.0 and a[1, 0] == 0.5
    with pytest.raises(ConfigError, match="episode_start has 1 entries for a batch of 2"):
        g.predict(np.stack([_obs(layout)] * 2), episode_start=np.array([True]))


def test_the_gated_flag_loads_outermost_and_ship_writes_it(lean, flat_env, tmp_path, monkeypatch):
    import mahru_gym.policies.loading as loading
    import training.ship as ship

    src = tmp_path / "run"
    src.mkdir()
    for f in (*FILES, "command.txt"):
        shutil.copy2(resolve("lean") / f, src / f)
    meta = json.loads((src / "policy.json").read_text())
    assert "gated" not in meta
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    monkeypatch.setattr(loading, "SHIPPED_DIR", shipped)
    monkeypatch.setattr(ship, "SHIPPED_DIR", shipped)
    assert ship.main([str(src), "--name", "g", "--gated"]) == 0
    written = json.loads((shipped / "g" / "policy.json").read_text())
    assert written["gated"] is True and written["latched"] and written["latched_sagittal"]
    # its command chain: the source's, then the ship command itself
    chain = (shipped / "g" / "command.txt").read_text().splitlines()
    assert chain[:-1] == (src / "command.txt").read_text().splitlines()
    assert chain[0].startswith("python -m training.distill --from robust_v1")
    assert chain[-1] == f"python -m training.ship {src} --name g --gated"
    by = json.loads((shipped / "g" / "ship.json").read_text())
    assert by["command"] == chain[-1] and by["versions"]["mujoco"] and by["git_rev"]
    loaded = load_policy("g")
    assert isinstance(loaded, GatedPolicy) and isinstance(loaded.policy, LatchedLeanPolicy)
    assert loaded.latch_axes == ("lateral", "sagittal") and loaded.env_id == lean.env_id
    # gated already: refused before anything is copied (one line, exit 2)
    assert ship.main([str(shipped / "g"), "--name", "again", "--gated"]) == 2
    assert not (shipped / "again").exists()
    # evaluation specs: the prefix wraps anything once; the mirror average refuses the gate's
    # state
    from mahru_gym.evaluation import split_spec

    assert split_spec("gated:latched:lean") == ("gated:latched:", "lean")
    assert isinstance(make_controller("gated:zero", flat_env), GatedPolicy)
    for twice in ("gated:gated:zero", "gated:stabilized:gated:zero", "gated:g"):
        with pytest.raises(ConfigError, match="GatedPolicy: the policy is gated already"):
            make_controller(twice, flat_env)
    with pytest.raises(ConfigError, match="GatedPolicy keeps a state over the steps"):
        make_controller("mirrored:gated:zero", flat_env)
    (shipped / "g" / "policy.json").write_text(json.dumps({**meta, "gated": "yes"}))
    with pytest.raises(Exception, match="gated = 'yes'; expected true or false"):
        loading.read_meta(shipped / "g")


def test_the_shipped_default_is_lean_behind_the_gate(lean):
    """`load_policy("default")` (v7) is the shipped `lean`'s network and both latches, behind
    the gate: the same model and normalizer files, the same env."""
    from mahru_gym.policies.loading import sha256

    default = load_policy("default")
    assert isinstance(default, GatedPolicy) and default.gate == GATE
    assert isinstance(default.policy, LatchedLeanPolicy)
    assert default.latch_axes == lean.latch_axes == ("lateral", "sagittal")
    assert (default.env_id, default.env_kwargs) == (lean.env_id, lean.env_kwargs)
    for f in ("model.zip", "vecnormalize.pkl"):
        assert sha256(resolve("default") / f) == sha256(resolve("lean") / f), f


def test_a_gated_source_of_training_is_named_and_acts_without_its_gate(tmp_path, capsys):
    """`init_from` and `training.distill --from` take a gated policy's network (and, for the
    distillation, its latches): the gate is dropped, and said so."""
    from training.distill import main as distill_main
    from training.sources import read_init_source

    read_init_source("default")
    assert "init_from default: a gated policy (policy.json: gated: true)" in capsys.readouterr().err
    args = ["--from", "default", "--run-dir", str(tmp_path / "d"), "--steps", "120"]
    assert distill_main([*args, "--iterations", "1", "--n-envs", "2", "--epochs", "1"]) == 0
    err = capsys.readouterr().err
    assert "--from default: a gated policy (policy.json: gated: true)" in err
    assert "--from default: a latched policy" in err  # the gate peeled first, then the latches


def test_the_gated_env_acts_as_the_gated_policy(lean):
    """`GatedEnv` (the gate in the training loop), inside the latches as the trainer nests them,
    steps the env with what the gated `lean` (`GatedPolicy` around both latches) acts for the
    same network and observations, bit for bit: the zero residual before the push, the
    network's scaled action after it opens, through the hold and the fade."""
    from mahru_gym.policies.gate import GatedEnv
    from mahru_gym.policies.latch import SAGITTAL, LatchedEnv, unlatched

    env = lean.make_env(pushes=False, terrain_amplitude_m=0.0, randomize=False, episode_s=12.0)
    rec = recording(env)  # the actions that reach the env
    looped = LatchedEnv(LatchedEnv(GatedEnv(rec)), SAGITTAL)
    acting = GatedPolicy(lean, env)
    net = unlatched(lean)
    u = env.unwrapped
    obs, _ = looped.reset(seed=0)
    weights = []
    for k in range(520):
        if k == 200:
            u.schedule_push((150.0, 0.0, 0.0), 0.1)  # 15 N s forward
        want, _ = acting.predict(obs)
        weights.append(looped.env.env.rule.since)
        obs, _, term, trunc, _ = looped.step(net.predict(obs)[0])
        np.testing.assert_array_equal(rec.last, want)
        if k < 200:
            assert not rec.last.any()  # closed: the zero residual
        assert not (term or trunc), k
    assert acting.opened == 1 and looped.env.env.rule.opened == 1
    assert any(s is not None and s > 150 for s in weights)  # it faded (hold 150 steps)


def test_the_open_gate_env_hands_the_agent_only_the_open_steps(lean):
    """`OpenGateEnv` (`gate_open_only`) outside the latches takes the closed gate's steps
    itself: its reset returns the observation at which the gated `lean` first acts, and then
    the agent sees exactly the gated policy's open steps, their observations, the actions that
    reach the env and the rewards (a step's own plus those of the closed steps after it), bit
    for bit, with the gate's clock run once a step; an episode whose gate never opens is reset
    past; without a `GatedEnv` inside it is refused."""
    import gymnasium as gym

    from mahru_gym.policies.gate import GatedEnv, OpenGateEnv
    from mahru_gym.policies.latch import SAGITTAL, LatchedEnv, unlatched

    kw = dict(terrain_amplitude_m=0.0, randomize=False, episode_s=9.0, push_lateral_scale=0.6)
    kw.update(push_interval_min_s=2.5, push_interval_max_s=3.0)
    kw.update(push_impulse_min_ns=15.0, push_impulse_max_ns=16.0)  # each opens the gate
    short = DisturbanceGate(hold_s=0.5, fade_s=0.2)  # it closes between the pushes
    ref_env = gym.make(lean.env_id, **{**lean.env_kwargs, **kw})
    env = gym.make(lean.env_id, **{**lean.env_kwargs, **kw})
    rec = recording(env)
    opened = OpenGateEnv(LatchedEnv(LatchedEnv(GatedEnv(rec, short)), SAGITTAL))
    acting, net = GatedPolicy(lean, ref_env, short), unlatched(lean)
    walk, rewards, actions, since = [], [], [], []  # the gated lean's walk from the same seed
    times, starts = [], set()  # each step's sim_time, the pushes' start times
    obs, _ = ref_env.reset(seed=3)
    done = False
    while not done:
        a, _ = acting.predict(obs)
        walk.append(obs)
        since.append(acting.rule.since)
        obs, r, term, trunc, info = ref_env.step(a)
        rewards.append(r)
        actions.append(a)
        times.append(info["sim_time"])
        if info["push"] is not None:
            starts.add(info["push"]["start_s"])
        done = term or trunc
    assert trunc and acting.opened >= 2  # survived; opened by two pushes at least
    open_steps = [k for k, a in enumerate(actions) if a.any()]
    assert open_steps[0] > 100 and len(open_steps) < len(walk) - 100  # closed a while between
    obs, info = opened.reset(seed=3)
    assert opened.skipped == open_steps[0]
    assert info["sim_time"] == times[open_steps[0] - 1] and info["episodes_passed"] == 0
    seen = set()  # the pushes the agent's infos report (the trainer's push statistics)
    for i, k in enumerate(open_steps):
        seen |= {p["start_s"] for p in [*info["pushes_passed"], info.get("push")] if p}
        np.testing.assert_array_equal(obs, walk[k])
        assert opened._gate.rule.since == since[k - 1]  # the clock of obs 0..k-1, run once each
        assert len(rec.actions) == k  # the env stepped k times so far
        obs, r, term, trunc, info = opened.step(net.predict(obs)[0])
        np.testing.assert_array_equal(rec.actions[k], actions[k])
        upto = open_steps[i + 1] if i + 1 < len(open_steps) else len(walk)
        assert r == pytest.approx(sum(rewards[k:upto]), rel=1e-12)
        assert info["sim_time"] == times[upto - 1]  # the info of the last step taken
        assert (term or trunc) == (upto == len(walk))
    assert seen == starts and len(starts) >= 2
    assert opened.skipped == len(walk) - len(open_steps)
    np.testing.assert_array_equal(rec.actions, actions)  # the closed steps' zeros too
    # no push, the gate closed all along: reset past the episode (and the next, up to the cap)
    calm = OpenGateEnv(GatedEnv(lean.make_env(pushes=False, episode_s=0.5)), max_resets=3)
    first, _ = calm.env.reset(seed=0)
    with pytest.warns(UserWarning, match="stayed closed through 3 episodes"):
        obs, info = calm.reset(seed=0)
    assert calm.skipped == 3 * 25  # three episodes (25 steps each) passed, the fourth's start
    assert info["episodes_passed"] == 3 and calm.episodes_passed == 3
    assert not np.array_equal(obs, first)  # the seed once: the random stream went on
    # a push that leaves the gate closed is reported with the step that passed it
    held = OpenGateEnv(GatedEnv(lean.make_env(pushes=False, episode_s=4.0)), max_resets=0)
    held.reset(seed=1)
    held.unwrapped.schedule_push((40.0, 0.0, 0.0), 0.1, start_s=1.0)  # 4 N s: stays closed
    held.unwrapped.schedule_push((150.0, 0.0, 0.0), 0.1, start_s=2.0)  # 15 N s: opens it
    _, _, term, trunc, info = held.step(held.action_space.sample() * 0)
    assert not (term or trunc) and 2.0 < info["sim_time"] < 2.4
    passed = [p["start_s"] for p in info["pushes_passed"]]
    assert passed == pytest.approx([1.0, 2.0])
    with pytest.raises(ConfigError, match="OpenGateEnv: the env has no GatedEnv inside"):
        OpenGateEnv(ref_env)
    for e in (ref_env, env, calm, held):
        e.close()


def test_a_run_trained_behind_the_gate_loads_with_it(tmp_path, capsys):
    """`gated: true` trains in `GatedEnv` and says so in the run's policy.json (the
    checkpoint's too), so `load_policy` returns the run behind the gate, also from a run folder
    without policy.json; distilling from it is refused (its config would gate the student)."""
    from pathlib import Path

    from mahru_gym.policies.gate import is_gated
    from training.train import main as train_main

    smoke = Path(__file__).resolve().parents[1] / "configs" / "train" / "smoke.yaml"
    run = tmp_path / "gated"
    args = ["--config", str(smoke), "--run-dir", str(run), "--no-progress"]
    torso = ["--set", "env_kwargs.torso_residual=true"]
    assert train_main([*args, *torso, "--set", "gated=true"]) == 0
    for folder in (run, run / "checkpoint"):
        assert json.loads((folder / "policy.json").read_text())["gated"] is True
    assert is_gated(load_policy(run))
    assert train_main([*args[:2], "--run-dir", str(tmp_path / "b"), "--set", "gated=1"]) == 2
    no_gate = ["--set", "gate_open_only=true"]
    assert train_main([*args[:2], "--run-dir", str(tmp_path / "c"), *no_gate]) == 2
    assert "gate_open_only: true needs gated: true" in capsys.readouterr().err
    # a run folder without policy.json (derived from config.yaml) keeps the gate
    (run / "policy.json").unlink()
    assert is_gated(load_policy(run))
    from training.distill import main as distill_main

    student = ["--teach", "latch", "--from", str(run), "--run-dir", str(tmp_path / "s")]
    small = ["--steps", "120", "--iterations", "1", "--n-envs", "2", "--epochs", "1"]
    assert distill_main([*student, *small]) == 2  # its config would gate the student: refused
    assert "trained behind the disturbance gate" in capsys.readouterr().err


def test_the_trainer_nests_the_rules_in_load_policys_order():
    """`make_env_fn` wraps the env so that a trained network's action passes the rules in the
    order `load_policy` applies them around it (`WRAPPER_FLAGS`, innermost first: the latches,
    the stabilizer, the gate): the env's outermost wrapper acts first on the action, so the
    gate is the innermost, the stabilizer outside it, the latches outermost (the two latches in
    either order: they act on different action entries)."""
    from mahru_gym.policies import StabilizedEnv
    from mahru_gym.policies.gate import GatedEnv
    from mahru_gym.policies.latch import LATCHES, LatchedEnv
    from mahru_gym.policies.loading import WRAPPER_FLAGS
    from training.train import make_env_fn

    kwargs = {"torso_residual": True, "episode_s": 2.0}
    env = make_env_fn("MahruWalk-v1", kwargs, 0, 0, True, LATCHES, True)()
    acting = []  # the rules' flags, in the order they act on an action (outermost first)
    while env is not env.unwrapped:
        if isinstance(env, LatchedEnv):
            acting.append(env.rule.latch.flag)
        elif isinstance(env, StabilizedEnv):
            acting.append("stabilized")
        elif isinstance(env, GatedEnv):
            acting.append("gated")
        env = env.env
    order = [f for f in WRAPPER_FLAGS if f != "mirrored"]  # innermost first around the network
    assert acting[2:] == order[2:] == ["stabilized", "gated"]
    assert set(acting[:2]) == set(order[:2]) == {"latched", "latched_sagittal"}
    # gate_open_only: the closed gate's steps taken outside every rule, inside the Monitor
    from mahru_gym.policies.gate import OpenGateEnv

    pushed = dict(kwargs, pushes=True, push_interval_min_s=0.5, push_interval_max_s=0.6)
    pushed.update(push_impulse_min_ns=30.0, push_impulse_max_ns=30.0)  # reset: 0.5 s, not 50 walks
    env = make_env_fn("MahruWalk-v1", pushed, 0, 0, True, LATCHES, True, True)()
    assert isinstance(env.env, OpenGateEnv) and isinstance(env.env.env, LatchedEnv)


def test_malformed_episode_start_flags_are_named_by_the_outer_wrapper():
    """A review: an empty `episode_start` with a single observation raised a raw IndexError
    from the latch's rows, a two-flag one used its first flag silently, and a scalar flag with
    a batch was named by the inner `LatchedLeanPolicy`. Each is a `ConfigError` naming the
    gate now; one flag (a bool, a one-entry list or array) is accepted."""
    import gymnasium as gym

    p = load_policy("default")
    env = gym.make(p.env_id, **p.env_kwargs)
    obs, _ = env.reset(seed=0)
    for bad in (np.array([], bool), [True, False]):
        with pytest.raises(ConfigError, match="GatedPolicy: episode_start has"):
            p.predict(obs, episode_start=bad)
    with pytest.raises(ConfigError, match="GatedPolicy: episode_start has 1 entries"):
        p.predict(np.stack([obs, obs]), episode_start=True)
    for ok in (True, [True], np.array([False])):
        p.predict(obs, episode_start=ok)
