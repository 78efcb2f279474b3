"""Rendering of the walking env: an offscreen tracking camera ("rgb_array") or MuJoCo's passive
viewer ("human"), created on first use; the terrain heightfield is re-uploaded when it changes."""

from __future__ import annotations

import contextlib
import numbers
import os
import sys
from typing import Any

import mujoco

from mahru_gym.errors import ConfigError, MahruGymError
from mahru_gym.sim import terrain


class RenderError(MahruGymError, RuntimeError):
    """A frame cannot be rendered (no OpenGL context: the message says which setting to use)."""


def check_frame_size(key: str, value: Any) -> None:
    """A frame's `width` or `height` [px]: an integer in [16, 4096] (`ConfigError` naming
    `key` otherwise)."""
    if (
        isinstance(value, bool)
        or not isinstance(value, numbers.Integral)
        or not 16 <= value <= 4096
    ):
        raise ConfigError(f"{key}: expected an integer in [16, 4096] px, got {value!r}")


class SceneView:
    """Frames of one MuJoCo model/data pair, tracking `track_body`.

    Args:
        width, height: offscreen frame size [px] ("rgb_array").
        has_terrain: the model has the terrain heightfield (uploaded on first render).
    """

    def __init__(self, width: int, height: int, has_terrain: bool) -> None:
        check_frame_size("width", width)
        check_frame_size("height", height)
        self.size = (int(width), int(height))
        self.has_terrain = has_terrain
        self._renderer: mujoco.Renderer | None = None
        self._camera: mujoco.MjvCamera | None = None
        self._viewer = None

    def rgb(self, model: mujoco.MjModel, data: mujoco.MjData, track_body: int):
        """An (height, width, 3) uint8 frame from the tracking camera."""
        if self._renderer is None:
            w, h = self.size
            model.vis.global_.offwidth = max(model.vis.global_.offwidth, w)
            model.vis.global_.offheight = max(model.vis.global_.offheight, h)
            try:
                self._renderer = mujoco.Renderer(model, height=h, width=w)
            except Exception as exc:  # noqa: BLE001 - no OpenGL context: MuJoCo's FatalError
                gl = os.environ.get("MUJOCO_GL")
                raise RenderError(
                    f"render: MuJoCo could not open an offscreen OpenGL context (MUJOCO_GL = "
                    f"{gl!r}: {type(exc).__name__}: {exc}); on a machine without a display set "
                    "MUJOCO_GL=egl (or osmesa) before importing mujoco"
                ) from None
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            cam.trackbodyid = track_body
            cam.distance, cam.azimuth, cam.elevation = 3.0, 135.0, -15.0
            self._camera = cam
            if self.has_terrain:
                self.upload_hfield(model)
        self._renderer.update_scene(data, self._camera)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        return self._renderer.render()

    def human(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Show the state in MuJoCo's passive viewer (opened on first call)."""
        if self._viewer is None:
            if sys.platform.startswith("linux") and not (
                os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
            ):  # GLFW would fail inside MuJoCo and end the interpreter, not raise
                raise RenderError(
                    'render_mode="human": no display (neither DISPLAY nor WAYLAND_DISPLAY is '
                    'set); on a headless machine use render_mode="rgb_array" with MUJOCO_GL=egl'
                )
            from mujoco import viewer

            self._viewer = viewer.launch_passive(model, data)
        self._viewer.sync()

    def upload_hfield(self, model: mujoco.MjModel) -> None:
        """Send a regenerated heightfield to the GPU context and the viewer, where open."""
        if self._renderer is None and self._viewer is None:
            return
        hid = terrain.hfield_geometry(model)[0]
        if self._renderer is not None:
            ctx = getattr(self._renderer, "_mjr_context", None)
            gl = getattr(self._renderer, "_gl_context", None)
            if ctx is not None:
                # into this renderer's own OpenGL context: the current one is whichever
                # rendered last, another env's where several render in one process
                with gl.as_current() if gl is not None else contextlib.nullcontext():
                    mujoco.mjr_uploadHField(model, ctx, hid)
        if self._viewer is not None:
            self._viewer.update_hfield(hid)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
