"""The sampled reference: any rate, support states, online command changes, rest after the end."""

from __future__ import annotations

import numpy as np
import pytest

from mahru_gym.walking import GaitConfig, VelocityFootstepPlanner
from mahru_gym.walking.build import reference_for_path
from mahru_gym.walking.config import FootstepLimits
from mahru_gym.walking.footsteps import Footstep
from mahru_gym.walking.generator import PatternGenerator
from mahru_gym.walking.reference import WalkingReference, at_rate
from mahru_gym.walking.swing import swing_at

G = GaitConfig()
L0, R0 = Footstep("left", 0, 0.09, 0), Footstep("right", 0, -0.09, 0)


def online_walk(changes, stop_at, dt=0.005):
    """Walk on velocity commands changed at the given times; sample every `dt` as a controller."""
    planner = VelocityFootstepPlanner(G, FootstepLimits(), L0, R0, (0.15, 0.0, 0.0))
    ref = WalkingReference(PatternGenerator(G, planner))
    samples, t, stopped = [], 0.0, False
    pending = list(changes)
    while not (ref.finished and t > ref.t_final + 0.5):
        if pending and t >= pending[0][0]:
            planner.set_command(*pending.pop(0)[1])
        if not stopped and t >= stop_at:
            planner.request_stop()
            stopped = True
        samples.append(ref.sample(t))
        t += dt
    return ref, samples


def test_online_command_changes_keep_the_pattern_continuous():
    ref, samples = online_walk([(3.3, (0.05, 0.06, 0.0)), (6.1, (0.1, 0.0, 0.3))], stop_at=9.7)
    gen = ref.generator
    for a, b in zip(gen.phases[:-1], gen.phases[1:], strict=True):
        end, start = a.evaluate(a.duration), b.evaluate(0.0)
        for k, tol in zip(
            (0, 1, 2, 3, 4, 5), (1e-12, 1e-12, 1e-10, 1e-8, 1e-12, 1e-10), strict=True
        ):
            assert np.abs(end[k] - start[k]).max() < tol
    # the sampled signals have no jumps either: at 200 Hz each difference is bounded by dt times
    # the largest derivative of the signal (c' for c, c''' for c'', p' for p)
    dt = 0.005
    peak = np.zeros(6)
    for p in gen.phases:
        vals = p.evaluate(np.linspace(0, p.duration, 400))
        peak = np.maximum(peak, [np.abs(v).max() for v in vals])
    com = np.stack([s.com[:2] for s in samples])
    acc = np.stack([s.com_acc[:2] for s in samples])
    zmp = np.stack([s.zmp for s in samples])
    assert np.abs(np.diff(com, axis=0)).max() <= dt * peak[1] * 1.01
    assert np.abs(np.diff(acc, axis=0)).max() <= dt * peak[3] * 1.01
    assert np.abs(np.diff(zmp, axis=0)).max() <= dt * peak[5] * 1.01
    # the commands took effect: the walk turned and moved sideways
    assert gen.footholds()[-1].yaw > 0.2
    assert samples[-1].com[1] > 0.05
    assert ref.finished and samples[-1].com_vel[0] == 0.0


def test_command_change_never_moves_a_committed_landing():
    """A command change inside a single support keeps every committed landing, and the foot in
    the air keeps flying to its committed landing on the planned swing curve.

    Mutations caught (each seen failing): `_truncate` dropping one committed landing
    (`k = self._committed - 1`); `_feet` holding the swing foot at its start (`to = fr`) or
    sending it to the other foot's landing; `_feet` passing a wrong swing height (0.8 h) or
    horizontal delay (0) to the swing functions.
    """
    planner = VelocityFootstepPlanner(G, FootstepLimits(), L0, R0, (0.2, 0.0, 0.0))
    ref = WalkingReference(PatternGenerator(G, planner))
    t_now = 4.5
    ref.sample(t_now)
    gen = ref.generator
    phase = next(p for p in gen.phases if p.t_start <= t_now < p.t_end)
    # phase 8: right stance, the left foot swings from landing 2 to landing 4
    assert (phase.index, phase.kind, phase.swing_side) == (8, "S", "left")
    assert phase.left_to == gen.placement(4) and phase.left_from == gen.placement(2)
    assert phase.right_from == phase.right_to == gen.placement(3)
    n_committed = planner._committed
    assert n_committed >= 4  # the landing of the swing in progress is committed
    before = [gen.placement(j) for j in range(1, n_committed + 1)]
    planner.set_command(0.0, 0.0, 0.4)
    assert [gen.placement(j) for j in range(1, n_committed + 1)] == before
    # the swing in progress, sampled after the change: the planned swing curve, bit for bit
    fr, to = phase.left_from.pose4(), phase.left_to.pose4()
    stance = phase.right_from.pose4()
    args = (phase.duration, G.swing_height, G.swing_horizontal_delay)
    for t in np.linspace(t_now, phase.t_end, 30, endpoint=False):
        s = ref.sample(t)
        assert s.phase_index == phase.index
        pos, vel, acc = swing_at(fr, to, (t - phase.t_start) / phase.duration, *args)
        np.testing.assert_array_equal(s.left_foot, pos)
        np.testing.assert_array_equal(s.left_foot_vel, vel)
        np.testing.assert_array_equal(s.left_foot_acc, acc)
        np.testing.assert_array_equal(s.right_foot, stance)
        assert not s.right_foot_vel.any() and not s.right_foot_acc.any()
    # the curve itself: lift-off at the start foothold, apex at mid-swing, touch-down on landing 4
    pos, vel, acc = swing_at(fr, to, 0.0, *args)
    np.testing.assert_array_equal(pos, fr)
    assert not vel.any() and not acc.any()
    mid = ref.sample(phase.t_start + 0.5 * phase.duration)
    np.testing.assert_allclose(mid.left_foot[:2], 0.5 * (fr[:2] + to[:2]), atol=1e-12)
    assert mid.left_foot[2] == pytest.approx(G.swing_height, abs=1e-12)
    assert mid.left_foot_vel[2] == pytest.approx(0.0, abs=1e-12)
    pos, vel, acc = swing_at(fr, to, 1.0, *args)
    np.testing.assert_allclose(pos, to, atol=1e-12)
    assert np.abs(vel).max() < 1e-12 and np.abs(acc).max() < 1e-9
    # the horizontal motion waits for lift-off: still at the start foothold at s = delay
    early = ref.sample(phase.t_start + G.swing_horizontal_delay * phase.duration)
    np.testing.assert_array_equal(early.left_foot[[0, 1, 3]], fr[[0, 1, 3]])
    assert early.left_foot[2] > 0.0
    # and the next phase (double support) starts with the foot on landing 4, at rest
    land = ref.sample(phase.t_end)
    assert land.phase_index == phase.index + 1 and land.support == 0
    np.testing.assert_array_equal(land.left_foot, to)
    assert not land.left_foot_vel.any() and not land.left_foot_acc.any()


@pytest.mark.parametrize("rate", [200, 500, 1000])
def test_reference_can_be_sampled_at_any_rate(rate):
    ref = reference_for_path("straight", steps=4)
    ref.generator.run_to_end()
    t = np.arange(0, ref.t_final, 1 / rate)
    arr = ref.sample_arrays(t)
    assert arr["com"].shape == (len(t), 3) and arr["left_foot"].shape == (len(t), 4)
    np.testing.assert_allclose(arr["com"][:, 2], G.com_height)
    # the CoM velocity is the derivative of the CoM position
    np.testing.assert_allclose(
        np.gradient(arr["com"][:, 0], t)[2:-2],
        arr["com_vel"][2:-2, 0],
        atol=2e-3 if rate == 200 else 5e-4,
    )


def test_support_states_and_feet_follow_the_phases():
    ref = reference_for_path("straight", steps=4)
    ref.generator.run_to_end()
    for p in ref.phases:
        s = ref.sample(p.t_start + 0.5 * p.duration)
        assert s.phase_index == p.index and s.support == p.support
        assert s.phase_progress == pytest.approx(0.5)
        if p.kind == "S":
            swing = s.left_foot if p.support == 2 else s.right_foot
            stance = s.right_foot if p.support == 2 else s.left_foot
            assert swing[2] == pytest.approx(G.swing_height) and stance[2] == 0.0
        else:
            assert s.left_foot[2] == 0.0 and s.right_foot[2] == 0.0


def test_before_and_after_the_walk_the_reference_is_at_rest():
    ref = reference_for_path("turn_left")
    first = ref.sample(-1.0)
    assert first.phase_index == 0 and np.all(first.com_vel == 0)
    ref.generator.run_to_end()
    end = ref.sample(ref.t_final + 3.0)
    assert end.phase_index == ref.generator.n_phases + 1
    np.testing.assert_allclose(end.com[:2], ref.generator.final_zmp(), atol=1e-10)
    np.testing.assert_allclose(end.zmp, ref.generator.final_zmp(), atol=1e-12)


@pytest.mark.parametrize("t_stop", np.round(np.arange(3.0, 5.01, 0.1), 3))
def test_a_stop_request_at_any_time_ends_with_the_stop_module(t_stop):
    """Wherever the stop falls in the stride, the walk ends with the lengthened last DSP on the
    midpoint of the two closing feet, at rest, and no committed landing moves."""
    planner = VelocityFootstepPlanner(G, FootstepLimits(), L0, R0, (0.1, 0.03, 0.15))
    ref = WalkingReference(PatternGenerator(G, planner))
    t = 0.0
    while t < t_stop:
        ref.sample(t)
        t += 0.005
    committed = [ref.generator.placement(j) for j in range(1, planner._committed + 1)]
    planner.request_stop()
    ref.generator.run_to_end()
    gen = ref.generator
    assert [gen.placement(j) for j in range(1, len(committed) + 1)] == committed
    last = gen.phases[-1]
    assert last.index == gen.n_phases and last.duration == G.last_dsp_duration
    a, b = gen.footholds()[-2:]
    np.testing.assert_allclose(gen.final_zmp(), 0.5 * (a.xy + b.xy), atol=1e-12)
    dx, dy, dyaw = b.relative_to(a)
    assert abs(dx) < 1e-9 and abs(dyaw) < 1e-9 and abs(abs(dy) - G.step_width) < 1e-9
    end = last.evaluate(last.duration)
    assert np.abs(end[1]).max() < 1e-9 and np.abs(end[0] - gen.final_zmp()).max() < 1e-9


@pytest.mark.parametrize("t", [1.3, 2.05, 2.7])  # double support, a swing, another swing
def test_a_sample_at_a_playback_rate_has_the_derivatives_of_the_played_pattern(t):
    """Played `r` times as fast, the pattern is s(t0 + r tau): its velocity and acceleration in
    the played time tau are r and r^2 times the pattern's (central differences)."""
    ref = reference_for_path("straight", steps=4)
    r, h = 1.6, 1e-4
    at = at_rate(ref.sample(t), r)
    before, after = ref.sample(t - r * h), ref.sample(t + r * h)
    mid = ref.sample(t)
    for pos, vel, acc in (
        ("com", "com_vel", "com_acc"),
        ("left_foot", "left_foot_vel", "left_foot_acc"),
        ("right_foot", "right_foot_vel", "right_foot_acc"),
    ):
        p0, p1, p2 = getattr(before, pos), getattr(mid, pos), getattr(after, pos)
        np.testing.assert_array_equal(getattr(at, pos), p1)
        np.testing.assert_allclose(getattr(at, vel), (p2 - p0) / (2 * h), atol=1e-6)
        np.testing.assert_allclose(getattr(at, acc), (p2 - 2 * p1 + p0) / h**2, atol=2e-3)
    np.testing.assert_allclose(at.zmp_vel, (after.zmp - before.zmp) / (2 * h), atol=1e-6)
    assert (at.support, at.phase_index, at.phase_progress) == (
        mid.support,
        mid.phase_index,
        mid.phase_progress,
    )
    assert at_rate(mid, 1.0) is mid


def test_a_time_that_is_not_finite_is_refused():
    """`sample(inf)` on a velocity walk emitted phases forever; NaN returned the rest state."""
    from mahru_gym.errors import PlanningError

    planner = VelocityFootstepPlanner(G, FootstepLimits(), L0, R0, (0.2, 0.0, 0.0))
    ref = WalkingReference(PatternGenerator(G, planner))
    for t in (float("inf"), float("nan"), "3.0", None):
        with pytest.raises(PlanningError, match="is not a finite time"):
            ref.sample(t)
    with pytest.raises(PlanningError, match=r"times\[1\] = nan is not a finite time"):
        ref.sample_arrays(np.array([1.0, np.nan]))
    for bad in (float("nan"), True):
        with pytest.raises(PlanningError, match="t_start: expected a finite time"):
            PatternGenerator(G, planner, t_start=bad)
    for good in (np.float32(1.0), np.int64(1)):  # NumPy's numbers are times too
        assert PatternGenerator(G, planner, t_start=good).t_start == 1.0


def test_footsteps_added_after_the_stop_is_planned_are_refused():
    """`replace_from` after the generator planned the stop was accepted and ignored: the walk
    ended at the old last landing. Before the stop it still extends the walk."""
    from mahru_gym.errors import FootstepError
    from mahru_gym.walking.build import reference_from_footsteps
    from mahru_gym.walking.paths import named_path

    p = named_path("straight", steps=4)
    for t, extends in ((4.1, True), (6.0, False), (8.0, False)):
        ref = reference_from_footsteps(p.gait, p.start_left, p.start_right, p.footsteps)
        src = ref.generator.source
        ref.sample(t)
        n, last = len(src.footsteps), src.footsteps[-1]
        more = [
            Footstep("left", last.x + 0.2, 0.09, 0.0),
            Footstep("right", last.x + 0.4, -0.09, 0.0),
            Footstep("left", last.x + 0.4, 0.09, 0.0),
        ]
        if extends:
            src.replace_from(n + 1, more)
            ref.generator.run_to_end()
            assert ref.generator.footholds()[-1].x == pytest.approx(last.x + 0.4)
        else:
            with pytest.raises(FootstepError, match="the walk's stop is planned already"):
                src.replace_from(n + 1, more)


def test_phase_at_is_the_phase_holding_t_in_any_order_of_lookups():
    """`phase_at` returns, for times in any order, the last emitted phase that starts at or
    before `t`, None before the walk and after its last phase: the seams exactly, a hair either
    side of them, and random times, asked in order (the phases emitted as asked), then
    backwards and shuffled over the whole walk."""
    planner = VelocityFootstepPlanner(G, FootstepLimits(), L0, R0, (0.2, 0.05, 0.1))
    ref = WalkingReference(PatternGenerator(G, planner))
    rng = np.random.default_rng(0)

    def check(t):
        got = ref.phase_at(t)
        held = [p for p in ref.generator.phases if p.t_start <= t]
        want = held[-1] if held and t < ref.generator.t_end else None
        assert got is want, t

    for t in np.sort(rng.uniform(-0.5, 6.0, 400)):  # emitting as it goes
        check(float(t))
    planner.request_stop()
    end = ref.generator.run_to_end()[-1].t_end
    seams = [p.t_start + d for p in ref.generator.phases for d in (-1e-12, 0.0, 1e-12)]
    ts = [*seams, *rng.uniform(-0.5, end + 0.5, 300).tolist(), end, end + 1e-12]
    for order in (ts, ts[::-1], rng.permutation(ts).tolist()):
        for t in order:
            check(t)
