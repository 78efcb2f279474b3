"""`benchmarks/push_failure.py`: its angles and one fall and one survival, on the simulator."""

import json
import math

import gymnasium as gym
import numpy as np
import pytest

from mahru_gym.evaluation import Protocol, make_controller, push_env_kwargs, spec_policies
from mahru_gym.policies import load_policy
from mahru_gym.policies.loading import PolicyError
from tests.conftest import load_benchmark


def _rot(axis: int, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def test_zyx_angles_invert_the_composition():
    pf = load_benchmark("push_failure")
    yaw, pitch, roll = 0.7, -0.3, 0.2
    r = _rot(2, yaw) @ _rot(1, pitch) @ _rot(0, roll)
    np.testing.assert_allclose(pf.zyx_angles(r.ravel()), (yaw, pitch, roll), atol=1e-12)
    # leaning forward (the body's x axis pointing down) is a positive pitch
    x_axis = _rot(1, 0.4) @ np.array([1.0, 0.0, 0.0])
    assert x_axis[2] < 0 and pf.zyx_angles(_rot(1, 0.4).ravel())[1] > 0


def test_a_hard_push_falls_after_it_and_a_light_one_survives():
    pf = load_benchmark("push_failure")
    p = Protocol(push_warmup_s=1.5, push_settle_s=2.0, workers=1)
    env = gym.make("MahruWalk-v0", **push_env_kwargs({}, p))
    zero = make_controller("zero", env)
    hard = pf.failure_row(env, zero, 40.0, "forward", 0.25, p)
    assert not hard["survived"] and "pelvis" in hard["reason"]
    assert 0.0 < hard["t_fall_s"] <= 2.1  # within the settle time after the push began
    assert max(abs(hard["roll_rad"]), abs(hard["pitch_rad"])) > 0.5  # tipped over
    assert pf.failure_row(env, zero, 2.0, "forward", 0.25, p) == {
        "impulse_ns": 2.0,
        "survived": True,
    }


def test_a_json_from_another_machine_rebuilds_its_policy_by_the_name_it_was_given(tmp_path, capsys):
    """The shipped `evaluation.json` keys its policy by the folder it was evaluated in, a path
    of the machine that wrote it: the controller is rebuilt from the given name instead, and
    says so; a folder that is here but does not load is an error, not a reason to try another
    policy."""
    pf = load_benchmark("push_failure")
    shipped = load_policy("default")
    env = gym.make(shipped.env_id, **shipped.env_kwargs)
    gone = "/nonexistent/elsewhere/mahru_gym/policies/shipped/default"
    policy = pf.rebuild_controller(gone, "default", env, "E.json")
    assert policy.folder == shipped.folder and type(policy) is type(shipped)
    assert f"note: E.json: {gone!r} is not on this machine" in capsys.readouterr().err
    assert pf.rebuild_controller("zero", "zero", env).__class__.__name__ == "ZeroResidual"
    assert spec_policies("stabilized:mean:/a+/b") == ["/a", "/b"]
    assert spec_policies("stabilizer") == []
    with pytest.raises(PolicyError, match=r"E.json: the folder .* is not on this machine, and "
                       r"the name it was given, 'not_a_policy', does not load"):  # fmt: skip
        pf.rebuild_controller(gone, "not_a_policy", env, "E.json")
    with pytest.raises(PolicyError, match="no such folder"):
        pf.rebuild_controller(gone, gone, env)
    broken = tmp_path / "run"  # here, but no model: its own error, not `default`
    broken.mkdir()
    with pytest.raises(PolicyError, match=str(broken)):
        pf.rebuild_controller(str(broken), "default", env)


def test_the_cli_runs_a_moved_shipped_evaluation(tmp_path, monkeypatch, capsys):
    """`push_failure.py --eval` on the shipped `default` evaluation with its folder moved to a
    path that is not here: the policy's row runs (one trial)."""
    pf = load_benchmark("push_failure")
    src = load_policy("default").folder / "evaluation.json"
    data = json.loads(src.read_text())
    spec = next(k for k, v in data["names"].items() if v == "default")
    moved = "/nonexistent/elsewhere/default"
    text = src.read_text().replace(json.dumps(spec), json.dumps(moved))
    (tmp_path / "e.json").write_text(text)
    out = tmp_path / "rows.json"
    argv = ["push_failure.py", "--eval", str(tmp_path / "e.json"), "--controllers", "default",
            "--directions", "left", "--phases", "0", "--json", str(out)]  # fmt: skip
    monkeypatch.setattr("sys.argv", argv)
    pf.main()
    rows = json.loads(out.read_text())["rows"]
    assert [(r["controller"], r["direction"], r["phase"]) for r in rows] == [
        ("default", "left", 0.0)
    ]
    assert "rebuilt from its given name 'default'" in capsys.readouterr().err
