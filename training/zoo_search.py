"""A two-trial RL Zoo / Optuna hyperparameter search on SQLite, checked end to end.

    pip install -e ".[zoo]"
    python -m training.zoo_search [--storage sqlite:///out/zoo.db] [--study-name mahru-smoke]

Runs `python -m training.zoo_train ... -optimize` (RL Zoo's train with the project's search space:
the config's `log_std_init` kept, `-params` kept fixed) with two tiny trials (64-step rollouts)
into the given storage, the evaluation env with the config's `env_kwargs`, and checks that the
study holds two finished trials. The same command with a PostgreSQL or MySQL URL
as `--storage` and the same `--study-name` on several machines spreads one search over them.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m training.zoo_search")
    p.add_argument("--storage", default="sqlite:///out/zoo_search.db")
    p.add_argument("--study-name", default="mahru-smoke")
    p.add_argument("--log-folder", default="out/zoo")
    args = p.parse_args(argv)
    import importlib.util

    missing = [m for m in ("rl_zoo3", "optuna") if importlib.util.find_spec(m) is None]
    if missing:
        from training.zoo_train import ZOO_MISSING

        print(f"{ZOO_MISSING} (missing: {', '.join(missing)})", file=sys.stderr)
        return 2
    if args.storage.startswith("sqlite:///"):
        Path(args.storage.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)
    cmd = [
        sys.executable,
        "-m",
        "training.zoo_train",
        "--algo",
        "ppo",
        "--env",
        "MahruWalk-v1",
        "--gym-packages",
        "mahru_gym",
        "--conf-file",
        "configs/zoo/ppo.yml",
        "-optimize",
        "--n-trials",
        "2",
        "--n-jobs",
        "1",
        "--sampler",
        "random",
        "--pruner",
        "none",
        "--storage",
        args.storage,
        "--study-name",
        args.study_name,
        "-n",
        "256",
        "--n-evaluations",
        "1",
        "--eval-episodes",
        "1",
        "--log-folder",
        args.log_folder,
        "--eval-env-kwargs",  # RL Zoo gives the evaluation env the config's env_kwargs only
        "episode_s:10.0",  # when they come from the command line
        "action_filter_hz:5.0",
        "-params",
        "n_steps:64",
        "batch_size:64",
    ]
    import optuna

    from training.zoo_train import open_storage

    storage = open_storage(optuna, args.storage)
    if isinstance(storage, str):  # cannot be opened: the message
        print(storage, file=sys.stderr)
        return 2

    def complete() -> tuple[int, int]:
        """Complete trials and all trials of the study (0, 0 before it exists)."""
        if args.study_name not in optuna.get_all_study_names(storage):
            return 0, 0
        study = optuna.load_study(study_name=args.study_name, storage=storage)
        done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
        return len(done), len(study.trials)

    before, _ = complete()
    print(" ".join(cmd), flush=True)
    proc = subprocess.run(cmd, check=False)
    if proc.returncode != 0:
        print(f"error: rl_zoo3 exited with {proc.returncode}", file=sys.stderr)
        return 1
    done, total = complete()
    # this run's two trials: a study of earlier runs' trials must not pass for them
    print(
        f"study {args.study_name}: {done - before} complete trials of this run ({done} of "
        f"{total} in the study)"
    )
    return 0 if done - before >= 2 else 1


if __name__ == "__main__":
    sys.exit(main())
