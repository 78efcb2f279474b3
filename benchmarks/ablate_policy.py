"""Which part of a saved residual policy helps, or hurts, against one push? An ablation.

The policy walks the evaluation protocol's push scenario (`envs.scenarios`: 0.2 m/s on flat
ground, 4 s warm-up, a 0.1 s torso push at one gait phase, survival = no fall within 3 s), with
some of its action groups forced to zero (the nominal value of that correction): the CoM offsets
(`com_x`, `com_y`), the ankle offsets (the four `*_ankle_*`) and, with the foothold residual,
the landing offsets (`foothold_*`). Per (direction, phase) it prints the largest impulse survived
(bisection to `--tol`) for the whole policy, each group removed, each group alone, and the zero
residual (every group removed), all in the same run.

    .venv/bin/python benchmarks/ablate_policy.py [--policy foothold] [--directions forward]
        [--phases 0,0.5] [--tol 0.5] [--json FILE]

An ablation is a probe, not a controller: a group that is harmful alone may still be needed by
the others, and the policy was never trained without it.
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np

import mahru_gym  # noqa: F401  (registers the envs)
from mahru_gym.envs.scenarios import max_impulse
from mahru_gym.evaluation import DIRECTIONS
from mahru_gym.policies import load_policy

GROUPS = {"com": "com_", "ankle": "_ankle_", "foothold": "foothold_"}  # name substrings
TRIAL = {"warmup_s": 4.0, "duration_s": 0.1, "settle_s": 3.0, "seed": 0}  # the protocol's


class Ablated:
    """`policy`'s action with the groups not in `keep` set to zero (`predict` interface)."""

    def __init__(self, policy, action_names: tuple[str, ...], keep: tuple[str, ...]) -> None:
        self.policy = policy
        self.mask = np.array(
            [any(GROUPS[g] in n for g in keep) for n in action_names],
            np.float32,
        )

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        action, state = self.policy.predict(observation, state, episode_start, deterministic)
        return np.asarray(action, np.float32) * self.mask, state


def variants(groups: tuple[str, ...]) -> dict[str, tuple[str, ...]]:
    out = {"policy": groups}
    for g in groups:
        out[f"without {g}"] = tuple(k for k in groups if k != g)
    for g in groups:
        out[f"{g} only"] = (g,)
    out["zero residual"] = ()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--policy", default="foothold", help="shipped name or run folder")
    ap.add_argument(
        "--directions", default="forward", help="comma-separated: " + ", ".join(DIRECTIONS)
    )
    ap.add_argument("--phases", default="0,0.5", help="gait phases in [0, 1)")
    ap.add_argument("--tol", type=float, default=0.5, help="bisection tolerance [N s]")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    policy = load_policy(args.policy)
    env = policy.make_env(
        pushes=False,
        randomize=False,
        terrain_amplitude_m=0.0,
        calm_episode_prob=0.0,
        command=(0.2, 0.0, 0.0),
        episode_s=10.0,
    )
    names = env.unwrapped.observation_layout.action_names
    groups = tuple(g for g, part in GROUPS.items() if any(part in n for n in names))
    owners = [[g for g in groups if GROUPS[g] in n] for n in names]
    if any(len(o) != 1 for o in owners):  # every action dimension in exactly one group
        raise SystemExit(f"action names {names} do not split into the groups {GROUPS}")
    cases = variants(groups)
    directions = args.directions.split(",")
    for d in directions:
        if d not in DIRECTIONS:
            ap.error(f"--directions: {d!r} is not one of {', '.join(DIRECTIONS)}")
    phases = [float(p) for p in args.phases.split(",")]
    if any(not 0.0 <= p < 1.0 for p in phases):
        ap.error(f"--phases: each must be in [0, 1), got {args.phases}")
    if not args.tol > 0.0:
        ap.error(f"--tol: must be > 0 N s, got {args.tol}")
    print(f"policy {args.policy}: largest impulse survived [N s]")
    print("| direction | phase | " + " | ".join(cases) + " |")
    print("|---|---|" + "---|" * len(cases))
    rows = []
    for d, ph in itertools.product(directions, phases):
        row = {"direction": d, "phase": ph}
        for name, keep in cases.items():
            row[name] = max_impulse(
                env,
                Ablated(policy, names, keep),
                DIRECTIONS[d],
                ph,
                hi_ns=40.0,
                tol_ns=args.tol,
                **TRIAL,
            )
        rows.append(row)
        print(f"| {d} | {ph:g} | " + " | ".join(f"{row[n]:.1f}" for n in cases) + " |", flush=True)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(
            json.dumps({"args": vars(args) | {"json": str(args.json)}, "rows": rows}, indent=2)
        )


if __name__ == "__main__":
    main()
