"""Capture in memory → decoded coordinates / measurement (the pure pipeline).

:func:`measure_capture` runs five stages, each a function below with its own inputs
and outputs:

1. :func:`camera_clouds` — every camera's fringes decoded and triangulated (world mm);
2. :func:`object_points` — the cameras' points fused, the object alone kept;
3. :func:`belt_sides` (over a belt: the footprint's outline, the flanks below it, the
   glare beside it) or :func:`closed_box` (a closed cloud) — the circumscribed box;
4. :func:`object_volume` — the object's own volume;
5. :func:`side_uncertainty` — the expanded uncertainty of the box's sides.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..capture import Capture
from ..errors import PackscanError
from .box import Box, Disc, min_volume_box, outline_disc, pca_box, upright_box
from .decode import decode_camera
from .flanks import (
    belt_bounded_reach,
    curved_side_extents,
    extend_box,
    flank_circles,
    lying_cylinder_circles,
    resting_sides,
    silhouette_reach,
)
from .geometry import undistort_lut
from .glare import glare_reach_per_axis
from .options import MeasureOptions, check_options
from .outline import (
    beyond_projector,
    closed_by_footprint,
    fused_box,
    grown_outline,
    height_beside_hidden,
    outline_height,
    outline_points,
    outline_share,
    robust_top,
)
from .points import CameraPoints, camera_points
from .segment import largest_object
from .uncertainty import Uncertainty, box_uncertainty
from .volume import (
    HeightField,
    delaunay_volume,
    flank_correction,
    gap_correction,
    glare_volume,
    height_field,
    heightfield_volume,
    quadric_normals,
    silhouette_correction,
    thin_points,
)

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
        axes = decode_camera(images, capture.patterns, capture.projector.size, options,
                             capture.projector.gamma)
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
    where = _check_measurable(capture, options)
    start = time.perf_counter()
    clouds = camera_clouds(capture, options)
    obj = object_points(capture, clouds, options, where)
    t_points = time.perf_counter()
    sides = belt_sides(capture, obj, clouds, options, where) if capture.belt else closed_box(obj)
    t_box = time.perf_counter()
    volume, details = object_volume(capture, obj, sides, clouds, options, where)
    t_volume = time.perf_counter()
    unc = side_uncertainty(capture, obj, sides, options)
    end = time.perf_counter()
    decode_ms = sum(c.decode_ms for c in clouds)
    timings = {"decode": decode_ms, "points": (t_points - start) * 1000.0 - decode_ms,
               "box": (t_box - t_points) * 1000.0, "volume": (t_volume - t_box) * 1000.0,
               "total": (end - start) * 1000.0}
    return Measurement(obj.points, sides.box, sides.pca, volume, unc, timings, details)


def _check_measurable(capture: Capture, options: MeasureOptions) -> str:
    """The capture file's name for errors; raises where ``capture`` cannot be measured
    with ``options``."""
    check_options(options)
    where = _where(capture)
    if not capture.calibrated or not capture.projector.calibrated:
        raise PackscanError(f"{where}: calibrated: false: K, R and t are missing, so the capture "
                            f"can be decoded but not measured")
    if options.height_model == "reference_plane" and not capture.belt:
        raise PackscanError(f"{where}: belt: false: the reference-plane model needs the belt plane")
    return where


# ---------------------------------------------------------------- 1. points per camera
def camera_clouds(capture: Capture, options: MeasureOptions) -> list[CameraPoints]:
    """Stage 1: every camera's decoded, triangulated points (world mm), in the order of
    ``capture.cameras``; with ``options.icp`` the further cameras aligned to the first."""
    lut = undistort_lut(capture.projector)
    clouds = [camera_points(_images_of(capture, cam.name), capture.patterns, cam, capture.projector,
                            capture.belt, lut, options)
              for cam in capture.cameras]
    if options.icp and len(clouds) > 1:
        clouds = _refine_by_icp(clouds, options)
    return clouds


# ---------------------------------------------------------------- 2. the object's points
@dataclass
class ObjectPoints:
    """Stage 2's output: the object's points fused over the cameras.

    ``points`` (n, 3) float32 world mm; ``owner`` (n,) int32 the index of the camera
    that saw each; ``areas`` (n,) mm² each sample's pixel footprint on the surface;
    ``noise_mm`` and ``pixel_mm`` the cameras' depth noise and pixel footprint, weighted
    by their point counts.
    """

    points: np.ndarray
    owner: np.ndarray
    areas: np.ndarray
    noise_mm: float
    pixel_mm: float


def object_points(capture: Capture, clouds: list[CameraPoints], options: MeasureOptions,
                  where: str) -> ObjectPoints:
    """Stage 2: the cameras' points together; over a belt only the largest connected
    object. Raises :class:`NoObjectError` with too few points, and a one-line error when
    the object runs out of every camera's image."""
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
    weights = np.array([len(c.points) for c in clouds], float)
    noise = float(np.average([c.noise_mm for c in clouds], weights=weights + 1e-9))
    pixel_mm = float(np.average([c.pixel_mm for c in clouds], weights=weights + 1e-9))
    return ObjectPoints(points, owner, areas, noise, pixel_mm)


# ---------------------------------------------------------------- 3. the box
@dataclass
class Sides:
    """Stage 3's output: the circumscribed box and what set its sides.

    ``box`` the minimal circumscribed cuboid; ``pca`` the seed's Hotelling box;
    ``extrapolated`` (length, width) mm, the uncertainty of sides set by extrapolation
    (a rim refitted, a flank continued, glare beside the box); ``top_spread`` mm, how
    far the top stands above its neighbourhood. Over a belt also what the volume's
    corrections need: the ``footprint`` (:class:`Footprint`); ``flank_box`` the box
    before flanks moved its sides; ``disc`` a round footprint's circle; ``circles`` the
    flank circles whose hollows and bands count; ``resting`` (4,) bool which sides
    (+L, −L, +W, −W of ``flank_box``) rest on the belt; ``seen_flanks`` the flanks seen
    down to their silhouette; ``flank_reach`` (4,) mm how far each side moved out.
    """

    box: Box
    pca: Box
    extrapolated: tuple[float, float] = (0.0, 0.0)
    top_spread: float = 0.0
    footprint: "Footprint | None" = None
    flank_box: Box | None = None
    disc: Disc | None = None
    circles: list = field(default_factory=list)
    resting: np.ndarray = field(default_factory=lambda: np.zeros(4, bool))
    seen_flanks: list = field(default_factory=list)
    flank_reach: np.ndarray | None = None


@dataclass
class Footprint:
    """The top view over the belt: the object's ``field`` (:class:`~.volume.HeightField`),
    its sampled ``area`` mm², the straddle band's ``edge_area`` mm² (the least over the
    cameras: another camera's samples may fill one camera's band), the ``top`` and its
    ``top_spread`` mm, the saturated pixels ``glare`` (m, 3) and the belt seen ``belt_xy``
    (k, 2) world mm, the ``outline`` points (j, 3) along its edge."""

    field: HeightField
    area: float
    edge_area: float
    top: float
    top_spread: float
    glare: np.ndarray
    belt_xy: np.ndarray
    outline: np.ndarray


def closed_box(obj: ObjectPoints) -> Sides:
    """Stage 3 without a belt: the minimal-volume box of a closed cloud, and the seed's."""
    return Sides(min_volume_box(obj.points), pca_box(obj.points))


def belt_sides(capture: Capture, obj: ObjectPoints, clouds: list[CameraPoints],
               options: MeasureOptions, where: str) -> Sides:
    """Stage 3 over a belt: the upright box of the footprint's grown outline
    (:func:`footprint`), its sides set by a round rim (:func:`round_sides`) or moved out
    over flanks the top view misses (:func:`flank_sides`), and the doubt of glare beside
    it (:func:`with_glare_doubt`). Raises a one-line error when the object leaves the
    projected field or glare may hide more of it than ``options.max_glare_reach``."""
    fp = footprint(capture, obj, clouds, options, where)
    grown, _ = grown_outline(fp.outline, obj.points, obj.owner, obj.areas, clouds, obj.pixel_mm,
                             options, fp.area, fp.field)
    box = fused_box(upright_box(np.concatenate(grown), fp.top), grown)
    disc = outline_disc(fp.outline, np.stack([c.centre[:2] for c in clouds]))
    thin = max(1, len(obj.points) // 20_000)   # enough samples per side segment, and for the seed's box
    if disc is not None:   # round: the disc's square, whatever the cameras missed of the rim
        sides = round_sides(box, disc, fp, len(clouds))
    else:
        sides = flank_sides(box, obj.points, thin, fp)
    sides = with_glare_doubt(sides, fp, options, where)
    sides.pca = pca_box(closed_by_footprint(obj.points[::thin], fp.field))   # the seed's box beside it
    return sides


def footprint(capture: Capture, obj: ObjectPoints, clouds: list[CameraPoints], options: MeasureOptions,
              where: str) -> Footprint:
    """The object's top view over the belt (:class:`Footprint`); raises a one-line
    error where its outline reaches the edge of the projected field."""
    belt_xy = np.concatenate([c.belt_xy for c in clouds])
    glare = np.concatenate([c.glare for c in clouds])
    field_ = height_field(obj.points, options.heightfield_cell, areas=obj.areas, groups=obj.owner,
                          belt_xy=belt_xy)
    top, top_spread = robust_top(field_, obj.noise_mm)
    edge_area = min(c.edge_area for c in clouds if len(c.points)) if len(clouds) > 1 else clouds[0].edge_area
    outline = outline_points(obj.points, field_)
    beyond = beyond_projector(outline, capture.projector)
    if beyond:
        raise PackscanError(f"{where}: projector: the object extends beyond the projected "
                            f"field ({beyond} edge): it cannot be measured whole")
    return Footprint(field_, field_.area(), edge_area, top, top_spread, glare, belt_xy, outline)


def round_sides(box: Box, disc: Disc, fp: Footprint, cameras: int) -> Sides:
    """A round footprint's box: the square of its ``disc``, whatever the cameras missed
    of the rim. With one camera and the whole rim sampled, the disc's radius is the one
    of the sampled area (unbiased; the hull of a rim's samples lies outside it by their
    noise); a rim seen in part keeps its fit, whose spread is the sides' doubt."""
    if cameras == 1 and disc.arc_deg >= 360.0:
        disc = replace(disc, radius=float(np.sqrt((fp.area + fp.edge_area) / np.pi)), spread=0.0)
    side = 2.0 * disc.radius
    box = Box(side, side, fp.top, np.array([*disc.center, fp.top / 2.0]), box.axes)
    return Sides(box, box, extrapolated=(disc.spread, disc.spread), top_spread=fp.top_spread,
                 footprint=fp, flank_box=box, disc=disc)


def flank_sides(box: Box, points: np.ndarray, thin: int, fp: Footprint) -> Sides:
    """The box moved out over flanks the top view does not see to their foot.

    Each side's flank circles (:func:`~.flanks.flank_circles`; one circle across a lying
    cylinder's both flanks) set how far it reaches, bounded by the belt seen beside it;
    where a flank seen down to its silhouette (:func:`~.flanks.silhouette_reach`)
    outreaches the circles' by more than ``OUTREACH_MM``, its seam sets the side. The
    sides' doubts become the length's and width's extrapolation uncertainty."""
    circles = flank_circles(points[::thin], box)
    resting = resting_sides(circles, box)   # decided once: bounds, hollows, straddle band
    circles, tangent = lying_cylinder_circles(points[::thin], box, circles, resting)
    exact = np.isfinite(tangent)   # one lying cylinder's circle: its tangents stand
    reach, doubt, settled = belt_bounded_reach(
        np.where(exact, tangent, curved_side_extents(circles)), circles, box, fp.belt_xy, resting)
    # on 4x the circles' samples: a steep far flank shows in few pixels
    seen_to, seen_doubt, seen_flanks = silhouette_reach(
        points[::max(1, thin // 4)], box, settled, fp.belt_xy[::max(1, len(fp.belt_xy) // 20_000)])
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
    moved = extend_box(box, reach)
    return Sides(moved, moved, extrapolated=_per_dimension(doubt, box, moved),
                 top_spread=fp.top_spread, footprint=fp, flank_box=box, circles=circles,
                 resting=resting, seen_flanks=seen_flanks, flank_reach=reach)


def with_glare_doubt(sides: Sides, fp: Footprint, options: MeasureOptions, where: str) -> Sides:
    """``sides`` with the doubt of saturated pixels beside the box: where the surface may
    go on under the glare, anywhere up to that far, the side's uncertainty grows by that
    reach over √3 (uniform). Refused (one-line error) beyond ``options.max_glare_reach``."""
    beyond = glare_reach_per_axis(fp.glare, sides.box, fp.belt_xy)
    glare_beyond = float(beyond.max())
    if glare_beyond > options.max_glare_reach:
        raise PackscanError(f"{where}: cameras: the object runs into saturated pixels that may "
                            f"hide {glare_beyond:.1f} mm more of it (at most {options.max_glare_reach:g} "
                            f"mm): lower the exposure or the projector's brightness")
    sides.extrapolated = tuple(float(np.hypot(e, b / np.sqrt(3.0)))
                               for e, b in zip(sides.extrapolated, beyond))
    return sides


# ---------------------------------------------------------------- 4. the volume
def object_volume(capture: Capture, obj: ObjectPoints, sides: Sides, clouds: list[CameraPoints],
                  options: MeasureOptions, where: str) -> tuple[float, dict]:
    """Stage 4: the object's own volume, mm³, and the measurement's ``details``: over a
    belt by default the height field's (:func:`heightfield_object_volume`), else the
    seed's Delaunay volume of the closed cloud (:func:`_delaunay`)."""
    method = options.volume_method
    if method == "auto":
        method = "heightfield" if capture.belt else "delaunay"
    details = {"noise_mm": obj.noise_mm, "pixel_mm": obj.pixel_mm, "volume_method": method,
               "cameras": {c.name: len(c.points) for c in clouds}}
    if method == "heightfield":
        if sides.footprint is None:
            raise PackscanError(f"{where}: belt: false: a height-field volume needs the belt plane")
        return heightfield_object_volume(sides, len(clouds), options), details
    centres = np.stack([c.centre for c in clouds])
    field_ = sides.footprint.field if sides.footprint is not None else None
    volume, info = _delaunay(obj.points, centres[obj.owner], field_, options)
    details.update(info)
    return volume, details


def heightfield_object_volume(sides: Sides, cameras: int, options: MeasureOptions) -> float:
    """The height field's volume, mm³, with what the top view misses: the surface under
    glare, the gap under a handle, with one camera the straddle band along the outline
    (less where flanks resting on the belt or seen to their silhouette set it), the
    part of a round footprint no camera saw, and the hollows and outer bands of flanks."""
    fp = sides.footprint
    field_ = fp.field
    volume = heightfield_volume(field_) + glare_volume(field_, fp.glare, fp.belt_xy) + gap_correction(field_)
    seen_area = fp.area
    if cameras == 1:
        # the straddle band, less its part beside flanks resting on the belt (the circles')
        # and beside the silhouette's flanks (their profiles replace the outline there)
        edge_share = 1.0 - outline_share([c for c in sides.circles if sides.resting[c.side]]
                                         + sides.seen_flanks, sides.flank_box) if options.flank_volume else 1.0
        volume += edge_share * fp.edge_area * outline_height(field_)
        seen_area += fp.edge_area
    # several cameras: the outline cells' coverage is the best camera's, whose samples
    # reach into the others' straddle bands
    if sides.disc is not None:   # the part of the disc no camera saw
        volume += max(0.0, sides.disc.area - seen_area) * height_beside_hidden(field_, sides.disc)
    if options.flank_volume:
        volume += (flank_correction(field_, sides.flank_box, sides.circles, sides.resting,
                                    side_reach=sides.flank_reach)
                   + silhouette_correction(field_, sides.flank_box, sides.seen_flanks))
    return volume


# ---------------------------------------------------------------- 5. the uncertainty
def side_uncertainty(capture: Capture, obj: ObjectPoints, sides: Sides,
                     options: MeasureOptions) -> Uncertainty:
    """Stage 5: the expanded uncertainty (``options.coverage_factor``) of the box's sides
    from the depth noise, the pixel footprint, the points on the top, the calibration
    and the extrapolated sides (:func:`~.uncertainty.box_uncertainty`)."""
    box, noise = sides.box, obj.noise_mm
    top_points = (int(np.count_nonzero(obj.points[:, 2] > box.height - 3 * max(noise, 0.05)))
                  if capture.belt else len(obj.points))
    return box_uncertainty(box.length, box.width, box.height, noise_mm=noise, pixel_mm=obj.pixel_mm,
                           top_points=top_points, top_spread=sides.top_spread,
                           calibration_relative=options.calibration_relative,
                           calibration_mm=options.calibration_mm, coverage=options.coverage_factor,
                           extrapolated=sides.extrapolated)


def _per_dimension(doubt: np.ndarray, flank_box: Box, box: Box) -> tuple[float, float]:
    """Side uncertainties (4,) mm (+L, −L, +W, −W of ``flank_box``) as the length's and
    the width's of ``box`` (in quadrature; :func:`extend_box` may have turned it)."""
    along = float(np.hypot(doubt[0], doubt[1])), float(np.hypot(doubt[2], doubt[3]))
    swapped = abs(float(box.axes[0] @ flank_box.axes[0])) < 0.5
    return (along[1], along[0]) if swapped else along


def _delaunay(points: np.ndarray, view_points: np.ndarray, field_, options: MeasureOptions
              ) -> tuple[float, dict]:
    """Seed's Delaunay volume; over a belt the cloud is closed by the footprint at z = 0."""
    idx = thin_points(points, options.delaunay_max_points)
    pts = points[idx].astype(np.float64)
    normals = quadric_normals(pts, options.normal_neighbours, view_points[idx])
    if field_ is not None:
        bottom = closed_by_footprint(points[:0], field_).astype(np.float64)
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
