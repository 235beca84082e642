"""One diffuse bounce of the projector's light between the belt and the objects.

A wall lit by the projector lights the belt at its foot, and the belt lights the
wall, each with the fringes it shows itself: where such light is strong the decoded
phase is pulled towards the other surface's. This module adds that light, by virtual
point lights (VPLs, Keller 1997):

- **lights**: samples of the lit surfaces near the objects: grids on the belt,
  finer near the objects' footprints (``BELT_BANDS``), and area-uniform samples of every object's mesh
  (``OBJECT_SPACING_MM``), each lit directly by the projector (in its frame, facing
  it, no shadow), carrying the flux ``albedo · E / E0 · area`` (E0: full white at the
  belt centre) and the pattern averaged over its patch's footprint on the projector;
- **receivers**: camera pixels near the objects on a coarse grid (plus any pixel of a
  surface the grid misses); each receives ``Σ flux · cos θ_light · cos θ_receiver /
  (π r²)``, with ``r²`` clamped to the light's patch area;
- the bounce is interpolated to every pixel within its own surface (object and face
  direction), never across an outline, and times the pixel's ``base`` (exposure x
  albedo x vignetting) it is the light that pixel adds.

Approximations: visibility between a light and a receiver is the two cosine tests
only (exact for one convex object on the belt; an object's concavities, e.g. under a
handle, and objects shading each other are not occluded); upward faces neither
light the belt nor receive (their pairs with the belt are zero by the cosines; what a
handle sends onto its lid is left out); one bounce; Lambertian.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.spatial import ConvexHull

from ..capture.patterns import FlatPattern, Pattern, pattern_values
from .cast import PixelGeometry, hit_surfaces, shadowed
from .lens import project
from .rig import Rig
from .scene import Scene

OBJECT_SPACING_MM = 5.0
# belt lights by distance from the objects' footprints: (band's outer edge mm, grid
# spacing mm); the light a wall's foot gets comes from within a few times its height
# above the belt, so the grid is fine there
BELT_BANDS = ((8.0, 1.0), (24.0, 2.5), (math.inf, 8.0))
RECEIVERS_MAX = 20000       # coarse receivers per camera (sets the grid step)
FOOTPRINT_SAMPLES = 8       # pattern samples across a light's projector footprint
UP = 0.999                  # normals with z above this face straight up
_CHUNK = 512
_FACING_UP = 4              # cast.facing_axis: +z


@dataclass
class _Lights:
    points: np.ndarray   # (n, 3) world mm
    normals: np.ndarray  # (n, 3)
    flux: np.ndarray     # (n,) albedo · E/E0 · area, mm²
    area: np.ndarray     # (n,) patch area mm²
    s: dict              # "u"/"v" -> (n,) projector coordinate
    width: np.ndarray    # (n,) footprint on the projector, px
    on_object: np.ndarray  # (n,) bool


def _region(boxes) -> tuple[np.ndarray, np.ndarray]:
    """World box ``(lo, hi)`` around the objects where a bounce is worth adding: their
    bounds grown by their height (at least 20 mm) on the belt."""
    lo = np.min([b[0] for b in boxes], axis=0).astype(float)
    hi = np.max([b[1] for b in boxes], axis=0).astype(float)
    margin = max(20.0, float(hi[2]))
    return np.array([lo[0] - margin, lo[1] - margin, 0.0]), np.array([hi[0] + margin, hi[1] + margin, hi[2]])


def _mesh_samples(mesh, spacing: float, rng: np.random.Generator):
    """Area-uniform points of a mesh, about one per ``spacing``² (unbiased rounding):
    ``(points (n, 3), outward normals (n, 3))``."""
    a, b, c = (mesh.vertices[mesh.triangles[:, i]] for i in range(3))
    cross = np.cross(b - a, c - a)
    area = 0.5 * np.linalg.norm(cross, axis=1)
    count = np.floor(area / spacing ** 2 + rng.random(len(area))).astype(int)
    tri = np.repeat(np.arange(len(area)), count)
    r1, r2 = rng.random(len(tri)), rng.random(len(tri))
    flip = r1 + r2 > 1
    r1[flip], r2[flip] = 1 - r1[flip], 1 - r2[flip]
    w = np.column_stack([1 - r1 - r2, r1, r2])
    points = sum(w[:, i, None] * mesh.vertices[mesh.triangles[tri, i]] for i in range(3))
    if mesh.normals is not None:
        normals = sum(w[:, i, None] * mesh.normals[mesh.triangles[tri, i]] for i in range(3))
    else:
        normals = cross[tri]
    normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    return points, normals


def _footprint_distance(xy: np.ndarray, placements) -> np.ndarray:
    """Distance (n,) mm of belt points ``xy`` (n, 2) from the nearest object's
    footprint (the convex hull of its mesh seen from above; 0 inside)."""
    best = np.full(len(xy), np.inf)
    for placement in placements:
        v = placement.world_mesh().vertices[:, :2]
        hull = v[ConvexHull(v).vertices]
        a, b = hull, np.roll(hull, -1, axis=0)
        ab = b - a
        t = np.clip(np.einsum("pk,ek->pe", xy, ab) - np.einsum("ek,ek->e", a, ab), 0, None)
        t = np.minimum(t / np.einsum("ek,ek->e", ab, ab), 1.0)
        nearest = a[None] + t[..., None] * ab[None]
        dist = np.linalg.norm(xy[:, None, :] - nearest, axis=2).min(axis=1)
        # inside a counter-clockwise hull every edge has the point on its left
        left = (ab[None, :, 0] * (xy[:, None, 1] - a[None, :, 1])
                - ab[None, :, 1] * (xy[:, None, 0] - a[None, :, 0])) >= 0
        best = np.minimum(best, np.where(left.all(axis=1), 0.0, dist))
    return best


def _belt_lights(scene: Scene, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Belt light positions (n, 3) and patch areas (n,) over the region ``lo``-``hi``
    outside the footprints, each band of ``BELT_BANDS`` on its own grid."""
    corners = np.concatenate([p.world_mesh().vertices[:, :2] for p in scene.placements])
    foot_lo, foot_hi = corners.min(axis=0), corners.max(axis=0)
    points, areas, inner = [], [], 0.0
    for outer, spacing in BELT_BANDS:
        a = lo[:2] if math.isinf(outer) else np.maximum(lo[:2], foot_lo - outer)
        b = hi[:2] if math.isinf(outer) else np.minimum(hi[:2], foot_hi + outer)
        gx, gy = np.meshgrid(np.arange(a[0], b[0], spacing) + spacing / 2,
                             np.arange(a[1], b[1], spacing) + spacing / 2)
        xy = np.column_stack([gx.ravel(), gy.ravel()])
        d = _footprint_distance(xy, scene.placements)
        keep = (d > 0) & (d >= inner) & (d < outer)   # under an object the belt is dark
        points.append(np.column_stack([xy[keep], np.zeros(keep.sum())]))
        areas.append(np.full(keep.sum(), spacing * spacing))
        inner = outer
    return np.concatenate(points), np.concatenate(areas)


def _lights(rig: Rig, scene: Scene, raycaster, lo: np.ndarray, hi: np.ndarray) -> _Lights:
    proj = rig.projector
    belt, belt_area = _belt_lights(scene, lo, hi)
    parts = [(belt, np.tile([0.0, 0.0, 1.0], (len(belt), 1)), scene.belt.albedo(belt.astype(np.float32)),
              belt_area, False)]
    rng = np.random.default_rng(0xB0B)
    for placement in scene.placements:
        pts, nrm = _mesh_samples(placement.world_mesh(), OBJECT_SPACING_MM, rng)
        parts.append((pts, nrm, placement.texture().albedo(placement.to_local(pts)),
                      np.full(len(pts), OBJECT_SPACING_MM ** 2), True))
    points = np.concatenate([p[0] for p in parts])
    normals = np.concatenate([p[1] for p in parts]).astype(np.float32)
    albedo = np.concatenate([p[2] for p in parts]).astype(np.float32)
    area = np.concatenate([p[3] for p in parts])
    on_object = np.concatenate([np.full(len(p[0]), p[4]) for p in parts])
    centre = proj.centre_world()
    to_proj = (centre - points).astype(np.float32)
    dist = np.linalg.norm(to_proj, axis=1)
    cos_i = np.einsum("ij,ij->i", normals, to_proj) / dist
    uv, depth = project(points, proj.K, proj.dist, proj.R, proj.t)
    pw, ph = proj.size
    lit = ((depth > 0) & (cos_i > 0) & (uv[:, 0] >= -0.5) & (uv[:, 0] <= pw - 0.5)
           & (uv[:, 1] >= -0.5) & (uv[:, 1] <= ph - 0.5))
    cand = np.flatnonzero(lit)
    lit[cand[shadowed(raycaster, points[cand].astype(np.float32), normals[cand], to_proj[cand])]] = False
    ref = float(np.linalg.norm(centre))
    irradiance = cos_i * (ref / dist) ** 2
    f_px = float(np.asarray(proj.K)[0, 0])
    width = np.maximum(1.0, np.sqrt(area * np.clip(cos_i, 0, None)) * f_px / dist)
    keep = lit
    return _Lights(points[keep].astype(np.float32), normals[keep], (albedo * irradiance * area)[keep].astype(np.float32),
                   area[keep].astype(np.float32), {"u": uv[keep, 0], "v": uv[keep, 1]}, width[keep],
                   on_object[keep])


def _transport(rec_p: np.ndarray, rec_n: np.ndarray, lights: _Lights, sel: np.ndarray) -> np.ndarray:
    """(receivers, lights[sel]) float32: irradiance / E0 at each receiver per unit
    pattern value of each light."""
    lp, ln, flux, area = lights.points[sel], lights.normals[sel], lights.flux[sel], lights.area[sel]
    out = np.empty((len(rec_p), len(lp)), np.float32)
    for a in range(0, len(rec_p), _CHUNK):
        d = lp[None, :, :] - rec_p[a:a + _CHUNK, None, :]           # receiver -> light
        r2 = np.einsum("cvk,cvk->cv", d, d)
        cos_r = np.clip(np.einsum("cvk,ck->cv", d, rec_n[a:a + _CHUNK]), 0, None)
        cos_l = np.clip(-np.einsum("cvk,vk->cv", d, ln), 0, None)
        out[a:a + _CHUNK] = flux * cos_r * cos_l / (np.float32(math.pi) * np.maximum(r2, area) ** 2)
    return out


class OneBounce:
    """The bounce light of one camera's view of one pose (see the module doc)."""

    def __init__(self, rig: Rig, ci: int, scene: Scene, raycaster, parts, boxes,
                 geo: PixelGeometry, strength: float = 1.0):
        self.strength = float(strength)
        self.pixels = np.zeros(0, np.int64)
        if not scene.placements or geo.base is None:
            return
        lo, hi = _region([b for b in boxes[: len(scene.placements)]])
        self.lights = _lights(rig, scene, raycaster, lo, hi)
        cam = rig.cameras[ci]
        width, height = cam.size
        x0, y0, x1, y1 = _image_rect(rig, ci, lo, hi)
        step = max(2, math.ceil(math.sqrt((x1 - x0) * (y1 - y0) / RECEIVERS_MAX)))
        # every pixel in the rect that receives: belt, or an object's face not facing up
        ys, xs = np.mgrid[y0:y1, x0:x1]
        index = ys * width + xs
        obj = geo.object_index[ys, xs]
        facing = geo.facing[ys, xs]
        receives = geo.hit[ys, xs] & ~((obj >= 0) & (facing == _FACING_UP))
        surface = (obj.astype(np.int64) + 2) * 8 + facing
        coarse = receives & ((ys - y0) % step == 0) & ((xs - x0) % step == 0)
        weights, uncovered = _interpolation(coarse, surface, receives, step)
        exact = np.flatnonzero(uncovered.ravel())
        node = np.flatnonzero(coarse.ravel())
        rec_flat = np.concatenate([index.ravel()[node], index.ravel()[exact]])
        self.pixels = index.ravel()[np.flatnonzero(receives.ravel())]
        # weights: receiving pixels (row-major in the rect) x coarse nodes; the exact
        # receivers follow the nodes as identity rows
        recv_pos = np.cumsum(receives.ravel()) - 1
        rows = np.concatenate([recv_pos[weights.row], recv_pos[exact]])
        cols = np.concatenate([np.searchsorted(node, weights.col), len(node) + np.arange(len(exact))])
        vals = np.concatenate([weights.data, np.ones(len(exact))])
        self.spread = sparse.csr_matrix((vals.astype(np.float32), (rows, cols)),
                                        shape=(len(self.pixels), len(rec_flat)))
        # receivers' points and normals (the belt's are known; objects' are cast again)
        t = geo.ray_t.ravel()[rec_flat].astype(np.float64)
        rec_p = geo.origin + geo.directions[rec_flat] * t[:, None]
        rec_n = np.tile(np.float32([0, 0, 1]), (len(rec_flat), 1))
        on_obj = geo.object_index.ravel()[rec_flat] >= 0
        if on_obj.any():
            hits = hit_surfaces(rig, ci, scene, raycaster, parts, geo.origin, geo.directions[rec_flat[on_obj]])
            where = np.flatnonzero(on_obj)[hits.ok]
            rec_p[where], rec_n[where] = hits.points, hits.normals
        self.base = geo.base.ravel()[self.pixels] * np.float32(self.strength)
        # blocks: the belt receives from objects' non-upward lights; objects from all
        self.to_belt = np.flatnonzero(~on_obj)
        self.to_object = np.flatnonzero(on_obj)
        self.from_object = np.flatnonzero(self.lights.on_object & (self.lights.normals[:, 2] < UP))
        rec_p = rec_p.astype(np.float32)
        self.belt_block = _transport(rec_p[self.to_belt], rec_n[self.to_belt], self.lights, self.from_object)
        self.object_block = _transport(rec_p[self.to_object], rec_n[self.to_object], self.lights,
                                       np.arange(len(self.lights.flux)))
        self.n_receivers = len(rec_flat)

    def light(self, pattern: Pattern, gamma: float, black: float) -> np.ndarray:
        """DN (len(self.pixels),) the bounce adds to ``self.pixels`` under ``pattern``."""
        if not len(self.pixels):
            return np.zeros(0, np.float32)
        lights = self.lights
        if isinstance(pattern, FlatPattern):
            value = np.full(len(lights.flux), 1.0 if pattern.kind == "white" else black, np.float32)
        else:
            q = (np.arange(FOOTPRINT_SAMPLES) + 0.5) / FOOTPRINT_SAMPLES - 0.5
            s = lights.s[pattern.axis][:, None] + lights.width[:, None] * q
            value = black + (1.0 - black) * (pattern_values(pattern, np.rint(s)).astype(np.float64) ** gamma)
            value = value.mean(axis=1).astype(np.float32)
        received = np.zeros(self.n_receivers, np.float32)
        received[self.to_belt] = self.belt_block @ value[self.from_object]
        received[self.to_object] = self.object_block @ value
        return self.base * (self.spread @ received)


def _image_rect(rig: Rig, ci: int, lo: np.ndarray, hi: np.ndarray) -> tuple[int, int, int, int]:
    """Pixel rect ``(x0, y0, x1, y1)`` (end exclusive) of the world box in camera ``ci``."""
    cam = rig.cameras[ci]
    width, height = cam.size
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    px, depth = project(corners, cam.K, cam.dist, cam.R, cam.t)
    if np.any(depth <= 0):
        return 0, 0, width, height
    x0, y0 = np.clip(np.floor(px.min(axis=0)).astype(int) - 2, 0, None)
    x1, y1 = np.ceil(px.max(axis=0)).astype(int) + 3
    return int(x0), int(y0), int(min(x1, width)), int(min(y1, height))


def _interpolation(coarse: np.ndarray, surface: np.ndarray, receives: np.ndarray, step: int):
    """Weights (COO: receiving pixel -> coarse node, both as row-major indices of the
    rect) of a tent interpolation (radius 1.5 grid steps) among the nodes of the same
    surface, normalised; and the receiving pixels that no such node reaches."""
    h, w = coarse.shape
    ys, xs = np.nonzero(receives)
    flat = ys * w + xs
    gy, gx = ys / step, xs / step
    rows, cols, vals = [], [], []
    for dy in (-1, 0, 1, 2):
        for dx in (-1, 0, 1, 2):
            ny = (np.floor(gy).astype(int) + dy) * step
            nx = (np.floor(gx).astype(int) + dx) * step
            inside = (ny >= 0) & (ny < h) & (nx >= 0) & (nx < w)
            ny_c, nx_c = np.where(inside, ny, 0), np.where(inside, nx, 0)
            ok = inside & coarse[ny_c, nx_c] & (surface[ny_c, nx_c] == surface[ys, xs])
            wgt = (np.clip(1.5 - np.abs(gy - ny / step), 0, None) * np.clip(1.5 - np.abs(gx - nx / step), 0, None))
            ok &= wgt > 0
            rows.append(flat[ok])
            cols.append((ny_c * w + nx_c)[ok])
            vals.append(wgt[ok])
    rows, cols, vals = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
    total = np.bincount(rows, weights=vals, minlength=h * w)
    uncovered = receives & (total.reshape(h, w) <= 0)
    return sparse.coo_matrix((vals / total[rows], (rows, cols)), shape=(h * w, h * w)), uncovered
