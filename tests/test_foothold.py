"""The foothold residual: the landing of the swing under way moves smoothly, within the limits."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import mahru_gym  # noqa: F401
from mahru_gym.walking.build import reference_for_velocity
from mahru_gym.walking.footsteps import step_violations
from mahru_gym.walking.retarget import SwingChange, blend, correction, correction_floats


def test_the_blend_starts_and_ends_at_rest():
    h, hd, hdd = blend(np.array([0.0, 1.0]))
    np.testing.assert_allclose(h, [0.0, 1.0])
    np.testing.assert_allclose(hd, [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(hdd, [0.0, 0.0], atol=1e-12)
    # derivatives by finite differences of the correction itself
    ch = [SwingChange(2, "left", 0.3, 0.9, (0.04, -0.02))]
    s = np.linspace(0.0, 1.0, 2001)
    p, v, a = correction(ch, s, 0.8)
    ds = (s[1] - s[0]) * 0.8
    np.testing.assert_allclose(np.gradient(p[:, 0], ds), v[:, 0], atol=2e-3)
    np.testing.assert_allclose(np.gradient(v[:, 0], ds), a[:, 0], atol=5e-2)


def test_the_per_tick_correction_is_the_array_correction_bit_for_bit():
    """The reference's float path (`correction_floats`, one tick) gives the array path's numbers
    exactly, for many changes made during a swing (one per policy step), before, inside and after
    their blends."""
    rng = np.random.default_rng(4)
    starts = np.sort(rng.uniform(0.0, 0.68, 30))
    changes = [
        SwingChange(3, "right", float(s0), 0.85, tuple(rng.normal(0.0, 0.01, 2).tolist()))
        for s0 in starts
    ]
    for s in [0.0, 0.2, 0.41, 0.7, 0.85, 0.97, 1.0, *rng.uniform(0.0, 1.0, 20)]:
        p, v, a = correction(changes, float(s), 0.8)
        f = correction_floats(changes, float(s), 0.8)
        assert np.array_equal(np.concatenate([p, v, a]), np.array(f)), s


def test_retargeting_is_continuous_and_lands_on_the_new_foothold():
    """Mutation caught: applying the whole change at once (h = 1 from s_start on)."""
    ref = reference_for_velocity((0.2, 0.0, 0.0))
    t_mid = 4.5  # in a single support
    before = ref.sample(t_mid)
    assert before.support != 0
    phase = ref._phase_at(t_mid)
    side = phase.swing_side
    ref.retarget_swing(t_mid, (0.03, 0.02), 0.9)
    after = ref.sample(t_mid)
    for k in ("foot", "foot_vel", "foot_acc"):
        np.testing.assert_allclose(
            getattr(after, f"{side}_{k}"), getattr(before, f"{side}_{k}"), atol=1e-12
        )
    t_land = phase.t_start + 0.9 * phase.duration
    target = getattr(phase, f"{side}_to")
    np.testing.assert_allclose(
        getattr(ref.sample(t_land), f"{side}_foot")[:2], [target.x + 0.03, target.y + 0.02]
    )
    # smooth in between: no jump between 1 ms samples larger than the swing speed allows
    ts = np.arange(t_mid, phase.t_end, 1e-3)
    xs = np.array([getattr(ref.sample(t), f"{side}_foot")[:2] for t in ts])
    assert np.abs(np.diff(xs, axis=0)).max() < 2e-3


def test_the_foothold_residual_moves_the_current_swing_within_the_limits():
    env = gym.make("MahruWalk-v0", command=(0.2, 0.0, 0.0), foothold_residual=True).unwrapped
    assert env.action_space.shape == (8,)
    env.reset(seed=0)
    a = np.zeros(8, np.float32)
    for _ in range(110):  # into a single support
        env.step(a)
    r = env._tick.reference
    assert r.support != 0 and r.phase_progress < 0.5
    planner = env.session.reference.generator.source
    j = r.phase_index // 2
    nominal = planner.get(j)
    a[6:8] = (0.3, 0.0)  # 3 cm forward in the stance frame
    env.step(a)
    moved = planner.get(j)
    assert moved.x - nominal.x == pytest.approx(0.03, abs=1e-6)  # float32 action
    clipped = []
    a[6:8] = (1.0, 1.0)  # beyond the limits: clipped and reported
    for _ in range(300):
        _, _, term, _, info = env.step(a)
        clipped.append(info["foothold_clipped"])
        assert not term
    assert any(clipped)
    feet = env.session.reference.generator.footholds()
    lim = env.limits
    for prev, foot in zip(feet[1:], feet[2:], strict=False):
        assert not step_violations(prev, foot, lim, env.gait.step_width)


def test_a_zero_foothold_action_is_the_nominal_gait():
    env = gym.make("MahruWalk-v0", command=(0.2, 0.0, 0.0), foothold_residual=True).unwrapped
    base = gym.make("MahruWalk-v0", command=(0.2, 0.0, 0.0)).unwrapped
    env.reset(seed=0)
    base.reset(seed=0)
    for _ in range(150):
        env.step(np.zeros(8, np.float32))
        base.step(np.zeros(6, np.float32))
    np.testing.assert_array_equal(env.data.qpos, base.data.qpos)


def _largest_foot_jump(ref, t0: float, t1: float, dt: float = 1e-3) -> float:
    """The largest change of either sole's (x, y) between samples `dt` apart [m]."""
    ts = np.arange(t0, t1, dt)
    xs = np.array([np.r_[ref.sample(t).left_foot[:2], ref.sample(t).right_foot[:2]] for t in ts])
    return float(np.abs(np.diff(xs, axis=0)).max())


def test_a_landing_moved_after_a_sample_ahead_emitted_its_swing_still_lands_smoothly():
    """In the double support before a swing, a sample ahead (the IK's solve one interval ahead)
    may have emitted the swing already, with the old landing. Moving the landing then blends
    that swing to the new one from its start (`retarget_coming_swing`): the foot used to jump
    by the whole move where the next double support began. Seen failing without it: 0.03 m."""
    from types import SimpleNamespace

    from mahru_gym.envs.foothold import FootholdResidual

    ref = reference_for_velocity((0.2, 0.0, 0.0))
    t = 2.9  # in a double support; its swing begins at 3.0 s
    ref.sample(t + 0.15)  # ahead, into the swing: the generator emits it
    s = ref.sample(t)
    assert s.support == 0 and ref.emitted_phase(s.phase_index + 1) is not None
    j = (s.phase_index + 1) // 2
    swing = ref.emitted_phase(2 * j)
    nominal = ref.generator.source.get(j)
    assert swing.swing_side == nominal.side
    stance_yaw = ref.generator.placement(j - 1).yaw
    offset = np.array([0.03 * np.cos(-stance_yaw), 0.03 * np.sin(-stance_yaw)])  # +3 cm in x
    FootholdResidual(0.7, 0.9).apply(SimpleNamespace(reference=ref, t=t), s, offset)
    moved = ref.generator.source.get(j)
    assert moved.x == pytest.approx(nominal.x + 0.03, abs=1e-12)
    assert _largest_foot_jump(ref, t, swing.t_end + 1.0) < 2e-3
    land = ref.sample(swing.t_start + 0.9 * swing.duration)
    np.testing.assert_allclose(getattr(land, f"{swing.swing_side}_foot")[:2], [moved.x, moved.y])


def test_a_cutoff_past_the_swings_blend_end_is_refused():
    """A landing moved between the blend's end and the cutoff could not be retargeted: the
    planner kept the move while the swing went to the old landing."""
    from mahru_gym.envs.foothold import FootholdResidual
    from mahru_gym.errors import ConfigError

    FootholdResidual(0.7, 0.9)
    with pytest.raises(ConfigError, match=r"foothold_cutoff = 0.8: must lie in \[0, 0.65\]"):
        FootholdResidual(0.8, 0.75)


@pytest.mark.parametrize("cutoff, allowed", [(0.9, False), (0.85, False), (0.8, True)])
def test_the_cutoff_leaves_a_tenth_of_the_swing_for_the_blend(cutoff, allowed):
    """An audit: at foothold_cutoff 0.9 (the key's old upper bound, the default blend end) a
    landing moved on the last tick before the cutoff (swing progress 0.8999999999999841) was
    blended over 1e-14 of the swing: the foot target jumped 0.1 m between two ticks (1e13
    m/s). Refused when the env is made and in set_config (the key's range is [0.1, 0.8] now),
    not at a reset; at 0.8 a move just before the cutoff blends in smoothly (seen failing with
    the blend's minimum at 0 and cutoff 0.9: 9 mm in 1 ms)."""
    import gymnasium as gym

    from mahru_gym.envs.foothold import FootholdResidual
    from mahru_gym.errors import ConfigError

    kw = {"foothold_residual": True, "command": (0.2, 0.0, 0.0)}
    if not allowed:
        with pytest.raises(ConfigError, match=rf"foothold_cutoff = {cutoff} is out of range"):
            gym.make("MahruWalk-v1", foothold_cutoff=cutoff, **kw)
        with pytest.raises(ConfigError, match=r"must lie in \[0, 0.8\]"):  # the residual itself
            FootholdResidual(cutoff, 0.9)
        env = gym.make("MahruWalk-v1", **kw)
        with pytest.raises(ConfigError, match="foothold_cutoff"):
            env.unwrapped.set_config(foothold_cutoff=cutoff)
        return
    env = gym.make("MahruWalk-v1", foothold_cutoff=cutoff, **kw)
    u = env.unwrapped
    env.reset(seed=0)
    moved = None
    for _ in range(300):  # the first tick whose swing progress is within one step of the cutoff
        r = u._tick.reference
        a = np.zeros(env.action_space.shape)
        if moved is None and r.phase_index >= 4 and r.support != 0:
            if cutoff - 0.03 < r.phase_progress < cutoff:
                a[6] = 1.0  # 0.1 m forward
                moved = r
        env.step(a)
        if moved is not None and u._tick.reference.phase_index > moved.phase_index:
            break
    assert moved is not None and u.session.reference.has_changes(
        u.session.reference.emitted_phase(moved.phase_index)
    )
    ph = u.session.reference.emitted_phase(moved.phase_index)
    jump = _largest_foot_jump(u.session.reference, moved.t, ph.t_end)
    assert jump < 3e-3  # over 1 ms samples: a blend of >= 0.1 of the swing (0.8 s), not a jump


def test_a_landing_moved_between_ik_solves_reaches_the_solve_and_the_tick_at_once():
    """An audit: at policy_hz 100 the IK solves every 2 ticks for a sample taken one interval
    ahead, and a landing moved on the tick between solves left that sample stale (the IK and
    `Tick.reference` saw the old landing until the next solve: up to 1.1e-4 m, on 84 of 500
    steps). The reference's revision now re-samples and re-solves; every tick's reference is
    the reference sampled again at its time."""
    import gymnasium as gym

    env = gym.make("MahruWalk-v1", foothold_residual=True, command=(0.2, 0.0, 0.0), policy_hz=100.0)
    u = env.unwrapped
    env.reset(seed=3)
    assert u.session.config.ik_every == 2
    rng = np.random.default_rng(0)
    moved = 0
    for _ in range(300):
        a = np.zeros(env.action_space.shape)
        a[6:8] = rng.uniform(-0.5, 0.5, 2)
        before = u.session.reference.revision
        _, _, term, trunc, _ = env.step(a)
        moved += u.session.reference.revision > before
        tick = u._tick
        fresh = u.session.reference.sample(tick.reference.t)
        for side in ("left_foot", "right_foot"):
            np.testing.assert_array_equal(getattr(tick.reference, side), getattr(fresh, side))
        assert not (term or trunc)
    assert moved > 50
