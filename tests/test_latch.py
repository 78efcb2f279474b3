"""The sensed sideways and fore-and-aft leans on top of a policy (`policies.latch`)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mahru_gym.envs.scenarios import phase_crossed
from mahru_gym.errors import ConfigError
from mahru_gym.evaluation import make_controller
from mahru_gym.policies import load_policy
from mahru_gym.policies.latch import (
    LATERAL,
    SAGITTAL,
    LatchedLeanPolicy,
    LeanLatch,
    unlatched,
)
from tests.conftest import recording


@pytest.fixture(scope="module")
def lean():
    """The shipped `lean`'s network (v3): the shipped policy itself is it, latched."""
    shipped = load_policy("lean")
    assert isinstance(shipped, LatchedLeanPolicy)
    return unlatched(shipped)


def load_policy_json(folder, meta: dict):
    """`load_policy(folder)` after writing `meta` as its policy.json."""
    import json

    (folder / "policy.json").write_text(json.dumps(meta))
    return load_policy(folder)


def _walk(policy, latched, env, steps, push=None, again_s=None):
    """(the policy's own actions, the latched ones, the step of the push) along the latched
    walk; `push`: (impulse N s, direction rad), 0.1 s at the first gait phase 0 after 4 s (and
    again after `again_s`, if given)."""
    u = env.unwrapped
    obs, info = env.reset(seed=0)
    prev, pushed = info["gait_phase"], None
    own, acted = [], []
    for k in range(steps):
        own.append(policy.predict(obs)[0])
        a, _ = latched.predict(obs)
        acted.append(a)
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
        due = 4.0 if pushed is None else again_s
        if push is not None and due is not None and u.sim_time >= due:
            if phase_crossed(prev, info["gait_phase"], 0.0):
                again_s = None if pushed is not None else again_s
                f = push[0] / 0.1
                u.schedule_push((f * math.cos(push[1]), f * math.sin(push[1]), 0.0), 0.1)
                pushed = k + 1 if pushed is None else pushed
        prev = info["gait_phase"]
    return np.array(own), np.array(acted), pushed


def test_unpushed_the_rule_never_triggers_and_a_left_push_rolls_the_body_left(lean):
    env = lean.make_env(pushes=False, terrain_amplitude_m=0.0, randomize=False, episode_s=12.0)
    latched = LatchedLeanPolicy(lean, env)
    roll = list(env.unwrapped.observation_layout.action_names).index("torso_roll")
    own, acted, _ = _walk(lean, latched, env, 500)
    assert latched.triggers == 0 and len(acted) == 500
    np.testing.assert_array_equal(own, acted)
    # 12 N s to the left at phase 0 (left support, the right foot just lifted): the rule
    # triggers within 0.2 s and rolls the upper body left (below the policy's own roll)
    own, acted, pushed = _walk(lean, latched, env, 500, push=(12.0, math.pi / 2))
    assert latched.triggers == 1 and len(acted) == 500  # survived
    lean_units = acted[:, roll] - own[:, roll]
    k0 = np.flatnonzero(lean_units)[0]
    assert pushed <= k0 <= pushed + 10, (pushed, k0)
    assert lean_units.min() < -0.4 and lean_units.max() <= 1e-6  # up to 0.15 rad / 0.25 rad
    # the profile over (rise, hold, return: 1.7 s): the policy's own action again
    np.testing.assert_array_equal(acted[k0 + 86 :], own[k0 + 86 :])
    # the other actions are the policy's own
    others = [i for i in range(acted.shape[1]) if i != roll]
    np.testing.assert_array_equal(acted[:, others], own[:, others])
    # it triggers again after the profile has ended: a second push 3.5 s later
    _walk(lean, latched, env, 600, push=(12.0, math.pi / 2), again_s=7.5)
    assert latched.triggers == 1 + 2  # counted since the policy was made
    # a reset forgets the latch: the next unpushed walk is the policy's own again
    own, acted, _ = _walk(lean, latched, env, 100)
    np.testing.assert_array_equal(own, acted)


def test_latched_specs_and_bad_settings_are_named(lean):
    env = lean.make_env()
    assert isinstance(make_controller("lean", env), LatchedLeanPolicy)  # shipped latched
    with pytest.raises(ConfigError, match="has the lateral latch already"):  # no second one
        make_controller("latched:lean", env)
    with pytest.raises(ConfigError, match="has the lateral latch already"):  # nor in a wrapper
        make_controller("latched:stabilized:lean", env)
    with pytest.raises(ConfigError, match="has the sagittal latch already"):
        make_controller("latched-sagittal:latched-sagittal:lean", env)
    with pytest.raises(ConfigError, match=r"LeanLatch.axis: expected one of \('lateral'"):
        LeanLatch(axis="vertical")
    from mahru_gym.policies.ensemble import EnsemblePolicy

    mixed = EnsemblePolicy([lean, load_policy("lean")])  # its second member latched
    assert mixed.stateful and mixed.has_latch
    assert mixed.latch_axes == ("lateral", "sagittal")  # a latch around it is refused:
    with pytest.raises(ConfigError, match="has the lateral latch already"):
        LatchedLeanPolicy(mixed, env)
    with pytest.raises(
        ConfigError, match=r"LeanLatch.trigger_ms: expected a number in \[0.0, 2.0\]"
    ):
        LeanLatch(trigger_ms=-1.0)
    with pytest.raises(ConfigError, match="lean_rad"):
        LeanLatch(lean_rad=float("nan"))
    plain = load_policy("symmetric")
    with pytest.raises(ConfigError, match="no torso residual"):
        LatchedLeanPolicy(plain, plain.make_env())


def test_the_distillation_teacher_acts_as_the_latched_policy(lean):
    """`training.distill --teach latch`'s teacher labels, bit for bit, what `LatchedLeanPolicy`
    acts along a pushed walk (fed the same observations), and marks where it leans."""
    from training.distill import LatchTeacher

    env = lean.make_env(pushes=False, terrain_amplitude_m=0.0, randomize=False, episode_s=8.0)
    u = env.unwrapped
    latched = LatchedLeanPolicy(lean, env)
    roll = list(u.observation_layout.action_names).index("torso_roll")
    teacher = LatchTeacher(
        1, u.observation_layout, LeanLatch(), latched.rule.dt, roll, u.config.torso_scale_rad
    )
    obs, info = env.reset(seed=1)
    teacher.observe([{}], [True])
    prev, pushed, leaned = info["gait_phase"], False, 0
    for _ in range(400):
        if not pushed and u.sim_time >= 4.0 and phase_crossed(prev, info["gait_phase"], 0.5):
            u.schedule_push((0.0, -120.0, 0.0), 0.1)  # 12 N s to the right, in right support
            pushed = True
        prev = info["gait_phase"]
        acted, _ = latched.predict(obs)
        teacher.see(obs[None])
        label, on = teacher.label(lean.predict(obs[None])[0], latched.rule.dt)
        np.testing.assert_array_equal(label[0], acted)
        leaned += int(on[0])
        obs, _, term, trunc, info = env.step(acted)
        teacher.observe([{}], [term or trunc])
        if term or trunc:
            break
    assert latched.triggers >= 1 and leaned > 20


def test_a_smoke_latch_distillation_keeps_the_source_env(tmp_path, capsys):
    from training.distill import main as distill_main

    run = tmp_path / "latch"
    args = ["--teach", "latch", "--from", "lean", "--run-dir", str(run), "--steps", "120"]
    assert distill_main([*args, "--iterations", "1", "--n-envs", "2", "--epochs", "1"]) == 0
    assert load_policy(run).env_kwargs == load_policy("lean").env_kwargs
    with pytest.raises(SystemExit):  # a source without the torso residual: refused by name
        distill_main(["--teach", "latch", "--from", "symmetric", "--run-dir", str(tmp_path / "x")])
    assert "--from symmetric has no torso residual" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_a_batch_keeps_one_latch_per_row_and_a_latched_folder_loads_as_one(lean, tmp_path):
    """Batched, each row acts as a policy of its own fed that row's observations; a policy
    folder whose policy.json says `"latched": true` loads as a `LatchedLeanPolicy`."""
    import json
    import shutil

    from mahru_gym.policies.loading import FILES, resolve

    env = lean.make_env(pushes=False, terrain_amplitude_m=0.0, randomize=False, episode_s=12.0)

    class Recording:  # a latched policy that keeps the observations it was given
        def __init__(self):
            self.inner, self.seen = LatchedLeanPolicy(lean, env), []

        def predict(self, obs, deterministic=True):
            self.seen.append(np.array(obs))
            return self.inner.predict(obs)

    seqs = []
    for push in ((12.0, math.pi / 2), None):  # pushed to the left; unpushed
        rec = Recording()
        _walk(lean, rec, env, 320, push=push)
        seqs.append(np.array(rec.seen))
    singles = [LatchedLeanPolicy(lean, env) for _ in seqs]
    batched = LatchedLeanPolicy(lean, env)
    for k in range(len(seqs[0])):
        rows = np.stack([seqs[0][k], seqs[1][k]])
        got, _ = batched.predict(rows)
        for b in range(2):
            want, _ = singles[b].predict(rows[b])
            np.testing.assert_allclose(got[b], want, atol=1e-6)
    assert singles[0].triggers == 1 and singles[1].triggers == 0
    src, dst = resolve("lean"), tmp_path / "latched"
    dst.mkdir()
    for f in FILES:
        shutil.copy2(src / f, dst / f)
    meta = json.loads((dst / "policy.json").read_text())
    meta = {k: v for k, v in meta.items() if not k.startswith("latched")}  # the network
    assert not isinstance(load_policy_json(dst, meta), LatchedLeanPolicy)
    loaded = load_policy_json(dst, {**meta, "latched": True})
    assert isinstance(loaded, LatchedLeanPolicy) and loaded.env_id == lean.env_id
    assert loaded.latch_axes == ("lateral",)
    (dst / "policy.json").write_text(json.dumps({**meta, "latched": "yes"}))
    with pytest.raises(Exception, match="latched = 'yes'; expected true or false"):
        load_policy(dst)


def test_the_mirror_average_refuses_a_stateful_policy_and_a_folder_nests_the_latch_outside(
    lean, tmp_path
):
    """The mirror average calls its policy twice a step, which would advance a latch (or the
    stabilizer's filter) twice: refused by name. A folder that says both mirrored and latched
    loads as the latch around the mirror average."""
    import json
    import shutil

    from mahru_gym.policies import ClassicStabilizer, MirroredPolicy
    from mahru_gym.policies.loading import FILES, resolve

    env = lean.make_env()
    for inner in (LatchedLeanPolicy(lean, env), ClassicStabilizer(env)):
        with pytest.raises(ConfigError, match="twice a step; mirror the policy inside it"):
            MirroredPolicy(inner, env)
    with pytest.raises(ConfigError, match="latched:mirrored:NAME"):
        make_controller("mirrored:lean", env)  # the shipped lean is latched
    src, dst = resolve("lean"), tmp_path / "net"
    dst.mkdir()
    for f in FILES:
        shutil.copy2(src / f, dst / f)
    meta = json.loads((dst / "policy.json").read_text())
    net = {**meta, "latched": False, "latched_sagittal": False}  # v3, the network
    (dst / "policy.json").write_text(json.dumps(net))
    assert isinstance(make_controller(f"latched:mirrored:{dst}", env).policy, MirroredPolicy)
    (dst / "policy.json").write_text(json.dumps({**net, "latched": True, "mirrored": True}))
    loaded = load_policy(dst)
    assert isinstance(loaded, LatchedLeanPolicy) and isinstance(loaded.policy, MirroredPolicy)


def test_episode_start_resets_the_latch_single_and_batched(lean):
    env = lean.make_env(pushes=False, terrain_amplitude_m=0.0, randomize=False, episode_s=12.0)
    latched = LatchedLeanPolicy(lean, env)
    roll = list(env.unwrapped.observation_layout.action_names).index("torso_roll")
    obs, _ = env.reset(seed=0)  # not a new episode's observation: the reset is episode_start
    for _ in range(60):  # walk past the first lift-off
        obs, *_ = env.step(lean.predict(obs)[0])
    latched.rule.since, latched.rule.sign, latched.rule.peak = 3, 1.0, 0.25  # as if triggered
    a, _ = latched.predict(obs)
    assert latched.rule.since == 4 and a[roll] < lean.predict(obs)[0][roll]  # leaning left
    latched.rule.since = 3
    a, _ = latched.predict(obs, episode_start=np.array([True]))
    assert latched.rule.since is None and np.array_equal(a, lean.predict(obs)[0])
    batch = np.stack([obs, obs])
    latched.predict(batch)
    for rule in latched._rows.values():
        rule.since = 3
    latched.predict(batch, episode_start=np.array([False, True]))
    assert latched._rows[0].since == 4 and latched._rows[1].since is None
    with pytest.raises(ConfigError, match="episode_start has 3 entries for a batch of 2"):
        latched.predict(batch, episode_start=np.array([False, True, True]))


def test_a_forward_push_pitches_the_body_forward_and_the_two_latches_nest(lean):
    """The sagittal rule watches the x error and leans by the torso pitch only: unpushed it
    never triggers; 15 N s forward at phase 0 pitches the upper body forward (and only the
    pitch action differs from the lateral latch's), and it returns to the lateral latch's
    actions once its profile has run out."""
    env = lean.make_env(pushes=False, terrain_amplitude_m=0.0, randomize=False, episode_s=12.0)
    names = list(env.unwrapped.observation_layout.action_names)
    pitch = names.index("torso_pitch")
    lateral = LatchedLeanPolicy(lean, env)
    both = LatchedLeanPolicy(lateral, env, SAGITTAL)
    assert both.latch_axes == ("lateral", "sagittal") and SAGITTAL.action_name == "torso_pitch"

    class Both:  # the two latches fed the same observations as the walk's own
        def __init__(self):
            self.inner = LatchedLeanPolicy(LatchedLeanPolicy(lean, env), env, SAGITTAL)

        def predict(self, obs, deterministic=True):
            return self.inner.predict(obs)

    rec = Both()
    own, acted, _ = _walk(lean, rec, env, 500)
    assert rec.inner.triggers == 0 and rec.inner.policy.triggers == 0
    np.testing.assert_array_equal(own, acted)
    # forward: the walk acted by both latches, compared with the lateral latch's own actions
    # on the same observations (a fresh lateral latch, fed the same sequence)
    rec = Both()
    seen = []
    orig = rec.inner.predict
    rec.predict = lambda obs, deterministic=True: (seen.append(np.array(obs)), orig(obs))[1]
    _, acted, pushed = _walk(lean, rec, env, 500, push=(15.0, 0.0))
    assert rec.inner.triggers == 1 and len(acted) == 500  # survived
    ref = LatchedLeanPolicy(lean, env)
    lat = np.array([ref.predict(o)[0] for o in seen])
    lean_units = acted[:, pitch] - lat[:, pitch]
    k0 = np.flatnonzero(lean_units)[0]
    assert pushed <= k0 <= pushed + 10, (pushed, k0)
    assert lean_units.max() > 0.2 and lean_units.min() >= -1e-6  # forward (up to 0.6 units)
    others = [i for i in range(acted.shape[1]) if i != pitch]
    np.testing.assert_array_equal(acted[:, others], lat[:, others])
    np.testing.assert_array_equal(acted[k0 + 86 :], lat[k0 + 86 :])


def test_ship_writes_both_latch_flags_and_refuses_a_second_latch(lean, tmp_path, monkeypatch):
    import json
    import shutil

    import mahru_gym.policies.loading as loading
    import training.ship as ship
    from mahru_gym.policies.loading import FILES, resolve

    src = tmp_path / "run"
    src.mkdir()
    for f in FILES:
        shutil.copy2(resolve("lean") / f, src / f)
    meta = json.loads((src / "policy.json").read_text())
    meta = {k: v for k, v in meta.items() if not k.startswith("latched")}  # the network
    (src / "policy.json").write_text(json.dumps(meta))
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    monkeypatch.setattr(loading, "SHIPPED_DIR", shipped)
    monkeypatch.setattr(ship, "SHIPPED_DIR", shipped)
    assert ship.main([str(src), "--name", "both", "--latched", "--latched-sagittal"]) == 0
    written = json.loads((shipped / "both" / "policy.json").read_text())
    assert written["latched"] is True and written["latched_sagittal"] is True
    loaded = load_policy("both")  # the sagittal latch around the lateral one
    assert loaded.latch_axes == ("lateral", "sagittal")
    assert loaded.policy.latch_axes == ("lateral",)
    # latched already: refused before anything is copied (one line, exit 2)
    assert ship.main([str(shipped / "both"), "--name", "again", "--latched-sagittal"]) == 2
    assert not (shipped / "again").exists()
    # shipping a folder onto itself would delete it
    assert ship.main([str(shipped / "both"), "--name", "both"]) == 2
    assert (shipped / "both" / "model.zip").exists()
    (shipped / "both" / "policy.json").write_text(json.dumps({**meta, "latched_sagittal": 1}))
    with pytest.raises(Exception, match="latched_sagittal = 1; expected true or false"):
        loading.read_meta(shipped / "both")


def test_the_shipped_lean_is_v5_and_outlasts_v4_forward():
    """The shipped `lean` (v5) is v3's network with both latches, the sagittal one outside: it
    survives 21.5 N s forward at gait phase 0 in the default protocol's push trial, where the
    same network with the lateral latch only (v4) falls (v5 survives 21.9 there, v4 21.2): a
    shipped folder without its `latched_sagittal` flag fails here."""
    import gymnasium as gym

    from mahru_gym.envs.scenarios import push_trial
    from mahru_gym.evaluation import load_protocol, push_env_kwargs, push_trial_kwargs

    v5 = load_policy("lean")
    assert v5.latch_axes == ("lateral", "sagittal") and v5.policy.latch_axes == ("lateral",)
    p = load_protocol(Path(__file__).resolve().parents[1] / "configs" / "eval" / "default.yaml")
    env = gym.make(v5.env_id, **push_env_kwargs(v5.env_kwargs, p))
    assert v5._latch == SAGITTAL and v5.policy._latch == LATERAL  # the settings, as shipped
    v4 = LatchedLeanPolicy(unlatched(v5), env)
    trial = push_trial_kwargs(p)
    assert push_trial(env, v5, 21.5, 0.0, 0.0, **trial)
    assert not push_trial(env, v4, 21.5, 0.0, 0.0, **trial)


def test_episode_start_and_reset_reach_a_nested_latch(lean):
    """Both latches of the shipped `lean` forget their state on `episode_start` (single and
    batched) and on `reset()`, the inner one too."""
    shipped = load_policy("lean")
    env = lean.make_env(pushes=False, terrain_amplitude_m=0.0, randomize=False, episode_s=12.0)
    obs, _ = env.reset(seed=0)
    for _ in range(60):  # walk past the first lift-off
        obs, *_ = env.step(lean.predict(obs)[0])
    outer, inner = shipped.rule, shipped.policy.rule
    for rule in (outer, inner):
        rule.since, rule.sign, rule.peak = 3, 1.0, 0.25  # as if triggered
    shipped.predict(obs, episode_start=np.array([True]))
    assert outer.since is None and inner.since is None
    for rule in (outer, inner):
        rule.since = 3
    shipped.reset()
    assert outer.since is None and inner.since is None
    batch = np.stack([obs, obs])
    shipped.predict(batch)
    for rows in (shipped._rows, shipped.policy._rows):
        for rule in rows.values():
            rule.since = 3
    shipped.predict(batch, episode_start=np.array([False, True]))
    for rows in (shipped._rows, shipped.policy._rows):
        assert rows[0].since == 4 and rows[1].since is None


def test_a_latch_flag_on_a_policy_without_the_torso_residual_is_named(tmp_path):
    import json
    import shutil

    from mahru_gym.policies import PolicyError
    from mahru_gym.policies.loading import FILES, resolve

    dst = tmp_path / "sym"
    dst.mkdir()
    for f in FILES:
        shutil.copy2(resolve("symmetric") / f, dst / f)
    meta = json.loads((dst / "policy.json").read_text())
    with pytest.raises(
        PolicyError, match="latched_sagittal: true: LatchedLeanPolicy: the env has no"
    ):
        load_policy_json(dst, {**meta, "latched_sagittal": True})


def test_the_latched_env_acts_as_the_latched_policy(lean):
    """`LatchedEnv` (the latches in the training loop) steps the env with what
    `LatchedLeanPolicy` acts for the same network and observations, bit for bit, through
    pushes forward and to the left that trigger both rules."""
    from mahru_gym.policies.latch import LatchedEnv

    env = lean.make_env(pushes=False, terrain_amplitude_m=0.0, randomize=False, episode_s=12.0)
    rec = recording(env)  # the actions that reach the env
    looped = LatchedEnv(LatchedEnv(rec, LATERAL), SAGITTAL)
    acting = LatchedLeanPolicy(LatchedLeanPolicy(lean, env), env, SAGITTAL)
    u = env.unwrapped
    obs, _ = looped.reset(seed=0)
    pushes = {200: (150.0, 0.0), 400: (0.0, 110.0)}  # 15 N s forward, 11 N s left (0.1 s)
    for k in range(550):
        if k in pushes:
            u.schedule_push((*pushes[k], 0.0), 0.1)
        want, _ = acting.predict(obs)
        obs, _, term, trunc, _ = looped.step(lean.predict(obs)[0])
        np.testing.assert_array_equal(rec.last, want)
        assert not (term or trunc), k
    assert acting.triggers >= 1 and acting.policy.triggers >= 1  # both rules acted
    with pytest.raises(ConfigError, match="LatchedEnv: the env has no torso residual"):
        LatchedEnv(load_policy("symmetric").make_env())


def test_a_run_trained_with_the_latches_loads_with_them(tmp_path, capsys):
    """`latched` / `latched_sagittal: true` train in `LatchedEnv` and say so in the run's
    policy.json (the checkpoint's too), so `load_policy` returns the run with both rules; an env
    without the torso residual is refused by name before anything is written."""
    import json

    from training.train import main as train_main

    smoke = Path(__file__).resolve().parents[1] / "configs" / "train" / "smoke.yaml"
    run = tmp_path / "latched"
    args = ["--config", str(smoke), "--run-dir", str(run), "--no-progress"]
    torso = ["--set", "env_kwargs.torso_residual=true"]
    flags = ["--set", "latched=true", "--set", "latched_sagittal=true"]
    assert train_main([*args, *torso, *flags]) == 0
    for folder in (run, run / "checkpoint"):
        meta = json.loads((folder / "policy.json").read_text())
        assert meta["latched"] is True and meta["latched_sagittal"] is True
    loaded = load_policy(run)
    assert loaded.latch_axes == ("lateral", "sagittal")
    from training.distill import main as distill_main

    student = ["--teach", "latch", "--from", str(run), "--run-dir", str(tmp_path / "s")]
    small = ["--steps", "120", "--iterations", "1", "--n-envs", "2", "--epochs", "1"]
    assert distill_main([*student, *small]) == 2  # its network acts with the rules: refused
    assert "trained with the leans of policies.latch in the loop" in capsys.readouterr().err
    bad = tmp_path / "bad"
    no_torso = ["--config", str(smoke), "--run-dir", str(bad), "--set", "latched=true"]
    assert train_main(no_torso) == 2
    assert "latched: true needs the torso residual" in capsys.readouterr().err
    assert not bad.exists()
