"""Capture folders, format ``packscan-capture/1`` (``contracts/capture-format.md``).

:func:`read_capture` accepts every capture that follows the contract and refuses the
rest with a one-line :class:`CaptureError` naming the file and the key;
:func:`write_capture` writes nothing else, atomically (a folder appears whole or not
at all). Extra keys are kept in ``Capture.extra`` and otherwise ignored.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import PackscanError
from .patterns import Pattern, group_patterns, pattern_from_dict, pattern_to_dict

FORMAT = "packscan-capture/1"


class CaptureError(PackscanError):
    """A capture that breaks the contract: the message names file and key."""


@dataclass
class Device:
    """Intrinsics and pose of a camera or of the projector (an inverse camera).

    ``size`` is (width, height) px; ``K`` (3, 3); ``dist`` (5,) OpenCV
    ``[k1, k2, p1, p2, k3]`` (zeros: none); ``R`` (3, 3) and ``t`` (3,) mm take world
    points into the device frame: ``X_dev = R @ X_world + t``. ``K``/``R``/``t`` are
    None on an uncalibrated capture.
    """

    size: tuple[int, int]
    K: np.ndarray | None = None
    dist: np.ndarray = field(default_factory=lambda: np.zeros(5))
    R: np.ndarray | None = None
    t: np.ndarray | None = None

    @property
    def calibrated(self) -> bool:
        return self.K is not None and self.R is not None and self.t is not None

    def centre_world(self) -> np.ndarray:
        """The device's optical centre in world coordinates (mm), shape (3,)."""
        return -self.R.T @ self.t


@dataclass
class Projector(Device):
    gamma: float = 1.0


@dataclass
class Camera(Device):
    name: str = "cam0"
    image_paths: list[str] = field(default_factory=list)


@dataclass
class Capture:
    """One capture. ``images[name]`` is the camera's (n_patterns, H, W) uint8/uint16
    stack, or absent when read with ``load_images=False``."""

    projector: Projector
    cameras: list[Camera]
    patterns: list[Pattern]
    belt: bool = True
    calibrated: bool = True
    truth: dict | None = None
    images: dict[str, np.ndarray] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)
    root: Path | None = None

    def camera(self, name: str) -> Camera:
        for cam in self.cameras:
            if cam.name == name:
                return cam
        raise KeyError(name)


# --------------------------------------------------------------------------- reading
class JsonChecker:
    """Typed look-ups into the JSON with errors that name ``file: key``."""

    def __init__(self, file: str):
        self.file = file

    def fail(self, key: str, what: str) -> None:
        raise CaptureError(f"{self.file}: {key}: {what}")

    def matrix(self, obj: dict, key: str, where: str, shape: tuple[int, ...]) -> np.ndarray:
        name = f"{where}.{key}"
        if key not in obj:
            self.fail(name, "missing")
        try:
            arr = np.asarray(obj[key], dtype=np.float64)
        except (TypeError, ValueError):
            self.fail(name, f"must be a numeric array of shape {list(shape)}")
        if arr.shape != shape:
            self.fail(name, f"must have shape {list(shape)}, has {list(arr.shape)}")
        if not np.all(np.isfinite(arr)):
            self.fail(name, "must be finite numbers")
        return arr

    def size(self, obj: dict, where: str) -> tuple[int, int]:
        value = obj.get("size")
        if (not isinstance(value, list) or len(value) != 2
                or not all(isinstance(v, int) and not isinstance(v, bool) and 0 < v <= 65535
                           for v in value)):
            self.fail(f"{where}.size", f"must be [width, height] in pixels (1..65535), got {value!r}")
        return int(value[0]), int(value[1])

    def device(self, obj: object, where: str, calibrated: bool, cls, **extra):
        if not isinstance(obj, dict):
            self.fail(where, "must be an object")
        size = self.size(obj, where)
        K = R = t = None
        dist = np.zeros(5)
        if calibrated or any(k in obj for k in ("K", "R", "t")):
            K = self.matrix(obj, "K", where, (3, 3))
            if K[0, 0] <= 0 or K[1, 1] <= 0 or not np.allclose(K[2], [0, 0, 1]):
                self.fail(f"{where}.K", "must have positive focal lengths and last row [0, 0, 1]")
            R = self.matrix(obj, "R", where, (3, 3))
            if not np.allclose(R @ R.T, np.eye(3), atol=1e-4) or np.linalg.det(R) < 0:
                self.fail(f"{where}.R", "must be a rotation matrix (orthonormal, det +1)")
            t = self.matrix(obj, "t", where, (3,))
        if obj.get("dist") is not None:
            raw = obj["dist"]
            if not isinstance(raw, list) or len(raw) not in (4, 5, 8, 12, 14):
                self.fail(f"{where}.dist", "must be [k1, k2, p1, p2, k3] (4, 5, 8, 12 or 14 numbers)")
            dist = self.matrix(obj, "dist", where, (len(raw),))
        return cls(size=size, K=K, dist=dist, R=R, t=t, **extra)

    def projector(self, doc: dict, calibrated: bool) -> "Projector":
        """``doc["projector"]`` with its ``gamma`` (0.1..10, default 1)."""
        if not isinstance(doc.get("projector"), dict):
            self.fail("projector", "missing" if "projector" not in doc else "must be an object")
        projector = self.device(doc["projector"], "projector", calibrated, Projector)
        gamma = doc["projector"].get("gamma", 1.0)
        if isinstance(gamma, bool) or not isinstance(gamma, (int, float)) or not 0.1 <= gamma <= 10:
            self.fail("projector.gamma", f"must be a number in 0.1..10, got {gamma!r}")
        projector.gamma = float(gamma)
        return projector


def read_capture(path: str | os.PathLike, load_images: bool = True) -> Capture:
    """Read a capture folder (or its ``capture.json``).

    Raises :class:`CaptureError` with one line naming file and key on any contract
    violation: missing files, wrong counts, bad numbers, image size or channels.
    """
    path = Path(path)
    root = path.parent if path.name == "capture.json" else path
    json_path = root / "capture.json"
    file = str(json_path)
    check = JsonChecker(file)
    if not json_path.is_file():
        raise CaptureError(f"{file}: missing (not a capture folder)")
    try:
        doc = json.loads(json_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as err:
        raise CaptureError(f"{file}: cannot read: {err}") from None
    except json.JSONDecodeError as err:
        raise CaptureError(f"{file}: line {err.lineno}: invalid JSON: {err.msg}") from None
    if not isinstance(doc, dict):
        check.fail("(top level)", "must be an object")
    if doc.get("format") != FORMAT:
        check.fail("format", f"must be {FORMAT!r}, got {doc.get('format')!r}")
    belt = doc.get("belt", True)
    calibrated = doc.get("calibrated", True)
    for key, value in (("belt", belt), ("calibrated", calibrated)):
        if not isinstance(value, bool):
            check.fail(key, f"must be true or false, got {value!r}")

    raw_patterns = doc.get("patterns")
    if not isinstance(raw_patterns, list) or not raw_patterns:
        check.fail("patterns", "must be a non-empty list")
    try:
        patterns = [pattern_from_dict(p, f"patterns[{i}]") for i, p in enumerate(raw_patterns)]
        group_patterns(patterns)
    except CaptureError:
        raise
    except PackscanError as err:
        raise CaptureError(f"{file}: {err}") from None

    projector = check.projector(doc, calibrated)

    raw_cams = doc.get("cameras")
    if not isinstance(raw_cams, list) or not raw_cams:
        check.fail("cameras", "must be a non-empty list")
    cameras: list[Camera] = []
    for i, raw in enumerate(raw_cams):
        where = f"cameras[{i}]"
        name = raw.get("name") if isinstance(raw, dict) else None
        if not isinstance(name, str) or not name:
            check.fail(f"{where}.name", "must be a non-empty string")
        if any(c.name == name for c in cameras):
            check.fail(f"{where}.name", f"{name!r} is used twice")
        images = raw.get("images")
        if not isinstance(images, list) or not all(isinstance(p, str) for p in images):
            check.fail(f"{where}.images", "must be a list of relative paths")
        if len(images) != len(patterns):
            check.fail(f"{where}.images", f"has {len(images)} entries, patterns has {len(patterns)}")
        for j, rel in enumerate(images):
            if os.path.isabs(rel) or ".." in Path(rel).parts:
                check.fail(f"{where}.images[{j}]", f"must be a relative path inside the capture, got {rel!r}")
        cameras.append(check.device(raw, where, calibrated, Camera, name=name, image_paths=list(images)))

    truth = doc.get("truth")
    known = {"format", "belt", "calibrated", "projector", "cameras", "patterns", "truth"}
    capture = Capture(projector=projector, cameras=cameras, patterns=patterns, belt=belt,
                      calibrated=calibrated, truth=truth if isinstance(truth, dict) else None,
                      extra={k: v for k, v in doc.items() if k not in known}, root=root)
    if load_images:
        capture.images = load_capture_images(capture)
    return capture


def _read_png(path: Path, where: str, size: tuple[int, int]) -> np.ndarray:
    import cv2

    if not path.is_file():
        raise CaptureError(f"{path}: missing (listed in capture.json {where})")
    data = np.fromfile(str(path), dtype=np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if image is None:
        raise CaptureError(f"{path}: not a readable image ({where})")
    if image.ndim != 2:
        raise CaptureError(f"{path}: must be single-channel, has {image.shape[2]} channels ({where})")
    if image.dtype not in (np.uint8, np.uint16):
        raise CaptureError(f"{path}: must be 8- or 16-bit, is {image.dtype} ({where})")
    if (image.shape[1], image.shape[0]) != size:
        raise CaptureError(f"{path}: is {image.shape[1]}x{image.shape[0]}, "
                           f"{where.split('.')[0]}.size says {size[0]}x{size[1]}")
    return image


def load_capture_images(capture: Capture) -> dict[str, np.ndarray]:
    """Load every camera's PNGs into (n_patterns, H, W) stacks (threads: PNG decoding
    releases the GIL). One dtype per camera: 16-bit wins if any image is 16-bit."""
    stacks: dict[str, np.ndarray] = {}
    with ThreadPoolExecutor(max_workers=min(8, (os.cpu_count() or 2) * 2)) as pool:
        for ci, cam in enumerate(capture.cameras):
            jobs = [pool.submit(_read_png, capture.root / rel, f"cameras[{ci}].images[{j}]", cam.size)
                    for j, rel in enumerate(cam.image_paths)]
            images = [job.result() for job in jobs]
            dtype = np.uint16 if any(im.dtype == np.uint16 for im in images) else np.uint8
            stacks[cam.name] = np.stack([im.astype(dtype, copy=False) for im in images])
    return stacks


# --------------------------------------------------------------------------- writing
def _device_dict(dev: Device) -> dict:
    d: dict[str, Any] = {"size": [int(dev.size[0]), int(dev.size[1])]}
    if dev.calibrated:
        d["K"] = np.asarray(dev.K, float).tolist()
        d["dist"] = np.asarray(dev.dist, float).tolist()
        d["R"] = np.asarray(dev.R, float).tolist()
        d["t"] = np.asarray(dev.t, float).tolist()
    return d


def capture_to_dict(capture: Capture) -> dict:
    """The ``capture.json`` document of a capture (image paths as in the cameras)."""
    projector = _device_dict(capture.projector)
    projector["gamma"] = float(capture.projector.gamma)
    cameras = []
    for cam in capture.cameras:
        d = {"name": cam.name, **_device_dict(cam)}
        d["images"] = list(cam.image_paths) or [f"{cam.name}/{i:03d}.png"
                                                for i in range(len(capture.patterns))]
        cameras.append(d)
    doc: dict[str, Any] = {"format": FORMAT, "belt": bool(capture.belt)}
    if not capture.calibrated:
        doc["calibrated"] = False
    doc.update({"projector": projector, "cameras": cameras,
                "patterns": [pattern_to_dict(p) for p in capture.patterns]})
    if capture.truth is not None:
        doc["truth"] = capture.truth
    for k, v in capture.extra.items():
        doc.setdefault(k, v)
    return doc


def write_capture(path: str | os.PathLike, capture: Capture, overwrite: bool = False) -> Path:
    """Write ``capture`` (with its ``images``) as a contract folder at ``path``.

    Written into a temporary sibling and renamed, so a reader never sees half a
    capture. Images are PNG, 8- or 16-bit as their dtype. Returns the folder path.
    """
    import cv2

    path = Path(path)
    if path.exists() and not overwrite:
        raise PackscanError(f"{path}: already exists (refusing to overwrite a capture)")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        doc = capture_to_dict(capture)
        for cam, cam_doc in zip(capture.cameras, doc["cameras"]):
            stack = capture.images.get(cam.name)
            if stack is None or len(stack) != len(capture.patterns):
                raise PackscanError(f"write capture: camera {cam.name} needs "
                                    f"{len(capture.patterns)} images")
            for rel, image in zip(cam_doc["images"], stack):
                if image.dtype not in (np.uint8, np.uint16) or image.ndim != 2:
                    raise PackscanError(f"write capture: {rel}: images must be 2-D uint8/uint16")
                out = tmp / rel
                out.parent.mkdir(parents=True, exist_ok=True)
                ok, buf = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 1])
                if not ok:
                    raise PackscanError(f"write capture: {rel}: PNG encoding failed")
                buf.tofile(str(out))
        (tmp / "capture.json").write_text(json.dumps(doc, indent=1, default=_json_default) + "\n")
        if path.exists():
            shutil.rmtree(path)
        os.replace(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return path


def _json_default(value: Any):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def truth_box(truth: dict | None) -> dict | None:
    """The circumscribed cuboid (``length``, ``width``, ``height`` mm, ...) of the first
    object of a capture's optional ``truth`` (the simulator's), or None."""
    if not truth:
        return None
    if "box" in truth and isinstance(truth["box"], dict):
        return truth["box"]
    objects = truth.get("objects") or []
    obj = objects[0] if objects else truth
    if all(k in obj for k in ("length", "width", "height")):
        return obj
    return None
