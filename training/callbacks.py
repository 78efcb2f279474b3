"""SB3 callbacks: resumable checkpoints (model + normalizer + curriculum), the disturbance
curriculum, and TensorBoard logs of the reward terms, the fall rate and the pushes survived."""

from __future__ import annotations

import json
import os
import shutil
from collections import defaultdict, deque
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from mahru_gym.walking.cli import replace_folder
from training.config import TrainConfig, to_plain
from training.interrupt import DeferredInterrupt

PUSH_SETTLE_S = 3.0  # a push counts as survived if the robot stands this long after it


class Curriculum:
    """Raises the disturbance level when the success rate over the window reaches the bar."""

    def __init__(self, cfg: TrainConfig, level: int = 0, window: list | None = None) -> None:
        self.cfg = cfg
        self.level = level
        self.window: deque = deque(window or [], maxlen=cfg.curriculum_window)

    def state(self) -> dict:
        return {"level": self.level, "window": list(self.window)}

    def env_changes(self) -> dict:
        if not self.cfg.curriculum:
            return {}
        return to_plain(self.cfg.curriculum[self.level])

    def record(self, success: bool) -> bool:
        """Add an episode; True if the level was raised."""
        self.window.append(bool(success))
        full = len(self.window) == self.window.maxlen
        last = len(self.cfg.curriculum) - 1
        if full and self.level < last and np.mean(self.window) >= self.cfg.curriculum_success:
            self.level += 1
            self.window.clear()
            return True
        return False


def _swap_dirs(dst: Path) -> tuple[Path, Path]:
    """The folders `write_whole_folder` writes `dst` into and moves the previous one to."""
    return dst.with_name(dst.name + ".new"), dst.with_name(dst.name + ".old")


def write_whole_folder(dst: Path, fill) -> None:
    """`dst` written as one folder: `fill(new)` writes its files into `DST.new/` (the leftovers
    of a killed write removed first), which is then swapped in (`replace_folder`), so a kill at
    any point leaves the previous folder or the new one, never a mix of both."""
    new, old = _swap_dirs(dst)
    for d in (new, old):
        if d.exists():
            shutil.rmtree(d)
    new.mkdir(parents=True)
    fill(new)
    replace_folder(new, dst, old)


def _checkpoint_dirs(run_dir: Path) -> tuple[Path, Path, Path]:
    """The checkpoint folder, the one being written and the one being replaced."""
    ck = run_dir / "checkpoint"
    return (ck, *_swap_dirs(ck))


def save_checkpoint(model, run_dir: Path, curriculum: Curriculum) -> None:
    """Model, normalizer and curriculum state, swapped in as one folder: they are written into
    `checkpoint.new/` (`state.json` last), the old `checkpoint/` is renamed away and the new one
    renamed into its place, so a kill at any point leaves one complete checkpoint, the previous
    or the new one, never a mix of both or an empty folder (`recover_checkpoint` tidies up)."""

    def fill(new: Path) -> None:
        model.save(new / "model.zip")
        model.get_vec_normalize_env().save(str(new / "vecnormalize.pkl"))
        (new / "policy.json").write_text(json.dumps(policy_meta(curriculum), indent=2) + "\n")
        state = {"num_timesteps": int(model.num_timesteps), "curriculum": curriculum.state()}
        (new / "state.json").write_text(json.dumps(state))

    write_whole_folder(run_dir / "checkpoint", fill)


def recover_checkpoint(run_dir: Path) -> None:
    """After a kill inside `save_checkpoint`: the complete checkpoint back at `checkpoint/` (the
    new one if the kill came between the two renames) and the leftovers removed."""
    ck, new, old = _checkpoint_dirs(run_dir)
    if not ck.exists():
        if old.exists() and (new / "state.json").exists():  # between the renames: new is whole
            os.replace(new, ck)
        elif old.exists():
            os.replace(old, ck)
    for d in (new, old):
        if d.exists():
            shutil.rmtree(d)


BEST_FILE = "best.json"  # in `best/`: the evaluation that saved it (steps, mean reward, level)


class SaveBestPolicy(BaseCallback):
    """`EvalCallback`'s `callback_on_new_best`: `best/` as a loadable policy folder
    (`mahru_gym.policies.load_policy("RUN/best")`): the `best_model.zip` EvalCallback has just
    saved, with `model.zip` (a copy), the training normalizer of that moment
    (`vecnormalize.pkl`), `policy.json` at the current curriculum level and `best.json` (the
    evaluation's step count, mean reward and level), written as one folder
    (`write_whole_folder`: a kill leaves the previous or the new best, never a mix of one
    evaluation's model and another's normalizer)."""

    def __init__(self, curriculum: Curriculum) -> None:
        super().__init__()
        self.curriculum = curriculum

    def _on_step(self) -> bool:
        parent = self.parent
        best = Path(parent.best_model_save_path)

        def fill(new: Path) -> None:
            for name in ("best_model.zip", "model.zip"):
                shutil.copyfile(best / "best_model.zip", new / name)
            self.model.get_vec_normalize_env().save(str(new / "vecnormalize.pkl"))
            meta = policy_meta(self.curriculum)
            (new / "policy.json").write_text(json.dumps(meta, indent=2) + "\n")
            record = {
                "num_timesteps": int(self.num_timesteps),
                "mean_reward": float(parent.best_mean_reward),
                "curriculum_level": self.curriculum.level,
            }
            (new / BEST_FILE).write_text(json.dumps(record) + "\n")

        write_whole_folder(best, fill)
        return True


LEVELS_FILE = "levels.jsonl"  # in `eval/`: each evaluation's step count and curriculum level


def record_eval_level(log_dir: Path, num_timesteps: int, level: int) -> None:
    """Append one evaluation's step count and curriculum level to `log_dir/levels.jsonl` (the
    bar `best/` must beat after a resume is the best mean reward at the run's level)."""
    log_dir.mkdir(parents=True, exist_ok=True)
    with (log_dir / LEVELS_FILE).open("a") as f:
        f.write(json.dumps({"num_timesteps": int(num_timesteps), "level": int(level)}) + "\n")


def eval_levels(log_dir: Path) -> dict[int, int] | None:
    """Step count -> curriculum level of a run's evaluations (`record_eval_level`), the last
    record of a step count winning (a resumed chunk evaluates a lost step count again); None
    without the file (a run from before it) or for an unreadable one."""
    f = log_dir / LEVELS_FILE
    if not f.exists():
        return None
    try:
        rows = [json.loads(line) for line in f.read_text().splitlines() if line.strip()]
        return {int(r["num_timesteps"]): int(r["level"]) for r in rows}
    except (ValueError, KeyError, TypeError):
        return None


def policy_meta(curriculum: Curriculum) -> dict:
    """What `mahru_gym.policies.load_policy` needs: the env at the current curriculum level (and
    `"stabilized": true` for a residual trained on top of the classic stabilizer, `"latched"` /
    `"latched_sagittal": true` for one trained with the leans of `policies.latch`, `"gated": true`
    for one trained behind the disturbance gate)."""
    from mahru_gym.policies.loading import RULE_FLAGS, policy_env_kwargs

    cfg = curriculum.cfg
    meta = {
        "env_id": cfg.env_id,
        "env_kwargs": policy_env_kwargs({**cfg.env_kwargs, **curriculum.env_changes()}),
        "curriculum_level": curriculum.level,
    }

    for flag in RULE_FLAGS:
        if getattr(cfg, flag):
            meta[flag] = True
    return meta


class TrainingCallback(BaseCallback):
    """Per-step bookkeeping: reward terms, falls, pushes survived, curriculum, checkpoints."""

    def __init__(
        self,
        cfg: TrainConfig,
        run_dir: Path,
        curriculum: Curriculum,
        eval_env=None,
        interrupt: DeferredInterrupt | None = None,
    ) -> None:
        super().__init__()
        self.cfg, self.run_dir, self.curriculum = cfg, run_dir, curriculum
        self.eval_env = eval_env  # the evaluation's env follows the curriculum too
        self.interrupt = interrupt  # a Ctrl-C ends `learn` after the step it came in
        self._episode_level: list[int] = []  # per env: the level its episode started at
        self.terms: dict[str, list] = defaultdict(list)
        self.episodes = self.falls = 0
        self.pushes: dict[int, list] = defaultdict(list)  # env -> [(end time, impulse)]
        self.survived: list[float] = []
        self.lost: list[float] = []
        self._next_ck = None

    def _on_training_start(self) -> None:
        self._next_ck = (
            self.num_timesteps // self.cfg.checkpoint_every + 1
        ) * self.cfg.checkpoint_every
        # the envs were built (and reset) at the current level
        self._episode_level = [self.curriculum.level] * self.training_env.num_envs
        self._apply_level()

    def _apply_level(self) -> None:
        changes = self.curriculum.env_changes()
        if changes:
            self.training_env.env_method("set_config", **changes)
            if self.eval_env is not None:
                self.eval_env.env_method("set_config", **changes)
        # each env's time limit, for the pushes whose settling window it leaves room for
        self._episode_s = [c.episode_s for c in self.training_env.get_attr("config")]
        self.logger.record("curriculum/level", self.curriculum.level)

    def _on_step(self) -> bool:
        # the level whose config the envs that ended now were reset with (a new level applies
        # from the next reset, its random pushes from the next one drawn: the vector env has
        # already started their next episodes)
        level_now = self.curriculum.level
        for k, info in enumerate(self.locals["infos"]):
            for name, v in info.get("reward_terms", {}).items():
                self.terms[name].append(v)
            t = info.get("sim_time", 0.0)
            # the push of this step, and those of the closed gate's steps that
            # `gate_open_only` (policies.gate.OpenGateEnv) took inside it
            for push in [*info.get("pushes_passed", ()), info.get("push")]:
                if push is None:
                    continue
                end = push["start_s"] + push["duration_s"]
                # a push counts only where the episode's time limit leaves its whole settling
                # window (decided before its outcome): one near the limit would count when the
                # robot falls but never when it stands (the survival rate read low)
                fits = end + PUSH_SETTLE_S <= self._episode_s[k] + 1e-9
                if fits and not any(abs(e - end) < 1e-9 for e, _ in self.pushes[k]):
                    self.pushes[k].append((end, push["impulse_ns"]))
            done = bool(self.locals["dones"][k])
            failed = done and info.get("failure") is not None
            keep = []
            for end, imp in self.pushes[k]:
                if t >= end + PUSH_SETTLE_S:
                    self.survived.append(imp)
                elif failed:
                    self.lost.append(imp)
                elif not done:
                    keep.append((end, imp))
            self.pushes[k] = keep
            if done:
                self.episodes += 1
                self.falls += failed
                started, self._episode_level[k] = self._episode_level[k], level_now
                # calm episodes (no disturbance) say nothing about the level, nor do episodes
                # that started at an earlier one (in progress when the level rose): not counted
                counted = not info.get("calm", False) and started == self.curriculum.level
                if counted and self.curriculum.record(not failed):
                    self._apply_level()
        # a Ctrl-C ends `learn` here, unless the run is at its step count already: then the
        # rollout's update still runs, and the run ends as a finished one
        stop = self.interrupt is not None and self.interrupt.requested
        return not stop or self.num_timesteps >= self.cfg.total_timesteps

    def _on_rollout_start(self) -> None:
        # checkpoints between an update and the next rollout: the saved weights have learnt from
        # every step the saved step count holds (one saved inside a rollout counted its steps,
        # whose update a resume never ran)
        if self.num_timesteps >= self._next_ck:
            save_checkpoint(self.model, self.run_dir, self.curriculum)
            while self._next_ck <= self.num_timesteps:
                self._next_ck += self.cfg.checkpoint_every

    def _on_rollout_end(self) -> None:
        for name, vals in self.terms.items():
            self.logger.record(f"reward_terms/{name}", float(np.mean(vals)))
        if self.episodes:
            self.logger.record("episodes/fall_rate", self.falls / self.episodes)
            self.logger.record("episodes/count", self.episodes)
        if self.survived:
            self.logger.record("pushes/survived_impulse_mean_ns", float(np.mean(self.survived)))
            self.logger.record("pushes/survived_impulse_max_ns", float(np.max(self.survived)))
        if self.survived or self.lost:
            n = len(self.survived) + len(self.lost)
            self.logger.record("pushes/survival_rate", len(self.survived) / n)
        self.logger.record("curriculum/level", self.curriculum.level)
        if self.curriculum.window:  # what the curriculum decides on (since the last level)
            self.logger.record("curriculum/success_rate", float(np.mean(self.curriculum.window)))
        self.terms.clear()
        self.episodes = self.falls = 0
        self.survived, self.lost = [], []
