"""Left-right mirror maps of observations and actions, and the mirror-averaged policy."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import mahru_gym  # noqa: F401
from mahru_gym.control.residual import action_names
from mahru_gym.envs.mirror import action_mirror, leg_joint_signs, observation_mirror
from mahru_gym.envs.observations import ObservationLayout
from mahru_gym.errors import ConfigError
from mahru_gym.policies import MirroredPolicy, load_policy, mirror_asymmetry
from mahru_gym.robot import load_mujoco
from mahru_gym.robot.names import LEFT_LEG_JOINTS


@pytest.fixture(scope="module")
def model():
    return load_mujoco("flat")


def test_leg_joint_signs_flip_roll_and_yaw_and_keep_pitch(model):
    signs = dict(zip(LEFT_LEG_JOINTS, leg_joint_signs(model), strict=True))
    assert signs == {
        "left_hip_yaw": -1.0,
        "left_hip_roll": -1.0,
        "left_hip_pitch": 1.0,
        "left_knee": 1.0,
        "left_ankle_pitch": 1.0,
        "left_ankle_roll": -1.0,
    }


@pytest.mark.parametrize(
    "foothold, timing, torso",
    [(False, False, False), (True, False, False), (True, True, False), (False, False, True)],
)
def test_mirroring_twice_is_the_identity(model, foothold, timing, torso):
    layout = ObservationLayout(foothold, timing, torso)
    m_obs = observation_mirror(layout, model)
    m_act = action_mirror(action_names(foothold, timing, torso), model)
    x = np.random.default_rng(0).normal(size=(5, layout.size))
    a = x[:, : len(layout.action_names)]
    np.testing.assert_array_equal(m_obs(m_obs(x)), x)
    np.testing.assert_array_equal(m_act(m_act(a)), a)
    assert sorted(m_obs.index) == list(range(layout.size))  # a permutation
    assert not np.array_equal(m_obs(x), x)


def test_the_action_mirror_swaps_the_ankles_and_flips_the_lateral_offsets(model):
    names = action_names(True, True)
    a = np.arange(1.0, len(names) + 1)  # com x y, l pitch roll, r pitch roll, foothold x y, rate
    np.testing.assert_array_equal(action_mirror(names, model)(a), [1, -2, 5, -6, 3, -4, 7, -8, 9])
    names = action_names(True, True, True)  # + torso pitch, roll: the roll flips
    a = np.arange(1.0, len(names) + 1)
    mirrored = [1, -2, 5, -6, 3, -4, 7, -8, 9, 10, -11]
    np.testing.assert_array_equal(action_mirror(names, model)(a), mirrored)
    with pytest.raises(ConfigError, match="unknown action layout"):
        action_mirror(("com_x", "gait_rate"), model)


@pytest.mark.parametrize("torso", [False, True])
def test_a_mirrored_walk_sees_the_mirrored_observations_exactly(torso):
    """Two walks, the second the mirror image of the first: mirrored command and, every step,
    the mirrored (non-zero, all-residuals) action (with the torso's pitch and roll: the upper
    body's roll mirrored in the physics, not only in the maps). The planner starts with the foot
    on the side of the motion, so from the first lift-off on the second walk's observation is
    the first's mirror image, in every entry (every one non-zero here, so any wrong sign or
    swap shows): the maps' physical meaning, not only their bookkeeping. Before the first
    lift-off the stance side is a tie-break and the phase is held, so the walks differ there."""
    kw = {"sensor_noise": False, "foothold_residual": True, "timing_residual": True}
    kw["episode_s"] = 4.0
    kw["torso_residual"] = torso
    a = np.array([0.1, 0.2, 0.05, 0.1, -0.05, 0.08, 0.1, 0.3, 0.2] + [0.4, 0.5] * torso, np.float32)
    env_a = gym.make("MahruWalk-v0", command=(0.1, 0.05, 0.15), **kw)
    env_b = gym.make("MahruWalk-v0", command=(0.1, -0.05, -0.15), **kw)
    u = env_a.unwrapped
    m_obs = observation_mirror(u.observation_layout, u.session.model)
    m_act = action_mirror(u.observation_layout.action_names, u.session.model)
    oa, _ = env_a.reset(seed=0)
    ob, _ = env_b.reset(seed=0)
    double = u.observation_layout["support"].start
    lifted, compared = False, []
    for _ in range(150):
        oa, *_ = env_a.step(a)
        ob, *_ = env_b.step(m_act(a).astype(np.float32))
        lifted = lifted or oa[double] == 0
        if lifted:
            compared.append((oa, ob))
    assert len(compared) > 50
    oa, ob = map(np.array, zip(*compared, strict=True))
    assert (np.abs(oa) > 1e-4).any(axis=0).all()  # every entry exercised
    np.testing.assert_allclose(m_obs(oa), ob, rtol=0, atol=1e-6)


def test_the_mirrored_walk_is_the_walk_half_a_stride_later():
    """The nominal gait straight ahead is left-right symmetric: in single support the mirror
    image of an observation is the observation one step (half a stride) later, to within the
    gait's own asymmetry (a wrong sign of the large entries, e.g. the hip roll, errs by up to
    0.35 rad; the small ones are the exact test's above)."""
    env = gym.make("MahruWalk-v0", command=(0.2, 0.0, 0.0), sensor_noise=False, episode_s=9.0)
    u = env.unwrapped
    obs, _ = env.reset(seed=0)
    seen = [obs]
    zero = np.zeros(env.action_space.shape, np.float32)
    while True:
        obs, _, term, trunc, _ = env.step(zero)
        seen.append(obs)
        if term or trunc:
            break
    assert not term
    o = np.array(seen)
    mirror = observation_mirror(u.observation_layout, u.session.model)
    step = int(round(u.gait.step_duration / u.dt))
    now, later = o[200 : 400 - step], o[200 + step : 400]
    double = u.observation_layout["support"].start  # the one-hot's "double" entry
    single = (now[:, double] == 0) & (later[:, double] == 0)
    assert single.sum() > 100
    err = np.abs(mirror(now[single]) - later[single])
    layout = u.observation_layout
    for name in ("com_plan", "com_vel_plan", "zmp_plan", "swing_plan", "gait_phase", "support"):
        assert err[:, layout[name]].max() < 1e-4, name
    assert err[:, layout["q_leg"]].max() < 1e-3
    assert err.max() < 0.02


def _flat_walk(policy, n: int):
    """`policy`'s env on flat ground without pushes, and the observations of `n` steps of it."""
    env = policy.make_env(pushes=False, randomize=False, terrain_amplitude_m=0.0)
    obs, _ = env.reset(seed=0)
    seen = []
    for _ in range(n):
        obs, _, term, trunc, _ = env.step(policy.predict(obs)[0])
        seen.append(obs)
        assert not (term or trunc)
    return env, np.array(seen)


def test_the_mirror_averaged_policy_is_exactly_symmetric():
    policy = load_policy("timing")
    env, o = _flat_walk(policy, 60)
    sym = MirroredPolicy(policy, env)
    assert mirror_asymmetry(sym, env, o) < 1e-6
    assert mirror_asymmetry(policy, env, o) > 10 * mirror_asymmetry(sym, env, o)
    # in the mirrored situation it acts the mirror image of its action (for any pair of
    # self-inverse maps: the maps' correctness is the tests above)
    for x in o[::10]:
        mirrored, _ = sym.predict(sym.obs_mirror(x))
        np.testing.assert_allclose(mirrored, sym.act_mirror(sym.predict(x)[0]), atol=1e-6)


def test_mirrored_specs_evaluate_the_mirror_averaged_controller():
    from mahru_gym.evaluation import controller_env_kwargs, make_controller

    env = gym.make("MahruWalk-v0")
    ctrl = make_controller("mirrored:zero", env)
    assert isinstance(ctrl, MirroredPolicy)
    assert controller_env_kwargs("mirrored:stabilizer", {"action_deadband": 0.3}) == {
        "action_deadband": 0.0,
        "action_filter_hz": 0.0,
    }
    assert (
        controller_env_kwargs("mirrored:runs/x", {"action_deadband": 0.3})["action_deadband"] == 0.3
    )


def test_the_policy_trained_with_the_symmetry_loss_is_nearly_symmetric():
    """The shipped `symmetric` (`timing`'s recipe resumed with `ppo.mirror_loss_weight=4`) on the
    walk where `timing` measures 1.5: a shipped file that is not what it claims fails here."""
    ratios = {}
    for name in ("symmetric", "timing"):
        policy = load_policy(name)
        env, o = _flat_walk(policy, 150)
        ratios[name] = mirror_asymmetry(policy, env, o)
    assert ratios["symmetric"] < 0.3 < 1.0 < ratios["timing"], ratios


def _copy_policy(name: str, dst, **meta_changes):
    """The files of shipped policy `name` in folder `dst` (no checksums), `policy.json` edited."""
    import json
    import shutil

    from mahru_gym.policies.loading import FILES, resolve

    src = resolve(name)
    dst.mkdir(parents=True, exist_ok=True)
    for f in FILES:
        shutil.copy2(src / f, dst / f)
    meta = json.loads((dst / "policy.json").read_text())
    meta.update(meta_changes)
    (dst / "policy.json").write_text(json.dumps(meta))
    return dst


def test_a_policy_folder_marked_mirrored_loads_as_its_mirror_average(tmp_path):
    plain = load_policy("timing")
    loaded = load_policy(_copy_policy("timing", tmp_path / "m", mirrored=True))
    assert isinstance(loaded, MirroredPolicy)
    # the wrapped policy's env interface, delegated
    assert (loaded.env_id, loaded.env_kwargs) == (plain.env_id, plain.env_kwargs)
    assert loaded.action_space.shape == plain.action_space.shape
    env, o = _flat_walk(loaded, 40)
    loaded.check_env(env)
    by_hand = MirroredPolicy(plain, env)
    for x in o[::5]:
        np.testing.assert_array_equal(loaded.predict(x)[0], by_hand.predict(x)[0])
    assert mirror_asymmetry(loaded, env, o) < 1e-6 < mirror_asymmetry(plain, env, o)
    # false (or absent) is the plain policy
    plain_again = load_policy(_copy_policy("timing", tmp_path / "p", mirrored=False))
    assert not isinstance(plain_again, MirroredPolicy)


def test_a_mirrored_flag_that_is_not_a_bool_is_refused_by_name(tmp_path):
    from mahru_gym.policies import PolicyError

    with pytest.raises(PolicyError, match=r"mirrored = 'yes'; expected true or false"):
        load_policy(_copy_policy("timing", tmp_path / "m", mirrored="yes"))


def test_ship_mirrored_writes_the_flag_under_the_checksums(tmp_path, monkeypatch, capsys):
    import json

    import mahru_gym.policies.loading as loading
    import training.ship as ship

    src = _copy_policy("timing", tmp_path / "run")
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    monkeypatch.setattr(loading, "SHIPPED_DIR", shipped)
    monkeypatch.setattr(ship, "SHIPPED_DIR", shipped)
    assert ship.main([str(src), "--name", "mine", "--mirrored"]) == 0
    assert json.loads(capsys.readouterr().out)["mirrored"] is True
    assert json.loads((shipped / "mine" / "policy.json").read_text())["mirrored"] is True
    assert isinstance(load_policy("mine"), MirroredPolicy)  # checksums cover the edited file
    assert ship.main([str(src), "--name", "plain"]) == 0
    assert json.loads(capsys.readouterr().out)["mirrored"] is False
    assert "mirrored" not in json.loads((shipped / "plain" / "policy.json").read_text())
    assert not isinstance(load_policy("plain"), MirroredPolicy)
    # a mirror-averaged source stays so, and says so
    assert ship.main([str(shipped / "mine"), "--name", "again"]) == 0
    assert json.loads(capsys.readouterr().out)["mirrored"] is True
    assert isinstance(load_policy("again"), MirroredPolicy)


def test_fine_tuning_from_a_mirrored_policy_says_it_starts_from_the_plain_network(tmp_path, capsys):
    from training.sources import read_init_source

    src, _, _ = read_init_source(str(_copy_policy("timing", tmp_path / "m", mirrored=True)))
    assert "mirror-averaged policy" in capsys.readouterr().err
    plain, _, _ = read_init_source(str(_copy_policy("timing", tmp_path / "p")))
    assert capsys.readouterr().err == ""
    theirs = plain.policy.state_dict()
    for k, a in src.policy.state_dict().items():
        assert a.equal(theirs[k]), k  # the same network either way
