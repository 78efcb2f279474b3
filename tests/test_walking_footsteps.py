"""Footstep limits, the no-overlap rule, explicit lists and the velocity planner."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mahru_gym.errors import FootstepError
from mahru_gym.walking.config import FootstepLimits, GaitConfig
from mahru_gym.walking.footsteps import (
    Footstep,
    FootstepList,
    clear_by_lateral_axis,
    foot_gap,
    other_side,
    polygon_gap,
    step_violations,
    turn_in_place_gap,
)
from mahru_gym.walking.paths import PATHS, named_path
from mahru_gym.walking.planner import VelocityFootstepPlanner, footsteps_from_commands

LIM = FootstepLimits()
G = GaitConfig()
L0, R0 = Footstep("left", 0, 0.09, 0), Footstep("right", 0, -0.09, 0)


def test_polygon_gap_of_separated_touching_and_overlapping_squares():
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    assert polygon_gap(sq, sq + [2.0, 0]) == pytest.approx(1.0)
    assert polygon_gap(sq, sq + [2.0, 2.0]) == pytest.approx(math.sqrt(2))
    assert polygon_gap(sq, sq + [0.5, 0.25]) == pytest.approx(-0.5)


def test_feet_at_nominal_width_are_clear_and_rotated_inner_heel_collides():
    assert foot_gap(L0, R0, LIM) == pytest.approx(0.18 - 0.12)
    twisted = Footstep("left", 0.0, 0.09, math.radians(60))
    assert foot_gap(twisted, R0, LIM) < LIM.min_foot_clearance
    assert any("overlap" in v or "too close" in v for v in step_violations(R0, twisted, LIM, 0.18))


@pytest.mark.parametrize(
    ("step", "message"),
    [
        (
            Footstep("left", 0.55, 0.09, 0),
            "forward step 0.350 m is out of range; allowed [-0.2, 0.3] m",
        ),
        (Footstep("left", -0.1, 0.09, 0), "forward step -0.300 m"),
        (Footstep("left", 0.1, -0.05, 0), "lateral distance 0.040 m is out of range"),
        (Footstep("left", 0.1, 0.5, 0), "lateral distance 0.590 m"),
        (Footstep("left", 0.1, 0.09, 0.6), "turn 0.600 rad is out of range"),
        (Footstep("right", 0.1, -0.3, 0), "steps must alternate"),
    ],
)
def test_infeasible_explicit_footsteps_are_rejected_with_the_field(step, message):
    steps = [Footstep("right", 0.2, -0.09, 0), step, Footstep("right", 0.4, -0.09, 0)]
    with pytest.raises(FootstepError) as err:
        FootstepList(L0, R0, steps, LIM, 0.18)
    assert "footsteps[1]" in str(err.value)
    assert message in str(err.value)


@pytest.mark.parametrize("name", sorted(PATHS))
def test_named_paths_alternate_and_respect_the_limits(name):
    p = named_path(name)
    prev = {"left": p.start_left, "right": p.start_right}
    side = p.footsteps[0].side
    for fs in p.footsteps:
        assert fs.side == side
        other = prev["right" if side == "left" else "left"]
        assert step_violations(other, fs, LIM, p.gait.step_width) == []
        prev[side] = fs
        side = "right" if side == "left" else "left"
    last, before = p.footsteps[-1], p.footsteps[-2]
    dx, dy, dyaw = last.relative_to(before)
    assert abs(dx) < 1e-9 and abs(dyaw) < 1e-9 and abs(abs(dy) - p.gait.step_width) < 1e-9


def test_named_path_shapes():
    sq = named_path("square")
    end = sq.footsteps[-1]
    assert math.hypot(end.x, end.y) < 0.1 + 1e-9
    assert abs(math.remainder(end.yaw, 2 * math.pi)) < 1e-9
    assert max(f.x for f in sq.footsteps) == pytest.approx(1.2, abs=0.1)
    turn = named_path("turn_left")
    assert turn.footsteps[-1].yaw == pytest.approx(math.pi / 2)
    assert named_path("turn_right").footsteps[-1].yaw == pytest.approx(-math.pi / 2)
    assert named_path("side_left").footsteps[-1].y == pytest.approx(0.5 - 0.09)
    assert named_path("backward").footsteps[-1].x == pytest.approx(-1.5)
    zz = named_path("zigzag")
    assert zz.gait.ssp_duration == 0.95 and zz.gait.dsp_duration == 0.15
    yaws = [f.yaw for f in zz.footsteps]
    assert max(yaws) == pytest.approx(math.radians(20))
    assert min(yaws) == pytest.approx(math.radians(-20))


def test_velocity_commands_are_clipped_by_the_documented_rule():
    pl = VelocityFootstepPlanner(G, LIM, L0, R0, (5.0, -3.0, 9.0))
    t = G.step_duration
    assert pl.clipped
    assert pl.command == pytest.approx(
        (LIM.max_step_forward / t, -LIM.max_side_step / (2 * t), LIM.max_turn / (2 * t))
    )
    pl.set_command(0.1, 0.0, 0.0)
    assert not pl.clipped


def test_random_velocity_commands_give_feasible_alternating_steps():
    rng = np.random.default_rng(7)
    for trial in range(20):
        pl = VelocityFootstepPlanner(G, LIM, L0, R0, tuple(rng.uniform(-1, 1, 3)))
        j = 1
        for _ in range(6):
            pl.set_command(*rng.uniform([-0.3, -0.15, -0.4], [0.3, 0.15, 0.4]))
            for _ in range(3):
                fs = pl.get(j)
                stance = pl.get(j - 1) if j > 1 else pl.stance_start
                assert step_violations(stance, fs, LIM, G.step_width) == [], (trial, j)
                pl.commit(j)
                j += 1


def test_command_change_and_stop_keep_committed_landings():
    pl = VelocityFootstepPlanner(G, LIM, L0, R0, (0.2, 0.0, 0.0))
    first = [pl.get(j) for j in (1, 2, 3, 4)]
    pl.commit(2)
    pl.set_command(0.0, 0.1, 0.0)
    assert [pl.get(1), pl.get(2)] == first[:2]
    assert pl.get(3) != first[2]
    pl.commit(3)
    pl.request_stop()
    assert pl.get(3) is not None and pl.get(4) is not None and pl.get(5) is None
    dx, dy, dyaw = pl.get(4).relative_to(pl.get(3))
    assert abs(dx) < 1e-9 and abs(dyaw) < 1e-9
    with pytest.raises(FootstepError, match="stopping"):
        pl.set_command(0.1, 0, 0)


def test_leading_foot_moves_first_for_side_and_turn_commands():
    assert VelocityFootstepPlanner(G, LIM, L0, R0, (0, 0.1, 0)).first_moving_start.side == "left"
    assert VelocityFootstepPlanner(G, LIM, L0, R0, (0, -0.1, 0)).first_moving_start.side == "right"
    assert VelocityFootstepPlanner(G, LIM, L0, R0, (0, 0, 0.2)).first_moving_start.side == "left"
    pl = VelocityFootstepPlanner(G, LIM, L0, R0, (0.0, 0.05, 0.0))
    a, b = pl.get(1), pl.get(2)
    assert a.y == pytest.approx(0.09 + 0.1) and b.y == pytest.approx(-0.09 + 0.1)
    # turning: the leading foot (left for a left turn, right for a right one) turns by the
    # stride's whole yaw, 2 wz T, and the other follows to the same heading
    for wz, lead in ((0.1, "left"), (-0.1, "right")):
        pl = VelocityFootstepPlanner(G, LIM, L0, R0, (0.0, 0.0, wz))
        a, b = pl.get(1), pl.get(2)
        assert a.side == lead
        assert a.yaw == pytest.approx(2 * wz * G.step_duration) and b.yaw == pytest.approx(a.yaw)


def _straight_list(steps: int = 6) -> FootstepList:
    feet = [
        Footstep("right", 0.2 * (k + 1), -0.09, 0.0)
        if k % 2 == 0
        else Footstep("left", 0.2 * (k + 1), 0.09, 0.0)
        for k in range(steps)
    ]
    feet.append(Footstep(other_side(feet[-1].side), feet[-1].x, -feet[-1].y, 0.0))
    return FootstepList(L0, R0, feet, LIM, 0.18)


def test_a_velocity_walk_from_raised_start_feet_stays_at_their_height():
    """The planner walks a level floor at the stance sole's height: start feet 0.1 m up give
    landings 0.1 m up (they went back to z = 0, a 10 cm step down nobody asked for)."""
    up = [dataclasses.replace(f, z=0.1) for f in (L0, R0)]
    pl = VelocityFootstepPlanner(G, LIM, *up, (0.2, 0.0, 0.1))
    assert [pl.get(j).z for j in range(1, 6)] == [0.1] * 5
    # clipped landings (backward while turning: beyond the stance-frame limits) stay up too
    pl = VelocityFootstepPlanner(G, LIM, *up, (-0.2, 0.0, 0.2))  # (backward and turning)
    assert [pl.get(j).z for j in range(1, 9)] == [0.1] * 8 and pl.clipped_steps > 0
    # and so do a landing moved by the foothold residual and the steps of a command list
    pl.commit(1)
    moved, clipped = pl.move_landing(1, pl.get(1).x + 0.8, pl.get(1).y)
    assert clipped and moved.z == 0.1
    feet = footsteps_from_commands(*up, [(0.2, 0.0, 0.1)] * 4, "right", G)
    assert [f.z for f in feet] == [0.1] * len(feet)


def test_replace_from_changes_uncommitted_landings_only():
    src = _straight_list()
    moved = Footstep("right", 0.6, -0.14, 0.0)  # landing 3, 0.05 m further out
    src.commit(2)
    src.replace_from(3, [moved, *src.footsteps[3:]])
    assert src.get(3) == moved and len(src.footsteps) == 7
    msg = r"landing 2 cannot change; landings 1..2 are committed, allowed j in \[3, 8\]"
    with pytest.raises(FootstepError, match=msg):
        src.replace_from(2, list(src.footsteps[1:]))


def test_replace_from_validates_and_leaves_the_list_unchanged_on_error():
    src = _straight_list()
    before = src.footsteps
    with pytest.raises(FootstepError, match=r"footsteps\[3\] \(left\): forward step 0.400 m"):
        src.replace_from(4, [Footstep("left", 1.0, 0.09, 0.0)])
    with pytest.raises(FootstepError, match="the walk would have 2 footsteps; need >= 3"):
        src.replace_from(3, [])
    assert src.footsteps == before


def _steps_from(left: Footstep, right: Footstep) -> list[Footstep]:
    """Three straight steps of 0.2 m from the stance left foot (right foot first)."""
    return [
        Footstep("right", left.x + 0.2, left.y - 0.18, 0.0, left.z),
        Footstep("left", left.x + 0.4, left.y, 0.0, left.z),
        Footstep("right", left.x + 0.4, left.y - 0.18, 0.0, left.z),
    ]


@pytest.mark.parametrize(
    ("right", "message"),
    [
        (Footstep("right", 0.0, -4.9, 0.0), "lateral distance 4.990 m is out of range"),
        (Footstep("right", 0.0, 0.05, 0.0), "soles overlap (gap -0.080 m); need >= 0.01 m"),
        (Footstep("right", 0.0, -0.04, 0.0), "lateral distance 0.130 m is out of range"),
        (Footstep("right", 0.05, -0.09, 0.6), "relative yaw 0.600 rad is out of range"),
        (Footstep("right", 0.5, -0.09, 0.0), "fore-aft offset 0.500 m of the right foot"),
        (Footstep("right", 0.0, -0.09, 0.0, 0.2), "height difference 0.200 m is out of range"),
    ],
)
def test_infeasible_start_feet_are_rejected(right, message):
    with pytest.raises(FootstepError) as err:
        FootstepList(L0, right, _steps_from(L0, right), LIM, 0.18)
    assert str(err.value).startswith("start (right foot seen from the left): ")
    assert message in str(err.value)


@pytest.mark.parametrize(
    "right",
    [
        Footstep("right", 0.2, -0.09, 0.0),  # staggered
        Footstep("right", 0.0, -0.24, 0.3),  # wider and turned
        Footstep("right", 0.0, -0.09, 0.0, 0.1),  # on a 0.1 m step
    ],
)
def test_feasible_start_feet_are_accepted(right):
    assert FootstepList(L0, right, _steps_from(L0, R0), LIM, 0.18).stance_start == L0


def test_footstep_ground_height_is_bounded_relative_to_the_previous_foothold():
    up = [
        Footstep("right", 0.2, -0.09, 0.0, 0.1),
        Footstep("left", 0.4, 0.09, 0.0, 0.2),  # 0.1 m above the previous foothold
        Footstep("right", 0.4, -0.09, 0.0, 0.2),
    ]
    assert FootstepList(L0, R0, up, LIM, 0.18).footsteps == tuple(up)
    for z, bad in ((5.0, 4.9), (-5.0, -5.1), (0.27, 0.17)):
        steps = [*up[:1], Footstep("left", 0.4, 0.09, 0.0, z), up[2]]
        with pytest.raises(FootstepError) as err:
            FootstepList(L0, R0, steps, LIM, 0.18)
        assert (
            f"footsteps[1] (left): step height {bad:.3f} m is out of range; "
            "allowed [-0.15, 0.15] m" in str(err.value)
        )


def test_turn_in_place_by_max_turn_keeps_the_soles_apart_with_the_default_limits():
    assert turn_in_place_gap(LIM, G.step_width, LIM.max_turn) > LIM.min_foot_clearance
    assert turn_in_place_gap(LIM, G.step_width, 0.0) == pytest.approx(0.18 - 0.12)
    assert turn_in_place_gap(FootstepLimits(foot_length=0.5), 0.18, 0.4) < 0


def test_the_lateral_axis_test_never_passes_a_landing_foot_gap_refuses():
    """`clear_by_lateral_axis` is a sufficient test: over many random landings around a stance
    foot (the planner's candidates and beyond), it is True only where `foot_gap` meets the
    clearance, and it passes the side-by-side landings of straight walking."""
    lim = FootstepLimits()
    rng = np.random.default_rng(5)
    stance = Footstep("right", 0.3, -0.09, 0.4)
    passed = 0
    for _ in range(3000):
        dx, dy = rng.uniform(-0.3, 0.3), rng.uniform(0.0, 0.35)
        c, s = np.cos(stance.yaw), np.sin(stance.yaw)
        foot = Footstep(
            "left",
            stance.x + c * dx - s * dy,
            stance.y + s * dx + c * dy,
            stance.yaw + rng.uniform(-0.6, 0.6),
        )
        if clear_by_lateral_axis(stance, foot, lim):
            passed += 1
            assert foot_gap(stance, foot, lim) >= lim.min_foot_clearance
    assert passed > 300
    beside = Footstep("left", 0.3 - np.sin(0.4) * 0.18, -0.09 + np.cos(0.4) * 0.18, 0.4)
    assert clear_by_lateral_axis(stance, beside, lim)


@pytest.mark.parametrize("bad", ["0", None, True, float("nan")])
def test_a_footstep_coordinate_that_is_no_finite_number_is_named(bad):
    """A string or None reached `math.isfinite` and ended in a raw TypeError."""
    with pytest.raises(FootstepError, match=r"x: expected a finite number, got"):
        Footstep("left", bad, 0.0, 0.0)


def _heading_frame_velocity(command) -> tuple[float, float, float]:
    """The plan's mean CoM velocity over four strides (4-12 s) in the frame of the feet's mean
    yaw, and its yaw rate (the pattern, `reference_for_velocity`)."""
    from mahru_gym.walking.build import reference_for_velocity
    from mahru_gym.walking.footsteps import mean_heading

    ref = reference_for_velocity(command)
    samples = [ref.sample(t) for t in np.arange(4.0, 12.0001, 0.01)]
    yaw = np.unwrap([mean_heading(float(s.left_foot[3]), float(s.right_foot[3])) for s in samples])
    v = np.array([s.com_vel[:2] for s in samples])
    c, s_ = np.cos(yaw), np.sin(yaw)
    fwd, lat = (c * v[:, 0] + s_ * v[:, 1]).mean(), (-s_ * v[:, 0] + c * v[:, 1]).mean()
    return float(fwd), float(lat), float((yaw[-1] - yaw[0]) / 8.0)


def test_the_planned_walk_moves_at_the_command_and_turning_adds_the_documented_drift():
    """Without a yaw rate the plan walks at the command in the heading frame (to 1 mm/s); with
    one it turns at the command's rate, and translates with the lateral drift of about
    -vx yaw_rate T / 2 that planner.py and docs/METHOD.md §6.2 document (measured by an audit;
    a change of the placement rule that removes it must update them)."""
    for command in ((0.2, 0.0, 0.0), (0.0, 0.07, 0.0), (-0.1, -0.07, 0.0), (0.25, 0.05, 0.0)):
        fwd, lat, rate = _heading_frame_velocity(command)
        assert abs(fwd - command[0]) < 1e-3 and abs(lat - command[1]) < 1e-3, (command, fwd, lat)
        assert abs(rate) < 1e-4
    fwd, lat, rate = _heading_frame_velocity((0.2, 0.0, 0.2))
    assert rate == pytest.approx(0.2, abs=1e-3) and fwd == pytest.approx(0.197, abs=2e-3)
    assert lat == pytest.approx(-0.2 * 0.2 * 1.0 / 2, abs=3e-3)  # T = 1 s here: -0.02 m/s
    _, lat, rate = _heading_frame_velocity((0.0, 0.0, -0.2))
    assert rate == pytest.approx(-0.2, abs=1e-3) and abs(lat) < 3e-3
