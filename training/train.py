"""Train a residual PPO policy on MAHRU-R (SB3).

    python -m training.train --config configs/train/default.yaml [--set ppo.learning_rate=1e-4]
        [--run-dir runs/NAME]
    python -m training.train --resume runs/NAME [--set total_timesteps=2000000]

A run folder holds: `model.zip` and `vecnormalize.pkl` (final), `checkpoint/` (the last
checkpoint: model, normalizer, step count and curriculum state; `--resume` continues from it,
TensorBoard step included), `best/` (EvalCallback's best model, a loadable policy folder:
`callbacks.SaveBestPolicy`), `config.yaml` (the resolved
config), `command.txt`, `versions.json`, `git_rev.txt`, `tb/` (TensorBoard: SB3's losses plus
`reward_terms/*`, `episodes/fall_rate`, `pushes/*`, `curriculum/level`).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
import yaml
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import CallbackList, EvalCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

if __name__ == "__main__":  # the command: MuJoCo's import refusing MUJOCO_GL is bad input
    from mahru_gym.errors import exit_on_bad_mujoco_gl

    exit_on_bad_mujoco_gl()

import mahru_gym  # noqa: F401  (registers the ids)
from mahru_gym.config import dump_yaml, is_integer, load_yaml, short_repr, yaml_value
from mahru_gym.envs.config import resolved_env_config
from mahru_gym.errors import ConfigError, MahruGymError
from mahru_gym.policies.loading import RULE_FLAGS
from mahru_gym.threads import (
    affinity_kept,
    pin_to_cpus,
    single_threaded_workers,
    usable_cpu_count,
)
from mahru_gym.vec_env import BatchedSubprocVecEnv, IgnoringSigint
from mahru_gym.walking.cli import check_output_dir, folder_arg
from training.anchor_loss import install_anchor_loss
from training.callbacks import (
    Curriculum,
    SaveBestPolicy,
    TrainingCallback,
    eval_levels,
    policy_meta,
    record_eval_level,
    recover_checkpoint,
    save_checkpoint,
)
from training.config import (
    MAX_RUN_STEPS,
    NATIVE_AUTO,
    TrainConfig,
    env_error,
    set_key,
    shadowed_env_keys,
    to_plain,
    train_config_from_mapping,
)
from training.interrupt import DeferredInterrupt, Interrupted, interrupt_signal
from training.mirror_loss import install_mirror_loss
from training.sources import env_action_names, source_start
from training.value_warmup import install_value_warmup

INFO_KEYS = ("failure",)


def make_env_fn(
    env_id: str,
    kwargs: dict,
    seed: int,
    rank: int,
    stabilized: bool = False,
    latches: tuple = (),
    gated: bool = False,
    open_only: bool = False,
):
    def _init():
        import mahru_gym  # noqa: F401  (a SubprocVecEnv worker registers the ids itself)

        env = gym.make(env_id, **kwargs)
        if gated:  # innermost: the gate scales everything added outside it (load_policy's order)
            from mahru_gym.policies.gate import GatedEnv

            env = GatedEnv(env)
        if stabilized:  # the policy's action is a residual on top of the classic stabilizer's
            from mahru_gym.policies import StabilizedEnv

            env = StabilizedEnv(env)
        # the leans of policies.latch in the loop (`latches`, innermost first), outside the
        # stabilizer (as load_policy nests them: the stabilizer's action added to the latched
        # network's)
        for latch in latches:
            from mahru_gym.policies.latch import LatchedEnv

            env = LatchedEnv(env, latch)
        if open_only:  # outermost: the closed gate's steps go through the latches too
            from mahru_gym.policies.gate import OpenGateEnv

            env = OpenGateEnv(env)
        env = Monitor(env, info_keywords=INFO_KEYS)
        env.reset(seed=seed + rank)
        return env

    return _init


def note_unpinned(pinned: bool) -> None:
    """`pin_cpus: true` that pinned nothing says why it could not."""
    if not pinned:
        print(
            "note: pin_cpus: the processes are left to the OS scheduler (fewer CPUs than "
            "processes, no affinity call on this OS, or MAHRU_GYM_PIN_CPUS=0)",
            file=sys.stderr,
        )


def eval_env_kwargs(kwargs: dict) -> dict:
    """The training env's kwargs for `EvalCallback`'s env: the same task at the same level
    without calm episodes (`calm_episode_prob`, the nominal gait's own conditions): with them
    each few-episode evaluation drew a random number of easy episodes, and `best/` favoured the
    evaluations that drew more (the curriculum does not count calm episodes either)."""
    return {**kwargs, "calm_episode_prob": 0.0}


def make_vec_env(cfg: TrainConfig, kwargs: dict, n: int, seed: int):
    from mahru_gym.policies.latch import LATCHES

    latches = tuple(x for x in LATCHES if getattr(cfg, x.flag))
    fns = [
        make_env_fn(
            cfg.env_id, kwargs, seed, k, cfg.stabilized, latches, cfg.gated, cfg.gate_open_only
        )
        for k in range(n)
    ]
    if cfg.vec_env == "subproc" and n > 1:
        # spawn: each worker starts from the current environment (a forkserver started
        # earlier in the process would hand on its own, without the thread settings)
        # and each worker ignores SIGINT before it builds its env: Ctrl-C is the trainer's
        # (training.interrupt). One while SB3 waits for the workers' spaces (their imports,
        # seconds) kills those still importing: it ends the run as the interrupt it is.
        with single_threaded_workers(), DeferredInterrupt() as interrupt:
            try:
                venv = SubprocVecEnv([IgnoringSigint(f) for f in fns], start_method="spawn")
            except Exception as exc:
                if interrupt.requested:
                    raise Interrupted(interrupt.signum) from exc
                raise
        if interrupt.requested:
            with contextlib.suppress(Exception):  # workers may have died of it
                venv.close()
            raise Interrupted(interrupt.signum)
        if cfg.pin_cpus:
            note_unpinned(bool(pin_to_cpus([p.pid for p in venv.processes])))
        return venv
    if cfg.vec_env == "batched" and n > 1:
        workers = min(n, cfg.n_workers or usable_cpu_count())
        # spawn, one BLAS thread per worker process
        venv = BatchedSubprocVecEnv(
            fns, n_workers=workers, in_main=cfg.step_in_main, pin_cpus=cfg.pin_cpus
        )
        if cfg.pin_cpus:
            note_unpinned(venv.pinned)
        return venv
    return DummyVecEnv(fns)


def env_kwargs_at_level(cfg: TrainConfig, curriculum: Curriculum) -> dict:
    return {**cfg.env_kwargs, **curriculum.env_changes()}


def check_envs(cfg: TrainConfig, curriculum: Curriculum) -> None:
    """The env config checked in the trainer's process before any env worker starts: one env
    built at the run's curriculum level (`gym.make`, about 0.3 s) and closed, every other
    level applied to it as the curriculum would (`set_config`: the command ranges, the
    terrain's reach, the scene). A worker's refusal would otherwise come back as its
    traceback, or as a broken pipe (`vec_env: subproc`); and a level that cannot apply would
    fail mid-run. `ConfigError` naming `env_kwargs.KEY` or `curriculum[k]`."""
    start = curriculum.level if cfg.curriculum else None
    level = curriculum.env_changes()

    def refused(exc: Exception, changes: dict, k: int | None) -> ConfigError:
        msg = str(exc)
        if not isinstance(exc, MahruGymError):  # a value of a foreign type
            msg = f"not a valid env config ({type(exc).__name__}: {' '.join(msg.split())[:160]})"
        return ConfigError(env_error(msg, cfg.env_kwargs, changes, k, start))

    try:
        env = gym.make(cfg.env_id, **env_kwargs_at_level(cfg, curriculum))
    except (MahruGymError, TypeError, ValueError) as exc:
        raise refused(exc, level, start) from None
    try:
        for k, changes in enumerate(map(to_plain, cfg.curriculum)):
            if k != start:
                try:
                    env.unwrapped.set_config(**changes)
                except (MahruGymError, TypeError, ValueError) as exc:
                    raise refused(exc, changes, k) from None
    finally:
        env.close()


def init_from_policy(
    model: PPO,
    venv: VecNormalize,
    source: str,
    names: tuple[str, ...],
    log_std: float | None = None,
) -> None:
    """Fine-tuning: copy a saved policy's network weights (log std included) and normalizer
    statistics into a new run's `model` and `venv` (`source_start`: equal spaces, or trailing
    actions added). The env config may differ (that is the point of fine-tuning). The reward
    normalizer's statistics are copied when the source normalized rewards with the same
    discount (the copied value network expects that scale); otherwise this run's fresh ones
    stay, and a line on stderr says so. `log_std` (the config's `init_log_std`), if given,
    replaces the copied log std of every action."""
    state, rms, norm = source_start(model, source, names)
    model.policy.load_state_dict(state)
    if log_std is not None:
        with torch.no_grad():
            model.policy.log_std.fill_(log_std)
    venv.obs_rms = rms
    if norm.norm_reward and venv.norm_reward and abs(norm.gamma - venv.gamma) < 1e-12:
        venv.ret_rms = norm.ret_rms.copy()
    else:
        print(
            f"init_from {source}: reward normalizer not copied (source norm_reward "
            f"{norm.norm_reward}, gamma {norm.gamma}; this run {venv.norm_reward}, {venv.gamma})",
            file=sys.stderr,
        )


TB_LOG_NAME = "ppo"  # the run's TensorBoard folder: tb/ppo_0


def resumed_logger(tensorboard_log: str, steps: int):
    """SB3's logger for a resumed chunk: TensorBoard only, in the folder `learn` picks with
    `reset_num_timesteps=False` (the run's `tb/ppo_0`), its writer started with `purge_step`
    one past the checkpoint's step. A run killed after its last checkpoint had logged the
    rollouts beyond it, which the resumed chunk logs again: TensorBoard now hides the killed
    run's events from there on (they were shown twice). The checkpoint's own step is kept (the
    chunk does not log it again)."""
    from stable_baselines3.common.logger import Logger, TensorBoardOutputFormat
    from stable_baselines3.common.utils import get_latest_run_id
    from torch.utils.tensorboard import SummaryWriter

    class PurgingTensorBoard(TensorBoardOutputFormat):
        def __init__(self, folder: str) -> None:  # the parent's, with the purge step
            self.writer = SummaryWriter(log_dir=folder, purge_step=steps + 1)
            self._is_closed = False

    run_id = get_latest_run_id(tensorboard_log, TB_LOG_NAME)
    folder = os.path.join(tensorboard_log, f"{TB_LOG_NAME}_{run_id}")
    return Logger(folder=folder, output_formats=[PurgingTensorBoard(folder)])


def new_model(cfg: TrainConfig, venv: VecNormalize, run_dir: Path) -> PPO:
    """A fresh PPO model on `venv` by `cfg.ppo`, its weights and `venv`'s normalizer copied
    from `cfg.init_from` if given."""
    p = cfg.ppo
    model = PPO(
        "MlpPolicy",
        venv,
        learning_rate=p.learning_rate,
        n_steps=p.n_steps,
        batch_size=p.batch_size,
        n_epochs=p.n_epochs,
        gamma=p.gamma,
        gae_lambda=p.gae_lambda,
        clip_range=p.clip_range,
        ent_coef=p.ent_coef,
        vf_coef=p.vf_coef,
        max_grad_norm=p.max_grad_norm,
        target_kl=p.target_kl or None,
        policy_kwargs={
            "log_std_init": p.log_std_init,
            "net_arch": {"pi": [p.net_width] * 2, "vf": [p.net_width] * 2},
        },
        tensorboard_log=str(run_dir / "tb"),
        seed=cfg.seed,
        device="cpu",
        verbose=0,
    )
    if cfg.init_from is not None:
        names = env_action_names(cfg.env_id, cfg.env_kwargs)
        init_from_policy(model, venv, cfg.init_from, names, cfg.init_log_std)
    return model


def git_revision(exclude: Path | None = None) -> str:
    """The HEAD of the checkout that holds the running `mahru_gym` (not the working
    directory's), with " (dirty)" if it has changes outside `exclude` (a folder; ignored when
    outside the checkout); "unknown" for an installed package outside a checkout."""
    src = Path(mahru_gym.__file__).resolve().parent
    run = {"capture_output": True, "text": True, "timeout": 10, "cwd": src}
    try:
        top = subprocess.run(["git", "rev-parse", "--show-toplevel"], check=True, **run)
        root = Path(top.stdout.strip()).resolve()
        spec = ["--", str(root)]
        if exclude is not None and Path(exclude).resolve().is_relative_to(root):
            spec.append(f":(exclude){Path(exclude).resolve()}")
        out = subprocess.run(["git", "rev-parse", "HEAD"], check=True, **run)
        status = subprocess.run(["git", "status", "--porcelain", *spec], check=True, **run)
        return out.stdout.strip() + (" (dirty)" if status.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def versions() -> dict:
    import mujoco
    import numpy
    import pinocchio
    import stable_baselines3

    return {
        "python": sys.version.split()[0],
        "mahru_gym": mahru_gym.__version__,
        "mujoco": mujoco.__version__,
        "pinocchio": pinocchio.__version__,
        "gymnasium": gym.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "numpy": numpy.__version__,
    }


def write_run_files(
    run_dir: Path, cfg: TrainConfig, argv: list[str], program: str = "training.train"
) -> None:
    """The resolved config, the command line (of `python -m program`, appended), the package
    versions and the git revision."""
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.yaml").write_text(dump_yaml(to_plain(cfg)))  # read back as written
    with (run_dir / "command.txt").open("a") as fh:
        fh.write(f"python -m {program} " + " ".join(map(shlex.quote, argv)) + "\n")
    (run_dir / "versions.json").write_text(json.dumps(versions(), indent=2))
    (run_dir / "git_rev.txt").write_text(git_revision(exclude=run_dir) + "\n")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m training.train", description=__doc__.split("\n")[0])
    p.add_argument("--config", type=Path, help="training YAML (configs/train/*.yaml)")
    p.add_argument("--resume", type=folder_arg, metavar="RUN_DIR", help="continue a run")
    p.add_argument("--run-dir", type=folder_arg, help="run folder (default runs/<config name>)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


# keys read only when a run starts (a resumed chunk continues from its checkpoint)
NEW_RUN_KEYS = ("init_from", "init_log_std", "curriculum_start")


def load_config(args) -> tuple[TrainConfig, Path]:
    if args.resume and (args.config or args.run_dir):
        given = "--config" if args.config else "--run-dir"
        raise MahruGymError(
            f"{given} with --resume: a resumed run keeps its own config.yaml and folder; change "
            "its settings with --set KEY=VALUE, or start a new run from it (--config FILE "
            f"--set init_from={args.resume})"
        )
    if args.resume:
        run_dir = args.resume
        if not (run_dir / "config.yaml").is_file():
            what = (
                "a folder without config.yaml"
                if run_dir.is_dir()
                else ("a file, not a folder" if run_dir.exists() else "no such folder")
            )
            raise MahruGymError(
                f"--resume {run_dir}: {what}, not a run folder (python -m training.train "
                "--run-dir DIR writes one: config.yaml, checkpoint/, ...)"
            )
        data = load_yaml(run_dir / "config.yaml")
    elif args.config:
        data = load_yaml(args.config, allow_empty=False)
        run_dir = args.run_dir or Path("runs") / args.config.stem
    else:
        raise MahruGymError("give --config FILE or --resume RUN_DIR")
    for item in args.set:
        if "=" not in item:
            raise MahruGymError(f"--set {item}: expected KEY=VALUE")
        key, value = item.split("=", 1)
        if args.resume and key in RULE_FLAGS:
            raise ConfigError(
                f"--set {key}: the rules in the training loop are fixed for a run (its "
                "policy.json names them for all of it); start a new run from this one instead "
                f"(--config FILE --set init_from={run_dir})"
            )
        if args.resume and key in NEW_RUN_KEYS:
            raise ConfigError(
                f"--set {key}: applies only to a new run's start, which --resume does not "
                f"redo; start a new run from this one instead (--config FILE --set "
                f"init_from={run_dir})"
            )
        try:
            parsed = yaml_value(value)
        except (yaml.YAMLError, ValueError, RecursionError) as exc:
            detail = " ".join(str(exc).split())[:160]
            raise ConfigError(f"--set {key}: the value is not valid YAML ({detail})") from None
        set_key(data, key, parsed)
    return train_config_from_mapping(data), run_dir


def read_state(ck: Path, cfg: TrainConfig) -> dict:
    """A checkpoint's `state.json` (step count, curriculum), checked against the run's config:
    `MahruGymError` naming the file for a missing, corrupt or mismatched one."""
    f = ck / "state.json"
    try:
        state = json.loads(f.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise MahruGymError(f"--resume: {f} is missing; the checkpoint is incomplete") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise MahruGymError(f"--resume: {f} is unreadable or not JSON ({exc})") from None
    steps = state.get("num_timesteps") if isinstance(state, dict) else None
    if not is_integer(steps) or not 0 <= steps <= MAX_RUN_STEPS:
        got = f"num_timesteps {steps!r}" if isinstance(state, dict) else short_repr(state)
        raise MahruGymError(
            f"--resume: {f}: expected an object with num_timesteps in [0, {MAX_RUN_STEPS}] "
            f"(got {got})"
        )
    cur = state.get("curriculum", {"level": cfg.curriculum_start})
    levels = max(len(cfg.curriculum), 1)
    if (
        not isinstance(cur, dict)
        or set(cur) - {"level", "window"}
        or isinstance(cur.get("level"), bool)
        or not isinstance(cur.get("level"), int)
        or not isinstance(cur.get("window", []), list)
    ):
        raise MahruGymError(f"--resume: {f}: curriculum must be {{level: int, window: [...]}}")
    if not 0 <= cur["level"] < levels:
        raise MahruGymError(
            f"--resume: the run is at curriculum level {cur['level']} ({f}), but its "
            f"curriculum has {len(cfg.curriculum)} level(s); keep the run's curriculum"
        )
    return state


def check_resumed_observation(ck: Path, cfg: TrainConfig) -> None:
    """A resumed chunk observes what the checkpoint's network and normalizer were trained on:
    `MahruWalkRobust-v0` and `-v1` have the same spaces but not the same observation, so a
    `--set env_id=...` or `env_kwargs.obs_version` that changes it would train on silently.
    `ConfigError` naming both; nothing for a checkpoint without a readable `policy.json`
    (`load_checkpoint` still checks the spaces)."""
    try:
        meta = json.loads((ck / "policy.json").read_text(encoding="utf-8"))
        was = resolved_env_config(meta["env_id"], dict(meta.get("env_kwargs") or {})).obs_version
        now = resolved_env_config(cfg.env_id, cfg.env_kwargs).obs_version
    except (OSError, ValueError, KeyError, TypeError, MahruGymError):  # the env's check names it
        return
    if now != was:
        raise ConfigError(
            f"--resume: the checkpoint was trained on observation version {was} "
            f"({meta['env_id']}), this config gives {now} ({cfg.env_id}, env_kwargs.obs_version): "
            "a resumed run keeps its observation; start a new run from this one instead "
            f"(--config FILE --set init_from={ck.parent})"
        )


def load_checkpoint(cfg: TrainConfig, ck: Path, venv) -> tuple[VecNormalize, PPO]:
    """The checkpoint's normalizer and model on `venv`; `MahruGymError` for an unreadable file
    or a config whose env no longer has the run's observation or action space."""
    try:
        norm = VecNormalize.load(str(ck / "vecnormalize.pkl"), venv)
    except AssertionError as exc:  # SB3's space check: the env config changed the spaces
        raise MahruGymError(
            f"--resume: the env no longer matches the run's ({exc}); an env_kwargs change "
            "that alters the observation or action space (e.g. foothold_residual) needs a new "
            "run (--config FILE --set init_from=RUN)"
        ) from None
    except Exception as exc:  # noqa: BLE001 - missing, truncated or foreign pickle
        raise MahruGymError(
            f"--resume: {ck / 'vecnormalize.pkl'} is missing or unreadable "
            f"({type(exc).__name__}: {' '.join(str(exc).split())[:160]})"
        ) from None
    try:
        model = resumed_model(cfg, ck, norm)
    except MahruGymError:
        raise
    except Exception as exc:  # noqa: BLE001 - truncated zip, foreign file, other spaces
        raise MahruGymError(
            f"--resume: {ck / 'model.zip'} cannot be loaded for this run "
            f"({type(exc).__name__}: {' '.join(str(exc).split())[:160]})"
        ) from None
    return norm, model


def resumed_model(cfg: TrainConfig, ck: Path, venv: VecNormalize) -> PPO:
    """The checkpoint's model on `venv`, with the config's PPO update settings: a chunk may
    change them (`--resume RUN --set ppo.n_steps=256`; SB3's `load` alone would keep the saved
    ones, and the run's config would then misreport them). The network and the discount (which
    the saved normalizer's return statistics were computed with) may not change:
    `ConfigError` naming the key."""
    p = cfg.ppo
    update = {
        "learning_rate": p.learning_rate,
        "n_steps": p.n_steps,
        "batch_size": p.batch_size,
        "n_epochs": p.n_epochs,
        "gae_lambda": p.gae_lambda,
        "clip_range": p.clip_range,
        "ent_coef": p.ent_coef,
        "vf_coef": p.vf_coef,
        "max_grad_norm": p.max_grad_norm,
        "target_kl": p.target_kl or None,
    }
    model = PPO.load(ck / "model.zip", env=venv, device="cpu", custom_objects=update)
    saved = model.policy_kwargs
    fixed = {
        "ppo.gamma": (p.gamma, model.gamma),
        "ppo.net_width": (p.net_width, saved["net_arch"]["pi"][0]),
        "ppo.log_std_init": (p.log_std_init, saved["log_std_init"]),
    }
    for key, (new, old) in fixed.items():
        if new != old:
            raise ConfigError(
                f"{key} = {new}: the run was trained with {old}, which --resume keeps; start "
                "a new run from it instead (init_from)"
            )
    return model


def restore_eval_history(
    eval_cb: EvalCallback, log_dir: Path, episodes: int, steps: int, level: int | None = None
) -> int:
    """A resumed chunk's `EvalCallback` continues the run's evaluations: the earlier chunks'
    `evaluations.npz` up to the resumed step count `steps` (the evaluations of a killed
    chunk's lost steps dropped), and the best mean reward among them as the bar `best/` must
    beat (a fresh callback had an empty history, rewritten over the file at its first
    evaluation, and saved that evaluation as `best/` whatever it scored): among those at the
    run's curriculum `level` where `eval/levels.jsonl` records the levels (-inf if none is,
    an easier level's reward is no bar for a harder one), among all for a run from before the
    file. Skipped, with a note, for a file that is unreadable or holds another number of
    episodes per evaluation (`eval_episodes` changed). Returns how many evaluations were
    kept."""
    f = log_dir / "evaluations.npz"
    if not f.exists():
        return 0
    try:
        with np.load(f) as data:
            t, res, lens = data["timesteps"], data["results"], data["ep_lengths"]
            succ = data["successes"] if "successes" in data.files else None
    except Exception as exc:  # noqa: BLE001 - a truncated or foreign file: start afresh
        print(f"note: {f} is unreadable ({type(exc).__name__}); the evaluations start afresh")
        return 0
    if res.ndim != 2 or res.shape[1] != episodes or lens.shape != res.shape or len(t) != len(res):
        print(f"note: {f} holds other evaluations (eval_episodes changed); they start afresh")
        return 0
    keep = [i for i, step in enumerate(t.tolist()) if step <= steps]
    eval_cb.evaluations_timesteps = [int(t[i]) for i in keep]
    eval_cb.evaluations_results = [res[i].tolist() for i in keep]
    eval_cb.evaluations_length = [lens[i].tolist() for i in keep]
    if succ is not None and succ.shape[0] == len(t):
        eval_cb.evaluations_successes = [succ[i].tolist() for i in keep]
    levels = eval_levels(log_dir) if level is not None else None
    if levels is not None and all(int(t[i]) in levels for i in keep):
        at_level = [i for i in keep if levels[int(t[i])] == level]
        eval_cb.best_mean_reward = (
            float(max(res[i].mean() for i in at_level)) if at_level else -np.inf
        )
    elif keep:
        eval_cb.best_mean_reward = float(max(res[i].mean() for i in keep))
    return len(keep)


class InterruptibleEvalCallback(EvalCallback):
    """SB3's `EvalCallback`, idle once a Ctrl-C is pending: `CallbackList` calls every callback
    on the step where the trainer's returns False, and an evaluation (and a `best_model.zip`
    written with the interrupt handler back to Python's) would delay the stop for nothing.
    `best/` is a loadable policy folder (`callbacks.SaveBestPolicy`), and the best mean reward
    is compared within one curriculum level: the first evaluation after a level is raised
    starts the bar afresh (the evaluation env follows the curriculum, and an easier level's
    reward would otherwise keep every harder level's model out of `best/`)."""

    def __init__(self, interrupt: DeferredInterrupt, curriculum: Curriculum, *args, **kwargs):
        super().__init__(*args, callback_on_new_best=SaveBestPolicy(curriculum), **kwargs)
        self.interrupt = interrupt
        self.curriculum = curriculum
        self.bar_level = curriculum.level  # the level `best_mean_reward` was reached at

    def _on_step(self) -> bool:
        if self.interrupt.requested:
            return True  # whether to stop is `TrainingCallback`'s to say
        evaluates = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
        if evaluates and self.curriculum.level != self.bar_level:
            self.best_mean_reward = -np.inf
            self.bar_level = self.curriculum.level
        n = len(self.evaluations_timesteps)
        out = super()._on_step()
        if len(self.evaluations_timesteps) > n and self.log_path is not None:
            record_eval_level(Path(self.log_path).parent, self.num_timesteps, self.bar_level)
        return out


TRAIN_PYTHON_PATH = "--set env_kwargs.native_ik=false (or auto: compiled where the core builds)"


def resolve_native_ik(cfg: TrainConfig, python_path: str = TRAIN_PYTHON_PATH) -> TrainConfig:
    """The run's `env_kwargs.native_ik: auto` made a choice: the compiled control tick,
    physics, measurement and observation (`mahru_gym.native`) where its core loads here,
    compiled first where it is not built yet (about 2 minutes, once per cache), else the Python
    path; a note says which and why. The two solve the same equations (to rounding); the
    compiled one trains about 1.2x faster here (docs/SPEED.md). The run's `config.yaml` records
    the choice (`true` / `false`), which a resumed chunk keeps (`--set env_kwargs.native_ik=auto`
    chooses again); `true` is checked (`ConfigError` naming both remedies where the core does
    not load; `python_path` is the caller's option for the Python path), `false` passes
    unchanged."""
    from mahru_gym import native

    value = cfg.env_kwargs.get("native_ik")
    if value is True:  # a run's recorded choice (or asked for): the core must load here
        try:
            native.load()
        except native.NativeError as exc:
            raise ConfigError(
                f"env_kwargs.native_ik = true: {exc}; or train on the Python path: {python_path}"
            ) from None
    if value != NATIVE_AUTO:  # (any other value: TrainConfig's error)
        return cfg

    ok, why = native.usable()
    path = "the compiled core" if ok else "the Python path"
    print(f"note: env_kwargs.native_ik = auto: {path} ({why})", file=sys.stderr)
    return dataclasses.replace(cfg, env_kwargs={**cfg.env_kwargs, "native_ik": ok})


def chunk_seed(seed: int, num_timesteps: int) -> int:
    """The seed of a chunk that starts at step `num_timesteps` of a run seeded `seed`: the
    seed offset by the whole step count, so that no two chunks of a run share one. (It used to
    be offset by the step count modulo 1000, so a chunk resumed from a checkpoint on a multiple
    of 1000 steps, every mid-run checkpoint of the shipped configs, replayed the run's first
    episodes and exploration noise.)"""
    return int(seed) + int(num_timesteps)


def train(cfg: TrainConfig, run_dir: Path, resume: bool, progress: bool, argv: list[str]) -> Path:
    torch.set_num_threads(cfg.torch_threads)
    state = {}
    ck = run_dir / "checkpoint"
    check_output_dir(run_dir, "run folder")  # before the envs are built
    if run_dir.is_dir():
        recover_checkpoint(run_dir)  # a kill inside a checkpoint save leaves a whole one
    if resume:
        if not (ck / "model.zip").exists():
            raise MahruGymError(f"--resume {run_dir}: no checkpoint/model.zip to resume from")
        state = read_state(ck, cfg)
        check_resumed_observation(ck, cfg)
    if not resume and (run_dir / "checkpoint").exists():
        raise MahruGymError(f"run folder {run_dir} has a checkpoint: --resume it or pick another")
    if not resume and ((run_dir / "config.yaml").exists() or (run_dir / "tb").exists()):
        # a run killed before its first checkpoint: a new one there would log into its
        # TensorBoard run and append to its command.txt
        raise MahruGymError(
            f"run folder {run_dir} holds a run without a checkpoint (its config.yaml or tb/; "
            "killed before its first checkpoint?): remove it or pick another"
        )
    cfg = resolve_native_ik(cfg)  # (after the folder's checks: it may compile for 2 minutes)
    curriculum = Curriculum(cfg, **state.get("curriculum", {"level": cfg.curriculum_start}))
    for key in shadowed_env_keys(cfg):
        values = ", ".join(str(getattr(lv, key)) for lv in cfg.curriculum)
        print(
            f"note: env_kwargs.{key} = {cfg.env_kwargs[key]} applies at no curriculum level "
            f"(every level sets {key}: {values})",
            file=sys.stderr,
        )
    check_envs(cfg, curriculum)  # in this process, before any worker starts
    kwargs = env_kwargs_at_level(cfg, curriculum)
    seed = chunk_seed(cfg.seed, state.get("num_timesteps", 0))
    venv = make_vec_env(cfg, kwargs, cfg.n_envs, seed)
    eval_venv = make_vec_env(cfg, eval_env_kwargs(kwargs), 1, seed + 10_000)
    if resume:
        venv, model = load_checkpoint(cfg, ck, venv)
        model.tensorboard_log = str(run_dir / "tb")  # the run folder may have moved
        # PPO.load reseeds everything (the envs' next reset included) with the seed saved in
        # the model: a resumed chunk would replay the run's first episodes and ignore
        # `--set seed`. The config's seed, offset by the step count (`chunk_seed`), instead.
        model.seed = seed
        model.set_random_seed(seed)
        model.set_logger(resumed_logger(model.tensorboard_log, model.num_timesteps))
    else:
        venv = VecNormalize(venv, gamma=cfg.ppo.gamma)
        model = new_model(cfg, venv, run_dir)
    if cfg.ppo.mirror_loss_weight > 0:  # hooks, not saved with the model: installed on resume too
        install_mirror_loss(model, venv, cfg.env_id, kwargs, cfg.ppo.mirror_loss_weight)
    if cfg.ppo.anchor_loss_weight > 0:  # toward init_from as the run started from it
        names = env_action_names(cfg.env_id, cfg.env_kwargs)
        weight = cfg.ppo.anchor_loss_weight
        install_anchor_loss(model, venv, cfg.init_from, names, weight, run_dir, resume)
    # after the symmetry loss's and the anchor's hooks, so that their policy gradients are
    # dropped too
    install_value_warmup(model, cfg.ppo.value_warmup_steps)
    # written only now: a bad env config or a missing, unreadable or mismatched `init_from`
    # source has failed above without leaving a run folder behind
    write_run_files(run_dir, cfg, argv)
    eval_venv = VecNormalize(eval_venv, training=False, norm_reward=False)
    interrupt = DeferredInterrupt()  # entered around `learn` below
    eval_cb = InterruptibleEvalCallback(
        interrupt,
        curriculum,
        eval_venv,
        n_eval_episodes=cfg.eval_episodes,
        eval_freq=max(cfg.eval_every // cfg.n_envs, 1),
        best_model_save_path=str(run_dir / "best"),
        log_path=str(run_dir / "eval"),
        deterministic=True,
        verbose=0,
    )
    if resume:
        steps, level = model.num_timesteps, curriculum.level
        restore_eval_history(eval_cb, run_dir / "eval", cfg.eval_episodes, steps, level)
        # SB3's EvalCallback evaluates when its own call count (from 0 in each process) is a
        # multiple of `eval_freq`: counted from the run's step count instead, a resumed chunk
        # evaluates on the run's grid of `eval_every` steps (a run resumed more often than
        # that would otherwise never evaluate)
        eval_cb.n_calls = steps // cfg.n_envs
    remaining = cfg.total_timesteps - model.num_timesteps
    rollout = cfg.ppo.n_steps * cfg.n_envs
    if remaining <= 0:
        print(
            f"note: the run is at {model.num_timesteps} env steps, its total_timesteps "
            f"{cfg.total_timesteps}: nothing to train (continue with --resume {run_dir} --set "
            "total_timesteps=N)",
            file=sys.stderr,
        )
    elif remaining % rollout:
        end = model.num_timesteps + -(-remaining // rollout) * rollout
        print(
            f"note: PPO collects whole rollouts of ppo.n_steps x n_envs = {rollout} env steps: "
            f"this run ends at {end} env steps, not at total_timesteps {cfg.total_timesteps}",
            file=sys.stderr,
        )
    t0 = time.perf_counter()
    start_steps = model.num_timesteps
    # Ctrl-C while learning: a checkpoint at the next env step; while writing the final files:
    # they are finished first (training.interrupt)
    with interrupt:
        cb = TrainingCallback(cfg, run_dir, curriculum, eval_env=eval_venv, interrupt=interrupt)
        if remaining > 0:
            try:
                model.learn(
                    total_timesteps=remaining,
                    callback=CallbackList([cb, eval_cb]),
                    reset_num_timesteps=False,
                    tb_log_name=TB_LOG_NAME,
                    progress_bar=progress,
                )
            except Exception as exc:
                if not interrupt.requested:
                    raise
                # the signal ended env workers too (SIGTERM to the process group): the step
                # failed before it reached the normalizer, the model and its statistics are
                # those of the last whole step, and they are written below
                print(f"note: the env step after the signal failed ({exc})", file=sys.stderr)
        wall = time.perf_counter() - t0
        save_checkpoint(model, run_dir, curriculum)
        if interrupt.requested and model.num_timesteps < cfg.total_timesteps:
            for v in (venv, eval_venv):
                with contextlib.suppress(Exception):  # workers may have died of the signal
                    v.close()
            raise Interrupted(interrupt.signum)  # `main` prints where the run goes on
        model.save(run_dir / "model.zip")
        venv.save(str(run_dir / "vecnormalize.pkl"))
        (run_dir / "policy.json").write_text(json.dumps(policy_meta(curriculum), indent=2) + "\n")
        done = model.num_timesteps - start_steps
        summary = {
            "num_timesteps": int(model.num_timesteps),
            "steps_this_call": int(done),
            "wall_s": wall,
            "steps_per_s": done / wall if wall > 0 else 0.0,
            "curriculum_level": curriculum.level,
            "env_kwargs_final": env_kwargs_at_level(cfg, curriculum),
            # each chunk's code (git_rev.txt and versions.json hold the last chunk's)
            "git_rev": (run_dir / "git_rev.txt").read_text().strip(),
            "versions": versions(),
        }
        with (run_dir / "train_log.jsonl").open("a") as fh:
            fh.write(json.dumps(summary) + "\n")
        print(json.dumps(summary, indent=2))
    venv.close()
    eval_venv.close()
    return run_dir


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = build_parser().parse_args(argv)
    run_dir = None
    try:
        cfg, run_dir = load_config(args)
        with affinity_kept():  # pin_cpus with step_in_main pins this thread until the run ends
            train(cfg, run_dir, bool(args.resume), not args.no_progress, argv)
    except MahruGymError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except BaseException as exc:
        # Ctrl-C or SIGTERM: say where the run can go on instead of a traceback; a second
        # Ctrl-C inside a write too, where the writer's own error hides it
        signum = interrupt_signal(exc)
        if signum is None:
            raise
        print(f"\ninterrupted: {interrupted_hint(run_dir)}", file=sys.stderr)
        return 128 + signum
    return 0


def interrupted_hint(run_dir: Path | None) -> str:
    """What an interrupted run left: its last checkpoint and the command that resumes it."""
    state = None if run_dir is None else run_dir / "checkpoint" / "state.json"
    if state is None or not state.exists():
        return "no checkpoint was written yet; start the run again"
    try:
        steps = json.loads(state.read_text())["num_timesteps"]
    except (OSError, ValueError, KeyError):
        return f"the checkpoint in {state.parent} is unreadable; start the run again"
    return (
        f"the last checkpoint ({steps} env steps) is in {state.parent}; continue with "
        f"python -m training.train --resume {run_dir}"
    )


if __name__ == "__main__":
    sys.exit(main())
