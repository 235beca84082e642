"""Area-integrated pixels where the geometry is not smooth within a pixel.

One ray through a pixel's centre is exact where the surface is smooth over the pixel
(its footprint on the projector enters the projector blur as a variance, see
:func:`~packscan.sim.cast.footprint_variance`), but a pixel across an object's outline,
a crease, a shadow edge or a label edge sees two surfaces: a real pixel sums their
light, and so mixes two fringe phases. :func:`edge_pixels` finds those pixels from the
centre-ray geometry; :func:`sample_edges` casts k x k rays over each one's area (a
stratified grid), each with its own projector blur (its sub-pixel footprint from the
tangent plane at its hit); :meth:`EdgeSamples.values` averages their light.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.ndimage import maximum_filter, minimum_filter

from .cast import (
    PROFILE_RATE,
    PixelGeometry,
    blur_level,
    camera_rays,
    hit_surfaces,
    pixel_response,
    profile_map,
    shadowed,
)
from .lens import project
from .rig import Rig
from .scene import Scene

CREASE_PX = 0.5      # second difference of s (projector px) above which a pixel holds a crease
LABEL_EDGE_RATIO = 1.25  # gain ratio within a 3 x 3 neighbourhood that marks an albedo edge
ROW = 4096  # samples per row of the remap maps


def _rows(a: np.ndarray, fill: float) -> np.ndarray:
    """(n,) float32 -> (ceil(n / ROW), ROW), padded with ``fill``."""
    out = np.full(-(-len(a) // ROW) * ROW or ROW, fill, np.float32)
    out[: len(a)] = a
    return out.reshape(-1, ROW)


def edge_pixels(geo: PixelGeometry) -> np.ndarray:
    """Flat indices of the pixels whose area holds an edge of the geometry: another
    surface, a lit/unlit boundary, a crease (a jump in the slope of the projector
    coordinate) or an albedo edge within their 3 x 3 neighbourhood."""
    index = geo.object_index.astype(np.float32)
    edge = maximum_filter(index, 3) != minimum_filter(index, 3)
    lit = geo.lit.astype(np.uint8)
    edge |= maximum_filter(lit, 3) != minimum_filter(lit, 3)
    for col in (geo.map_u, geo.map_v):
        s = np.where(geo.hit, col, np.nan) / np.float32(PROFILE_RATE)
        for axis in (0, 1):
            second = np.abs(np.roll(s, 1, axis) - 2 * s + np.roll(s, -1, axis))
            bent = np.nan_to_num(second, nan=0.0) > CREASE_PX
            edge |= maximum_filter(bent, 3)
    gain = np.where(geo.lit, geo.gain, 0).astype(np.float32)
    hi, lo = maximum_filter(gain, 3), minimum_filter(gain, 3)
    edge |= (hi > LABEL_EDGE_RATIO * lo) & (hi > 0)
    return np.flatnonzero(edge)


@dataclass
class EdgeSamples:
    """k² samples of each of m pixels: ``pixels`` (m,) flat indices; ``gain``,
    ``offset`` (m·k²,) DN; ``map_u``/``map_v`` profile-table columns and
    ``level_u``/``level_v`` blur levels (as :class:`PixelGeometry`), the m·k² samples
    laid out in rows of :data:`ROW` (cv2.remap takes at most 32767 columns)."""

    pixels: np.ndarray
    k: int
    gain: np.ndarray
    offset: np.ndarray
    map_u: np.ndarray
    map_v: np.ndarray
    level_u: np.ndarray
    level_v: np.ndarray

    def values(self, axis: str | None, table: np.ndarray | None, flat_level: float = 0.0) -> np.ndarray:
        """Mean light (m,) DN of each pixel under a pattern: the profile ``table`` of
        ``axis``, or a flat pattern of ``flat_level`` when ``table`` is None."""
        if table is None:
            light = self.offset + self.gain * np.float32(flat_level)
        else:
            col, level = (self.map_u, self.level_u) if axis == "u" else (self.map_v, self.level_v)
            value = cv2.remap(table, col, level, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                              borderValue=0.0)
            light = self.offset + self.gain * value.ravel()[: len(self.gain)]
        return light.reshape(len(self.pixels), self.k * self.k).mean(axis=1)


def _grid_rays(rig: Rig, ci: int, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rays at sub-pixel points ``xy`` (n, 2) by bilinear interpolation of the
    camera's cached pixel rays (the lens model is smooth: the error is far below a
    thousandth of a pixel), and their derivatives per pixel along x and y:
    ``(directions, d/dx, d/dy)`` (n, 3) each, directions unit length."""
    width, height = rig.cameras[ci].size
    _, dirs, _ = camera_rays(rig, ci)
    grid = dirs.reshape(height, width, 3)
    x = np.clip(xy[:, 0], 0, width - 1.000001)
    y = np.clip(xy[:, 1], 0, height - 1.000001)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    a, b = grid[y0, x0], grid[y0, x0 + 1]
    c, d = grid[y0 + 1, x0], grid[y0 + 1, x0 + 1]
    top, bottom = a + (b - a) * fx, c + (d - c) * fx
    out = top + (bottom - top) * fy
    ddx = (b - a) + ((d - c) - (b - a)) * fy
    ddy = bottom - top
    return out / np.linalg.norm(out, axis=1, keepdims=True), ddx, ddy


def _subpixel_footprint(rig: Rig, origin: np.ndarray, dirs: np.ndarray, ddx: np.ndarray, ddy: np.ndarray,
                        points: np.ndarray, normals: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Variance (projector px²) of u and of v over a sub-pixel of side ``step`` px at
    each hit: its neighbours one step along x and along y (rays ``dirs + step ·
    d/dx``, ``dirs + step · d/dy``), cast onto the tangent plane of the hit,
    projected into the projector (a box has variance side²/12)."""
    proj = rig.projector
    uv0, _ = project(points, proj.K, proj.dist, proj.R, proj.t)
    var = np.zeros((len(points), 2))
    reach = np.einsum("ij,ij->i", normals, points - origin)
    for derivative in (ddx, ddy):
        ray = dirs + step * derivative
        with np.errstate(divide="ignore", invalid="ignore"):
            t = reach / np.einsum("ij,ij->i", normals, ray)
        uv, _ = project(origin + ray * t[:, None], proj.K, proj.dist, proj.R, proj.t)
        var += (uv - uv0) ** 2 / 12.0
    return tuple(np.nan_to_num(var[:, i], nan=1e6, posinf=1e6).astype(np.float32) for i in (0, 1))


def sample_edges(rig: Rig, ci: int, scene: Scene, raycaster, parts, geo: PixelGeometry,
                 k: int) -> EdgeSamples:
    """Cast k x k rays over each pixel of :func:`edge_pixels` (see the module doc)."""
    width = rig.cameras[ci].size[0]
    pixels = edge_pixels(geo)
    rows, cols = np.divmod(pixels, width)
    offsets = (np.arange(k) + 0.5) / k - 0.5
    ox, oy = np.meshgrid(offsets, offsets)
    xy = np.column_stack([(cols[:, None] + ox.ravel()).ravel(), (rows[:, None] + oy.ravel()).ravel()])
    n = len(xy)
    gain, offset = np.zeros(n, np.float32), np.zeros(n, np.float32)
    u, v = np.full(n, np.nan, np.float32), np.full(n, np.nan, np.float32)
    level_u, level_v = np.zeros(n, np.float32), np.zeros(n, np.float32)
    origin = camera_rays(rig, ci)[0]
    dirs, ddx, ddy = _grid_rays(rig, ci, xy)
    hits = hit_surfaces(rig, ci, scene, raycaster, parts, origin, dirs) if n else None
    if hits is not None and hits.ok.any():
        surf, ok = hits.surface, hits.ok
        lit = surf.lit.copy()
        if len(parts) > 1:  # objects cast shadows
            cand = np.flatnonzero(lit)
            lit[cand[shadowed(raycaster, hits.points[cand], hits.normals[cand], surf.to_proj[cand])]] = False
        gain[ok] = np.where(lit, surf.gain, 0.0)
        offset[ok] = surf.offset
        u[ok], v[ok] = surf.u, surf.v
        var_u, var_v = _subpixel_footprint(rig, origin, dirs[ok], ddx[ok], ddy[ok], hits.points,
                                           hits.normals.astype(np.float64), 1.0 / k)
        level_u[ok] = blur_level(surf.sigma2 + var_u)
        level_v[ok] = blur_level(surf.sigma2 + var_v)
    if rig.optics.prnu > 0:
        response = np.repeat(pixel_response(rig, ci)[pixels], k * k)
        gain *= response
        offset *= response
    no_column = float(profile_map(np.array([np.nan], np.float32))[0])
    return EdgeSamples(pixels, k, gain, offset, _rows(profile_map(u), no_column),
                       _rows(profile_map(v), no_column), _rows(level_u, 0.0), _rows(level_v, 0.0))
