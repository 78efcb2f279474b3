"""The trainer's `env_kwargs.native_ik: auto` (`training.train.resolve_native_ik`): the compiled
path where the core loads (compiled first where missing), the Python path with the reason where
it does not; the choice recorded in the run's `config.yaml`, left out of its `policy.json`."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
import yaml

from mahru_gym import native
from mahru_gym.config import load_yaml
from mahru_gym.policies import load_policy
from mahru_gym.policies.ensemble import EnsemblePolicy
from training.callbacks import Curriculum
from training.config import train_config_from_mapping
from training.train import check_envs, resolve_native_ik
from training.train import main as train_main

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "configs" / "train" / "smoke.yaml"
NO_CORE = os.environ.get(native.SKIP_ENV) == "1"


def smoke(run_dir: Path, *sets: str) -> list[str]:
    argv = ["--config", str(SMOKE), "--run-dir", str(run_dir), "--no-progress"]
    for s in sets:
        argv += ["--set", s]
    return argv


def test_usable_says_why_not_where_no_compiler_is_found(tmp_path, monkeypatch):
    monkeypatch.setenv("MAHRU_GYM_NATIVE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("CXX", str(tmp_path / "no-such-c++"))
    monkeypatch.delenv(native.SKIP_ENV, raising=False)
    ok, why = native.usable(verbose=False)
    assert not ok
    assert "no C++ compiler" in why and "no-such-c++" in why
    assert not list((tmp_path / "cache").rglob("*.so"))  # nothing half-built left behind


def script(path: Path, text: str) -> Path:
    path.write_text(text)
    path.chmod(0o755)
    return path


def test_usable_says_why_not_where_the_compiler_cannot_run_or_fails(tmp_path, monkeypatch):
    monkeypatch.setenv("MAHRU_GYM_NATIVE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv(native.SKIP_ENV, raising=False)
    # an executable without its #! line: the OS refuses to run it (an OSError, not a failure)
    monkeypatch.setenv("CXX", str(script(tmp_path / "no-shebang", "echo hi\n")))
    ok, why = native.usable(verbose=False)
    assert not ok and why.startswith("cannot run the C++ compiler")
    # a compiler that fails: its error line, not just the header, and where the rest is
    failing = "#!/bin/sh\necho 'ik_core.cpp:1: fatal error: Python.h: No such file'\nexit 1\n"
    monkeypatch.setenv("CXX", str(script(tmp_path / "failing-c++", failing)))
    ok, why = native.usable(verbose=False)
    assert not ok and "fatal error: Python.h" in why and native.BUILD_HINT in why
    assert not list((tmp_path / "cache").rglob("*.so"))


def test_usable_says_no_without_trying_under_the_skip_variable(monkeypatch):
    monkeypatch.setenv(native.SKIP_ENV, "1")
    assert native.usable(verbose=False) == (False, "MAHRU_GYM_SKIP_NATIVE=1")


def test_auto_without_a_core_trains_on_the_python_path(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv(native.SKIP_ENV, "1")
    d = tmp_path / "run"
    assert train_main(smoke(d, "env_kwargs.native_ik=auto")) == 0
    assert "native_ik = auto: the Python path (MAHRU_GYM_SKIP_NATIVE=1)" in capsys.readouterr().err
    assert yaml.safe_load((d / "config.yaml").read_text())["env_kwargs"]["native_ik"] is False
    assert "native_ik" not in json.loads((d / "policy.json").read_text())["env_kwargs"]


@pytest.mark.skipif(NO_CORE, reason="MAHRU_GYM_SKIP_NATIVE=1")
def test_auto_with_the_core_trains_compiled_and_its_policy_runs_on_either_path(tmp_path, capsys):
    d = tmp_path / "run"
    assert train_main(smoke(d, "env_kwargs.native_ik=auto")) == 0
    assert "native_ik = auto: the compiled core (" in capsys.readouterr().err
    assert yaml.safe_load((d / "config.yaml").read_text())["env_kwargs"]["native_ik"] is True
    meta = json.loads((d / "policy.json").read_text())
    assert "native_ik" not in meta["env_kwargs"]
    policy = load_policy(d)
    for compiled in (False, True):  # an evaluation picks the path; the env is the same
        env = policy.make_env(native_ik=compiled)
        assert env.unwrapped.config.native_ik is compiled
        policy.check_env(env)
        obs, _ = env.reset(seed=0)
        obs, *_ = env.step(policy.predict(obs, deterministic=True)[0])
        env.close()
    # a resumed chunk keeps the run's recorded choice: no second resolution
    assert train_main(["--resume", str(d), "--set", "total_timesteps=384", "--no-progress"]) == 0
    assert "native_ik = auto" not in capsys.readouterr().err
    assert yaml.safe_load((d / "config.yaml").read_text())["env_kwargs"]["native_ik"] is True


@pytest.mark.parametrize("value", ["fast", "1"])
def test_a_native_ik_other_than_a_bool_or_auto_is_refused_before_a_run_folder(
    value, tmp_path, capsys
):
    d = tmp_path / "run"
    assert train_main(smoke(d, f"env_kwargs.native_ik={value}")) == 2
    err = capsys.readouterr().err
    assert "env_kwargs.native_ik: expected true, false or auto" in err
    assert not d.exists()


def test_native_ik_true_where_the_core_does_not_load_names_both_remedies(
    tmp_path, monkeypatch, capsys
):
    monkeypatch.setenv("MAHRU_GYM_NATIVE_DIR", str(tmp_path / "empty-cache"))
    monkeypatch.setattr(native, "_loaded", None)  # (a core loaded by an earlier test)
    d = tmp_path / "run"
    assert train_main(smoke(d, "env_kwargs.native_ik=true")) == 2
    err = capsys.readouterr().err
    assert "env_kwargs.native_ik = true: the compiled IK is not built" in err
    assert "--set env_kwargs.native_ik=false" in err
    assert not d.exists()


def test_a_policy_json_that_names_native_ik_loads_without_it(tmp_path, monkeypatch):
    """An older run's policy.json (or a config.yaml) with `native_ik: true`: the policy's env is
    the Python path's, and it averages with a policy trained on the Python path."""
    monkeypatch.setenv(native.SKIP_ENV, "1")
    runs = []
    for name in ("a", "b"):
        d = tmp_path / name
        assert train_main(smoke(d, "total_timesteps=128")) == 0
        runs.append(d)
    meta = json.loads((runs[0] / "policy.json").read_text())
    meta["env_kwargs"]["native_ik"] = True
    (runs[0] / "policy.json").write_text(json.dumps(meta))
    policy = load_policy(runs[0])
    assert "native_ik" not in policy.env_kwargs
    assert policy.make_env().unwrapped.config.native_ik is False
    EnsemblePolicy([policy, load_policy(runs[1])])  # the same env: no "must share their env"


@pytest.mark.parametrize(
    "config", sorted((ROOT / "configs" / "train").glob("*.yaml")), ids=lambda p: p.name
)
def test_every_training_config_builds_its_env_at_every_level(config, monkeypatch):
    """configs/train/*.yaml as the trainer reads them (`native_ik: auto` resolved, here to the
    Python path): each env config valid at every curriculum level (`check_envs`)."""
    monkeypatch.setenv(native.SKIP_ENV, "1")
    cfg = resolve_native_ik(train_config_from_mapping(load_yaml(config)))
    assert cfg.env_kwargs.get("native_ik", False) is False
    check_envs(cfg, Curriculum(cfg, level=cfg.curriculum_start))
