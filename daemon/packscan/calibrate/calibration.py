"""The calibration file ``packscan-calibration/1``: reading, checking, writing.

A JSON document (written atomically: a temporary file in the same folder, renamed)::

    {"format": "packscan-calibration/1",
     "created": "2026-12-12T14:50:00+00:00",          # UTC, ISO 8601
     "projector": {"size": [w, h], "K": [[..]], "dist": [k1, k2, p1, p2, k3],
                   "R": [[..]], "t": [..], "gamma": 1.0},
     "cameras": [{"name": "cam0", "size": [w, h], "K": .., "dist": .., "R": .., "t": ..}],
     "rms_px": {"cam0": 0.05, "projector": 0.04},     # RMS reprojection errors
     "stereo_rms_px": {"cam0": 0.05},                 # of each camera–projector pair
     "belt": {"rms_mm": 0.02, "points": 51234, "travel_axis": "projector_u"},
     "poses": [{"name": "pose0", "rms_px": {"cam0": .., "projector": ..}}],
     "target": {"kind": "circle_grid", ...}, "limits": {...}}

Devices follow the capture contract (``contracts/capture-format.md``): world = belt
frame, ``X_dev = R · X_world + t``, OpenCV intrinsics. :func:`read_calibration` also
accepts a ``packscan-capture/1`` ``capture.json`` whose devices are calibrated (e.g.
the simulator's true calibration). :func:`write_calibration` refuses a calibration
whose errors exceed the limits, and then writes nothing.
"""
from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..capture import FORMAT as CAPTURE_FORMAT
from ..capture import Camera, Capture, CaptureError, JsonChecker, Projector
from ..errors import PackscanError

FORMAT = "packscan-calibration/1"


class CalibrationError(PackscanError):
    """A calibration that cannot be used or written (one line: where and what)."""


@dataclass
class Calibration:
    projector: Projector
    cameras: list[Camera]
    created: str | None = None
    rms_px: dict[str, float] = field(default_factory=dict)
    stereo_rms_px: dict[str, float] = field(default_factory=dict)
    belt: dict = field(default_factory=dict)
    poses: list[dict] = field(default_factory=list)
    target: dict | None = None
    limits: dict | None = None

    def camera(self, name: str) -> Camera:
        for cam in self.cameras:
            if cam.name == name:
                return cam
        raise KeyError(name)


@dataclass(frozen=True)
class CalibrationLimits:
    """The largest errors a calibration may have and still be written."""

    max_camera_rms_px: float = 0.5
    max_projector_rms_px: float = 0.5
    max_stereo_rms_px: float = 0.6
    max_belt_rms_mm: float = 0.3

    def to_dict(self) -> dict:
        return {"max_camera_rms_px": self.max_camera_rms_px,
                "max_projector_rms_px": self.max_projector_rms_px,
                "max_stereo_rms_px": self.max_stereo_rms_px,
                "max_belt_rms_mm": self.max_belt_rms_mm}


def limit_violations(calibration: Calibration, limits: CalibrationLimits) -> list[str]:
    """Every figure beyond its limit, as ``what: value > limit`` phrases."""
    out = []
    for name, value in calibration.rms_px.items():
        limit = limits.max_projector_rms_px if name == "projector" else limits.max_camera_rms_px
        if not value <= limit:
            out.append(f"{name} RMS reprojection error {value:.3f} px > limit {limit:g} px")
    for name, value in calibration.stereo_rms_px.items():
        if not value <= limits.max_stereo_rms_px:
            out.append(f"{name}-projector stereo RMS {value:.3f} px > limit "
                       f"{limits.max_stereo_rms_px:g} px")
    belt = calibration.belt.get("rms_mm")
    if belt is not None and not belt <= limits.max_belt_rms_mm:
        out.append(f"belt plane RMS {belt:.3f} mm > limit {limits.max_belt_rms_mm:g} mm")
    return out


def _device(dev, **extra) -> dict:
    return {**extra, "size": [int(dev.size[0]), int(dev.size[1])],
            "K": np.asarray(dev.K, float).tolist(), "dist": np.asarray(dev.dist, float).tolist(),
            "R": np.asarray(dev.R, float).tolist(), "t": np.asarray(dev.t, float).tolist()}


def calibration_to_dict(calibration: Calibration) -> dict:
    projector = _device(calibration.projector)
    projector["gamma"] = float(calibration.projector.gamma)
    doc = {"format": FORMAT, "created": calibration.created, "projector": projector,
           "cameras": [_device(c, name=c.name) for c in calibration.cameras],
           "rms_px": calibration.rms_px, "stereo_rms_px": calibration.stereo_rms_px,
           "belt": calibration.belt, "poses": calibration.poses}
    if calibration.target is not None:
        doc["target"] = calibration.target
    if calibration.limits is not None:
        doc["limits"] = calibration.limits
    return doc


def write_calibration(path: str | os.PathLike, calibration: Calibration,
                      limits: CalibrationLimits) -> Path:
    """Write ``calibration`` to ``path`` atomically, or refuse (nothing written) with a
    one-line :class:`CalibrationError` when a figure exceeds ``limits``."""
    path = Path(path)
    bad = limit_violations(calibration, limits)
    if bad:
        raise CalibrationError(f"{path}: not written: " + "; ".join(bad))
    calibration = replace(calibration, limits=limits.to_dict())
    text = json.dumps(calibration_to_dict(calibration), indent=1, default=_json_default) + "\n"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    except OSError as err:
        raise CalibrationError(f"{path}: cannot write: {err.strerror or err}") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException as err:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(err, OSError):
            raise CalibrationError(f"{path}: cannot write: {err.strerror or err}") from None
        raise
    return path


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def read_calibration(path: str | os.PathLike) -> Calibration:
    """Read a ``packscan-calibration/1`` file, or a calibrated ``capture.json`` (or its
    folder). One-line :class:`CalibrationError` naming file and key otherwise."""
    path = Path(path)
    if path.is_dir():
        path = path / "capture.json"
    file = str(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CalibrationError(f"{file}: missing (no calibration file)") from None
    except (OSError, UnicodeDecodeError) as err:
        raise CalibrationError(f"{file}: cannot read: {err}") from None
    except json.JSONDecodeError as err:
        raise CalibrationError(f"{file}: line {err.lineno}: invalid JSON: {err.msg}") from None
    if not isinstance(doc, dict):
        raise CalibrationError(f"{file}: (top level): must be an object")
    fmt = doc.get("format")
    if fmt == CAPTURE_FORMAT:
        from ..capture import read_capture

        try:
            capture = read_capture(path, load_images=False)
        except CaptureError as err:
            raise CalibrationError(str(err)) from None
        if not capture.calibrated:
            raise CalibrationError(f"{file}: calibrated: false: the devices carry no calibration")
        return Calibration(capture.projector, capture.cameras)
    if fmt != FORMAT:
        raise CalibrationError(f"{file}: format: must be {FORMAT!r} (or {CAPTURE_FORMAT!r}), "
                               f"got {fmt!r}")
    check = JsonChecker(file)
    try:
        projector = check.projector(doc, True)
        raw = doc.get("cameras")
        if not isinstance(raw, list) or not raw:
            check.fail("cameras", "must be a non-empty list")
        cameras = []
        for i, cam in enumerate(raw):
            name = cam.get("name") if isinstance(cam, dict) else None
            if not isinstance(name, str) or not name:
                check.fail(f"cameras[{i}].name", "must be a non-empty string")
            if any(c.name == name for c in cameras):
                check.fail(f"cameras[{i}].name", f"{name!r} is used twice")
            cameras.append(check.device(cam, f"cameras[{i}]", True, Camera, name=name))
    except CaptureError as err:
        raise CalibrationError(str(err)) from None
    rms = doc.get("rms_px", {})
    if not isinstance(rms, dict) or not all(isinstance(v, (int, float)) for v in rms.values()):
        raise CalibrationError(f"{file}: rms_px: must map device names to numbers")
    return Calibration(projector, cameras, created=doc.get("created"), rms_px=dict(rms),
                       stereo_rms_px=dict(doc.get("stereo_rms_px") or {}),
                       belt=dict(doc.get("belt") or {}), poses=list(doc.get("poses") or []),
                       target=doc.get("target"), limits=doc.get("limits"))


def apply_calibration(capture: Capture, calibration: Calibration, where: str = "calibration"
                      ) -> Capture:
    """A copy of ``capture`` whose projector and cameras (matched by name) carry the
    calibration's intrinsics and poses; the belt frame becomes the world frame.

    One-line :class:`CalibrationError` when a camera is missing from the calibration or
    a device's size differs."""
    def check_size(dev, cal, what):
        if tuple(dev.size) != tuple(cal.size):
            raise CalibrationError(f"{where}: {what}: size {cal.size[0]}x{cal.size[1]} does not "
                                   f"match the capture's {dev.size[0]}x{dev.size[1]}")

    check_size(capture.projector, calibration.projector, "projector")
    p = calibration.projector
    projector = replace(capture.projector, K=np.array(p.K, float), dist=np.array(p.dist, float),
                        R=np.array(p.R, float), t=np.array(p.t, float))
    cameras = []
    for cam in capture.cameras:
        try:
            cal = calibration.camera(cam.name)
        except KeyError:
            raise CalibrationError(f"{where}: cameras: no camera named {cam.name!r} "
                                   f"(has {', '.join(c.name for c in calibration.cameras)})") from None
        check_size(cam, cal, f"camera {cam.name}")
        cameras.append(replace(cam, K=np.array(cal.K, float), dist=np.array(cal.dist, float),
                               R=np.array(cal.R, float), t=np.array(cal.t, float)))
    return replace(capture, projector=projector, cameras=cameras, belt=True, calibrated=True)


def station_devices(calibration: Calibration, cameras: list[dict], where: str = "calibration"
                    ) -> tuple[Projector, list[Camera]]:
    """The (projector, cameras) the daemon's acquisition describes the station with:
    the calibration's devices, cameras in the order (and with the names) of the config's
    ``[[cameras]]`` tables. One-line :class:`CalibrationError` for a camera the
    calibration lacks or whose size differs from the configured one."""
    out = []
    for i, entry in enumerate(cameras):
        try:
            cam = calibration.camera(entry["name"])
        except KeyError:
            raise CalibrationError(f"{where}: cameras[{i}]: no camera named {entry['name']!r} "
                                   f"(has {', '.join(c.name for c in calibration.cameras)})") from None
        if "size" in entry and tuple(entry["size"]) != tuple(cam.size):
            raise CalibrationError(f"{where}: camera {cam.name}: size {cam.size[0]}x{cam.size[1]} "
                                   f"differs from cameras[{i}].size {list(entry['size'])}")
        out.append(replace(cam, image_paths=[]))
    return calibration.projector, out
