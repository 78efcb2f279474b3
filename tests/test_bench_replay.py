"""`benchmarks/bench_env.py`'s `replayed_physics`: the env step against its own physics replayed
raw. Its denominator is a claim that the replay is the walk's physics, so every replayed call
has to end where the next one was recorded to start, bit for bit, on both paths, through resets
and pushes; and a recording that leaves out part of what `mj_step` reads must be caught, not
timed."""

from __future__ import annotations

import os

import gymnasium as gym
import mujoco
import pytest

from mahru_gym import native

from .conftest import load_benchmark

bench = load_benchmark("bench_env")


def check(out: dict) -> None:
    assert out["env_step_us"] > out["replayed_physics_us"] > 0
    assert out["ratio env / replayed"] == pytest.approx(
        out["env_step_us"] / out["replayed_physics_us"]
    )
    assert 1.0 < out["ratio env / replayed"] < 20.0
    assert out["steps without physics"] == 0


PUSHY = {"push_interval_min_s": 0.3, "push_interval_max_s": 0.5}  # a push every few steps


def test_replay_is_the_walks_physics_through_pushes_and_resets():
    # random actions on rough ground with pushes and actuation latency: several episodes end
    # (the replay runs before each reset: that episode's terrain), ticks split into segments
    env = gym.make("MahruWalkRobust-v0", **PUSHY)
    out = bench.replayed_physics(env, 120, "uniform", seed=1)
    check(out)
    assert out["episodes ended"] >= 1


_S = mujoco.mjtState


@pytest.mark.parametrize(
    "left_out, env_id",
    [
        (_S.mjSTATE_CTRL, "MahruWalk-v0"),  # the servo-target rates
        (_S.mjSTATE_WARMSTART, "MahruWalk-v0"),
        (_S.mjSTATE_XFRC_APPLIED, "MahruWalkRobust-v0"),  # the pushes
    ],
)
def test_a_recording_that_misses_what_the_physics_reads_is_caught(monkeypatch, left_out, env_id):
    # each replayed call must end where the next was recorded to start: a piece of the state
    # left out of the recording parts the replay from the walk at the next call
    env = gym.make(env_id, **(PUSHY if "Robust" in env_id else {}))
    monkeypatch.setattr(bench, "_STATE", int(_S.mjSTATE_INTEGRATION) & ~int(left_out))
    with pytest.raises(RuntimeError, match="replayed physics parted"):
        bench.replayed_physics(env, 60, "uniform" if "Robust" in env_id else "zero")


@pytest.mark.skipif(os.environ.get(native.SKIP_ENV) == "1", reason=f"{native.SKIP_ENV}=1")
def test_replay_on_the_compiled_path():
    native.build()
    for env_id, mode, kwargs in (
        ("MahruWalk-v0", "zero", {}),
        ("MahruWalkRobust-v0", "uniform", PUSHY),  # pushes split the compiled ticks
    ):
        out = bench.replayed_physics(gym.make(env_id, native_ik=True, **kwargs), 80, mode, seed=2)
        check(out)
