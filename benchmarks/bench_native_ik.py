"""The compiled IK + feed-forward (`mahru_gym.native`) against the Python path, in one process.

Rows (medians over `--repeats`, the two paths alternating):

- one control tick's IK + feed-forward alone (`WalkingController.compute` on the same samples,
  a new random CoM offset every tick, as a residual policy gives), with the largest difference
  between the two paths' joint targets and torques;
- env steps of `MahruWalk-v1` with a zero action (flat) and of `MahruWalkRobust-v1` with
  N(0, 0.1) actions (the exploration of training; with the foothold and timing residuals too),
  in wall-clock and in process CPU time (the second is less disturbed by other work on the
  machine), and each against the raw `mj_step` time of its physics substeps (restored walking
  state; sensors on the last substep, as the env runs them).

    .venv/bin/python -m mahru_gym.native build      # once (about 2 minutes)
    .venv/bin/python benchmarks/bench_native_ik.py [--steps N] [--repeats R] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import gymnasium as gym
import numpy as np

import mahru_gym  # noqa: F401  (registers the envs)
from mahru_gym.control.ik import IkConfig
from mahru_gym.control.walker import NativeIk, WalkingController
from mahru_gym.native import NativeError, load


def tick_rows(ticks: int, repeats: int) -> dict:
    from mahru_gym.sim.config import SimConfig
    from mahru_gym.sim.session import WalkSession
    from mahru_gym.walking.build import reference_for_path

    ref = reference_for_path("straight", steps=40)
    session = WalkSession(SimConfig())
    session.reset(ref)
    model, spec = session.pin_model, session.spec
    q0 = session.controller.ik.q.copy()
    cfg = IkConfig(iterations=1)
    core = NativeIk(model, q0, cfg, True)
    rng = np.random.default_rng(0)
    samples = [ref.sample(1.0 + 0.02 * k) for k in range(ticks)]
    offsets = [rng.normal(0.0, 0.02, 3) for _ in range(ticks)]

    def run(native):
        ctl = WalkingController(model, spec, q0, cfg, native=core if native else None)
        t = time.perf_counter()
        out = [ctl.compute(s, o) for s, o in zip(samples, offsets, strict=True)]
        return (time.perf_counter() - t) / ticks * 1e6, out

    times = {False: [], True: []}
    outs = {}
    for _ in range(repeats):
        for native in (False, True):
            dt, outs[native] = run(native)
            times[native].append(dt)
    pairs = list(zip(outs[False], outs[True], strict=True))
    dq = max(float(np.abs(a.q_ref - b.q_ref).max()) for a, b in pairs)
    dtau = max(float(np.abs(a.tau_ff - b.tau_ff).max()) for a, b in pairs)
    return {
        "python_us": statistics.median(times[False]),
        "native_us": statistics.median(times[True]),
        "max_q_ref_diff_rad": dq,
        "max_tau_ff_diff_nm": dtau,
    }


def raw_physics_us(env, n_sub: int, n_mj: int = 400) -> float:
    """us per env step of raw physics: blocks of `n_sub` mj_steps (sensors on the last one only,
    as the env runs them) from the env's current walking state, which is restored after."""
    import mujoco

    from mahru_gym.sim.session import step_without_sensors

    m, d = env.unwrapped.model, env.unwrapped.data
    saved = mujoco.MjData(m)
    mujoco.mj_copyData(saved, m, d)
    t = time.perf_counter()
    for _ in range(n_mj // n_sub):
        step_without_sensors(m, d, n_sub - 1)
        mujoco.mj_step(m, d)
    dt = (time.perf_counter() - t) / (n_mj // n_sub)
    mujoco.mj_copyData(d, m, saved)
    return dt * 1e6


def env_rows(name: str, env_id: str, kwargs: dict, mode: str, steps: int, repeats: int) -> dict:
    envs = {flag: gym.make(env_id, native_ik=flag, **kwargs) for flag in (False, True)}
    for e in envs.values():
        e.reset(seed=0)
        for _ in range(50):  # 1 s of walking before the raw physics state
            e.step(np.zeros(e.action_space.shape, np.float32))
    n_sub = envs[False].unwrapped.session.config.substeps
    raw = statistics.median(raw_physics_us(envs[False], n_sub) for _ in range(repeats))
    wall, cpu = {False: [], True: []}, {False: [], True: []}
    for rep in range(repeats):
        for flag, e in envs.items():
            rng = np.random.default_rng(rep)  # both paths get the same actions: the same walk
            t, c = time.perf_counter(), time.process_time()
            for _ in range(steps):
                if mode == "zero":
                    a = np.zeros(e.action_space.shape, np.float32)
                else:
                    a = np.clip(rng.normal(0.0, 0.1, e.action_space.shape), -1, 1)
                    a = a.astype(np.float32)
                _, _, term, trunc, _ = e.step(a)
                if term or trunc:
                    e.reset()
            wall[flag].append((time.perf_counter() - t) / steps * 1e6)
            cpu[flag].append((time.process_time() - c) / steps * 1e6)
    row = {"raw_physics_us": raw}
    for flag, key in ((False, "python"), (True, "native")):
        row[f"{key}_wall_us"] = statistics.median(wall[flag])
        row[f"{key}_cpu_us"] = statistics.median(cpu[flag])
        row[f"{key}_steps_per_s"] = 1e6 / row[f"{key}_wall_us"]
        row[f"{key}_ratio_raw"] = row[f"{key}_wall_us"] / raw
    print(
        f"{name:<44} python {row['python_wall_us']:6.0f} us ({row['python_steps_per_s']:4.0f}/s, "
        f"{row['python_ratio_raw']:.2f}x raw), native {row['native_wall_us']:6.0f} us "
        f"({row['native_steps_per_s']:4.0f}/s, {row['native_ratio_raw']:.2f}x raw); CPU time "
        f"{row['python_cpu_us']:.0f} -> {row['native_cpu_us']:.0f} us; raw physics {raw:.0f} us",
        flush=True,
    )
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300, help="env steps (and IK ticks) per repeat")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args()
    if args.steps < 1 or args.repeats < 1:
        raise SystemExit("--steps and --repeats must be >= 1")
    try:
        load()
    except NativeError as exc:
        raise SystemExit(f"error: {exc}") from exc
    rows = {"ik_ff_tick": tick_rows(args.steps, args.repeats)}
    t = rows["ik_ff_tick"]
    print(
        f"{'IK + feed-forward, one tick':<44} python {t['python_us']:.1f} us, native "
        f"{t['native_us']:.1f} us ({t['python_us'] / t['native_us']:.1f}x); largest difference "
        f"q_ref {t['max_q_ref_diff_rad']:.1e} rad, tau_ff {t['max_tau_ff_diff_nm']:.1e} N m",
        flush=True,
    )
    rough_both = {"foothold_residual": True, "timing_residual": True}
    for name, env_id, kwargs, mode in (
        ("MahruWalk-v1, zero action, flat", "MahruWalk-v1", {}, "zero"),
        ("MahruWalkRobust-v1, N(0, 0.1) actions", "MahruWalkRobust-v1", {}, "explore"),
        ("  the same, foothold + timing residuals", "MahruWalkRobust-v1", rough_both, "explore"),
    ):
        rows[name.strip()] = env_rows(name, env_id, kwargs, mode, args.steps, args.repeats)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
