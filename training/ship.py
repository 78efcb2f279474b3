"""Copy a trained run into the package as a shipped policy (model, normalizer, env, resolved
config, evaluation results and plots, SHA-256 checksums; `command.txt`, the run's command chain
with this command appended; `ship.json`, the command, git revision and package versions that
shipped it).

    python -m training.ship runs/default --name NAME [--replace] [--eval out/eval.json
        --plots out/eval] [--mirrored] [--latched] [--latched-sagittal] [--gated]

`--name` is required, and a name already shipped is refused unless `--replace` is given (until
a review found it, `--name` defaulted to `default`: `training.ship runs/X` replaced the shipped
`default` without a word).

`--latched` ships the policy with the sensed sideways lean of `mahru_gym.policies.latch` added
(`"latched": true`; `load_policy` returns a `LatchedLeanPolicy`): evaluate it as `--policy
latched:RUN` before shipping it so; `--latched-sagittal` likewise the sensed fore-and-aft lean
(`"latched_sagittal": true`; evaluate `latched-sagittal:RUN`, or with both
`latched-sagittal:latched:RUN`). `--mirrored` ships the policy averaged with its own mirror
image (`"mirrored": true` in the shipped `policy.json`; `load_policy` returns a
`MirroredPolicy`): evaluate it as `--policy mirrored:RUN` before shipping it so. `--gated`
ships it behind the disturbance gate of `mahru_gym.policies.gate` (`"gated": true`; `load_policy`
returns a `GatedPolicy` around the rest): evaluate it as `--policy gated:RUN`. The source may be
a shipped name (`python -m training.ship lean --name default --gated --replace`): its flags are
kept.
Every input is checked before anything is written, and the new folder is written beside the old
one and swapped in only when complete: a failure leaves the old shipped policy as it was.
Exit status: 0 shipped, 2 bad input or a folder it cannot write (one line naming it).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import secrets
import shlex
import shutil
import sys
from pathlib import Path

if __name__ == "__main__":  # the command: MuJoCo's import refusing MUJOCO_GL is bad input
    from mahru_gym.errors import exit_on_bad_mujoco_gl

    exit_on_bad_mujoco_gl()

from mahru_gym.config import load_yaml
from mahru_gym.errors import MahruGymError, OutputError
from mahru_gym.policies.gate import is_gated
from mahru_gym.policies.loading import (
    FILES,
    SHIPPED_DIR,
    WRAPPER_FLAGS,
    load_policy,
    read_meta,
    resolve,
    run_folder_of,
    write_checksums,
)
from mahru_gym.walking.cli import folder_arg, replace_folder

#: a shipped policy's name: one plain folder name (no path separator, not hidden, not `..`)
NAME_RE = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]*")
RUN_FILES = (
    "config.yaml",
    "command.txt",
    "versions.json",
    "git_rev.txt",
    "train_log.jsonl",
    "distill_log.jsonl",
)


class ShipError(MahruGymError):
    """A `training.ship` option names something it cannot ship (one line naming the option)."""


def check_name(name: str) -> str:
    if not NAME_RE.fullmatch(name):
        raise ShipError(
            f"--name: expected a plain folder name (letters, digits, '_', '-', '.', not starting "
            f"with '.', no path separators), got {name!r}"
        )
    return name


def read_eval(path: Path) -> bytes:
    """The bytes of the `--eval` file, refused unless a readable JSON object."""
    if not path.is_file():
        what = "a folder" if path.is_dir() else "no such file"
        raise ShipError(f"--eval: expected an evaluation JSON file, got '{path}' ({what})")
    try:
        data = path.read_bytes()
        value = json.loads(data)
    except (OSError, ValueError) as exc:  # JSONDecodeError and UnicodeDecodeError are both
        raise ShipError(f"--eval: '{path}' is not a readable JSON file ({exc})") from None
    if not isinstance(value, dict):
        raise ShipError(
            f"--eval: '{path}' holds a JSON {type(value).__name__}; expected an evaluation "
            "object (as training.evaluate --json writes it)"
        )
    return data


def list_plots(folder: Path) -> list[Path]:
    """The PNGs of the `--plots` folder, refused unless a folder with at least one."""
    if not folder.is_dir():
        what = "a file" if folder.exists() else "no such folder"
        raise ShipError(f"--plots: expected a folder of evaluation PNGs, got '{folder}' ({what})")
    try:
        pngs = sorted(f for f in folder.glob("*.png") if f.is_file())
    except OSError as exc:
        raise ShipError(f"--plots: cannot read '{folder}' ({exc})") from None
    if not pngs:
        raise ShipError(f"--plots: no .png file in '{folder}' (training.evaluate --plot DIR)")
    return pngs


def _sibling(dst: Path, tag: str) -> Path:
    """An unused hidden folder name beside `dst` (never a valid `--name`: it starts with '.')."""
    while True:
        p = dst.with_name(f".{dst.name}.{tag}-{os.getpid()}-{secrets.token_hex(4)}")
        if not p.exists():
            return p


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m training.ship")
    p.add_argument(
        "run", type=folder_arg, help="the run folder (or a policy folder, or a shipped name)"
    )
    p.add_argument(
        "--name",
        required=True,
        help="the shipped folder's name (letters, digits, '_', '-', '.'; not starting with '.')",
    )
    p.add_argument(
        "--replace",
        action="store_true",
        help="replace the shipped policy of that name (without it an existing name is refused)",
    )
    p.add_argument("--eval", type=Path, help="evaluation JSON to ship beside it")
    p.add_argument("--plots", type=folder_arg, help="folder of evaluation PNGs to ship beside it")
    p.add_argument(
        "--mirrored",
        action="store_true",
        help="ship it averaged with its mirror image (policy.json: mirrored: true)",
    )
    p.add_argument(
        "--latched",
        action="store_true",
        help="ship it with the sensed sideways lean of policies.latch (policy.json: latched: true)",
    )
    p.add_argument(
        "--latched-sagittal",
        action="store_true",
        help="ship it with the sensed fore-and-aft lean of policies.latch (policy.json: "
        "latched_sagittal: true)",
    )
    p.add_argument(
        "--gated",
        action="store_true",
        help="ship it behind the disturbance gate of policies.gate (policy.json: gated: true)",
    )
    args = p.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    try:
        return ship(p, args)
    except MahruGymError as exc:  # PolicyError among them
        print(f"error: {exc}", file=sys.stderr)
        return 2


def ship(p: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """Every input checked before anything is written; the new folder written beside the old
    one and swapped in only when complete (and loadable), so a failure leaves the old one."""
    name = check_name(args.name)
    eval_bytes = read_eval(args.eval) if args.eval is not None else None
    pngs = list_plots(args.plots) if args.plots is not None else []
    src = resolve(args.run)
    source = load_policy(src)  # refuses a broken run before copying
    config = run_folder_of(src) / "config.yaml"  # the resolved config it ships: readable YAML
    if config.exists():
        load_yaml(config, allow_empty=False)
    # refuses a policy without the torso residual, or latched already, before copying
    from mahru_gym.policies.latch import LATCHES, LatchedLeanPolicy

    latches = [("--" + x.spec_prefix[:-1], x) for x in LATCHES if getattr(args, x.flag)]
    if latches:
        env = source.make_env()
        try:
            wrapped = source
            for option, latch in latches:
                try:
                    wrapped = LatchedLeanPolicy(wrapped, env, latch)
                except MahruGymError as exc:
                    raise ShipError(f"{option}: {exc}") from None
        finally:
            env.close()
    if args.mirrored and read_meta(src).get("mirrored", False):
        raise ShipError(
            f"--mirrored: {args.run} is mirrored already (its policy.json says mirrored: true)"
        )
    if args.gated and is_gated(source):
        raise ShipError(f"--gated: {args.run} is gated already (its policy.json says gated: true)")
    dst = SHIPPED_DIR / name
    if dst.resolve() == src.resolve():
        raise ShipError(f"{args.run}: the shipped folder {name!r} itself; ship from its run folder")
    if dst.exists() and not dst.is_dir():
        raise ShipError(f"--name: '{dst}' exists and is not a policy folder; not replacing it")
    if dst.is_dir() and not args.replace:
        raise ShipError(
            f"--name {name}: a shipped policy of that name exists ({dst}); add --replace to "
            "replace it"
        )
    try:
        SHIPPED_DIR.mkdir(parents=True, exist_ok=True)
        tmp = _sibling(dst, "new")
        tmp.mkdir()
    except OSError as exc:
        raise OutputError(f"--name: cannot write into '{SHIPPED_DIR}' ({exc})") from None
    try:
        policy = _write(tmp, src, args, eval_bytes, pngs)
        _swap(tmp, dst)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)  # the folder this call made (gone once swapped)
        raise
    shipped = json.loads((dst / "policy.json").read_text())
    print(
        json.dumps(
            {
                "shipped": str(dst),
                "env_id": policy.env_id,
                "env_kwargs": policy.env_kwargs,
                # as shipped: also true for a source that was mirror-averaged, latched or
                # trained on the stabilizer already
                **{k: bool(shipped.get(k, False)) for k in WRAPPER_FLAGS},
            }
        )
    )
    return 0


def _write(tmp: Path, src: Path, args, eval_bytes: bytes | None, pngs: list[Path]):
    """The shipped folder's files into `tmp`, its checksums, and the policy loaded from it."""
    try:
        for f in FILES:
            if f == "policy.json" and not (src / f).exists():  # an old run's, from its config
                (tmp / f).write_text(json.dumps(read_meta(src), indent=2) + "\n")
                continue
            shutil.copy2(src / f, tmp / f)
        flags = [k for k in WRAPPER_FLAGS if getattr(args, k, False)]  # the options given
        if flags:
            meta = json.loads((tmp / "policy.json").read_text())
            meta.update(dict.fromkeys(flags, True))
            (tmp / "policy.json").write_text(json.dumps(meta, indent=2) + "\n")
        run = run_folder_of(src)  # a run's checkpoint/ or best/: its records are above it
        for f in RUN_FILES:
            if (run / f).exists():
                shutil.copy2(run / f, tmp / f)
        # the chain that reproduces it ends with this command; `ship.json` says what shipped
        # it (the run's `versions.json` and `git_rev.txt` are the training's)
        chain = (tmp / "command.txt").read_text() if (tmp / "command.txt").exists() else ""
        if chain and not chain.endswith("\n"):
            chain += "\n"
        argv = [str(a) for a in getattr(args, "argv", [])]
        line = shlex.join(["python", "-m", "training.ship", *argv])
        (tmp / "command.txt").write_text(chain + line + "\n")
        from training.train import git_revision, versions

        # the code's revision: the shipped folders (this one being written among them) aside
        rev = git_revision(exclude=SHIPPED_DIR)
        shipped_by = {"command": line, "git_rev": rev, "versions": versions()}
        (tmp / "ship.json").write_text(json.dumps(shipped_by, indent=2) + "\n")
        if eval_bytes is not None:
            (tmp / "evaluation.json").write_bytes(eval_bytes)
        for png in pngs:
            shutil.copy2(png, tmp / png.name)
        write_checksums(tmp)
    except OSError as exc:
        raise OutputError(f"cannot write the shipped folder '{tmp}' ({exc})") from None
    return load_policy(tmp)  # beside the others, so its checksums are checked as on a load


def _swap(tmp: Path, dst: Path) -> None:
    """`tmp` renamed to `dst`; an old `dst` moved aside first and removed once `tmp` is in."""
    old = _sibling(dst, "old")
    try:
        replace_folder(tmp, dst, old)
    except OSError as exc:
        kept = f"; the old folder is at '{old}'" if old.exists() else ""
        raise OutputError(f"--name: cannot replace '{dst}' ({exc}){kept}") from None


if __name__ == "__main__":
    sys.exit(main())
