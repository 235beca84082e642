"""One camera's fringe images to world points (decode → filter → triangulate).

With a belt, a sub-sampled preview decode finds the image region of whatever stands
above the belt; only that region is decoded and triangulated at full resolution.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from ..capture import Camera, Projector
from ..capture.patterns import Pattern
from .decode import AxisDecode, decode_camera
from .geometry import (
    UndistortLut,
    camera_rays,
    column_max,
    column_min,
    normalised_map,
    reference_plane_model,
    triangulate_plane,
    triangulate_reference_plane,
    triangulate_uv,
    undistort,
    undistort_lut,
)
from .glare import glare_continuation
from .options import MeasureOptions


@dataclass
class CameraPoints:
    """What one camera contributes. ``points`` (n, 3) float32 world mm; ``pixels``
    (n, 2) int32 full-resolution (x, y); ``centre`` (3,) camera centre (world mm);
    ``noise_mm`` the estimated standard deviation of a point along its ray;
    ``pixel_mm`` the median footprint of a pixel at the points (mm); ``area`` (n,)
    float32 the belt-plane (xy) area each point's pixel covers, mm²; ``edge_area`` mm²
    the expected object share of the pixels rejected where the object meets the belt
    (see :func:`straddle_area`); ``belt_xy`` (m, 2) float32 the belt samples near the
    object (x, y mm): where the belt was seen, the object is not."""

    name: str
    points: np.ndarray
    pixels: np.ndarray
    centre: np.ndarray
    noise_mm: float
    pixel_mm: float
    area: np.ndarray
    decode_ms: float = 0.0
    edge_area: float = 0.0
    clipped: str = ""  # the image borders the object's samples touch ("left", "top", ...)
    belt_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.float32))
    glare: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float32))
    """(g, 3) float32 mm: where the object would go on under saturated pixels bordering it."""

    @classmethod
    def empty(cls, name: str, centre: np.ndarray) -> "CameraPoints":
        return cls(name, np.zeros((0, 3), np.float32), np.zeros((0, 2), np.int32), centre, 0.0,
                   0.0, np.zeros(0, np.float32))

    def subset(self, keep: np.ndarray) -> "CameraPoints":
        return CameraPoints(self.name, self.points[keep], self.pixels[keep], self.centre,
                            self.noise_mm, self.pixel_mm, self.area[keep], self.decode_ms,
                            self.edge_area, self.clipped, self.belt_xy, self.glare)


def _triangulate(dec: dict[str, AxisDecode], valid: np.ndarray, x0: int, y0: int, step: int,
                 camera: Camera, normalised, projector: Projector,
                 lut: UndistortLut, options: MeasureOptions, other: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Depths (n,), points (n, 3), pixels (n, 2) and flat indices (n,) into ``valid``
    of the ``valid`` pixels of a decoded region whose pixel (0, 0) is camera pixel
    (x0, y0), sub-sampled by ``step``. ``normalised``: the region's
    :func:`normalised_map`, or the camera's :class:`UndistortLut` (bilinear look-ups
    for sparse pixels)."""
    # flat indices: gathers by ``take`` run about four times faster than by (row, column)
    idx = np.flatnonzero(valid)
    yy, xx = np.divmod(idx, valid.shape[1])
    px, py = (xx * step + x0).astype(np.int32), (yy * step + y0).astype(np.int32)
    if isinstance(normalised, UndistortLut):
        xy = np.stack(undistort(normalised, px, py), axis=1)
    else:
        xy = normalised.reshape(-1, 2).take(idx, axis=0)
    origin, dirs = camera_rays(camera, xy)
    if options.height_model == "reference_plane":
        axis = dec["u"]
        model = reference_plane_model(camera, projector, axis.finest_period)
        depth, pts = triangulate_reference_plane(origin, dirs, axis.s.take(idx), projector, model,
                                                 axis.finest_period)
    elif "u" in dec and "v" in dec:
        depth, pts = triangulate_uv(origin, dirs, dec["u"].s.take(idx), dec["v"].s.take(idx),
                                    projector, lut)
    else:
        axis = next(iter(dec.values()))
        hint = None if other is None else other.take(idx)
        iterations = options.projector_iterations if hint is None else 1
        depth, pts = triangulate_plane(origin, dirs, axis.s.take(idx), axis.axis, projector, lut,
                                       iterations, hint)
    return depth, pts, np.stack([px, py], axis=1), idx


def _valid_of(dec: dict[str, AxisDecode]) -> np.ndarray:
    valid = None
    for axis in dec.values():
        valid = axis.valid.copy() if valid is None else valid & axis.valid
    return valid


def consistent_neighbours(depth: np.ndarray, jump_mm: float) -> np.ndarray:
    """How many of a pixel's 8 neighbours have a depth within ``jump_mm`` of its own.

    ``depth``: float32 (h, w), NaN where invalid. Returns uint8 (h, w). Isolated
    points (unwrapping errors, speckle) have few; points of a thin part such as a
    handle keep the neighbours along and across it, so it is not eroded.
    """
    h, w = depth.shape
    count = np.zeros((h, w), dtype=np.uint8)
    jump = np.float32(jump_mm)
    # each neighbour pair once (right, down, down-right, down-left), counted at both
    # ends; NaN compares false
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        lo, hi = max(0, -dx), w - max(0, dx)          # columns of the first end
        if h - dy <= 0 or hi <= lo:
            continue
        ok = (cv2.absdiff(depth[:h - dy, lo:hi], depth[dy:, lo + dx:hi + dx]) <= jump).view(np.uint8)
        count[:h - dy, lo:hi] += ok
        count[dy:, lo + dx:hi + dx] += ok
    return count


def largest_image_region(idx: np.ndarray, keep: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Mask (n,) of the kept pixels (flat indices ``idx`` into an image of ``shape``) in
    the largest 8-connected image region.

    Without a belt every valid point would count as the object; a lit background
    surface seen through a gap (separated from the object by unreconstructed pixels)
    is dropped this way.
    """
    mask = np.zeros(shape, dtype=np.uint8)
    mask.reshape(-1)[idx[keep]] = 1
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 2:
        return np.ones(len(idx), dtype=bool)
    biggest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return labels.reshape(-1).take(idx) == biggest


def pixel_areas(x: np.ndarray, y: np.ndarray, usable: np.ndarray) -> np.ndarray:
    """Belt-plane area (mm²) each pixel's surface patch covers, float32 (h, w).

    ``x``, ``y`` float32 (h, w) world coordinates of the pixels' points; ``usable``
    bool (h, w). The area is z of (P[c+1] − P[c]) × (P[r+1] − P[r]), from the
    right/lower neighbours or, where those are missing, the left/upper ones, signed so
    that surfaces facing up count positive (walls seen face on count about 0, their
    noise cancelling); pixels with neither take the median. Summed over the samples of
    a region it estimates the region's projected area without the bias of its
    outermost samples.
    """
    nan = np.float32(np.nan)
    x = np.where(usable, x, nan)
    y = np.where(usable, y, nan)

    def step(a: np.ndarray, axis: int) -> np.ndarray:
        d = np.full(a.shape, nan, dtype=np.float32)
        fwd = np.diff(a, axis=axis)
        if axis == 1:
            d[:, :-1] = fwd
            back = d[:, :-1]
            d[:, 1:] = np.where(np.isnan(d[:, 1:]), back, d[:, 1:])
        else:
            d[:-1] = fwd
            back = d[:-1]
            d[1:] = np.where(np.isnan(d[1:]), back, d[1:])
        return d

    xc, yc = step(x, 1), step(y, 1)
    xr, yr = step(x, 0), step(y, 0)
    area = xc * yr - yc * xr
    good = usable & np.isfinite(area)
    if good.any():
        sample = area[::3, ::3][good[::3, ::3]]
        med = np.float32(np.median(sample if sample.size > 100 else area[good]))
        # signed, with the orientation of the surfaces that face up: a wall seen face on
        # covers no belt, and its noise must cancel rather than add up (|noise| summed
        # over a 169 mm wall made a box's footprint 11 % too large)
        if med < 0:
            area, med = -area, -med
        # steps across a depth edge are not a patch: cap at 4x the median
        area = np.where(good & (np.abs(area) < 4 * med), area, med)
    return np.where(usable, area, np.float32(0)).astype(np.float32)


def straddle_area(obj: np.ndarray, belt: np.ndarray, pixel_area: float) -> float:
    """Expected object area in the pixels rejected between object and belt, mm².

    Where the object's outline meets visible belt, the pixels in between mix both
    surfaces and are rejected (mixed or invalid), so the object's samples stop short
    of its outline. The outline runs on average through the middle of that band: half
    of the band's pixels (within 2 px of both an object and a belt sample), each of
    ``pixel_area`` mm², belong to the object. Outlines against unlit walls have no
    such band (their pixel centres sample the outline like any other pixel).
    ``obj``, ``belt``: bool (h, w) sample masks.
    """
    kernel = np.ones((5, 5), np.uint8)
    near_obj = cv2.dilate(obj.astype(np.uint8), kernel).astype(bool)
    near_belt = cv2.dilate(belt.astype(np.uint8), kernel).astype(bool)
    band = near_obj & near_belt & ~obj & ~belt
    return 0.5 * float(np.count_nonzero(band)) * pixel_area


def depth_noise(depth: np.ndarray) -> float:
    """Robust standard deviation of depth noise, mm, from second differences along rows
    (1.4826·MAD / √6); 0 when too few pixels."""
    depth = depth[::2]
    d2 = depth[:, :-2] - 2 * depth[:, 1:-1] + depth[:, 2:]
    d2 = d2[np.isfinite(d2)]
    if d2.size < 50:
        return 0.0
    d2 = d2[np.abs(d2) < 5.0]  # edges are not noise
    if d2.size < 50:
        return 0.0
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0))


def camera_points(images: np.ndarray, patterns: list[Pattern], camera: Camera,
                  projector: Projector, belt: bool, lut: UndistortLut,
                  options: MeasureOptions) -> CameraPoints:
    """World points of one camera: (n_patterns, H, W) images → :class:`CameraPoints`.

    With a belt only points above it are returned (objects); without, every valid one.
    """
    import time

    start = time.perf_counter()
    height, width = images.shape[1:]
    x0 = y0 = 0
    x1, y1 = width, height
    other = preview = None
    step = max(1, int(options.roi_step))
    if belt and step > 1:
        preview = decode_camera(images[:, ::step, ::step], patterns, projector.size, options, projector.gamma)
        valid = _valid_of(preview)
        pixels = np.zeros((0, 2), np.int32)
        if valid.any():
            sub = _triangulate(preview, valid, 0, 0, step, camera, undistort_lut(camera),
                               projector, lut, options)
            pixels = sub[2][sub[1][:, 2] > options.belt_threshold]
        if len(pixels) == 0:
            return CameraPoints.empty(camera.name, camera.centre_world())
        margin = options.roi_margin_px + step
        (xmin, ymin), (xmax, ymax) = column_min(pixels), column_max(pixels)
        x0, x1 = max(0, xmin - margin), min(width, xmax + margin + 1)
        y0, y1 = max(0, ymin - margin), min(height, ymax + margin + 1)
        if not lut.identity and len(preview) == 1:
            other = _other_coordinate_hint(preview, sub[1], valid, step, projector, (x0, y0, x1, y1))
    region = images[:, y0:y1, x0:x1]
    fitted = {axis: d.response for axis, d in preview.items()} if preview is not None else None
    dec = decode_camera(region, patterns, projector.size, options, projector.gamma, fitted)
    valid = _valid_of(dec)
    decode_ms = (time.perf_counter() - start) * 1000.0
    normalised = normalised_map(camera, 8, (x0, y0, x1, y1))
    depth, pts, pixels, idx = _triangulate(dec, valid, x0, y0, 1, camera, normalised, projector,
                                           lut, options, other)
    if pts.shape[0] == 0:
        return CameraPoints.empty(camera.name, camera.centre_world())

    def image(values: np.ndarray, where: np.ndarray, fill) -> np.ndarray:
        """A region image holding ``values`` at the flat indices ``where``, else ``fill``."""
        out = np.full(valid.size, fill, dtype=values.dtype)
        out[where] = values
        return out.reshape(valid.shape)

    depth_img = image(depth.astype(np.float32), idx, np.nan)
    consistent = (consistent_neighbours(depth_img, options.outlier_jump).reshape(-1).take(idx)
                  >= options.outlier_min_neighbours)
    keep = consistent.copy()
    if belt:
        keep &= pts[:, 2] > options.belt_threshold
    elif keep.any() and options.largest_region_only:
        keep &= largest_image_region(idx, keep, valid.shape)
    kept = idx[keep]
    usable = image(np.ones(len(kept), bool), kept, False)
    area = pixel_areas(image(pts[:, 0], idx, 0), image(pts[:, 1], idx, 0), usable
                       ).reshape(-1).take(kept)
    edge_area = 0.0
    belt_xy = np.zeros((0, 2), np.float32)
    glare = np.zeros((0, 3), np.float32)
    if belt:
        on = consistent & (np.abs(pts[:, 2]) <= min(options.belt_seen, options.belt_threshold))
        belt_xy = pts[on, :2].astype(np.float32)
        if keep.any():
            low = idx[pts[:, 2] <= options.belt_threshold]
            on_belt = image(np.ones(len(low), bool), low, False)
            edge_area = straddle_area(usable, on_belt, float(np.median(area[::7])))
        height_img = image(pts[keep, 2].astype(np.float32), kept, np.nan)
        saturated = np.logical_or.reduce([d.saturated for d in dec.values()])  # from the decode
        glare = glare_continuation(usable, saturated, height_img, normalised, camera)
    noise = depth_noise(np.where(depth_img > 0, depth_img, np.nan))
    f = float(np.asarray(camera.K)[0, 0])
    pixel_mm = float(np.median(depth[keep][::7])) / f if keep.any() else 0.0
    pixels = pixels[keep]
    return CameraPoints(camera.name, pts[keep], pixels, camera.centre_world(), noise,
                        pixel_mm, area, decode_ms, edge_area,
                        touched_borders(pixels, (width, height)) if belt else "", belt_xy,
                        glare)


def touched_borders(pixels: np.ndarray, size: tuple[int, int], margin: int = 2) -> str:
    """Names of the image borders that object pixels (n, 2) come within ``margin`` px
    of: an object cut by the image cannot be measured whole."""
    if len(pixels) == 0:
        return ""
    width, height = size
    names = (("left", pixels[:, 0].min() < margin), ("right", pixels[:, 0].max() >= width - margin),
             ("top", pixels[:, 1].min() < margin), ("bottom", pixels[:, 1].max() >= height - margin))
    return ", ".join(n for n, hit in names if hit)


def _other_coordinate_hint(preview: dict[str, AxisDecode], points: np.ndarray, valid: np.ndarray,
                           step: int, projector: Projector, box: tuple[int, int, int, int]
                           ) -> np.ndarray:
    """The other projector coordinate of the full-resolution region, from the preview's
    points (nearest preview pixel; the principal point where the preview has none)."""
    from .geometry import project

    axis = next(iter(preview))
    b = 1 if axis == "u" else 0
    R = np.asarray(projector.R, float)
    coord = project(projector, points.astype(np.float64) @ R.T + np.asarray(projector.t, float))[:, b]
    grid = np.full(valid.shape, float(np.asarray(projector.K)[b, 2]))
    grid[valid] = np.clip(coord, 0, projector.size[b] - 1)
    x0, y0, x1, y1 = box
    ys = np.minimum(np.arange(y0, y1) // step, grid.shape[0] - 1)
    xs = np.minimum(np.arange(x0, x1) // step, grid.shape[1] - 1)
    return grid[np.ix_(ys, xs)]
