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

    def local(self, points: np.ndarray) -> np.ndarray:
        """Points (n, 3) mm, or belt-plane points (n, 2) mm of an upright box, in the
        box's frame: along its length, width (and height), from its centre; dtype of
        ``points``."""
        k = points.shape[1]
        return small_matmul(points, self.axes[:k, :k].T, subtract=self.center[:k])

    def contains(self, points: np.ndarray, tolerance: float = 0.0) -> np.ndarray:
        """Mask (n,) of points (n, 3) inside the box grown by ``tolerance`` mm."""
        local = self.local(points)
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
class Disc:
    """A round footprint: centre (2,) world mm on the belt, radius mm."""

    center: np.ndarray
    radius: float
    spread: float = 0.0   # mm between the estimates of the radius (rim refitted vs. enclosing)
    arc_deg: float = 360.0  # of the rim the outline follows (in 10° bins)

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
    arc = float(len(np.unique((angle // 10).astype(int))) * 10)
    if arc < min_arc_deg:
        return None
    enclosing = Disc(centre, float(radius), arc_deg=arc)
    if views is None:
        return enclosing
    out = (pts - centre) / np.maximum(np.hypot(*(pts - centre).T), 1e-9)[:, None]
    toward = np.asarray(views, float)[:, :2] - centre
    toward /= np.maximum(np.hypot(*toward.T), 1e-9)[:, None]
    facing = on & ((out @ toward.T).max(axis=1) >= np.cos(np.radians(facing_deg)))
    if np.count_nonzero(facing) < 40:
        return enclosing
    p = pts[facing]
    A = np.stack([p[:, 0], p[:, 1], np.ones(len(p))], axis=1)
    coef, *_ = np.linalg.lstsq(A, -(p ** 2).sum(axis=1), rcond=None)
    fitted = -coef[:2] / 2
    r2 = float(fitted @ fitted - coef[2])
    if not r2 > 0 or abs(np.sqrt(r2) - radius) > tolerance:
        return enclosing
    return Disc(fitted, float(np.sqrt(r2)), float(abs(np.sqrt(r2) - radius)), arc)
