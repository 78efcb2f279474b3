"""Paper-style plots (matplotlib, imported lazily). Used by the CLIs and the figure scripts;
the math modules never plot."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mahru_gym.walking.footsteps import Footstep, sole_corners

#: colours of the overlaid trajectories (ZMP, CoM), one pair each, none of the reference's
#: (red ZMP, blue CoM) or the soles' (green left, grey right by default)
_EXTRA_COLORS = (("tab:orange", "tab:purple"), ("tab:brown", "tab:pink"), ("tab:olive", "tab:cyan"))


def pyplot():
    """`matplotlib.pyplot` with the non-interactive Agg backend (for scripts writing PNGs)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_footprints(
    ax,
    feet: Sequence[Footstep],
    length: float,
    width: float,
    colors: tuple[str, str] = ("tab:blue", "tab:red"),
) -> None:
    """Sole rectangles from above (`colors`: left, right; default blue, red), labelled once."""
    seen = set()
    for f in feet:
        c = sole_corners(f, length, width)
        c = np.vstack([c, c[:1]])
        label = None if f.side in seen else f"{f.side} sole"
        seen.add(f.side)
        ax.plot(
            c[:, 0],
            c[:, 1],
            color=colors[0] if f.side == "left" else colors[1],
            lw=0.8,
            label=label,
        )


def plot_pattern(
    arrays: dict[str, np.ndarray],
    feet: Sequence[Footstep],
    out: str | Path,
    foot_size: tuple[float, float] = (0.22, 0.12),
    title: str = "",
    extra: dict[str, dict[str, np.ndarray]] | None = None,
    dpi: int = 110,
    layout: str = "side",
    sole_colors: tuple[str, str] = ("tab:green", "tab:gray"),
    panel_titles: tuple[str, str, str] | None = None,
) -> Path:
    """ZMP and CoM in x and y against time, and the footprints from above (paper Figs 10-15).

    Args:
        arrays: sampled reference (`t`, `zmp` (M, 2), `com` (M, >=2)).
        feet: footholds to draw.
        extra: other trajectories to overlay, name -> {"t", "zmp", "com"} (e.g. measured).
        dpi: resolution of the PNG.
        layout: "side" (footprints right of the time plots) or "top" (footprints above them,
            for long, narrow paths).
        sole_colors: colours of the left and right soles (not the ZMP's red and the CoM's blue).
        panel_titles: titles of the X, Y and footprint panels.
    """
    plt = pyplot()
    fig = plt.figure(figsize=(12, 7.5))
    if layout == "top":
        gs = fig.add_gridspec(2, 2, height_ratios=[1, 1])
        axes = [fig.add_subplot(gs[1, 0]), fig.add_subplot(gs[1, 1]), fig.add_subplot(gs[0, :])]
    else:
        gs = fig.add_gridspec(2, 2, width_ratios=[1.4, 1])
        axes = [fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[1, 0]), fig.add_subplot(gs[:, 1])]
    t = arrays["t"]
    for k, (ax, lab) in enumerate(zip(axes[:2], ("X", "Y"), strict=True)):
        ax.plot(t, arrays["zmp"][:, k], label="ZMP reference", color="tab:red")
        ax.plot(t, arrays["com"][:, k], label="CoM reference", color="tab:blue")
        for (name, tr), (zc, cc) in zip((extra or {}).items(), _EXTRA_COLORS, strict=False):
            if "zmp" in tr:
                ax.plot(tr["t"], tr["zmp"][:, k], lw=0.8, color=zc, label=f"ZMP {name}")
            if "com" in tr:
                ax.plot(tr["t"], tr["com"][:, k], lw=0.8, ls="--", color=cc, label=f"CoM {name}")
        ax.set_ylabel(f"{lab} [m]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axes[1].set_xlabel("time [s]")
    if layout == "top":
        axes[0].set_xlabel("time [s]")
    ax = axes[2]
    draw_footprints(ax, feet, *foot_size, colors=sole_colors)
    ax.plot(arrays["zmp"][:, 0], arrays["zmp"][:, 1], color="tab:red", lw=1, label="ZMP reference")
    ax.plot(arrays["com"][:, 0], arrays["com"][:, 1], color="tab:blue", lw=1, label="CoM reference")
    for (name, tr), (zc, cc) in zip((extra or {}).items(), _EXTRA_COLORS, strict=False):
        if "zmp" in tr:
            ax.plot(tr["zmp"][:, 0], tr["zmp"][:, 1], lw=0.6, color=zc, label=f"ZMP {name}")
        if "com" in tr:
            ax.plot(
                tr["com"][:, 0], tr["com"][:, 1], lw=0.6, ls="--", color=cc, label=f"CoM {name}"
            )
    ax.set_aspect("equal", "datalim")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    for ax, text in zip(axes, panel_titles or (), strict=False):
        ax.set_title(text, fontsize=10)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out
