"""`python -m mahru_gym.native build`: compile the opt-in IK + feed-forward core (see the package
docstring; `build --force` compiles again and replaces a cached, maybe broken, build);
`python -m mahru_gym.native path`: where this source, `pin` and `mujoco` build to."""

from __future__ import annotations

import argparse
import sys

from mahru_gym.native import NativeError, build, build_path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mahru_gym.native", description=__doc__)
    ap.add_argument("command", choices=("build", "path"))
    ap.add_argument(
        "--force", action="store_true", help="build: compile again and replace a cached build"
    )
    args = ap.parse_args(argv)
    if args.force and args.command != "build":
        ap.error("--force applies to build only (path compiles nothing)")
    try:
        print(build(force=args.force) if args.command == "build" else build_path())
    except NativeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
