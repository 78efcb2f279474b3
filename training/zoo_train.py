"""`python -m rl_zoo3.train` with the project's PPO search space: the same arguments.

    pip install -e ".[zoo]"
    python -m training.zoo_train --algo ppo --env MahruWalkRobust-v1 --gym-packages mahru_gym \\
        --conf-file configs/zoo/ppo.yml --eval-env-kwargs episode_s:10.0 action_filter_hz:5.0 \\
        -optimize --n-trials 100 --storage sqlite:///out/optuna.db --study-name mahru

Without `-optimize` it is `rl_zoo3.train` itself. With it, RL Zoo's PPO sampler draws a whole
new `policy_kwargs` (network and activation) for every trial, which drops the config's
`log_std_init`: every trial would explore with std 1 (log std 0), where i.i.d. residual noise
of std 0.22 already trips the gait, so the search would compare policies that fall. Here each
trial keeps the config's `log_std_init` beside the sampled network, and the hyperparameters
fixed on the command line with `-params KEY:VALUE` stay fixed (the sampler would draw them
anew: `-params n_steps:64` had no effect in a search).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import yaml


def _arg(argv: list[str], name: str) -> str | None:
    """The value after option `name` in `argv` (None if absent)."""
    return argv[argv.index(name) + 1] if name in argv[:-1] else None


def fixed_params(argv: list[str]) -> dict:
    """The `-params KEY:VALUE ...` of `argv` (values parsed as Python literals, as RL Zoo
    does; a value that is not one stays a string)."""
    if "-params" not in argv and "--hyperparams" not in argv:
        return {}
    k = argv.index("-params" if "-params" in argv else "--hyperparams") + 1
    out = {}
    while k < len(argv) and not argv[k].startswith("-"):
        key, _, value = argv[k].partition(":")
        try:
            out[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            out[key] = value
        k += 1
    return out


def config_log_std(argv: list[str]) -> float | None:
    """`log_std_init` of the `--conf-file` entry of `--env` (its `policy_kwargs` string)."""
    conf, env = _arg(argv, "--conf-file") or _arg(argv, "-conf"), _arg(argv, "--env")
    if conf is None or env is None:
        return None
    entry = (yaml.safe_load(Path(conf).read_text()) or {}).get(env) or {}
    kwargs = entry.get("policy_kwargs")
    if isinstance(kwargs, str):  # RL Zoo's form: "dict(log_std_init=..., net_arch=dict(...))"
        tree = ast.parse(kwargs, mode="eval").body
        found = [kw.value for kw in getattr(tree, "keywords", ()) if kw.arg == "log_std_init"]
        return float(ast.literal_eval(found[0])) if found else None
    return kwargs.get("log_std_init") if isinstance(kwargs, dict) else None


def project_sampler(sample, log_std_init: float | None, fixed: dict):
    """RL Zoo's sampler `sample`, with `log_std_init` put back into each trial's
    `policy_kwargs` and the `fixed` hyperparameters kept."""

    def sampled(trial, *args, **kwargs) -> dict:
        params = dict(sample(trial, *args, **kwargs))
        if log_std_init is not None:
            kwargs_ = params.get("policy_kwargs", {})
            params["policy_kwargs"] = {**kwargs_, "log_std_init": log_std_init}
        for key in set(fixed) & set(params):
            params[key] = fixed[key]
        return params

    return sampled


ZOO_MISSING = (
    "error: RL Zoo is not installed; it is the optional extra `zoo`: "
    'pip install -e ".[zoo]" (rl_zoo3, optuna, pandas)'
)


def main(argv: list[str] | None = None) -> int | None:
    argv = sys.argv[1:] if argv is None else argv
    try:
        from rl_zoo3 import hyperparams_opt
        from rl_zoo3.train import train
    except ModuleNotFoundError as exc:
        if exc.name is None or exc.name.split(".")[0] not in ("rl_zoo3", "optuna", "pandas"):
            raise
        print(f"{ZOO_MISSING} ({exc})", file=sys.stderr)
        return 2

    algo = _arg(argv, "--algo") or "ppo"
    if "-optimize" in argv or "--optimize-hyperparameters" in argv:
        samplers = hyperparams_opt.HYPERPARAMS_SAMPLER  # the dict the experiment manager reads
        samplers[algo] = project_sampler(samplers[algo], config_log_std(argv), fixed_params(argv))
    sys.argv = ["rl_zoo3.train", *argv]
    train()
    return None


if __name__ == "__main__":
    sys.exit(main())
