"""Footsteps: poses, step limits, the no-overlap rule, and footstep sources.

A footstep is the pose of a sole centre on the ground: `(x, y, yaw)` in the world frame, plus the
ground height `z` under it. Steps are checked in the frame of the stance foot (x forward, y left).

A *footstep source* feeds the pattern generator one landing at a time (`get(j)`, j = 1, 2, ...)
and is told which landings are fixed for good (`commit(j)`): the swing target of the next single
support, committed when the phase before it is planned (so during a double support the landing
after it is fixed too). Two sources live here: `FootstepList` (an explicit, validated list) and
`VelocityFootstepPlanner` (velocity commands that may change at any time, and a stop request).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

from mahru_gym.errors import FootstepError
from mahru_gym.walking.config import FootstepLimits

Side = Literal["left", "right"]


def other_side(side: Side) -> Side:
    return "right" if side == "left" else "left"


def wrap_angle(a: float) -> float:
    """Angle wrapped to [-pi, pi) [rad]."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def mean_heading(yaw_a: float, yaw_b: float) -> float:
    """The heading halfway between two yaws [rad], across +-pi (not wrapped itself)."""
    return yaw_b + wrap_angle(yaw_a - yaw_b) / 2


@dataclass(frozen=True)
class Footstep:
    """Pose of one sole centre. `x, y, z` [m] world frame, `yaw` [rad] about world z."""

    side: Side
    x: float
    y: float
    yaw: float
    z: float = 0.0

    def __post_init__(self) -> None:
        if self.side not in ("left", "right"):
            raise FootstepError(f"side: expected 'left' or 'right', got {self.side!r}")
        for name in ("x", "y", "yaw", "z"):
            v = getattr(self, name)
            try:
                finite = not isinstance(v, bool) and math.isfinite(v)
            except TypeError:  # a string, None
                finite = False
            if not finite:
                raise FootstepError(f"{name}: expected a finite number, got {v!r}")

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y])

    @property
    def heading(self) -> np.ndarray:
        """Unit vector of the foot's forward axis in the world xy-plane."""
        return np.array([math.cos(self.yaw), math.sin(self.yaw)])

    def pose4(self) -> np.ndarray:
        """`[x, y, z, yaw]`."""
        return np.array([self.x, self.y, self.z, self.yaw])

    def relative_to(self, ref: Footstep) -> tuple[float, float, float]:
        """`(dx, dy, dyaw)` of this foot in the frame of `ref` [m, m, rad]."""
        c, s = math.cos(ref.yaw), math.sin(ref.yaw)
        ex, ey = self.x - ref.x, self.y - ref.y
        return c * ex + s * ey, -s * ex + c * ey, wrap_angle(self.yaw - ref.yaw)


def sole_corner_points(
    x: float, y: float, yaw: float, length: float, width: float
) -> list[tuple[float, float]]:
    """Corners of the sole rectangle centred at (x, y) with `yaw`, counter-clockwise [m], as
    float pairs (for per-step use; `sole_corners` is the array form)."""
    c, s = math.cos(yaw), math.sin(yaw)
    hl, hw = length / 2, width / 2
    return [
        (x + sx * hl * c - sy * hw * s, y + sx * hl * s + sy * hw * c) for sx, sy in _CORNER_SIGNS
    ]


def sole_corners(fs: Footstep, length: float, width: float) -> np.ndarray:
    """Corners (4, 2) of the sole rectangle, counter-clockwise [m]."""
    return np.array(sole_corner_points(fs.x, fs.y, fs.yaw, length, width))


_CORNER_SIGNS = ((1, 1), (-1, 1), (-1, -1), (1, -1))
_ROT = np.array([-1.0, 1.0])


def _vertex_edge_distance(v: np.ndarray, q: np.ndarray, e: np.ndarray) -> float:
    """Smallest distance [m] of the vertices `v` (..., K, 2) to the edges `e` (..., L, 2) that
    start at `q` (..., L, 2); leading dimensions broadcast."""
    d = v[..., :, None, :] - q[..., None, :, :]  # (..., K, L, 2)
    e = e[..., None, :, :]
    t = np.minimum(np.maximum((d * e).sum(axis=-1) / (e * e).sum(axis=-1), 0.0), 1.0)
    r = d - t[..., None] * e
    return float(np.sqrt((r * r).sum(axis=-1).min()))


def polygon_gap(pa: np.ndarray, pb: np.ndarray) -> float:
    """Signed gap between two convex polygons (K, 2), (L, 2) [m]: > 0 apart, <= 0 overlapping.

    If they overlap, minus the smallest penetration along the edge normals (separating axes);
    if not, the smallest vertex-to-edge distance. Vectorised over all edges and vertex-edge pairs
    (walk validation calls it once per footstep, the velocity planner up to 200 times a landing).
    """
    k = len(pa)
    verts = np.concatenate([pa, pb])  # (K+L, 2)
    edges = np.concatenate([pa[1:], pa[:1], pb[1:], pb[:1]]) - verts  # edge i starts at verts[i]
    normals = edges[:, ::-1] * _ROT  # [-e_y, e_x], not normalised
    proj = verts @ normals.T  # (K+L, K+L): vertex x axis
    a, b = proj[:k], proj[k:]
    overlap = np.minimum(a.max(axis=0) - b.min(axis=0), b.max(axis=0) - a.min(axis=0))
    if overlap.min() > 0:  # no separating axis
        return -float((overlap / np.sqrt((edges * edges).sum(axis=1))).min())
    return min(_vertex_edge_distance(pa, pb, edges[k:]), _vertex_edge_distance(pb, pa, edges[:k]))


def clear_by_lateral_axis(stance: Footstep, foot: Footstep, limits: FootstepLimits) -> bool:
    """A sufficient test of `foot_gap(stance, foot) >= limits.min_foot_clearance`, in floats:
    the gap between the two soles' projections on the stance sole's lateral axis is a lower bound
    of their distance (convex sets), and it must exceed the clearance by 1e-9 m (rounding), so a
    True never disagrees with `foot_gap`. Side by side soles pass it; the rest need `foot_gap`
    (a planner places a landing with many such tests)."""
    c, s = math.cos(stance.yaw), math.sin(stance.yaw)
    lateral = -s * (foot.x - stance.x) + c * (foot.y - stance.y)
    dyaw = foot.yaw - stance.yaw
    w, length = limits.foot_width, limits.foot_length
    half_foot = 0.5 * (length * abs(math.sin(dyaw)) + w * abs(math.cos(dyaw)))
    return abs(lateral) - 0.5 * w - half_foot >= limits.min_foot_clearance + 1e-9


def foot_gap(a: Footstep, b: Footstep, limits: FootstepLimits) -> float:
    """Signed gap between the two sole rectangles [m]."""
    ca = sole_corners(a, limits.foot_length, limits.foot_width)
    cb = sole_corners(b, limits.foot_length, limits.foot_width)
    return polygon_gap(ca, cb)


def _lateral_turn_gap_height(
    stance: Footstep,
    target: Footstep,
    limits: FootstepLimits,
    step_width: float,
    turn_name: str,
    height_name: str,
) -> list[str]:
    """The lateral, turn, clearance and height checks shared by steps and start feet."""
    _, dy, dyaw = target.relative_to(stance)
    lateral = dy if target.side == "left" else -dy
    out = []
    lo, hi = limits.min_step_width, step_width + limits.max_side_step
    if not lo - 1e-9 <= lateral <= hi + 1e-9:
        out.append(f"lateral distance {lateral:.3f} m is out of range; allowed [{lo}, {hi:.3f}] m")
    if abs(dyaw) > limits.max_turn + 1e-9:
        out.append(
            f"{turn_name} {dyaw:.3f} rad is out of range; "
            f"allowed [-{limits.max_turn}, {limits.max_turn}] rad"
        )
    gap = foot_gap(stance, target, limits)
    if gap < limits.min_foot_clearance - 1e-9:
        out.append(
            f"soles {'overlap' if gap <= 0 else 'too close'} (gap {gap:.3f} m); "
            f"need >= {limits.min_foot_clearance} m"
        )
    dz, hz = target.z - stance.z, limits.max_step_height
    if abs(dz) > hz + 1e-9:
        out.append(f"{height_name} {dz:.3f} m is out of range; allowed [-{hz}, {hz}] m")
    return out


def step_violations(
    stance: Footstep, target: Footstep, limits: FootstepLimits, step_width: float
) -> list[str]:
    """Why `target` is not a feasible landing next to `stance` (empty list if it is).

    Checked in the stance frame: forward step in `[-max_step_backward, max_step_forward]`, lateral
    distance of the sole centres in `[min_step_width, step_width + max_side_step]`, turn within
    `+-max_turn`, sole gap `>= min_foot_clearance`, and the ground height `z` of the landing within
    `+-max_step_height` of the stance foot's [m, rad].
    """
    if target.side == stance.side:
        return [f"side: steps must alternate, but the stance foot is also {stance.side}"]
    dx = target.relative_to(stance)[0]
    out = []
    lo, hi = -limits.max_step_backward, limits.max_step_forward
    if not lo - 1e-9 <= dx <= hi + 1e-9:
        out.append(f"forward step {dx:.3f} m is out of range; allowed [{lo}, {hi}] m")
    return out + _lateral_turn_gap_height(stance, target, limits, step_width, "turn", "step height")


def start_violations(
    left: Footstep, right: Footstep, limits: FootstepLimits, step_width: float
) -> list[str]:
    """Why the start feet are not a feasible stance (empty list if they are).

    The right foot is measured in the frame of the left one, against the step limits: fore-aft
    offset within `+-max(max_step_forward, max_step_backward)`, lateral distance in
    `[min_step_width, step_width + max_side_step]`, relative yaw within `+-max_turn`, sole gap
    `>= min_foot_clearance`, height difference within `+-max_step_height` [m, rad].
    """
    dx = right.relative_to(left)[0]
    reach = max(limits.max_step_forward, limits.max_step_backward)
    out = []
    if abs(dx) > reach + 1e-9:
        out.append(
            f"fore-aft offset {dx:.3f} m of the right foot is out of range; "
            f"allowed [-{reach}, {reach}] m"
        )
    return out + _lateral_turn_gap_height(
        left, right, limits, step_width, "relative yaw", "height difference"
    )


def check_start_feet(
    left: Footstep, right: Footstep, limits: FootstepLimits, step_width: float
) -> None:
    """`FootstepError` unless `left` and `right` are a left and a right foot in a feasible
    stance (`start_violations`): the start of every walk, listed or commanded."""
    if left.side != "left" or right.side != "right":
        raise FootstepError("start: expected a left and a right foot")
    bad = start_violations(left, right, limits, step_width)
    if bad:
        raise FootstepError("start (right foot seen from the left): " + "; ".join(bad))


def turn_in_place_gap(limits: FootstepLimits, step_width: float, turn: float) -> float:
    """Sole gap [m] of a turn in place by `turn` [rad] at the nominal width `step_width` [m].

    The placement rule of `planner`: the centre frame between the feet turns by `turn`; the right
    foot stays, the left one lands at `+step_width / 2` in the turned frame (mirror for a right
    turn, same gap).
    """
    stance = Footstep("right", 0.0, -step_width / 2, 0.0)
    landing = Footstep(
        "left", -math.sin(turn) * step_width / 2, math.cos(turn) * step_width / 2, turn
    )
    return foot_gap(stance, landing, limits)


class FootstepSource(Protocol):
    """What the pattern generator needs from a footstep planner."""

    @property
    def first_moving_start(self) -> Footstep:
        """Start pose of the foot that moves first (landing j = -1 in generator terms)."""

    @property
    def stance_start(self) -> Footstep:
        """Start pose of the foot that supports the first single-support phase (j = 0)."""

    def get(self, j: int) -> Footstep | None:
        """Landing `j >= 1`, or None if the walk ends before it."""

    def commit(self, j: int) -> None:
        """Landings `1..j` are final; `get(j + 1)` must then stay available."""


def start_feet(left: Footstep, right: Footstep, first_swing: Side) -> tuple[Footstep, Footstep]:
    """`(first_moving_start, stance_start)` from the two start feet."""
    return (left, right) if first_swing == "left" else (right, left)


class FootstepList:
    """An explicit walk: start feet plus successive landings, validated against the limits
    (`start_violations`, then `step_violations` of each landing next to the previous one).

    The list may be edited while the walk runs (`replace_from`), but only beyond the landings the
    generator has committed; the edit is seen at the generator's next `emit_next`.
    """

    def __init__(
        self,
        start_left: Footstep,
        start_right: Footstep,
        footsteps: list[Footstep],
        limits: FootstepLimits,
        step_width: float,
        min_steps: int = 3,
    ) -> None:
        check_start_feet(start_left, start_right, limits, step_width)
        if len(footsteps) < min_steps:
            raise FootstepError(
                f"footsteps: the method needs at least {min_steps} footsteps, got {len(footsteps)}"
            )
        self._first, self._stance = start_feet(start_left, start_right, footsteps[0].side)
        self._limits, self._step_width, self._min_steps = limits, step_width, min_steps
        self._committed = 0
        self._validate(self._stance, footsteps, 0)
        self.footsteps = tuple(footsteps)

    def _validate(self, prev: Footstep, footsteps: list[Footstep], offset: int) -> None:
        for i, fs in enumerate(footsteps):
            bad = step_violations(prev, fs, self._limits, self._step_width)
            if bad:
                raise FootstepError(f"footsteps[{offset + i}] ({fs.side}): " + "; ".join(bad))
            prev = fs

    @property
    def first_moving_start(self) -> Footstep:
        return self._first

    @property
    def stance_start(self) -> Footstep:
        return self._stance

    @property
    def committed(self) -> int:
        """Number of landings fixed for good (`commit`)."""
        return self._committed

    def get(self, j: int) -> Footstep | None:
        return self.footsteps[j - 1] if 1 <= j <= len(self.footsteps) else None

    def commit(self, j: int) -> None:
        self._committed = max(self._committed, j)

    def replace_from(self, j: int, footsteps: list[Footstep]) -> None:
        """Replace landings `j, j+1, ...` by `footsteps` (validated); the walk then ends with them.

        Raises:
            FootstepError: if the stop is planned already (every landing committed), if
                landing j is committed (`j <= committed`), beyond the end of the list,
                if a new landing is infeasible (named `footsteps[index]` in the whole walk), or if
                the walk would get shorter than `min_steps` or lose the landing after the committed
                ones. The list is left unchanged then.
        """
        c, n = self._committed, len(self.footsteps)
        if c >= n:  # the generator commits the last landing as it plans the stop (emit_next)
            raise FootstepError(
                f"replace_from: the walk's stop is planned already (all {n} landings are "
                "committed); start a new walk to go on"
            )
        if not c < j <= n + 1:
            raise FootstepError(
                f"replace_from: landing {j} cannot change; landings 1..{c} are committed, "
                f"allowed j in [{c + 1}, {n + 1}]"
            )
        new = [*self.footsteps[: j - 1], *footsteps]
        need = max(self._min_steps, c + 1)
        if len(new) < need:
            raise FootstepError(
                f"replace_from: the walk would have {len(new)} footsteps; need >= {need}"
            )
        self._validate(self._stance if j == 1 else self.footsteps[j - 2], list(footsteps), j - 1)
        self.footsteps = tuple(new)
