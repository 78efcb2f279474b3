"""`WalkingReference.sample` (one time, float arithmetic) and `sample_arrays` (many times at
once) are two code paths for the same numbers: they must agree bit for bit on every field."""

from __future__ import annotations

import numpy as np
import pytest

from mahru_gym.walking import GaitConfig, VelocityFootstepPlanner
from mahru_gym.walking.build import reference_for_path
from mahru_gym.walking.config import FootstepLimits
from mahru_gym.walking.footsteps import Footstep
from mahru_gym.walking.generator import PatternGenerator
from mahru_gym.walking.reference import ARRAY_FIELDS, WalkingReference

G = GaitConfig()
L0, R0 = Footstep("left", 0.0, 0.09, 0.0), Footstep("right", 0.0, -0.09, 0.0)


def walk_times(ref, dt=0.005, before=0.5, after=1.0):
    """A controller's tick times from `before` s ahead of the walk to `after` s past its end,
    plus every phase boundary exactly (and just before it)."""
    gen = ref.generator
    t0, t1 = gen.phases[0].t_start, ref.t_final
    ticks = t0 - before + dt * np.arange(int(round((t1 - t0 + before + after) / dt)))
    bounds = np.array([p.t_start for p in gen.phases] + [t1])
    return np.unique(np.concatenate([ticks, bounds, np.nextafter(bounds, -np.inf)]))


def assert_paths_agree(ref, times, scalar=None):
    """`sample_arrays(times)` equals `sample(t)` at each time on every field, bit for bit;
    `scalar` gives the scalar samples if they were taken earlier (online)."""
    arr = ref.sample_arrays(times)
    scalar = scalar if scalar is not None else [ref.sample(float(t)) for t in times]
    assert len(scalar) == len(times)
    np.testing.assert_array_equal(arr["t"], times)
    for name in ARRAY_FIELDS:
        np.testing.assert_array_equal(
            arr[name], np.stack([getattr(s, name) for s in scalar]), err_msg=name
        )
    np.testing.assert_array_equal(arr["support"], [int(s.support) for s in scalar])
    np.testing.assert_array_equal(arr["phase_index"], [s.phase_index for s in scalar])
    np.testing.assert_array_equal(arr["phase_progress"], [s.phase_progress for s in scalar])
    return arr


@pytest.mark.parametrize("path", ["straight", "turn_left"])
def test_scalar_and_array_sampling_agree_over_a_whole_walk(path):
    """Rest before the walk, every phase (boundaries included), rest after it.

    Mutations caught (each seen failing): `swing_at` computing the lift bump as
    `sc**3 * (1 - sc)**3` (Python's pow, not numpy's: last-bit differences); `evaluate_phase_at`
    using `math.cosh`/`math.sinh`; `evaluate_phase_at` regrouping the c'' sum; `_rest` holding
    the last phase's start (not end) state after the walk in `sample_arrays` only;
    `sample_arrays` locating phases with `side="left"`; `sample_arrays` treating `t == t_0` as
    rest."""
    ref = reference_for_path(path, steps=4) if path == "straight" else reference_for_path(path)
    ref.generator.run_to_end()
    times = walk_times(ref)
    arr = assert_paths_agree(ref, times)
    # the times really cover rest, every phase and every support state
    n = ref.generator.n_phases
    assert set(arr["phase_index"]) == set(range(n + 2))
    assert set(arr["support"]) == {0, 1, 2}
    assert (arr["phase_progress"][arr["phase_index"] == 0] == 0.0).all()
    assert (arr["phase_progress"][arr["phase_index"] == n + 1] == 1.0).all()


def test_scalar_and_array_sampling_agree_on_a_velocity_walk_with_a_command_change():
    """A velocity-commanded walk sampled online as a controller (the command changes and the
    stop is requested mid-walk), then re-sampled at once with `sample_arrays`: the online scalar
    samples, the scalar samples taken afterwards and the array samples are all identical.

    Mutations caught (each seen failing): those of the path walks above (`sc**3` bump,
    `math.cosh`, `side="left"`), here on phases emitted lazily while the command changed."""
    planner = VelocityFootstepPlanner(G, FootstepLimits(), L0, R0, (0.15, 0.0, 0.0))
    ref = WalkingReference(PatternGenerator(G, planner))
    dt, t, online, times = 0.005, -0.3, [], []
    changed = stopped = False
    while not (ref.finished and t > ref.t_final + 0.5):
        if not changed and t >= 3.3:  # inside the single support of phase 6
            planner.set_command(0.05, 0.06, 0.3)
            changed = True
        if not stopped and t >= 7.1:
            planner.request_stop()
            stopped = True
        online.append(ref.sample(t))
        times.append(t)
        t += dt
    times = np.array(times)
    assert_paths_agree(ref, times, scalar=online)
    assert_paths_agree(ref, walk_times(ref))  # and exactly at the phase boundaries
    # the command change took effect (the walk turned and moved sideways) and the walk ended
    assert ref.generator.footholds()[-1].yaw > 0.2
    assert online[-1].com[1] > 0.05
    assert online[-1].phase_index == ref.generator.n_phases + 1
