"""docs/METHOD.md §10, P5, P6, P9-P17 on whole walks of the generator."""

from __future__ import annotations

import numpy as np
import pytest

from mahru_gym.errors import FootstepError, PlanningError
from mahru_gym.walking.config import GaitConfig
from mahru_gym.walking.footsteps import Footstep, FootstepList
from mahru_gym.walking.generator import PatternGenerator, equal_waypoint_plan
from mahru_gym.walking.paths import named_path
from mahru_gym.walking.zmp import rest_waypoint, ssp_waypoints
from tests.conftest import LIMITS, boundary_states, dense, straight_generator, x_sequence_generator

SCENARIOS = {
    "straight": lambda: straight_generator(),
    "slope": lambda: straight_generator(gait=GaitConfig(zmp_slope=0.125)),
    "square": lambda: _path("square"),
    "zigzag": lambda: _path("zigzag"),
    "side_left": lambda: _path("side_left"),
    "turn_right": lambda: _path("turn_right"),
}


def _path(name):
    p = named_path(name)
    gen = PatternGenerator(
        p.gait, FootstepList(p.start_left, p.start_right, p.footsteps, LIMITS, p.gait.step_width)
    )
    gen.run_to_end()
    return gen


@pytest.fixture(scope="module", params=sorted(SCENARIOS))
def gen(request):
    return SCENARIOS[request.param]()


def test_boundaries_are_continuous_up_to_jerk(gen):
    tol = (1e-12, 1e-12, 1e-10, 1e-8, 1e-12, 1e-10)  # c, c', c'', c''', p, p'
    for a, b in zip(gen.phases[:-1], gen.phases[1:], strict=True):
        assert b.t_start == pytest.approx(a.t_end, abs=1e-12)
        end, start = a.evaluate(a.duration), b.evaluate(0.0)
        for e, s, t in zip(end, start, tol, strict=True):
            assert np.abs(e - s).max() < t * max(1.0, np.abs(e).max())


def test_zmp_snap_is_not_continuous_by_design(nominal_gen):
    """p'' jumps at boundaries (tens of m/s^2, docs/METHOD.md §12.1): only the jerk is made
    continuous."""
    jumps = []
    for a, b in zip(nominal_gen.phases[3:-4], nominal_gen.phases[4:-3], strict=True):
        dd = lambda p, t: np.polyval(np.polyder(p.zmp_coeffs[:, 0], 2), t)  # noqa: E731
        jumps.append(abs(dd(a, a.duration) - dd(b, 0.0)))
    assert 10 < max(jumps) < 60


def test_waypoints_are_hit(gen):
    times, wps = gen.waypoint_table()
    for i, p in enumerate(gen.phases, start=1):
        _, _, _, _, zmp, _ = p.evaluate(p.duration)
        assert np.abs(zmp - wps[i]).max() < 1e-11


def test_start_transient_reaches_the_periodic_seed(nominal_gen):
    x3 = boundary_states(nominal_gen)[3]
    assert np.abs(x3 - nominal_gen.seed.x3).max() < 1e-10


def test_stop_ends_at_rest_over_the_final_zmp(gen):
    last = gen.phases[-1]
    c, cd, _, _, _, pd = last.evaluate(last.duration)
    assert np.abs(c - gen.final_zmp()).max() < 1e-10
    assert np.abs(cd).max() < 1e-10
    assert np.abs(pd).max() < 1e-12


@pytest.mark.parametrize(
    "offset", [("zmp", 0.04, 0), ("zmp", -0.04, 0.04), ("com", 0.04, -0.04), ("com", -0.04, 0.0)]
)
def test_initial_offsets_do_not_change_the_com_after_the_first_step(nominal_gen, offset):
    kind, dx, dy = offset
    kw = {f"{kind}_xy": np.array([dx, dy])}
    other = straight_generator(**kw)
    worst = 0.0
    for p, q in zip(nominal_gen.phases[3:], other.phases[3:], strict=True):
        tau = np.linspace(0, p.duration, 60)
        worst = max(worst, np.abs(p.evaluate(tau)[0] - q.evaluate(tau)[0]).max())
    assert worst < 1e-9
    # ... while the first phase really did react to the offset
    assert np.abs(nominal_gen.phases[0].zmp_coeffs - other.phases[0].zmp_coeffs).max() > 1e-3


def test_translation_invariance(nominal_gen):
    delta = np.array([1.3, -0.7])
    moved = straight_generator(shift=tuple(delta))
    for p, q in zip(nominal_gen.phases, moved.phases, strict=True):
        tau = np.linspace(0, p.duration, 40)
        a, b = p.evaluate(tau), q.evaluate(tau)
        assert np.abs(b[0] - a[0] - delta).max() < 1e-10
        assert np.abs(b[4] - a[4] - delta).max() < 1e-10


def test_steady_loop_converges_to_a_limit_cycle():
    gen = straight_generator(steps=20)
    xs = boundary_states(gen)
    n = len(xs) - 1
    mid = range(n // 2 - 2, n // 2 + 3)
    assert max(np.abs(xs[i + 4] - xs[i]).max() for i in mid) < 1e-6


@pytest.mark.parametrize(
    "xs",
    [
        [0, 0.2, 0.4, 0.4, 0.4, 0.4, 0.6, 0.8, 1.0, 1.2],
        [0, 0.2, 0.4, 0.6, 0.6, 0.6, 0.8, 1.0, 1.2, 1.4],
    ],
)
def test_equal_waypoint_remedy_reduces_the_fluctuation_3x(xs):
    level = xs[3]
    dev = {}
    for t_fix in (0.0, 1.0):
        gen = x_sequence_generator(xs, GaitConfig(equal_waypoint_fix_duration=t_fix))
        times, wps = gen.waypoint_table()
        worst = 0.0
        for p in gen.phases:
            i = p.index
            if abs(wps[i - 1, 0] - level) < 1e-12 and abs(wps[i, 0] - level) < 1e-12:
                zmp = p.evaluate(np.linspace(0, p.duration, 200))[4][:, 0]
                worst = max(worst, np.abs(zmp - level).max())
        dev[t_fix] = worst
    assert dev[0.0] / dev[1.0] >= 3.0
    assert dev[0.0] == pytest.approx(0.031, abs=0.005)  # docs/METHOD.md §12.5 reference values
    assert dev[1.0] == pytest.approx(0.0086, abs=0.003)


@pytest.mark.parametrize("yaw_deg", [20.0, 45.0, 90.0, -135.0])
def test_turned_footholds_give_the_turned_pattern_where_the_remedy_acts_too(yaw_deg):
    """The generator is the same on every heading: the §12.5 pause with its footholds turned
    about z gives the turned CoM and ZMP of every phase. The equal-way-point remedy once looked
    for equal world x or y values only, so a pause facing any heading but 0 or 90 degrees lost
    it (31 mm of ZMP fluctuation instead of 9: a 2-3 cm difference here)."""
    xs = [0, 0.2, 0.4, 0.4, 0.4, 0.4, 0.6, 0.8, 1.0, 1.2]
    yaw = np.radians(yaw_deg)
    base, turned = x_sequence_generator(xs), x_sequence_generator(xs, yaw=yaw)
    rot = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    assert len(base.phases) == len(turned.phases)
    for p, q in zip(base.phases, turned.phases, strict=True):
        tau = np.linspace(0, p.duration, 50)
        a, b = p.evaluate(tau), q.evaluate(tau)
        for k in (0, 4):  # the CoM and the ZMP (M, 2)
            np.testing.assert_allclose(a[k] @ rot.T, b[k], rtol=0, atol=1e-9)


def test_equal_waypoint_plan_marks_only_dsps_inside_a_run():
    kinds = ("D", "S", "D", "S")
    dts, wts = (0.2, 0.8, 0.2, 0.8), (1.0, 100.0, 1.0, 100.0)
    same = equal_waypoint_plan(np.array([0, 0.2, 0.2, 0.4, 0.4]), dts, wts, kinds, 1.0, 100.0)
    assert same == (dts, wts)  # runs of 2 only: normal walking is untouched
    fix = equal_waypoint_plan(np.array([0.2, 0.4, 0.4, 0.4, 0.4]), dts, wts, kinds, 1.0, 100.0)
    assert fix == ((0.2, 0.8, 1.0, 0.8), (1.0, 100.0, 100.0, 100.0))


def test_single_support_waypoints_run_heel_to_toe_along_a_turned_foot():
    """`ssp_waypoints`: heel and toe `slope * dT_S` apart along the foot's heading (both
    components: a flipped lateral part moved the ZMP by 87 mm on a turning walk, unnoticed),
    centred on the sole."""
    foot = Footstep("left", 0.3, -0.1, 0.7)
    heel, toe = ssp_waypoints(foot, 0.125, 0.8)
    np.testing.assert_allclose(np.subtract(toe, heel), 0.1 * np.array([np.cos(0.7), np.sin(0.7)]))
    np.testing.assert_allclose(np.add(toe, heel) / 2, [0.3, -0.1], atol=1e-15)


def test_the_start_rests_and_hands_the_periodic_zmp_velocity_to_the_steady_module():
    """Decision D3 where the chord slopes of SSPs 4 and 6 differ (their soles face other ways,
    with a slope): p'(t_0) = 0 (the robot starts at rest), and p'(t_3), the start transient's
    end, is alpha_4 = (P_4 - P_3) / dT_4, the periodic module's ZMP velocity there."""
    g = GaitConfig(zmp_slope=0.1)
    c, s = np.cos(0.2), np.sin(0.2)

    def turned(side, d):  # on a line from (0.4, 0) turned by 0.2 rad, `d` along it
        y = 0.09 if side == "left" else -0.09
        return Footstep(side, 0.4 + d * c - y * s, d * s + y * c, 0.2)

    start = (Footstep("left", 0.0, 0.09, 0.0), Footstep("right", 0.0, -0.09, 0.0))
    feet = [Footstep("right", 0.2, -0.09, 0.0), turned("left", 0.0), turned("right", 0.2)]
    feet += [turned("left", 0.4), turned("right", 0.4)]
    gen = PatternGenerator(g, FootstepList(*start, feet, LIMITS, g.step_width))
    gen.run_to_end()
    _, wps = gen.waypoint_table()
    np.testing.assert_array_equal(gen.phases[0].evaluate(0.0)[5], [0.0, 0.0])
    third = gen.phases[2]
    alpha4 = (wps[4] - wps[3]) / gen.phases[3].duration
    alpha6 = (wps[6] - wps[5]) / gen.phases[5].duration
    assert np.abs(alpha4 - alpha6).max() > 0.01  # the case where the two differ
    np.testing.assert_allclose(third.evaluate(third.duration)[5], alpha4, rtol=0, atol=1e-12)


def test_single_support_zmp_follows_the_waypoint_line(gen):
    times, wps = gen.waypoint_table()
    slope0 = gen.gait.zmp_slope == 0
    for p in gen.phases:
        if p.kind != "S":
            continue
        tau = np.linspace(0, p.duration, 100)
        zmp = p.evaluate(tau)[4]
        line = wps[p.index - 1] + np.outer(tau / p.duration, wps[p.index] - wps[p.index - 1])
        assert np.abs(zmp - line).max() < 0.005
        stance = p.left_from if p.support == 1 else p.right_from
        if slope0:
            lateral = (zmp - stance.xy) @ np.array([-np.sin(stance.yaw), np.cos(stance.yaw)])
            assert np.abs(lateral).max() < 0.005


def test_interior_double_support_zmp_stays_between_the_feet():
    for gen in (straight_generator(), straight_generator(steps=4, step=0.1)):
        for p in gen.phases[1:-1]:
            if p.kind != "D":
                continue
            zmp = p.evaluate(np.linspace(0, p.duration, 100))[4]
            for a in range(2):
                lo = min(p.left_from.xy[a], p.right_from.xy[a])
                hi = max(p.left_from.xy[a], p.right_from.xy[a])
                assert zmp[:, a].min() > lo - 1e-3 and zmp[:, a].max() < hi + 1e-3


@pytest.mark.parametrize(("slope", "peak"), [(0.0, 0.354), (0.25, 0.221)])
def test_regression_peak_sagittal_com_velocity(slope, peak):
    gen = straight_generator(gait=GaitConfig(zmp_slope=slope))
    v = np.concatenate([s[2][1][:, 0] for s in dense(gen)])
    assert np.abs(v).max() == pytest.approx(peak, abs=0.005)


def test_regression_lateral_com_amplitude(nominal_gen):
    y = np.concatenate([s[2][0][:, 1] for s in dense(nominal_gen)])
    assert np.abs(y).max() == pytest.approx(0.076, abs=0.005)


def test_slope_lowers_the_peak_com_velocity():
    """Paper Figs 8/9: the heel-to-toe slope lowers the CoM velocity."""
    peaks = []
    for slope in (0.0, 0.0625, 0.125, 0.1875):
        gen = straight_generator(gait=GaitConfig(zmp_slope=slope))
        peaks.append(np.abs(np.concatenate([s[2][1][:, 0] for s in dense(gen)])).max())
    assert all(a > b for a, b in zip(peaks, peaks[1:], strict=False))


def test_too_few_footsteps_is_a_clear_error():
    left, right = Footstep("left", 0, 0.09, 0), Footstep("right", 0, -0.09, 0)
    steps = [Footstep("right", 0.2, -0.09, 0), Footstep("left", 0.2, 0.09, 0)]
    with pytest.raises(FootstepError, match="at least 3 footsteps"):
        FootstepList(left, right, steps, LIMITS, 0.18)
    src = FootstepList(left, right, steps, LIMITS, 0.18, min_steps=2)
    with pytest.raises(PlanningError, match="at least 3 footsteps"):
        PatternGenerator(GaitConfig(), src).emit_next()


def _list_source(xs: list[float]) -> FootstepList:
    """Straight walk: landings at the sagittal positions `xs` (right foot first), closing step."""
    feet = [
        Footstep("right" if k % 2 == 0 else "left", x, -0.09 if k % 2 == 0 else 0.09, 0.0)
        for k, x in enumerate(xs)
    ]
    feet.append(Footstep("left" if feet[-1].side == "right" else "right", xs[-1], -feet[-1].y, 0.0))
    start = Footstep("left", 0, 0.09, 0), Footstep("right", 0, -0.09, 0)
    return FootstepList(*start, feet, LIMITS, 0.18)


def test_footstep_change_keeps_emitted_phases_and_continuity():
    src = _list_source([0.2, 0.4, 0.6, 0.8, 1.0, 1.2])
    ref = PatternGenerator(GaitConfig(), _list_source([0.2, 0.4, 0.6, 0.8, 1.0, 1.2]))
    ref.run_to_end()
    gen = PatternGenerator(GaitConfig(), src)
    while gen.t_end < ref.phases[8].t_start - 1e-9:  # up to DSP 9, before the swing to L_5
        gen.emit_next()
    assert src.committed == 4
    src.replace_from(5, [Footstep("right", 1.0, -0.14, 0.0), *src.footsteps[5:]])
    gen.run_to_end()
    for p, q in zip(ref.phases[:8], gen.phases[:8], strict=True):
        np.testing.assert_array_equal(p.zmp_coeffs, q.zmp_coeffs)
    assert np.abs(gen.phases[8].zmp_coeffs - ref.phases[8].zmp_coeffs).max() > 1e-3
    test_boundaries_are_continuous_up_to_jerk(gen)
    test_stop_ends_at_rest_over_the_final_zmp(gen)


def test_walk_extended_after_its_end_was_in_view_still_stops_properly():
    """Regression: `n_phases` seen by the horizon must not end an extended walk without its stop."""
    src = _list_source([0.2, 0.4, 0.6, 0.8])
    gen = PatternGenerator(GaitConfig(), src)
    while gen.n_phases is None:
        gen.emit_next()
    assert gen.n_phases == 11 and len(gen.phases) == 8  # the horizon has seen the last DSP
    c = src.committed
    longer = _list_source([0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4]).footsteps
    src.replace_from(c + 1, list(longer[c:]))
    gen.run_to_end()
    assert gen.n_phases == 2 * len(longer) + 1 == len(gen.phases)  # N = 2K + 1
    test_stop_ends_at_rest_over_the_final_zmp(gen)
    np.testing.assert_allclose(gen.final_zmp(), [1.4, 0.0], atol=1e-12)


def test_cached_and_inline_waypoints_equal_the_zmp_module():
    """The generator's float way-points (stored for emitted boundaries) are `zmp.ssp_waypoints`
    and `zmp.rest_waypoint` to the bit, on a turning walk with a heel-to-toe slope."""
    p = named_path("square", GaitConfig(zmp_slope=0.1), side_steps=2)
    gen = PatternGenerator(
        p.gait, FootstepList(p.start_left, p.start_right, p.footsteps, LIMITS, p.gait.step_width)
    )
    gen.run_to_end()
    _, table = gen.waypoint_table()
    for i in range(1, gen.n_phases + 1):
        j = (i + 1) // 2
        if i == gen.n_phases:
            expect = rest_waypoint(gen.placement(j - 2), gen.placement(j - 1))
        else:
            heel, toe = ssp_waypoints(gen.placement(j - 1), p.gait.zmp_slope, p.gait.ssp_duration)
            expect = heel if i % 2 == 1 else toe
        np.testing.assert_array_equal(table[i], expect)
        np.testing.assert_array_equal(gen.waypoint(i), expect)


def test_a_waypoint_past_the_walks_end_is_refused_and_leaves_the_walk_intact():
    """`waypoint(i)` for i > N returned a made-up point or failed after setting the walk's end
    wrong (the reference could not be sampled any more); a negative index read from the end."""
    from mahru_gym.errors import PlanningError
    from mahru_gym.walking.build import reference_for_path

    for run_first in (False, True):
        ref = reference_for_path("straight", steps=3)
        gen = ref.generator
        if run_first:
            gen.run_to_end()
        for bad in (10, 11, 12, -1, 1.0, True):
            with pytest.raises(PlanningError, match="waypoint"):
                gen.waypoint(bad)
        np.testing.assert_allclose(gen.waypoint(9), [0.6, 0.0], atol=1e-12)
        gen.run_to_end()
        assert gen.n_phases == 9 and ref.finished
        np.testing.assert_allclose(ref.sample(ref.t_final + 1.0).com[:2], [0.6, 0.0], atol=1e-9)


def test_a_velocity_walk_refuses_infeasible_start_feet():
    """As `FootstepList` refuses them: the velocity planner walked crossed or far-apart feet."""
    from mahru_gym.errors import FootstepError
    from mahru_gym.walking.build import reference_for_velocity
    from mahru_gym.walking.footsteps import Footstep

    for left_y, right_y, words in ((-0.09, 0.09, "lateral distance"), (1.0, -1.0, "lateral")):
        with pytest.raises(FootstepError, match=words):
            reference_for_velocity(
                (0.1, 0.0, 0.0),
                start_left=Footstep("left", 0.0, left_y, 0.0),
                start_right=Footstep("right", 0.0, right_y, 0.0),
            )
    with pytest.raises(FootstepError, match="a left and a right foot"):
        reference_for_velocity(
            (0.1, 0.0, 0.0),
            start_left=Footstep("right", 0.0, 0.09, 0.0),
            start_right=Footstep("right", 0.0, -0.09, 0.0),
        )
