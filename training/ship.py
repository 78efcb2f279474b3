"""Copy a trained run into the package as a shipped policy (model, normalizer, env, resolved
config, evaluation results and plots, SHA-256 checksums).

    python -m training.ship runs/default --name default [--eval out/eval.json --plots out/eval]
        [--mirrored] [--latched] [--latched-sagittal]

`--latched` ships the policy with the sensed sideways lean of `mahru_gym.policies.latch` added
(`"latched": true`; `load_policy` returns a `LatchedLeanPolicy`): evaluate it as `--policy
latched:RUN` before shipping it so; `--latched-sagittal` likewise the sensed fore-and-aft lean
(`"latched_sagittal": true`; evaluate `latched-sagittal:RUN`, or with both
`latched-sagittal:latched:RUN`). `--mirrored` ships the policy averaged with its own mirror
image (`"mirrored": true` in the shipped `policy.json`; `load_policy` returns a
`MirroredPolicy`): evaluate it as `--policy mirrored:RUN` before shipping it so.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

from mahru_gym.policies.loading import (
    FILES,
    SHIPPED_DIR,
    WRAPPER_FLAGS,
    load_policy,
    resolve,
    write_checksums,
)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m training.ship")
    p.add_argument("run", type=Path)
    p.add_argument("--name", default="default")
    p.add_argument("--eval", type=Path, help="evaluation JSON to ship beside it")
    p.add_argument("--plots", type=Path, help="folder of evaluation PNGs to ship beside it")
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
    args = p.parse_args(argv)
    src = resolve(args.run)
    source = load_policy(src)  # refuses a broken run before copying
    # refuses a policy without the torso residual, or latched already, before copying
    from mahru_gym.errors import MahruGymError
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
                    p.error(f"{option}: {exc}")
        finally:
            env.close()
    dst = SHIPPED_DIR / args.name
    if dst.resolve() == src.resolve():
        p.error(f"{args.run}: the shipped folder {args.name!r} itself; ship from its run folder")
    if dst.exists():
        shutil.rmtree(dst)
    dst.mkdir(parents=True)
    for name in FILES:
        shutil.copy2(src / name, dst / name)
    flags = ("mirrored", *(x.flag for x in LATCHES))
    if any(getattr(args, k) for k in flags):
        meta = json.loads((dst / "policy.json").read_text())
        meta.update({k: True for k in flags if getattr(args, k)})
        (dst / "policy.json").write_text(json.dumps(meta, indent=2) + "\n")
    run = src.parent if src.name == "checkpoint" else src
    run_files = ("config.yaml", "command.txt", "versions.json", "git_rev.txt", "train_log.jsonl")
    for name in (*run_files, "distill_log.jsonl"):
        if (run / name).exists():
            shutil.copy2(run / name, dst / name)
    if args.eval:
        shutil.copy2(args.eval, dst / "evaluation.json")
    if args.plots:
        for png in sorted(args.plots.glob("*.png")):
            shutil.copy2(png, dst / png.name)
    write_checksums(dst)
    policy = load_policy(args.name)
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


if __name__ == "__main__":
    sys.exit(main())
