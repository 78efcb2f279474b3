"""Distil a push-triggered lean or step timing into a residual policy (teacher-student, DAgger).

    python -m training.distill --from robust_v1 --run-dir runs/lean [--iterations 3]
        [--steps 40000] [--lean-rad 0.2] [--torso-scale 0.25] [--full-ns 10] [--epochs 10]
        [--n-envs 8] [--seed 0]
    python -m training.distill --teach timing --from lean --run-dir runs/timing [--rate-gain 0.5]
        [--timing-weight 4] [--iterations 6] ...
    python -m training.distill --teach lean+timing --from lean --run-dir runs/both
        [--lean-rad 0.3 --torso-scale 0.4] [--rate-gain 0.5] ...

(`lean` is `--iterations 6 --seed 1`.) Why: a scripted lean toward the push, started at the
first policy step that sees it, adds 9-15 % to a saved policy's weakest-phase pushes
(`benchmarks/torso_lever.py --policy NAME`), and 3-10 % when started 0.12 s late (`--delay`);
but PPO fine-tunings given the torso residual did not find it (docs/EXPERIMENTS.md). The lean
needs to know that a push came, which a policy can only infer from its sensors; so it is
taught by a teacher that knows.

With `--teach lean` (the default) the **teacher** is the source policy (a saved policy without the
torso residual, acting on the observation without the two new previous-action entries) plus that
scripted lean, from privileged information: from the first policy step whose `info["push"]` shows a
push in force (its direction d in the heading frame, its impulse J), the torso action follows
`policies.lean.LeanProfile` (`torso_lever.py`'s: a half-cosine rise over 0.1 s, a 1 s hold, a
half-cosine return over 0.6 s) to pitch = A cos d, roll = -A sin d (leaning toward the push:
forward, or to the pushed side), A = `lean_rad` min(1, J / `full_ns`). The **student** is the
source's network grown by the two torso actions (`init_from`'s growth: it starts as the source with
the lean at 0) and its normalizer grown likewise (then frozen); it sees only the observation. It
learns the teacher's action by regression of its mean action (the deterministic action; only the
policy network and the action head are fitted, the value network and the log std stay the source's),
squared error with the two lean dims weighted `lean_weight`, each sample also mirrored by the env's
left-right maps (`envs.mirror`). The states come first from the teacher acting (round 0), then from
the student acting with the teacher labelling (DAgger: Ross, Gordon & Bagnell 2011; a privileged
teacher as in Lee et al. 2020, "Learning quadrupedal locomotion over challenging terrain"),
`--iterations` rounds more, each round's `--steps` env steps (all envs together, rounded down to a
multiple of `--n-envs`) added to the earlier ones.

The env is the source's (`env_kwargs` of its `policy.json`: its pushes, bumps, randomization and
noise) with `torso_residual` on.

With `--teach timing` the source must have the timing residual (`lean` has every residual) and
the student is the source's own network and normalizer, in the source's env unchanged; the
teacher is the source acting on the whole observation with its `gait_rate` action replaced, for
the rest of the single support in which a push is first seen in force, by the rule of
`policies.step_timing` (rate `1 + rate_gain h`, h = clip(cos d + s sin d), faster when the push
drives the robot toward the swinging foot's side or forward, slower toward the stance side or
backward, blended with the source's own by |h|; `benchmarks/timing_rule.py` measures it). The
regression weights that action `timing_weight`; every other label is the source's own action,
so the student is held to the source where the rule does not act. The log's
`timing_rms_error_acting` / `_not` and `rule_acting` are the lean's columns for the rate.

A source that has the torso residual already (`lean`) is taught the lean again, at `--lean-rad`
in an env with `torso_scale_rad` = `--torso-scale` (default and least the source's own): the
student is the source's own network and normalizer, in the source's env with that scale; the
teacher is the source acting on the whole observation (its torso previous-action entries turned
into its own units), its torso actions replaced by the lean while the profile acts and kept,
as the same angles in the new scale, otherwise (`--lean-axes roll`: only the roll is taught,
the pitch stays the source's own; `--lean-pushes lateral`: only pushes within 60 degrees of
sideways start the lean, the others keep the source's own labels; `--lean-mode add`: the lean is
added to the source's own torso action instead of replacing it). `--teach lean+timing` gives
both teachers' labels at once (the lean's torso actions, the rule's gait rate; each action's
weight and log columns as above).

With `--teach latch` the teacher reads nothing privileged: it is the source (with the torso
residual) plus the sideways lean of `policies.latch` (`LatchedLeanPolicy`, `LeanLatch`'s
defaults: triggered by the observed lateral CoM velocity error), its roll added to the source's
own; the student is the source's own network and normalizer in the source's env, every other
label the source's own action (the roll's weight `--lean-weight`).

The run folder is an ordinary one (`model.zip`, `vecnormalize.pkl`, `policy.json`, `config.yaml`,
`command.txt`, `versions.json`, `git_rev.txt`, and `distill_log.jsonl` with one line per round), so
`training.evaluate --policy RUN` evaluates it, `load_policy(RUN)` loads it and `training.train
--config RUN/config.yaml --run-dir NEW --set init_from=RUN` fine-tunes it with PPO (its
`config.yaml` names the source in `init_from`, the network the student grew from: without `--set
init_from=RUN` that command would start from the source again).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.vec_env import VecNormalize

if __name__ == "__main__":  # the command: MuJoCo's import refusing MUJOCO_GL is bad input
    from mahru_gym.errors import exit_on_bad_mujoco_gl

    exit_on_bad_mujoco_gl()

import mahru_gym  # noqa: F401  (registers the ids)
from mahru_gym.config import load_yaml
from mahru_gym.envs.config import make_env_config
from mahru_gym.errors import ConfigError, MahruGymError
from mahru_gym.policies import load_policy
from mahru_gym.policies.lean import LeanProfile, LeanTeacher
from mahru_gym.policies.loading import (
    policy_env_kwargs,
    policy_folder,
    read_meta,
    run_folder_of,
)
from mahru_gym.policies.step_timing import PushTiming
from mahru_gym.walking.cli import check_output_dir, folder_arg
from training.config import NATIVE_AUTO, TrainConfig, train_config_from_mapping
from training.interrupt import DeferredInterrupt, interrupt_signal
from training.mirror_loss import env_mirror_maps
from training.sources import env_action_names
from training.train import make_vec_env, new_model, resolve_native_ik, write_run_files


class TimingTeacher:
    """The privileged step timing of `n` envs: the source's actions with the `gait_rate` action
    (column `index`) set by the rule of `policies.step_timing` (`PushTiming`, gain `rate_gain`,
    in the env's `timing_scale`) for the rest of the single support in which a push is first
    seen in force (`info["push"]`; a push still in force when a double support ends counts from
    there). Call `label(base, dt)` for the coming step, then `observe(infos, dones)` with what
    that step returned; an ended episode forgets its push."""

    def __init__(self, n: int, index: int, rate_gain: float, timing_scale: float) -> None:
        self.index = index
        self.rules = [PushTiming(rate_gain, timing_scale) for _ in range(n)]

    def observe(self, infos, dones) -> None:
        for rule, info, done in zip(self.rules, infos, dones, strict=True):
            if done:
                rule.reset()
            else:
                rule.observe(int(info.get("support", 0)), info.get("push"))

    @staticmethod
    def source_obs(obs: np.ndarray) -> np.ndarray:
        return obs

    def label(self, base: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The teacher's actions (n, the source's) and where the rule acts (|h| > 0.05)."""
        out = np.array(base, dtype=np.float32)
        on = np.zeros(len(self.rules), dtype=bool)
        for i, rule in enumerate(self.rules):
            if rule.acting:
                out[i, self.index] = rule.action(float(out[i, self.index]))
                on[i] = abs(rule.urgency) > 0.05
        return out, on


class LeanAndTimingTeacher:
    """`LeanTeacher`'s torso labels and `TimingTeacher`'s gait-rate label at once (`--teach
    lean+timing`): the lean's label, its gait-rate action then set by the timing rule; where
    each part is taught, one column each (lean, timing)."""

    def __init__(self, lean: LeanTeacher, timing: TimingTeacher) -> None:
        self.lean, self.timing = lean, timing

    def observe(self, infos, dones) -> None:
        self.lean.observe(infos, dones)
        self.timing.observe(infos, dones)

    def source_obs(self, obs: np.ndarray) -> np.ndarray:
        return self.lean.source_obs(obs)

    def label(self, base: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        label, on_lean = self.lean.label(base, dt)
        label, on_timing = self.timing.label(label, dt)
        return label, np.stack([on_lean, on_timing], axis=1)


class LatchTeacher:
    """`policies.latch`'s sensed sideways lean on top of the source, for `n` envs (`--teach
    latch`): nothing privileged, one `LatchRule` per env fed with that env's observation at
    each step (`see`, before `label`), the roll added to the source's own torso roll action and
    clipped, as `LatchedLeanPolicy` acts. Where the lean is taught: |lean| > 0.05 in action
    units."""

    def __init__(self, n: int, layout, latch, dt: float, roll_index: int, scale_rad: float):
        from mahru_gym.policies.latch import LatchRule

        self.rules = [LatchRule(layout, latch, dt) for _ in range(n)]
        self.roll, self.scale = roll_index, float(scale_rad)
        self._lean = np.zeros(n)

    def observe(self, infos, dones) -> None:
        for rule, done in zip(self.rules, dones, strict=True):
            if done:
                rule.reset()

    def see(self, obs: np.ndarray) -> None:
        """Advance each env's rule on its observation of the coming step."""
        for i, (rule, o) in enumerate(zip(self.rules, obs, strict=True)):
            self._lean[i] = rule.lean_rad(np.asarray(o, np.float64)) / self.scale

    @staticmethod
    def source_obs(obs: np.ndarray) -> np.ndarray:
        return obs

    def label(self, base: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        out = np.array(base, dtype=np.float64)
        out[:, self.roll] = np.clip(out[:, self.roll] + self._lean, -1.0, 1.0)
        return out.astype(np.float32), np.abs(self._lean) > 0.05


def source_torso_scale(source: str) -> float | None:
    """The `torso_scale_rad` of a saved policy's env, None if it has no torso residual."""
    env = make_env_config(**read_meta(policy_folder(source))["env_kwargs"])
    return env.torso_scale_rad if env.torso_residual else None


def student_config(
    source: str, torso_scale_rad: float, n_envs: int, seed: int, teach: str = "lean"
) -> TrainConfig:
    """The source's resolved training config, its env at the source's final level with the
    torso residual on at `torso_scale_rad` (`teach` "lean"; a source with the torso residual
    keeps its network, one without grows) or as it is (`teach` "timing": it must have the
    timing residual), and `init_from` the source (how the student network is grown, or
    copied)."""
    folder = policy_folder(source)
    meta = read_meta(folder)
    run = run_folder_of(folder)  # a run's checkpoint/ or best/: its config is above it
    if not (run / "config.yaml").is_file():
        raise ConfigError(
            f"--from {source}: no config.yaml (the resolved training config) beside it in {run}"
        )
    if "timing" in teach and not meta["env_kwargs"].get("timing_residual"):
        raise ConfigError(
            f"--from {source}: --teach {teach} needs a source with the timing residual "
            "(timing_residual: true in its policy.json env_kwargs)"
        )
    if meta.get("mirrored") or meta.get("stabilized"):
        raise ConfigError(f"--from {source}: a mirror-averaged or stabilized policy; give its run")
    try:  # one line naming the file: not YAML, not a mapping, empty, not UTF-8
        data = load_yaml(run / "config.yaml", allow_empty=False)
    except ConfigError as exc:
        raise ConfigError(f"--from {source}: {exc}") from None
    from mahru_gym.policies.latch import LATCHES

    # (`is True`: another value is refused by name below, as a bad key of the config)
    trained_latched = [x.flag for x in LATCHES if data.get(x.flag) is True]
    if trained_latched:  # its network acts with the rules; the student would be taught without
        raise ConfigError(
            f"--from {source}: trained with the leans of policies.latch in the loop "
            f"({', '.join(trained_latched)}: true in its config.yaml); distill from a run "
            "trained without them"
        )
    if data.get("gated") is True:  # its network acts behind the gate; it would gate the student
        raise ConfigError(
            f"--from {source}: trained behind the disturbance gate (gated: true in its "
            "config.yaml); distill from a run trained without it"
        )
    data["env_id"] = meta["env_id"]
    data["env_kwargs"] = dict(meta["env_kwargs"])
    if "lean" in teach:
        data["env_kwargs"].update(torso_residual=True, torso_scale_rad=torso_scale_rad)
    data.update(
        init_from=str(source),
        init_log_std=None,
        curriculum_start=meta.get("curriculum_level", 0),  # an integer (read_meta checks it)
        n_envs=n_envs,
        seed=seed,
    )
    try:
        return train_config_from_mapping(data)
    except ConfigError as exc:  # its level is policy.json's, every other key config.yaml's
        what = str(exc)
        if what.startswith("curriculum_start"):  # the source's policy.json curriculum_level
            where = folder / "policy.json"
            what = "curriculum_level" + what.removeprefix("curriculum_start")
        else:  # its keys, with the env of policy.json and the --torso-scale given
            where = f"{run / 'config.yaml'} (with {folder / 'policy.json'}'s env)"
        raise ConfigError(f"--from {source}: {where}: {what}") from None


def mean_action(policy, obs: torch.Tensor) -> torch.Tensor:
    return policy.get_distribution(obs).distribution.mean


def collect(venv, norm, teacher_policy, teacher, model, steps: int, student_acts: bool, dt: float):
    """`steps` env steps (all envs together): normalized observations, the teacher's actions,
    where the teacher's rule acted, and how many episodes ended / ended in a failure."""
    n = venv.num_envs
    obs = venv.reset()
    teacher.observe([{"sim_time": 0.0}] * n, [True] * n)
    xs, ys, ons = [], [], []
    ended = failed = 0
    for _ in range(max(steps // n, 1)):
        if hasattr(teacher, "see"):  # a teacher whose rule reads the observation (LatchTeacher)
            teacher.see(obs)
        base, _ = teacher_policy.predict(teacher.source_obs(obs))  # deterministic
        label, on = teacher.label(base, dt)  # float32
        ons.append(on)
        x = norm.normalize_obs(obs).astype(np.float32)
        if student_acts:
            with torch.no_grad():
                act = mean_action(model.policy, torch.as_tensor(x)).numpy()
        else:
            act = label
        xs.append(x)
        ys.append(label)
        obs, _, dones, infos = venv.step(np.clip(act, -1.0, 1.0))
        teacher.observe(infos, dones)
        for info, done in zip(infos, dones, strict=True):
            if done:
                ended += 1
                failed += info.get("failure") is not None
    return np.concatenate(xs), np.concatenate(ys), np.concatenate(ons), ended, failed


def mirrored_normalized(x: np.ndarray, mirror, norm: VecNormalize) -> np.ndarray:
    """The mirror of normalized observations `x` (batch, d) in raw units (as the symmetry
    loss takes it)."""
    std = np.sqrt(norm.obs_rms.var + norm.epsilon)
    raw = x * std + norm.obs_rms.mean
    return np.clip((mirror(raw) - norm.obs_rms.mean) / std, -norm.clip_obs, norm.clip_obs).astype(
        np.float32
    )


def fit(model, x: np.ndarray, y: np.ndarray, weights: np.ndarray, epochs: int, seed: int):
    """Regress the policy's mean action on (x, y), weighted squared error per action dim;
    returns the last epoch's mean loss."""
    policy = model.policy
    opt = torch.optim.Adam(
        list(policy.features_extractor.parameters())
        + list(policy.mlp_extractor.policy_net.parameters())
        + list(policy.action_net.parameters()),
        lr=3e-4,
    )
    gen = torch.Generator().manual_seed(seed)
    xt, yt, wt = torch.as_tensor(x), torch.as_tensor(y), torch.as_tensor(weights)
    batch = 1024
    loss_sum = 0.0
    for _ in range(epochs):
        perm = torch.randperm(len(xt), generator=gen)
        loss_sum, nb = 0.0, 0
        for k in range(0, len(xt), batch):
            idx = perm[k : k + batch]
            loss = torch.mean(wt * (mean_action(policy, xt[idx]) - yt[idx]) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
            loss_sum, nb = loss_sum + loss.item(), nb + 1
        loss_sum /= max(nb, 1)
    return loss_sum


def taught_error(model, x: np.ndarray, y: np.ndarray, on: np.ndarray, dims, what: str) -> dict:
    """The student's taught action dims `dims` against the teacher's on data it was not fitted
    to: RMS error [action units] where the teacher's rule acts (`on`) and where it does not
    (None: no such sample), keys named by `what` ("lean": `lean_rms_error_leaning`, ...)."""
    with torch.no_grad():
        mu = mean_action(model.policy, torch.as_tensor(x)).numpy()[:, dims]
    err = (np.clip(mu, -1, 1) - y[:, dims]) ** 2
    rms = lambda m: float(np.sqrt(err[m].mean())) if m.any() else None  # noqa: E731
    acting, share = ("leaning", "leaning") if what == "lean" else ("acting", "rule_acting")
    return {
        f"{what}_rms_error_{acting}": rms(on),
        f"{what}_rms_error_not": rms(~on),
        share: float(on.mean()),
    }


def distill(args, argv: list[str]) -> Path:
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)
    run_dir = args.run_dir
    check_output_dir(run_dir, "run folder")
    used = [n for n in ("model.zip", "checkpoint", "policy.json") if (run_dir / n).exists()]
    if used:
        raise MahruGymError(f"run folder {run_dir} has a {used[0]} already: pick another")
    teacher_policy = load_policy(args.source)
    from mahru_gym.policies.gate import GatedPolicy
    from mahru_gym.policies.latch import LATCHES, LatchedLeanPolicy, unlatched

    if isinstance(teacher_policy, GatedPolicy):  # e.g. the shipped `default` (v7)
        print(
            f"--from {args.source}: a gated policy (policy.json: gated: true); the source acts "
            "without the disturbance gate of policies.gate",
            file=sys.stderr,
        )
        teacher_policy = teacher_policy.policy
    if isinstance(teacher_policy, LatchedLeanPolicy):  # e.g. the shipped `lean` (v4, v5)
        flags = ", ".join(x.flag for x in LATCHES if x.axis in teacher_policy.latch_axes)
        print(
            f"--from {args.source}: a latched policy (policy.json: {flags}: true); the source "
            "is its network, without the sensed leans of policies.latch (--teach latch adds "
            "the sideways one)",
            file=sys.stderr,
        )
        teacher_policy = unlatched(teacher_policy)
    cfg = student_config(args.source, args.torso_scale, args.n_envs, args.seed, args.teach)
    native = {"auto": NATIVE_AUTO, "true": True, "false": False}[args.native_ik]
    cfg = resolve_native_ik(
        dataclasses.replace(cfg, env_kwargs={**cfg.env_kwargs, "native_ik": native}),
        "--native-ik false (or auto: compiled where the core builds)",
    )
    venv = VecNormalize(
        make_vec_env(cfg, cfg.env_kwargs, cfg.n_envs, cfg.seed),
        training=False,
        gamma=cfg.ppo.gamma,  # the source's reward statistics are copied and saved (fine-tuning)
    )
    try:
        model = new_model(cfg, venv, run_dir)  # the grown network and normalizer
        obs_mirror, act_mirror = env_mirror_maps(cfg.env_id, cfg.env_kwargs)
        dt = 1.0 / float(cfg.env_kwargs.get("policy_hz", 50.0))
        n_act = model.action_space.shape[0]
        weights = np.ones(n_act, np.float32)
        teachers, parts = [], []  # parts: (what, taught dims, column of `on`)
        if "lean" in args.teach:
            profile = LeanProfile(lean_rad=args.lean_rad, full_ns=args.full_ns)
            roll_only = args.lean_axes == "roll"
            teachers.append(
                LeanTeacher(
                    venv.num_envs,
                    profile,
                    args.torso_scale,
                    args.source_torso_scale,
                    roll_only,
                    lateral_only=args.lean_pushes == "lateral",
                    additive=args.lean_mode == "add",
                )
            )
            weights[-2:] = args.lean_weight
            parts.append(("lean", [n_act - 2, n_act - 1], len(parts)))
        if "timing" in args.teach:
            names = env_action_names(cfg.env_id, cfg.env_kwargs)
            scale = float(venv.get_attr("config", [0])[0].timing_scale)
            if not args.rate_gain <= scale:  # the action's range: rates 1 - scale to 1 + scale
                raise ConfigError(
                    f"--rate-gain = {args.rate_gain}: above the source's timing_scale {scale} "
                    "(its gait-rate action reaches rates 1 - timing_scale to 1 + timing_scale)"
                )
            idx = names.index("gait_rate")
            teachers.append(TimingTeacher(venv.num_envs, idx, args.rate_gain, scale))
            weights[idx] = args.timing_weight
            parts.append(("timing", [idx], len(parts)))
        if args.teach == "latch":
            from mahru_gym.policies.latch import LATERAL

            layout = venv.get_attr("observation_layout", [0])[0]
            roll = list(layout.action_names).index("torso_roll")  # `main` checked the source
            scale = float(venv.get_attr("config", [0])[0].torso_scale_rad)  # the source's env
            teachers.append(LatchTeacher(venv.num_envs, layout, LATERAL, dt, roll, scale))
            weights[roll] = args.lean_weight
            parts.append(("lean", [roll], len(parts)))
        teacher = teachers[0] if len(teachers) == 1 else LeanAndTimingTeacher(*teachers)
        run_dir.mkdir(parents=True, exist_ok=True)
        xs, ys, log = [], [], []
        for it in range(args.iterations + 1):
            t0 = time.perf_counter()
            x, y, on, ended, failed = collect(
                venv.venv, venv, teacher_policy, teacher, model, args.steps, it > 0, dt
            )
            row = {
                "iteration": it,
                "acting": "student" if it else "teacher",
                "steps": len(x),
                "episodes_ended": ended,
                "episodes_failed": failed,
                "collect_s": time.perf_counter() - t0,
            }
            if it:  # before fitting to this iteration's data
                for what, dims, col in parts:
                    mask = on[:, col] if on.ndim == 2 else on
                    row.update(taught_error(model, x, y, mask, dims, what))
            xs += [x, mirrored_normalized(x, obs_mirror, venv)]
            ys += [y, act_mirror(y).astype(np.float32)]
            t1 = time.perf_counter()
            row["loss"] = fit(
                model, np.concatenate(xs), np.concatenate(ys), weights, args.epochs, args.seed + it
            )
            row["fit_s"] = time.perf_counter() - t1
            log.append(row)
            print(json.dumps(row), flush=True)
    finally:
        venv.close()
    # the rounds are done: the student's files are written whole, and a Ctrl-C meanwhile lets
    # the run end as a finished one (exit 0, the student printed)
    with DeferredInterrupt():
        model.save(run_dir / "model.zip")
        venv.save(str(run_dir / "vecnormalize.pkl"))
        meta = {
            "env_id": cfg.env_id,
            "env_kwargs": policy_env_kwargs(cfg.env_kwargs),
            "curriculum_level": cfg.curriculum_start,
        }
        (run_dir / "policy.json").write_text(json.dumps(meta, indent=2) + "\n")
        write_run_files(run_dir, cfg, argv, program="training.distill")
        with (run_dir / "distill_log.jsonl").open("a") as fh:
            for row in log:
                fh.write(json.dumps(row) + "\n")
    return run_dir


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m training.distill", description=__doc__.split("\n")[0]
    )
    p.add_argument("--from", dest="source", required=True, help="saved policy (name or folder)")
    p.add_argument("--run-dir", type=folder_arg, required=True, help="the student's run folder")
    p.add_argument(
        "--iterations", type=int, default=3, help="DAgger iterations after the teacher's"
    )
    p.add_argument("--steps", type=int, default=40000, help="env steps collected per iteration")
    p.add_argument("--lean-rad", type=float, default=0.2, help="the teacher's largest lean [rad]")
    p.add_argument("--full-ns", type=float, default=10.0, help="impulse of the full lean [N s]")
    p.add_argument(
        "--torso-scale",
        type=float,
        help="torso_scale_rad of the env (default: a torso source's own, else 0.25)",
    )
    p.add_argument("--lean-weight", type=float, default=4.0, help="loss weight of the lean dims")
    p.add_argument(
        "--lean-axes",
        choices=("both", "roll"),
        default="both",
        help="roll: teach only the roll (the pitch stays the source's own)",
    )
    p.add_argument(
        "--lean-pushes",
        choices=("all", "lateral"),
        default="all",
        help="lateral: only pushes within 60 deg of sideways start the lean (others: own labels)",
    )
    p.add_argument(
        "--lean-mode",
        choices=("replace", "add"),
        default="replace",
        help="add: the lean is added to the source's own torso action (a torso source)",
    )
    p.add_argument(
        "--teach",
        choices=("lean", "timing", "lean+timing", "latch"),
        default="lean",
        help="lean: teach the lean (a source without the torso residual grows by it, one with it "
        "keeps its network); timing: teach the source (with the timing residual) the step timing "
        "of policies.step_timing; lean+timing: both at once; latch: the sensed sideways lean of "
        "policies.latch (a source with the torso residual)",
    )
    p.add_argument(
        "--rate-gain", type=float, default=0.5, help="--teach timing: the rule's rate 1 +- gain"
    )
    p.add_argument(
        "--timing-weight", type=float, default=4.0, help="--teach timing: loss weight of gait_rate"
    )
    p.add_argument("--epochs", type=int, default=10, help="passes over the data per iteration")
    p.add_argument("--n-envs", type=int, default=8, help="envs (the source's vec_env kind)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--native-ik",
        choices=("auto", "true", "false"),
        default="auto",
        help="the student's env compiled (mahru_gym.native) or Python; auto: compiled where "
        "the core loads or builds (the run's config.yaml records the choice)",
    )
    return p


#: the options of the scripted lean (`--teach lean`, `lean+timing`), not of `--teach latch`
LEAN_OPTIONS = {
    "--lean-rad": "lean_rad",
    "--full-ns": "full_ns",
    "--torso-scale": "torso_scale",
    "--lean-axes": "lean_axes",
    "--lean-pushes": "lean_pushes",
    "--lean-mode": "lean_mode",
}

#: the options of the step-timing rule (`--teach timing`, `lean+timing`)
TIMING_OPTIONS = {"--rate-gain": "rate_gain", "--timing-weight": "timing_weight"}

CHECKS = {  # option: (attribute, low, high, unit); inclusive
    "--iterations": ("iterations", 0, 20, ""),
    "--steps": ("steps", 1, 10_000_000, "env steps"),
    "--lean-rad": ("lean_rad", 0.0, 0.4, "rad"),
    "--full-ns": ("full_ns", 1e-3, 1000.0, "N s"),
    "--torso-scale": ("torso_scale", 1e-3, 0.4, "rad"),
    "--lean-weight": ("lean_weight", 0.0, 1000.0, ""),
    "--rate-gain": ("rate_gain", 1e-3, 0.9, ""),
    "--timing-weight": ("timing_weight", 0.0, 1000.0, ""),
    "--epochs": ("epochs", 1, 1000, ""),
    "--n-envs": ("n_envs", 1, 64, ""),
    "--seed": ("seed", 0, 2**31 - 1, ""),  # the trainer's seed range (torch's, NumPy's)
}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    p = build_parser()
    args = p.parse_args(argv)
    uses = set(LEAN_OPTIONS) if "lean" in args.teach else set()
    uses |= set(TIMING_OPTIONS) if "timing" in args.teach else set()
    if "lean" in args.teach or args.teach == "latch":  # the lean dims' weight: the latch's too
        uses.add("--lean-weight")
    for option, attr in {**LEAN_OPTIONS, **TIMING_OPTIONS, "--lean-weight": "lean_weight"}.items():
        if option in uses or getattr(args, attr) == p.get_default(attr):
            continue
        if args.teach == "latch" and option in LEAN_OPTIONS:  # the rule's: LeanLatch's defaults
            p.error(
                f"{option}: a lean option; --teach latch teaches policies.latch.LeanLatch's "
                "defaults in the source's own env"
            )
        kind = "a timing" if option in TIMING_OPTIONS else "a lean"
        p.error(f"{option}: {kind} option, which --teach {args.teach} does not use")
    try:
        src_torso = args.source_torso_scale = source_torso_scale(args.source)  # None: no torso
    except MahruGymError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.torso_scale is None:
        args.torso_scale = src_torso if src_torso is not None else 0.25
    for opt, (attr, lo, hi, unit) in CHECKS.items():
        v = getattr(args, attr)
        if not (lo <= v <= hi and math.isfinite(v)):  # (the range first: 10**30 overflows isfinite)
            p.error(f"{opt} = {v}: allowed [{lo:g}, {hi:g}] {unit}".rstrip())
    if args.teach == "latch" and src_torso is None:
        p.error(f"--teach latch: --from {args.source} has no torso residual (torso_residual: true)")
    if "lean" in args.teach and src_torso is not None and args.torso_scale < src_torso - 1e-12:
        p.error(
            f"--torso-scale = {args.torso_scale}: below the source's torso_scale_rad {src_torso} "
            "(its own torso actions would not fit the new scale)"
        )
    if "lean" in args.teach and args.lean_rad > args.torso_scale + 1e-12:
        p.error(
            f"--lean-rad = {args.lean_rad}: above --torso-scale {args.torso_scale} "
            "(the action's range)"
        )
    try:
        run_dir = distill(args, argv)
    except MahruGymError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except BaseException as exc:  # Ctrl-C, also inside a write (the writer's error hides it)
        if interrupt_signal(exc) is None:
            raise
        return _interrupted(args.run_dir)
    print(f"student: {run_dir} (python -m training.evaluate --policy {run_dir})")
    return 0


def _interrupted(run_dir: Path) -> int:
    """Ctrl-C during the rounds: a distillation keeps no checkpoint (its rounds' data live in
    memory), so it starts again."""
    left = f"; nothing usable is in {run_dir} (remove it)" if run_dir.exists() else ""
    print(
        f"\ninterrupted: a distillation keeps no checkpoint{left}; the same command starts it "
        "again",
        file=sys.stderr,
    )
    return 130


if __name__ == "__main__":
    raise SystemExit(main())
