"""Rough ground: a seeded heightfield written into the terrain scene's `terrain` hfield.

Heights are smoothed uniform noise scaled to `[0, amplitude]` (bumps only upward from the flat
floor at z = 0), optionally on a gentle incline along +x, with a flat patch around the start
pose that blends into the noise over one smoothing length.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from scipy.ndimage import gaussian_filter

from mahru_gym.errors import ConfigError
from mahru_gym.robot.names import TERRAIN_HFIELD


def hfield_geometry(model: mujoco.MjModel) -> tuple[int, int, int, float, float, float]:
    """`(id, nrow, ncol, half_x [m], half_y [m], elevation [m])` of the terrain heightfield."""
    hid = model.hfield(TERRAIN_HFIELD).id
    hx, hy, elev, _ = model.hfield_size[hid]
    return (
        hid,
        int(model.hfield_nrow[hid]),
        int(model.hfield_ncol[hid]),
        float(hx),
        float(hy),
        float(elev),
    )


def cell_size_m(model: mujoco.MjModel) -> float:
    """Spacing of the heightfield samples [m]."""
    _, nrow, ncol, hx, hy, _ = hfield_geometry(model)
    return max(2 * hx / (ncol - 1), 2 * hy / (nrow - 1))


def check_scale(scale_m: float, cell_m: float) -> None:
    """The smoothing length must span two heightfield cells; `ConfigError` naming both keys."""
    if scale_m < 2 * cell_m - 1e-12:
        raise ConfigError(
            f"terrain_scale_m = {scale_m}: must be >= 2 terrain cells "
            f"(terrain_cell_m = {cell_m}), i.e. >= {2 * cell_m:g} m"
        )


def check_height_range(
    amplitude_m: float, slope_rad: float, flat_radius_m: float, half_x_m: float, elevation_m: float
) -> None:
    """The highest point `make_heights` can reach (the bumps' peak on the incline at the field's
    +x edge) must fit the heightfield's elevation range; `ConfigError` naming
    `terrain_slope_rad` (and the amplitude) with the largest slope allowed there, so a config
    fails when it is made, not at every reset."""
    run = max(half_x_m - flat_radius_m, 0.0)  # the incline's length to the field's edge
    top = amplitude_m + float(np.tan(slope_rad)) * run
    if top > elevation_m + 1e-9:
        room = max(elevation_m - amplitude_m, 0.0)
        allowed = float(np.arctan(room / run)) if run > 0 else 0.0
        allowed = math.floor(allowed * 1e4) / 1e4  # printed to 4 decimals: rounded down
        raise ConfigError(
            f"terrain_slope_rad = {slope_rad} with terrain_amplitude_m = {amplitude_m}: the "
            f"terrain would rise to {top:.3f} m at the field's edge ({half_x_m:g} m), above its "
            f"{elevation_m:g} m range; allowed terrain_slope_rad <= {allowed:.4f} rad here "
            f"(terrain_flat_radius_m = {flat_radius_m})"
        )


def flat_radius_needed(
    rects_m: list[tuple[float, float, float, float]], shape: tuple[int, int], half_size_m
) -> float:
    """The smallest flat-patch radius [m] (`make_heights`' `flat_radius_m`) that keeps the
    ground exactly flat under the axis-aligned rectangles `rects_m` (`(x_min, x_max, y_min,
    y_max)` each, world frame [m]): the largest distance from the origin of a sample of the
    heightfield cells they overlap. Samples within the patch are 0 (the blend and the incline
    start at its edge), and MuJoCo's heightfield surface over a cell is made of its four
    samples, so a cell with one sample beyond the patch can rise under a sole."""
    nrow, ncol = shape
    hx, hy = half_size_m
    cx, cy = 2 * hx / (ncol - 1), 2 * hy / (nrow - 1)
    need = 0.0
    for x0, x1, y0, y1 in rects_m:
        xs = (-hx + math.floor((x0 + hx) / cx) * cx, -hx + math.ceil((x1 + hx) / cx) * cx)
        ys = (-hy + math.floor((y0 + hy) / cy) * cy, -hy + math.ceil((y1 + hy) / cy) * cy)
        need = max(need, max(math.hypot(x, y) for x in xs for y in ys))
    return need


def make_heights(
    rng: np.random.Generator,
    shape: tuple[int, int],
    half_size_m: tuple[float, float],
    amplitude_m: float,
    scale_m: float,
    slope_rad: float = 0.0,
    flat_radius_m: float = 0.5,
) -> np.ndarray:
    """Heights (nrow, ncol) [m] over `[-hx, hx] x [-hy, hy]`, rows along y, columns along x.

    Args:
        amplitude_m: peak bump height above the floor [m] (0: flat).
        scale_m: smoothing length (Gaussian sigma) [m].
        slope_rad: incline along +x beyond the flat patch [rad].
        flat_radius_m: radius of the flat patch around the origin [m].
    """
    nrow, ncol = shape
    hx, hy = half_size_m
    x = np.linspace(-hx, hx, ncol)
    y = np.linspace(-hy, hy, nrow)
    heights = np.zeros(shape)
    if amplitude_m > 0.0:
        cell = 2 * hx / (ncol - 1)
        noise = gaussian_filter(rng.uniform(0.0, 1.0, shape), sigma=scale_m / cell, mode="wrap")
        lo, hi = noise.min(), noise.max()
        heights = amplitude_m * (noise - lo) / max(hi - lo, 1e-12)
    r = np.hypot(x[None, :], y[:, None])
    blend = np.clip((r - flat_radius_m) / max(scale_m, 1e-6), 0.0, 1.0)
    heights *= blend * blend * (3 - 2 * blend)  # smoothstep from the flat patch to the noise
    if slope_rad > 0.0:
        heights += np.tan(slope_rad) * np.clip(x[None, :] - flat_radius_m, 0.0, None)
    return heights


def write_heights(model: mujoco.MjModel, heights_m: np.ndarray) -> None:
    """Write heights [m] into the terrain hfield (MuJoCo stores them as fractions of the
    elevation). Raises `ConfigError` if they exceed the elevation range."""
    hid, nrow, ncol, _, _, elev = hfield_geometry(model)
    if heights_m.shape != (nrow, ncol):
        raise ConfigError(
            f"terrain: expected heights of shape {(nrow, ncol)}, got {heights_m.shape}"
        )
    top = float(heights_m.max())
    if top > elev + 1e-9 or float(heights_m.min()) < 0.0:
        raise ConfigError(
            f"terrain: heights span [{heights_m.min():.3f}, {top:.3f}] m; allowed [0, {elev}] m "
            f"(lower terrain_amplitude_m or terrain_slope_rad)"
        )
    adr = int(model.hfield_adr[hid])
    model.hfield_data[adr : adr + nrow * ncol] = (heights_m / elev).ravel()


def height_at(model: mujoco.MjModel, x: float, y: float) -> float:
    """Terrain height [m] at world (x, y) (nearest sample)."""
    hid, nrow, ncol, hx, hy, elev = hfield_geometry(model)
    c = int(round((x + hx) / (2 * hx) * (ncol - 1)))
    r = int(round((y + hy) / (2 * hy) * (nrow - 1)))
    if not (0 <= c < ncol and 0 <= r < nrow):
        return 0.0
    return float(model.hfield_data[int(model.hfield_adr[hid]) + r * ncol + c] * elev)
