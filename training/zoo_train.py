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

import argparse
import ast
import sys
from pathlib import Path

import yaml


def _zoo_args(argv: list[str]) -> argparse.Namespace:
    """The options of RL Zoo's command line this module reads, parsed as RL Zoo parses them
    (`--env X` and `--env=X`, the `-conf` / `--conf-file` and `-params` / `--hyperparams`
    aliases: the last given wins); every other argument is RL Zoo's alone."""
    p = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    p.add_argument("--algo", default="ppo")
    p.add_argument("--env")
    p.add_argument("-conf", "--conf-file", dest="conf")
    p.add_argument("-params", "--hyperparams", dest="params", nargs="+", default=[])
    p.add_argument("-optimize", "--optimize-hyperparameters", dest="optimize", action="store_true")
    return p.parse_known_args(argv)[0]


def _value(text: str):
    """A `-params` value as RL Zoo's `StoreDict` reads it (Python code: `64`, `0.99`,
    `dict(net_arch=[64])`); `_UNREAD` for one that is no expression here."""
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        pass
    try:  # as RL Zoo's StoreDict: Python code in the namespace of rl_zoo3.utils (nn, th, ...)
        import rl_zoo3.utils as zoo_utils

        namespace = dict(vars(zoo_utils))
    except ImportError:
        namespace = {"dict": dict, "list": list, "tuple": tuple}
    try:
        return eval(text, namespace)  # noqa: S307 - the user's own command line, as RL Zoo does
    except Exception:  # noqa: BLE001 - RL Zoo refuses it itself; `project_sampler` leaves it
        return _UNREAD


_UNREAD = object()  # a -params value that is no Python expression here


def fixed_params(argv: list[str]) -> dict:
    """The `-params KEY:VALUE ...` of `argv` (values read as RL Zoo reads them, `_value`; one
    that cannot be read is left out: the sampler's draw stays, and RL Zoo reports it)."""
    out = {}
    for item in _zoo_args(argv).params:
        key, _, value = item.partition(":")
        v = _value(value)
        if v is not _UNREAD:
            out[key] = v
    return out


def config_log_std(argv: list[str]) -> float | None:
    """`log_std_init` of the `--conf-file` entry of `--env` (its `policy_kwargs` string)."""
    args = _zoo_args(argv)
    conf, env = args.conf, args.env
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
        kept = sorted(set(fixed) & set(params))
        for key in kept:
            params[key] = fixed[key]
        kwargs_ = params.get("policy_kwargs", {})
        if log_std_init is not None and isinstance(kwargs_, dict):
            # the config's over a sampled one; a fixed policy_kwargs (-params) keeps its own
            # log_std_init where it gives one, and gets the config's where it does not
            params["policy_kwargs"] = (
                {"log_std_init": log_std_init, **kwargs_}
                if "policy_kwargs" in kept
                else {**kwargs_, "log_std_init": log_std_init}
            )
        if trial is not None and kept:
            # RL Zoo's sampler has suggested them (the trial's `params` hold its draws, e.g.
            # n_steps_pow) and recorded its values as user attributes: record the used ones
            attrs = getattr(trial, "user_attrs", {})
            for key in kept:
                if key in attrs:
                    trial.set_user_attr(key, fixed[key])
            trial.set_user_attr("fixed_params", kept)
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

    args = _zoo_args(argv)
    algo = args.algo
    if args.optimize:
        samplers = hyperparams_opt.HYPERPARAMS_SAMPLER  # the dict the experiment manager reads
        samplers[algo] = project_sampler(samplers[algo], config_log_std(argv), fixed_params(argv))
    sys.argv = ["rl_zoo3.train", *argv]
    train()
    return None


if __name__ == "__main__":
    sys.exit(main())
