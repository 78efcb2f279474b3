"""The analytical omni-directional walking pattern generator of Hong, Oh, You & Oh (2009).

Incremental and receding-horizon, as in docs/METHOD.md §4.6: the start transient (QP(3), seeded by
the periodic module) emits phases 1..3; then at every boundary n the steady module solves QP(4)
over phases n+1..n+4 and emits only phase n+1; when the footstep source says the walk ends, the
stop transient (QP(3)) emits the last three phases. Footholds are pulled from a footstep source
one landing at a time, so a velocity command or a stop request changes the footholds beyond the
phase being executed without breaking continuity of c, c', c'', c''', p, p'.

Both horizontal axes share the phase timing and are solved together (one factorisation, two
right-hand sides) unless the equal-way-point remedy (docs/METHOD.md §4.4) gives the robot's
sagittal and lateral axes different planning copies (then each is solved in the heading frame).

Speed (see `benchmarks/bench_pattern.py`): the way-points `P_0..P_n` of the emitted boundaries
depend only on committed landings, so they are stored as phases are emitted; the way-points of the
horizon are recomputed at every call (a footstep source may replace uncommitted landings between
calls). KKT factorisations, `A(dT)`, `B(dT)` and `G(dT)` are cached per duration.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import numpy as np

from mahru_gym.config import finite_float
from mahru_gym.errors import PlanningError
from mahru_gym.walking import lipm, wls
from mahru_gym.walking.config import GaitConfig
from mahru_gym.walking.footsteps import Footstep, FootstepSource, mean_heading
from mahru_gym.walking.periodic import periodic_seed
from mahru_gym.walking.phase import Phase, Support
from mahru_gym.walking.zmp import rest_waypoint, ssp_waypoints

EQUAL_TOL_M = 1e-9  # way-points closer than this count as equal (docs/METHOD.md §4.4)


def equal_waypoint_plan(
    waypoints: Sequence[float],
    durations: tuple[float, ...],
    weights: tuple[float, ...],
    kinds: tuple[str, ...],
    t_fix: float,
    w_ssp: float,
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Planning copy of a steady horizon after the equal-way-point remedy (decision D7,
    docs/METHOD.md §4.4).

    Args:
        waypoints: `P_n..P_{n+4}` along one axis of the heading frame (5,) [m].
        durations, weights, kinds: of phases n+1..n+4.
        t_fix: lengthened planning duration of the affected DSPs [s].
        w_ssp: their new weight.

    A run of >= 3 consecutive equal way-points marks every DSP among phases n+2..n+4 whose two
    ends lie in the run: its planning duration becomes `max(dT, t_fix)` and its weight `w_ssp`.
    DSPs already at least `t_fix` long are left alone (docs/METHOD.md §4.4, §5.3; it spares
    the final lengthened DSP of every walk).
    """
    same = [abs(waypoints[i] - waypoints[i - 1]) <= EQUAL_TOL_M for i in range(1, len(waypoints))]
    if not any(a and b for a, b in zip(same, same[1:], strict=False)):  # no run of 3: common case
        return tuple(durations), tuple(weights)
    run_id = [0]
    for eq in same:
        run_id.append(run_id[-1] if eq else run_id[-1] + 1)
    run_len = [run_id.count(r) for r in range(run_id[-1] + 1)]
    dts, wts = list(durations), list(weights)
    for k in range(1, len(durations)):  # planning phases n+2..n+4 (the executed one is k = 0)
        a, b = run_id[k], run_id[k + 1]
        if kinds[k] == "D" and a == b and run_len[a] >= 3 and dts[k] < t_fix:
            dts[k], wts[k] = t_fix, w_ssp
    return tuple(dts), tuple(wts)


def _has_equal_run(xy: list[tuple[float, float]]) -> bool:
    """Whether either axis of the way-points has >= 3 consecutive equal values (`EQUAL_TOL_M`)."""
    for a in (0, 1):
        prev = False
        for p, q in zip(xy, xy[1:], strict=False):
            same = abs(q[a] - p[a]) <= EQUAL_TOL_M
            if same and prev:
                return True
            prev = same
    return False


class PatternGenerator:
    """Walking pattern (ZMP and CoM, both axes) emitted one phase at a time.

    Args:
        gait: timing, weights, slope and CoM height.
        source: footstep source (`FootstepList`, `VelocityFootstepPlanner`, ...).
        com_xy: initial CoM (2,) [m]; default the midpoint of the start feet.
        com_vel_xy: initial CoM velocity (2,) [m/s]; default 0 (at rest).
        zmp_xy: measured initial ZMP `P_0` (2,) [m]; default the midpoint of the start feet.
        t_start: time of the first boundary `t_0` [s].
    """

    def __init__(
        self,
        gait: GaitConfig,
        source: FootstepSource,
        com_xy: np.ndarray | None = None,
        com_vel_xy: np.ndarray | None = None,
        zmp_xy: np.ndarray | None = None,
        t_start: float = 0.0,
    ) -> None:
        self.gait = gait
        self.source = source
        self.omega = lipm.omega_of(gait.com_height, gait.gravity)
        mid = rest_waypoint(source.first_moving_start, source.stance_start)
        self._p0 = np.array(mid if zmp_xy is None else zmp_xy, dtype=float)
        c0 = np.array(mid if com_xy is None else com_xy, dtype=float)
        v0 = np.zeros(2) if com_vel_xy is None else np.asarray(com_vel_xy, dtype=float)
        for name, arr in (("zmp_xy", self._p0), ("com_xy", c0), ("com_vel_xy", v0)):
            if arr.shape != (2,) or not np.all(np.isfinite(arr)):
                raise PlanningError(f"{name}: expected 2 finite numbers, got {arr}")
        if finite_float(t_start) is None:  # a real number (NumPy's too), not a bool, finite
            raise PlanningError(f"t_start: expected a finite time [s], got {t_start!r}")
        self._x = np.stack([self.omega * (c0 - self._p0), v0])  # X_0 (2, 2)
        # P_0..P_n of the emitted boundaries; they depend on committed landings only
        self._wps: list[tuple[float, float]] = [(float(self._p0[0]), float(self._p0[1]))]
        w_d, w_s = gait.dsp_weight, gait.ssp_weight  # by parity of the first horizon phase
        self._wts_from = {1: (w_d, w_s, w_d, w_s), 0: (w_s, w_d, w_s, w_d)}
        self._kinds_from = {1: ("D", "S", "D", "S"), 0: ("S", "D", "S", "D")}
        self._v = np.zeros(2)  # p'(t_0) = 0 (D3)
        self._n = 0
        self._t = float(t_start)
        self.t_start = float(t_start)
        self.phases: list[Phase] = []
        self.n_phases: int | None = None  # N, once the horizon has seen where the walk ends

    # -- footholds and way-points ---------------------------------------------------------------
    def placement(self, m: int) -> Footstep | None:
        """Foothold `L_m`: -1 first-moving start foot, 0 stance start foot, >= 1 landings."""
        if m == -1:
            return self.source.first_moving_start
        if m == 0:
            return self.source.stance_start
        return self.source.get(m)

    def _is_last(self, i: int) -> bool:
        """Whether boundary/phase index `i` is N (the final DSP)."""
        if i % 2 == 0:
            return False
        last = self.placement((i + 1) // 2) is None
        if last:
            self.n_phases = i
        return last

    def waypoint(self, i: int) -> np.ndarray:
        """ZMP way-point `P_i` (2,) [m], `0 <= i <= N`. Past the emitted phases it asks the
        footstep source for the landings `P_i` needs (a velocity planner places them by its
        current command, as the next `emit_next` would).

        Raises:
            PlanningError: `i` not an integer in `[0, N]` (past the walk's end there is no
                way-point; an index beyond it used to return a made-up point, or fail and leave
                the walk's end set wrong).
        """
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, numbers.Integral) or i < 0:
            raise PlanningError(f"waypoint: expected an index i >= 0, got {i!r}")
        i = int(i)
        if i >= len(self._wps):
            end = self._end_by(i)
            if end is not None and i > end:
                raise PlanningError(f"waypoint {i}: the walk ends at its way-point N = {end}")
        return np.array(self._waypoint_xy(i))

    def _end_by(self, i: int) -> int | None:
        """N if the walk ends at a boundary up to `i`, else None (`n_phases` left as it is: the
        horizon sets it)."""
        # N is odd, the first odd boundary whose landing is missing, and at least the last
        # emitted one (`len(self._wps) - 1`)
        for k in range((len(self._wps) - 1) | 1, i + 1, 2):
            if self.placement((k + 1) // 2) is None:
                return k
        return None

    def _waypoint_xy(self, i: int) -> tuple[float, float]:
        if i < len(self._wps):  # an emitted boundary (or P_0)
            return self._wps[i]
        j = (i + 1) // 2
        if self._is_last(i):
            return rest_waypoint(self.placement(j - 2), self.placement(j - 1))
        g = self.gait
        heel, toe = ssp_waypoints(self.placement(j - 1), g.zmp_slope, g.ssp_duration)
        return heel if i % 2 == 1 else toe

    def _waypoints(self, first: int, last: int) -> list[tuple[float, float]]:
        """`P_first..P_last` as (x, y) pairs [m]."""
        return [self._waypoint_xy(i) for i in range(first, last + 1)]

    def duration(self, i: int) -> float:
        """Duration `dT_i` [s] of phase i (executed timing)."""
        g = self.gait
        if i == 1:
            return g.first_dsp_duration
        if i % 2 == 0:
            return g.ssp_duration
        return g.last_dsp_duration if self._is_last(i) else g.dsp_duration

    def weight(self, i: int) -> float:
        return self.gait.ssp_weight if i % 2 == 0 else self.gait.dsp_weight

    # -- state ----------------------------------------------------------------------------------
    @property
    def finished(self) -> bool:
        return self.n_phases is not None and self._n >= self.n_phases

    @property
    def t_end(self) -> float:
        """End time of the last emitted phase [s]."""
        return self._t

    @property
    def boundary_state(self) -> tuple[np.ndarray, np.ndarray]:
        """`(X_n, p'(t_n))` at the last emitted boundary, (2, 2) and (2,)."""
        return self._x.copy(), self._v.copy()

    def waypoint_table(self) -> tuple[np.ndarray, np.ndarray]:
        """Boundary times `t_0..t_n` (n+1,) [s] and way-points `P_0..P_n` (n+1, 2) [m] of the
        phases emitted so far."""
        times = np.array([self.t_start] + [p.t_end for p in self.phases])
        return times, np.array(self._wps[: len(times)])

    def footholds(self) -> list[Footstep]:
        """Every foothold of the emitted phases in order: both start feet, then the landings."""
        feet = [self.placement(-1), self.placement(0)]
        k = max((p.index // 2 for p in self.phases), default=0)
        feet += [f for f in (self.placement(j) for j in range(1, k + 1)) if f is not None]
        return feet

    def final_zmp(self) -> np.ndarray | None:
        return self.waypoint(self.n_phases) if self.finished else None

    # -- emission -------------------------------------------------------------------------------
    def _emit(self, i: int, beta: np.ndarray, wps: np.ndarray, k: int) -> Phase:
        """Append phase i with raw coefficients `beta` (4, 2), start way-point `wps[k]` and end
        way-point `wps[k + 1]` [m], and propagate the state."""
        dt = self.duration(i)
        zmp_coeffs = np.empty((5, 2))
        zmp_coeffs[:4] = beta
        zmp_coeffs[4] = p_start = wps[k]
        j = i // 2
        if i % 2 == 1:  # DSP between L_{j-1} and L_j (j = (i-1)/2): both feet stay
            a, b = self.placement(j - 1), self.placement(j)
            left, right = (a, b) if a.side == "left" else (b, a)
            left_to, right_to, support = left, right, Support.DOUBLE
        else:  # SSP on L_{j-1}, swinging L_{j-2} -> L_j
            stance, swing, target = self.placement(j - 1), self.placement(j - 2), self.placement(j)
            if stance.side == "left":
                left, right, left_to, right_to = stance, swing, stance, target
                support = Support.LEFT
            else:
                left, right, left_to, right_to = swing, stance, target, stance
                support = Support.RIGHT
        phase = Phase(
            index=i,
            kind="D" if i % 2 == 1 else "S",
            t_start=self._t,
            duration=dt,
            omega=self.omega,
            zmp_coeffs=zmp_coeffs,
            com_start=p_start + self._x[0] / self.omega,
            com_vel_start=self._x[1].copy(),
            support=support,
            left_from=left,
            left_to=left_to,
            right_from=right,
            right_to=right_to,
        )
        self.phases.append(phase)
        self._x = lipm.propagate(self.omega, dt, self._x, beta)
        self._v = lipm.row_g_cached(dt) @ beta
        self._n, self._t = i, self._t + dt
        if len(self._wps) == i:
            self._wps.append((float(wps[k + 1, 0]), float(wps[k + 1, 1])))
        return phase

    def _solve(self, first: int, n: int, x_f, v_f, steady: bool) -> tuple[np.ndarray, np.ndarray]:
        """QP(n) over phases first..first+n-1 from the current state: raw beta (n, 4, 2) and the
        way-points `P_{first-1}..P_{first+n-1}` (n+1, 2)."""
        xy = self._waypoints(first - 1, first + n - 1)
        wps = np.array(xy)
        dts = tuple(self.duration(i) for i in range(first, first + n))
        v_s = self._v
        if not steady:
            wts = tuple(self.weight(i) for i in range(first, first + n))
            return wls.solve_block(self.omega, dts, wts, wps, self._x, v_s, x_f, v_f), wps
        wts, kinds = self._wts_from[first % 2], self._kinds_from[first % 2]
        # The remedy looks for equal way-points along the robot's own axes (sagittal, lateral:
        # the heading of the feet standing at the horizon's start), not the world's: a pause
        # facing 45 degrees has equal sagittal way-points and no equal world x or y (docs/METHOD
        # .md §4.4). The QP is the same on any pair of orthogonal axes, so where both axes keep
        # one plan the solve stays in world axes (at heading 0 the rotation is the identity).
        yaw = self._heading(first)
        c, s = math.cos(yaw), math.sin(yaw)  # (1, 0) at heading 0: the world axes to the bit
        rot = np.array([[c, s], [-s, c]])  # world -> heading frame, for (2,) columns
        wl = wps @ rot.T  # the way-points in the heading frame (rows are points)
        if _has_equal_run(wl.tolist()):
            fix, w_s = self.gait.equal_waypoint_fix_duration, self.gait.ssp_weight
            plans = [
                equal_waypoint_plan(wl[:, a].tolist(), dts, wts, kinds, fix, w_s) for a in range(2)
            ]
        else:  # the common case: equal_waypoint_plan would return the plan unchanged on both axes
            plans = [(dts, wts)] * 2
        if plans[0] == plans[1]:
            sol = wls.kkt_operator(self.omega, *plans[0]).solve(wps, self._x, v_s, x_f, v_f)
            return sol, wps
        xl, xfl, vl, vfl = self._x @ rot.T, x_f @ rot.T, rot @ v_s, rot @ v_f  # states' rows too
        sol = np.concatenate(
            [
                wls.solve_block(
                    self.omega,
                    *plans[a],
                    wl[:, a : a + 1],
                    xl[:, a : a + 1],
                    vl[a : a + 1],
                    xfl[:, a : a + 1],
                    vfl[a : a + 1],
                )
                for a in range(2)
            ],
            axis=2,
        )
        return sol @ rot, wps  # (n, 4, 2): each coefficient row back to world axes

    def _heading(self, i: int) -> float:
        """The robot's heading at the start of phase `i` [rad]: the mean yaw of the two feet
        standing then (DSP i: `L_{j-1}` and `L_j`; SSP i: the stance `L_{j-1}` and the swing
        foot's `L_{j-2}`; j = i // 2, as `_emit`)."""
        j = i // 2
        a, b = self.placement(j - 1), self.placement(j if i % 2 == 1 else j - 2)
        return mean_heading(a.yaw, b.yaw)

    def emit_next(self) -> list[Phase]:
        """Plan and emit the next phase (three at the start and at the stop); [] when finished."""
        if self.finished:
            return []
        n = self._n
        if n == 0:
            return self._start()
        j = n // 2
        # Commit rule: the swing target of the next SSP is fixed for good when the phase before
        # it is planned. At an odd boundary that is the SSP itself (landing (n+1)/2); at an even
        # boundary n = 2j the DSP about to start precedes the SSP to L_{j+1}. Then any later stop
        # may end at `committed + 1` and still leave the stop module its three phases.
        self.source.commit(j + 1)
        if n % 2 == 0 and self.placement(j + 2) is None:  # walk ends with the step to L_{j+1}
            self.n_phases = n + 3
            zero = np.zeros(2)
            beta, wps = self._solve(n + 1, 3, np.zeros((2, 2)), zero, steady=False)
            return [self._emit(n + 1 + k, beta[k], wps, k) for k in range(3)]
        self.n_phases = None  # an editable source may have moved the end; the horizon looks again
        beta, wps = self._solve(n + 1, 4, self._x, self._v, steady=True)  # D1, D2
        return [self._emit(n + 1, beta[0], wps, 0)]

    def _start(self) -> list[Phase]:
        if self.placement(3) is None:
            have = sum(self.placement(j) is not None for j in (1, 2))
            raise PlanningError(
                f"footsteps: the method needs at least 3 footsteps (N >= 7 phases), got {have}"
            )
        self.source.commit(2)  # the swing target after DSP 3 (commit rule of emit_next)
        seed = periodic_seed(
            self.omega,
            np.array([self.duration(i) for i in range(3, 7)]),
            np.array(self._waypoints(2, 6)),
        )
        self.seed = seed
        beta, wps = self._solve(1, 3, seed.x3, seed.zmp_vel_t3, steady=False)
        return [self._emit(k + 1, beta[k], wps, k) for k in range(3)]

    def extend_to(self, t: float) -> None:
        """Emit phases until the pattern covers time `t` [s] (or the walk is finished)."""
        while self._t <= t and not self.finished:
            self.emit_next()

    def run_to_end(self, max_phases: int = 100_000) -> list[Phase]:
        """Emit every remaining phase (the source must end the walk)."""
        while not self.finished:
            if len(self.phases) >= max_phases:
                raise PlanningError(f"walk did not end within {max_phases} phases")
            self.emit_next()
        return self.phases
