"""`benchmarks/bench_env.py`'s `replayed_physics`: the env step against its own physics replayed
raw. Its denominator is a claim that the replay is the walk's physics, so the replay has to end
where the walk ended, bit for bit, on both paths, through resets and pushes; and a recording that
leaves out part of what `mj_step` reads must be caught, not timed."""

from __future__ import annotations

import os

import gymnasium as gym
import mujoco
import pytest

from mahru_gym import native

from .conftest import load_benchmark

bench = load_benchmark("bench_env")


def check(out: dict, steps: int) -> None:
    assert out["env_step_us"] > out["replayed_physics_us"] > 0
    assert out["ratio env / replayed"] == pytest.approx(
        out["env_step_us"] / out["replayed_physics_us"]
    )
    assert 1.0 < out["ratio env / replayed"] < 20.0


def test_replay_is_the_walks_physics_through_pushes_and_resets():
    # random actions on rough ground with pushes and actuation latency: several episodes end
    # (the replay runs before each reset: that episode's terrain), ticks split into segments
    env = gym.make("MahruWalkRobust-v0", push_interval_min_s=0.3, push_interval_max_s=0.5)
    out = bench.replayed_physics(env, 120, "uniform", seed=1)
    check(out, 120)
    assert out["episodes ended"] >= 1


def test_a_recording_that_misses_the_controls_is_caught(monkeypatch):
    # the state without the servo-target rates (`ctrl`) and the warm start: another walk
    env = gym.make("MahruWalk-v0")
    monkeypatch.setattr(
        bench, "_STATE", int(mujoco.mjtState.mjSTATE_PHYSICS) | int(mujoco.mjtState.mjSTATE_TIME)
    )
    with pytest.raises(RuntimeError, match="replayed physics parted"):
        bench.replayed_physics(env, 30, "zero")


@pytest.mark.skipif(os.environ.get(native.SKIP_ENV) == "1", reason=f"{native.SKIP_ENV}=1")
def test_replay_on_the_compiled_path():
    native.build()
    for env_id, mode in (("MahruWalk-v0", "zero"), ("MahruWalkRobust-v0", "uniform")):
        out = bench.replayed_physics(gym.make(env_id, native_ik=True), 60, mode, seed=2)
        check(out, 60)
