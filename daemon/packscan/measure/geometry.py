"""Calibrated geometry: pixel rays, lens distortion and triangulation (pure, vectorised).

Conventions (``contracts/capture-format.md``): OpenCV pinhole model with distortion
``[k1, k2, p1, p2, k3(, k4, k5, k6)]``; ``X_dev = R · X_world + t``; pixel (0, 0) is
the centre of the top-left pixel; millimetres.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..capture import Device

LUT_STEP = 16  # px between the nodes of an undistortion look-up grid


@dataclass(frozen=True)
class UndistortLut:
    """Normalised undistorted coordinates on a regular pixel grid of one device.

    ``grid``: float64 (gh, gw, 2) of (x_n, y_n) at pixel (j·step, i·step);
    ``step`` px. Bilinear interpolation between the nodes is exact to ~1e-4 px for
    real lenses (distortion is smooth on a 16-px scale).
    """

    grid: np.ndarray
    step: int
    identity: bool  # no distortion: x_n = K⁻¹ p exactly
    K: np.ndarray


def small_matmul(a: np.ndarray, b: np.ndarray, subtract: np.ndarray | None = None,
                 add: np.ndarray | None = None) -> np.ndarray:
    """``(a − subtract) @ b + add`` for a tall ``a`` (n, k) and a small ``b`` (k, m) or
    (k,), ``subtract`` (k,) and ``add`` (m,) optional; dtype of ``a``.

    No BLAS call, whose worker threads spin and cost more than they save on this
    product on a busy 2-core machine: OpenCV's ``transform`` (one SIMD pass, the
    offsets folded into its affine column; k, m ≤ 4, float32/64), else broadcast
    multiply-adds — which numpy 2.4 runs 50 times slower on the strided columns (15 ms
    against 0.3 ms for 300k x 3 here; a row offset alone, ``a − c``, costs 3 ms)."""
    b = np.asarray(b, dtype=a.dtype)
    vector = b.ndim == 1
    b2 = b[:, None] if vector else b
    offset = np.zeros(b2.shape[1], np.float64)
    if subtract is not None:
        offset -= np.asarray(subtract, np.float64) @ b2.astype(np.float64)
    if add is not None:
        offset += np.asarray(add, np.float64)
    if (a.ndim == 2 and len(a) and a.shape[1] <= 4 and b2.shape[1] <= 4
            and a.dtype in (np.float32, np.float64)):
        m = np.ascontiguousarray(np.hstack([b2.T, offset[:, None].astype(a.dtype)])
                                 if offset.any() else b2.T)
        out = cv2.transform(np.ascontiguousarray(a).reshape(-1, 1, a.shape[1]), m)
        out = out.reshape(len(a), b2.shape[1])
        return out[:, 0] if vector else out
    out = a[:, :1] * b2[0]
    for i in range(1, a.shape[1]):
        out += a[:, i:i + 1] * b2[i]
    if offset.any():
        out += offset.astype(out.dtype)
    return out[:, 0] if vector else out


def translate(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``a + v`` for a tall ``a`` (n, k ≤ 4) and a row ``v`` (k,), dtype of ``a``: one
    OpenCV pass (numpy 2.4 broadcasts a row over a narrow array some 30 times slower)."""
    v = np.asarray(v, np.float64).ravel()
    if a.ndim == 2 and len(a) and a.shape[1] <= 4 and a.dtype in (np.float32, np.float64):
        scalar = tuple(v) + (0.0,) * (4 - len(v))
        return cv2.add(np.ascontiguousarray(a).reshape(-1, 1, a.shape[1]), scalar).reshape(a.shape)
    return a + v.astype(a.dtype)


def column_min(a: np.ndarray) -> np.ndarray:
    """``a.min(axis=0)`` for a tall ``a`` (n, k), column by column: numpy 2.4 reduces a
    tall, narrow array along axis 0 some 30 times slower (11 ms against 0.3 ms for
    300k x 2 float32 here) — it ran in every stage of the pipeline."""
    return np.array([a[:, i].min() for i in range(a.shape[1])], dtype=a.dtype)


def column_max(a: np.ndarray) -> np.ndarray:
    """``a.max(axis=0)``, column by column (see :func:`column_min`)."""
    return np.array([a[:, i].max() for i in range(a.shape[1])], dtype=a.dtype)


def column_mean(a: np.ndarray) -> np.ndarray:
    """``a.mean(axis=0)`` in float64, column by column (see :func:`column_min`)."""
    return np.array([a[:, i].mean(dtype=np.float64) for i in range(a.shape[1])])


def undistort_lut(device: Device, step: int = LUT_STEP) -> UndistortLut:
    """Build the look-up grid of ``device`` covering its whole image plus one node."""
    width, height = device.size
    K = np.asarray(device.K, dtype=np.float64)
    dist = np.asarray(device.dist, dtype=np.float64)
    xs = np.arange(0, width + step, step, dtype=np.float64)
    ys = np.arange(0, height + step, step, dtype=np.float64)
    gx, gy = np.meshgrid(xs, ys)
    pts = np.stack([gx.ravel(), gy.ravel()], axis=1).reshape(-1, 1, 2)
    identity = not np.any(dist)
    if identity:
        norm = _pixels_to_normalised(pts.reshape(-1, 2), K)
    else:
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
        norm = cv2.undistortPoints(pts, K, dist, R=np.eye(3), P=np.eye(3), criteria=criteria).reshape(-1, 2)
    return UndistortLut(norm.reshape(len(ys), len(xs), 2), step, identity, K)


def _pixels_to_normalised(px: np.ndarray, K: np.ndarray) -> np.ndarray:
    y = (px[:, 1] - K[1, 2]) / K[1, 1]
    x = (px[:, 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
    return np.stack([x, y], axis=1)


def undistort(lut: UndistortLut, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normalised undistorted coordinates of pixels ``(x, y)`` (any equal shapes, px).

    Returns float64 ``(x_n, y_n)`` of the same shape.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if lut.identity:
        n = _pixels_to_normalised(np.stack([x.ravel(), y.ravel()], axis=1), lut.K)
        return n[:, 0].reshape(x.shape), n[:, 1].reshape(x.shape)
    gh, gw = lut.grid.shape[:2]
    fx = np.clip(x / lut.step, 0, gw - 1.000001)
    fy = np.clip(y / lut.step, 0, gh - 1.000001)
    ix = fx.astype(np.int64)
    iy = fy.astype(np.int64)
    ax, ay = fx - ix, fy - iy
    # flat look-ups per coordinate: numpy 2.4 is slow on (n, 2) x (n, 1) broadcasts
    corner = iy * gw + ix
    out = []
    for c in range(2):
        g = np.ascontiguousarray(lut.grid[..., c]).ravel()
        top = g[corner] * (1 - ax) + g[corner + 1] * ax
        bottom = g[corner + gw] * (1 - ax) + g[corner + gw + 1] * ax
        out.append(top * (1 - ay) + bottom * ay)
    return out[0], out[1]


def normalised_map(device: Device, step: int = LUT_STEP,
                   region: tuple[int, int, int, int] | None = None) -> np.ndarray:
    """Normalised undistorted coordinates of every pixel: float32 (H, W, 2), or of the
    pixels of ``region`` = (x0, y0, x1, y1) only: (y1 − y0, x1 − x0, 2).

    Undistorts a node grid placed where :func:`cv2.resize` (bilinear, float weights)
    samples it — node k at pixel ``step·k + (step − 1)/2``, one node beyond each
    border — and upsamples it: exact bilinear interpolation in about 2 ms per megapixel.
    """
    width, height = device.size
    K = np.asarray(device.K, dtype=np.float64)
    dist = np.asarray(device.dist, dtype=np.float64)
    x0, y0, x1, y1 = region if region is not None else (0, 0, width, height)
    x0, y0 = (x0 // step) * step, (y0 // step) * step  # region starts on a node block
    half = (step - 1) / 2.0
    nx = int(np.ceil((x1 - x0 - 1 - half) / step)) + 3
    ny = int(np.ceil((y1 - y0 - 1 - half) / step)) + 3
    xs = x0 + step * (np.arange(nx) - 1) + half
    ys = y0 + step * (np.arange(ny) - 1) + half
    gx, gy = np.meshgrid(xs, ys)
    pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
    if np.any(dist):
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
        norm = cv2.undistortPoints(pts.reshape(-1, 1, 2), K, dist, R=np.eye(3), P=np.eye(3),
                                   criteria=criteria).reshape(-1, 2)
    else:
        norm = _pixels_to_normalised(pts, K)
    grid = norm.reshape(ny, nx, 2).astype(np.float32)
    big = cv2.resize(grid, (nx * step, ny * step), interpolation=cv2.INTER_LINEAR)
    if region is None:
        return np.ascontiguousarray(big[step:step + height, step:step + width])
    rx0, ry0 = region[0] - x0 + step, region[1] - y0 + step
    return np.ascontiguousarray(big[ry0:ry0 + region[3] - region[1], rx0:rx0 + region[2] - region[0]])


def project(device: Device, points_dev: np.ndarray) -> np.ndarray:
    """Pixel coordinates (n, 2) float64 of points (n, 3) given in the device frame."""
    z = points_dev[:, 2]
    xn = points_dev[:, 0] / z
    yn = points_dev[:, 1] / z
    dist = np.zeros(8)
    d = np.asarray(device.dist, dtype=np.float64)
    if len(d) > 8:
        px, _ = cv2.projectPoints(points_dev.reshape(-1, 1, 3), np.zeros(3), np.zeros(3),
                                  np.asarray(device.K, float), d)
        return px.reshape(-1, 2)
    dist[:len(d)] = d
    k1, k2, p1, p2, k3, k4, k5, k6 = dist
    r2 = xn * xn + yn * yn
    radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
    xd = xn * radial + 2 * p1 * xn * yn + p2 * (r2 + 2 * xn * xn)
    yd = yn * radial + p1 * (r2 + 2 * yn * yn) + 2 * p2 * xn * yn
    K = np.asarray(device.K, dtype=np.float64)
    return np.stack([K[0, 0] * xd + K[0, 1] * yd + K[0, 2], K[1, 1] * yd + K[1, 2]], axis=1)


def camera_rays(camera: Device, xy: np.ndarray, px: np.ndarray | None = None,
                py: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World rays of camera pixels.

    Either ``xy`` (n, 2) holds the pixels' normalised undistorted coordinates (from
    :func:`normalised_map` or :func:`undistort`), or ``xy`` is the camera's whole
    :func:`normalised_map` (H, W, 2) and ``px``, ``py`` (n,) int are the pixels.
    Returns ``(centre (3,) float64, directions (n, 3) float32)``; a direction has unit
    depth along the camera's optical axis, so the ray parameter is the depth (mm).
    """
    if px is not None:
        xy = xy[py, px]
    xy = np.asarray(xy, dtype=np.float32)
    R = np.asarray(camera.R, dtype=np.float32)
    dirs = small_matmul(xy, R[:2], add=R[2])  # (R^T · [x, y, 1])^T
    return camera.centre_world(), dirs


def triangulate_plane(origin: np.ndarray, directions: np.ndarray, s: np.ndarray, axis: str,
                      projector: Device, lut: UndistortLut, iterations: int = 2,
                      other: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Camera rays against the projector's surface of constant ``s`` on ``axis``.

    ``origin`` (3,), ``directions`` (n, 3) world; ``s`` (n,) projector px on ``axis``
    ("u": column, "v": row). With projector distortion that surface is not a plane: it
    is replaced by its tangent plane at the current estimate of the other projector
    coordinate (``other``, default the principal point), which is re-projected and
    refined ``iterations`` times. Returns ``(depth (n,), points (n, 3))`` float32:
    the camera depth along the rays and world points (mm).
    """
    R = np.asarray(projector.R, dtype=np.float64)
    origin_p = R @ origin + np.asarray(projector.t, dtype=np.float64)
    dirs_p = small_matmul(directions, R.T)
    K = lut.K
    a, b = (0, 1) if axis == "u" else (1, 0)  # coded and other coordinate index
    s = np.asarray(s, dtype=np.float32)
    if lut.identity and K[0, 1] == 0:
        # plane x_a − n·z = 0 in the projector frame, n the normalised coordinate of s
        n = (s - np.float32(K[a, 2])) * np.float32(1.0 / K[a, a])
        num = np.float32(origin_p[a]) - n * np.float32(origin_p[2])
        lam = -num / (dirs_p[:, a] - n * dirs_p[:, 2])
    else:
        t = np.full(s.shape, K[b, 2]) if other is None else np.asarray(other, dtype=np.float64)
        delta = 8.0
        for i in range(max(1, iterations)):
            pa = (s, t - delta) if axis == "u" else (t - delta, s)
            pb = (s, t + delta) if axis == "u" else (t + delta, s)
            xa, ya = undistort(lut, *pa)
            xb, yb = undistort(lut, *pb)
            # plane through the projector centre and both rays: normal = ray_a × ray_b
            normal = np.stack([ya - yb, xb - xa, xa * yb - ya * xb], axis=1)
            lam = -(normal @ origin_p) / np.einsum("ij,ij->i", normal, dirs_p)
            if i + 1 < iterations:
                other_px = project(projector, origin_p + lam[:, None] * dirs_p)[:, b]
                # rays leaving the projector's image: keep the last estimate inside it
                t = np.clip(np.nan_to_num(other_px, nan=K[b, 2]), 0.0, projector.size[b] - 1.0)
        lam = lam.astype(np.float32)
    points = translate(lam[:, None] * directions, origin)
    return lam, points


def triangulate_uv(origin: np.ndarray, directions: np.ndarray, s_u: np.ndarray, s_v: np.ndarray,
                   projector: Device, lut: UndistortLut) -> np.ndarray:
    """Least-squares point of a camera ray and the projector ray of pixel ``(s_u, s_v)``
    (both coded): the midpoint of the shortest segment between the two rays.

    Returns ``(depth (n,), points (n, 3))`` float32 as :func:`triangulate_plane`.
    """
    directions = directions.astype(np.float64)
    xn, yn = undistort(lut, s_u, s_v)
    R = np.asarray(projector.R, dtype=np.float64)
    proj_origin = projector.centre_world()
    proj_dirs = small_matmul(np.stack([xn, yn, np.ones_like(xn)], axis=1), R)
    w0 = origin - proj_origin
    a = np.einsum("ij,ij->i", directions, directions)
    b = np.einsum("ij,ij->i", directions, proj_dirs)
    c = np.einsum("ij,ij->i", proj_dirs, proj_dirs)
    d = small_matmul(directions, w0)
    e = small_matmul(proj_dirs, w0)
    denom = a * c - b * b
    lam = (b * e - c * d) / denom
    mu = (a * e - b * d) / denom
    points = 0.5 * ((origin + lam[:, None] * directions) + (proj_origin + mu[:, None] * proj_dirs))
    return lam.astype(np.float32), points.astype(np.float32)


@dataclass(frozen=True)
class ReferencePlaneModel:
    """The seed's eq. (3) parameters: ``h = l·Δθ / (Δθ + 2π·d/λ0)``.

    ``l`` camera height above the reference plane (mm), ``d`` camera–projector baseline
    (mm), ``pitch`` λ0 the grating pitch on the plane (mm), ``sign`` (±1) orients Δθ so
    heights above the plane are positive.
    """

    l: float
    d: float
    pitch: float
    sign: float


def reference_plane_model(camera: Device, projector: Device, period: float) -> ReferencePlaneModel:
    """Eq. (3) parameters of a calibrated camera–projector pair over the belt (z = 0)."""
    cam_c = camera.centre_world()
    proj_c = projector.centre_world()
    axis_p = np.asarray(projector.R, float)[2]  # projector optical axis in world
    hit = proj_c - axis_p * (proj_c[2] / axis_p[2])  # where it meets the belt
    step = _belt_point_of_projector_pixel(projector, hit, 1.0)
    pitch = period * float(np.linalg.norm(step - hit))
    baseline = float(np.linalg.norm((proj_c - cam_c)[:2]))
    # sign: a point 10 mm up the camera ray through ``hit`` sees the fringes shifted by Δθ
    ray = hit - cam_c
    probe = np.array([hit, hit + ray * (10.0 / ray[2])])
    u = project(projector, probe @ np.asarray(projector.R, float).T + np.asarray(projector.t, float))[:, 0]
    return ReferencePlaneModel(l=float(cam_c[2]), d=baseline, pitch=pitch, sign=float(np.sign(u[1] - u[0]) or 1.0))


def _belt_point_of_projector_pixel(projector: Device, belt_point: np.ndarray, du: float) -> np.ndarray:
    R = np.asarray(projector.R, float)
    t = np.asarray(projector.t, float)
    px = project(projector, (R @ belt_point + t)[None])[0] + [du, 0.0]
    K = np.asarray(projector.K, float)
    ray = R.T @ np.linalg.solve(K, [px[0], px[1], 1.0])
    c = projector.centre_world()
    return c - ray * (c[2] / ray[2])


def triangulate_reference_plane(origin: np.ndarray, directions: np.ndarray, s_u: np.ndarray,
                                projector: Device, model: ReferencePlaneModel, period: float
                                ) -> np.ndarray:
    """Points by the seed's phase-to-height model, eq. (3), over the belt z = 0.

    The reference phase θ_B of each pixel is that of the belt point its ray meets;
    θ_A is the measured phase; the height h from eq. (3) places the point on the ray.
    Returns ``(depth (n,), points (n, 3))`` float32 as :func:`triangulate_plane`.
    """
    directions = directions.astype(np.float64)
    lam_b = -origin[2] / directions[:, 2]
    belt = origin + lam_b[:, None] * directions
    R = np.asarray(projector.R, float)
    u_b = project(projector, belt @ R.T + np.asarray(projector.t, float))[:, 0]
    dtheta = model.sign * 2 * np.pi * (np.asarray(s_u, float) - u_b) / period
    h = model.l * dtheta / (dtheta + 2 * np.pi * model.d / model.pitch)
    lam = (h - origin[2]) / directions[:, 2]
    return lam.astype(np.float32), (origin + lam[:, None] * directions).astype(np.float32)
