"""Headless video of a simulated walk.

Offscreen rendering on a CPU box needs `MUJOCO_GL=egl` (or `osmesa`) in the environment. MuJoCo
reads it once, when `mujoco` is first imported, so it must be set before that (in the shell; the
walk CLI sets `MUJOCO_GL=egl` for `--video` unless it is set); setting it here would be too late.

Shadows and reflections are off by default: on a CPU (Mesa llvmpipe) they cost 3-10x
(docs/METHOD.md §13). The camera tracks the pelvis.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from mahru_gym.errors import OutputError
from mahru_gym.robot.names import PELVIS_BODY


class VideoRecorder:
    """Captures frames at `fps` from a tracking camera and writes an mp4 on `close`."""

    def __init__(
        self,
        path: str | Path,
        model: mujoco.MjModel,
        fps: int = 25,  # divides the 50 Hz control tick: evenly spaced frames
        width: int = 640,
        height: int = 480,
        distance: float = 3.0,
        azimuth: float = 135.0,
        elevation: float = -15.0,
    ) -> None:
        import imageio.v2 as imageio

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        self.renderer = mujoco.Renderer(model, height=height, width=width)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self.camera.trackbodyid = model.body(PELVIS_BODY).id
        self.camera.distance, self.camera.azimuth, self.camera.elevation = (
            distance,
            azimuth,
            elevation,
        )
        self.period = 1.0 / fps
        self.next_t = -np.inf
        self.frames = 0
        self.writer = imageio.get_writer(
            str(self.path), fps=fps, codec="libx264", quality=6, macro_block_size=8
        )
        self.last_frame: np.ndarray | None = None

    def maybe_capture(self, model: mujoco.MjModel, data: mujoco.MjData, t: float) -> None:
        """Capture the state at simulated time `t` [s] for every video frame due by then: one
        frame per period, the same picture repeated where the calls come less often than the
        frames (a policy below the video's rate), so the video plays in real time."""
        if t + 1e-9 < self.next_t:
            return
        if self.next_t == -np.inf:
            due, self.next_t = 1, t + self.period
        else:
            due = 0
            while self.next_t <= t + 1e-9:
                due += 1
                self.next_t += self.period
        self.renderer.update_scene(data, self.camera)
        scn = self.renderer.scene
        scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        frame = self.renderer.render()
        for _ in range(due):
            self.writer.append_data(frame)
        self.last_frame = frame
        self.frames += due

    def close(self) -> None:
        self.writer.close()
        self.renderer.close()


def open_video(path: str | Path, model: mujoco.MjModel, option: str = "--video") -> VideoRecorder:
    """A `VideoRecorder` writing `path`; `OutputError` naming `option` (the command line's) if it
    cannot be written or rendered (no offscreen OpenGL)."""
    try:
        return VideoRecorder(path, model)
    except OSError as exc:
        raise OutputError(f"{option}: cannot write '{path}' ({exc.strerror or exc})") from exc
    except Exception as exc:  # noqa: BLE001 - no offscreen OpenGL (MUJOCO_GL)
        detail = " ".join(str(exc).split()) or type(exc).__name__
        raise OutputError(
            f"{option}: cannot render offscreen ({detail}); MuJoCo needs MUJOCO_GL=egl "
            "(or osmesa) and its libraries"
        ) from exc
