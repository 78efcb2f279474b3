"""The analytical omni-directional walking pattern generator of Hong, Oh, You & Oh (2009).

Incremental and receding-horizon, as in PATTERN_SPEC §8.2: the start transient (QP(3), seeded by
the periodic module) emits phases 1..3; then at every boundary n the steady module solves QP(4)
over phases n+1..n+4 and emits only phase n+1; when the footstep source says the walk ends, the
stop transient (QP(3)) emits the last three phases. Footholds are pulled from a footstep source
one landing at a time, so a velocity command or a stop request changes the footholds beyond the
phase being executed without breaking continuity of c, c', c'', c''', p, p'.

Both horizontal axes share the phase timing and are solved together (one factorisation, two
right-hand sides) unless the equal-way-point remedy (§6.1) gives them different planning copies.
"""

from __future__ import annotations

import numpy as np

from mahru_gym.errors import PlanningError
from mahru_gym.walking import lipm, wls
from mahru_gym.walking.config import GaitConfig
from mahru_gym.walking.footsteps import Footstep, FootstepSource
from mahru_gym.walking.periodic import periodic_seed
from mahru_gym.walking.phase import Phase, Support
from mahru_gym.walking.zmp import rest_waypoint, ssp_waypoints

EQUAL_TOL_M = 1e-9  # way-points closer than this count as equal (§6.1)


def equal_waypoint_plan(
    waypoints: np.ndarray,
    durations: tuple[float, ...],
    weights: tuple[float, ...],
    kinds: tuple[str, ...],
    t_fix: float,
    w_ssp: float,
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Planning copy of a steady horizon after the equal-way-point remedy (§6.1, decision D7).

    Args:
        waypoints: `P_n..P_{n+4}` of one axis (5,) [m].
        durations, weights, kinds: of phases n+1..n+4.
        t_fix: lengthened planning duration of the affected DSPs [s].
        w_ssp: their new weight.

    A run of >= 3 consecutive equal way-points marks every DSP among phases n+2..n+4 whose two
    ends lie in the run: its planning duration becomes `max(dT, t_fix)` and its weight `w_ssp`.
    DSPs already at least `t_fix` long are left alone (PATTERN_SPEC §12.5 permits it; it spares
    the final lengthened DSP of every walk).
    """
    run_id = np.zeros(len(waypoints), dtype=int)
    for i in range(1, len(waypoints)):
        same = abs(waypoints[i] - waypoints[i - 1]) <= EQUAL_TOL_M
        run_id[i] = run_id[i - 1] if same else run_id[i - 1] + 1
    run_len = np.bincount(run_id)
    dts, wts = list(durations), list(weights)
    for k in range(1, len(durations)):  # planning phases n+2..n+4 (the executed one is k = 0)
        a, b = run_id[k], run_id[k + 1]
        if kinds[k] == "D" and a == b and run_len[a] >= 3 and dts[k] < t_fix:
            dts[k], wts[k] = t_fix, w_ssp
    return tuple(dts), tuple(wts)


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
        self._x = np.stack([self.omega * (c0 - self._p0), v0])  # X_0 (2, 2)
        self._v = np.zeros(2)  # p'(t_0) = 0 (D3)
        self._n = 0
        self._t = float(t_start)
        self.t_start = float(t_start)
        self.phases: list[Phase] = []
        self.n_phases: int | None = None  # N, once the source has said where the walk ends
        self.last_solution: dict[str, np.ndarray] = {}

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
        """ZMP way-point `P_i` (2,) [m]."""
        if i == 0:
            return self._p0
        j = (i + 1) // 2
        if self._is_last(i):
            return rest_waypoint(self.placement(j - 2), self.placement(j - 1))
        heel, toe = ssp_waypoints(self.placement(j - 1), self.gait.zmp_slope, self.gait.ssp_duration)
        return heel if i % 2 == 1 else toe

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
        return times, np.stack([self.waypoint(i) for i in range(len(times))])

    def footholds(self) -> list[Footstep]:
        """Every foothold of the emitted phases in order: both start feet, then the landings."""
        feet = [self.placement(-1), self.placement(0)]
        k = max((p.index // 2 for p in self.phases), default=0)
        feet += [f for f in (self.placement(j) for j in range(1, k + 1)) if f is not None]
        return feet

    def final_zmp(self) -> np.ndarray | None:
        return self.waypoint(self.n_phases) if self.finished else None

    # -- emission -------------------------------------------------------------------------------
    def _emit(self, i: int, beta: np.ndarray) -> Phase:
        """Append phase i with raw coefficients `beta` (4, 2) and propagate the state."""
        dt = self.duration(i)
        p_start = self.waypoint(i - 1)
        j = i // 2
        if i % 2 == 1:  # DSP between L_{j-1} and L_j (j = (i-1)/2)
            feet = (self.placement(j - 1), self.placement(j))
            moving = (None, None)
            support = Support.DOUBLE
        else:  # SSP on L_{j-1}, swinging L_{j-2} -> L_j
            feet = (self.placement(j - 1), self.placement(j - 2))
            moving = (None, self.placement(j))
            support = Support.LEFT if feet[0].side == "left" else Support.RIGHT
        ends = [m if m is not None else f for f, m in zip(feet, moving, strict=True)]
        by_side = {f.side: (f, e) for f, e in zip(feet, ends, strict=True)}
        phase = Phase(
            index=i,
            kind="D" if i % 2 == 1 else "S",
            t_start=self._t,
            duration=dt,
            omega=self.omega,
            zmp_coeffs=np.vstack([beta, p_start]),
            com_start=p_start + self._x[0] / self.omega,
            com_vel_start=self._x[1].copy(),
            support=support,
            left_from=by_side["left"][0],
            left_to=by_side["left"][1],
            right_from=by_side["right"][0],
            right_to=by_side["right"][1],
        )
        self.phases.append(phase)
        self._x = lipm.propagate(self.omega, dt, self._x, beta)
        self._v = lipm.row_g(dt) @ beta
        self._n, self._t = i, self._t + dt
        return phase

    def _solve(self, first: int, n: int, x_f, v_f, steady: bool) -> np.ndarray:
        """QP(n) over phases first..first+n-1 from the current state; raw beta (n, 4, 2)."""
        idx = range(first, first + n)
        wps = np.stack([self.waypoint(i) for i in range(first - 1, first + n)])
        dts = tuple(self.duration(i) for i in idx)
        wts = tuple(self.weight(i) for i in idx)
        kinds = tuple("D" if i % 2 == 1 else "S" for i in idx)
        v_s = self._v
        if not steady:
            sol = wls.solve_block(self.omega, dts, wts, wps, self._x, v_s, x_f, v_f)
            self.last_solution = {"waypoints": wps, "beta": sol, "durations": np.array([dts, dts])}
            return sol
        plans = [
            equal_waypoint_plan(
                wps[:, a], dts, wts, kinds, self.gait.equal_waypoint_fix_duration, self.gait.ssp_weight
            )
            for a in range(2)
        ]
        if plans[0] == plans[1]:
            sol = wls.solve_block(self.omega, *plans[0], wps, self._x, v_s, x_f, v_f)
        else:
            sol = np.concatenate(
                [
                    wls.solve_block(
                        self.omega, *plans[a], wps[:, a : a + 1], self._x[:, a : a + 1],
                        v_s[a : a + 1], x_f[:, a : a + 1], v_f[a : a + 1],
                    )
                    for a in range(2)
                ],
                axis=2,
            )
        self.last_solution = {
            "waypoints": wps, "beta": sol, "durations": np.array([plans[0][0], plans[1][0]])
        }
        return sol

    def emit_next(self) -> list[Phase]:
        """Plan and emit the next phase (three at the start and at the stop); [] when finished."""
        if self.finished:
            return []
        n = self._n
        if n == 0:
            return self._start()
        j = n // 2
        if n % 2 == 1:  # the SSP about to start swings to L_{(n+1)/2}: fix it for good
            self.source.commit((n + 1) // 2)
        elif self.placement(j + 2) is None:  # the walk ends with the step to L_{j+1}: N = n + 3
            self.source.commit(j + 1)
            self.n_phases = n + 3
            zero = np.zeros(2)
            beta = self._solve(n + 1, 3, np.zeros((2, 2)), zero, steady=False)
            return [self._emit(n + 1 + k, beta[k]) for k in range(3)]
        beta = self._solve(n + 1, 4, self._x, self._v, steady=True)  # D1, D2
        return [self._emit(n + 1, beta[0])]

    def _start(self) -> list[Phase]:
        if self.placement(3) is None:
            have = sum(self.placement(j) is not None for j in (1, 2))
            raise PlanningError(
                f"footsteps: the method needs at least 3 footsteps (N >= 7 phases), got {have}"
            )
        self.source.commit(1)
        seed = periodic_seed(
            self.omega,
            np.array([self.duration(i) for i in range(3, 7)]),
            np.stack([self.waypoint(i) for i in range(2, 7)]),
        )
        self.seed = seed
        beta = self._solve(1, 3, seed.x3, seed.zmp_vel_t3, steady=False)
        return [self._emit(k + 1, beta[k]) for k in range(3)]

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
