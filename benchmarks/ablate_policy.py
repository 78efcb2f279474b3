"""Which part of a saved residual policy helps, or hurts, against one push? An ablation.

The policy walks the evaluation protocol's push scenario (`--protocol`, the trials of
`evaluation.evaluate`: 0.2 m/s on flat ground, 4 s warm-up, a 0.1 s torso push at one gait
phase, survival = no fall within 3 s), with some of its action groups forced to zero (the
nominal value of that correction): the CoM offsets (`com_x`, `com_y`), the ankle offsets (the
four `*_ankle_*`), with the foothold residual the landing offsets (`foothold_*`), with the
timing residual the playback rate (`gait_rate`), and with the torso residual the upper body's
lean (`torso_*`). Per (direction, phase) it prints the largest impulse survived (bisection to
the protocol's tolerance, or `--tol`) for the whole policy, each group removed, each group
alone, and the zero residual (every group removed), all in the same run.

    .venv/bin/python benchmarks/ablate_policy.py [--policy foothold] [--directions forward]
        [--phases 0,0.5] [--tol 0.5] [--protocol configs/eval/default.yaml] [--json FILE]

An ablation is a probe, not a controller: a group that is harmful alone may still be needed by
the others, and the policy was never trained without it.
"""

from __future__ import annotations

import argparse
import itertools

import gymnasium as gym
import numpy as np

import mahru_gym  # noqa: F401  (registers the envs)
from mahru_gym.evaluation import (
    add_probe_arguments,
    probe_protocol,
    protocol_max_impulse,
    push_env_kwargs,
    write_probe_json,
)
from mahru_gym.policies import load_policy

GROUPS = {
    "com": "com_",
    "ankle": "_ankle_",
    "foothold": "foothold_",
    "timing": "gait_rate",
    "torso": "torso_",
}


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
    add_probe_arguments(ap, "forward")
    args = ap.parse_args()
    policy = load_policy(args.policy)
    protocol = probe_protocol(ap, args)  # the protocol's trials, these phases and directions
    env = gym.make(policy.env_id, **push_env_kwargs(policy.env_kwargs, protocol))
    names = env.unwrapped.observation_layout.action_names
    groups = tuple(g for g, part in GROUPS.items() if any(part in n for n in names))
    owners = [[g for g in groups if GROUPS[g] in n] for n in names]
    if any(len(o) != 1 for o in owners):  # every action dimension in exactly one group
        raise SystemExit(f"action names {names} do not split into the groups {GROUPS}")
    cases = variants(groups)
    print(f"policy {args.policy}: largest impulse survived [N s]")
    print("| direction | phase | " + " | ".join(cases) + " |")
    print("|---|---|" + "---|" * len(cases))
    rows = []
    for d, ph in itertools.product(protocol.push_directions, protocol.push_phases):
        row = {"direction": d, "phase": ph}
        for name, keep in cases.items():
            ablated = Ablated(policy, names, keep)
            row[name] = protocol_max_impulse(env, ablated, d, ph, protocol)
        rows.append(row)
        print(f"| {d} | {ph:g} | " + " | ".join(f"{row[n]:.1f}" for n in cases) + " |", flush=True)
    write_probe_json(args, rows)


if __name__ == "__main__":
    main()
