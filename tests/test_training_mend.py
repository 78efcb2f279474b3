"""The trainer's bookkeeping around a curriculum, its evaluations and its checkpoints (found by
a review): episodes in progress when the level rose, the evaluation env's level, the resumed
evaluation history and a kill inside a checkpoint save."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from stable_baselines3.common.callbacks import EvalCallback

from tests.conftest import saved_evaluations
from training.callbacks import Curriculum, TrainingCallback, recover_checkpoint
from training.config import train_config_from_mapping
from training.train import main as train_main
from training.train import restore_eval_history

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "configs" / "train" / "smoke.yaml"


class _Envs:
    """A vector env's stand-in: counts and records `env_method("set_config", ...)` calls; its
    envs' `config` has the time limit `episode_s`."""

    def __init__(self, n: int, episode_s: float = 20.0) -> None:
        self.num_envs, self.calls, self.episode_s = n, [], episode_s

    def env_method(self, name, **kw):
        self.calls.append((name, kw))

    def get_attr(self, name):
        assert name == "config"
        return [SimpleNamespace(episode_s=self.episode_s)] * self.num_envs


class _Logger:
    def record(self, *a, **k):
        pass


def _callback(n_envs: int, window: int, episode_s: float = 20.0):
    levels = [{"push_impulse_max_ns": float(5 * (k + 1))} for k in range(3)]
    cfg = train_config_from_mapping(
        {
            "env_id": "MahruWalkRobust-v1",
            "curriculum": levels,
            "curriculum_window": window,
            "curriculum_success": 1.0,
            "checkpoint_every": 10**8,
        }
    )
    train_envs, eval_envs = _Envs(n_envs, episode_s), _Envs(1, episode_s)
    cb = TrainingCallback(cfg, Path("unused"), Curriculum(cfg), eval_env=eval_envs)
    cb.model = SimpleNamespace(logger=_Logger(), num_timesteps=0, get_env=lambda: train_envs)
    cb.num_timesteps = 0
    cb._on_training_start()
    return cb, train_envs, eval_envs


def _step(cb, dones):
    infos = [{"sim_time": 1.0, "calm": False} for _ in dones]
    cb.locals = {"infos": infos, "dones": np.array(dones)}
    cb._on_step()


def test_pushes_count_only_where_the_time_limit_leaves_their_settling_window():
    """A push counts as survived after 3 s standing and as lost at a fall within them; one
    whose 3 s the episode's time limit cuts counted when the robot fell and never when it
    stood, so the logged survival rate read low. Now such a push is left out either way."""
    cb, _, _ = _callback(n_envs=2, window=100, episode_s=10.0)

    def step(t, pushes, dones, failures):
        infos = [
            {"sim_time": t, "calm": False, "push": p, "failure": f}
            for p, f in zip(pushes, failures, strict=True)
        ]
        cb.locals = {"infos": infos, "dones": np.array(dones)}
        cb._on_step()

    early = {"start_s": 2.0, "duration_s": 0.1, "impulse_ns": 10.0}  # settles by 5.1 s
    late = {"start_s": 8.0, "duration_s": 0.1, "impulse_ns": 12.0}  # 11.1 s > the 10 s limit
    step(2.05, [early, late | {"start_s": 2.0}], [False, False], [None, None])
    step(5.2, [None, None], [False, False], [None, None])
    assert cb.survived == [10.0, 12.0] and cb.lost == []
    step(8.05, [late, late], [False, False], [None, None])
    step(9.0, [None, None], [True, False], ["fell", None])  # env 0 falls, env 1 stands on
    step(10.0, [None, None], [False, True], [None, None])  # env 1's time limit
    assert cb.survived == [10.0, 12.0] and cb.lost == []  # the late pushes are left out
    step(1.05, [early | {"start_s": 1.0}, None], [False, False], [None, None])
    step(3.0, [None, None], [True, False], ["fell", None])  # a fall within 3 s: lost
    assert cb.lost == [10.0]


def test_pushes_passed_inside_an_open_gate_step_are_counted():
    """`gate_open_only` hands the trainer one info for the closed gate's steps it took inside an
    agent step; their pushes (`info["pushes_passed"]`) count as the step's own push does: one
    that never opened the gate survived, one after it too, one within 3 s of a fall is lost."""
    cb, _, _ = _callback(n_envs=1, window=100, episode_s=10.0)

    def step(t, info, done=False, failure=None):
        cb.locals = {
            "infos": [{"sim_time": t, "calm": False, "failure": failure, **info}],
            "dones": np.array([done]),
        }
        cb._on_step()

    weak = {"start_s": 1.0, "duration_s": 0.1, "impulse_ns": 4.0}  # never opened the gate
    strong = {"start_s": 5.0, "duration_s": 0.1, "impulse_ns": 15.0}
    step(5.15, {"push": strong, "pushes_passed": [weak, strong]})
    step(5.2, {"push": strong, "pushes_passed": []})  # the same push: counted once
    step(6.0, {"push": None})
    assert cb.survived == [4.0] and cb.lost == []
    step(7.0, {"push": None}, done=True, failure="fell")
    assert cb.survived == [4.0] and cb.lost == [15.0]


def test_episodes_in_progress_when_the_level_rose_do_not_count_for_the_new_level():
    """Three envs, a window of two: envs 0 and 1 end (successes) and raise the level to 1. Env
    2's episode and env 0's next one (reset before the new level applied) started at level 0:
    they do not count at level 1 (they used to fill its window and raise it again at once);
    env 0's episode after that does. The evaluation env gets each level too."""
    cb, train_envs, eval_envs = _callback(n_envs=3, window=2)
    _step(cb, [True, True, False])
    assert cb.curriculum.level == 1 and list(cb.curriculum.window) == []
    _step(cb, [True, False, True])  # both episodes began at level 0
    assert cb.curriculum.level == 1 and list(cb.curriculum.window) == []
    _step(cb, [True, False, False])  # env 0's episode began at level 1
    assert cb.curriculum.level == 1 and list(cb.curriculum.window) == [True]
    name, changes = train_envs.calls[-1]
    assert name == "set_config" and changes["push_impulse_max_ns"] == 10.0
    assert eval_envs.calls == train_envs.calls


def test_a_resumed_run_keeps_its_evaluation_history_and_best_bar(tmp_path, smoke_run):
    """The evaluations of the run before `--resume` stay in `eval/evaluations.npz` (they were
    rewritten by the resumed chunk's first evaluation), and `best/` is replaced only by a
    better one (the first evaluation after a resume always was)."""
    d = tmp_path / "run"
    shutil.copytree(smoke_run, d)
    before = np.load(d / "eval" / "evaluations.npz")["timesteps"].tolist()
    assert before == [128, 256]
    argv = ["--resume", str(d), "--set", "total_timesteps=384", "--no-progress"]
    assert train_main(argv) == 0
    assert np.load(d / "eval" / "evaluations.npz")["timesteps"].tolist() == [128, 256, 384]


def test_restoring_the_evaluation_history_drops_lost_steps_and_other_shapes(tmp_path):
    log, cb = saved_evaluations(tmp_path, [[1.0, 3.0], [5.0, 7.0], [9.0, 9.0]])
    assert restore_eval_history(cb, log, episodes=2, steps=250) == 2  # 300: after the resume
    assert cb.evaluations_timesteps == [100, 200] and cb.best_mean_reward == 6.0
    fresh = EvalCallback(cb.eval_env, n_eval_episodes=3)
    assert restore_eval_history(fresh, log, episodes=3, steps=250) == 0
    assert fresh.evaluations_timesteps == [] and fresh.best_mean_reward == -np.inf
    (log / "evaluations.npz").write_bytes(b"not a zip")
    assert restore_eval_history(fresh, log, episodes=2, steps=250) == 0


@pytest.mark.parametrize("kill_at", ["writing the new one", "between the renames", "after both"])
def test_a_kill_inside_a_checkpoint_save_leaves_one_whole_checkpoint(tmp_path, smoke_run, kill_at):
    """`save_checkpoint` writes `checkpoint.new/`, renames `checkpoint/` to `checkpoint.old/`
    and the new one into its place; the folders a kill leaves at each point give back one
    whole checkpoint (the old or the new one, never a mix) and `--resume` continues from it."""
    d = tmp_path / "run"
    shutil.copytree(smoke_run, d)
    ck = d / "checkpoint"
    assert json.loads((ck / "state.json").read_text())["num_timesteps"] == 256

    def marked_old(folder: Path) -> None:  # the previous checkpoint: its state says 128
        state = json.loads((folder / "state.json").read_text())
        (folder / "state.json").write_text(json.dumps({**state, "num_timesteps": 128}))

    if kill_at == "writing the new one":  # a partial new folder (no state.json yet)
        (d / "checkpoint.new").mkdir()
        shutil.copy(ck / "model.zip", d / "checkpoint.new" / "model.zip")
    elif kill_at == "between the renames":  # no checkpoint/, the whole new one and the old
        shutil.copytree(ck, d / "checkpoint.new")
        marked_old(ck)
        ck.rename(d / "checkpoint.old")
    else:  # the new one in place, the old one not yet removed
        shutil.copytree(ck, d / "checkpoint.old")
        marked_old(d / "checkpoint.old")
    recover_checkpoint(d)
    assert sorted(p.name for p in d.glob("checkpoint*")) == ["checkpoint"]
    assert json.loads((ck / "state.json").read_text())["num_timesteps"] == 256  # the new one
    argv = ["--resume", str(d), "--set", "total_timesteps=384", "--no-progress"]
    assert train_main(argv) == 0
    log = json.loads((d / "train_log.jsonl").read_text().splitlines()[-1])
    assert log["num_timesteps"] == 384 and log["steps_this_call"] == 128
    # each chunk's code is in the log (git_rev.txt and versions.json hold the last chunk's)
    assert log["git_rev"] == (d / "git_rev.txt").read_text().strip()
    assert log["versions"]["mujoco"] == json.loads((d / "versions.json").read_text())["mujoco"]


def test_the_zoo_search_keeps_the_configs_exploration_and_the_fixed_params():
    """RL Zoo's PPO sampler returns a fresh `policy_kwargs` per trial (the config's
    `log_std_init` lost: std 1, where the gait falls) and draws `n_steps` / `batch_size` even
    when `-params` fixes them; `training.zoo_train`'s sampler keeps both (no rl_zoo3 needed)."""
    from training.zoo_train import config_log_std, fixed_params, project_sampler

    argv = ["--algo", "ppo", "--env", "MahruWalkRobust-v1", "--conf-file",
            str(ROOT / "configs" / "zoo" / "ppo.yml"), "-optimize", "-params", "n_steps:64",
            "batch_size:64", "--log-folder", "x"]  # fmt: skip
    assert config_log_std(argv) == -2.3
    assert fixed_params(argv) == {"n_steps": 64, "batch_size": 64}

    def rl_zoo_like(trial, n_actions, n_envs, extra):
        return {"n_steps": 2048, "batch_size": 8, "gamma": 0.98,
                "policy_kwargs": {"net_arch": [64, 64], "activation_fn": "tanh"}}  # fmt: skip

    got = project_sampler(rl_zoo_like, config_log_std(argv), fixed_params(argv))(None, 6, 2, {})
    assert got["policy_kwargs"] == {"net_arch": [64, 64], "activation_fn": "tanh",
                                    "log_std_init": -2.3}  # fmt: skip
    assert (got["n_steps"], got["batch_size"], got["gamma"]) == (64, 64, 0.98)

    class Trial:  # what the sampler touches of an Optuna trial
        def __init__(self):
            self.user_attrs = {"n_steps": 2048, "batch_size": 8, "gamma": 0.98}

        def set_user_attr(self, key, value):
            self.user_attrs[key] = value

    # the trial records the values used, not the sampler's draws (a study's best trial said
    # n_steps 2048 for a run with 64)
    trial = Trial()
    project_sampler(rl_zoo_like, -2.3, fixed_params(argv))(trial, 6, 2, {})
    assert trial.user_attrs == {"n_steps": 64, "batch_size": 64, "gamma": 0.98,
                                "fixed_params": ["batch_size", "n_steps"]}  # fmt: skip
    # RL Zoo's other spellings: --opt=value, -conf, --hyperparams, values as Python code
    eq = ["--env=MahruWalkRobust-v1", f"-conf={ROOT / 'configs' / 'zoo' / 'ppo.yml'}",
          "--hyperparams", "policy_kwargs:dict(net_arch=[64])", "-optimize"]  # fmt: skip
    assert config_log_std(eq) == -2.3
    assert fixed_params(eq) == {"policy_kwargs": {"net_arch": [64]}}
    # a fixed policy_kwargs keeps the config's exploration (it replaced the merged one: std 1)
    got = project_sampler(rl_zoo_like, -2.3, fixed_params(eq))(None, 6, 2, {})
    assert got["policy_kwargs"] == {"net_arch": [64], "log_std_init": -2.3}


def test_the_zoo_wrapper_refuses_abbreviations_of_the_options_it_reads():
    """RL Zoo's parser takes `--optimize` for `--optimize-hyperparameters`; `zoo_train` did not
    see it, and the search ran without its fixes (log std 0, the fixed -params drawn)."""
    from training.zoo_train import abbreviation_error

    base = ["--algo", "ppo", "--env", "MahruWalk-v1", "--conf-file", "c.yml"]
    for ok in (base, [*base, "-optimize"], [*base, "--optimize-hyperparameters"],
               [*base, "--eval-env-kwargs", "episode_s:10.0", "--env-kwargs", "a:1"],
               [*base, "-params", "gamma:-0.5", "-n", "-1", "--", "--optimize"],
               ["--env=MahruWalk-v1", "-conf=c.yml", "--trial-id", "3"]):  # fmt: skip
        assert abbreviation_error(ok) is None, ok
    for bad, full in (("--optimize", "--optimize-hyperparameters or -optimize"),
                      ("--conf=c.yml", "--conf-file or -conf"), ("--hyper", "--hyperparams"),
                      ("--study", "--study-name"), ("-optim", "-optimize"),
                      ("-par", "-params")):  # fmt: skip
        msg = abbreviation_error([*base, bad])
        assert msg is not None and f"({full}" in msg and bad.split("=")[0] in msg, (bad, msg)


def test_a_retrained_zoo_trial_keeps_the_configs_exploration_and_its_fixed_params():
    """Retraining a trial (`--trial-id`) rebuilt its hyperparameters through RL Zoo's
    converter, without `log_std_init` (std 1, where the gait falls), and with the trial's
    ignored draws of the keys its search fixed by -params; and RL Zoo ignores trial 0."""
    from training.zoo_train import _TrialZero, project_converter, trial_fixed_error

    def rl_zoo_like(params):
        return {"policy_kwargs": {"net_arch": [64]}, "n_steps": 2 ** params["n_steps_pow"]}

    got = project_converter(rl_zoo_like, -2.3)({"n_steps_pow": 11})
    assert got == {"policy_kwargs": {"net_arch": [64], "log_std_init": -2.3}, "n_steps": 2048}
    assert project_converter(rl_zoo_like, None)({"n_steps_pow": 5})["policy_kwargs"] == {
        "net_arch": [64]
    }
    attrs = {"fixed_params": ["batch_size", "n_steps"], "n_steps": 64}
    msg = trial_fixed_error(attrs, {"batch_size": 64}, 4)
    want = "error: trial 4 was searched with n_steps fixed by -params; give them again"
    assert msg == want + " (-params n_steps:64)"
    assert trial_fixed_error(attrs, {"batch_size": 64, "n_steps": 64}, 4) is None
    assert trial_fixed_error({}, {}, 0) is None
    assert _TrialZero(0) == 0 and bool(_TrialZero(0)) and [5, 6][_TrialZero(0)] == 5


def test_the_zoo_wrapper_names_a_storage_study_or_trial_it_cannot_open(tmp_path, capsys):
    """A bad `--storage` ended in SQLAlchemy's traceback, an unknown study with `--trial-id`
    in `KeyError: 'Record does not exist.'`; a search now says if it joins or creates."""
    optuna = pytest.importorskip("optuna")  # the `zoo` extra
    from types import SimpleNamespace as NS

    from training.zoo_train import open_study_checks

    def args(**kw):
        return NS(**{"storage": None, "study_name": None, "trial_id": None, "optimize": False,
                     **kw})  # fmt: skip

    for url in ("out/optuna.db", "bogus://x", f"sqlite:///{tmp_path}/no/such/dir/x.db"):
        msg = open_study_checks(optuna, args(storage=url, study_name="s"), {})
        assert msg.startswith(f"error: --storage {url!r} cannot be opened"), msg
    url = f"sqlite:///{tmp_path}/z.db"
    assert open_study_checks(optuna, args(storage=url, study_name="s", optimize=True), {}) is None
    assert "creating study 's'" in capsys.readouterr().out
    study = optuna.create_study(study_name="s", storage=url)
    study.enqueue_trial({"x": 1.0}, user_attrs={"fixed_params": ["n_steps"], "n_steps": 64})
    study.optimize(lambda t: t.suggest_float("x", 0, 2), n_trials=1)
    assert open_study_checks(optuna, args(storage=url, study_name="s", optimize=True), {}) is None
    assert "joining study 's' (1 trials so far)" in capsys.readouterr().out
    msg = open_study_checks(optuna, args(storage=url, study_name="t", trial_id=0), {})
    assert msg == "error: --study-name 't': no such study (the storage holds ['s'])"
    msg = open_study_checks(optuna, args(storage=url, study_name="s", trial_id=1), {})
    assert msg == "error: --trial-id 1: the study has trials 0..0"
    msg = open_study_checks(optuna, args(storage=url, study_name="s", trial_id=0), {})
    assert "trial 0 was searched with n_steps fixed" in msg
    ok = args(storage=url, study_name="s", trial_id=0)
    assert open_study_checks(optuna, ok, {"n_steps": 64}) is None


def test_the_zoo_commands_without_the_zoo_extra_say_how_to_install_it(monkeypatch, capsys):
    """Without rl_zoo3 (the optional extra `zoo`) both commands once ended in a raw
    ModuleNotFoundError traceback."""
    import importlib.util

    from training import zoo_search, zoo_train

    monkeypatch.setitem(sys.modules, "rl_zoo3", None)  # `import rl_zoo3` now fails
    monkeypatch.delitem(sys.modules, "rl_zoo3.train", raising=False)
    monkeypatch.delitem(sys.modules, "rl_zoo3.hyperparams_opt", raising=False)
    assert zoo_train.main(["--algo", "ppo"]) == 2
    assert 'the optional extra `zoo`: pip install -e ".[zoo]"' in capsys.readouterr().err
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda n, *a: None if n == "rl_zoo3" else real(n, *a)
    )
    assert zoo_search.main([]) == 2
    assert "(missing: rl_zoo3" in capsys.readouterr().err  # optuna too where the extra is out


def test_a_curriculum_start_without_a_curriculum_is_refused():
    """It was accepted, recorded as the run's level, and the run could not be resumed."""
    from mahru_gym.errors import ConfigError

    with pytest.raises(ConfigError, match="curriculum_start = 2: without a curriculum"):
        train_config_from_mapping({"curriculum": [], "curriculum_start": 2})
    train_config_from_mapping({"curriculum": [], "curriculum_start": 0})


def test_a_new_run_is_refused_in_the_folder_of_a_run_killed_before_its_checkpoint(tmp_path, capsys):
    """A run killed before its first checkpoint leaves config.yaml and tb/; a new run there
    logged into the dead run's TensorBoard run and command.txt."""
    d = tmp_path / "r"
    (d / "tb" / "ppo_0").mkdir(parents=True)
    (d / "config.yaml").write_text("seed: 0\n")
    argv = ["--config", str(SMOKE), "--run-dir", str(d), "--no-progress"]
    assert train_main(argv) == 2
    assert "holds a run without a checkpoint" in capsys.readouterr().err
    assert not (d / "command.txt").exists()


def test_the_git_revision_is_the_packages_checkouts_from_any_directory(tmp_path, monkeypatch):
    """It ran `git` in the working directory: a run started elsewhere recorded "unknown"."""
    from training.train import git_revision

    here = git_revision()
    monkeypatch.chdir(tmp_path)
    assert git_revision() == here
    if here != "unknown":  # a checkout (CI's clone is one)
        assert len(here.split()[0]) == 40


def test_a_resume_after_a_kill_shows_each_tensorboard_step_once(tmp_path, smoke_run):
    """A run killed after its last checkpoint had logged the rollouts beyond it (here written
    as the killed run would have, at 384 and 512 after the checkpoint at 256); the resumed
    chunk logs them again, and TensorBoard showed both (SB3 reuses `tb/ppo_0` without a purge
    step). Now the resumed chunk's writer purges the killed run's events past the checkpoint;
    the curriculum's success rate is logged too."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    from torch.utils.tensorboard import SummaryWriter

    d = tmp_path / "run"
    shutil.copytree(smoke_run, d)
    assert json.loads((d / "checkpoint" / "state.json").read_text())["num_timesteps"] == 256
    killed = SummaryWriter(log_dir=str(d / "tb" / "ppo_0"))
    for step in (384, 512):
        killed.add_scalar("reward_terms/alive", 123.0, step)
    killed.close()
    assert train_main(["--resume", str(d), "--set", "total_timesteps=512", "--no-progress"]) == 0
    ea = EventAccumulator(str(d / "tb" / "ppo_0"))
    ea.Reload()
    alive = ea.Scalars("reward_terms/alive")
    assert [e.step for e in alive] == [128, 256, 384, 512]
    assert 123.0 not in [e.value for e in alive]  # the resumed chunk's values
    assert "curriculum/success_rate" in ea.Tags()["scalars"]


def test_a_resumed_chunk_evaluates_on_the_runs_grid_of_eval_every_steps(tmp_path, smoke_run):
    """SB3's `EvalCallback` counts its calls from 0 in each process: a resumed chunk evaluated
    `eval_every` steps after the resume, not on the run's grid (and a run resumed more often
    than that never evaluated). From 256 steps with `eval_every` 512, the next evaluation is at
    512 (there was none before 768)."""
    d = tmp_path / "run"
    shutil.copytree(smoke_run, d)
    argv = ["--resume", str(d), "--set", "eval_every=512", "--set", "total_timesteps=512"]
    assert train_main([*argv, "--no-progress"]) == 0
    assert np.load(d / "eval" / "evaluations.npz")["timesteps"].tolist() == [128, 256, 512]


@pytest.mark.parametrize("item", ["env_id=MahruWalkRobust-v0", "env_kwargs.obs_version=0"])
def test_a_resume_that_would_change_the_observation_is_refused(tmp_path, smoke_run, item, capsys):
    """`-v0` and `-v1` have the same spaces but not the same observation: a resumed chunk
    would train the checkpoint's network and normalizer on the other one, silently."""
    d = tmp_path / "run"
    shutil.copytree(smoke_run, d)
    assert train_main(["--resume", str(d), "--set", item, "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "observation version 1" in err and "gives 0" in err
    assert json.loads((d / "checkpoint" / "state.json").read_text())["num_timesteps"] == 256


def test_the_evaluation_env_draws_no_calm_episodes(tmp_path, monkeypatch):
    """`best/` is chosen on the task: with the training env's `calm_episode_prob` each
    evaluation drew a random number of calm (undisturbed) episodes."""
    import training.train as tt

    made = []
    real = tt.make_vec_env

    def recording(cfg, kwargs, n, seed):
        venv = real(cfg, kwargs, n, seed)
        made.append([c.calm_episode_prob for c in venv.get_attr("config")])
        return venv

    monkeypatch.setattr(tt, "make_vec_env", recording)
    argv = ["--config", str(SMOKE), "--run-dir", str(tmp_path / "run"), "--no-progress"]
    argv += ["--set", "env_kwargs.calm_episode_prob=0.3", "--set", "total_timesteps=128"]
    assert train_main(argv) == 0
    assert made == [[0.3, 0.3], [0.0]]  # the training envs, then the evaluation env
