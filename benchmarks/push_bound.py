"""How large a push *any* ankle/CoM/foothold residual could survive: LIPM capture-point bounds
at the evaluation protocol's push instants, beside the measured thresholds.

The nominal gait walks the protocol (`configs/eval/default.yaml`: 0.2 m/s, 4 s warm-up, the same
phase crossing as `envs.scenarios.push_trial`); at each push instant the measured CoM state gives
the capture point xi = c + c_dot / omega, and `walking.capture` gives, per direction, the largest
impulse m omega s that leaves the robot capturable (necessary for survival under the LIPM):

- ankle: xi stays in the current support polygon (ZMP anywhere in it; no new contact);
- step: plus the nominal next touchdown (the double support hull P' after the current single
  support P, `tau` seconds ahead): the ray's exit from the Minkowski sum `(1 - a) P + a P'`,
  `a = e^(-omega tau)` (`walking.capture.one_step_polygon`; before an audit the ZMP was held on
  the push's ray, `d0 + (d1 - d0) a`, which under-estimated it by up to 2.5 N s at the weakest
  phase and by more elsewhere: the "on ray" rows);
- foothold: the same with that landing moved up to `foothold_scale_m` along the push (in the
  planner's own clipping, i.e. what the foothold residual may ask for), when the push comes before
  the foothold cutoff;
- timing: the nominal landing, the rest of the single support played up to `1 + timing_scale`
  times as fast (what the timing residual's `gait_rate` may ask for: `tau / (1 + timing_scale)`;
  `--timing-scale`, default 0.75, that of the shipped `lean`);
- both: the moved landing, reached that much sooner.

The bounds are for an instantaneous push through the CoM. The protocol's 0.1 s push counts as
an instantaneous one of 0.83 of its impulse (the bounds x 1.21 where it ends before the
touchdown; printed), its application at the torso adds angular momentum that the LIPM leaves out
(worth a factor between 1 and about 1.4 against the robot), and the torque limits, the upper
body's own angular momentum (the torso residual's lean) and whether the swing leg can follow a
faster pattern are left out too: estimates, not proofs. `j90` rows take the weakest of the 8
phases, as the protocol does.

    .venv/bin/python benchmarks/push_bound.py [--protocol configs/eval/default.yaml]
        [--eval mahru_gym/policies/shipped/default/evaluation.json ...] [--timing-scale 0.75]
        [--json FILE]
"""

from __future__ import annotations

import argparse
import copy
import json
import math
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np

import mahru_gym  # noqa: F401  (registers the envs)
from mahru_gym.envs.scenarios import phase_crossed
from mahru_gym.evaluation import DIRECTIONS, j90, load_protocol
from mahru_gym.walking.capture import (
    capture_point,
    impulse_of_shift,
    one_step_polygon,
    one_step_shift,
    ray_exit_distance,
)
from mahru_gym.walking.footsteps import mean_heading
from mahru_gym.walking.phase import Support
from mahru_gym.walking.support import support_polygon

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "mahru_gym" / "policies" / "shipped"


def _one_step_bound(xi, ray, current, new, tau_s: float, mass: float, omega: float) -> float:
    """The largest impulse [N s] along `ray` after which a ZMP in `current` until `tau_s` and in
    `new` after it captures the capture point `xi` (`one_step_polygon`), 0 if none does."""
    d = ray_exit_distance(xi, one_step_polygon(current, new, omega, tau_s), ray)
    return impulse_of_shift(max(d, 0.0), mass, omega)


def _on_ray_bound(d0: float, d_new: float, tau_s: float, mass: float, omega: float) -> float:
    """The impulse [N s] of `one_step_shift`, the ZMP held on the push's ray (the bound before an
    audit: a lower estimate of `_one_step_bound`); NaN where the ray's line misses the current
    support (the estimate does not apply; before the audit it read a meaningless distance)."""
    if not math.isfinite(d0):
        return math.nan
    return impulse_of_shift(max(one_step_shift(d0, d_new, omega, tau_s), 0.0), mass, omega)


def bounds_at_phase(phase: float, protocol, timing_scale: float = 0.75) -> dict:
    """Walk the nominal gait to the push instant of `phase`; the bounds [N s] per direction
    (`timing_scale`: the timing residual's largest rate change, for the timing columns)."""
    if not (math.isfinite(timing_scale) and 0.0 <= timing_scale <= 0.9):
        raise ValueError(f"timing_scale: expected a number in [0, 0.9], got {timing_scale!r}")
    env = gym.make(
        "MahruWalk-v0",
        command=tuple(protocol.command),
        foothold_residual=True,
        episode_s=protocol.push_warmup_s + 4.0,
    )
    u = env.unwrapped
    _obs, info = env.reset(seed=protocol.seed)
    zero = np.zeros(env.action_space.shape, np.float32)
    prev = info["gait_phase"]
    while True:
        _obs, _r, term, trunc, info = env.step(zero)
        if term or trunc:
            raise RuntimeError(f"the nominal walk ended before phase {phase}")
        if u.sim_time >= protocol.push_warmup_s and phase_crossed(prev, info["gait_phase"], phase):
            break
        prev = info["gait_phase"]
    m, d = u.model, u.data
    mujoco.mj_subtreeVel(m, d)
    mass = float(m.body_subtreemass[0])
    omega = math.sqrt(u.gait.gravity / u.gait.com_height)
    xi = capture_point(d.subtree_com[0], d.subtree_linvel[0], omega)
    ref = u.session.reference
    t = u.sim_time
    sample = ref.sample(t)
    if sample.support == Support.DOUBLE:
        raise RuntimeError("bounds_at_phase: the protocol's phases are in single support")
    size = (u.limits.foot_length, u.limits.foot_width)
    ph = next(q for q in ref.phases if q.index == sample.phase_index)
    tau = ph.t_start + ph.duration - t
    left_swings = sample.support == Support.RIGHT
    current = support_polygon(ph.left_from, ph.right_from, sample.support, *size)
    nxt = support_polygon(ph.left_to, ph.right_to, Support.DOUBLE, *size)  # after touchdown
    swing_to = ph.left_to if left_swings else ph.right_to
    planner = ref.generator.source
    j = sample.phase_index // 2
    movable = sample.phase_progress < u.config.foothold_cutoff and j == planner.committed
    heading = mean_heading(float(sample.left_foot[3]), float(sample.right_foot[3]))  # as pushes
    tau_fast = tau / (1.0 + timing_scale)
    out = {"t_s": t, "tau_s": tau, "support": sample.support.name, "xi": xi.tolist()}
    for name, ang in DIRECTIONS.items():
        a = ang + heading
        ray = np.array([math.cos(a), math.sin(a)])
        d0 = ray_exit_distance(xi, current, ray)
        d1 = ray_exit_distance(xi, nxt, ray)
        row = {
            "ankle": impulse_of_shift(max(d0, 0.0), mass, omega),
            "step": _one_step_bound(xi, ray, current, nxt, tau, mass, omega),
            "timing": _one_step_bound(xi, ray, current, nxt, tau_fast, mass, omega),
            "step on ray": _on_ray_bound(d0, d1, tau, mass, omega),
        }
        d2, hull = d1, None
        if movable:
            s = u.config.foothold_scale_m
            moved, _clipped = copy.deepcopy(planner).move_landing(
                j, swing_to.x + s * ray[0], swing_to.y + s * ray[1]
            )
            feet = (moved, ph.right_to) if left_swings else (ph.left_to, moved)
            hull = support_polygon(*feet, Support.DOUBLE, *size)
            d2 = max(d1, ray_exit_distance(xi, hull, ray))
        # the nominal or the moved landing, whichever captures more
        for key, t_new in (("foothold", tau), ("both", tau_fast)):
            row[key] = max(
                row["step" if key == "foothold" else "timing"],
                _one_step_bound(xi, ray, current, hull, t_new, mass, omega)
                if hull is not None
                else 0.0,
            )
        row["foothold on ray"] = _on_ray_bound(d0, d2, tau, mass, omega)
        row["both on ray"] = _on_ray_bound(d0, d2, tau_fast, mass, omega)
        out[name] = row
    out["mass_kg"], out["omega"] = mass, omega
    env.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--protocol", default=str(ROOT / "configs" / "eval" / "default.yaml"))
    ap.add_argument(
        "--eval",
        nargs="*",
        default=[str(SHIPPED / n / "evaluation.json") for n in ("default", "foothold")],
        help="evaluation JSONs whose measured thresholds are printed beside the bounds",
    )
    ap.add_argument(
        "--timing-scale",
        type=float,
        default=0.75,
        help="the timing residual's largest rate change, in [0, 0.9] (the shipped lean's 0.75)",
    )
    ap.add_argument("--json", help="write the bounds here")
    args = ap.parse_args()
    if not (math.isfinite(args.timing_scale) and 0.0 <= args.timing_scale <= 0.9):
        ap.error(f"--timing-scale: expected a number in [0, 0.9], got {args.timing_scale}")
    p = load_protocol(args.protocol)
    per_phase = {f"{ph:.3f}": bounds_at_phase(ph, p, args.timing_scale) for ph in p.push_phases}
    measured: dict = {}
    for path in args.eval:
        res = json.loads(Path(path).read_text())
        tag = Path(path).parent.name
        for c, r in res["controllers"].items():
            if "push" in r:
                key = c if c in ("zero", "stabilizer") else tag
                measured.setdefault(key, r["push"])
    first = next(iter(per_phase.values()))
    print(
        f"mass {first['mass_kg']:.2f} kg, omega {first['omega']:.3f} rad/s; N s per cm of"
        f" capture-point shift: {impulse_of_shift(0.01, first['mass_kg'], first['omega']):.2f}"
    )
    kinds = ("ankle", "step", "foothold", "timing", "both", "step on ray", "foothold on ray")
    for name in DIRECTIONS:
        print(f"\n{name}: largest impulse [N s] per gait phase")
        print(  # the bounds' columns, then the measured controllers' (a policy named like a
            # bound, the shipped `foothold`, prefixed: "meas. foothold")
            "phase   tau_s "
            + " ".join(f"{k:>9}" for k in kinds)
            + " "
            + " ".join(f"{('meas. ' + k)[:14]:>14}" for k in measured)
        )
        for ph, b in per_phase.items():
            meas = " ".join(f"{measured[k][name].get(ph, float('nan')):14.1f}" for k in measured)
            print(
                f"{ph}  {b['tau_s']:5.2f} "
                + " ".join(f"{b[name][k]:9.1f}" for k in kinds)
                + " "
                + meas
            )
        j = " ".join(  # (the "on ray" rows over the phases where they apply)
            f"{j90([v for b in per_phase.values() if not math.isnan(v := b[name][k])]):9.1f}"
            for k in kinds
        )
        jm = " ".join(f"{j90(list(measured[k][name].values())):14.1f}" for k in measured)
        print(f"j90          {j} {jm}")
    w = first["omega"] * p.push_duration_s
    factor = w / (1.0 - math.exp(-w))  # a constant force over the push: J (1 - e^-w) / w counts
    print(
        f"\nthe protocol's {p.push_duration_s:g} s push counts as an instantaneous one of "
        f"{1.0 / factor:.3f} of its impulse: the bounds x {factor:.3f} where it ends before the "
        "touchdown (tau_s above it); its torso application, above the CoM, works the other way"
    )
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"per_phase": per_phase}, indent=1))


if __name__ == "__main__":
    main()
