"""The footprint's outline over the belt: where a top view's sides lie.

Functions on a :class:`~.volume.HeightField` and the object's points (world mm, the
belt at z = 0): the object's top (:func:`robust_top`), the points along its footprint's
outline (:func:`outline_points`), the outline grown from the outermost samples to the
true edge by the sampled area (:func:`outline_growth`, :func:`grown_outline`), several
cameras' outlines fused into one box (:func:`fused_box`), and the heights and shares of
the outline the volume's corrections need.
"""
from __future__ import annotations

import cv2
import numpy as np

from .box import Box
from .geometry import project
from .options import MeasureOptions
from .points import CameraPoints
from .segment import flat_cells, interior, occupied_cells
from .volume import border_quantile


def robust_top(field, noise_mm: float) -> tuple[float, float]:
    """Highest point of the object above the belt, mm: the maximum of the height field
    after a sigma filter — each cell is replaced by the mean of the cells of its 5x5
    neighbourhood within ``τ = max(0.25, 4·noise)`` mm of it, and counts only with at
    least 5 such cells and more than 3 mm inside the outline. A flat top is averaged over 25 cells (its maximum is not biased
    up by the noise), a lone spike has no support, and the crest of a thin handle keeps
    its neighbours along it. Returns ``(top, spread)``: spread is how far the top
    stands above the median of the cells within 0.5 mm below it (surface artefacts such
    as albedo edges; it enters the height's uncertainty)."""
    h = field.height
    fp = field.footprint
    tau = np.float32(max(0.25, 4.0 * noise_mm))
    ny, nx = h.shape
    pad_h = np.pad(h, 2)
    pad_fp = np.pad(fp, 2)
    total = np.zeros_like(h)
    count = np.zeros(h.shape, dtype=np.int16)
    for dy in range(5):
        for dx in range(5):
            nb = pad_h[dy:dy + ny, dx:dx + nx]
            ok = pad_fp[dy:dy + ny, dx:dx + nx] & (np.abs(nb - h) <= tau)
            total += np.where(ok, nb, np.float32(0))
            count += ok
    # cells within 3 mm of the outline are left out: partly mixed edge pixels
    inner = cv2.erode(fp.astype(np.uint8), np.ones((3, 3), np.uint8),
                      iterations=max(1, int(round(3.0 / field.cell))),
                      borderType=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
    support = inner & (count >= 5)
    if not support.any():
        return (float(h[fp].max()), 0.0) if fp.any() else (0.0, 0.0)
    smooth = total[support] / count[support]
    # texture, not shape: a rise of under 1 mm over the 5x5 median (albedo-edge
    # artefacts of a printed label) gives way to that median
    median = cv2.medianBlur(h, 5)[support]
    smooth = np.where(smooth - median > 1.0, smooth, np.minimum(smooth, median))
    top = float(smooth.max())
    near = smooth[smooth >= top - 0.5]
    return top, float(top - np.median(near))

def outline_mask(points: np.ndarray, field, footprint: np.ndarray | None = None) -> np.ndarray:
    """Mask (n,) of the points in the outline cells of ``footprint`` (bool (ny, nx) on
    ``field``'s grid, default its own) and their neighbours: a superset of the convex-
    hull vertices of the points of that footprint, a few percent of them."""
    footprint = field.footprint if footprint is None else footprint
    inner = interior(footprint, 5).reshape(-1)
    return ~inner[flat_cells(points, field.origin, field.cell, footprint.shape)]

def outline_points(points: np.ndarray, field) -> np.ndarray:
    return points[outline_mask(points, field)]

def outline_growth(points: np.ndarray, area: float, pixel_mm: float, options: MeasureOptions) -> float:
    """How far the true outline lies beyond the convex hull of the samples, mm.

    The outermost samples sit inside the outline by an amount that depends on how the
    edge runs across the pixel grid (up to a pixel where it runs along it, almost
    none where it is oblique), plus the mixed pixels rejected at depth edges. The
    sampled footprint ``area`` (each sample weighted by its pixel's area) is free of
    that bias, so the offset δ that grows the hull (area A₀, perimeter P) to it,
    ``A₀ + P·δ + π·δ² = area`` (Steiner's formula), is the growth. Kept within 0..2
    pixels; without an area the fixed ``outline_growth_px`` is used.
    """
    if not area > 0 or pixel_mm <= 0:
        return options.outline_growth_px * pixel_mm
    hull = cv2.convexHull(np.ascontiguousarray(points[:, :2], dtype=np.float32).reshape(-1, 1, 2))
    a0 = float(cv2.contourArea(hull))
    perimeter = float(cv2.arcLength(hull, True))
    disc = perimeter ** 2 + 4 * np.pi * (area - a0)
    delta = (-perimeter + np.sqrt(max(disc, 0.0))) / (2 * np.pi)
    return float(np.clip(delta, 0.0, 2.0 * pixel_mm))

def grown_outline(outline: np.ndarray, points: np.ndarray, owner: np.ndarray, areas: np.ndarray,
                   clouds: list[CameraPoints], pixel_mm: float, options: MeasureOptions,
                   single_area: float, field) -> tuple[list[np.ndarray], float]:
    """The fused footprint outline, every camera's hull grown by its own δ.

    Each camera's samples and straddle band give an unbiased footprint area (see
    :func:`outline_growth`; with one camera ``single_area``, the height field's,
    which also covers what a handle hides; with several, :func:`camera_area`), hence
    its own δ; the union of the hulls, each grown by its δ (Minkowski sum with a
    32-gon), is the outline of the fused cloud. ``outline``: the points of the fused
    footprint's outline (:func:`outline_points`); with several cameras each hull is
    that of the camera's own outline (where another camera sees further, its outermost
    samples lie inside the fused outline: its hull came out short and its δ, 1.1 mm,
    made up for it on every side).
    Returns ``(one (m_i, 2) outline per camera, mean δ)``.
    """
    parts, deltas = [], []
    circle = np.stack([np.cos(np.linspace(0, 2 * np.pi, 32, endpoint=False)),
                       np.sin(np.linspace(0, 2 * np.pi, 32, endpoint=False))], axis=1)
    for i, cloud in enumerate(clouds):
        if len(clouds) == 1:
            mine = outline
        else:
            own_points, own_areas = points[owner == i], areas[owner == i]
            seen = occupied_cells(own_points, field.origin, field.cell, field.footprint.shape)
            mine = own_points[outline_mask(own_points, field, seen)]
        if len(mine) < 3:
            continue
        hull = cv2.convexHull(np.ascontiguousarray(mine[:, :2], dtype=np.float32).reshape(-1, 1, 2))
        if len(clouds) == 1:
            area = single_area + cloud.edge_area
        else:
            area = camera_area(field, own_points, own_areas, hull) + cloud.edge_area
        delta = outline_growth(mine, area, cloud.pixel_mm or pixel_mm, options)
        hull = hull.reshape(-1, 2).astype(np.float64)
        parts.append((hull[:, None, :] + delta * circle[None]).reshape(-1, 2))
        deltas.append(delta)
    return parts, float(np.mean(deltas))

def camera_area(field, mine: np.ndarray, mine_areas: np.ndarray, hull: np.ndarray,
                 border_cells: int = 2) -> float:
    """One camera's unbiased footprint area, mm², for the growth of its outline ``hull``
    (m, 1, 2) mm: the fused footprint's inner cells within that hull (less
    ``border_cells``) count whole, whether this camera saw them or not (its handle's
    shadow, which the others saw); elsewhere its own samples ``mine`` (n, 3) count with
    their pixel areas ``mine_areas`` (n,) mm². A cell half seen by it is no loss (partly
    seen cells along a shadow's sides, counted by their samples, cost a handle box 1 mm)."""
    ny, nx = field.footprint.shape
    inside = np.zeros((ny, nx), np.uint8)
    cells = ((hull.reshape(-1, 2) - field.origin) / field.cell).round().astype(np.int32)
    cv2.fillConvexPoly(inside, cells, 1)
    inside = interior(inside, 2 * border_cells + 1)
    whole = (inside & interior(field.footprint)).reshape(-1)
    flat = flat_cells(mine, field.origin, field.cell, (ny, nx))
    outside = (flat < 0) | ~whole[flat]
    return float(np.count_nonzero(whole)) * field.cell ** 2 + float(mine_areas[outside].sum())

def fused_box(box: Box, outlines: list[np.ndarray], agree_mm: float = 3.0) -> Box:
    """The upright box of several cameras' outlines: in the orientation of the box of
    their union, each side is the mean of the cameras' extremes where they agree
    within ``agree_mm`` (each camera's grown outline is unbiased, the union of their
    extremes is not), else the outermost (a side one camera does not see whole)."""
    if len(outlines) < 2:
        return box
    axes2 = box.axes[:2, :2]
    lo = np.array([(o @ axes2.T).min(axis=0) for o in outlines])
    hi = np.array([(o @ axes2.T).max(axis=0) for o in outlines])
    lo_f = np.where(np.ptp(lo, axis=0) <= agree_mm, lo.mean(axis=0), lo.min(axis=0))
    hi_f = np.where(np.ptp(hi, axis=0) <= agree_mm, hi.mean(axis=0), hi.max(axis=0))
    size = hi_f - lo_f
    centre_xy = ((lo_f + hi_f) / 2) @ axes2
    return Box(float(size[0]), float(size[1]), box.height,
               np.array([centre_xy[0], centre_xy[1], box.center[2]]), box.axes)

def beyond_projector(points: np.ndarray, projector, margin: float = 2.0) -> str:
    """Edges of the projector's image that object points (n, 3) reach within
    ``margin`` px: there the object leaves the lit field and is cut."""
    R = np.asarray(projector.R, float)
    px = project(projector, points.astype(np.float64) @ R.T + np.asarray(projector.t, float))
    width, height = projector.size
    names = (("left", px[:, 0].min() < margin), ("right", px[:, 0].max() > width - 1 - margin),
             ("top", px[:, 1].min() < margin), ("bottom", px[:, 1].max() > height - 1 - margin))
    return ", ".join(n for n, hit in names if hit)

def outline_share(flanks, box) -> float:
    """Fraction of ``box``'s outline along which ``flanks`` (any with ``along`` (lo, hi)
    mm: flank circles, silhouette flanks) run."""
    span = sum(f.along[1] - f.along[0] for f in flanks)
    return min(1.0, span / (2.0 * (box.length + box.width)))

def outline_height(field) -> float:
    """Mean height of the footprint's outline cells, mm."""
    outline = field.footprint & ~interior(field.footprint)
    return float(field.height[outline].mean()) if outline.any() else 0.0

def height_beside_hidden(field, disc) -> float:
    """Median height of the footprint cells bordering the part of a round footprint
    ``disc`` that no camera saw (behind a bottle's neck, its far shoulder), mm: what
    the hidden part most likely continues at."""
    ny, nx = field.height.shape
    cx = field.origin[0] + (np.arange(nx) + 0.5) * field.cell
    cy = field.origin[1] + (np.arange(ny) + 0.5) * field.cell
    inside = np.hypot(cx[None, :] - disc.center[0], cy[:, None] - disc.center[1]) <= disc.radius
    level = border_quantile(field.height, inside & ~field.footprint, field.footprint, 50.0)
    return outline_height(field) if level is None else level

def closed_by_footprint(points: np.ndarray, field) -> np.ndarray:
    """A top view closed by its footprint on the belt (z = 0): the object the seed's
    PCA box, eq. (4)-(9), is meant for (its cloud is closed by two cameras)."""
    xy = field.footprint_centres()
    bottom = np.column_stack([xy, np.zeros(len(xy))])
    return np.concatenate([points, bottom.astype(points.dtype)])
