"""The pinhole + OpenCV distortion model, vectorised, in both directions.

Same conventions as the capture contract: ``X_dev = R @ X_world + t``; ``K`` (3, 3);
``dist`` ``[k1, k2, p1, p2, k3]``; pixel (0, 0) is the centre of the top-left pixel.
The simulator needs the exact inverse (pixel -> ray) to cast camera rays, so
:func:`undistort_normalised` iterates to 1e-12 rather than OpenCV's fixed 5 steps.
"""
from __future__ import annotations

import numpy as np


def _dist5(dist) -> np.ndarray:
    d = np.zeros(5)
    raw = np.asarray(dist, dtype=np.float64).ravel()[:5]
    d[: raw.size] = raw
    return d


def distort_normalised(xy: np.ndarray, dist) -> np.ndarray:
    """Apply the distortion to normalised image points ``xy`` (N, 2) -> (N, 2)."""
    k1, k2, p1, p2, k3 = _dist5(dist)
    x, y = xy[:, 0], xy[:, 1]
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.stack([xd, yd], axis=1)


def undistort_normalised(xy_distorted: np.ndarray, dist, iterations: int = 30) -> np.ndarray:
    """Invert :func:`distort_normalised` (N, 2) -> (N, 2) by Newton steps.

    Converges to ~1e-12 for the moderate distortion of machine-vision lenses."""
    d = _dist5(dist)
    if not np.any(d):
        return np.array(xy_distorted, dtype=np.float64)
    target = np.asarray(xy_distorted, dtype=np.float64)
    xy = target.copy()
    eps = 1e-7
    for _ in range(iterations):
        f = distort_normalised(xy, d) - target
        if np.max(np.abs(f)) < 1e-13:
            break
        # 2x2 Jacobian by forward differences (vectorised), then solve.
        fx = (distort_normalised(xy + [eps, 0.0], d) - target - f) / eps
        fy = (distort_normalised(xy + [0.0, eps], d) - target - f) / eps
        det = fx[:, 0] * fy[:, 1] - fy[:, 0] * fx[:, 1]
        dx = (f[:, 0] * fy[:, 1] - fy[:, 0] * f[:, 1]) / det
        dy = (fx[:, 0] * f[:, 1] - f[:, 0] * fx[:, 1]) / det
        xy[:, 0] -= dx
        xy[:, 1] -= dy
    return xy


def project(points_world: np.ndarray, K, dist, R, t) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) mm -> pixel coordinates (N, 2) and depth (N,) mm in the
    device frame (points behind the device get depth <= 0)."""
    cam = points_world @ np.asarray(R, float).T + np.asarray(t, float)
    z = cam[:, 2]
    safe = np.where(np.abs(z) < 1e-9, 1e-9, z)
    xy = cam[:, :2] / safe[:, None]
    if np.any(_dist5(dist)):
        xy = distort_normalised(xy, dist)
    K = np.asarray(K, float)
    px = np.empty_like(xy)
    px[:, 0] = K[0, 0] * xy[:, 0] + K[0, 1] * xy[:, 1] + K[0, 2]
    px[:, 1] = K[1, 1] * xy[:, 1] + K[1, 2]
    return px, z


def pixel_rays(size: tuple[int, int], K, dist, R, t) -> tuple[np.ndarray, np.ndarray]:
    """Rays through every pixel centre of a (width, height) device.

    Returns ``(origin (3,), directions (H*W, 3))`` in world coordinates, directions
    unit length, row-major pixel order (index = row * width + column)."""
    width, height = size
    cols, rows = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    return rays_at(np.column_stack([cols.ravel(), rows.ravel()]), K, dist, R, t)


def rays_at(pixels: np.ndarray, K, dist, R, t) -> tuple[np.ndarray, np.ndarray]:
    """Rays through image points ``pixels`` (N, 2) (x, y) px, any sub-pixel position:
    ``(origin (3,), unit directions (N, 3))`` in world coordinates."""
    K = np.asarray(K, float)
    pixels = np.asarray(pixels, np.float64)
    y = (pixels[:, 1] - K[1, 2]) / K[1, 1]
    x = (pixels[:, 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
    xy = undistort_normalised(np.stack([x, y], axis=1), dist)
    dirs_dev = np.column_stack([xy, np.ones(len(xy))])
    dirs_dev /= np.linalg.norm(dirs_dev, axis=1, keepdims=True)
    R = np.asarray(R, float)
    origin = -R.T @ np.asarray(t, float)
    return origin, dirs_dev @ R  # (R.T @ d).T == d @ R


def look_at(centre, target, right_hint) -> tuple[np.ndarray, np.ndarray]:
    """``(R, t)`` of a device at ``centre`` looking at ``target`` (world, mm), its image
    x axis as close as possible to ``right_hint`` (OpenCV device frame)."""
    centre = np.asarray(centre, float)
    z = np.asarray(target, float) - centre
    z /= np.linalg.norm(z)
    x = np.asarray(right_hint, float) - np.dot(right_hint, z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ centre
