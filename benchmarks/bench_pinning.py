"""Vector envs with and without their processes pinned to CPUs (`mahru_gym.threads.pin_to_cpus`).

A vector env's processes meet at every step through pipes, and Linux tends to queue a process
woken by a pipe write on the writer's CPU: two workers woken by one step can then share one CPU
while another idles. This script steps the same vector envs with each process on a CPU of its
own and left to the scheduler, the two alternating in one run (`--repeats` pairs), and prints
the medians and ranges of the total env steps/s. Rows:

- `SubprocVecEnv(2)` (SB3, one env per process), `MahruWalk-v0`, zero action;
- `BatchedSubprocVecEnv(8)` over 2 blocks, the first in this process (`in_main`: what the
  trainer's `vec_env: batched` runs), `MahruWalkRobust-v1` with the exploration of training
  (N(0, 0.1) actions), compiled with `--native-ik`.

    .venv/bin/python benchmarks/bench_pinning.py [--steps N] [--repeats R] [--native-ik]
        [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from mahru_gym.threads import allowed_cpus, pin_to_cpus, single_threaded_workers
from mahru_gym.walking.cli import positive_int


class _Make:
    """A picklable env factory (the workers are spawned): `gym.make(env_id, **kwargs)`."""

    def __init__(self, env_id: str, **kwargs) -> None:
        self.env_id, self.kwargs = env_id, kwargs

    def __call__(self):
        import gymnasium as gym

        import mahru_gym  # noqa: F401

        return gym.make(self.env_id, **self.kwargs)


WARMUP = 20  # vector steps before the timed ones


def _rate(venv, actions: list[np.ndarray]) -> float:
    """Total env steps/s of `venv` over `actions` after the first `WARMUP`; closes it."""
    venv.seed(0)
    venv.reset()
    for a in actions[:WARMUP]:
        venv.step(a)
    t = time.perf_counter()
    for a in actions[WARMUP:]:
        venv.step(a)
    rate = venv.num_envs * (len(actions) - WARMUP) / (time.perf_counter() - t)
    venv.close()
    return rate


def subproc_rate(pin: bool, steps: int) -> float:
    from stable_baselines3.common.vec_env import SubprocVecEnv

    with single_threaded_workers():
        venv = SubprocVecEnv([_Make("MahruWalk-v0")] * 2, start_method="spawn")
    pinned = pin_to_cpus([p.pid for p in venv.processes]) if pin else {}
    if pin and not pinned:
        raise SystemExit("pinning is off here (one CPU, no affinity call, or MAHRU_GYM_PIN_CPUS=0)")
    a = np.zeros((2, *venv.action_space.shape), np.float32)
    return _rate(venv, [a] * (steps + WARMUP))


def batched_rate(pin: bool, steps: int, native_ik: bool) -> float:
    from mahru_gym.vec_env import BatchedSubprocVecEnv

    make = _Make("MahruWalkRobust-v1", native_ik=native_ik)
    venv = BatchedSubprocVecEnv([make] * 8, n_workers=2, in_main=True, pin_cpus=pin)
    if pin and not venv.pinned:
        raise SystemExit("pinning is off here (one CPU, no affinity call, or MAHRU_GYM_PIN_CPUS=0)")
    rng = np.random.default_rng(0)
    shape = (8, *venv.action_space.shape)
    n = steps + WARMUP
    return _rate(
        venv, [np.clip(rng.normal(0, 0.1, shape), -1, 1).astype(np.float32) for _ in range(n)]
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=positive_int, default=300, help="vector steps per measurement")
    ap.add_argument("--repeats", type=positive_int, default=5, help="pinned / unpinned pairs")
    ap.add_argument("--native-ik", action="store_true", help="the batched rows' envs compiled")
    ap.add_argument("--json", help="write the rates here")
    args = ap.parse_args()
    print(f"CPUs this process may use: {allowed_cpus() or 'unknown (no affinity call)'}")
    rows: dict[str, dict[str, list[float]]] = {}
    cases = {
        "SubprocVecEnv(2), MahruWalk-v0, zero action": lambda pin: subproc_rate(pin, args.steps),
        "BatchedSubprocVecEnv(8), 2 blocks, in_main, MahruWalkRobust-v1 exploration": (
            lambda pin: batched_rate(pin, max(args.steps // 4, 25), args.native_ik)
        ),
    }
    for name, fn in cases.items():
        rows[name] = {"pinned": [], "scheduler": []}
        for r in range(args.repeats):
            order = ("pinned", "scheduler") if r % 2 == 0 else ("scheduler", "pinned")
            for kind in order:
                rows[name][kind].append(fn(kind == "pinned"))
            print(
                f"{name}: pinned {rows[name]['pinned'][-1]:.0f}, "
                f"scheduler {rows[name]['scheduler'][-1]:.0f} env steps/s",
                flush=True,
            )
    print("\n| vector env | pinned | scheduler | pinned / scheduler |\n|---|---|---|---|")
    for name, r in rows.items():
        p, s = statistics.median(r["pinned"]), statistics.median(r["scheduler"])
        lo_p, hi_p = min(r["pinned"]), max(r["pinned"])
        lo_s, hi_s = min(r["scheduler"]), max(r["scheduler"])
        print(
            f"| {name} | {p:.0f} ({lo_p:.0f}-{hi_p:.0f}) | {s:.0f} ({lo_s:.0f}-{hi_s:.0f}) | "
            f"{p / s:.2f}x |"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"native_ik": args.native_ik, "rows": rows}, f, indent=2)


if __name__ == "__main__":
    main()
