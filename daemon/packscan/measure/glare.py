"""Saturated pixels beside the object: where it may go on unseen (pure functions).

A bright top close to the projector can saturate the camera: those pixels decode to
nothing, and an object that runs into the glare is measured short (a 263 mm box
lost 10 mm of its length so). Glare inside the object's image is harmless (the
footprint's holes are filled); glare on its outline is not, if the surface could
continue under it beyond the box. :func:`glare_continuation` puts every glare pixel
that borders the object on the plane of the object's surface beside it — where that
surface would be, if it went on — and :func:`glare_reach_per_axis` says how far beyond
a box such continuations lie, leaving out places a camera saw as belt. The surface taken
is the highest that borders the glare: the nearer the projector, the brighter (a
bottle's neck top saturated, bordered by its rim and by the shoulder below it).
"""
from __future__ import annotations

import cv2
import numpy as np

from .geometry import camera_rays, column_max, column_min
from .segment import fill_holes, flat_cells, occupied_cells

MAX_GLARE_SAMPLES = 20_000


def glare_continuation(obj: np.ndarray, saturated: np.ndarray, height: np.ndarray,
                       normalised: np.ndarray, camera, upper: float = 0.9) -> np.ndarray:
    """Positions (m, 3) float32 mm (x, y, z) where the object's surface would be under
    the glare that borders it.

    ``obj`` (H, W) bool the object's pixels; ``saturated`` (H, W) bool; ``height``
    (H, W) float32 z mm of the object's pixels (NaN elsewhere); ``normalised`` (H, W, 2)
    the pixels' normalised undistorted coordinates; ``camera`` its pose. Each glare
    region outside the object's (hole-filled) image that touches its outline is put on
    the plane z = the ``upper`` quantile of the heights of the object pixels it touches
    (at most :data:`MAX_GLARE_SAMPLES` pixels, evenly thinned).
    """
    none = np.zeros((0, 3), np.float32)
    if not obj.any() or not saturated.any():
        return none
    solid = fill_holes(obj).astype(np.uint8)
    glare = (saturated & ~solid.astype(bool)).astype(np.uint8)
    if not glare.any():
        return none
    count, labels = cv2.connectedComponents(glare, connectivity=8)
    cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    outline = solid.astype(bool) & ~cv2.erode(solid, cross, borderType=cv2.BORDER_CONSTANT,
                                              borderValue=0).astype(bool)
    # the glare region each outline pixel touches (labels spread by one pixel)
    touching = cv2.dilate(labels.astype(np.float32), cross).astype(np.int32)
    contact = outline & (touching > 0) & np.isfinite(height)
    if not contact.any():
        return none
    which, touched = touching[contact], height[contact]
    order = np.lexsort((touched, which))                 # by region, then height
    hits = np.bincount(which, minlength=count)
    start = np.concatenate([[0], np.cumsum(hits)[:-1]])
    pick = start + np.floor(upper * np.maximum(hits - 1, 0)).astype(np.int64)
    plane = np.where(hits > 0, touched[order][np.minimum(pick, len(order) - 1)], np.nan)
    ys, xs = np.nonzero(labels > 0)
    z = plane[labels[ys, xs]]
    ys, xs, z = ys[np.isfinite(z)], xs[np.isfinite(z)], z[np.isfinite(z)]
    step = max(1, len(ys) // MAX_GLARE_SAMPLES)
    ys, xs, z = ys[::step], xs[::step], z[::step]
    centre, directions = camera_rays(camera, normalised, xs, ys)
    d = directions.astype(np.float64)
    s = (z - centre[2]) / np.where(np.abs(d[:, 2]) > 1e-9, d[:, 2], np.nan)
    xyz = np.column_stack([centre[:2] + s[:, None] * d[:, :2], z])
    return xyz[np.all(np.isfinite(xyz), axis=1)].astype(np.float32)


def glare_reach_per_axis(glare: np.ndarray, box, belt_xy: np.ndarray, cell: float = 2.0) -> np.ndarray:
    """How far (mm) the surface under the glare (positions (g, ≥2) mm, from
    :func:`glare_continuation`) could reach beyond the upright ``box``'s length sides
    and beyond its width sides, (2,), not counting glare positions in a ``cell`` mm
    cell where a camera saw the belt (``belt_xy`` (k, 2) mm). 0 where it stays inside."""
    if len(glare) == 0:
        return np.zeros(2)
    xy = glare[:, :2].astype(np.float64)
    if len(belt_xy):
        origin = column_min(xy) - cell
        shape = tuple(int(n) for n in np.floor((column_max(xy) - origin) / cell)[::-1] + 2)
        belt = occupied_cells(belt_xy.astype(np.float64), origin, cell, shape)
        xy = xy[~belt.reshape(-1)[flat_cells(xy, origin, cell, shape)]]
        if len(xy) == 0:
            return np.zeros(2)
    local = box.local(xy)
    half = np.array([box.length, box.width]) / 2.0
    return np.maximum(0.0, (np.abs(local) - half).max(axis=0))

