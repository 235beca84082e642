"""Per-pose pixel geometry: what every camera pixel sees and how the projector lights it.

The empty belt is the same for every pose, so its geometry is computed once per camera
(ray ∩ plane z = 0, cached on the rig). A pose then casts rays only for the pixels
whose undistorted image coordinates fall inside the image of the objects' bounding
boxes (a pinhole image of a box lies in the hull of its corners' images), and tests
every lit pixel's shadow ray against the objects.

For each surface point: its normal, albedo, projector coordinates (u, v), incidence
and inverse-square falloff of the projector light, camera vignetting, and the
projector blur (thin-lens defocus at the point's distance, plus the camera pixel's
footprint on the projector as the variance of a box).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import open3d as o3d

from .lens import pixel_rays, project
from .rig import Rig
from .scene import Scene
from .texture import BeltTexture

BELT_HALF_SIZE_MM = 3000.0
# Blur levels of the profile tables: sigma_l = SIGMA0 * SIGMA_STEP ** l (projector px).
SIGMA0, SIGMA_STEP, SIGMA_LEVELS = 0.2, 1.2, 24
PROFILE_MARGIN_PX = 24
PROFILE_RATE = 8                         # samples per projector pixel
PROFILE_START = -PROFILE_MARGIN_PX - 0.5  # s just before the first sample
ROI_MARGIN_PX = 4
_NO_COLUMN = np.float32(-1e7)  # profile-map column of pixels that see nothing


@dataclass
class PixelGeometry:
    """What one camera sees of one pose; all arrays (H, W) float32 unless noted.

    ``hit`` bool: the ray hit a surface; ``lit`` bool: and the projector lights it
    (in its frame, facing it, not shadowed); ``object_index`` int16 (-1 belt, -2
    nothing, i = ``scene.placements[i]``, then the boards: len(placements) + k);
    ``ray_t`` the distance along the pixel's unit ray to the surface (mm, NaN: none);
    ``gain``/``offset`` DN; ``level_u``/``level_v`` fractional blur level;
    ``map_u``/``map_v`` the matching column of the profile tables. ``points`` and
    ``u``/``v`` are derived on demand (kept lean: the daemon holds several poses).
    ``base`` and ``facing`` (inter-reflection needs them) only when asked for."""

    hit: np.ndarray
    lit: np.ndarray
    object_index: np.ndarray
    ray_t: np.ndarray
    gain: np.ndarray
    offset: np.ndarray
    level_u: np.ndarray
    level_v: np.ndarray
    map_u: np.ndarray
    map_v: np.ndarray
    origin: np.ndarray      # (3,) camera centre, world mm
    directions: np.ndarray  # (H*W, 3) unit rays (shared with the rig's cache)
    base: np.ndarray | None = None    # DN per unit irradiance (exposure x albedo x vignetting x PRNU)
    facing: np.ndarray | None = None  # int8 dominant normal axis: 0..5 = +x -x +y -y +z -z

    @property
    def points(self) -> np.ndarray:
        """(H, W, 3) float32 world points (mm), NaN where nothing was hit."""
        t = self.ray_t.reshape(-1, 1).astype(np.float64)
        return (self.origin + self.directions * t).astype(np.float32).reshape(self.ray_t.shape + (3,))

    @property
    def u(self) -> np.ndarray:
        """Projector column seen by each pixel (projector px), NaN where not hit."""
        return _coordinate(self.map_u)

    @property
    def v(self) -> np.ndarray:
        """Projector row seen by each pixel (projector px), NaN where not hit."""
        return _coordinate(self.map_v)


def _camera_key(rig: Rig, ci: int) -> tuple:
    cam, proj = rig.cameras[ci], rig.projector
    return (ci, cam.size, proj.size, rig.optics) + tuple(
        np.asarray(a, float).tobytes() for a in (cam.K, cam.dist, cam.R, cam.t, proj.K, proj.dist,
                                                 proj.R, proj.t))


def camera_rays(rig: Rig, ci: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(origin (3,), world directions (n, 3), undistorted normalised (n, 2))`` of
    every pixel of camera ``ci``, row-major; cached on the rig."""
    key = ("rays",) + _camera_key(rig, ci)
    if key not in rig.cache:
        cam = rig.cameras[ci]
        origin, dirs = pixel_rays(cam.size, cam.K, cam.dist, cam.R, cam.t)
        dev = dirs @ np.asarray(cam.R, float).T
        rig.cache[key] = (origin, dirs, (dev[:, :2] / dev[:, 2:]).astype(np.float32))
    return rig.cache[key]


@dataclass
class _Surface:
    """Optics of m surface points (all (m,) unless noted)."""

    u: np.ndarray
    v: np.ndarray
    lit: np.ndarray        # in the projector frame and facing it (before shadows)
    gain: np.ndarray       # DN per unit projected value, unshadowed
    offset: np.ndarray     # DN of the ambient light
    base: np.ndarray       # DN per unit irradiance relative to full white at the belt centre
    sigma2: np.ndarray     # projector defocus variance, px²
    to_proj: np.ndarray    # (m, 3) float32 point -> projector centre, mm


def _surface(rig: Rig, ci: int, dirs: np.ndarray, points: np.ndarray, normals: np.ndarray,
             albedo: np.ndarray) -> _Surface:
    cam, proj, optics = rig.cameras[ci], rig.projector, rig.optics
    d32 = dirs.astype(np.float32)
    p_centre = proj.centre_world()
    to_proj = (p_centre - points).astype(np.float32)
    dist = np.sqrt(np.einsum("ij,ij->i", to_proj, to_proj))
    cos_i = np.einsum("ij,ij->i", normals, to_proj) / dist
    uv, depth = project(points, proj.K, proj.dist, proj.R, proj.t)
    pw, ph = proj.size
    lit = ((depth > 0) & (uv[:, 0] >= -0.5) & (uv[:, 0] <= pw - 0.5)
           & (uv[:, 1] >= -0.5) & (uv[:, 1] <= ph - 0.5) & (cos_i > 0))
    # radiometry (DN): exposure is defined at the belt centre under full white
    ref = np.float32(np.linalg.norm(p_centre))
    view_cos = d32 @ np.asarray(cam.R, np.float32)[2]  # cos of the ray's off-axis angle
    vignette = np.power(np.clip(view_cos, 0, 1), np.float32(optics.vignetting_power))
    base = np.float32(optics.exposure_dn) * albedo * vignette
    gain = np.where(lit, base * np.clip(cos_i, 0, None) * (ref / dist) ** 2, np.float32(0))
    # thin lens: blur circle diameter A·f·|1/d_focus − 1/d| px; Gaussian sigma ≈ diameter/4
    f_px = float(np.asarray(proj.K)[0, 0])
    defocus = (optics.projector_aperture_mm * f_px / 4.0) * np.abs(
        1.0 / optics.projector_focus_mm - 1.0 / depth.astype(np.float32))
    sigma2 = np.float32(optics.projector_defocus_px ** 2) + defocus * defocus
    return _Surface(uv[:, 0].astype(np.float32), uv[:, 1].astype(np.float32), lit,
                    gain.astype(np.float32), (base * np.float32(optics.ambient)).astype(np.float32),
                    base.astype(np.float32), sigma2.astype(np.float32), to_proj)


@dataclass
class _Base:
    """The empty belt seen by one camera (flat (n,) arrays, points/normals (n, 3))."""

    hit: np.ndarray
    ray_t: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    surface: _Surface
    level_u: np.ndarray
    level_v: np.ndarray


def _belt_base(rig: Rig, ci: int, belt: BeltTexture) -> _Base:
    key = ("belt", belt) + _camera_key(rig, ci)
    if key in rig.cache:
        return rig.cache[key]
    width, height = rig.cameras[ci].size
    origin, dirs, _ = camera_rays(rig, ci)
    n = len(dirs)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dirs[:, 2] < -1e-12, -origin[2] / dirs[:, 2], np.inf)
    points = origin + dirs * t[:, None]
    hit = np.isfinite(t) & np.all(np.abs(points[:, :2]) <= BELT_HALF_SIZE_MM, axis=1)
    points[~hit] = np.nan
    normals = np.zeros((n, 3), np.float32)
    normals[:, 2] = 1.0
    albedo = np.zeros(n, np.float32)
    albedo[hit] = belt.albedo(points[hit].astype(np.float32))
    surface = _surface(rig, ci, dirs, np.nan_to_num(points), normals, albedo)
    for name in ("u", "v"):
        getattr(surface, name)[~hit] = np.nan
    surface.lit &= hit
    surface.gain[~hit] = 0.0
    surface.offset[~hit] = 0.0
    surface.base[~hit] = 0.0
    sigma2 = surface.sigma2.reshape(height, width)
    levels = [blur_level(sigma2 + footprint_variance(getattr(surface, a).reshape(height, width))).ravel()
              for a in ("u", "v")]
    ray_t = np.where(hit, t, np.nan).astype(np.float32)
    base = _Base(hit, ray_t, points.astype(np.float32), normals, surface, levels[0], levels[1])
    rig.cache[key] = base
    return base


def build_raycaster(scene: Scene):
    """Open3D scene of the belt (geometry 0) and every object; returns it with, per
    geometry id, ``(object index, triangles, vertex normals or None)``."""
    rc = o3d.t.geometry.RaycastingScene()
    parts = []
    h = BELT_HALF_SIZE_MM
    belt_v = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]], dtype=np.float32)
    belt_t = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)
    meshes = [o.world_mesh() for o in list(scene.placements) + list(scene.boards)]
    for obj, (verts, tris, normals) in enumerate(
            [(belt_v, belt_t, None)] + [(m.vertices, m.triangles, m.normals) for m in meshes]):
        gid = rc.add_triangles(o3d.core.Tensor(np.asarray(verts, np.float32)),
                               o3d.core.Tensor(np.asarray(tris, np.uint32)))
        assert gid == obj
        parts.append((obj - 1, np.asarray(tris), normals))
    boxes = [(m.vertices.min(axis=0), m.vertices.max(axis=0)) for m in meshes]
    return rc, parts, boxes


def _roi_mask(rig: Rig, ci: int, boxes) -> np.ndarray | None:
    """Pixels (n,) bool that may see an object: inside the undistorted image of any
    bounding box (+ a margin); None: every pixel (a box reaches behind the camera)."""
    cam = rig.cameras[ci]
    _, _, normalised = camera_rays(rig, ci)
    mask = np.zeros(len(normalised), bool)
    margin = ROI_MARGIN_PX / float(np.asarray(cam.K)[0, 0])
    R, t = np.asarray(cam.R, float), np.asarray(cam.t, float)
    for lo, hi in boxes:
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                            for z in (lo[2], hi[2])])
        dev = corners @ R.T + t
        if np.any(dev[:, 2] <= 1e-6):
            return None
        xy = dev[:, :2] / dev[:, 2:]
        (x0, y0), (x1, y1) = xy.min(axis=0) - margin, xy.max(axis=0) + margin
        mask |= ((normalised[:, 0] >= x0) & (normalised[:, 0] <= x1)
                 & (normalised[:, 1] >= y0) & (normalised[:, 1] <= y1))
    return mask


@dataclass
class SurfaceHits:
    """What m rays hit: ``ok`` (m,) bool; for the k hits (k = ok.sum()): ``t`` (k,)
    ray distance mm, ``points`` (k, 3) float64, ``normals`` (k, 3) float32 facing the
    ray's origin, ``object_index`` (k,) int16 (as :class:`PixelGeometry`) and their
    optics ``surface`` (before shadows)."""

    ok: np.ndarray
    t: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    object_index: np.ndarray
    surface: _Surface


def hit_surfaces(rig: Rig, ci: int, scene: Scene, raycaster, parts, origin: np.ndarray,
                 dirs: np.ndarray) -> SurfaceHits:
    """Cast rays ``origin`` (3,) + t · ``dirs`` (m, 3) of camera ``ci`` at the scene
    and light what they hit (:class:`SurfaceHits`)."""
    rays = np.empty((len(dirs), 6), dtype=np.float32)
    rays[:, :3] = origin
    rays[:, 3:] = dirs
    ans = raycaster.cast_rays(o3d.core.Tensor(rays))
    t_hit = ans["t_hit"].numpy()
    ok = np.isfinite(t_hit)
    d_ok = dirs[ok]
    pts = origin + d_ok * t_hit[ok, None].astype(np.float64)
    nrm = ans["primitive_normals"].numpy()[ok]
    albedo, obj_hit = _materials(scene, parts, pts, nrm, ans["geometry_ids"].numpy()[ok],
                                 ans["primitive_ids"].numpy()[ok], ans["primitive_uvs"].numpy()[ok])
    nrm[np.einsum("ij,ij->i", nrm, d_ok.astype(np.float32)) > 0] *= -1  # face the camera
    return SurfaceHits(ok, t_hit[ok], pts, nrm, obj_hit, _surface(rig, ci, d_ok, pts, nrm, albedo))


def shadowed(raycaster, points: np.ndarray, normals: np.ndarray, to_proj: np.ndarray) -> np.ndarray:
    """(m,) bool: an object lies between each surface point and the projector."""
    shadow = np.empty((len(points), 6), dtype=np.float32)
    shadow[:, :3] = points + np.float32(0.02) * normals
    shadow[:, 3:] = to_proj
    return raycaster.test_occlusions(o3d.core.Tensor(shadow), tnear=0.0, tfar=1.0).numpy().astype(bool)


def facing_axis(normals: np.ndarray) -> np.ndarray:
    """(m,) int8 dominant axis of unit ``normals`` (m, 3): 0..5 = +x -x +y -y +z -z."""
    axis = np.argmax(np.abs(normals), axis=1)
    negative = normals[np.arange(len(normals)), axis] < 0
    return (2 * axis + negative).astype(np.int8)


def cast_pose(rig: Rig, ci: int, scene: Scene, raycaster, parts, boxes,
              surface_maps: bool = False) -> PixelGeometry:
    """The :class:`PixelGeometry` of camera ``ci`` for ``scene`` (see the module doc);
    ``surface_maps`` also keeps ``base`` and ``facing``."""
    width, height = rig.cameras[ci].size
    base = _belt_base(rig, ci, scene.belt)
    bs = base.surface
    hit, points, normals = base.hit.copy(), base.points.copy(), base.normals.copy()
    ray_t = base.ray_t.copy()
    object_index = np.where(hit, -1, -2).astype(np.int16)
    u, v, lit, gain, offset = bs.u.copy(), bs.v.copy(), bs.lit.copy(), bs.gain.copy(), bs.offset.copy()
    albedo_gain = bs.base.copy()
    to_proj = bs.to_proj.copy()
    level_u, level_v = base.level_u.copy(), base.level_v.copy()
    roi = _roi_mask(rig, ci, boxes) if boxes else np.zeros(len(hit), bool)
    if roi is None:
        roi = np.ones(len(hit), bool)
    pix = np.flatnonzero(roi)
    if len(pix):
        origin, dirs, _ = camera_rays(rig, ci)
        hits = hit_surfaces(rig, ci, scene, raycaster, parts, origin, dirs[pix])
        surf, p_ok, missed = hits.surface, pix[hits.ok], pix[~hits.ok]
        hit[missed], object_index[missed], lit[missed], ray_t[missed] = False, -2, False, np.nan
        u[missed] = v[missed] = np.nan
        gain[missed] = offset[missed] = albedo_gain[missed] = 0.0
        hit[p_ok], object_index[p_ok], points[p_ok], normals[p_ok] = True, hits.object_index, hits.points, hits.normals
        ray_t[p_ok] = hits.t
        u[p_ok], v[p_ok], lit[p_ok], gain[p_ok], offset[p_ok] = surf.u, surf.v, surf.lit, surf.gain, surf.offset
        albedo_gain[p_ok] = surf.base
        to_proj[p_ok] = surf.to_proj
        sigma2 = bs.sigma2.copy()
        sigma2[p_ok] = surf.sigma2
        # blur levels again over the region (+ a band, for the gradient at its edge)
        rows, cols = np.divmod(pix, width)
        y0, y1 = max(0, rows.min() - 4), min(height, rows.max() + 5)
        x0, x1 = max(0, cols.min() - 4), min(width, cols.max() + 5)
        block = (slice(y0, y1), slice(x0, x1))
        # keep only where the gradient had both neighbours (or is at the image border)
        iy0, iy1 = (0 if y0 == 0 else 1), (y1 - y0 if y1 == height else y1 - y0 - 1)
        ix0, ix1 = (0 if x0 == 0 else 1), (x1 - x0 if x1 == width else x1 - x0 - 1)
        inner = (slice(y0 + iy0, y0 + iy1), slice(x0 + ix0, x0 + ix1))
        s2 = sigma2.reshape(height, width)[block]
        for level, s in ((level_u, u), (level_v, v)):
            fresh = blur_level(s2 + footprint_variance(s.reshape(height, width)[block]))
            level.reshape(height, width)[inner] = fresh[iy0:iy1, ix0:ix1]
    if boxes:  # shadows: only objects cast them
        cand = np.flatnonzero(lit)
        occluded = cand[shadowed(raycaster, points[cand], normals[cand], to_proj[cand])]
        lit[occluded] = False
        gain[occluded] = 0.0

    if rig.optics.prnu > 0:  # the sensor's fixed per-pixel gain
        response = pixel_response(rig, ci)
        gain *= response
        offset *= response
        albedo_gain *= response

    def img(a):
        return a.reshape(height, width)

    origin, dirs, _ = camera_rays(rig, ci)
    extra = {}
    if surface_maps:
        extra = {"base": img(albedo_gain), "facing": img(np.where(hit, facing_axis(normals), -1).astype(np.int8))}
    return PixelGeometry(hit=img(hit), lit=img(lit), object_index=img(object_index),
                         ray_t=img(ray_t), gain=img(gain), offset=img(offset),
                         level_u=img(level_u), level_v=img(level_v), map_u=profile_map(img(u)),
                         map_v=profile_map(img(v)), origin=origin, directions=dirs, **extra)


def pixel_response(rig: Rig, ci: int) -> np.ndarray:
    """Fixed per-pixel relative gain (n,) of camera ``ci`` (PRNU), cached on the rig;
    the same for every capture of that camera."""
    cam = rig.cameras[ci]
    key = ("prnu", ci, cam.size, rig.optics.prnu)
    if key not in rig.cache:
        rng = np.random.default_rng([0x9A1, ci, cam.size[0], cam.size[1]])
        rig.cache[key] = (1.0 + rig.optics.prnu * rng.standard_normal(cam.size[0] * cam.size[1])
                          ).astype(np.float32)
    return rig.cache[key]


def _materials(scene: Scene, parts, points, normals, gid, prim, uvs):
    """Albedo (m,) float32 and object index (m,) int16 of hit points; smooth meshes get
    their vertex normals interpolated into ``normals`` (in place)."""
    albedo = np.empty(len(points), dtype=np.float32)
    obj_hit = np.empty(len(points), dtype=np.int16)
    n_products = len(scene.placements)
    for gi, (obj, tris, vnormals) in enumerate(parts):
        sel = np.flatnonzero(gid == gi)
        if not len(sel):
            continue
        obj_hit[sel] = obj
        if vnormals is not None:
            tri = tris[prim[sel]]
            w = uvs[sel].astype(np.float64)
            nn = ((1 - w[:, 0] - w[:, 1])[:, None] * vnormals[tri[:, 0]]
                  + w[:, 0, None] * vnormals[tri[:, 1]] + w[:, 1, None] * vnormals[tri[:, 2]])
            normals[sel] = nn / np.linalg.norm(nn, axis=1, keepdims=True)
        if obj < 0:
            albedo[sel] = scene.belt.albedo(points[sel].astype(np.float32))
        elif obj < n_products:
            placement = scene.placements[obj]
            albedo[sel] = placement.texture().albedo(placement.to_local(points[sel]))
        else:
            albedo[sel] = scene.boards[obj - n_products].surface_albedo(points[sel])
    return albedo, obj_hit


def profile_map(s: np.ndarray) -> np.ndarray:
    """cv2.remap column of projector coordinate ``s`` in the profile tables (sample i
    is at ``s = PROFILE_START + (i + 0.5) / PROFILE_RATE``); NaN -> far outside (0)."""
    col = (s - np.float32(PROFILE_START)) * np.float32(PROFILE_RATE) - np.float32(0.5)
    col[~np.isfinite(col)] = _NO_COLUMN
    return col


def _coordinate(col: np.ndarray) -> np.ndarray:
    """Inverse of :func:`profile_map`: projector coordinate s (NaN off the tables)."""
    s = (col + np.float32(0.5)) / np.float32(PROFILE_RATE) + np.float32(PROFILE_START)
    s[col <= _NO_COLUMN] = np.nan
    return s


def footprint_variance(s: np.ndarray) -> np.ndarray:
    """Variance (projector px²) of s over each camera pixel, from its gradient (the
    box integral of a pixel has variance width²/12 along each image axis)."""
    gy, gx = np.gradient(s)
    var = (gx * gx + gy * gy) / np.float32(12.0)
    return np.nan_to_num(var, nan=0.0, posinf=1e6).astype(np.float32)


def blur_level(sigma2: np.ndarray) -> np.ndarray:
    """Fractional index into the blur levels for a per-pixel variance (px²)."""
    sigma = np.sqrt(np.maximum(sigma2, SIGMA0 ** 2))
    level = np.log(sigma / SIGMA0) / math.log(SIGMA_STEP)
    return np.clip(level, 0, SIGMA_LEVELS - 1).astype(np.float32)
