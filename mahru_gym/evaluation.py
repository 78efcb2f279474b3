"""Seeded evaluation protocols for residual policies: pushes, rough ground, nominal walks.

A protocol (`configs/eval/*.yaml`) is run on several controllers in the same env (the trained
policy's env, with the protocol's overrides): `zero` (the nominal gait), `stabilizer` (the
classic stabilizer) and trained policies (folder or shipped name). Trials are independent
seeded episodes, spread over worker processes.

- Push: walking at `command`, a torso push of `duration_s` at each gait phase in each direction,
  the largest impulse survived found by bisection to `tol_ns`; success = no fall within
  `settle_s` after the push. Per direction, the 90 %-success impulse is the largest impulse that
  at least 90 % of the phases survive.
- Terrain: `episode_s` walks at `command` over each roughness amplitude, `seeds` each; success =
  no fall.
- `randomize`: the push and terrain trials on a robot drawn by the env's domain randomization
  (friction, masses, CoM offsets, servo gains, torque limits, latency: the policy's env ranges)
  from the trial's seed, so every controller meets the same robots; the nominal walks stay on the
  nominal model.
- Nominal: the named flat walks without disturbance: CoM tracking (relative to the stance sole),
  velocity tracking, ZMP margin, final position error, and the pattern's playback rate
  (`plan_rate`: the reference clock walked over the simulated time, 1 on the paper's timing).
  The tracking errors are measured against the plan as played, so a timing residual that plays
  it slower (and so walks slower than commanded) does not raise them; `plan_rate` shows it,
  as does a longer `duration_s` of a named walk. An env with the
  foothold residual cannot walk a named path (its footsteps are fixed), so there the nominal
  part walks `nominal_commands` (velocity commands, `nominal_command_s` each) instead; their
  final position error is NaN (no end point).

The protocol's `seed` (`training.evaluate --seed`) reaches the push and terrain trials only: every
push trial resets its env with `seed`, the terrain walks with `seed`, `seed + 1`, ... (one per
walk of an amplitude); from it the env draws the terrain walks' ground, the sensor noise and bias
of an env with `sensor_noise` and, with `randomize`, the robot. The nominal walks always reset
with seed 0, whatever the protocol's seed (their numbers do not depend on it).
"""

from __future__ import annotations

import dataclasses
import json
import math
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mahru_gym.config import finite_float, load_yaml, short_repr, spec, validate
from mahru_gym.envs.config import EnvConfig
from mahru_gym.errors import ConfigError, MahruGymError
from mahru_gym.sim.terrain import check_scale
from mahru_gym.threads import (
    children_ignore_sigint,
    ignore_sigint,
    single_threaded_workers,
    usable_cpu_count,
)
from mahru_gym.walking.paths import PATHS

DIRECTIONS = {"forward": 0.0, "left": math.pi / 2, "backward": math.pi, "right": -math.pi / 2}


def result_key(value: float) -> str:
    """The key of a push phase or terrain amplitude in an evaluation's results."""
    return f"{value:.3f}"


def _distinct_keys(key: str, values: tuple, what: str = "") -> None:
    """Two entries with one result key would merge (or overwrite) their results."""
    if len({result_key(v) for v in values}) != len(values):
        raise ConfigError(f"{key}: two {what}are equal to 3 decimals in {values}")


# the env's ranges of the keys a protocol sets on it (terrain, episode length)
_ENV_RANGE = {f.name: f.metadata.get("range") for f in dataclasses.fields(EnvConfig)}


def _numbers(key: str, value: Any, lo: float, hi: float, unit: str, n: int | None = None):
    """`value` must be a list of finite numbers in [lo, hi] (`n` of them if given; an empty
    list skips a protocol part)."""
    what = f"a list of {n if n else 'zero or more'} numbers in [{lo}, {hi}] {unit}".rstrip()
    if not isinstance(value, tuple) or (n is not None and len(value) != n):
        raise ConfigError(f"{key}: expected {what}, got {short_repr(value)}")
    for v in value:
        if finite_float(v) is None or not lo <= v <= hi:
            raise ConfigError(f"{key}: expected {what}, got {short_repr(v)} in it")


def _names(key: str, value: Any, allowed) -> None:
    """`value` must be a list of distinct names from `allowed` (empty: the part is skipped)."""
    if not isinstance(value, tuple):
        raise ConfigError(
            f"{key}: expected a list of names from {', '.join(allowed)}, got {short_repr(value)}"
        )
    for v in value:
        if not isinstance(v, str) or v not in allowed:
            raise ConfigError(f"{key}: {short_repr(v)}; allowed: {', '.join(allowed)}")
    if len(set(value)) != len(value):
        raise ConfigError(f"{key}: a name is listed twice in {short_repr(value, 80)}")


#: the longest wait for the pushed phase in a push trial's episode: one stride (2 s at the
#: paper's timing) at a quarter of the pattern's rate (the shipped timing recipes' slowest,
#: `timing_scale` 0.75); a policy that plays the pattern slower than that until the time limit
#: is never pushed, and its trial is not a success (it scores 0 N s without falling)
PUSH_WAIT_S = 8.0


@dataclass(frozen=True)
class Protocol:
    """An evaluation protocol (module doc); every value is checked on construction. An empty
    list of push phases or directions, terrain amplitudes or nominal paths skips that part."""

    command: tuple = (0.2, 0.0, 0.0)  # vx [m/s], vy [m/s], yaw rate [rad/s] (the env's limits)
    push_phases: tuple = (0.0, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875)
    push_directions: tuple = ("forward", "backward", "left", "right")
    push_duration_s: float = spec(0.1, 0.0, 1.0, "s", "push duration", open_lo=True)
    push_tol_ns: float = spec(0.5, 0.01, 100.0, "N s", "bisection tolerance")
    push_max_ns: float = spec(40.0, 0.0, 1000.0, "N s", "bisection bracket", open_lo=True)
    # the push trial's episode: warm-up, up to one stride at a quarter of the pattern's rate
    # (8 s), the push, settle, 1 s: at most 300 s (the env's limit)
    push_warmup_s: float = spec(4.0, 0.0, 200.0, "s", "walking before the stride pushed")
    push_settle_s: float = spec(3.0, 0.0, 90.0, "s", "no fall this long after", open_lo=True)
    terrain_amplitudes_m: tuple = (0.0, 0.01, 0.02, 0.03)
    terrain_seeds: int = spec(10, 1, 100000, "", "walks per amplitude")
    terrain_episode_s: float = spec(20.0, *_ENV_RANGE["episode_s"], "s", "walk length")
    terrain_scale_m: float = spec(0.15, *_ENV_RANGE["terrain_scale_m"], "m", "smoothing length")
    terrain_cell_m: float = spec(0.06, *_ENV_RANGE["terrain_cell_m"], "m", "heightfield spacing")
    nominal_paths: tuple = (
        "straight",
        "backward",
        "side_left",
        "side_right",
        "turn_left",
        "turn_right",
        "square",
        "zigzag",
    )
    nominal_commands: tuple = (  # name, vx [m/s], vy [m/s], yaw rate [rad/s]; foothold envs
        ("forward", 0.2, 0.0, 0.0),
        ("backward", -0.1, 0.0, 0.0),
        ("left", 0.0, 0.075, 0.0),  # the step limits' largest vy (0.1 was clipped to it)
        ("turn_left", 0.1, 0.0, 0.2),
    )
    nominal_command_s: float = spec(12.0, *_ENV_RANGE["episode_s"], "s", "per nominal command")
    randomize: bool = False  # pushes and terrain walks on a robot drawn from the trial's seed
    # the push trials' reset seed and the first terrain walk's (module doc); not the nominal
    # walks', always 0
    seed: int = 0
    workers: int = spec(0, 0, 1024, "", "worker processes (0: one per CPU)")

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # lists and NumPy values (a caller's) as YAML's
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                v = v.tolist()
            elif isinstance(v, np.generic) and not isinstance(v, np.bool_):
                v = v.item()
            if isinstance(f.default, tuple) and isinstance(v, (list, tuple)):
                v = tuple(x.item() if isinstance(x, np.generic) else x for x in v)
                if f.name == "nominal_commands":
                    v = tuple(tuple(r) if isinstance(r, list) else r for r in v)
            object.__setattr__(self, f.name, v)
        if not isinstance(self.randomize, bool):
            raise ConfigError(f"randomize: expected true or false, got {self.randomize!r}")
        seed = self.seed
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
            raise ConfigError(f"seed: expected an integer in [0, 2**63), got {short_repr(seed)}")
        validate(self)
        # the command's range is the env's step limits, checked against the policy's env
        _numbers("command", self.command, -10.0, 10.0, "(vx, vy, yaw rate)", n=3)
        _names("push_directions", self.push_directions, DIRECTIONS)
        _numbers("push_phases", self.push_phases, 0.0, 1.0, "(a phase must be < 1)")
        if any(p >= 1.0 for p in self.push_phases):
            raise ConfigError(f"push_phases: each phase must be in [0, 1), got {self.push_phases}")
        _distinct_keys("push_phases", self.push_phases, "phases ")
        if self.push_tol_ns > self.push_max_ns:
            raise ConfigError(
                f"push_tol_ns = {self.push_tol_ns}: must be <= push_max_ns = {self.push_max_ns}"
            )
        amp_range = _ENV_RANGE["terrain_amplitude_m"]
        _numbers("terrain_amplitudes_m", self.terrain_amplitudes_m, *amp_range, "m")
        _distinct_keys("terrain_amplitudes_m", self.terrain_amplitudes_m)
        check_scale(self.terrain_scale_m, self.terrain_cell_m)
        _names("nominal_paths", self.nominal_paths, tuple(PATHS))
        if not isinstance(self.nominal_commands, tuple):
            raise ConfigError(
                "nominal_commands: expected a list of [name, vx, vy, yaw_rate], got "
                f"{short_repr(self.nominal_commands)}"
            )
        for row in self.nominal_commands:
            ok = isinstance(row, tuple) and len(row) == 4 and isinstance(row[0], str)
            if not ok or not all(finite_float(v) is not None for v in row[1:]):
                raise ConfigError(
                    "nominal_commands: each entry is [name, vx [m/s], vy [m/s], yaw_rate "
                    f"[rad/s]] with finite numbers, got {short_repr(row, 80)}"
                )
        names = [row[0] for row in self.nominal_commands]
        if len(set(names)) != len(names):
            raise ConfigError(f"nominal_commands: a name is listed twice in {names}")


def load_protocol(path) -> Protocol:
    return protocol_from_mapping(load_yaml(path, allow_empty=False) if path else {})


def protocol_from_mapping(data: dict) -> Protocol:
    """A `Protocol` from a mapping of its keys (a YAML file's, or an evaluation JSON's
    "protocol"); unknown keys and bad values raise `ConfigError`."""
    names = {f.name for f in dataclasses.fields(Protocol)}
    for k in data:
        if k not in names:
            raise ConfigError(f"{k}: unknown protocol key; allowed: {', '.join(sorted(names))}")
    return Protocol(**data)  # lists become tuples there


def load_push_protocol(path, phases: str, directions: str, tol_ns: float | None) -> Protocol:
    """The protocol at `path` (`load_protocol`) with its push phases and directions replaced
    (comma-separated strings, as on a command line) and, if given, its bisection tolerance: the
    push scenario of a probe of one part of it (`benchmarks/ablate_policy.py`, `step_timing.py`,
    `torso_lever.py`).
    `Protocol` checks the values; a bad number raises `ValueError`."""
    return dataclasses.replace(
        load_protocol(path),
        push_phases=tuple(float(p) for p in phases.split(",")),
        push_directions=tuple(directions.split(",")),
        **({} if tol_ns is None else {"push_tol_ns": tol_ns}),
    )


def default_protocol_path() -> str:
    """The checkout's `configs/eval/default.yaml`, wherever a script runs from (the scripts
    that default to it are the repository's); an installed package has no configs/: then the
    working folder's."""
    checkout = Path(__file__).resolve().parents[1] / "configs" / "eval" / "default.yaml"
    return str(checkout) if checkout.is_file() else "configs/eval/default.yaml"


def add_probe_arguments(parser, directions: str) -> None:
    """The command-line options of a push probe (`benchmarks/ablate_policy.py`,
    `step_timing.py`, `torso_lever.py`): `--directions` (default `directions`), `--phases`,
    `--tol`, `--protocol` and `--json`; `probe_protocol` and `write_probe_json` read them."""
    parser.add_argument(
        "--directions", default=directions, help="comma-separated: " + ", ".join(DIRECTIONS)
    )
    parser.add_argument("--phases", default="0,0.5", help="gait phases in [0, 1)")
    parser.add_argument("--tol", type=float, help="bisection tolerance [N s] (the protocol's)")
    parser.add_argument("--protocol", default=default_protocol_path(), help="protocol YAML")
    parser.add_argument("--json", help="write the rows here")


def probe_protocol(parser, args) -> Protocol:
    """The push scenario of a probe's options (`load_push_protocol`); a bad value is the
    parser's error (a usage line and exit status 2), not a traceback."""
    try:
        return load_push_protocol(args.protocol, args.phases, args.directions, args.tol)
    except (MahruGymError, ValueError) as exc:
        parser.error(str(exc))


def write_probe_json(args, rows: list[dict]) -> None:
    """A probe's options and result rows as JSON at `--json`, if given."""
    if args.json:
        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"args": vars(args), "rows": rows}, indent=2, default=str))


# -- controllers (built inside the worker processes, and once up front by `check_controllers`) --
MIRRORED = "mirrored:"  # spec prefix: the policy averaged with its mirror image
STABILIZED = "stabilized:"  # spec prefix: the classic stabilizer's action plus the policy's
LATCHED = "latched:"  # spec prefix: the policy plus the sensed sideways lean (policies.latch)
LATCHED_SAGITTAL = "latched-sagittal:"  # the same, the sensed fore-and-aft lean
GATED = "gated:"  # spec prefix: the policy behind the disturbance gate (policies.gate)
WRAPPERS = (MIRRORED, STABILIZED, LATCHED, LATCHED_SAGITTAL, GATED)


def split_spec(spec: str) -> tuple[str, str]:
    """A controller spec as (its wrapper prefixes, in order, and the name under them):
    "stabilized:mirrored:timing" -> ("stabilized:mirrored:", "timing")."""
    prefix = ""
    while True:
        w = next((w for w in WRAPPERS if spec.startswith(w)), None)
        if w is None:
            return prefix, spec
        prefix, spec = prefix + w, spec.removeprefix(w)


def make_controller(spec: str, env):
    from mahru_gym.policies import ClassicStabilizer, ZeroResidual

    if spec == "zero":
        return ZeroResidual(env)
    if spec == "stabilizer":
        return ClassicStabilizer(env)
    if spec.startswith(MIRRORED):
        from mahru_gym.policies.mirrored import MirroredPolicy

        return MirroredPolicy(make_controller(spec.removeprefix(MIRRORED), env), env)
    if spec.startswith(STABILIZED):
        from mahru_gym.policies.stabilized import StabilizedPolicy

        inner = make_controller(spec.removeprefix(STABILIZED), env)
        if has_stabilizer(inner):  # e.g. a run trained on top of the stabilizer, at any depth
            raise ConfigError(
                f"{spec}: the policy acts with the stabilizer already (a stabilized: prefix "
                'inside, the stabilizer itself, or a policy.json with "stabilized": true, of '
                "it or of an ensemble's member)"
            )
        return StabilizedPolicy(inner, env)
    if spec.startswith((LATCHED, LATCHED_SAGITTAL)):
        from mahru_gym.policies.latch import LATCHES, LatchedLeanPolicy

        latch = next(x for x in LATCHES if spec.startswith(x.spec_prefix))
        inner = make_controller(spec.removeprefix(latch.spec_prefix), env)
        return LatchedLeanPolicy(inner, env, latch)
    if spec.startswith(GATED):
        from mahru_gym.policies.gate import GatedPolicy

        return GatedPolicy(make_controller(spec.removeprefix(GATED), env), env)
    policy = load_named(spec)
    policy.check_env(env)
    return policy


def has_stabilizer(policy) -> bool:
    """Whether the classic stabilizer acts in `policy` anywhere down its wrapper chain: the
    policies wrapped (`.policy`) and an ensemble's members (`.members`), to any depth."""
    from mahru_gym.policies import ClassicStabilizer, StabilizedPolicy
    from mahru_gym.policies.rows import wrapper_chain

    stabilizers = (StabilizedPolicy, ClassicStabilizer)
    return any(isinstance(p, stabilizers) for p in wrapper_chain(policy, members=True))


def canonical_spec(spec: str) -> str:
    """What a controller spec loads, as a string (no policy loaded): its wrapper prefixes and
    the resolved folder of each policy name (`policies.loading.resolve`: a shipped name and its
    folder, a relative and an absolute path, a run folder and its `checkpoint/` are one); the
    baselines and a name that does not resolve as they are (building the spec names the
    error)."""
    from mahru_gym.policies.ensemble import PREFIX, SEPARATOR, member_names
    from mahru_gym.policies.loading import PolicyError, resolve

    def folder(name: str) -> str:
        try:
            return str(resolve(name).resolve())
        except (PolicyError, OSError):
            return name

    prefix, name = split_spec(spec)
    if name in BASELINES:
        return spec
    members = member_names(name)
    if members is not None:
        return prefix + PREFIX + SEPARATOR.join(folder(m) for m in members)
    return prefix + folder(name)


def spec_policies(spec: str) -> list[str]:
    """The policy names (folders or shipped names) a controller spec loads, under its wrapper
    prefixes: none for a baseline, an ensemble's members, else the one."""
    from mahru_gym.policies.ensemble import member_names

    name = split_spec(spec)[1]
    if name in BASELINES:
        return []
    members = member_names(name)
    return [name] if members is None else members


def check_distinct(controllers, option: str = "") -> None:
    """Refuse a controller given twice, also under another spelling of what it loads
    (`canonical_spec`): its trials would run twice and its results merge (terrain counts add up,
    push results are overwritten). `option` prefixes the names in the message ("--policy ")."""
    seen: dict[str, str] = {}
    for c in controllers:
        key = canonical_spec(c)
        if key in seen:
            first = seen[key]
            same = "given twice" if first == c else f"the same controller as {option}{first}"
            loads = "" if key == c else f" ({key})"
            raise ConfigError(
                f"{option}{c}: {same}{loads}; give each controller once (the results of the "
                "two would merge)"
            )
        seen[key] = c


def load_named(name: str):
    """A controller spec's policy under its wrappers: a policy folder, run folder or shipped
    name (`load_policy`), or an ensemble `mean:A+B+...` (`policies.ensemble`)."""
    from mahru_gym.policies import load_policy
    from mahru_gym.policies.ensemble import PREFIX, load_ensemble

    return load_ensemble(name) if name.startswith(PREFIX) else load_policy(name)


def policy_spec(policy) -> str:
    """The spec that rebuilds a policy of `load_named` in a worker: its folder, or an
    ensemble's members' folders."""
    from mahru_gym.policies.ensemble import EnsemblePolicy

    return policy.spec if isinstance(policy, EnsemblePolicy) else str(policy.folder)


_ENVS: dict = {}


def _env(env_id: str, kwargs: dict):
    import gymnasium as gym

    import mahru_gym  # noqa: F401

    key = (env_id, repr(sorted(kwargs.items())))
    if not _ENVS:  # first use in this (worker) process: one torch thread per worker
        import torch

        torch.set_num_threads(1)
    if key not in _ENVS:
        _ENVS[key] = gym.make(env_id, **kwargs)
    return _ENVS[key]


BASELINES = ("zero", "stabilizer")


def controller_env_kwargs(spec: str, kwargs: dict) -> dict:
    """The env of one controller: the baselines run without the policy's `action_deadband`
    and `action_filter_hz`, the trained policies' action interface. Both leave the zero
    residual as it is; the dead band would shrink the stabilizer's corrections, and the
    low-pass would lag them: the stabilizer was tuned without it (`benchmarks/
    tune_stabilizer.py`, on `MahruWalk-v0`) and filters its DCM error itself, so the env's
    filter put a second 5 Hz low-pass in its loop (an audit: forward 15.3 -> 16.25 N s at the
    weakest phase of `default`'s env without it; until this release the baselines ran with it)."""
    baseline = split_spec(spec)[1] in BASELINES
    return {**kwargs, "action_deadband": 0.0, "action_filter_hz": 0.0} if baseline else kwargs


def check_controllers(env_id: str, controllers, jobs, fallback_kwargs: dict) -> None:
    """Build every controller once in this process, in the env of its first job (`jobs`: the
    parts' job lists, `(env_id, kwargs, spec, ...)` each; `fallback_kwargs` for a controller
    without a job) as a worker would (`controller_env_kwargs`, `make_controller`): a bad spec
    (a wrapper without the env's residual, a missing policy, a second stabilizer, ...) fails here
    with the worker's error, before any trial. The envs are not cached: the trials' are the
    workers'."""
    import gymnasium as gym

    import mahru_gym  # noqa: F401

    first: dict[str, dict] = {}
    for job in (j for part in jobs for j in part):
        first.setdefault(job[2], job[1])
    envs: dict = {}
    try:
        for c in controllers:
            kw = controller_env_kwargs(c, first.get(c, fallback_kwargs))
            key = repr(sorted(kw.items()))
            if key not in envs:
                envs[key] = gym.make(env_id, **kw)
            make_controller(c, envs[key])
    finally:
        for env in envs.values():
            env.close()


def _setup(env_id: str, kwargs: dict, spec: str):
    """The (cached) env of one controller and the controller in it."""
    env = _env(env_id, controller_env_kwargs(spec, kwargs))
    return env, make_controller(spec, env)


def protocol_max_impulse(env, policy, direction: str, phase: float, p: Protocol) -> float:
    """The largest impulse [N s] `policy` survives in `env` pushed toward `direction` (a name of
    `DIRECTIONS`) at gait `phase`, in the protocol's trials and bisection
    (`envs.scenarios.max_impulse`): one cell of the push part, for the protocol and its probes."""
    from mahru_gym.envs.scenarios import max_impulse

    return max_impulse(env, policy, DIRECTIONS[direction], phase, **push_search_kwargs(p))


def _push_job(args) -> tuple:
    env_id, kwargs, spec, direction, phase, p = args
    env, ctrl = _setup(env_id, kwargs, spec)
    return spec, direction, phase, protocol_max_impulse(env, ctrl, direction, phase, p)


def _terrain_job(args) -> tuple:
    env_id, kwargs, spec, amplitude, seed = args
    from mahru_gym.envs.scenarios import terrain_walk

    env, ctrl = _setup(env_id, kwargs, spec)
    ok, t = terrain_walk(env, ctrl, seed)
    return spec, amplitude, seed, ok, t


def _nominal_job(args) -> tuple:
    env_id, kwargs, spec, path = args
    env, ctrl = _setup(env_id, kwargs, spec)
    obs, _ = env.reset(seed=0)  # always 0, not the protocol's seed (module doc)
    com, vel, margin = [], [], []
    while True:
        action, _ = ctrl.predict(obs, deterministic=True)
        obs, _, term, trunc, info = env.step(action)
        com.append(info["com_error_m"])
        vel.append(info["com_vel_error"])
        if info["zmp_margin_m"] is not None:
            margin.append(info["zmp_margin_m"])
        if term or trunc:
            break
    u = env.unwrapped
    gen = u.session.reference.generator
    final = gen.final_zmp() if gen.finished else None
    final_err = (
        float(np.linalg.norm(u.session.data.subtree_com[u.session.root_body][:2] - final))
        if final is not None
        else math.nan
    )
    return (
        spec,
        path,
        {
            "fell": bool(term),
            "com_rms_error_m": float(np.sqrt(np.mean(np.square(com)))),
            "com_vel_rms_error": float(np.sqrt(np.mean(np.square(vel)))),
            "zmp_min_margin_m": float(np.min(margin)) if margin else math.nan,
            "final_position_error_m": final_err,
            # (NaN for a walk that ended at its start: a non-finite first action)
            "plan_rate": float((u.session.t - gen.t_start) / info["sim_time"])
            if info["sim_time"] > 0
            else math.nan,
            "duration_s": float(info["sim_time"]),
        },
    )


def _pool_map(fn, jobs, workers: int, progress: str | None):
    n = min(workers or usable_cpu_count(), max(len(jobs), 1))  # no idle worker to start
    if not jobs:
        return []
    bar = None
    if progress:
        try:
            from tqdm import tqdm

            bar = tqdm(total=len(jobs), desc=progress, leave=False)
        except ImportError:
            bar = None
    out = []
    if n <= 1:  # in this process: the trials' one torch thread (`_env`) ends with them
        import torch

        threads = torch.get_num_threads()
        try:
            for j in jobs:
                out.append(fn(j))
                if bar:
                    bar.update()
        finally:
            torch.set_num_threads(threads)
    else:
        # spawn, not fork: a forked worker of a process that already ran torch can deadlock.
        # The workers start (at the submits) ignoring SIGINT. On Ctrl-C, or a trial's error,
        # they are killed and the pool left without waiting for the trials they run; the
        # futures are not cancelled (`Executor.map` would: its manager thread, finding the
        # pool broken, then raises InvalidStateError on the cancelled ones, CPython 3.11). A
        # worker that dies (a crash, the OOM killer) still raises BrokenProcessPool here.
        ctx = multiprocessing.get_context("spawn")
        pool = ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=ignore_sigint)
        try:
            with single_threaded_workers(), children_ignore_sigint():
                futures = [pool.submit(fn, j) for j in jobs]
            for f in futures:
                out.append(f.result())
                if bar:
                    bar.update()
        except BaseException:
            procs = getattr(pool, "_processes", None) or {}  # private: pid -> worker process
            for proc in list(procs.values()):
                proc.kill()
            pool.shutdown(wait=False)
            raise
        pool.shutdown()
    if bar:
        bar.close()
    return out


def j90(impulses: list[float]) -> float:
    """The largest impulse at least 90 % of the phases survive."""
    s = sorted(impulses)
    k = math.ceil(0.9 * len(s))
    return float(s[len(s) - k])


def flat_env_kwargs(env_kwargs: dict) -> dict:
    """The protocol's conditions, whatever the training env drew: no random pushes, no
    randomization, flat ground (no bumps, no incline: the terrain walks get the protocol's
    bumps, no incline), no calm episodes (a calm episode would flatten a terrain walk's
    ground)."""
    return {
        **env_kwargs,
        "pushes": False,
        "randomize": False,
        "terrain_amplitude_m": 0.0,
        "terrain_slope_rad": 0.0,
        "calm_episode_prob": 0.0,
    }


def push_env_kwargs(env_kwargs: dict, p: Protocol) -> dict:
    """The env of the push scenario: flat conditions (on a randomized robot if the protocol says
    `randomize`), the protocol's command, and an episode long enough for the warm-up, the wait for
    the phase, the push and the settling time."""
    return {
        **flat_env_kwargs(env_kwargs),
        "randomize": p.randomize,
        "command": tuple(p.command),
        "episode_s": p.push_warmup_s + PUSH_WAIT_S + p.push_duration_s + p.push_settle_s + 1.0,
    }


def terrain_env_kwargs(env_kwargs: dict, p: Protocol, amplitude_m: float) -> dict:
    """The env of the terrain walks at one bump amplitude [m]: flat conditions but the protocol's
    ground (on a randomized robot if it says `randomize`), command and episode length."""
    return {
        **flat_env_kwargs(env_kwargs),
        "randomize": p.randomize,
        "command": tuple(p.command),
        "terrain_amplitude_m": amplitude_m,
        "terrain_scale_m": p.terrain_scale_m,
        "terrain_cell_m": p.terrain_cell_m,
        "episode_s": p.terrain_episode_s,
    }


def push_trial_kwargs(p: Protocol) -> dict:
    """Keyword arguments of `envs.scenarios.push_trial` for the protocol's push trials."""
    return {
        "duration_s": p.push_duration_s,
        "warmup_s": p.push_warmup_s,
        "settle_s": p.push_settle_s,
        "seed": p.seed,
    }


def push_search_kwargs(p: Protocol) -> dict:
    """Keyword arguments of `envs.scenarios.max_impulse`: the protocol's trials and bisection."""
    return {"hi_ns": p.push_max_ns, "tol_ns": p.push_tol_ns, **push_trial_kwargs(p)}


def check_commands(env_id: str, env_kwargs: dict, p: Protocol) -> None:
    """The protocol's command and nominal commands within the env's step limits
    (`walking.planner.check_command`), and its push duration a whole number of the env's physics
    steps: a `ConfigError` before any trial runs, not from a worker after the others."""
    import gymnasium as gym

    import mahru_gym  # noqa: F401
    from mahru_gym.sim.session import off_steps_message
    from mahru_gym.walking.planner import check_command

    env = gym.make(env_id, **env_kwargs)  # not cached: the trials' envs are the workers'
    u = env.unwrapped
    check_command(p.command, u.limits, u.gait)
    for name, *cmd in p.nominal_commands:
        check_command(cmd, u.limits, u.gait, f"nominal_commands {name}")
    h = float(u.session.model.opt.timestep)
    env.close()
    off = off_steps_message("push_duration_s", p.push_duration_s, h)  # the env's physics step
    if off is not None:
        raise ConfigError(off)


def evaluate(
    controllers: list[str],
    env_id: str,
    env_kwargs: dict,
    protocol: Protocol,
    parts: tuple = ("push", "terrain", "nominal"),
    progress: bool = True,
) -> dict[str, Any]:
    """Run the protocol on every controller; a JSON-able result. Before any trial: a controller
    given twice is refused (`check_distinct`), and every controller is built once here
    (`check_controllers`), so a bad spec fails at once. The protocol's seed reaches the push and
    terrain trials; the nominal walks are always seeded 0 (module doc)."""
    p = protocol
    check_distinct(controllers)
    flat = flat_env_kwargs(env_kwargs)
    check_commands(env_id, flat, p)
    if "terrain" in parts and p.terrain_amplitudes_m:  # its walk must stay on the terrain
        import gymnasium as gym

        try:
            kw = terrain_env_kwargs(env_kwargs, p, max(p.terrain_amplitudes_m))
            gym.make(env_id, **kw).close()
        except ConfigError as exc:  # name the protocol's keys: the env knows only its own
            if "episode_s" not in str(exc):
                raise
            raise ConfigError(
                f"the protocol's terrain walks (their episode_s is terrain_episode_s = "
                f"{p.terrain_episode_s:g} s, at the protocol's command): {exc}"
            ) from None
    push_jobs: list = []
    if "push" in parts and p.push_phases and p.push_directions:  # empty lists skip the part
        kw = push_env_kwargs(env_kwargs, p)
        push_jobs = [
            (env_id, kw, c, d, ph, p)
            for c in controllers
            for d in p.push_directions
            for ph in p.push_phases
        ]
    terrain_jobs: list = []
    if "terrain" in parts:
        for amp in p.terrain_amplitudes_m:
            kw = terrain_env_kwargs(env_kwargs, p, amp)
            terrain_jobs += [
                (env_id, kw, c, amp, p.seed + s)
                for c in controllers
                for s in range(p.terrain_seeds)
            ]
    nominal_jobs: list = []
    if "nominal" in parts:
        if env_kwargs.get("foothold_residual"):  # no named paths: velocity-command walks
            kw = {**flat, "episode_s": p.nominal_command_s}
            nominal_jobs = [
                (env_id, {**kw, "command": tuple(map(float, row[1:]))}, c, row[0])
                for c in controllers
                for row in p.nominal_commands
            ]
        else:
            kw = {**flat, "episode_s": 120.0}
            kw.pop("command", None)
            nominal_jobs = [
                (env_id, {**kw, "path": path}, c, path)
                for c in controllers
                for path in p.nominal_paths
            ]
    check_controllers(env_id, controllers, (push_jobs, terrain_jobs, nominal_jobs), flat)
    result: dict[str, Any] = {
        "protocol": dataclasses.asdict(p),
        "env_id": env_id,
        "env_kwargs": env_kwargs,
    }
    result["controllers"] = {c: {} for c in controllers}
    if push_jobs:
        for c, d, ph, j in _pool_map(_push_job, push_jobs, p.workers, "push" if progress else None):
            table = result["controllers"][c].setdefault("push", {}).setdefault(d, {})
            table[result_key(ph)] = j
        for c in controllers:
            push = result["controllers"][c]["push"]
            result["controllers"][c]["push_j90_ns"] = {
                d: j90(list(v.values())) for d, v in push.items()
            }
    if "terrain" in parts:
        for c, amp, _s, ok, _t in _pool_map(
            _terrain_job, terrain_jobs, p.workers, "terrain" if progress else None
        ):
            t = (
                result["controllers"][c]
                .setdefault("terrain", {})
                .setdefault(result_key(amp), [0, 0])
            )
            t[0] += int(ok)
            t[1] += 1
    if "nominal" in parts:
        for c, path, m in _pool_map(
            _nominal_job, nominal_jobs, p.workers, "nominal" if progress else None
        ):
            result["controllers"][c].setdefault("nominal", {})[path] = m
    return result
