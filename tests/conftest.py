"""Shared builders for the walking tests (docs/METHOD.md §10 scenario unless stated otherwise)."""

from __future__ import annotations

import importlib.util
import signal
from pathlib import Path

import numpy as np
import pytest

from mahru_gym.walking.config import FootstepLimits, GaitConfig
from mahru_gym.walking.footsteps import Footstep, FootstepList
from mahru_gym.walking.generator import PatternGenerator
from mahru_gym.walking.planner import footsteps_from_commands

LIMITS = FootstepLimits()


def load_benchmark(name: str):
    """The module of `benchmarks/<name>.py` (the benchmarks are scripts, not a package)."""
    path = Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def start_feet(dx: float = 0.0, dy: float = 0.0, width: float = 0.18):
    return Footstep("left", dx, dy + width / 2, 0.0), Footstep("right", dx, dy - width / 2, 0.0)


def straight_generator(
    steps: int = 10,
    step: float = 0.2,
    gait: GaitConfig | None = None,
    shift: tuple[float, float] = (0.0, 0.0),
    com_xy=None,
    zmp_xy=None,
) -> PatternGenerator:
    """The §9 scenario: `steps` steps of `step` m (plus the closing step), run to the end."""
    gait = gait or GaitConfig()
    left, right = start_feet(*shift, width=gait.step_width)
    feet = footsteps_from_commands(
        left, right, [(step / gait.step_duration, 0, 0)] * steps, "right", gait
    )
    gen = PatternGenerator(
        gait, FootstepList(left, right, feet, LIMITS, gait.step_width), com_xy=com_xy, zmp_xy=zmp_xy
    )
    gen.run_to_end()
    return gen


def x_sequence_generator(
    xs: list[float], gait: GaitConfig | None = None, yaw: float = 0.0
) -> PatternGenerator:
    """Walk whose support feet s_0, s_1, ... have the sagittal positions `xs` (§12.5), facing
    world x, or with every foothold turned by `yaw` [rad] about the world z axis."""
    gait = gait or GaitConfig()
    w = gait.step_width / 2
    c, s = np.cos(yaw), np.sin(yaw)

    def foot(side: str, x: float, y: float) -> Footstep:
        return Footstep(side, c * x - s * y, s * x + c * y, yaw)

    left, right = foot("left", xs[0], w), foot("right", xs[0], -w)
    # s_0 is the stance start foot (left, the right foot moves first); landings alternate.
    sides = ["right", "left"]
    feet = [foot(sides[i % 2], x, -w if i % 2 == 0 else w) for i, x in enumerate(xs[1:])]
    gen = PatternGenerator(gait, FootstepList(left, right, feet, LIMITS, gait.step_width))
    gen.run_to_end()
    return gen


def boundary_states(gen: PatternGenerator) -> np.ndarray:
    """`X_0..X_N` (N+1, 2, 2) from the emitted phases."""
    w = gen.omega
    xs = [np.stack([w * (p.com_start - p.zmp_coeffs[4]), p.com_vel_start]) for p in gen.phases]
    xs.append(gen.boundary_state[0])
    return np.stack(xs)


def dense(gen: PatternGenerator, per_phase: int = 200):
    """Per-phase dense samples: list of (phase, tau, evaluate(tau))."""
    out = []
    for p in gen.phases:
        tau = np.linspace(0.0, p.duration, per_phase)
        out.append((p, tau, p.evaluate(tau)))
    return out


def saved_evaluations(tmp_path: Path, results: list[list[float]]):
    """An `eval/evaluations.npz` of evaluations at steps 100, 200, ... with these per-episode
    `results` (EvalCallback's file), and a fresh `EvalCallback` of as many episodes (on a
    CartPole env it never steps): `(log folder, callback)`."""
    import gymnasium as gym
    from stable_baselines3.common.callbacks import EvalCallback
    from stable_baselines3.common.vec_env import DummyVecEnv

    log = tmp_path / "eval"
    log.mkdir()
    np.savez(
        log / "evaluations.npz",
        timesteps=[100 * (k + 1) for k in range(len(results))],
        results=results,
        ep_lengths=[[10] * len(r) for r in results],
    )
    env = DummyVecEnv([lambda: gym.make("CartPole-v1")])
    return log, EvalCallback(env, n_eval_episodes=len(results[0]))


@pytest.fixture
def python_sigint():
    """Python's own SIGINT handler for the test (pytest may have been started with SIGINT
    ignored, by a non-interactive shell), the one before it restored after."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, before)


@pytest.fixture(scope="session")
def smoke_run(tmp_path_factory) -> Path:
    """One `configs/train/smoke.yaml` run (256 steps), trained once for the session; tests that
    resume or edit it copy it first."""
    from training.train import main as train_main

    d = tmp_path_factory.mktemp("smoke") / "run"
    smoke = Path(__file__).resolve().parents[1] / "configs" / "train" / "smoke.yaml"
    assert train_main(["--config", str(smoke), "--run-dir", str(d), "--no-progress"]) == 0
    return d


@pytest.fixture(scope="session")
def nominal_gen() -> PatternGenerator:
    return straight_generator()


def recording(env):
    """`env` in a wrapper that keeps the last action reaching it (`.last`) and every one
    (`.actions`): to compare a rule in the training loop with its policy wrapper."""
    import gymnasium as gym

    class Recording(gym.Wrapper):
        actions: list

        def step(self, action):
            self.last = np.array(action)
            self.__dict__.setdefault("actions", []).append(self.last)
            return self.env.step(action)

    return Recording(env)
