"""Reproduce the figures of Hong, Oh, You & Oh (2009) with the project's own generator.

    python docs/make_pattern_figures.py [--out docs/figures]

Writes (and prints the key numbers of):

* `fig06_zmp_offsets.png`: initial ZMP offsets -0.04..0.04 m (paper Fig 6);
* `fig07_com_offsets.png`: initial CoM offsets -0.04..0.04 m (paper Fig 7);
* `fig08_09_slope.png`: SSP ZMP slope 0.25 m/s against 0, positions and velocities (Figs 8, 9);
* `fig10_11_square.png`: the square walk, footprints and ZMP/CoM against time (Figs 10, 11);
* `fig13_15_zigzag.png`: the zigzag walk, footprints and ZMP/CoM against time (Figs 13-15).

Timing as in the paper: T1 = 1.0 s, Ts = 0.8 s, Td = 0.2 s, step 0.2 m, width 0.18 m (zigzag:
Ts = 0.95 s, Td = 0.15 s); z_c = 0.65 m (docs/METHOD.md §5.2, D10).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from mahru_gym.plots import plot_pattern, pyplot
from mahru_gym.walking import FootstepLimits, FootstepList, GaitConfig, PatternGenerator, named_path
from mahru_gym.walking.reference import WalkingReference

OFFSETS = (-0.04, -0.02, 0.0, 0.02, 0.04)  # [m]
DT = 0.005  # [s]
LIMITS = FootstepLimits()


def straight(steps: int, gait: GaitConfig | None = None, **start) -> PatternGenerator:
    """A straight walk of `steps` 0.2 m steps (plus the closing step), run to the end."""
    p = named_path("straight", gait, steps=steps)
    src = FootstepList(p.start_left, p.start_right, p.footsteps, LIMITS, p.gait.step_width)
    gen = PatternGenerator(p.gait, src, **start)
    gen.run_to_end()
    return gen


def sampled(gen: PatternGenerator, t_end: float | None = None) -> dict[str, np.ndarray]:
    times = np.arange(0.0, (t_end or gen.t_end + 0.5) + 1e-9, DT)
    return WalkingReference(gen).sample_arrays(times)


def offsets_figure(kind: str, out: Path) -> dict[str, float]:
    """Fig 6 (kind 'zmp') or Fig 7 (kind 'com'): initial offsets along x (sagittal panel) and
    along y (lateral panel); ZMP solid, CoM dashed."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(10, 7.5), sharex=True)
    colours = ("tab:blue", "tab:cyan", "black", "tab:orange", "tab:red")
    nominal = straight(6)
    t3 = nominal.phases[2].t_end
    worst_after_t3, phase1 = 0.0, {0: [0.0, 0.0], 1: [0.0, 0.0]}
    for a, ax in enumerate(axes):
        for off, col in zip(OFFSETS, colours, strict=True):
            start = np.zeros(2)
            start[a] = off
            gen = straight(6, **{f"{kind}_xy": start})
            s = sampled(gen, 6.0)
            ax.plot(s["t"], s["zmp"][:, a], color=col, lw=1.2, label=f"ZMP, offset {off:+.2f} m")
            ax.plot(
                s["t"],
                s["com"][:, a],
                color=col,
                lw=1.0,
                ls="--",
                label=f"CoM, offset {off:+.2f} m",
            )
            for p, q in zip(nominal.phases[3:], gen.phases[3:], strict=True):
                tau = np.linspace(0.0, p.duration, 50)
                worst_after_t3 = max(
                    worst_after_t3, np.abs(p.evaluate(tau)[0] - q.evaluate(tau)[0]).max()
                )
            first = s["zmp"][s["t"] <= nominal.phases[0].t_end, a]
            phase1[a] = [min(phase1[a][0], first.min()), max(phase1[a][1], first.max())]
        ax.axvline(t3, color="k", lw=0.7, ls=":")
        ax.set_ylabel(f"{'x (sagittal)' if a == 0 else 'y (lateral)'} [m]")
        ax.grid(alpha=0.3)
        ax.set_title(f"initial {kind.upper()} offset along {'x' if a == 0 else 'y'}")
    axes[0].legend(fontsize=7, ncol=2, loc="upper left")
    axes[1].set_xlabel("time [s]  (dotted: t3, end of the first step)")
    fig_no = 6 if kind == "zmp" else 7
    fig.suptitle(
        f"Fig {fig_no} analogue: initial {kind.upper()} position from -0.04 to 0.04 m\n"
        "T1 = 1.0 s, Ts = 0.8 s, Td = 0.2 s, step 0.2 m, width 0.18 m"
    )
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return {
        "max_com_difference_after_t3_m": float(worst_after_t3),
        "phase1_zmp_range_x_m": phase1[0],
        "phase1_zmp_range_y_m": phase1[1],
    }


def slope_figure(out: Path) -> dict[str, float]:
    """Figs 8 and 9: sagittal ZMP and CoM, positions and velocities, slope 0 and 0.25 m/s."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(10, 7.5), sharex=True)
    peaks = {}
    for slope, col in ((0.0, "tab:gray"), (0.25, "tab:red")):
        s = sampled(straight(10, GaitConfig(zmp_slope=slope)))
        lab = f"slope {slope:g} m/s"
        axes[0].plot(s["t"], s["zmp"][:, 0], color=col, lw=1.2, label=f"ZMP, {lab}")
        axes[0].plot(s["t"], s["com"][:, 0], color=col, lw=1.0, ls="--", label=f"CoM, {lab}")
        axes[1].plot(
            s["t"], s["zmp_vel"][:, 0], color=col, lw=1.0, alpha=0.6, label=f"ZMP velocity, {lab}"
        )
        axes[1].plot(
            s["t"], s["com_vel"][:, 0], color=col, lw=1.8, ls="--", label=f"CoM velocity, {lab}"
        )
        peaks[f"peak_com_velocity_slope_{slope:g}_m_s"] = float(np.abs(s["com_vel"][:, 0]).max())
    axes[0].set_ylabel("x [m]")
    axes[0].set_title("Fig 8: ZMP and CoM position (sagittal)")
    axes[1].set_ylabel("x velocity [m/s]")
    axes[1].set_title(
        f"Fig 9: ZMP and CoM velocity; peak CoM velocity "
        f"{peaks['peak_com_velocity_slope_0_m_s']:.3f} m/s (slope 0) vs "
        f"{peaks['peak_com_velocity_slope_0.25_m_s']:.3f} m/s (slope 0.25)"
    )
    axes[1].set_ylim(-0.5, 1.6)
    axes[1].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    fig.suptitle(
        "Figs 8/9 analogue: Ts = 0.8 s, Td = 0.2 s, step 0.2 m, SSP ZMP slope 0.25 m/s vs 0"
    )
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return peaks


def path_figure(
    name: str, title: str, out: Path, layout: str, panels: tuple[str, str, str]
) -> dict:
    """Figs 10/11 (square) and 13-15 (zigzag): footprints from above and ZMP/CoM against time."""
    p = named_path(name)
    gen = PatternGenerator(
        p.gait, FootstepList(p.start_left, p.start_right, p.footsteps, LIMITS, p.gait.step_width)
    )
    gen.run_to_end()
    s = sampled(gen)
    plot_pattern(
        s,
        gen.footholds(),
        out,
        (LIMITS.foot_length, LIMITS.foot_width),
        title=title,
        dpi=80,
        layout=layout,
        sole_colors=("tab:green", "tab:purple"),
        panel_titles=panels,
    )
    return {
        "duration_s": float(gen.t_end),
        "footsteps": len(p.footsteps),
        "final_zmp_m": [float(v) for v in gen.final_zmp()],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "figures")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    numbers = {
        "fig06": offsets_figure("zmp", args.out / "fig06_zmp_offsets.png"),
        "fig07": offsets_figure("com", args.out / "fig07_com_offsets.png"),
        "fig08_09": slope_figure(args.out / "fig08_09_slope.png"),
        "fig10_11": path_figure(
            "square",
            "Figs 10/11 analogue: square walk, Ts 0.8 s, Td 0.2 s, step 0.2 m, "
            "turn 15 deg/stride, slope 0",
            args.out / "fig10_11_square.png",
            "side",
            ("Fig 11: ZMP and CoM, X", "Fig 11: ZMP and CoM, Y", "Fig 10: footprints, ZMP, CoM"),
        ),
        "fig13_15": path_figure(
            "zigzag",
            "Figs 13-15 analogue: zigzag walk, Ts 0.95 s, Td 0.15 s, step 0.2 m, "
            "turn 10 deg/stride, slope 0",
            args.out / "fig13_15_zigzag.png",
            "top",
            ("Fig 14: ZMP and CoM, X", "Fig 15: ZMP and CoM, Y", "Fig 13: footprints, ZMP, CoM"),
        ),
    }
    for fig, vals in numbers.items():
        print(
            fig,
            ", ".join(
                f"{k} = {np.round(v, 4).tolist() if isinstance(v, list) else f'{v:.4g}'}"
                for k, v in vals.items()
            ),
        )
    for png in sorted(args.out.glob("fig*.png")):
        print(f"wrote {png} ({png.stat().st_size // 1024} KB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
