"""The env step without MuJoCo's steps: what the env's own code costs, and so the floor of the
ratio env step / physics that `bench_env.py` reports.

Each row walks an env as `bench_env.py` does (seeded episodes, the action mode's actions), with
every physics call of its session left out after a short real walk: the Python path's `mj_step`
calls (`WalkSession._advance`) and, on the compiled path (`native_ik=True`), the compiled
segments and ticks (`NativeSim.advance`, `.tick`) advance the clock only, and a tick hands back
the measurement of the last real state (so the session's checks see a standing robot). The
reference, the IK and the feed-forward, the observation, the reward and the rest of `env.step`
run as they do, on a state that no longer moves: their cost warm, without the physics between
them. The compiled rows also time the compiled IK (`NativeIk.control`) and estimator
(`NativeEstimator.observe_sim`, its Python wrapper included) inside those steps; the rest is
the Python around them. Nothing here is a walk (the robot stands while the plan walks on); the
cost of the code is what it measures. Medians over the repeats [us per env step].

    .venv/bin/python benchmarks/bench_env_floor.py [--steps N] [--repeats R] [--native-ik]
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np
from bench_env import draw  # the same action modes

import mahru_gym  # (registers the envs)
import mahru_gym.native


def frozen_steps(env, steps: int, mode: str, seed: int, warm: int = 30) -> dict[str, float]:
    """Mean cost per env step [us] of `steps` steps with the physics left out, after `warm` real
    steps from a reset with `seed`; on the compiled path also its IK and estimator calls."""
    u = env.unwrapped
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    for _ in range(warm):  # a real walk first (the nominal gait: it does not fall in it)
        env.step(np.zeros(env.action_space.shape, np.float32))
    s = u.session
    acc = {"compiled IK": 0.0, "compiled estimator": 0.0}
    saved = {}
    native_sim = s._native_sim
    if native_sim is not None:
        last = native_sim.measure(s.model, s.data)

        class Frozen:  # the session's compiled physics, the clock advanced only
            def __getattr__(self, name):
                return getattr(native_sim, name)

            def advance(self, model, data, k, last_step, sensors):
                data.time += k * model.opt.timestep

            def tick(self, model, data, ctrl, k, sensors):
                data.time += k * model.opt.timestep
                return last

        saved["_native_sim"] = (s, native_sim)
        s._native_sim = Frozen()
        for obj, name, key in (
            (s.controller.native, "control", "compiled IK"),
            (u.estimator, "observe_sim", "compiled estimator"),
        ):
            fn = getattr(obj, name)

            def timed(*a, _fn=fn, _key=key):
                t = time.perf_counter()
                out = _fn(*a)
                acc[_key] += time.perf_counter() - t
                return out

            setattr(obj, name, timed)
            saved[name] = (obj, None)
    else:
        saved["_advance"] = (s, None)
        s._advance = lambda k, last: setattr(s.data, "time", s.data.time + k * s.model.opt.timestep)
    actions = [draw(rng, mode, env.action_space.shape) for _ in range(steps)]
    n = 0
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        n += 1
        if term or trunc:
            break
    total = (time.perf_counter() - t0) / n * 1e6
    for name, (obj, value) in saved.items():  # the real calls back (instance attributes off)
        if value is None:
            delattr(obj, name)
        else:
            setattr(obj, name, value)
    out = {"env step without physics": total}
    if native_sim is not None:
        parts = {k: v / n * 1e6 for k, v in acc.items()}
        out.update(parts)
        out["the Python around them"] = total - sum(parts.values())
    out["steps"] = n
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=300, help="env steps per repeat")
    p.add_argument("--repeats", type=int, default=9)
    p.add_argument("--native-ik", action="store_true", help="the compiled path only")
    args = p.parse_args()
    if args.steps < 1 or args.repeats < 1:
        p.error("--steps and --repeats must be >= 1")
    rows = [("MahruWalk-v0", "zero"), ("MahruWalkRobust-v0", "explore")]
    paths = (True,) if args.native_ik else (False, True)
    if True in paths:  # (compiled first where it is not built: about 2 minutes, once)
        ok, why = mahru_gym.native.usable()
        if not ok:
            print(f"the compiled path left out: {why}")
            paths = tuple(p for p in paths if not p)
    for native in paths:
        for env_id, mode in rows:
            env = gym.make(env_id, native_ik=native)
            runs = [frozen_steps(env, args.steps, mode, seed) for seed in range(args.repeats)]
            path = "compiled" if native else "Python"
            parts = ", ".join(
                f"{k} {statistics.median(r[k] for r in runs):.1f}" for k in runs[0] if k != "steps"
            )
            steps = min(r["steps"] for r in runs)
            print(f"{env_id}, {mode}, {path} path: {parts} us (>= {steps} steps per repeat)")
            env.close()


if __name__ == "__main__":
    main()
