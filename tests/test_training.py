"""Training and evaluation (CI smoke): a run folder, resuming (also after a kill), evaluating,
loading policies and refusing bad ones."""

from __future__ import annotations

import json
import os
import pickle
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from stable_baselines3 import PPO

from mahru_gym.errors import ConfigError, MahruGymError
from mahru_gym.evaluation import Protocol, evaluate, j90
from mahru_gym.policies import PolicyError, load_policy, shipped_names
from mahru_gym.vec_env import BatchedSubprocVecEnv
from training.train import main as train_main

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "configs" / "train" / "smoke.yaml"
TINY = Protocol(
    push_phases=(0.25,),
    push_directions=("left",),
    push_tol_ns=4.0,
    push_max_ns=16.0,
    push_warmup_s=1.5,
    push_settle_s=1.0,
    terrain_amplitudes_m=(0.01,),
    terrain_seeds=1,
    terrain_episode_s=2.0,
    nominal_paths=("turn_left",),
    workers=1,
)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("runs") / "smoke"
    assert train_main(["--config", str(SMOKE), "--run-dir", str(d), "--no-progress"]) == 0
    return d


def test_a_smoke_run_writes_a_complete_run_folder(run_dir):
    for name in (
        "model.zip",
        "vecnormalize.pkl",
        "config.yaml",
        "command.txt",
        "versions.json",
        "git_rev.txt",
        "policy.json",
        "checkpoint/model.zip",
        "checkpoint/state.json",
    ):
        assert (run_dir / name).exists(), name
    assert list((run_dir / "tb").glob("*/events*"))
    state = json.loads((run_dir / "checkpoint" / "state.json").read_text())
    assert state["num_timesteps"] == 256
    cfg = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert cfg["total_timesteps"] == 256 and cfg["ppo"]["n_steps"] == 64


def test_resume_continues_the_step_count(run_dir, tmp_path):
    d = tmp_path / "copy"
    shutil.copytree(run_dir, d)
    assert train_main(["--resume", str(d), "--set", "total_timesteps=384", "--no-progress"]) == 0
    log = [json.loads(x) for x in (d / "train_log.jsonl").read_text().splitlines()]
    assert log[-1]["num_timesteps"] == 384 and log[-1]["steps_this_call"] == 128


def test_every_chunk_of_a_run_gets_its_own_seed():
    """A resumed chunk is seeded by the run's seed offset by the whole step count: the step
    count modulo 1000 gave every mid-run checkpoint of the shipped configs (multiples of 25000)
    the first chunk's seed."""
    from training.train import chunk_seed

    starts = (0, 25_000, 50_000, 800_768, 1_000_000)
    assert len({chunk_seed(1, n) for n in starts}) == len(starts)
    assert chunk_seed(1, 25_000) != chunk_seed(2, 25_000)


def test_a_resumed_run_is_seeded_by_its_config(run_dir, tmp_path):
    """`--resume ... --set seed=N` changes the resumed chunk, and the same seed repeats it (SB3's
    `PPO.load` reseeds with the seed saved in the model; seen failing without the reseed: all
    three identical)."""

    def resumed_weights(name: str, seed: int):
        d = tmp_path / name
        shutil.copytree(run_dir, d)
        argv = ["--resume", str(d), "--set", "total_timesteps=384", "--set", f"seed={seed}"]
        assert train_main([*argv, "--no-progress"]) == 0
        sd = PPO.load(d / "model.zip", device="cpu").policy.state_dict()
        return np.concatenate([v.numpy().ravel() for v in sd.values()])

    a, again, other = resumed_weights("a", 1), resumed_weights("again", 1), resumed_weights("b", 2)
    np.testing.assert_array_equal(a, again)
    assert np.abs(a - other).max() > 1e-6


@pytest.mark.parametrize(
    "in_main, pin",
    [("false", "false"), ("true", "false"), ("true", "true")],
    ids=["workers", "first-block-in-main", "first-block-in-main-pinned"],
)
def test_a_batched_vector_env_trains_the_same_weights_as_the_dummy_one(
    run_dir, tmp_path, in_main, pin, monkeypatch
):
    """`vec_env: batched` (mahru_gym.vec_env: the envs in worker processes, one BLAS thread
    each; with `step_in_main` the first block in the trainer's process; with `pin_cpus` each
    process on a CPU of its own) trains bit for bit the network of `vec_env: dummy` (the smoke
    run)."""
    d = tmp_path / "batched"
    argv = ["--config", str(SMOKE), "--run-dir", str(d), "--set", "vec_env=batched"]
    argv += ["--set", f"step_in_main={in_main}", "--set", f"pin_cpus={pin}"]
    mine = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    if pin == "true":  # pinned for real: each block's process on one CPU while it steps
        if mine is None or len(mine) < 2:
            pytest.skip("needs two CPUs and an affinity call")
        monkeypatch.delenv("MAHRU_GYM_PIN_CPUS", raising=False)
        seen = []
        real_step = BatchedSubprocVecEnv.step_wait

        def step_wait(self):
            seen.append(self.pinned and len(os.sched_getaffinity(0)) == 1)
            return real_step(self)

        monkeypatch.setattr(BatchedSubprocVecEnv, "step_wait", step_wait)
    assert train_main([*argv, "--set", "n_workers=2", "--no-progress"]) == 0

    def weights(folder: Path):
        sd = PPO.load(folder / "model.zip", device="cpu").policy.state_dict()
        return np.concatenate([v.numpy().ravel() for v in sd.values()])

    np.testing.assert_array_equal(weights(d), weights(run_dir))
    saved = yaml.safe_load((d / "config.yaml").read_text())
    assert saved["vec_env"] == "batched" and saved["step_in_main"] is (in_main == "true")
    assert saved["pin_cpus"] is (pin == "true")
    if pin == "true":
        assert seen and all(seen)
    if mine is not None:  # the trainer's own CPUs back after the run
        assert os.sched_getaffinity(0) == mine


def test_step_in_main_must_be_a_bool():
    from training.config import train_config_from_mapping

    base = yaml.safe_load(SMOKE.read_text())
    assert train_config_from_mapping(base).step_in_main is True  # the default
    with pytest.raises(ConfigError, match="step_in_main: expected true or false, got 'yes'"):
        train_config_from_mapping({**base, "step_in_main": "yes"})
    assert train_config_from_mapping(base).pin_cpus is False  # the default: the OS schedules
    with pytest.raises(ConfigError, match="pin_cpus: expected true or false, got 1"):
        train_config_from_mapping({**base, "pin_cpus": 1})


def test_a_killed_run_resumes_from_its_last_checkpoint(tmp_path):
    d = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "training.train",
        "--config",
        str(SMOKE),
        "--run-dir",
        str(d),
        "--set",
        "total_timesteps=100000",
        "--no-progress",
    ]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    state = d / "checkpoint" / "state.json"
    deadline = time.time() + 120
    while time.time() < deadline and not state.exists():
        time.sleep(0.5)
    time.sleep(1.0)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert state.exists(), "no checkpoint before the kill"
    at_kill = json.loads(state.read_text())["num_timesteps"]
    assert 0 < at_kill < 100000
    # lost at most one checkpoint interval: resume from it and run one interval more
    target = at_kill + 128
    assert (
        train_main(["--resume", str(d), "--set", f"total_timesteps={target}", "--no-progress"]) == 0
    )
    log = json.loads((d / "train_log.jsonl").read_text().splitlines()[-1])
    assert log["num_timesteps"] == target and log["steps_this_call"] == 128


@pytest.mark.parametrize(
    ("vec_env", "sig"),
    [("batched", signal.SIGINT), ("subproc", signal.SIGINT), ("batched", signal.SIGTERM)],
    ids=["batched-ctrl-c", "subproc-ctrl-c", "batched-sigterm"],
)
def test_ctrl_c_says_where_the_run_goes_on(tmp_path, vec_env, sig):
    """Ctrl-C (SIGINT to the process group, as a terminal sends it) during a run in worker
    processes (batched: the trainer steps envs too; SB3's subproc): exit 130 and the resume
    command, no traceback. SIGTERM to the group (a job runner's) kills the workers, whose
    death fails the trainer's next step: the checkpoint is written all the same, exit 143."""
    d = tmp_path / "interrupted"
    cmd = [sys.executable, "-m", "training.train", "--config", str(SMOKE), "--run-dir", str(d)]
    cmd += ["--set", "total_timesteps=100000", "--set", f"vec_env={vec_env}", "--no-progress"]
    proc = subprocess.Popen(
        cmd,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        # a shell may start the tests with SIGINT ignored, which a child would inherit
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    state = d / "checkpoint" / "state.json"
    deadline = time.time() + 120
    while time.time() < deadline and not state.exists():
        time.sleep(0.5)
    time.sleep(1.0)
    os.killpg(proc.pid, sig)
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 128 + sig, err[-2000:]
    assert "Traceback" not in err
    assert re.search(r"interrupted: the last checkpoint \(\d+ env steps\) is in .*checkpoint", err)
    assert f"python -m training.train --resume {d}" in err


def _patch_best_model_save(monkeypatch, then):
    """PPO.save calling `then(model)` before the first write of best/best_model.zip; returns
    the list of step counts it was called at."""
    original = PPO.save
    sent = []

    def save(self, path, *args, **kwargs):
        if "best_model" in str(path) and not sent:
            sent.append(self.num_timesteps)
            then()
        return original(self, path, *args, **kwargs)

    monkeypatch.setattr(PPO, "save", save)
    return sent


def test_ctrl_c_inside_a_save_lets_the_save_finish(tmp_path, monkeypatch, capsys, python_sigint):
    """A Ctrl-C that lands while EvalCallback writes best/best_model.zip (in CI one came inside
    torch's zip writer, which then failed in its cleanup with a RuntimeError and a traceback):
    the file is finished and loads, the run stops at the next env step with a checkpoint there
    and exits 130 with the resume hint."""
    # os.kill to this process: the handler has run when the call returns, before the write
    sent = _patch_best_model_save(monkeypatch, lambda: os.kill(os.getpid(), signal.SIGINT))
    d = tmp_path / "run"
    args = ["--config", str(SMOKE), "--run-dir", str(d), "--no-progress"]
    assert train_main([*args, "--set", "total_timesteps=100000"]) == 130
    assert sent == [128]  # the first evaluation's new best
    PPO.load(d / "best" / "best_model.zip", device="cpu")
    steps = json.loads((d / "checkpoint" / "state.json").read_text())["num_timesteps"]
    assert steps == 128 + 2  # one step of both envs after the interrupt
    assert "interrupted: the last checkpoint (130 env steps)" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_second_ctrl_c_inside_a_save_is_still_an_interrupt(
    tmp_path, monkeypatch, capsys, python_sigint
):
    """The second Ctrl-C is not deferred; inside torch's zip writer it leaves the writer's own
    RuntimeError, raised from its cleanup with the interrupt as its context (what CI saw):
    still exit 130 and the hint."""

    def two_interrupts():
        os.kill(os.getpid(), signal.SIGINT)  # deferred
        try:
            os.kill(os.getpid(), signal.SIGINT)  # KeyboardInterrupt here
        finally:
            raise RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos")

    sent = _patch_best_model_save(monkeypatch, two_interrupts)
    d = tmp_path / "run"
    args = ["--config", str(SMOKE), "--run-dir", str(d), "--no-progress"]
    assert train_main([*args, "--set", "total_timesteps=100000"]) == 130
    assert sent == [128]
    err = capsys.readouterr().err
    assert "interrupted: the last checkpoint (128 env steps)" in err  # the periodic one
    # any other error is still raised
    monkeypatch.undo()
    _patch_best_model_save(monkeypatch, lambda: (_ for _ in ()).throw(RuntimeError("disk")))
    with pytest.raises(RuntimeError, match="disk"):
        train_main([*args, "--run-dir", str(tmp_path / "run2")])


def test_deferred_interrupt_defers_one_sigint_and_passes_a_second(python_sigint):
    from training.interrupt import DeferredInterrupt

    before = signal.getsignal(signal.SIGINT)
    with DeferredInterrupt() as interrupt:
        try:
            os.kill(os.getpid(), signal.SIGINT)
        except KeyboardInterrupt:  # not deferred: fail this test, not the whole session
            pytest.fail("the first SIGINT raised KeyboardInterrupt")
        assert interrupt.requested
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)
    assert signal.getsignal(signal.SIGINT) is before
    term = signal.getsignal(signal.SIGTERM)
    with DeferredInterrupt() as interrupt:  # SIGTERM (a job runner's) is deferred the same way
        os.kill(os.getpid(), signal.SIGTERM)
        assert interrupt.signum == signal.SIGTERM
        assert signal.getsignal(signal.SIGTERM) is term  # a second one would act at once
        os.kill(os.getpid(), signal.SIGINT)  # the first signal is the one reported
        assert interrupt.signum == signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) is term
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a run started deaf to Ctrl-C stays so
    with DeferredInterrupt() as interrupt:
        os.kill(os.getpid(), signal.SIGINT)
        assert not interrupt.requested
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN


def test_a_bad_config_is_refused_with_exit_2(tmp_path, capsys):
    assert (
        train_main(
            [
                "--config",
                str(SMOKE),
                "--run-dir",
                str(tmp_path / "x"),
                "--set",
                "ppo.batch_size=100",
            ]
        )
        == 2
    )
    assert "batch_size = 100 must divide" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        ("ppo.learning_rate=abc", "ppo.learning_rate: expected a number in [1e-06, 0.01]"),
        ("ppo.n_epochs=0", "ppo.n_epochs = 0 is out of range; allowed [1, 50]"),
        ("curriculum=[{push_impulse_max_ns: -1}]", "curriculum[0].push_impulse_max_ns = -1.0"),
    ],
)
def test_nested_keys_are_checked_and_named(tmp_path, capsys, setting, message):
    # the ppo section and curriculum levels were not range-checked: a bad value reached SB3
    argv = ["--config", str(SMOKE), "--run-dir", str(tmp_path / "x"), "--set", setting]
    assert train_main(argv) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_a_number_without_a_dot_is_a_number(tmp_path):
    """`--set ppo.learning_rate=1e-5` (YAML 1.1, PyYAML's, reads `1e-5` as a string)."""
    from training.train import build_parser, load_config

    args = build_parser().parse_args(["--config", str(SMOKE), "--set", "ppo.learning_rate=1e-5"])
    assert load_config(args)[0].ppo.learning_rate == 1e-5
    f = tmp_path / "c.yaml"
    text = SMOKE.read_text().replace("ppo: {", "ppo: {learning_rate: 2e-5, ")
    f.write_text(text)
    args = build_parser().parse_args(["--config", str(f)])
    assert load_config(args)[0].ppo.learning_rate == 2e-5


def test_a_resumed_chunk_takes_the_configs_update_settings(run_dir, tmp_path):
    """SB3's `PPO.load` keeps the saved hyperparameters: `--resume RUN --set ppo.n_steps=32`
    used to run with the saved 64 while the run's config said 32."""
    d = tmp_path / "chunk"
    shutil.copytree(run_dir, d)
    argv = ["--resume", str(d), "--set", "total_timesteps=384", "--set", "ppo.n_steps=32"]
    argv += ["--set", "ppo.learning_rate=1e-5", "--set", "ppo.clip_range=0.1", "--no-progress"]
    assert train_main(argv) == 0
    model = PPO.load(d / "model.zip", device="cpu")
    assert model.n_steps == 32 and model.learning_rate == 1e-5 and model.clip_range(1.0) == 0.1
    assert yaml.safe_load((d / "config.yaml").read_text())["ppo"]["n_steps"] == 32


def test_a_resume_refuses_to_change_the_network(run_dir, tmp_path, capsys):
    d = tmp_path / "wider"
    shutil.copytree(run_dir, d)
    argv = ["--resume", str(d), "--set", "total_timesteps=384", "--set", "ppo.net_width=64"]
    assert train_main([*argv, "--no-progress"]) == 2
    assert "ppo.net_width = 64: the run was trained with 32" in capsys.readouterr().err


def test_a_resume_refuses_the_keys_of_a_new_runs_start(run_dir, capsys):
    """`init_from`, `init_log_std` and `curriculum_start` are read when a run starts: on a
    resumed chunk they would be ignored silently, so they are refused by name."""
    for key, value in (("curriculum_start", "1"), ("init_log_std", "-1.6"), ("init_from", "x")):
        argv = ["--resume", str(run_dir), "--set", f"{key}={value}", "--no-progress"]
        assert train_main(argv) == 2
        assert f"--set {key}: applies only to a new run's start" in capsys.readouterr().err
    for key in ("gated", "stabilized", "latched", "latched_sagittal"):
        argv = ["--resume", str(run_dir), "--set", f"{key}=true", "--no-progress"]
        assert train_main(argv) == 2
        assert f"--set {key}: the rules in the training loop are fixed" in capsys.readouterr().err


def _smoke_model(tmp_path, **changes):
    from stable_baselines3.common.vec_env import VecNormalize

    from mahru_gym.config import load_yaml
    from training.config import train_config_from_mapping
    from training.train import make_vec_env, new_model

    data = {**load_yaml(SMOKE), **changes}
    cfg = train_config_from_mapping(data)
    venv = VecNormalize(make_vec_env(cfg, cfg.env_kwargs, 1, 0))
    return new_model(cfg, venv, tmp_path), venv


def test_a_fine_tuning_run_starts_from_the_source_policys_weights_and_normalizer(run_dir, tmp_path):
    src = load_policy(run_dir)
    model, venv = _smoke_model(tmp_path, init_from=str(run_dir), seed=7)
    fresh, _ = _smoke_model(tmp_path, seed=7)
    theirs = src.model.policy.state_dict()
    for name, value in model.policy.state_dict().items():
        assert np.array_equal(value.numpy(), theirs[name].numpy()), name
    w = "mlp_extractor.policy_net.0.weight"  # a fresh network differs: not a coincidence
    assert not np.array_equal(fresh.policy.state_dict()[w].numpy(), theirs[w].numpy())
    assert np.array_equal(venv.obs_rms.mean, src._mean)
    with (run_dir / "vecnormalize.pkl").open("rb") as fh:
        norm = pickle.load(fh)
    assert np.array_equal(venv.ret_rms.var, norm.ret_rms.var) and norm.ret_rms.count > 1


@pytest.mark.parametrize(
    "warmup, policy_moves, extra",
    [
        (256, False, []),
        (128, True, []),
        (256, False, ["ppo.mirror_loss_weight=4", "ppo.anchor_loss_weight=4"]),
    ],
)
def test_a_value_warmup_trains_only_the_critic_until_its_step_count(
    run_dir, tmp_path, warmup, policy_moves, extra
):
    """`ppo.value_warmup_steps`: a fine-tuning run whose warm-up covers all its updates (two
    rollouts of 128 steps) ends with the source's policy network, log std included, and a
    refitted value network, also beside the symmetry loss and the anchor (which add policy
    gradients of their own); one whose warm-up ends after the first update moves the policy in
    the second."""
    d = tmp_path / "warm"
    argv = ["--config", str(SMOKE), "--run-dir", str(d), "--no-progress"]
    argv += ["--set", f"init_from={run_dir}", "--set", f"ppo.value_warmup_steps={warmup}"]
    for setting in extra:
        argv += ["--set", setting]
    assert train_main(argv) == 0
    src = load_policy(run_dir).model.policy.state_dict()
    got = PPO.load(d / "model.zip", device="cpu").policy.state_dict()
    critic = [n for n in got if n.startswith(("mlp_extractor.value_net.", "value_net."))]
    actor = [n for n in got if n not in critic]
    assert "log_std" in actor and "action_net.weight" in actor and len(critic) == 6
    assert all(not np.array_equal(got[n].numpy(), src[n].numpy()) for n in critic)
    same = [np.array_equal(got[n].numpy(), src[n].numpy()) for n in actor]
    assert not any(same) if policy_moves else all(same)


def test_the_anchor_acts_as_the_source_on_the_same_raw_observation(run_dir, tmp_path):
    """`AnchorLoss.anchor_action` maps observations normalized by the run's current statistics
    to the source's mean action under the source's own normalizer."""
    import torch

    from training.anchor_loss import install_anchor_loss
    from training.sources import env_action_names

    model, venv = _smoke_model(tmp_path, init_from=str(run_dir), seed=7)
    venv.reset()
    rng = np.random.default_rng(0)
    raw = []
    for _ in range(40):  # the run's statistics move away from the source's
        venv.step(rng.uniform(-0.5, 0.5, (1, 6)).astype(np.float32))
        raw.append(venv.get_original_obs()[0])
    raw = np.array(raw)
    with (run_dir / "vecnormalize.pkl").open("rb") as fh:
        src_norm = pickle.load(fh)
    assert np.abs(venv.obs_rms.mean - src_norm.obs_rms.mean).max() > 0.01
    names = env_action_names("MahruWalkRobust-v1", {"episode_s": 2.0})
    anchor = install_anchor_loss(model, venv, str(run_dir), names, 1.0, tmp_path / "a", False)
    got = anchor.anchor_action(torch.as_tensor(venv.normalize_obs(raw), dtype=torch.float32))
    src = load_policy(run_dir).model.policy
    n0 = torch.as_tensor(src_norm.normalize_obs(raw), dtype=torch.float32)
    with torch.no_grad():
        want = src.get_distribution(n0).distribution.mean
    np.testing.assert_allclose(got.numpy(), want.numpy(), atol=1e-5)


def _mean_action_gap(a: Path, b: Path) -> float:
    """Mean square difference of two run folders' mean actions on the smoke env's walk."""
    pa, pb = load_policy(a), load_policy(b)
    env = gym.make(pa.env_id, **pa.env_kwargs)
    obs, _ = env.reset(seed=0)
    gap = []
    for _ in range(60):
        act_a = pa.predict(obs, deterministic=True)[0]
        gap.append(np.mean((act_a - pb.predict(obs, deterministic=True)[0]) ** 2))
        obs, _, term, trunc, _ = env.step(act_a)
        if term or trunc:
            obs, _ = env.reset()
    return float(np.mean(gap))


def test_the_anchor_keeps_a_fine_tuned_policy_nearer_its_source(run_dir, tmp_path):
    """`ppo.anchor_loss_weight`: the same fine-tuning run (a high learning rate, so that it
    drifts) ends nearer the source with the anchor than without."""
    gaps = []
    for weight in (0.0, 20.0):
        d = tmp_path / f"anchor_{weight}"
        argv = ["--config", str(SMOKE), "--run-dir", str(d), "--no-progress"]
        argv += ["--set", f"init_from={run_dir}", "--set", "ppo.learning_rate=0.003"]
        argv += ["--set", f"ppo.anchor_loss_weight={weight}"]
        assert train_main(argv) == 0
        gaps.append(_mean_action_gap(run_dir, d))
    assert gaps[1] < 0.5 * gaps[0], gaps
    # a resumed chunk anchors to the copy saved at the run's start, not to init_from again
    # (here moved away): its updates log the anchor loss
    shutil.move(run_dir, tmp_path / "moved")
    try:
        argv = ["--resume", str(d), "--set", "total_timesteps=512", "--no-progress"]
        assert train_main(argv) == 0
    finally:
        shutil.move(tmp_path / "moved", run_dir)
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    (resumed,) = [f for f in sorted((d / "tb").glob("*/events*"))][1:]
    ea = EventAccumulator(str(resumed))
    ea.Reload()
    assert [e.value for e in ea.Scalars("train/anchor_loss")]
    (d / "anchor.pt").unlink()
    assert train_main([*argv[:-1], "--set", "total_timesteps=640", "--no-progress"]) == 2


def test_a_value_warmup_clips_the_critics_gradient_alone(run_dir, tmp_path):
    """While the warm-up is on, the policy's gradients are zero as soon as they are computed,
    so that the clipping to max_grad_norm (SB3's, the auxiliary losses') sees the critic's."""
    import torch

    from training.value_warmup import ValueWarmup

    model, _ = _smoke_model(tmp_path, init_from=str(run_dir))
    warm = ValueWarmup(model, 10**9)
    policy = model.policy
    obs = torch.randn(16, policy.observation_space.shape[0])
    act = torch.rand(16, policy.action_space.shape[0]) * 2 - 1
    values, log_prob, _ = policy.evaluate_actions(obs, act)
    (values.sum() + log_prob.sum()).backward()
    assert all(float(p.grad.abs().max()) == 0.0 for p in warm.policy_params)
    assert all(float(p.grad.abs().max()) > 0.0 for p in warm.value_params)


def test_the_anchor_needs_a_source(tmp_path, capsys):
    argv = ["--config", str(SMOKE), "--run-dir", str(tmp_path / "x")]
    assert train_main([*argv, "--set", "ppo.anchor_loss_weight=1"]) == 2
    assert "ppo.anchor_loss_weight: only with init_from" in capsys.readouterr().err


def test_a_fine_tuning_run_may_reset_the_exploration_std(run_dir, tmp_path):
    """`init_log_std` replaces the copied log std of every action, and nothing else."""
    src = load_policy(run_dir).model.policy.state_dict()
    model, _ = _smoke_model(tmp_path, init_from=str(run_dir), init_log_std=-1.6)
    for name, value in model.policy.state_dict().items():
        if name == "log_std":
            np.testing.assert_array_equal(value.numpy(), np.full(6, -1.6, np.float32))
            assert not np.allclose(src[name].numpy(), -1.6)  # the source's differs
        else:
            assert np.array_equal(value.numpy(), src[name].numpy()), name
    for changes, message in (
        ({"init_log_std": -1.6}, "init_log_std: only with init_from"),
        ({"init_from": str(run_dir), "init_log_std": 2.0}, r"allowed \[-5.0, 1.0\]"),
        ({"init_from": str(run_dir), "init_log_std": "wide"}, "expected a number"),
    ):
        with pytest.raises(ConfigError, match=message):
            _smoke_model(tmp_path, **changes)


def test_a_fine_tuning_run_may_grow_the_source_by_a_residual_and_starts_as_the_source(
    run_dir, tmp_path
):
    """A source without the timing residual into a run with it (one more action, one more
    observation: its previous value): the grown policy's action means and value are the
    source's, whatever the new input, and the new action's mean is 0 (the paper's timing)."""
    import torch

    src = load_policy(run_dir)
    grown, venv = _smoke_model(
        tmp_path, init_from=str(run_dir), env_kwargs={"episode_s": 2.0, "timing_residual": True}
    )
    assert grown.action_space.shape == (7,) and src.model.action_space.shape == (6,)
    np.testing.assert_array_equal(venv.obs_rms.mean[:-1], src._mean)
    with (run_dir / "vecnormalize.pkl").open("rb") as fh:
        prev_var = pickle.load(fh).obs_rms.var[-6:]  # the source's previous actions
    assert venv.obs_rms.mean[-1] == 0.0
    assert venv.obs_rms.var[-1] == pytest.approx(prev_var.mean())
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(5, src.model.observation_space.shape[0])).astype(np.float32)
    new_input = rng.uniform(-1, 1, size=(5, 1)).astype(np.float32)
    with torch.no_grad():
        theirs = src.model.policy.get_distribution(torch.as_tensor(obs)).distribution
        mine = grown.policy.get_distribution(
            torch.as_tensor(np.hstack([obs, new_input]))
        ).distribution
        v_theirs = src.model.policy.predict_values(torch.as_tensor(obs))
        v_mine = grown.policy.predict_values(torch.as_tensor(np.hstack([obs, new_input])))
    np.testing.assert_allclose(mine.mean[:, :6].numpy(), theirs.mean.numpy(), atol=1e-6)
    np.testing.assert_array_equal(mine.mean[:, 6].numpy(), 0.0)
    np.testing.assert_allclose(mine.stddev[:, :6].numpy(), theirs.stddev.numpy(), atol=1e-7)
    np.testing.assert_allclose(v_mine.numpy(), v_theirs.numpy(), atol=1e-6)
    with pytest.raises(MahruGymError, match="allowed: equal, or this run adding"):
        _smoke_model(  # trailing actions only: the foothold run (8) into the timing run (7)
            tmp_path,
            init_from="foothold",
            env_kwargs={"episode_s": 2.0, "timing_residual": True},
        )
    timed = tmp_path / "timed"  # a timing source (7 actions) into a foothold + timing run (9)
    argv = ["--config", str(SMOKE), "--run-dir", str(timed), "--no-progress"]
    assert train_main([*argv, "--set", "env_kwargs.timing_residual=true"]) == 0
    with pytest.raises(MahruGymError, match="its actions .*gait_rate are not the first ones"):
        _smoke_model(
            tmp_path,
            init_from=str(timed),
            env_kwargs={"episode_s": 2.0, "timing_residual": True, "foothold_residual": True},
        )


def test_a_bad_fine_tuning_source_is_refused_before_the_run_folder_is_made(
    run_dir, tmp_path, capsys
):
    bad_norm = tmp_path / "bad_norm"
    shutil.copytree(run_dir, bad_norm)
    with (bad_norm / "vecnormalize.pkl").open("wb") as fh:
        pickle.dump({"not": "a VecNormalize"}, fh)
    torso = ["--set", "env_kwargs.torso_residual=true"]  # 8 actions and 79 inputs, as foothold's
    for source, extra, message in (
        ("no_such_policy", [], "no such folder and no shipped policy"),
        (str(bad_norm), [], "unreadable (AttributeError"),
        ("foothold", [], "its spaces (observation 79, action 8) differ from this run's (77, 6)"),
        # the same spaces, other actions: once accepted, the landing weights on the lean
        ("foothold", torso, "its actions com_x, com_y, left_ankle_pitch, left_ankle_roll, "
         "right_ankle_pitch, right_ankle_roll, foothold_x, foothold_y are not the first ones"),
    ):  # fmt: skip
        d = tmp_path / "x"
        argv = ["--config", str(SMOKE), "--run-dir", str(d), "--set", f"init_from={source}"]
        assert train_main([*argv, *extra]) == 2
        assert message in capsys.readouterr().err
        assert not d.exists()
    d = tmp_path / "x"  # another network width than the source's 32
    argv = ["--config", str(SMOKE), "--run-dir", str(d), "--set", f"init_from={run_dir}"]
    assert train_main([*argv, "--set", "ppo.net_width=64"]) == 2
    assert "network does not match (mlp_extractor.policy_net.0.weight" in capsys.readouterr().err
    assert not d.exists()


def test_a_protocol_refuses_a_terrain_scale_below_two_cells_before_it_runs():
    with pytest.raises(ConfigError, match=r"terrain_scale_m = 0.15: must be >= 2 terrain cells"):
        Protocol(terrain_cell_m=0.12)


def test_curriculum_start_must_be_one_of_the_levels():
    from mahru_gym.config import load_yaml
    from training.config import train_config_from_mapping

    with pytest.raises(
        ConfigError, match=r"curriculum_start = 2 is out of range; allowed \[0, 1\]"
    ):
        train_config_from_mapping({**load_yaml(SMOKE), "curriculum_start": 2})


def test_the_evaluation_of_a_tiny_protocol_is_reproducible(run_dir):
    policy = load_policy(run_dir)
    specs = ["zero", str(run_dir)]
    a = evaluate(specs, policy.env_id, policy.env_kwargs, TINY, progress=False)
    b = evaluate(specs, policy.env_id, policy.env_kwargs, TINY, progress=False)
    assert a["controllers"] == b["controllers"]
    z = a["controllers"]["zero"]
    assert set(z) == {"push", "push_j90_ns", "terrain", "nominal"}
    assert not z["nominal"]["turn_left"]["fell"]


def test_the_nominal_part_walks_velocity_commands_in_a_foothold_env():
    """Named paths are refused with the foothold residual, so the nominal part walks the
    protocol's velocity commands: zero and stabilizer walk the command without falling, and
    the zero residual tracks the plan to the millimetre."""
    proto = Protocol(
        nominal_commands=(("forward", 0.2, 0.0, 0.0),), nominal_command_s=3.0, workers=1
    )
    res = evaluate(
        ["zero", "stabilizer"],
        "MahruWalk-v0",
        {"foothold_residual": True},
        proto,
        parts=("nominal",),
        progress=False,
    )
    for c in ("zero", "stabilizer"):
        m = res["controllers"][c]["nominal"]["forward"]
        assert not m["fell"]
        assert m["duration_s"] == pytest.approx(3.0, abs=0.03)
        assert np.isnan(m["final_position_error_m"])
    assert res["controllers"]["zero"]["nominal"]["forward"]["com_rms_error_m"] < 0.003


def test_the_nominal_part_reports_the_plan_rate_a_timing_residual_slows():
    """The tracking errors compare the robot with the plan as played, so a policy that plays
    the plan slower walks slower than commanded without a larger error there: `plan_rate`
    (reference clock over simulated time) shows it. The zero residual plays the paper's timing
    (1); the shipped `lean`, whose timing residual slows its unpushed gait, less."""
    lean = load_policy("lean")
    proto = Protocol(
        nominal_commands=(("forward", 0.2, 0.0, 0.0),), nominal_command_s=4.0, workers=1
    )
    res = evaluate(
        ["zero", "lean"], lean.env_id, lean.env_kwargs, proto, parts=("nominal",), progress=False
    )
    zero = res["controllers"]["zero"]["nominal"]["forward"]
    walked = res["controllers"]["lean"]["nominal"]["forward"]
    assert zero["plan_rate"] == pytest.approx(1.0, abs=1e-9)
    assert not walked["fell"] and walked["plan_rate"] < 0.95


def test_j90_is_the_impulse_ninety_percent_of_phases_survive():
    assert j90([10, 20, 30, 40, 50, 60, 70, 80]) == 10  # 90 % of 8 phases: all 8
    assert j90([5] + [20] * 19) == 20  # 19 of 20 phases survive 20 N s: 95 %


def test_a_policy_on_a_mismatched_env_is_refused(run_dir):
    policy = load_policy(run_dir)
    env = gym.make(policy.env_id, **{**policy.env_kwargs, "foothold_residual": True})
    with pytest.raises(PolicyError, match="observation space"):
        policy.check_env(env)
    with pytest.raises(PolicyError, match="may override only"):
        policy.make_env(w_alive=2.0)
    other = gym.make(policy.env_id, **{**policy.env_kwargs, "com_scale_m": 0.05})
    with pytest.raises(PolicyError, match="com_scale_m = 0.05 differs"):
        policy.check_env(other)
    # the training env's config is resolved, not built (0.1 s per evaluation job)
    same = gym.make(policy.env_id, **{**policy.env_kwargs, "pushes": False})
    policy.make_env = None  # (an instance attribute: this policy object only)
    policy.check_env(same)
    with pytest.raises(PolicyError, match="com_scale_m = 0.05 differs"):
        policy.check_env(other)


def test_a_run_says_when_it_trains_other_than_its_total_timesteps(run_dir, tmp_path, capsys):
    """SB3 collects whole rollouts (ppo.n_steps x n_envs = 128 in smoke.yaml) and a finished
    run resumed trains nothing: both once happened without a word."""
    d = tmp_path / "r"
    args = ["--config", str(SMOKE), "--run-dir", str(d), "--no-progress"]
    assert train_main([*args, "--set", "total_timesteps=200"]) == 0
    err = capsys.readouterr().err
    assert "whole rollouts of ppo.n_steps x n_envs = 128 env steps: this run ends at 256" in err
    assert json.loads((d / "train_log.jsonl").read_text())["num_timesteps"] == 256
    done = tmp_path / "done"
    shutil.copytree(run_dir, done)
    assert train_main(["--resume", str(done), "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "note: the run is at 256 env steps, its total_timesteps 256: nothing to train" in err
    assert f"--resume {done} --set total_timesteps=N" in err


def test_a_policy_given_as_its_model_file_names_the_folder_to_give(run_dir, tmp_path):
    """`load_policy("RUN/model.zip")` said there was no such folder, of a file that exists;
    of any other file it suggested that file's folder, which held no policy."""
    with pytest.raises(PolicyError, match=r"model.zip': a file; give the folder that holds its"):
        load_policy(run_dir / "model.zip")
    with pytest.raises(PolicyError, match=re.escape(f"e.g. '{run_dir}'")):
        load_policy(str(run_dir / "model.zip"))
    (tmp_path / "notes.txt").write_text("no policy here")
    with pytest.raises(
        PolicyError, match=re.escape(f"checkpoint/); '{tmp_path}' holds no model.zip")
    ):
        load_policy(tmp_path / "notes.txt")


def test_a_corrupted_or_truncated_policy_file_gets_a_clear_error(run_dir, tmp_path):
    for name, damage in (("model.zip", b"not a zip"), ("vecnormalize.pkl", b"\x80\x04junk")):
        d = tmp_path / name
        shutil.copytree(run_dir, d)
        (d / name).write_bytes(damage)
        with pytest.raises(PolicyError, match=name.replace(".", r"\.")):
            load_policy(d)
    with pytest.raises(PolicyError, match="no shipped policy"):
        load_policy("no-such-policy")


def test_a_normalizer_with_broken_statistics_is_refused_by_name(run_dir, tmp_path, capsys):
    """`vecnormalize.pkl` unpickles but its statistics would give NaN or meaningless actions
    (a NaN or negative variance, an infinite mean, a clip of NaN or <= 0, a negative epsilon)
    or fail inside NumPy at the first `predict` (a variance of another shape, a list): refused
    on load, and as a fine-tuning source, naming the field."""
    with (run_dir / "vecnormalize.pkl").open("rb") as fh:
        good = pickle.load(fh)
    n = good.obs_rms.mean.shape[0]

    def var_nan(v):
        v.obs_rms.var = np.where(np.arange(n) == 3, np.nan, v.obs_rms.var)

    def var_negative(v):
        v.obs_rms.var = v.obs_rms.var - 1e9

    def mean_inf(v):
        v.obs_rms.mean = np.where(np.arange(n) == 0, np.inf, v.obs_rms.mean)

    def var_short(v):
        v.obs_rms.var = v.obs_rms.var[:10]

    def mean_strings(v):
        v.obs_rms.mean = ["a"] * n

    def clip_nan(v):
        v.clip_obs = float("nan")

    def clip_negative(v):
        v.clip_obs = -1.0

    def clip_string(v):
        v.clip_obs = "10"

    def eps_negative(v):
        v.epsilon = -1e9

    def var_zero_eps_zero(v):
        v.obs_rms.var = np.where(np.arange(n) == 2, 0.0, v.obs_rms.var)
        v.epsilon = 0.0

    def clip_inf(v):  # VecNormalize takes it: no clipping
        v.clip_obs = float("inf")

    for damage, message in (
        (var_nan, "obs_rms.var holds non-finite values"),
        (var_negative, "obs_rms.var holds negative values; allowed >= 0"),
        (mean_inf, "obs_rms.mean holds non-finite values"),
        (var_short, r"normalizer shape \(10,\) \(obs_rms.var\) differs from the model's"),
        (mean_strings, "obs_rms.mean is not an array of real numbers"),
        (clip_nan, r"clip_obs = nan; allowed a number > 0 \(inf: no clipping\)"),
        (clip_negative, "clip_obs = -1.0; allowed a number > 0"),
        (clip_string, "clip_obs = '10'; allowed a number > 0"),
        (eps_negative, r"epsilon = -1000000000.0; allowed a finite number >= 0"),
        (var_zero_eps_zero, r"obs_rms.var \+ epsilon is 0 for some observation"),
    ):
        d = tmp_path / damage.__name__
        shutil.copytree(run_dir, d)
        with (d / "vecnormalize.pkl").open("rb") as fh:
            v = pickle.load(fh)
        damage(v)
        v.venv, v.class_attributes, v.returns = None, {}, None  # as VecNormalize.save pickles
        with (d / "vecnormalize.pkl").open("wb") as fh:
            pickle.dump(v, fh)
        with pytest.raises(PolicyError, match=message):
            load_policy(d)
        argv = ["--config", str(SMOKE), "--run-dir", str(tmp_path / "x"), "--set", f"init_from={d}"]
        assert train_main(argv) == 2
        assert re.search(f"init_from {re.escape(str(d))}: .*{message}", capsys.readouterr().err)
    load_policy(run_dir)  # the undamaged one loads, and so does one without clipping
    d = tmp_path / "clip_inf"
    shutil.copytree(run_dir, d)
    v = pickle.loads((d / "vecnormalize.pkl").read_bytes())
    clip_inf(v)
    v.venv, v.class_attributes, v.returns = None, {}, None
    (d / "vecnormalize.pkl").write_bytes(pickle.dumps(v))
    obs = np.full(n, 1e6)
    assert np.isfinite(load_policy(d).predict(obs)[0]).all()


def test_a_render_mode_that_is_not_a_string_is_refused_before_gymnasium_make(
    run_dir, tmp_path, capsys
):
    """`gymnasium.make` itself fails inside on a non-string `render_mode` (an int has no
    `endswith`): the trainer's config and a `policy.json` check it first, by name."""
    d = tmp_path / "x"
    argv = ["--config", str(SMOKE), "--run-dir", str(d), "--set", "env_kwargs.render_mode=5"]
    assert train_main(argv) == 2
    err = capsys.readouterr().err
    assert "env_kwargs.render_mode = 5; allowed: None, human, rgb_array" in err, err
    assert not d.exists()
    pol = tmp_path / "pol"
    shutil.copytree(run_dir, pol)
    meta = json.loads((pol / "policy.json").read_text())
    meta["env_kwargs"]["render_mode"] = 5
    (pol / "policy.json").write_text(json.dumps(meta))
    with pytest.raises(PolicyError, match="env_kwargs: render_mode = 5; allowed: None, human"):
        load_policy(pol)
    meta["env_kwargs"]["render_mode"] = "rgb_array"  # a valid one loads
    (pol / "policy.json").write_text(json.dumps(meta))
    assert load_policy(pol).env_kwargs["render_mode"] == "rgb_array"


def test_resume_of_a_folder_that_is_no_run_says_so(tmp_path, capsys):
    """It said "config file not found: DIR/config.yaml"."""
    (tmp_path / "f.txt").write_text("x")
    for d, what in (
        (tmp_path, "a folder without config.yaml"),
        (tmp_path / "no", "no such folder"),
        (tmp_path / "f.txt", "a file, not a folder"),
    ):
        assert train_main(["--resume", str(d)]) == 2
        assert f"--resume {d}: {what}, not a run folder" in capsys.readouterr().err


def test_the_checksums_cover_every_shipped_file(tmp_path):
    """`checksums.json` lists every file of a shipped folder, not only the three the policy
    loads: `training.distill` reads a source's `config.yaml` (its PPO settings), which an edit
    changed unchecked. An edited or missing listed file is refused by name."""
    import mahru_gym.policies.loading as loading

    src = loading.SHIPPED_DIR / "robust_v1"
    sums = json.loads((src / "checksums.json").read_text())
    assert set(sums) == {p.name for p in src.iterdir() if p.name != "checksums.json"}
    d = tmp_path / "pol"
    shutil.copytree(src, d)
    text = (d / "config.yaml").read_text()
    (d / "config.yaml").write_text(text.replace("learning_rate: 0.0001", "learning_rate: 0.003"))
    assert (d / "config.yaml").read_text() != text
    with pytest.raises(PolicyError, match="config.yaml does not match its SHA-256"):
        load_policy(d)
    (d / "config.yaml").write_text(text)
    (d / "evaluation.json").unlink()
    with pytest.raises(PolicyError, match="evaluation.json is listed in checksums.json but"):
        load_policy(d)


def test_a_policy_folder_without_policy_json_is_refused_and_nothing_is_written(tmp_path):
    """A shipped folder (or a copy of one) without `policy.json` is refused by name: its
    config.yaml does not hold what shipping added (the gate, the latches), so deriving the env
    from it loaded `default` as a plain, ungated network at curriculum level 0. The loader
    writes nothing (it wrote a policy.json, which then failed the checksum)."""
    import mahru_gym.policies.loading as loading

    for drop in (("policy.json",), ("policy.json", "checksums.json")):
        d = tmp_path / "-".join(drop)
        shutil.copytree(loading.SHIPPED_DIR / "default", d)
        for name in drop:
            (d / name).unlink()
        with pytest.raises(PolicyError, match="missing policy.json"):
            load_policy(d)
        assert not (d / "policy.json").exists()


def test_a_run_folder_without_policy_json_is_derived_from_its_config(run_dir, tmp_path):
    """A training run written before every model had a policy.json beside it: the env comes
    from its config.yaml and checkpoint state, in memory."""
    d = tmp_path / "run"
    shutil.copytree(run_dir, d)
    want = load_policy(d)
    for folder in (d, d / "checkpoint"):
        (folder / "policy.json").unlink()
    got = load_policy(d)
    assert (got.env_id, got.env_kwargs) == (want.env_id, want.env_kwargs)
    assert not (d / "policy.json").exists()


def test_a_shipped_name_is_the_shipped_policy_beside_a_folder_of_that_name(tmp_path, monkeypatch):
    """`load_policy("default")` from a folder holding `default/` (a run folder seen from
    `runs/`) is still the shipped policy; the folder is reached as a path."""
    import mahru_gym.policies.loading as loading

    monkeypatch.chdir(tmp_path)
    (tmp_path / "default").mkdir()
    assert loading.resolve("default") == loading.SHIPPED_DIR / "default"
    with pytest.raises(PolicyError, match="missing model.zip"):
        load_policy("./default")
    with pytest.raises(PolicyError, match="missing model.zip"):
        load_policy(tmp_path / "default")
    # a path that does not exist is refused, not taken for the shipped policy of its name
    (tmp_path / "default").rmdir()
    for path in ("./default", Path("default")):
        with pytest.raises(PolicyError, match="no such folder"):
            load_policy(path)


def test_a_shipped_policy_without_its_checksums_is_refused(tmp_path, monkeypatch):
    """Every shipped policy is checked on load: one whose checksums.json is gone (its files
    then unchecked: an edited policy.json loaded) is refused by name; a user's own folder
    without checksums still loads."""
    import mahru_gym.policies.loading as loading

    shipped = tmp_path / "shipped"
    shutil.copytree(loading.SHIPPED_DIR / "calm", shipped / "calm")
    (shipped / "calm" / "checksums.json").unlink()
    monkeypatch.setattr(loading, "SHIPPED_DIR", shipped)
    with pytest.raises(PolicyError, match="shipped policy folder .* missing checksums.json"):
        load_policy("calm")
    own = tmp_path / "own"
    shutil.copytree(shipped / "calm", own)
    assert load_policy(own).env_id == "MahruWalkRobust-v0"


@pytest.mark.parametrize(
    "name", ["default", "calm", "foothold", "timing", "symmetric", "robust_v1", "lean"]
)
def test_the_shipped_policy_loads_checks_its_checksum_and_walks(name):
    assert name in shipped_names()
    policy = load_policy(name)
    env = policy.make_env(
        pushes=False,
        randomize=False,
        terrain_amplitude_m=0.0,
        command=(0.2, 0.0, 0.0),
        episode_s=3.0,
    )
    policy.check_env(env)
    obs, _ = env.reset(seed=0)
    while True:
        obs, _, term, trunc, info = env.step(policy.predict(obs)[0])
        if term or trunc:
            break
    assert not term, info["failure_detail"]
    assert np.isclose(info["sim_time"], 3.0)


# what a push trial is, but for its phases (held-out protocols share them with the default)
PUSH_SCENARIO_KEYS = (
    "command",
    "push_directions",
    "push_duration_s",
    "push_tol_ns",
    "push_max_ns",
    "push_warmup_s",
    "push_settle_s",
    "seed",
)


def test_the_held_out_push_protocol_is_the_default_one_at_the_phases_between():
    """configs/eval/offset_phases.yaml checks a result chosen on the default protocol: the same
    pushes, at phases disjoint from the default's and halfway between them."""
    from mahru_gym.evaluation import load_protocol

    default = load_protocol(ROOT / "configs" / "eval" / "default.yaml")
    held_out = load_protocol(ROOT / "configs" / "eval" / "offset_phases.yaml")
    np.testing.assert_allclose(np.array(held_out.push_phases) - default.push_phases, 1 / 16)
    for key in PUSH_SCENARIO_KEYS:
        assert getattr(held_out, key) == getattr(default, key), key
    assert held_out.terrain_amplitudes_m == () and held_out.nominal_paths == ()


def test_the_evaluation_never_runs_calm_episodes():
    """A policy trained with `calm_episode_prob` is evaluated under the protocol's conditions:
    a calm episode would flatten a terrain walk's ground. Mutation caught (seen failing): the
    protocol kwargs without `calm_episode_prob: 0`."""
    from mahru_gym import evaluation

    protocol = evaluation.load_protocol(ROOT / "configs" / "eval" / "tiny.yaml")
    evaluation._ENVS.clear()
    kwargs = {"calm_episode_prob": 1.0, "episode_s": 10.0}
    res = evaluation.evaluate(
        ["zero"], "MahruWalk-v0", kwargs, protocol, parts=("terrain",), progress=False
    )
    assert res["controllers"]["zero"]["terrain"]
    envs = list(evaluation._ENVS.values())
    assert envs and all(e.unwrapped.config.calm_episode_prob == 0.0 for e in envs)
    assert all(e.unwrapped.config.terrain_amplitude_m == 0.01 for e in envs)
    evaluation._ENVS.clear()


def test_a_randomized_protocol_gives_every_controller_the_same_drawn_robot():
    """`randomize: true` runs the push and terrain trials on a robot drawn from the trial's seed:
    the same robot in every env (so for every controller and worker), not the nominal one; the
    nominal walks stay nominal. Mutation caught (seen failing): the terrain env without the
    protocol's `randomize`; the push env without it."""
    import dataclasses

    from mahru_gym import evaluation

    protocol = dataclasses.replace(
        evaluation.load_protocol(ROOT / "configs" / "eval" / "tiny.yaml"), randomize=True, seed=3
    )
    nominal = gym.make("MahruWalk-v0").unwrapped.model
    evaluation._ENVS.clear()
    evaluation.evaluate(
        ["zero", "stabilizer"], "MahruWalk-v0", {}, protocol, parts=("terrain",), progress=False
    )
    envs = list(evaluation._ENVS.values())
    assert envs and all(e.unwrapped.config.randomize for e in envs)
    drawn = envs[0].unwrapped.model.body_mass.copy()
    assert np.abs(drawn - nominal.body_mass).max() > 1e-3
    evaluation._ENVS.clear()
    # another env (another worker process, another controller) draws the same robot from the
    # trial's seed, in the push env as in the terrain one
    push = gym.make("MahruWalk-v0", **evaluation.push_env_kwargs({}, protocol))
    push.reset(seed=protocol.seed + 1)
    _, info = push.reset(seed=protocol.seed)
    assert push.unwrapped.config.randomize and info["randomization"]["latency_s"] > 0.0
    np.testing.assert_array_equal(push.unwrapped.model.body_mass, drawn)
    assert not evaluation.flat_env_kwargs({"randomize": True})["randomize"]  # nominal walks
    with pytest.raises(ConfigError, match="randomize"):
        Protocol(randomize="yes")
    with pytest.raises(ConfigError, match="seed"):
        Protocol(seed=-1)


def test_the_randomized_protocol_is_the_default_ones_pushes_on_a_drawn_robot():
    from mahru_gym.evaluation import load_protocol

    default = load_protocol(ROOT / "configs" / "eval" / "default.yaml")
    rand = load_protocol(ROOT / "configs" / "eval" / "randomized.yaml")
    assert rand.randomize and not default.randomize
    for key in ("push_phases", *PUSH_SCENARIO_KEYS):
        assert getattr(rand, key) == getattr(default, key), key
    assert rand.terrain_amplitudes_m == () and rand.nominal_paths == () == rand.nominal_commands


def test_the_baselines_run_without_the_policys_action_deadband_and_filter():
    """`action_deadband` and `action_filter_hz` belong to a trained policy's action interface:
    the stabilizer runs in the policy's env without them (else its corrections shrink, or lag
    behind a second low-pass beside its own), the policy with them. Mutation caught (seen
    failing): the baselines in the policy's env as it is."""
    from mahru_gym import evaluation

    protocol = evaluation.load_protocol(ROOT / "configs" / "eval" / "tiny.yaml")
    evaluation._ENVS.clear()
    kwargs = {"action_deadband": 0.3, "action_filter_hz": 5.0, "episode_s": 10.0}
    evaluation.evaluate(
        ["stabilizer"], "MahruWalk-v0", kwargs, protocol, parts=("nominal",), progress=False
    )
    envs = list(evaluation._ENVS.values())
    assert envs and all(e.unwrapped.config.action_deadband == 0.0 for e in envs)
    # nor the policy's action filter (a second low-pass in the stabilizer's loop)
    assert all(e.unwrapped.config.action_filter_hz == 0.0 for e in envs)
    assert evaluation.controller_env_kwargs("runs/x", kwargs)["action_deadband"] == 0.3
    assert evaluation.controller_env_kwargs("runs/x", kwargs)["action_filter_hz"] == 5.0
    evaluation._ENVS.clear()


def test_evaluate_renders_a_push_video_headless(tmp_path):
    """`--video` works without MUJOCO_GL in the environment (it picks EGL before MuJoCo's first
    import), also written `--video=FILE` (which once was not seen, and failed after the
    evaluation). Breakage caught: setting it inside the video function, after the import."""
    import os

    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    out = tmp_path / "push.mp4"
    cmd = [
        sys.executable, "-m", "training.evaluate", "--policy", "calm", "--no-baselines",
        "--protocol", str(ROOT / "configs" / "eval" / "tiny.yaml"), "--parts", "nominal",
        f"--video={out}", "--video-impulse", "5", "--video-direction", "forward",
    ]  # fmt: skip
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "5 N s push forward at 4 s: no fall by the walk's end at 8.0 s" in proc.stderr
    import imageio.v3 as iio

    frames = iio.imread(out)
    assert frames.shape[0] >= 150 and frames.shape[1:] == (480, 640, 3)  # 8 s at 25 fps
    assert frames.std() > 5.0  # a rendered scene, not a blank image


def test_a_protocol_command_beyond_the_step_limits_is_refused_before_any_trial():
    """A command the env would refuse fails up front with its name, not from a worker after
    the other parts ran (the default protocol's 'left' once asked for 0.1 m/s, clipped)."""
    from mahru_gym import evaluation

    bad = Protocol(nominal_commands=(("left", 0.0, 0.1, 0.0),), workers=1)
    with pytest.raises(ConfigError, match=r"nominal_commands left: vy = 0.1 is beyond"):
        evaluation.evaluate(["zero"], "MahruWalk-v0", {}, bad, parts=("push",), progress=False)


def _broken_copy(run_dir: Path, tmp_path: Path, name: str, damage) -> Path:
    d = tmp_path / name
    shutil.copytree(run_dir, d)
    damage(d / "checkpoint")
    return d


@pytest.mark.parametrize(
    ("case", "damage", "message"),
    [
        ("no-state", lambda ck: (ck / "state.json").unlink(), "state.json is missing"),
        ("bad-state", lambda ck: (ck / "state.json").write_text("{bad"), "not JSON"),
        ("list-state", lambda ck: (ck / "state.json").write_text("[1]"), "(got [1])"),
        (  # past any run's count (a NumPy seed error deep in SB3 before)
            "steps-past-any-run",
            lambda ck: (ck / "state.json").write_text(
                '{"num_timesteps": 100000000000, "curriculum": {"level": 0, "window": []}}'
            ),
            "num_timesteps in [0, 106400000] (got num_timesteps 100000000000)",
        ),
        (
            "level-past-curriculum",
            lambda ck: (ck / "state.json").write_text(
                '{"num_timesteps": 128, "curriculum": {"level": 99, "window": []}}'
            ),
            "curriculum level 99",
        ),
        (
            "truncated-normalizer",
            lambda ck: (ck / "vecnormalize.pkl").write_bytes(b"\x80\x04junk"),
            "vecnormalize.pkl is missing or unreadable",
        ),
        (
            "truncated-model",
            lambda ck: (ck / "model.zip").write_bytes(b"not a zip"),
            "model.zip cannot be loaded",
        ),
    ],
)
def test_a_broken_checkpoint_is_refused_by_name_on_resume(
    run_dir, tmp_path, capsys, case, damage, message
):
    """Each used to end in a raw traceback (FileNotFoundError, JSONDecodeError, IndexError in
    the curriculum, UnpicklingError, SB3's zip error)."""
    d = _broken_copy(run_dir, tmp_path, case, damage)
    assert train_main(["--resume", str(d), "--no-progress"]) == 2
    assert message in capsys.readouterr().err


def test_a_resume_refuses_an_env_change_that_alters_the_spaces(run_dir, capsys):
    argv = ["--resume", str(run_dir), "--set", "env_kwargs.foothold_residual=true"]
    assert train_main([*argv, "--no-progress"]) == 2
    assert "needs a new run" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--set", "seed=[1"], "--set seed: the value is not valid YAML"),
        (["--set", "ppo={n_steps: 64"], "--set ppo: the value is not valid YAML"),
        (["--resume", "RUN"], "--config with --resume"),
    ],
)
def test_bad_command_lines_are_refused_by_name(run_dir, tmp_path, capsys, argv, message):
    argv = [str(run_dir) if a == "RUN" else a for a in argv]
    base = ["--config", str(SMOKE), "--run-dir", str(tmp_path / "x")]
    if "--resume" in argv:
        base = ["--config", str(SMOKE)]
    assert train_main([*base, *argv, "--no-progress"]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_a_run_folder_under_a_file_is_refused_by_name(tmp_path, capsys):
    (tmp_path / "afile").write_text("")
    argv = ["--config", str(SMOKE), "--run-dir", str(tmp_path / "afile" / "run")]
    assert train_main([*argv, "--no-progress"]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err


def test_a_policy_of_another_env_or_a_bad_env_config_is_refused_on_load(tmp_path):
    """`policy.json` names one of this project's envs and a valid config of it: a CartPole-v1
    policy (any registered id used to pass) or an unknown env key (found only at the first
    `gymnasium.make`) is a `PolicyError` when loaded."""
    from mahru_gym.policies.loading import SHIPPED_DIR

    src = SHIPPED_DIR / "calm"
    for meta_change, message in (
        ({"env_id": "CartPole-v1"}, "env_id 'CartPole-v1' is not one of this project's envs"),
        ({"env_kwargs": {"foo": 1}}, "env_kwargs: .*foo"),
        ({"env_kwargs": {"episode_s": -1.0}}, r"env_kwargs: episode_s = -1.0 is out of range"),
    ):
        d = tmp_path / "p"
        shutil.rmtree(d, ignore_errors=True)
        shutil.copytree(src, d)
        (d / "checksums.json").unlink()
        meta = json.loads((d / "policy.json").read_text())
        (d / "policy.json").write_text(json.dumps({**meta, **meta_change}))
        with pytest.raises(PolicyError, match=message):
            load_policy(d)
    # the env's keyword arguments that are no config keys still load (the trainer writes them)
    meta = json.loads((src / "policy.json").read_text())
    extra = {"render_mode": "rgb_array", "width": 320, "config": str(ROOT / "configs/env.yaml")}
    (d / "policy.json").write_text(
        json.dumps({**meta, "env_kwargs": {**meta["env_kwargs"], **extra}})
    )
    assert load_policy(d).env_kwargs["width"] == 320
