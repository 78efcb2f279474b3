"""Training curves of a run from its TensorBoard logs.

python docs/make_training_curve.py runs/default [--out docs/figures/training_curve.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from mahru_gym.plots import pyplot

TAGS = (
    ("rollout/ep_len_mean", "episode length [policy steps]"),
    ("episodes/fall_rate", "fall rate per rollout"),
    ("pushes/survived_impulse_mean_ns", "mean push survived [N s]"),
    ("curriculum/level", "curriculum level"),
)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("run", type=Path)
    p.add_argument("--out", type=Path, default=Path("docs/figures/training_curve.png"))
    a = p.parse_args()
    series: dict[str, list] = {t: [] for t, _ in TAGS}
    for f in sorted((a.run / "tb").glob("*/events*")):
        ea = EventAccumulator(str(f))
        ea.Reload()
        for t, _ in TAGS:
            if t in ea.Tags()["scalars"]:
                series[t] += [(e.step, e.value) for e in ea.Scalars(t)]
    plt = pyplot()
    fig, axes = plt.subplots(1, len(TAGS), figsize=(4 * len(TAGS), 3))
    for ax, (t, label) in zip(axes, TAGS, strict=True):
        if series[t]:
            x, y = np.array(sorted(series[t])).T
            ax.plot(x / 1e3, y, lw=0.6, alpha=0.5)
            k = max(1, len(y) // 20)
            ax.plot(x[k - 1 :] / 1e3, np.convolve(y, np.ones(k) / k, mode="valid"), lw=1.5)
        ax.set_xlabel("env steps [k]")
        ax.set_title(label, fontsize=9)
    fig.tight_layout()
    a.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out, dpi=90)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
