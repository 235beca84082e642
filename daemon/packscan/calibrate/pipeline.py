"""Capture folders in memory → target observations → a :class:`Calibration`.

Pure apart from OpenCV: captures in, figures and the calibration out. Pose captures
must code both projector axes (e.g. :func:`~packscan.calibrate.sequence.calibration_sequence`)
and hold a white and a black frame; the belt capture needs at least ``u``.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from datetime import datetime, timezone

import cv2
import numpy as np

from ..capture import Camera, Capture, Projector
from ..capture.patterns import group_patterns
from ..errors import PackscanError
from ..measure.decode import decode_camera
from ..measure.geometry import camera_rays, normalised_map, triangulate_plane, triangulate_uv, undistort_lut
from ..measure.options import MeasureOptions
from .calibration import Calibration
from .features import board_mask, projector_points
from .solve import DevicesSolution, PoseObservation, belt_frame, calibrate_devices, fit_belt_plane
from .target import CircleGridTarget, detect_target, dot_radius_px, lit_mask, perspective_bias

BELT_STEP_PX = 3  # belt pixels used for the plane fit: every 3rd row and column


@dataclass(frozen=True)
class CalibrationSettings:
    min_poses: int = 6
    travel_axis: str = "projector_u"
    fix_k3: bool = True
    bias_iterations: int = 1  # perspective-bias corrections of the dot centres


@dataclass
class CalibrationRun:
    """The calibration and what the report shows: ``belt_points`` (n, 3) world mm of
    the belt points used (z is the residual), ``observations`` per pose."""

    calibration: Calibration
    solution: DevicesSolution
    observations: list[PoseObservation]
    belt_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


def _where(capture: Capture, fallback: str) -> str:
    return str(capture.root) if capture.root is not None else fallback


def _flats(capture: Capture, where: str) -> tuple[int, int]:
    _, _, flats = group_patterns(capture.patterns)
    if "white" not in flats or "black" not in flats:
        raise PackscanError(f"{where}: patterns: a calibration pose needs a white and a black frame")
    return flats["white"], flats["black"]


def observe_pose(capture: Capture, target: CircleGridTarget, name: str,
                 options: MeasureOptions | None = None) -> PoseObservation:
    """Find the target in every camera of one pose capture and the projector
    coordinates of its features (from the first camera that found it)."""
    where = _where(capture, name)
    white_i, black_i = _flats(capture, where)
    options = options or MeasureOptions(mixed_pixel_ratio=0.0)
    obs = PoseObservation(name, target.object_points(), {})
    for cam in capture.cameras:
        images = capture.images.get(cam.name)
        if images is None:
            raise PackscanError(f"{where}: cameras: {cam.name}: images not loaded")
        white, black = images[white_i], images[black_i]
        centres = detect_target(white, target, lit_mask(white, black))
        if centres is None:
            continue
        obs.cameras[cam.name] = centres
        if obs.projector is None:
            axes = decode_camera(images, capture.patterns, capture.projector.size, options)
            if "u" not in axes or "v" not in axes:
                raise PackscanError(f"{where}: patterns: a calibration pose must code both projector "
                                    f"axes u and v (has {', '.join(axes)})")
            board = board_mask(centres, obs.object_points, target.board_extent(), white.shape)
            obs.projector, obs.projector_ok, obs.projector_fits = projector_points(
                axes["u"].s, axes["v"].s, centres, dot_radius_px(centres, target), board)
            obs.projector_camera = cam.name
    return obs


def debias(observations: list[PoseObservation], solution: DevicesSolution,
           target: CircleGridTarget) -> list[PoseObservation]:
    """Observations with every camera's dot centres corrected for the perspective bias
    of their centroids (:func:`~packscan.calibrate.target.perspective_bias`, from the
    board pose and the intrinsics of ``solution``), and the projector coordinates
    re-evaluated at the corrected centres of the camera that gave them."""
    intrinsics = {c.name: c.intrinsics for c in solution.cameras}
    out = []
    for ob in observations:
        cams = {}
        for name, centres in ob.cameras.items():
            intr = intrinsics[name]
            ok, rvec, tvec = cv2.solvePnP(ob.object_points.astype(np.float64), centres.astype(np.float64),
                                          intr.K, intr.dist, flags=cv2.SOLVEPNP_ITERATIVE)
            cams[name] = centres - perspective_bias(target, rvec, tvec, intr.K, intr.dist) if ok else centres
        projector = ob.projector
        if ob.projector_fits is not None and ob.projector_camera in cams:
            projector = ob.projector_fits.at(cams[ob.projector_camera])
        out.append(replace(ob, cameras=cams, projector=projector))
    return out


def check_consistent(captures: list[Capture], names: list[str]) -> None:
    """Every capture has the same projector size and the same cameras with the same
    sizes as the first; else a one-line error naming the odd one."""
    first = captures[0]
    ref = {c.name: tuple(c.size) for c in first.cameras}
    for cap, name in zip(captures[1:], names[1:]):
        if tuple(cap.projector.size) != tuple(first.projector.size):
            raise PackscanError(f"{name}: projector.size {list(cap.projector.size)} differs from "
                                f"{names[0]}'s {list(first.projector.size)}")
        cams = {c.name: tuple(c.size) for c in cap.cameras}
        if set(cams) != set(ref):
            raise PackscanError(f"{name}: cameras {sorted(cams)} differ from {names[0]}'s {sorted(ref)}")
        for cam, size in cams.items():
            if size != ref[cam]:
                raise PackscanError(f"{name}: camera {cam}: size {list(size)} differs from "
                                    f"{names[0]}'s {list(ref[cam])}")


def _devices_in_projector_frame(solution: DevicesSolution, projector: Projector,
                                cameras: list[Camera]) -> tuple[Projector, list[Camera]]:
    p = solution.projector.intrinsics
    proj = Projector(size=p.size, K=p.K, dist=p.dist, R=np.eye(3), t=np.zeros(3),
                     gamma=projector.gamma)
    cams = []
    for cam, sol in zip(cameras, solution.cameras):
        cams.append(Camera(size=sol.intrinsics.size, K=sol.intrinsics.K, dist=sol.intrinsics.dist,
                           R=sol.R, t=sol.t, name=cam.name))
    return proj, cams


def belt_points(capture: Capture, projector: Projector, cameras: list[Camera],
                options: MeasureOptions | None = None, step: int = BELT_STEP_PX) -> np.ndarray:
    """Triangulated points (n, 3) mm of an empty-belt capture, in the frame the devices'
    poses are given in, from every ``step``-th pixel of every camera."""
    options = options or MeasureOptions()
    lut = undistort_lut(projector)
    out = []
    for cam in cameras:
        images = capture.images[cam.name][:, ::step, ::step]
        axes = decode_camera(images, capture.patterns, capture.projector.size, options)
        if "u" not in axes:
            raise PackscanError(f"{_where(capture, 'belt')}: patterns: the belt capture must code "
                                f"the projector axis u")
        valid = axes["u"].valid & (axes["v"].valid if "v" in axes else True)
        yy, xx = np.nonzero(valid)
        origin, dirs = camera_rays(cam, normalised_map(cam), (xx * step).astype(np.int32),
                                   (yy * step).astype(np.int32))
        if "v" in axes:
            _, pts = triangulate_uv(origin, dirs, axes["u"].s[yy, xx], axes["v"].s[yy, xx], projector, lut)
        else:
            _, pts = triangulate_plane(origin, dirs, axes["u"].s[yy, xx], "u", projector, lut)
        out.append(pts.astype(np.float64))
    return np.concatenate(out) if out else np.zeros((0, 3))


def calibrate_captures(poses: list[Capture], belt: Capture, target: CircleGridTarget,
                       settings: CalibrationSettings | None = None,
                       pose_names: list[str] | None = None, belt_name: str = "belt",
                       now: datetime | None = None) -> CalibrationRun:
    """The whole calibration from pose captures and an empty-belt capture.

    One-line :class:`PackscanError` for too few poses, a target not found, captures of
    inconsistent sizes, or a belt that cannot be fitted."""
    settings = settings or CalibrationSettings()
    names = pose_names or [f"pose{i}" for i in range(len(poses))]
    if len(poses) < settings.min_poses:
        raise PackscanError(f"calibrate: {len(poses)} target poses given, at least "
                            f"{settings.min_poses} are needed")
    check_consistent(poses + [belt], names + [belt_name])
    observations = []
    for cap, name in zip(poses, names):
        obs = observe_pose(cap, target, name)
        if not obs.cameras:
            raise PackscanError(f"{name}: target not found (a {target.cols} x {target.rows} "
                                f"asymmetric circle grid) in any camera")
        observations.append(obs)
    first = poses[0]
    sizes = {c.name: tuple(c.size) for c in first.cameras}
    solution = calibrate_devices(observations, sizes, tuple(first.projector.size),
                                 settings.min_poses, settings.fix_k3)
    for _ in range(settings.bias_iterations):
        observations = debias(observations, solution, target)
        solution = calibrate_devices(observations, sizes, tuple(first.projector.size),
                                     settings.min_poses, settings.fix_k3)
    proj_p, cams_p = _devices_in_projector_frame(solution, first.projector, first.cameras)
    pts_p = belt_points(belt, proj_p, cams_p)
    plane = fit_belt_plane(pts_p)
    R_p, t_p = belt_frame(plane, settings.travel_axis)
    # world -> projector: X_p = R_p X_w + t_p; camera: X_c = R_c' X_p + t_c'
    R_wp, t_wp = R_p.T, -R_p.T @ t_p  # projector -> world
    projector = Projector(size=proj_p.size, K=proj_p.K, dist=proj_p.dist, R=R_p, t=t_p,
                          gamma=first.projector.gamma)
    cameras = [Camera(size=c.size, K=c.K, dist=c.dist, R=c.R @ R_p, t=c.R @ t_p + c.t, name=c.name)
               for c in cams_p]
    world_pts = pts_p[plane.inliers] @ R_wp.T + t_wp
    rms = {s.name: s.rms_px for s in solution.cameras}
    rms["projector"] = solution.projector.rms_px
    pose_rows = []
    for obs in observations:
        row = {"name": obs.name, "cameras": sorted(obs.cameras),
               "features": int(np.count_nonzero(obs.projector_ok)) if obs.projector_ok is not None else 0,
               "rms_px": {}}
        for sol in solution.cameras + [solution.projector]:
            if obs.name in sol.pose_rms_px:
                row["rms_px"][sol.name] = round(sol.pose_rms_px[obs.name], 4)
        pose_rows.append(row)
    created = (now or datetime.now(timezone.utc)).isoformat(timespec="seconds")
    calibration = Calibration(
        projector, cameras, created=created, rms_px={k: round(v, 4) for k, v in rms.items()},
        stereo_rms_px={k: round(v, 4) for k, v in solution.stereo_rms_px.items()},
        belt={"rms_mm": round(plane.rms_mm, 4), "points": int(np.count_nonzero(plane.inliers)),
              "travel_axis": settings.travel_axis, "source": belt_name},
        poses=pose_rows, target=target.to_dict())
    return CalibrationRun(calibration, solution, observations, world_pts)
