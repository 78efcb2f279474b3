"""MuJoCo's own cost on the heightfield, per solver option, on the states training visits.

Records `--states` states of `MahruWalkRobust-v0` walking over the bumps with the exploration's
N(0, 0.1) actions (`bench_env.py`'s "explore" mode), then, alternating the variants `--repeats`
times, restores each state and times 5 `mj_step`s on it: us per step, contacts, constraint rows
and Newton iterations (means over all steps; per variant the median over repeats). Then the env
itself with dense and sparse constraint Jacobians, alternating in one process (env steps/s).

    .venv/bin/python benchmarks/bench_physics.py [--states 400] [--repeats 3] [--env-steps 300]

The terrain scene uses sparse Jacobians (`<option jacobian="sparse"/>` in scene_terrain.xml);
the other variants were measured and not adopted (docs/SPEED.md, "MuJoCo itself").
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time

import gymnasium as gym
import mujoco
import numpy as np

import mahru_gym  # noqa: F401  (registers the envs)
from mahru_gym.walking.cli import positive_int

JAC = mujoco.mjtJacobian
VARIANTS = {
    "dense (MuJoCo's auto below 60 DOF)": {"jacobian": JAC.mjJAC_DENSE},
    "sparse (the terrain scene's)": {"jacobian": JAC.mjJAC_SPARSE},
    "dense, tolerance 1e-5": {"jacobian": JAC.mjJAC_DENSE, "tolerance": 1e-5},
    "dense, CCD tolerance 1e-4": {"jacobian": JAC.mjJAC_DENSE, "ccd_tolerance": 1e-4},
    "dense, 10 CCD iterations": {"jacobian": JAC.mjJAC_DENSE, "ccd_iterations": 10},
    "dense, 10 line-search iterations": {"jacobian": JAC.mjJAC_DENSE, "ls_iterations": 10},
    "dense, elliptic cones (other friction physics)": {
        "jacobian": JAC.mjJAC_DENSE,
        "cone": mujoco.mjtCone.mjCONE_ELLIPTIC,
    },
}
SPEC = mujoco.mjtState.mjSTATE_INTEGRATION


def explore(env, rng) -> np.ndarray:
    return np.clip(rng.normal(0.0, 0.1, env.action_space.shape), -1, 1).astype(np.float32)


def record_states(env, n: int, seed: int = 0) -> list[np.ndarray]:
    """The physics state after each of up to `n` env steps of the exploration's walk, within its
    first episode: a reset draws another heightfield and robot, and the states are replayed on
    the model as it is at the end (a note says when the episode ended first)."""
    m, d = env.unwrapped.session.model, env.unwrapped.session.data
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    states = []
    for k in range(n):
        _, _, term, trunc, _ = env.step(explore(env, rng))
        if term or trunc:
            print(f"note: the episode ended after {k} of {n} steps: {k} states", flush=True)
            break
        st = np.empty(mujoco.mj_stateSize(m, SPEC))
        mujoco.mj_getState(m, d, st, SPEC)
        states.append(st)
    return states


def time_variant(model, states, opts: dict) -> tuple[float, float, float, float]:
    """(us per mj_step, contacts, constraint rows, Newton iterations), means over 5 steps from
    each state, on a copy of `model` with the options `opts`."""
    m = copy.copy(model)
    for k, v in opts.items():
        setattr(m.opt, k, v)
    d = mujoco.MjData(m)
    ncon = nefc = iters = 0
    t = time.perf_counter()
    for st in states:
        mujoco.mj_setState(m, d, st, SPEC)
        for _ in range(5):
            mujoco.mj_step(m, d)
            ncon += d.ncon
            nefc += d.nefc
            iters += int(d.solver_niter[0])
    n = 5 * len(states)
    return (time.perf_counter() - t) / n * 1e6, ncon / n, nefc / n, iters / n


def env_rate(env, steps: int, seed: int) -> float:
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    t = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(explore(env, rng))
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--states", type=positive_int, default=400, help="recorded states (env steps)")
    ap.add_argument("--repeats", type=positive_int, default=3)
    ap.add_argument("--env-steps", type=positive_int, default=300, help="env steps per env repeat")
    args = ap.parse_args()
    env = gym.make("MahruWalkRobust-v0")
    model = env.unwrapped.session.model
    states = record_states(env, args.states)
    runs = {name: [] for name in VARIANTS}
    for _ in range(args.repeats):
        for name, opts in VARIANTS.items():
            runs[name].append(time_variant(model, states, opts))
    base = statistics.median(r[0] for r in runs[next(iter(VARIANTS))])
    print(f"{len(states)} states of the exploration's walk on 2 cm bumps, 5 mj_step each\n")
    print("| variant | us per mj_step | x dense | contacts | constraint rows | iterations |")
    print("|---|---|---|---|---|---|")
    for name, rs in runs.items():
        us = statistics.median(r[0] for r in rs)
        _, ncon, nefc, iters = rs[0]
        print(f"| {name} | {us:.1f} | {base / us:.2f} | {ncon:.1f} | {nefc:.1f} | {iters:.1f} |")
    rates = {JAC.mjJAC_DENSE: [], JAC.mjJAC_SPARSE: []}
    for rep in range(args.repeats + 2):
        for jac in rates:
            model.opt.jacobian = jac
            rates[jac].append(env_rate(env, args.env_steps, rep))
    dense, sparse = rates[JAC.mjJAC_DENSE], rates[JAC.mjJAC_SPARSE]
    paired = [s / d for d, s in zip(dense, sparse, strict=True)]
    print(
        f"\nenv steps/s (exploration, rough), alternating: dense {statistics.median(dense):.0f}, "
        f"sparse {statistics.median(sparse):.0f}; sparse / dense per pair "
        f"{min(paired):.2f}-{max(paired):.2f} (median {statistics.median(paired):.2f})"
    )


if __name__ == "__main__":
    main()
