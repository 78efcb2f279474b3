"""Cost of the walking loop's control ticks against the raw physics, measured in one run.

    python benchmarks/bench_control_tick.py [--policy-steps 300] [--json FILE]

A policy step is `control_hz / policy_hz` calls of `WalkSession.step` (one at a 50 Hz policy
with the default 50 Hz control; at a 100 Hz policy the control runs at 100 Hz, as in the env,
with the IK at 50 Hz and a Hermite curve in between); its cost is compared with the raw physics of
the same number of physics steps, timed right after on a copy of the same state (so contacts and
solver work match) with MuJoCo's sensors on each tick's last step only, as the session runs them
(`step_without_sensors`; it was `mj_step(nstep=...)` with sensors on every step, about 6 % more).
Offsets: `zero` passes zero arrays every tick (what an env does; bit for bit the nominal gait),
`random` draws a CoM offset (3,) up to 3 cm and ankle pitch/roll servo offsets (indices 4, 5,
10, 11) up to 0.1 rad at every policy step (an episode that ends is reset). Target: policy step
<= 1.3 x raw physics.

Per part (a second pass, the parts timed by wrapping them): reference sample, IK solve (incl.
its targets), feed-forward, physics (`mj_step` calls in the tick), measurement, end checks,
and the rest of `step` (argument checks, interpolation, queueing, torque statistics), as
medians per tick [us]; IK and feed-forward also per solve.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import mujoco
import numpy as np

from mahru_gym.sim.config import SimConfig
from mahru_gym.sim.session import WalkSession, step_without_sensors
from mahru_gym.walking.build import reference_for_path
from mahru_gym.walking.cli import positive_int

clock = time.perf_counter_ns
ANKLES = [4, 5, 10, 11]
PARTS = ("reference_us", "ik_us", "feedforward_us", "measure_us", "check_us")


def _offsets(rng, mode: str):
    com, ctrl = np.zeros(3), np.zeros(34)
    if mode == "random":
        com = rng.uniform(-0.03, 0.03, 3)
        ctrl[ANKLES] = rng.uniform(-0.1, 0.1, 4)
    return com, ctrl


def _new_walk(session: WalkSession) -> None:
    session.reset(reference_for_path("straight", steps=40))


def policy_cost(config: SimConfig, policy_hz: float, mode: str, steps: int, seed: int = 0):
    """Median [us] of one policy step, of the raw physics of its physics steps, their ratio."""
    if policy_hz > config.control_hz:  # one control tick per policy step, as the env runs it
        config = dataclasses.replace(config, control_hz=policy_hz)
    session = WalkSession(config)
    m, d = session.model, session.data
    scratch = mujoco.MjData(m)
    ticks = round(config.control_hz / policy_hz)
    rng = np.random.default_rng(seed)
    _new_walk(session)
    pol, raw, falls = [], [], 0
    for k in range(steps + 20):
        if session.end is not None:
            falls += session.end.reason.is_failure
            _new_walk(session)
        com, ctrl = _offsets(rng, mode)
        mujoco.mj_copyData(scratch, m, d)
        t0 = clock()
        for _ in range(ticks):
            session.step(com, ctrl)
            if session.end is not None:
                break
        t1 = clock()
        for _ in range(ticks):  # as the session runs them: sensors on each tick's last step only
            step_without_sensors(m, scratch, config.substeps - 1)
            mujoco.mj_step(m, scratch)
        t2 = clock()
        if k >= 20 and session.end is None:  # skip the warm-up
            pol.append((t1 - t0) / 1e3)
            raw.append((t2 - t1) / 1e3)
    pol, raw = np.array(pol), np.array(raw)
    return {
        "policy_step_us": float(np.median(pol)),
        "raw_physics_us": float(np.median(raw)),
        "ratio": float(np.median(pol / raw)),
        "policy_steps_per_s": 1e6 / float(np.median(pol)),
        "falls": falls,
    }


class _Timer:
    """Wraps `obj.name` to time its calls into `sink[key]` (the current tick's total)."""

    def __init__(self, sink: dict, key: str, calls: dict) -> None:
        self.sink, self.key, self.calls = sink, key, calls

    def wrap(self, obj, name):
        f = getattr(obj, name)

        def timed(*args, **kwargs):
            t0 = clock()
            r = f(*args, **kwargs)
            dt = clock() - t0
            self.sink[self.key] = self.sink.get(self.key, 0) + dt
            self.calls.setdefault(self.key, []).append(dt)
            return r

        setattr(obj, name, timed)
        return f


def part_costs(config: SimConfig, mode: str, ticks: int, seed: int = 0) -> dict[str, float]:
    """Per-tick medians [us] of each part of `WalkSession.step` (and IK/feed-forward per call)."""
    session = WalkSession(config)
    rng = np.random.default_rng(seed)
    tick, calls, rows = {}, {}, []
    keys = PARTS
    per_policy = max(1, round(config.control_hz / 50.0))  # control ticks per 50 Hz policy step

    def start() -> None:  # a new walk (a new reference and controller): wrap their parts
        _new_walk(session)
        ctl = session.controller
        parts = {
            "reference_us": [(session.reference, "sample")],
            "ik_us": [(ctl.ik, "solve")],
            "feedforward_us": [(ctl.ff, "torques")],
            "measure_us": [(session, "_measure")],  # one call per tick each (they were one
            "check_us": [(session, "_check")],  # key: its median per call x 2 overstated both)
        }
        for key, targets in parts.items():
            for obj, name in targets:
                if obj is not session or name not in session.__dict__:
                    _Timer(tick, key, calls).wrap(obj, name)

    start()
    raw_step = mujoco.mj_step

    def timed_step(*args, **kwargs):
        t0 = clock()
        raw_step(*args, **kwargs)
        dt = clock() - t0
        tick["physics_us"] = tick.get("physics_us", 0) + dt

    mujoco.mj_step = timed_step
    try:
        com, ctrl = _offsets(rng, mode)
        since_reset = 0
        for k in range(ticks + 40):
            if since_reset % per_policy == 0:  # a 50 Hz policy, aligned with the walk's start
                com, ctrl = _offsets(rng, mode)
            since_reset += 1
            tick.clear()
            t0 = clock()
            session.step(com, ctrl)
            total = clock() - t0
            if session.end is not None:
                start()
                since_reset = 0
                continue
            if k >= 40:
                row = {key: tick.get(key, 0) / 1e3 for key in (*keys, "physics_us")}
                row["rest_us"] = total / 1e3 - sum(row.values())
                row["tick_us"] = total / 1e3
                rows.append(row)
    finally:
        mujoco.mj_step = raw_step
    n = len(rows)
    out = {}
    for key in keys:  # median per call x calls per tick (the IK runs on some ticks only)
        c = np.array(calls.get(key, [0])[40:]) / 1e3
        per_tick = len(calls.get(key, [])) / (ticks + 40)
        out[key] = float(np.median(c)) * per_tick
        out[f"{key} per call"] = float(np.median(c))
        out[f"{key} calls/tick"] = per_tick
    out["physics_us"] = float(np.median([r["physics_us"] for r in rows]))
    out["tick_us"] = float(np.median([r["tick_us"] for r in rows]))
    # the median of each tick's own rest (a difference of the medians overstated it by ~16 %)
    out["rest_us"] = float(np.median([r["rest_us"] for r in rows]))
    out["ticks"] = n
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--policy-steps", type=positive_int, default=300)
    ap.add_argument("--ticks", type=positive_int, default=1200)
    ap.add_argument(
        "--ik-hz", type=float, nargs="*", help="IK rates to compare (default: the config's)"
    )
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    base = SimConfig()
    rates = args.ik_hz or [getattr(base, "ik_hz", base.control_hz)]
    results = {}
    for ik_hz in rates:
        cfg = SimConfig(ik_hz=ik_hz) if hasattr(base, "ik_hz") else base
        name = f"ik {ik_hz:g} Hz"
        res = {}
        for mode in ("zero", "random"):
            res[f"parts/{mode}"] = part_costs(cfg, mode, args.ticks)
        for mode in ("zero", "random"):
            for policy_hz in (50.0, 100.0):
                res[f"policy {policy_hz:g} Hz/{mode}"] = policy_cost(
                    cfg, policy_hz, mode, args.policy_steps
                )
        results[name] = res
        print(f"== {name} (control {cfg.control_hz:g} Hz, physics {cfg.physics_hz:g} Hz)")
        for mode in ("zero", "random"):
            r = res[f"parts/{mode}"]
            print(
                f"  parts [us/tick], {mode} offsets: "
                + ", ".join(f"{k} {r[k]:.1f}" for k in (*PARTS, "physics_us", "rest_us", "tick_us"))
                + " | per call: "
                + ", ".join(
                    f"{k} {r[k + ' per call']:.1f} x {r[k + ' calls/tick']:.2f}" for k in PARTS
                )
            )
        for key, r in res.items():
            if key.startswith("policy"):
                print(
                    f"  {key:>20}: step {r['policy_step_us']:7.1f} us, raw physics "
                    f"{r['raw_physics_us']:7.1f} us, ratio {r['ratio']:.3f}, "
                    f"{r['policy_steps_per_s']:.0f} policy steps/s, falls {r['falls']}"
                )
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
