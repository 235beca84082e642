"""Capture in memory → decoded coordinates / measurement (the pure pipeline)."""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from ..capture import Capture
from ..errors import PackscanError
from .box import Box, min_volume_box, outline_disc, pca_box, upright_box
from .flanks import (belt_bounded_reach, curved_side_extents, extend_box, flank_circles,
                     lying_cylinder_circles, resting_sides, silhouette_reach)
from .decode import decode_camera
from .geometry import undistort_lut
from .glare import glare_reach_per_axis
from .options import MeasureOptions, check_options
from .points import CameraPoints, camera_points
from .segment import flat_cells, interior, largest_object, occupied_cells
from .uncertainty import Uncertainty, box_uncertainty
from .volume import (border_quantile, delaunay_volume, flank_correction, gap_correction,
                     glare_volume, height_field, heightfield_volume, quadric_normals,
                     silhouette_correction, thin_points)

FORMAT = "packscan-measurement/1"
OUTREACH_MM = 1.0   # how far a silhouette's flank must outreach a circle's to replace it


class NoObjectError(PackscanError):
    """Nothing measurable in view (no points above the belt / with valid fringes)."""
MIN_OBJECT_POINTS = 50


@dataclass
class Measurement:
    """The result of :func:`measure_capture`.

    ``points`` (n, 3) float32 world mm of the object; ``box`` the minimal circumscribed
    cuboid; ``pca_box`` the seed's Hotelling box; ``volume`` the object's own volume
    (mm³); ``uncertainty`` expanded (k = 2); ``timings_ms`` per stage; ``details``
    diagnostic figures (noise, sampling, methods).
    """

    points: np.ndarray
    box: Box
    pca_box: Box
    volume: float
    uncertainty: Uncertainty
    timings_ms: dict[str, float]
    details: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        """The contract's ``packscan-measurement/1`` object, plus ``uncertainty``."""
        pca = self.pca_box.to_json()
        return {
            "format": FORMAT,
            "points": int(len(self.points)),
            "box": self.box.to_json(),
            "pca_box": {k: pca[k] for k in ("length", "width", "height", "volume")},
            "volume": round(float(self.volume), 1),
            "uncertainty": self.uncertainty.to_json(),
            "timings_ms": {k: round(v, 2) for k, v in self.timings_ms.items()},
        }


def decode_capture(capture: Capture, options: MeasureOptions | None = None) -> dict[str, np.ndarray]:
    """The contract's decode NPZ contents for every camera of ``capture``.

    ``NAME_u`` (and ``NAME_v`` where v is coded): float32 (H, W) absolute projector
    coordinate in projector px, NaN where invalid; ``NAME_modulation``: float32 (H, W)
    fringe amplitude B of the finest phase set (image units). Works on uncalibrated
    captures too.
    """
    options = options or MeasureOptions()
    out: dict[str, np.ndarray] = {}
    for cam in capture.cameras:
        images = _images_of(capture, cam.name)
        axes = decode_camera(images, capture.patterns, capture.projector.size, options)
        for axis, dec in axes.items():
            out[f"{cam.name}_{axis}"] = dec.s
        finest = min(axes.values(), key=lambda d: d.finest_period)
        out[f"{cam.name}_modulation"] = finest.modulation
    return out


def _images_of(capture: Capture, name: str) -> np.ndarray:
    images = capture.images.get(name)
    if images is None:
        raise PackscanError(f"{_where(capture)}: cameras: {name}: images not loaded")
    if images.shape[0] != len(capture.patterns):
        raise PackscanError(f"{_where(capture)}: cameras: {name}: {images.shape[0]} images for "
                            f"{len(capture.patterns)} patterns")
    return images


def _where(capture: Capture) -> str:
    return str(capture.root / "capture.json") if capture.root is not None else "capture.json"


def measure_capture(capture: Capture, options: MeasureOptions | None = None) -> Measurement:
    """Measure the object of a calibrated capture (images in memory).

    Raises a one-line :class:`PackscanError` naming the capture file and key for an
    uncalibrated capture, an option the capture cannot honour, or no object in view.
    """
    options = options or MeasureOptions()
    check_options(options)
    where = _where(capture)
    if not capture.calibrated or not capture.projector.calibrated:
        raise PackscanError(f"{where}: calibrated: false: K, R and t are missing, so the capture "
                            f"can be decoded but not measured")
    if options.height_model == "reference_plane" and not capture.belt:
        raise PackscanError(f"{where}: belt: false: the reference-plane model needs the belt plane")
    start = time.perf_counter()
    lut = undistort_lut(capture.projector)
    clouds: list[CameraPoints] = []
    for cam in capture.cameras:
        images = _images_of(capture, cam.name)
        clouds.append(camera_points(images, capture.patterns, cam, capture.projector,
                                    capture.belt, lut, options))
    decode_ms = sum(c.decode_ms for c in clouds)
    if options.icp and len(clouds) > 1:
        clouds = _refine_by_icp(clouds, options)
    points = np.concatenate([c.points for c in clouds])
    areas = np.concatenate([c.area for c in clouds])
    owner = np.concatenate([np.full(len(c.points), i, np.int32) for i, c in enumerate(clouds)])
    if len(points) < MIN_OBJECT_POINTS:
        what = "above the belt" if capture.belt else "with valid fringes"
        raise NoObjectError(f"{where}: cameras: no object in view ({len(points)} points {what})")
    if capture.belt and all(c.clipped for c in clouds if len(c.points)):
        clip = "; ".join(f"{c.name}: {c.clipped}" for c in clouds if len(c.points))
        raise PackscanError(f"{where}: cameras: the object extends beyond every camera's image "
                            f"({clip} border): it cannot be measured whole")
    if capture.belt:
        keep = largest_object(points, options.footprint_cell)
        points, owner, areas = points[keep], owner[keep], areas[keep]
    t_points = time.perf_counter()

    weights = np.array([len(c.points) for c in clouds], float)
    noise = float(np.average([c.noise_mm for c in clouds], weights=weights + 1e-9))
    pixel_mm = float(np.average([c.pixel_mm for c in clouds], weights=weights + 1e-9))
    field_ = None
    if capture.belt:
        belt_xy = np.concatenate([c.belt_xy for c in clouds])
        glare = np.concatenate([c.glare for c in clouds])
        field_ = height_field(points, options.heightfield_cell, areas=areas, groups=owner,
                              belt_xy=belt_xy)
        field_area = field_.area()
        top, top_spread = _robust_top(field_, noise)
        # another camera's samples may fill one camera's straddle band: the least is kept
        edge_area = min(c.edge_area for c in clouds if len(c.points)) if len(clouds) > 1 else clouds[0].edge_area
        outline = _outline_points(points, field_)
        beyond = _beyond_projector(outline, capture.projector)
        if beyond:
            raise PackscanError(f"{where}: projector: the object extends beyond the projected "
                                f"field ({beyond} edge): it cannot be measured whole")
        grown, growth = _grown_outline(outline, points, owner, areas, clouds, pixel_mm, options,
                                       field_area, field_)
        box = _fused_box(upright_box(np.concatenate(grown), top), grown)
        disc = outline_disc(outline, np.stack([c.centre[:2] for c in clouds]))
        thin = max(1, len(points) // 20_000)   # enough samples per side segment, and for the seed's box
        if disc is not None:   # round: the disc's square, whatever the cameras missed of the rim
            seen_area = field_area + edge_area
            if len(clouds) == 1 and disc.arc_deg >= 360.0:
                # the whole rim was sampled: its unbiased area sets the radius (the hull of
                # its samples lies outside it by their noise: a 45 mm tin's circle came out
                # 0.33 mm large). A rim seen in part keeps its fit, even where the area
                # seen nearly fills the disc (a 54 mm bottle's came out 0.95 mm narrow so)
                disc = replace(disc, radius=float(np.sqrt(seen_area / np.pi)), spread=0.0)
            side = 2.0 * disc.radius
            box = Box(side, side, top, np.array([*disc.center, top / 2.0]), box.axes)
            circles, flank_box, seen_flanks, flank_reach = [], box, [], None
            resting = np.zeros(4, bool)
            extrapolated = (disc.spread, disc.spread)   # the rim refitted: how sure it is (±)
        else:
            circles = flank_circles(points[::thin], box)
            flank_box = box
            resting = resting_sides(circles, box)   # decided once: bounds, hollows, straddle band
            circles, tangent = lying_cylinder_circles(points[::thin], box, circles, resting)
            exact = np.isfinite(tangent)   # one lying cylinder's circle: its tangents stand
            reach, doubt, settled = belt_bounded_reach(
                np.where(exact, tangent, curved_side_extents(circles)), circles, box, belt_xy, resting)
            # on 4x the circles' samples: a steep far flank shows in few pixels
            seen_to, seen_doubt, seen_flanks = silhouette_reach(
                points[::max(1, thin // 4)], box, settled, belt_xy[::max(1, len(belt_xy) // 20_000)])
            # the silhouette's flank outreaches the circle's (by more than a pixel or two:
            # where both agree, the circle's tangent stands, with its own doubt)
            # (a lying cylinder's own circle stands, inside the outline too)
            outreach = ~exact & (seen_to > reach + np.where(reach > 0, OUTREACH_MM, 0.0))
            # where no circle moves a side out, the silhouette's doubt counts too (a side
            # seen in a few stray pixels only, whose seam may lie anywhere near)
            doubt = np.where(outreach, seen_doubt, np.where(reach > 0, doubt, np.maximum(doubt, seen_doubt)))
            reach = np.where(outreach, seen_to, reach)
            # the hidden flank's volume: the silhouette's wherever it found one (its seam
            # may lie within the box side the outline set, and the circles' band beyond the
            # samples missed 2 % of a pouch there), else the circles'
            found = {f.side for f in seen_flanks}
            circles = [c for c in circles if c.side not in found]
            box = extend_box(box, reach)
            flank_reach = reach
            extrapolated = _per_dimension(doubt, flank_box, box)
        beyond = glare_reach_per_axis(glare, box, belt_xy)
        glare_beyond = float(beyond.max())
        if glare_beyond > options.max_glare_reach:
            raise PackscanError(f"{where}: cameras: the object runs into saturated pixels that may "
                                f"hide {glare_beyond:.1f} mm more of it (at most {options.max_glare_reach:g} "
                                f"mm): lower the exposure or the projector's brightness")
        # where the surface may go on under the glare, anywhere up to that far: its doubt
        # (a narrow box's width, 0.7 mm short beside a saturated rim, was not covered)
        extrapolated = tuple(float(np.hypot(e, b / np.sqrt(3.0))) for e, b in zip(extrapolated, beyond))
        # the seed's box is reported beside the minimal one
        pca = pca_box(_closed_by_footprint(points[::thin], field_))
    else:
        growth = top_spread = 0.0
        circles, flank_box, disc, seen_flanks, flank_reach = [], None, None, [], None
        resting = np.zeros(4, bool)
        extrapolated = (0.0, 0.0)
        box = min_volume_box(points)
        pca = pca_box(points)
    t_box = time.perf_counter()

    method = options.volume_method
    if method == "auto":
        method = "heightfield" if capture.belt else "delaunay"
    details = {"noise_mm": noise, "pixel_mm": pixel_mm, "volume_method": method,
               "cameras": {c.name: len(c.points) for c in clouds}}
    if method == "heightfield":
        if field_ is None:
            raise PackscanError(f"{where}: belt: false: a height-field volume needs the belt plane")
        volume = heightfield_volume(field_) + glare_volume(field_, glare, belt_xy) + gap_correction(field_)
        seen_area = field_area
        if len(clouds) == 1:
            # the straddle band, less its part beside flanks resting on the belt (the circles')
            # and beside the silhouette's flanks (their profiles replace the outline there)
            edge_share = 1.0 - _outline_share([c for c in circles if resting[c.side]] + seen_flanks,
                                              flank_box) if options.flank_volume else 1.0
            volume += edge_share * edge_area * _outline_height(field_)
            seen_area += edge_area
        # several cameras: the outline cells' coverage is the best camera's, whose samples
        # reach into the others' straddle bands
        if disc is not None:   # the part of the disc no camera saw
            volume += max(0.0, disc.area - seen_area) * _height_beside_hidden(field_, disc)
        if options.flank_volume:
            volume += (flank_correction(field_, flank_box, circles, resting, side_reach=flank_reach)
                       + silhouette_correction(field_, flank_box, seen_flanks))
    else:
        centres = np.stack([c.centre for c in clouds])
        volume, info = _delaunay(points, centres[owner], field_, options)
        details.update(info)
    t_volume = time.perf_counter()

    top_points = int(np.count_nonzero(points[:, 2] > box.height - 3 * max(noise, 0.05))) if capture.belt else len(points)
    unc = box_uncertainty(box.length, box.width, box.height, noise_mm=noise, pixel_mm=pixel_mm,
                          top_points=top_points, top_spread=top_spread, calibration_relative=options.calibration_relative,
                          calibration_mm=options.calibration_mm, coverage=options.coverage_factor,
                          extrapolated=extrapolated)
    end = time.perf_counter()
    timings = {"decode": decode_ms, "points": (t_points - start) * 1000.0 - decode_ms,
               "box": (t_box - t_points) * 1000.0, "volume": (t_volume - t_box) * 1000.0,
               "total": (end - start) * 1000.0}
    return Measurement(points, box, pca, volume, unc, timings, details)


def _closed_by_footprint(points: np.ndarray, field_) -> np.ndarray:
    """A top view closed by its footprint on the belt (z = 0): the object the seed's
    PCA box, eq. (4)-(9), is meant for (its cloud is closed by two cameras)."""
    xy = field_.footprint_centres()
    bottom = np.column_stack([xy, np.zeros(len(xy))])
    return np.concatenate([points, bottom.astype(points.dtype)])


def _outline_growth(points: np.ndarray, area: float, pixel_mm: float, options: MeasureOptions) -> float:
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


def _beyond_projector(points: np.ndarray, projector, margin: float = 2.0) -> str:
    """Edges of the projector's image that object points (n, 3) reach within
    ``margin`` px: there the object leaves the lit field and is cut."""
    from .geometry import project

    R = np.asarray(projector.R, float)
    px = project(projector, points.astype(np.float64) @ R.T + np.asarray(projector.t, float))
    width, height = projector.size
    names = (("left", px[:, 0].min() < margin), ("right", px[:, 0].max() > width - 1 - margin),
             ("top", px[:, 1].min() < margin), ("bottom", px[:, 1].max() > height - 1 - margin))
    return ", ".join(n for n, hit in names if hit)


def _outline_mask(points: np.ndarray, field_, footprint: np.ndarray | None = None) -> np.ndarray:
    """Mask (n,) of the points in the outline cells of ``footprint`` (bool (ny, nx) on
    ``field_``'s grid, default its own) and their neighbours: a superset of the convex-
    hull vertices of the points of that footprint, a few percent of them."""
    footprint = field_.footprint if footprint is None else footprint
    inner = interior(footprint, 5).reshape(-1)
    return ~inner[flat_cells(points, field_.origin, field_.cell, footprint.shape)]


def _outline_points(points: np.ndarray, field_) -> np.ndarray:
    return points[_outline_mask(points, field_)]


def _grown_outline(outline: np.ndarray, points: np.ndarray, owner: np.ndarray, areas: np.ndarray,
                   clouds: list[CameraPoints], pixel_mm: float, options: MeasureOptions,
                   single_area: float, field_) -> tuple[list[np.ndarray], float]:
    """The fused footprint outline, every camera's hull grown by its own δ.

    Each camera's samples and straddle band give an unbiased footprint area (see
    :func:`_outline_growth`; with one camera ``single_area``, the height field's,
    which also covers what a handle hides; with several, :func:`_camera_area`), hence
    its own δ; the union of the hulls, each grown by its δ (Minkowski sum with a
    32-gon), is the outline of the fused cloud. ``outline``: the points of the fused
    footprint's outline (:func:`_outline_points`); with several cameras each hull is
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
            seen = occupied_cells(own_points, field_.origin, field_.cell, field_.footprint.shape)
            mine = own_points[_outline_mask(own_points, field_, seen)]
        if len(mine) < 3:
            continue
        hull = cv2.convexHull(np.ascontiguousarray(mine[:, :2], dtype=np.float32).reshape(-1, 1, 2))
        if len(clouds) == 1:
            area = single_area + cloud.edge_area
        else:
            area = _camera_area(field_, own_points, own_areas, hull) + cloud.edge_area
        delta = _outline_growth(mine, area, cloud.pixel_mm or pixel_mm, options)
        hull = hull.reshape(-1, 2).astype(np.float64)
        parts.append((hull[:, None, :] + delta * circle[None]).reshape(-1, 2))
        deltas.append(delta)
    return parts, float(np.mean(deltas))


def _per_dimension(doubt: np.ndarray, flank_box: Box, box: Box) -> tuple[float, float]:
    """Side uncertainties (4,) mm (+L, −L, +W, −W of ``flank_box``) as the length's and
    the width's of ``box`` (in quadrature; :func:`extend_box` may have turned it)."""
    along = float(np.hypot(doubt[0], doubt[1])), float(np.hypot(doubt[2], doubt[3]))
    swapped = abs(float(box.axes[0] @ flank_box.axes[0])) < 0.5
    return (along[1], along[0]) if swapped else along


def _camera_area(field_, mine: np.ndarray, mine_areas: np.ndarray, hull: np.ndarray,
                 border_cells: int = 2) -> float:
    """One camera's unbiased footprint area, mm², for the growth of its outline ``hull``
    (m, 1, 2) mm: the fused footprint's inner cells within that hull (less
    ``border_cells``) count whole, whether this camera saw them or not (its handle's
    shadow, which the others saw); elsewhere its own samples ``mine`` (n, 3) count with
    their pixel areas ``mine_areas`` (n,) mm². A cell half seen by it is no loss (partly
    seen cells along a shadow's sides, counted by their samples, cost a handle box 1 mm)."""
    ny, nx = field_.footprint.shape
    inside = np.zeros((ny, nx), np.uint8)
    cells = ((hull.reshape(-1, 2) - field_.origin) / field_.cell).round().astype(np.int32)
    cv2.fillConvexPoly(inside, cells, 1)
    inside = interior(inside, 2 * border_cells + 1)
    whole = (inside & interior(field_.footprint)).reshape(-1)
    flat = flat_cells(mine, field_.origin, field_.cell, (ny, nx))
    outside = (flat < 0) | ~whole[flat]
    return float(np.count_nonzero(whole)) * field_.cell ** 2 + float(mine_areas[outside].sum())


def _fused_box(box: Box, outlines: list[np.ndarray], agree_mm: float = 3.0) -> Box:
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


def _outline_share(flanks, box) -> float:
    """Fraction of ``box``'s outline along which ``flanks`` (any with ``along`` (lo, hi)
    mm: flank circles, silhouette flanks) run."""
    span = sum(f.along[1] - f.along[0] for f in flanks)
    return min(1.0, span / (2.0 * (box.length + box.width)))


def _outline_height(field_) -> float:
    """Mean height of the footprint's outline cells, mm."""
    outline = field_.footprint & ~interior(field_.footprint)
    return float(field_.height[outline].mean()) if outline.any() else 0.0


def _height_beside_hidden(field_, disc) -> float:
    """Median height of the footprint cells bordering the part of a round footprint
    ``disc`` that no camera saw (behind a bottle's neck, its far shoulder), mm: what
    the hidden part most likely continues at."""
    ny, nx = field_.height.shape
    cx = field_.origin[0] + (np.arange(nx) + 0.5) * field_.cell
    cy = field_.origin[1] + (np.arange(ny) + 0.5) * field_.cell
    inside = np.hypot(cx[None, :] - disc.center[0], cy[:, None] - disc.center[1]) <= disc.radius
    level = border_quantile(field_.height, inside & ~field_.footprint, field_.footprint, 50.0)
    return _outline_height(field_) if level is None else level


def _robust_top(field_, noise_mm: float) -> tuple[float, float]:
    """Highest point of the object above the belt, mm: the maximum of the height field
    after a sigma filter — each cell is replaced by the mean of the cells of its 5x5
    neighbourhood within ``τ = max(0.25, 4·noise)`` mm of it, and counts only with at
    least 5 such cells and more than 3 mm inside the outline. A flat top is averaged over 25 cells (its maximum is not biased
    up by the noise), a lone spike has no support, and the crest of a thin handle keeps
    its neighbours along it. Returns ``(top, spread)``: spread is how far the top
    stands above the median of the cells within 0.5 mm below it (surface artefacts such
    as albedo edges; it enters the height's uncertainty)."""
    h = field_.height
    fp = field_.footprint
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
                      iterations=max(1, int(round(3.0 / field_.cell))),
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


def _delaunay(points: np.ndarray, view_points: np.ndarray, field_, options: MeasureOptions
              ) -> tuple[float, dict]:
    """Seed's Delaunay volume; over a belt the cloud is closed by the footprint at z = 0."""
    idx = thin_points(points, options.delaunay_max_points)
    pts = points[idx].astype(np.float64)
    normals = quadric_normals(pts, options.normal_neighbours, view_points[idx])
    if field_ is not None:
        bottom = _closed_by_footprint(points[:0], field_).astype(np.float64)
        sub = thin_points(bottom, max(1, options.delaunay_max_points // 4))
        pts = np.concatenate([pts, bottom[sub]])
        normals = np.concatenate([normals, np.tile([0.0, 0.0, -1.0], (len(sub), 1))])
    result = delaunay_volume(pts, normals)
    return result.volume, {"delaunay_points": len(pts), "tetrahedra": result.tetrahedra,
                           "peripheral_removed": result.removed, "hull_volume": result.hull_volume}


def _refine_by_icp(clouds: list[CameraPoints], options: MeasureOptions) -> list[CameraPoints]:
    """Align every further camera's cloud to the first by point-to-plane ICP (Open3D)."""
    import open3d as o3d

    def cloud(points):
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points.astype(np.float64)))
        pc = pc.voxel_down_sample(1.0)
        pc.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(12))
        return pc

    target = cloud(clouds[0].points)
    out = [clouds[0]]
    for c in clouds[1:]:
        if len(c.points) < MIN_OBJECT_POINTS or len(clouds[0].points) < MIN_OBJECT_POINTS:
            out.append(c)
            continue
        reg = o3d.pipelines.registration.registration_icp(
            cloud(c.points), target, options.icp_max_distance, np.eye(4),
            o3d.pipelines.registration.TransformationEstimationPointToPlane())
        T = np.asarray(reg.transformation)
        moved = (c.points.astype(np.float64) @ T[:3, :3].T + T[:3, 3]).astype(np.float32)
        out.append(replace(c, points=moved, centre=T[:3, :3] @ c.centre + T[:3, 3]))
    return out
