"""A walk's log and its metrics (`sim.metrics`) on synthetic logs with known answers (no
simulation: the ticks and reference samples are hand-made)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from mahru_gym.sim.metrics import WalkLog, walk_metrics, zmp_margins
from mahru_gym.walking.phase import Support

FOOT = (0.22, 0.12)  # sole length, width [m]
HL, HW = FOOT[0] / 2, FOOT[1] / 2
LEFT0, RIGHT0 = (0.0, 0.09, 0.0, 0.0), (0.0, -0.09, 0.0, 0.0)  # [x, y, z, yaw], side by side
# turned to face +y: the left foot is on the -x side
LEFT90, RIGHT90 = (0.82, 1.0, 0.0, math.pi / 2), (1.0, 1.0, 0.0, math.pi / 2)
NAN2 = (math.nan, math.nan)

# (support, left ref, right ref, measured ZMP, signed distance outside the planned polygon)
CASES = [
    (Support.DOUBLE, LEFT0, RIGHT0, (0.0, 0.0), -HL),  # centre of the double-support rectangle
    (Support.DOUBLE, LEFT0, RIGHT0, (0.16, 0.0), 0.05),  # ahead of both toes
    (Support.LEFT, LEFT0, RIGHT0, (0.0, 0.0), 0.03),  # between the feet: outside the left sole
    (Support.LEFT, LEFT90, RIGHT90, (0.86, 0.92), -0.02),  # turned left sole, near its heel
    # right stance, left foot in the air (its z is not a yaw)
    (Support.RIGHT, (0.2, 0.09, 0.05, 0.0), RIGHT0, (0.0, -0.1), -0.05),
    (Support.RIGHT, LEFT90, RIGHT90, (1.0, 1.1), -0.01),  # turned sole: 0.01 from its toe
    (Support.DOUBLE, LEFT0, RIGHT0, NAN2, math.nan),  # airborne: no ZMP measured
    (Support.DOUBLE, LEFT0, RIGHT0, (HL + 0.06, 0.15 + 0.08), 0.1),  # beyond a corner (6-8-10)
    (Support.DOUBLE, LEFT0, RIGHT0, (HL, 0.0), 0.0),  # on the front edge: counts as inside
]
# CoM: 3 m along x then 4 m along y (distance 5 m, path 7 m); z varies and must not count
COM = [(0, 0), (1, 0), (2, 0), (3, 0), (3, 1), (3, 2), (3, 3), (3, 4), (3, 4)]
# CoM errors of magnitude 0.01 / 0.07 alternating, then 0.05: RMS 0.05 m, max 0.07 m
COM_ERR = [(0.01, 0.0), (0.0, 0.07), (0.0, -0.01), (-0.07, 0.0)] * 2 + [(0.03, 0.04)]
# ZMP errors of the 8 measured samples, magnitudes 0.01 / 0.07 alternating: RMS 0.05 m
ZMP_ERR = [(0.01, 0.0), (0.0, 0.07), (0.0, -0.01), (0.042, -0.056)] * 2
ZMP_ERR.insert(6, (0.0, 0.0))  # the unmeasured sample
T0, DT = 2.0, 0.01
FINAL_ZMP = np.array([3.3, 4.4])  # 0.5 m from the last CoM (3-4-5)
PELVIS_YAW = [0.0, 0.5, 3.0, -3.0, 1.0, 2.0, 2.5, 3.0, math.pi - 0.05]
FINAL_YAW = -math.pi + 0.05  # 0.1 rad from the last pelvis yaw, across +-pi
TORQUE = [0.2, 0.5, 0.93, 0.4, 0.3, 0.6, 0.1, 0.2, 0.3]
DEMAND = [0.2, 0.5, 1.7, 0.4, 0.3, 0.6, 0.1, 0.2, 1.2]
IK_RES = [1e-6, 2e-6, 1e-6, 2e-5, 3e-6, 1e-6, 1e-6, 1e-6, 1e-6]
IK_LIM = [True, False, False, True, False, False, False, True, False]


def make_log() -> WalkLog:
    """The synthetic walk recorded tick by tick with `WalkLog.record` (each tick carries the
    reference sampled at its instant)."""
    log = WalkLog()
    for k, (sup, lf, rf, zmp, _) in enumerate(CASES):
        com = np.array([*COM[k], 0.6 + 0.01 * k])
        zmp_ref = (np.zeros(2) if np.isnan(zmp[0]) else np.array(zmp)) - ZMP_ERR[k]
        sample = SimpleNamespace(
            com=np.array([COM[k][0] - COM_ERR[k][0], COM[k][1] - COM_ERR[k][1], 0.65]),
            zmp=zmp_ref,
            support=sup,
            left_foot=np.array(lf),
            right_foot=np.array(rf),
        )
        tick = SimpleNamespace(
            t=T0 + DT * k,
            com=com,
            zmp=None if np.isnan(zmp[0]) else np.array(zmp),
            pelvis=com + np.array([0.0, 0.0, 0.2]),
            pelvis_yaw=PELVIS_YAW[k],
            torque_ratio=TORQUE[k],
            torque_demand_ratio=DEMAND[k],
            reference=sample,
            control=SimpleNamespace(ik=SimpleNamespace(residual=IK_RES[k], limited=IK_LIM[k])),
        )
        log.record(tick)
    return log


def test_record_stacks_the_ticks_with_nan_for_a_missing_zmp():
    """Mutation caught (seen failing): `record` logging a missing ZMP as zeros."""
    arr = make_log().arrays()
    n = len(CASES)
    shapes = {"t": (n,), "com": (n, 3), "com_ref": (n, 3), "zmp": (n, 2), "zmp_ref": (n, 2)}
    shapes.update(support=(n,), left_ref=(n, 4), right_ref=(n, 4), pelvis=(n, 3))
    shapes.update(pelvis_yaw=(n,), torque_ratio=(n,), ik_residual=(n,), ik_limited=(n,))
    for name, shape in shapes.items():
        assert arr[name].shape == shape, name
    np.testing.assert_array_equal(arr["support"], [int(c[0]) for c in CASES])
    assert arr["support"].dtype.kind == "i"
    assert np.isnan(arr["zmp"][6]).all() and not np.isnan(np.delete(arr["zmp"], 6, 0)).any()
    np.testing.assert_array_equal(arr["left_ref"][5], LEFT90)
    assert "reason" not in arr


def test_zmp_margins_use_the_planned_feet_and_support_state():
    """Mutations caught (seen failing): a foot's yaw read from index 2 (z) instead of 3 (left
    or right foot); the support state ignored (always the double-support hull); the two feet
    swapped."""
    margins = zmp_margins(make_log().arrays(), *FOOT)
    expected = np.array([c[4] for c in CASES])
    np.testing.assert_allclose(margins, expected, atol=1e-12)
    assert np.isnan(margins[6])


def test_walk_metrics_of_a_synthetic_walk():
    """Every metric against its known value.

    Mutations caught (each seen failing): duration measured from t = 0; distance, path length
    or final position error of the reference CoM instead of the measured one; final heading
    error without `wrap_angle`; CoM RMS without the square root, or in 3-D (z included); CoM
    max error as the RMS; ZMP RMS with unmeasured samples as zero error; inside fraction with
    `< 0` (the on-edge ZMP counted outside) or over all samples (NaN included); max outside as
    the max |margin|; peak torque ratio as a mean; peak demand ratio read from `torque_ratio`;
    IK-limited fraction as a count; max IK residual as a mean; `fell` not made a bool."""
    log = make_log()
    m = walk_metrics(log.arrays(), FINAL_ZMP, FINAL_YAW, FOOT, fell=np.bool_(False), reason="end")
    expected = {
        "fell": False,
        "end_reason": "end",
        "duration_s": 8 * DT,
        "distance_m": 5.0,
        "path_length_m": 7.0,
        "final_position_error_m": 0.5,
        "final_heading_error_rad": 0.1,
        "com_rms_error_m": 0.05,
        "com_max_error_m": 0.07,
        "zmp_rms_error_m": 0.05,
        "zmp_inside_fraction": 5 / 8,  # -0.11, -0.02, -0.05, -0.01 and the on-edge 0.0
        "zmp_max_outside_m": 0.1,
        "peak_torque_ratio": 0.93,
        "peak_torque_demand_ratio": 1.7,
        "ik_limited_fraction": 1 / 3,
        "max_ik_residual": 2e-5,
    }
    assert m.keys() == expected.keys()
    for key, value in expected.items():
        if isinstance(value, float):
            assert m[key] == pytest.approx(value, abs=1e-12), key
            assert type(m[key]) is float, key
        else:
            assert m[key] == value and type(m[key]) is type(value), key


def test_walk_metrics_without_any_measured_zmp_and_of_a_single_tick():
    arr = make_log().arrays()
    arr["zmp"][:] = np.nan
    m = walk_metrics(arr, FINAL_ZMP, FINAL_YAW, FOOT, fell=True, reason="fell")
    assert m["fell"] is True and m["end_reason"] == "fell"
    assert math.isnan(m["zmp_rms_error_m"]) and math.isnan(m["zmp_max_outside_m"])
    assert m["zmp_inside_fraction"] == 0.0
    assert m["com_rms_error_m"] == pytest.approx(0.05, abs=1e-12)  # the CoM metrics still hold
    one = {k: v[-1:] for k, v in make_log().arrays().items()}
    m = walk_metrics(one, FINAL_ZMP, FINAL_YAW, FOOT, fell=False, reason=None)
    assert m["duration_s"] == 0.0 and m["distance_m"] == 0.0 and m["path_length_m"] == 0.0
    assert m["com_rms_error_m"] == pytest.approx(0.05, abs=1e-12)
    assert m["com_max_error_m"] == pytest.approx(0.05, abs=1e-12)
    assert m["zmp_inside_fraction"] == 1.0 and m["zmp_max_outside_m"] == 0.0
    assert m["ik_limited_fraction"] == 0.0 and m["end_reason"] is None


def test_walk_metrics_reject_an_empty_log():
    empty = {k: v[:0] for k, v in make_log().arrays().items()}
    with pytest.raises(ValueError, match="empty"):
        walk_metrics(empty, FINAL_ZMP, FINAL_YAW, FOOT, fell=False, reason=None)
