"""A fingerprint of seeded env rollouts, to show that a change of the env's code is bit for bit.

Six envs (flat and rough, `-v0` and `-v1`, the residual groups, a named path) step seeded
actions (zero, N(0, 0.1) or U(-1, 1)) through resets, 7100 steps in all; a SHA-256 over every
observation's bytes, reward, end flags and the repr of every info entry, the resets' infos
(the randomization drawn) included, is printed per env (16 hex digits).
Run it before and after a change, on the same machine and package versions (MuJoCo's and
NumPy's arithmetic may differ between versions), and compare the JSON:

    .venv/bin/python benchmarks/rollout_fingerprint.py --json before.json
    ... change ...
    .venv/bin/python benchmarks/rollout_fingerprint.py --json after.json
    diff before.json after.json

`--native-ik` runs the same envs on the compiled IK and estimator (`python -m mahru_gym.native
build` first).
About 20 s.
"""

from __future__ import annotations

import argparse
import hashlib
import json

import gymnasium as gym
import numpy as np

import mahru_gym  # noqa: F401  (registers the envs)

CASES = (
    ("MahruWalk-v1", {}, "zero", 1500),
    ("MahruWalk-v0", {"command": (0.2, 0.0, 0.0)}, "zero", 800),
    ("MahruWalkRobust-v1", {}, "explore", 1500),
    ("MahruWalkRobust-v0", {"foothold_residual": True, "timing_residual": True}, "explore", 1500),
    (
        "MahruWalkRobust-v1",
        {"foothold_residual": True, "timing_residual": True, "torso_residual": True},
        "uniform",
        1000,
    ),
    ("MahruWalk-v1", {"path": "square"}, "zero", 800),
)


def action(rng: np.random.Generator, mode: str, shape) -> np.ndarray:
    if mode == "zero":
        return np.zeros(shape, np.float32)
    if mode == "explore":
        return rng.normal(0.0, 0.1, shape).astype(np.float32)
    return rng.uniform(-1.0, 1.0, shape).astype(np.float32)


def fingerprint(env_id: str, kwargs: dict, mode: str, steps: int, native_ik: bool) -> str:
    env = gym.make(env_id, native_ik=native_ik, **kwargs)
    h = hashlib.sha256()
    obs, info = env.reset(seed=3)
    h.update(obs.tobytes())
    h.update(repr(sorted((k, repr(v)) for k, v in info.items())).encode())
    rng = np.random.default_rng(5)
    for _ in range(steps):
        obs, reward, term, trunc, info = env.step(action(rng, mode, env.action_space.shape))
        h.update(obs.tobytes())
        items = sorted((k, repr(v)) for k, v in info.items())
        h.update(repr((float(reward), term, trunc, items)).encode())
        if term or trunc:
            obs, info = env.reset()
            h.update(obs.tobytes())
            h.update(repr(sorted((k, repr(v)) for k, v in info.items())).encode())
    env.close()
    return h.hexdigest()[:16]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--json", help="write the fingerprints here")
    ap.add_argument(
        "--native-ik", action="store_true", help="the compiled IK, feed-forward and estimator"
    )
    args = ap.parse_args()
    out = {}
    for env_id, kwargs, mode, steps in CASES:
        name = f"{env_id} {kwargs} {mode} x{steps}"
        out[name] = fingerprint(env_id, kwargs, mode, steps, args.native_ik)
        print(f"{out[name]}  {name}", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
