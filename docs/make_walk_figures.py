"""Figures of the nominal gait in MuJoCo (README): measured vs reference ZMP/CoM of the zigzag
walk (the paper's Figs 14-15 on the simulated robot) and a montage of video frames.

    MUJOCO_GL=egl python docs/make_walk_figures.py [--out docs/figures]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from mahru_gym.plots import plot_pattern, pyplot  # noqa: E402
from mahru_gym.robot.names import PELVIS_BODY  # noqa: E402
from mahru_gym.sim.runner import run_walk  # noqa: E402
from mahru_gym.sim.session import WalkSession  # noqa: E402
from mahru_gym.walking.build import reference_for_path  # noqa: E402

OUT = Path(__file__).resolve().parent / "figures"


class FrameGrabber:
    """Keeps frames at given times (a stand-in `recorder` for `run_walk`)."""

    def __init__(self, model, times, width=300, height=420):
        self.renderer = mujoco.Renderer(model, height=height, width=width)
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self.cam.trackbodyid = model.body(PELVIS_BODY).id
        self.cam.distance, self.cam.azimuth, self.cam.elevation = 1.9, 150.0, -8.0
        self.times = list(times)
        self.frames: list[tuple[float, np.ndarray]] = []

    def maybe_capture(self, model, data, t):
        if self.times and t >= self.times[0]:
            self.times.pop(0)
            self.renderer.update_scene(data, self.cam)
            self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            self.frames.append((t, self.renderer.render().copy()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT, help="output folder (docs/figures)")
    out = ap.parse_args().out
    out.mkdir(parents=True, exist_ok=True)
    session = WalkSession()
    walks = [("zigzag", (9.0, 9.4, 9.8)), ("side_left", (4.4, 4.8)), ("turn_left", (5.0,))]
    montage = []
    for name, times in walks:
        ref = reference_for_path(name)
        grab = FrameGrabber(session.model, times)
        res = run_walk(session, ref, recorder=grab)
        montage += [(name, t, f) for t, f in grab.frames]
        if name == "zigzag":
            log = res.log
            plot_pattern(
                {"t": log["t"], "zmp": log["zmp_ref"], "com": log["com_ref"]},
                ref.generator.footholds(),
                out / "walk_zigzag_measured.png",
                (session.spec.foot_length_m, session.spec.foot_width_m),
                title="Zigzag walk of MAHRU-R in MuJoCo (cf. paper Figs 13-15): reference vs "
                "measured (ankle F/T) ZMP, reference vs simulated CoM",
                extra={"measured": {"t": log["t"], "zmp": log["zmp"], "com": log["com"]}},
                layout="top",  # a long, narrow path: the footprints across the top
            )
        grab.renderer.close()
    plt = pyplot()
    fig, axes = plt.subplots(1, len(montage), figsize=(2.6 * len(montage), 3.2))
    for ax, (name, t, frame) in zip(axes, montage, strict=True):
        ax.imshow(frame)
        ax.set_title(f"{name}, t = {t:.1f} s", fontsize=8)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(out / "walk_frames.png", dpi=90)
    print("wrote", out / "walk_zigzag_measured.png", out / "walk_frames.png")


if __name__ == "__main__":
    main()
