"""The compiled IK + feed-forward, physics, measurement and estimator (`mahru_gym.native`)
against the Python path, in one process.

Rows (medians over `--repeats`, the two paths alternating):

- one control tick's IK + feed-forward alone (`WalkingController.compute` on the same samples,
  a new random CoM offset every tick, as a residual policy gives), with the largest difference
  between the two paths' joint targets and torques;
- the parts of an env step (`bench_env.env_parts`: the physics timed in place, so the ratio is
  the one on the states the walk visits; a rough walk's physics varies with its contacts, and
  the two paths' walks part after a few seconds, by rounding) of `MahruWalk-v1` with a zero
  action (flat) and of `MahruWalkRobust-v1` with N(0, 0.1) actions (the exploration of
  training; with the foothold and timing residuals too): total, outside the physics, the
  ratio total / physics and the `WalkSession` without its physics (where the IK runs); on
  flat ground also the env step over the raw physics of as many substeps (`mj_step` in a
  loop on a restored walking state, `bench_env.raw_physics`), the issue's ratio;
- the same ratio with the machine's speed swings cancelled: blocks of the raw physics and,
  right after it, 100 env steps from the restored state, the paths alternating block by
  block (the median of the blocks' ratios; `interleaved_rows`).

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
from mahru_gym.walking.cli import positive_int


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


def env_rows(
    name: str, env_id: str, kwargs: dict, mode: str, steps: int, repeats: int, raw: bool = False
) -> dict:
    """The parts of an env step with each path (`bench_env.env_parts`: the physics timed in
    place, on the states the walk visits), medians over the repeats, the paths alternating.
    With `raw`, each repeat also times the raw physics (`bench_env.raw_physics`: `mj_step` in a
    loop on a restored walking state, the env's substeps with the sensors on the last), and the
    row gives the median env step over the median raw physics of as many substeps (the issue's
    ratio; on flat ground only: the raw state stands on the start patch)."""
    from bench_env import env_parts as parts  # this script's folder is on sys.path
    from bench_env import raw_physics

    envs = {flag: gym.make(env_id, native_ik=flag, **kwargs) for flag in (False, True)}
    runs = {False: [], True: []}
    raws = {False: [], True: []}
    for rep in range(repeats):
        for flag, e in envs.items():
            runs[flag].append(parts(e, steps, mode, seed=rep))
            if raw:
                n_sub = e.unwrapped.session.config.substeps
                raws[flag].append(raw_physics(e, max(2000, 100 * n_sub), n_sub) * n_sub * 1e6)
    row = {}
    for flag, key in ((False, "python"), (True, "native")):
        med = {k: statistics.median(r[k] for r in runs[flag]) for k in runs[flag][0]}
        if raw:
            med["raw physics"] = statistics.median(raws[flag])
            med["ratio total / raw physics"] = med["total"] / med["raw physics"]
        row[key] = med
    p, n = row["python"], row["native"]
    print(
        f"{name:<44} python {p['total']:5.0f} us ({p['outside physics']:4.0f} outside the "
        f"physics, {p['ratio total / physics']:.2f}x it), native {n['total']:5.0f} us "
        f"({n['outside physics']:4.0f}, {n['ratio total / physics']:.2f}x); session without "
        f"physics {p['session (without physics)']:.0f} -> {n['session (without physics)']:.0f} us",
        flush=True,
    )
    if raw:
        print(
            f"{'':<44} raw physics of as many substeps {p['raw physics']:.0f} / "
            f"{n['raw physics']:.0f} us: env step / raw physics python "
            f"{p['ratio total / raw physics']:.2f}x, native {n['ratio total / raw physics']:.2f}x",
            flush=True,
        )
    return row


def interleaved_rows(blocks: int, steps: int) -> dict:
    """The issue's ratio with the machine's speed swings cancelled: `blocks` times, for each
    path, the raw physics of a restored walking state (`bench_env.raw_physics`, 100 env steps'
    substeps, the sensors on each step's last) and right after it `steps` env steps of the
    flat `MahruWalk-v1` walk from that state (zero action; the walk 1 s in); each block's ratio
    is its median env step over its raw physics of as many substeps (a mean over its calls, as
    in `env_rows`), the row the median of the blocks' ratios (the paths take turns going first
    in a block)."""
    from bench_env import raw_physics  # this script's folder is on sys.path

    envs = {flag: gym.make("MahruWalk-v1", native_ik=flag) for flag in (False, True)}
    ratios = {False: [], True: []}
    for b in range(blocks):
        for flag in (False, True) if b % 2 == 0 else (True, False):  # who goes first alternates
            e = envs[flag]
            n_sub = e.unwrapped.session.config.substeps
            raw = raw_physics(e, 100 * n_sub, n_sub) * n_sub  # leaves the walk 1 s in
            act = np.zeros(e.action_space.shape, np.float32)
            times = []
            for _ in range(steps):
                t = time.perf_counter()
                e.step(act)
                times.append(time.perf_counter() - t)
            ratios[flag].append(statistics.median(times) / raw)
    row = {
        key: {"ratio env step / raw physics": statistics.median(ratios[flag]),
              "blocks": [round(r, 3) for r in ratios[flag]]}
        for flag, key in ((False, "python"), (True, "native"))
    }  # fmt: skip
    lo, hi = min(ratios[True]), max(ratios[True])
    print(
        f"{'flat, interleaved with the raw physics':<44} env step / raw physics python "
        f"{row['python']['ratio env step / raw physics']:.2f}x, native "
        f"{row['native']['ratio env step / raw physics']:.2f}x (median of {blocks} blocks; "
        f"native blocks {lo:.2f}-{hi:.2f}x)",
        flush=True,
    )
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0].replace("\n", " "))
    ap.add_argument(
        "--steps", type=positive_int, default=300, help="env steps (and IK ticks) per repeat"
    )
    ap.add_argument("--repeats", type=positive_int, default=5)
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args()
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
        rows[name.strip()] = env_rows(
            name, env_id, kwargs, mode, args.steps, args.repeats, raw=env_id == "MahruWalk-v1"
        )
    rows["flat, interleaved"] = interleaved_rows(max(3, 2 * args.repeats), 100)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
