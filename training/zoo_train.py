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

Retraining a trial (`--storage URL --study-name NAME --trial-id N`, without `-optimize`) rebuilds
its hyperparameters from the trial's draws through RL Zoo's converter, which drops
`log_std_init` the same way: it is put back, the run must repeat the trial's fixed `-params`
(refused otherwise, naming them), and trial 0 is retrained too (RL Zoo 2.9 tests the id for
truth and ignores 0). `--storage` is opened first (a URL it cannot open is one line naming it),
and a search says whether it joins a study or creates one (a misspelt name on a second machine
would start another search). The options read here are taken in full or in their short forms
only: RL Zoo's parser also takes abbreviations (`--optimize`), which would bypass this module.
"""

from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path

import yaml


def _zoo_parser() -> tuple[argparse.ArgumentParser, list[tuple[str, ...]]]:
    """The parser of the options of RL Zoo's command line this module reads, and each option's
    spellings (long and short forms)."""
    p = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    actions = [
        p.add_argument("--algo", default="ppo"),
        p.add_argument("--env"),
        p.add_argument("-conf", "--conf-file", dest="conf"),
        p.add_argument("-params", "--hyperparams", dest="params", nargs="+", default=[]),
        p.add_argument(
            "-optimize", "--optimize-hyperparameters", dest="optimize", action="store_true"
        ),
        p.add_argument("--storage"),
        p.add_argument("--study-name"),
        p.add_argument("--trial-id", type=int),
    ]
    return p, [tuple(a.option_strings) for a in actions]


def _zoo_args(argv: list[str]) -> argparse.Namespace:
    """The options of RL Zoo's command line this module reads, parsed as RL Zoo parses them
    (`--env X` and `--env=X`, the `-conf` / `--conf-file` and `-params` / `--hyperparams`
    aliases: the last given wins); every other argument is RL Zoo's alone."""
    return _zoo_parser()[0].parse_known_args(argv)[0]


def abbreviation_error(argv: list[str]) -> str | None:
    """The error for an abbreviation of an option this module reads (RL Zoo's parser takes
    `--optimize` for `--optimize-hyperparameters` and `--conf` for `--conf-file`; this module
    would not see them, so a search would run without its fixes), else None."""
    spellings = _zoo_parser()[1]
    every = {o for forms in spellings for o in forms}
    for token in argv:
        if token == "--":
            break
        name = token.split("=", 1)[0]
        if not name.startswith("-") or len(name) < 3 or name in every:
            continue
        if name[1] != "-" and not name[1:].isalpha():  # a negative number, a short flag
            continue
        full = []  # the spellings it abbreviates, then their option's other spellings
        for forms in spellings:
            hit = [o for o in forms if o.startswith(name)]
            full += hit + [o for o in forms if hit and o not in hit]
        if full:
            return (
                f"error: {name}: write the option in full ({' or '.join(full)}): "
                "training.zoo_train reads it, and RL Zoo alone would take an abbreviation"
            )
    return None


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


def project_converter(convert, log_std_init: float | None):
    """RL Zoo's converter of a trial's draws to hyperparameters (`HYPERPARAMS_CONVERTER`, used
    when a trial is retrained), with the config's `log_std_init` put back into `policy_kwargs`
    (RL Zoo's `-params` still apply after it)."""

    def converted(params: dict) -> dict:
        out = dict(convert(params))
        kwargs_ = out.get("policy_kwargs")
        if log_std_init is not None and isinstance(kwargs_, dict) and "log_std_init" not in kwargs_:
            out["policy_kwargs"] = {**kwargs_, "log_std_init": log_std_init}
        return out

    return converted


def trial_fixed_error(user_attrs: dict, given: dict, trial_id: int) -> str | None:
    """The error for a retrained trial whose search fixed hyperparameters (`-params`, recorded
    in its user attributes as `fixed_params` by `project_sampler`) that this run does not fix
    again (the trial's own draws of them had no effect), else None."""
    missing = [k for k in user_attrs.get("fixed_params", ()) if k not in given]
    if not missing:
        return None
    known = " ".join(f"{k}:{user_attrs[k]}" for k in missing if k in user_attrs)
    return (
        f"error: trial {trial_id} was searched with {', '.join(missing)} fixed by -params; give "
        f"them again (-params {known or ' '.join(f'{k}:...' for k in missing)})"
    )


def open_storage(optuna, url: str):
    """The Optuna storage of `--storage` as RL Zoo opens it (a `.log` path: a journal file, else
    an RDB URL), or the one-line error (str) of one that cannot be opened."""
    try:
        if url.endswith(".log"):  # RL Zoo's journal file storage
            return optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(url))
        return optuna.storages.get_storage(url)
    except Exception as exc:  # noqa: BLE001  (SQLAlchemy's and the drivers' own errors)
        return (
            f"error: --storage {url!r} cannot be opened ({type(exc).__name__}: "
            f"{str(exc).splitlines()[0] if str(exc) else exc!r}); expected an RDB URL such as "
            "sqlite:///out/optuna.db, or postgresql://... / mysql+pymysql://... with its driver"
        )


def open_study_checks(optuna, args, given: dict) -> str | None:
    """Opens `--storage` and, to retrain `--trial-id`, its study and trial: the error of one
    that cannot be opened, else None; for a search, prints whether it joins the study or
    creates it."""
    if args.storage is None:
        return None
    storage = open_storage(optuna, args.storage)
    if isinstance(storage, str):
        return storage
    if args.study_name is None:
        return None
    names = optuna.get_all_study_names(storage)
    if args.optimize:
        if args.study_name in names:
            n = len(optuna.load_study(study_name=args.study_name, storage=storage).trials)
            print(f"joining study {args.study_name!r} ({n} trials so far)", flush=True)
        else:
            print(f"creating study {args.study_name!r} (the storage holds {names})", flush=True)
        return None
    if args.trial_id is None:
        return None
    if args.study_name not in names:
        return f"error: --study-name {args.study_name!r}: no such study (the storage holds {names})"
    trials = optuna.load_study(study_name=args.study_name, storage=storage).trials
    if not 0 <= args.trial_id < len(trials):
        return f"error: --trial-id {args.trial_id}: the study has trials 0..{len(trials) - 1}"
    return trial_fixed_error(trials[args.trial_id].user_attrs, given, args.trial_id)


class _TrialZero(int):
    """Trial id 0 that tests true: RL Zoo 2.9 retrains a trial only `if ... self.trial_id`."""

    def __bool__(self) -> bool:
        return True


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

    error = abbreviation_error(argv)
    if error is None:
        args = _zoo_args(argv)
        import optuna

        error = open_study_checks(optuna, args, fixed_params(argv))
    if error is not None:
        print(error, file=sys.stderr)
        return 2
    algo = args.algo
    if args.optimize:
        samplers = hyperparams_opt.HYPERPARAMS_SAMPLER  # the dict the experiment manager reads
        samplers[algo] = project_sampler(samplers[algo], config_log_std(argv), fixed_params(argv))
    elif args.trial_id is not None:  # retraining a trial: its draws through RL Zoo's converter
        converters = hyperparams_opt.HYPERPARAMS_CONVERTER
        if algo in converters:
            converters[algo] = project_converter(converters[algo], config_log_std(argv))
        if args.trial_id == 0:
            from rl_zoo3.exp_manager import ExperimentManager

            init = ExperimentManager.__init__

            def init_seeing_trial_zero(self, *a, **kw):
                init(self, *a, **kw)
                if self.trial_id == 0:
                    self.trial_id = _TrialZero(0)

            ExperimentManager.__init__ = init_seeing_trial_zero
    sys.argv = ["rl_zoo3.train", *argv]
    train()
    return None


if __name__ == "__main__":
    sys.exit(main())
