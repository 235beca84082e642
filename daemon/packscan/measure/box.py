"""Circumscribed cuboids of a point cloud: minimal (upright or free) and the seed's PCA box."""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .geometry import column_max, column_mean, column_min, small_matmul


@dataclass(frozen=True)
class Box:
    """An oriented cuboid. ``length ≥ width`` (and ≥ ``height`` without a belt), mm;
    ``volume`` mm³; ``axes`` (3, 3) rows = unit directions of length, width, height
    (world); ``center`` (3,) world mm; ``yaw_deg`` of the length axis from +x in the
    belt plane, in (−90, 90]."""

    length: float
    width: float
    height: float
    center: np.ndarray
    axes: np.ndarray

    @property
    def volume(self) -> float:
        return self.length * self.width * self.height

    @property
    def yaw_deg(self) -> float:
        yaw = float(np.degrees(np.arctan2(self.axes[0, 1], self.axes[0, 0])))
        yaw = (yaw + 90.0) % 180.0 - 90.0
        return 90.0 if yaw == -90.0 else yaw

    def to_json(self, digits: int = 3) -> dict:
        return {"length": round(self.length, digits), "width": round(self.width, digits),
                "height": round(self.height, digits), "volume": round(self.volume, 1),
                "yaw_deg": round(self.yaw_deg, 3),
                "center": [round(float(c), digits) for c in self.center]}

    def contains(self, points: np.ndarray, tolerance: float = 0.0) -> np.ndarray:
        """Mask (n,) of points (n, 3) inside the box grown by ``tolerance`` mm."""
        local = small_matmul(points - self.center, self.axes.T)
        half = np.array([self.length, self.width, self.height]) / 2 + tolerance
        return np.all(np.abs(local) <= half, axis=1)


def min_area_rectangle(xy: np.ndarray) -> tuple[np.ndarray, float, float, np.ndarray]:
    """Minimum-area rectangle of planar points (rotating calipers on the convex hull).

    ``xy`` (n, 2) mm. Returns ``(center (2,), length, width, direction (2,))`` with
    ``length ≥ width`` and ``direction`` the unit vector of the length side.
    """
    pts = np.ascontiguousarray(xy, dtype=np.float32).reshape(-1, 1, 2)
    hull = cv2.convexHull(pts)
    (cx, cy), (w, h), angle = cv2.minAreaRect(hull)
    theta = np.radians(angle)
    d = np.array([np.cos(theta), np.sin(theta)])
    if h > w:
        w, h = h, w
        d = np.array([-d[1], d[0]])
    return np.array([cx, cy], dtype=float), float(w), float(h), d


def upright_box(points: np.ndarray, top: float, outline_growth: float = 0.0) -> Box:
    """See :func:`min_area_rectangle`; ``points`` may be only the outline's candidates
    (the hull is all that matters)."""
    return _upright_box(points, top, outline_growth)


def _upright_box(points: np.ndarray, top: float, outline_growth: float) -> Box:
    """Minimal cuboid standing on the belt z = 0: the minimum-area rectangle of the
    footprint's convex hull × the top height.

    ``points`` (n, 2 or 3) mm; ``top`` the object's height above the belt, mm;
    ``outline_growth`` mm added to each side of the rectangle (half the sampling
    pitch: points at the outline lie inside it by that much on average).
    """
    center, length, width, d = min_area_rectangle(points[:, :2])
    length += 2 * outline_growth
    width += 2 * outline_growth
    axes = np.array([[d[0], d[1], 0.0], [-d[1], d[0], 0.0], [0.0, 0.0, 1.0]])
    return Box(length, width, float(top), np.array([center[0], center[1], top / 2.0]), axes)


def _extent_box(points: np.ndarray, axes: np.ndarray) -> Box:
    local = small_matmul(points, axes.T)
    lo, hi = column_min(local), column_max(local)
    size = hi - lo
    order = np.argsort(-size)
    center = ((lo + hi) / 2).astype(np.float64) @ axes
    axes = axes[order].copy()
    if np.linalg.det(axes) < 0:
        axes[2] = -axes[2]
    return Box(float(size[order[0]]), float(size[order[1]]), float(size[order[2]]), center, axes)


def pca_box(points: np.ndarray, max_moment_points: int = 50_000) -> Box:
    """The seed's bounding box by the Hotelling transform, eq. (4)-(9): mean and
    covariance of the points, their eigenvectors as axes, the extents along them.

    ``points`` (n, 3) mm; dimensions sorted ``length ≥ width ≥ height``.
    """
    pts = np.asarray(points, dtype=np.float32)
    stride = max(1, len(pts) // max_moment_points)
    sample = pts[::stride].astype(np.float64)                 # moments from ≤ 50k points
    mean = column_mean(sample)                                # eq. (4)
    centred = sample - mean
    cov = np.array([[float(np.dot(centred[:, i], centred[:, j])) for j in range(3)]
                    for i in range(3)]) / len(sample)         # eq. (5)
    _, vectors = np.linalg.eigh(cov)                          # eq. (7)-(8)
    axes = vectors[:, ::-1].T                                 # rows: e1 (largest) .. e3
    box = _extent_box(pts - mean.astype(np.float32), axes)    # eq. (6), (9): all points
    return Box(box.length, box.width, box.height, box.center + mean, box.axes)


def min_volume_box(points: np.ndarray, max_hull_points: int = 4000) -> Box:
    """Minimal-volume oriented box without a belt (length ≥ width ≥ height).

    Candidates: every face normal of the 3-D convex hull as one axis, with the
    minimum-area rectangle of the hull projected on that face's plane (the optimal box
    has a face flush with a hull face in practice; O'Rourke's exact algorithm only adds
    edge-flush cases), plus the PCA axes. ``points`` (n, 3) mm.
    """
    pts = np.asarray(points, dtype=np.float64)
    mean = column_mean(pts)
    pts = pts - mean
    try:
        hull = ConvexHull(pts, qhull_options="Qt")
    except QhullError:
        return pca_box(points)
    verts = pts[hull.vertices]
    if len(verts) > max_hull_points:
        verts = verts[np.random.default_rng(0).choice(len(verts), max_hull_points, replace=False)]
    normals = hull.equations[:, :3]
    # merge near-identical normals (faces of one planar side)
    keys = np.round(normals * 200).astype(np.int64)
    _, first = np.unique(keys, axis=0, return_index=True)
    normals = normals[first]
    best = pca_box(pts)
    best_volume = best.volume
    for n in normals:
        n = n / np.linalg.norm(n)
        a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        a /= np.linalg.norm(a)
        b = np.cross(n, a)
        height = float(np.ptp(verts @ n))
        if height * 0.0 != 0.0 or height <= 0:
            continue
        proj = np.stack([verts @ a, verts @ b], axis=1)
        (cx, cy), (w, h), angle = cv2.minAreaRect(proj.astype(np.float32))
        volume = w * h * height
        if volume < best_volume:
            theta = np.radians(angle)
            d1 = np.cos(theta) * a + np.sin(theta) * b
            d2 = np.cross(n, d1)
            best = _extent_box(pts, np.array([d1, d2, n]))
            best_volume = best.volume
    return Box(best.length, best.width, best.height, best.center + mean, best.axes)


@dataclass(frozen=True)
class FlankCircle:
    """A rounded flank's profile beside one side of an upright box: in the side's
    frame (``t`` mm out of the side, z mm up) the circle of centre ``(tc, zc)`` and
    radius ``r``; it holds for ``along`` (lo, hi) mm along the side (box frame);
    ``t_last`` is the outermost sample. ``side``: 0 +length, 1 −length, 2 +width,
    3 −width."""

    side: int
    along: tuple[float, float]
    tc: float
    zc: float
    r: float
    t_last: float

    @property
    def reach(self) -> float:
        return self.tc + self.r


def flank_circles(points: np.ndarray, box: Box, band: float = 15.0, segments: int = 8) -> list[FlankCircle]:
    """The rounded flanks of an object beside the sides of an upright ``box``.

    A top view loses a rounded flank (a lying bottle, a pouch) where it turns too steep
    to be lit: the outermost samples stop short of the vertical tangent. Per side and
    per ``segments`` along it, the outer ``band`` mm of the profile (distance out of
    the box against height) is fitted with a circle (algebraic least squares); it
    counts where the profile clearly falls away (≥ 3 mm over the band, steepening
    outwards) and the fit is good. Flat tops with sharp edges (boxes, tins) never
    qualify. ``points`` (n, 3) mm.
    """
    local = small_matmul(points - box.center.astype(points.dtype), box.axes.T)
    half = np.array([box.length, box.width]) / 2
    near = ((np.abs(local[:, 0]) > half[0] - band) | (np.abs(local[:, 1]) > half[1] - band))
    points, local = points[near], local[near]
    found = []
    for side in range(4):
        axis, sign = divmod(side, 2)
        sign = 1.0 if sign == 0 else -1.0
        t = sign * local[:, axis] - half[axis]          # ≤ 0 inside, 0 at the side
        along = local[:, 1 - axis]
        sel = t > -band
        if np.count_nonzero(sel) < 50:
            continue
        t, along, z = t[sel], along[sel], points[sel, 2]
        edges = np.linspace(-half[1 - axis], half[1 - axis], segments + 1)
        seg = np.clip(np.searchsorted(edges, along) - 1, 0, segments - 1)
        for k in range(segments):
            m = seg == k
            if np.count_nonzero(m) < 30:
                continue
            tk, zk = t[m].astype(np.float64), z[m].astype(np.float64)
            outer = tk > tk.max() - 2.0
            inner = tk < -band + 3.0
            if not inner.any() or tk.max() < -band + 6.0:
                continue
            if zk[inner].mean() - zk[outer].mean() < 3.0:
                continue                                # no fall-off: a sharp edge
            A = np.stack([tk, zk, np.ones_like(tk)], axis=1)
            coef, *_ = np.linalg.lstsq(A, -(tk * tk + zk * zk), rcond=None)
            tc, zc = -coef[0] / 2, -coef[1] / 2
            r2 = tc * tc + zc * zc - coef[2]
            if r2 <= 0:
                continue
            r = np.sqrt(r2)
            rms = np.sqrt(np.mean((np.hypot(tk - tc, zk - zc) - r) ** 2))
            if rms > 0.5 or zc > zk.max() or tc > 0:
                continue                                # not a convex flank
            ak = along[m]
            found.append(FlankCircle(side, (float(ak.min()), float(ak.max())), float(tc), float(zc),
                                     float(r), float(tk.max())))
    return found


def curved_side_extents(points: np.ndarray, box: Box, band: float = 15.0, segments: int = 8,
                        max_reach: float = 12.0, circles: list[FlankCircle] | None = None) -> np.ndarray:
    """How far each side of an upright ``box`` must move out to reach a rounded
    object's unseen flank, mm (4,): +length, −length, +width, −width sides: the
    outermost point of the :func:`flank_circles` (their vertical tangent), within
    0..``max_reach``. ``circles`` already found may be passed instead of ``points``."""
    circles = flank_circles(points, box, band, segments) if circles is None else circles
    reach = np.zeros(4)
    for c in circles:
        reach[c.side] = max(reach[c.side], float(np.clip(c.reach, 0.0, max_reach)))
    return reach


def belt_bounded_reach(reach: np.ndarray, circles: list[FlankCircle], box: Box, belt_xy: np.ndarray,
                       max_gap: float = 4.0, margin: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """``reach`` (4,) mm of :func:`curved_side_extents`, moved out to where the belt is
    first seen beside a rounded flank when that is close; and the standard uncertainty
    (4,) mm that the extrapolation leaves on each side's position.

    A flank that runs down to the belt (a pouch's seam) turns too steep to be lit well
    before it ends: the circle through what is seen falls short of it. The belt the
    camera sees beside it bounds the object: where the first belt sample lies within
    ``max_gap`` mm of the flank's outermost sample, the flank ends there (less
    ``margin``). Only flanks whose circle runs on below the belt count (the flank meets
    the belt steeply); a circle resting on it is a lying bottle, whose bulge hides the
    belt under it and lets the camera see the belt beyond its widest line. Farther
    than ``max_gap``, the belt is seen past a part the camera cannot see (its far
    side): the circle stands, but never reaches beyond that belt. ``box`` is the box
    the circles were fitted against; ``belt_xy`` (k, 2) mm.

    Uncertainty: a side bounded by the belt lies between the outermost sample and the
    belt, ``gap/√12``; a steep flank's circle is a guess over the whole band it
    bridges, ``band/√3``; a circle resting on the belt is the shape itself (0 here).
    """
    reach = np.asarray(reach, dtype=float).copy()
    doubt = np.zeros(4)
    if not circles:
        return reach, doubt
    local = small_matmul(belt_xy.astype(np.float64).reshape(-1, 2) - box.center[:2], box.axes[:2, :2].T)
    half = np.array([box.length, box.width]) / 2
    for side in range(4):
        mine = [c for c in circles if c.side == side and c.zc - c.r < -max(3.0, 0.1 * c.r)]
        if not mine:
            continue
        axis, odd = divmod(side, 2)
        t = (-1.0 if odd else 1.0) * local[:, axis] - half[axis]
        along = local[:, 1 - axis]
        near, far = [], []
        for c in mine:
            beside = (along >= c.along[0]) & (along < c.along[1]) & (t > c.t_last)
            if beside.any():
                first = float(t[beside].min())
                (near if first - c.t_last <= max_gap else far).append(first)
        last = max(c.t_last for c in mine)
        if len(near) * 2 > len(mine):     # most of the side's segments agree
            reach[side] = max(reach[side], float(np.median(near)) - margin)
            doubt[side] = (float(np.median(near)) - last) / np.sqrt(12.0)
            continue
        if near or far:                   # never beyond the belt seen beside it
            reach[side] = min(reach[side], float(np.median(near + far)) - margin)
        doubt[side] = max(0.0, reach[side] - last) / np.sqrt(3.0)
    return reach, doubt


def extend_box(box: Box, reach: np.ndarray) -> Box:
    """``box`` with its four sides moved out by ``reach`` (+L, −L, +W, −W), mm."""
    if not np.any(reach):
        return box
    shift = np.array([(reach[0] - reach[1]) / 2, (reach[2] - reach[3]) / 2, 0.0])
    length = box.length + reach[0] + reach[1]
    width = box.width + reach[2] + reach[3]
    center = box.center + shift @ box.axes
    if width > length:
        axes = np.array([box.axes[1], -box.axes[0], box.axes[2]])
        return Box(width, length, box.height, center, axes)
    return Box(length, width, box.height, center, box.axes)


@dataclass(frozen=True)
class Disc:
    """A round footprint: centre (2,) world mm on the belt, radius mm."""

    center: np.ndarray
    radius: float
    spread: float = 0.0   # mm between the estimates of the radius (rim refitted vs. enclosing)

    @property
    def area(self) -> float:
        return float(np.pi * self.radius ** 2)


def outline_disc(outline: np.ndarray, views: np.ndarray | None = None, tolerance: float = 1.5,
                 min_arc_deg: float = 200.0, facing_deg: float = 75.0) -> Disc | None:
    """The circle a footprint outline follows, when the footprint is round (a tin, an
    upright bottle) — else ``None``.

    One camera cannot see the whole rim of an upright bottle: its neck hides the far
    shoulder, and the convex hull of what is seen cuts a chord across the footprint;
    where the rim turns away from the camera its outermost samples also fall short
    (mixed pixels at the depth edge). The smallest circle enclosing the outline rests
    on its outermost samples and restores the rim. It counts only if the outline's
    perimeter (resampled evenly) lies within ``tolerance`` mm inside it over
    ``min_arc_deg`` degrees of arc (in 10° bins): a box or a rounded pouch never
    qualifies. The rim that faces a camera (within ``facing_deg`` of the direction to
    the camera's foot point; ``views`` (k, 2) mm) is seen square on and whole: the
    circle is refitted to it (algebraic least squares). ``outline`` (n, 2 or 3) mm.
    """
    xy = np.ascontiguousarray(outline[:, :2], dtype=np.float32).reshape(-1, 1, 2)
    if len(xy) < 8:
        return None
    hull = cv2.convexHull(xy).reshape(-1, 2).astype(np.float64)
    (cx, cy), radius = cv2.minEnclosingCircle(hull.astype(np.float32))
    centre = np.array([cx, cy], dtype=np.float64)
    # resample the hull's perimeter evenly: a chord weighs by its length, not by its 2 ends
    closed = np.vstack([hull, hull[:1]])
    run = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(closed, axis=0).T))])
    if run[-1] <= 0 or radius <= 0:
        return None
    s = np.linspace(0.0, run[-1], 720, endpoint=False)
    pts = np.stack([np.interp(s, run, closed[:, 0]), np.interp(s, run, closed[:, 1])], axis=1)
    on = np.hypot(*(pts - centre).T) >= radius - tolerance
    angle = np.degrees(np.arctan2(*(pts[on] - centre)[:, ::-1].T)) % 360.0
    if len(np.unique((angle // 10).astype(int))) * 10 < min_arc_deg:
        return None
    if views is None:
        return Disc(centre, float(radius))
    out = (pts - centre) / np.maximum(np.hypot(*(pts - centre).T), 1e-9)[:, None]
    toward = np.asarray(views, float)[:, :2] - centre
    toward /= np.maximum(np.hypot(*toward.T), 1e-9)[:, None]
    facing = on & ((out @ toward.T).max(axis=1) >= np.cos(np.radians(facing_deg)))
    if np.count_nonzero(facing) < 40:
        return Disc(centre, float(radius))
    p = pts[facing]
    A = np.stack([p[:, 0], p[:, 1], np.ones(len(p))], axis=1)
    coef, *_ = np.linalg.lstsq(A, -(p ** 2).sum(axis=1), rcond=None)
    fitted = -coef[:2] / 2
    r2 = float(fitted @ fitted - coef[2])
    if not r2 > 0 or abs(np.sqrt(r2) - radius) > tolerance:
        return Disc(centre, float(radius))
    return Disc(fitted, float(np.sqrt(r2)), float(abs(np.sqrt(r2) - radius)))
