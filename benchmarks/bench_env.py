"""Env throughput, single process and vectorised, against the raw MuJoCo physics.

Rows: `MahruWalk-v0` with a zero action (flat) and `MahruWalkRobust-v0` with random actions
(rough; U(-1, 1), also on a heightfield of 12 cm cells, `terrain_cell_m=0.12`, and N(0, 0.1),
the exploration of training, which walks on over the rough ground, also with the foothold and
timing residuals on); raw `mujoco.mj_step` on the same model/data (after a short walk, so the
contacts are realistic) for the number of physics substeps of one env step, with MuJoCo's
sensors on every step (its default) and on the last one only (as the env runs them), and the
ratio env step / raw physics; policy rates 50 and 100 Hz; the parts of an env step, with the
physics timed in place (so "ratio total / physics" is the ratio on the states the walk really
visits); the env step against its own physics replayed raw (`replayed_physics`: the same
walk's `mj_step` calls, each from its recorded state, timed back to back outside the env: the
raw physics of the same substeps, on the same model and the same states); SB3
`DummyVecEnv(2)` and `SubprocVecEnv(2)` (total env steps/s, one BLAS thread per worker), and
on the exploration with the foothold and timing residuals (what the shipped recipe trains) also
`mahru_gym.vec_env.BatchedSubprocVecEnv` with 2, 4 and 8 envs over one worker per CPU;
Gymnasium `Humanoid-v5` for scale. Medians over `--repeats`.

    .venv/bin/python benchmarks/bench_env.py [--steps N] [--repeats R] [--json FILE] [--native-ik]

`--native-ik`: every MAHRU-R env on the compiled path (`python -m mahru_gym.native build` first),
what the trainer's `native_ik: auto` runs where the core builds.
"""

from __future__ import annotations

import argparse
import functools
import json
import statistics
import time

import gymnasium as gym
import mujoco
import numpy as np

import mahru_gym  # noqa: F401  (registers the envs)
from mahru_gym.sim.session import step_without_sensors
from mahru_gym.threads import single_threaded_workers
from mahru_gym.walking.cli import positive_int


def draw(rng, mode, shape) -> np.ndarray:
    """An action: "zero"; "uniform" U(-1, 1) (falls within seconds, much of it on the flat
    start patch); "explore" N(0, 0.1), the spread of a fresh policy of the shipped recipes
    (`log_std_init` -2.3): it walks on, over the rough ground, as training does."""
    if mode == "uniform":
        return rng.uniform(-1, 1, shape).astype(np.float32)
    if mode == "explore":
        return np.clip(rng.normal(0.0, 0.1, shape), -1, 1).astype(np.float32)
    if mode == "zero":
        return np.zeros(shape, np.float32)
    raise ValueError(f"action mode {mode!r}; allowed: zero, uniform, explore")


def run_env(env, steps: int, mode: str, seed: int = 0) -> float:
    """env steps/s over `steps` steps (resets on episode end, reset time included), actions
    drawn by `draw` in `mode`."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    t = time.perf_counter()
    for _ in range(steps):
        a = draw(rng, mode, env.action_space.shape)
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t)


def raw_physics(env, n_mj: int, n_sub: int | None = None) -> float:
    """Seconds per mj_step on the env's model/data after a short walk: `n_mj` single `mj_step`
    calls with MuJoCo's sensors on every step (its default), or with `n_sub` as the env's
    sessions run them (`WalkSession(substep_sensors=False)`): blocks of `n_sub` steps, the
    first `n_sub - 1` in one call with the sensor stage off, the last with it on."""
    u = env.unwrapped
    env.reset(seed=0)
    for _ in range(50):  # 1 s of walking: feet in contact as during the walk
        env.step(np.zeros(env.action_space.shape, np.float32))
    m, d = u.model, u.data
    saved = mujoco.MjData(m)
    mujoco.mj_copyData(saved, m, d)
    # `ctrl` is the servo targets' rate (integrating actuators): held at 0, the targets stay
    # where the walk left them (a frozen last rate drifted them by up to 0.2 rad over the
    # timed steps, and the feet lost most of their contacts)
    d.ctrl[:] = 0.0
    t = time.perf_counter()
    if n_sub is None:
        for _ in range(n_mj):
            mujoco.mj_step(m, d)
    else:
        for _ in range(n_mj // n_sub):
            step_without_sensors(m, d, n_sub - 1)
            mujoco.mj_step(m, d)
        n_mj = n_mj // n_sub * n_sub
    dt = (time.perf_counter() - t) / n_mj
    mujoco.mj_copyData(d, m, saved)
    return dt


class MujocoWithStep:
    """The `mujoco` module with another `mj_step` (swapped in for `mahru_gym.sim.session`'s
    `mujoco`, whose `mj_step` calls, `step_without_sensors`' too, are the session's physics)."""

    def __init__(self, mj_step) -> None:
        self.mj_step = mj_step

    def __getattr__(self, name):
        return getattr(mujoco, name)


_STATE = int(mujoco.mjtState.mjSTATE_INTEGRATION)  # everything mj_step reads, warm start too
# what mj_step writes and nothing else between its calls: qpos, qvel, act, ..., the warm start
_CHECKED = int(mujoco.mjtState.mjSTATE_PHYSICS) | int(mujoco.mjtState.mjSTATE_WARMSTART)


def replayed_physics(
    env, steps: int, mode: str, seed: int = 0, chunk: int = 50
) -> dict[str, float]:
    """The env step against its own physics replayed raw: "the raw `mj_step` time of the same
    number of substeps on the same model", on the very states the walk visits, in one run.

    Two envs of the one spec walk the same seeded episodes with the same actions (the same
    trajectory: their observations, rewards and ends checked step by step, bit for bit),
    `chunk` env steps at a time: `env` as users step it (each `env.step` timed, nothing hooked;
    resets not counted), then its twin with every physics call of its session recorded,
    MuJoCo's whole integration state (`mjSTATE_INTEGRATION`: the state, controls, applied
    forces, warm start) and the call's step count and sensor flag (`mj_step` on the Python path,
    the compiled segments and ticks, with their `ctrl`, on the `native_ik` one), and right after
    that the recorded calls replayed back to back: the state restored (not timed), the same
    `mj_step` call (the sensor stage off where the session had it off) timed alone. So the env
    and its physics are timed a few milliseconds apart, and this VM's drifting speed moves both.
    Each replayed call must end, bit for bit, where the next one was recorded to start (qpos,
    qvel, act, warm start...), and the last where the walk is, or it raises: a recording that
    misses what the physics reads is caught at the next call. Steps without physics (a
    non-finite command ends one before any) are left out. Returns the means per env step [us]
    of both and their ratio (`ratio env / replayed`), and the median of the per-step ratios."""
    import mahru_gym.sim.session as ses

    twin = gym.make(env.spec)
    w = twin.unwrapped
    rng = np.random.default_rng(seed)
    actions = [draw(rng, mode, env.action_space.shape) for _ in range(steps)]
    m, d = w.model, w.data
    size, n_check = mujoco.mj_stateSize(m, _STATE), mujoco.mj_stateSize(m, _CHECKED)
    walked_here = np.empty(n_check)
    calls: list[tuple[int, np.ndarray | None, int, int]] = []  # (env step, state, flags, nstep)
    cur = [0]
    sensor_off = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)

    def recorded_step(model, data, nstep=1):  # the session's mj_step during the twin's steps
        s = np.empty(size)
        mujoco.mj_getState(model, data, s, _STATE)
        calls.append((cur[0], s, int(model.opt.disableflags), nstep))
        mujoco.mj_step(model, data, nstep=nstep)

    def segments(k: int, last: bool, sensors: bool) -> list[tuple[int, int]]:
        # `WalkSession._advance`'s calls for a compiled segment: (disable flags, nstep)
        flags = int(m.opt.disableflags)
        if sensors:
            return [(flags, k)]
        n_off = k - 1 if last else k
        out = [(flags | sensor_off, n_off)] if n_off else []
        return out + ([(flags, 1)] if last else [])

    def record_segment(data, k, last, sensors) -> None:
        s = np.empty(size)
        mujoco.mj_getState(m, data, s, _STATE)
        for flags, n in segments(k, last, sensors):
            calls.append((cur[0], s, flags, n))
            s = None  # the segment's next call goes on from where its first ended

    replay_s = np.zeros(steps)

    def replay() -> None:
        saved = np.empty(size)
        mujoco.mj_getState(m, d, saved, _STATE)
        walked, replayed = np.empty(n_check), np.empty(n_check)
        mujoco.mj_getState(m, d, walked, _CHECKED)
        flags0 = m.opt.disableflags
        try:
            for j, (step, state, flags, nstep) in enumerate(calls):
                if state is not None:  # (None: the call goes on from the one before)
                    if j:  # the call before ended where this one was recorded to start
                        mujoco.mj_getState(m, d, replayed, _CHECKED)
                    mujoco.mj_setState(m, d, state, _STATE)
                    if j:
                        mujoco.mj_getState(m, d, walked_here, _CHECKED)
                        if not np.array_equal(replayed, walked_here):
                            raise RuntimeError(
                                f"the replayed physics parted from the walk's own before env "
                                f"step {step}: the recording missed something the physics reads"
                            )
                m.opt.disableflags = flags
                t = time.perf_counter()
                mujoco.mj_step(m, d, nstep=nstep)
                replay_s[step] += time.perf_counter() - t
            # and the last call ended where the walk is now, bit for bit
            mujoco.mj_getState(m, d, replayed, _CHECKED)
            if calls and not np.array_equal(walked, replayed):
                raise RuntimeError("the replayed physics parted from the walk's own at its end")
        finally:
            m.opt.disableflags = flags0
            mujoco.mj_setState(m, d, saved, _STATE)
        calls.clear()

    env_s, ends = np.zeros(steps), 0
    walks: tuple[list, list] = ([], [])  # per step: (observation, reward, ends) of env, twin
    env.reset(seed=seed)
    twin.reset(seed=seed)  # (a session's compiled physics is built at its first reset)
    native_sim = getattr(w.session, "_native_sim", None)
    if native_sim is not None:
        real_adv, real_tick = native_sim.advance, native_sim.tick

        def advance(model, data, k, last, sensors):
            record_segment(data, k, last, sensors)
            return real_adv(model, data, k, last, sensors)

        def tick(model, data, ctrl, k, sensors):
            data.ctrl[:] = ctrl  # (the tick writes it first: the state its physics starts in)
            record_segment(data, k, True, sensors)
            return real_tick(model, data, ctrl, k, sensors)

        native_sim.advance, native_sim.tick = advance, tick
    try:
        for start in range(0, steps, chunk):
            idx = range(start, min(start + chunk, steps))
            for i in idx:  # the env, timed
                t = time.perf_counter()
                obs, reward, term, trunc, _ = env.step(actions[i])
                env_s[i] = time.perf_counter() - t
                walks[0].append((obs, reward, term, trunc))
                if term or trunc:
                    ends += 1
                    env.reset()
            ses.mujoco = MujocoWithStep(recorded_step)
            try:
                for i in idx:  # its twin, recorded; replayed before a reset (its terrain)
                    cur[0] = i
                    obs, reward, term, trunc, _ = twin.step(actions[i])
                    walks[1].append((obs, reward, term, trunc))
                    if term or trunc:
                        replay()
                        twin.reset()
            finally:
                ses.mujoco = mujoco
            replay()
    finally:
        if native_sim is not None:
            native_sim.__dict__.pop("advance", None)
            native_sim.__dict__.pop("tick", None)
        twin.close()
    # the same walk, step by step, bit for bit
    for i, (a, b) in enumerate(zip(*walks, strict=True)):
        if not (np.array_equal(a[0], b[0]) and a[1:] == b[1:]):
            raise RuntimeError(f"the twin's walk parted from the timed one at env step {i}")
    # a step without physics (a non-finite command ends it before any) is left out of both
    with_physics = replay_s > 0
    if not with_physics.any():
        raise RuntimeError("no physics recorded")
    env_us, raw_us = 1e6 * env_s[with_physics], 1e6 * replay_s[with_physics]
    return {
        "env_step_us": float(env_us.mean()),
        "replayed_physics_us": float(raw_us.mean()),
        "ratio env / replayed": float(env_us.mean() / raw_us.mean()),
        "median of per-step ratios": float(np.median(env_us / raw_us)),
        "episodes ended": ends,
        "steps without physics": int((~with_physics).sum()),
    }


def run_vec(kind: str, make, n_envs: int, steps: int, mode: str = "zero") -> float:
    """Total env steps/s of a vector env of `n_envs` (`kind`: dummy, subproc, or batched over
    one worker per CPU), `steps` vector steps of `mode` actions."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    from mahru_gym.vec_env import BatchedSubprocVecEnv

    with single_threaded_workers():
        if kind == "subproc":
            venv = SubprocVecEnv([make] * n_envs, start_method="spawn")  # see mahru_gym.threads
        elif kind == "batched":
            venv = BatchedSubprocVecEnv([make] * n_envs)  # spawn, one BLAS thread per worker
        else:
            venv = DummyVecEnv([make] * n_envs)
    venv.seed(0)
    venv.reset()
    rng = np.random.default_rng(0)
    shape = (n_envs, *venv.action_space.shape)
    acts = [draw(rng, mode, shape).astype(np.float32) for _ in range(steps)]
    t = time.perf_counter()
    for a in acts:
        venv.step(a)
    rate = steps * n_envs / (time.perf_counter() - t)
    venv.close()
    return rate


def env_parts(env, steps: int, mode: str, seed: int = 0) -> dict[str, float]:
    """Median cost per env step [us] of its parts, timed by wrapping them on one env: the
    `WalkSession.step` calls (with their `mj_step` physics split out), the observation, the
    reward terms, the rest of `env.step` (action filter, scaling, info), everything outside the
    physics, and the ratio total / physics: each the median of its per-step values."""
    import mahru_gym.envs.walk_env as we
    import mahru_gym.sim.session as ses

    u = env.unwrapped
    acc = {"physics": 0.0, "session": 0.0, "observation": 0.0, "reward": 0.0, "probe": 0.0}
    real_step, real_obs, real_rew = ses.mujoco.mj_step, u._observe, we.reward_terms
    sess_step = type(u.session).step

    def timed(key, fn):
        def wrap(*a, **k):
            t = time.perf_counter()
            out = fn(*a, **k)
            acc[key] += time.perf_counter() - t
            return out

        return wrap

    mj = MujocoWithStep(timed("physics", real_step))  # the session's `mujoco`, mj_step timed
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    ses.mujoco, u._observe, we.reward_terms = (
        mj,
        timed("observation", real_obs),
        timed("reward", real_rew),
    )
    u.session.step = timed("session", sess_step.__get__(u.session))
    # the compiled physics (`native_ik`) calls mj_step from C++: its segment calls are timed as
    # the physics (each with its Python call, about 1 us, which belongs outside it)
    native_sim = getattr(u.session, "_native_sim", None)  # (None in revisions before it)
    if native_sim is not None:
        native_sim.advance = timed("physics", type(native_sim).advance.__get__(native_sim))
        real_tick = getattr(type(native_sim), "tick", None)  # (None in revisions before it)
        if real_tick is not None:
            real_measure = type(native_sim).measure.__get__(native_sim)

            def tick(model, data, *a):
                # a tick's physics and its measurement in one call: its physics is the call
                # less a second measurement of the same state (timed right after it, the same
                # numbers: mj_subtreeVel and reads), which leaves the step's total too. The
                # second one runs on warm caches (6.8 against 9.3 us right after the physics,
                # once, on a busy VM): the physics may read 2-3 us long, the ratio ~0.005x low
                t = time.perf_counter()
                out = real_tick(native_sim, model, data, *a)
                t1 = time.perf_counter()
                real_measure(model, data)
                t2 = time.perf_counter()
                acc["physics"] += (t1 - t) - (t2 - t1)
                acc["probe"] += t2 - t1
                return out

            native_sim.tick = tick
    per_step: dict[str, list[float]] = {k: [] for k in (*acc, "total")}
    try:
        for _ in range(steps):
            for k in acc:
                acc[k] = 0.0
            a = draw(rng, mode, env.action_space.shape)
            t = time.perf_counter()
            _, _, term, trunc, _ = env.step(a)
            per_step["total"].append(time.perf_counter() - t - acc["probe"])
            per_step["session"].append(acc["session"] - acc["probe"])  # (the probe is in it)
            for k, v in acc.items():
                if k != "session":
                    per_step[k].append(v)
            if term or trunc:
                env.reset()
                u.session.step = timed("session", sess_step.__get__(u.session))
    finally:
        ses.mujoco, u._observe, we.reward_terms = mujoco, real_obs, real_rew
        u.__dict__.pop("_observe", None)
        u.session.__dict__.pop("step", None)
        if native_sim is not None:
            native_sim.__dict__.pop("advance", None)
            native_sim.__dict__.pop("tick", None)
    # the derived parts per step, then their medians (not differences of medians)
    steps_ = range(len(per_step["total"]))
    per_step["session (without physics)"] = [
        per_step["session"][i] - per_step["physics"][i] for i in steps_
    ]
    per_step["env (rest)"] = [
        per_step["total"][i]
        - per_step["session"][i]
        - per_step["observation"][i]
        - per_step["reward"][i]
        for i in steps_
    ]
    per_step["outside physics"] = [per_step["total"][i] - per_step["physics"][i] for i in steps_]
    ratios = [per_step["total"][i] / per_step["physics"][i] for i in steps_]
    del per_step["session"], per_step["probe"]
    med = {k: 1e6 * statistics.median(v) for k, v in per_step.items()}
    med["ratio total / physics"] = statistics.median(ratios)
    return med


def make_flat(native_ik: bool = False):
    return gym.make("MahruWalk-v0", command=(0.2, 0.0, 0.0), native_ik=native_ik)


def make_rough_both(native_ik: bool = False):
    return gym.make(
        "MahruWalkRobust-v0", foothold_residual=True, timing_residual=True, native_ik=native_ik
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--steps", type=positive_int, default=300, help="env steps per repeat")
    ap.add_argument("--repeats", type=positive_int, default=3)
    ap.add_argument("--json", help="write the results here")
    ap.add_argument(
        "--native-ik",
        action="store_true",
        help="every MAHRU-R env on the compiled path (native_ik=True; the vector envs' too)",
    )
    args = ap.parse_args()
    nat = {"native_ik": True} if args.native_ik else {}
    make_flat_env = functools.partial(make_flat, args.native_ik)  # picklable: the workers'
    make_both_env = functools.partial(make_rough_both, args.native_ik)
    t0 = time.perf_counter()
    rows: dict[str, dict] = {}

    def med(name, fn, **extra):
        vals = [fn() for _ in range(args.repeats)]
        rows[name] = {"steps_per_s": statistics.median(vals), "all": vals, **extra}
        print(f"  {name}: {rows[name]['steps_per_s']:.0f} steps/s", flush=True)

    flat = make_flat_env()
    rough = gym.make("MahruWalkRobust-v0", **nat)
    med("MahruWalk-v0 zero action (flat), 50 Hz", lambda: run_env(flat, args.steps, "zero"))
    med(
        "MahruWalkRobust-v0 random action (rough), 50 Hz",
        lambda: run_env(rough, args.steps, "uniform"),
    )
    med(
        "MahruWalkRobust-v0 exploration N(0, 0.1) (rough, as in training), 50 Hz",
        lambda: run_env(rough, args.steps, "explore"),
    )
    # the same with the foothold and timing residuals (9-D action: landing retargets, the
    # pattern at its own rate; at 50 Hz still one IK solve per tick)
    both = make_both_env()
    med(
        "MahruWalkRobust-v0 exploration N(0, 0.1), foothold + timing residuals (rough), 50 Hz",
        lambda: run_env(both, args.steps, "explore"),
    )
    # the same on a heightfield of 12 cm cells (terrain_cell_m; the smoothing length must span
    # two cells): fewer sole contacts, cheaper physics
    coarse = gym.make("MahruWalkRobust-v0", terrain_cell_m=0.12, terrain_scale_m=0.24, **nat)
    med(
        "MahruWalkRobust-v0 random action (rough, 12 cm cells), 50 Hz",
        lambda: run_env(coarse, args.steps, "uniform"),
    )
    for name, env in (("flat", flat), ("rough", rough), ("12 cm cells", coarse)):
        n_sub = round(1000 / env.unwrapped.config.policy_hz)  # 1 kHz physics
        n_mj = max(2000, n_sub * 100)
        key = next(k for k in rows if (name in k and "50 Hz" in k))
        env_s = 1.0 / rows[key]["steps_per_s"]
        for label, block in (("", None), (", sensors on the last step (as the env)", n_sub)):
            per = statistics.median(raw_physics(env, n_mj, block) for _ in range(args.repeats))
            rows[f"raw mj_step x {n_sub} ({name}{label})"] = {
                "steps_per_s": 1.0 / (per * n_sub),
                "mj_step_us": per * 1e6,
                "ratio_env_over_physics": env_s / (per * n_sub),
            }
            ratio = env_s / (per * n_sub)
            print(f"  raw {name}{label}: {per * 1e6:.1f} us/mj_step, ratio {ratio:.2f}")
    parts = {
        "flat, zero action": env_parts(flat, args.steps, "zero"),
        "rough, random action": env_parts(rough, args.steps, "uniform"),
        "rough, exploration": env_parts(rough, args.steps, "explore"),
        "rough, exploration, foothold + timing": env_parts(both, args.steps, "explore"),
    }
    rows["parts_us_per_env_step"] = parts
    # the measure on the walk's own states: each env step against its own physics
    # replayed raw (`replayed_physics`), in this run; medians over the repeats
    replays = {}
    for name, env, mode in (
        ("flat, zero action", flat, "zero"),
        ("rough, random action", rough, "uniform"),
        ("rough, exploration", rough, "explore"),
    ):
        reps = [replayed_physics(env, args.steps, mode, seed=r) for r in range(args.repeats)]
        replays[name] = {k: statistics.median(r[k] for r in reps) for k in reps[0]}
        replays[name]["all ratios"] = [r["ratio env / replayed"] for r in reps]
    rows["replayed_physics"] = replays
    print(
        "(medians over the repeats, each column its own: the ratio is not the two columns' "
        "quotient)\n"
    )
    print(
        "| env step against its physics replayed raw | env step [us] | replayed [us] | ratio env "
        "/ replayed (each repeat's) | median of per-step ratios |"
    )
    print("|---|---|---|---|---|")
    for name, r in replays.items():
        every = " / ".join(f"{x:.2f}" for x in r["all ratios"])
        print(
            f"| {name} | {r['env_step_us']:.0f} | {r['replayed_physics_us']:.0f} | "
            f"**{r['ratio env / replayed']:.2f}x** ({every}) | "
            f"{r['median of per-step ratios']:.2f}x |"
        )
    print()
    print("\n| part [us per env step, median] | " + " | ".join(parts) + " |")
    print("|---|" + "---|" * len(parts))
    for k in next(iter(parts.values())):
        fmt = ".2f" if k.startswith("ratio") else ".0f"
        print(f"| {k} | " + " | ".join(f"{p[k]:{fmt}}" for p in parts.values()) + " |")
    print()
    fast = gym.make("MahruWalk-v0", command=(0.2, 0.0, 0.0), policy_hz=100.0, **nat)
    med("MahruWalk-v0 zero action (flat), 100 Hz", lambda: run_env(fast, 2 * args.steps, "zero"))
    n_vec = max(args.steps // 2, 50)
    med("DummyVecEnv(2) flat, total", lambda: run_vec("dummy", make_flat_env, 2, n_vec))
    med("SubprocVecEnv(2) flat, total", lambda: run_vec("subproc", make_flat_env, 2, n_vec))
    # what training steps: the exploration on rough ground, with the foothold + timing
    # residuals (the shipped recipe), in the trainer's vector envs
    for kind, n in (("dummy", 2), ("subproc", 2), ("batched", 2), ("batched", 4), ("batched", 8)):
        name = {"dummy": "DummyVecEnv", "subproc": "SubprocVecEnv"}.get(kind, "Batched")
        med(
            f"{name}({n}) rough exploration, foothold + timing, total",
            lambda kind=kind, n=n: run_vec(
                kind, make_both_env, n, max(n_vec * 2 // n, 25), "explore"
            ),
        )
    hum = gym.make("Humanoid-v5")
    med("Gymnasium Humanoid-v5 (random action)", lambda: run_env(hum, 10 * args.steps, "uniform"))
    one = rows["MahruWalk-v0 zero action (flat), 50 Hz"]["steps_per_s"]
    explore = rows[
        "MahruWalkRobust-v0 exploration N(0, 0.1), foothold + timing residuals (rough), 50 Hz"
    ]["steps_per_s"]
    print("\n| benchmark | env steps/s | note |\n|---|---|---|")
    for name, r in rows.items():
        if name in ("parts_us_per_env_step", "replayed_physics"):
            continue
        if "mj_step_us" in r:
            ratio = r["ratio_env_over_physics"]
            note = f"{r['mj_step_us']:.1f} us/mj_step; env step / raw = {ratio:.2f}x"
        elif "rough exploration" in name:
            note = f"{r['steps_per_s'] / explore:.2f}x one process"
        elif "VecEnv" in name:
            note = f"{r['steps_per_s'] / one:.2f}x one process"
        elif "100 Hz" in name:
            note = f"{r['steps_per_s'] * 0.01:.1f} x real time"
        elif "Humanoid" in name:
            note = "5 substeps of 2 ms"
        else:
            note = f"{r['steps_per_s'] * 0.02:.1f} x real time"
        print(f"| {name} | {r['steps_per_s']:.0f} | {note} |")
    print(f"\nmedians over {args.repeats} repeats; wall time {time.perf_counter() - t0:.0f} s")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
