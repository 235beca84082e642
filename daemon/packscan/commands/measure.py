"""``packscan measure CAPTURE`` and ``packscan decode CAPTURE OUT.npz`` (the I/O shell
around :mod:`packscan.measure`)."""
from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ..errors import PackscanError


def register(subparsers) -> None:
    measure = subparsers.add_parser("measure", help="measure a capture folder: cuboid, volume, figures (JSON)")
    measure.add_argument("capture", help="capture folder (packscan-capture/1)")
    measure.add_argument("--cloud", metavar="OUT.ply", help="also write the object's points (PLY)")
    measure.add_argument("--recipes", metavar="FILE", help="recipes file, for a verdict")
    measure.add_argument("--sku", metavar="NAME", help="the SKU whose recipe decides the verdict")
    measure.add_argument("--height-model", choices=("triangulation", "reference_plane"),
                         default="triangulation", help="calibrated triangulation (default) or the "
                         "seed's reference-plane model, eq. (3)")
    measure.add_argument("--volume-method", choices=("auto", "heightfield", "delaunay"), default="auto")
    measure.add_argument("--icp", action="store_true", help="refine multi-camera fusion by ICP (Open3D)")
    measure.set_defaults(func=run_measure)

    decode = subparsers.add_parser("decode", help="decode a capture's fringes to projector coordinates (NPZ)")
    decode.add_argument("capture", help="capture folder (packscan-capture/1)")
    decode.add_argument("out", metavar="OUT.npz", help="output file")
    decode.set_defaults(func=run_decode)


def _read(path: str):
    from ..capture import read_capture

    start = time.perf_counter()
    capture = read_capture(path)
    return capture, (time.perf_counter() - start) * 1000.0


def run_decode(args) -> int:
    from ..measure import decode_capture

    capture, _ = _read(args.capture)
    arrays = decode_capture(capture)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".npz", dir=out.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            np.savez_compressed(handle, **arrays)
        os.replace(tmp, out)
    except OSError as err:
        Path(tmp).unlink(missing_ok=True)
        raise PackscanError(f"{out}: cannot write: {err.strerror or err}") from None
    return 0


def run_measure(args) -> int:
    from ..measure import MeasureOptions, measure_capture

    if (args.recipes is None) != (args.sku is None):
        raise PackscanError("measure: --recipes and --sku go together")
    capture, read_ms = _read(args.capture)
    options = MeasureOptions(height_model=args.height_model, volume_method=args.volume_method,
                             icp=args.icp)
    measurement = measure_capture(capture, options)
    result = measurement.to_json()
    result["timings_ms"]["read"] = round(read_ms, 2)
    if args.recipes is not None:
        from ..config.recipes import verdict_json

        result["verdict"] = verdict_json(result, args.recipes, args.sku)
    if args.cloud:
        write_ply(Path(args.cloud), measurement.points)
    sys.stdout.write(json.dumps(result, indent=1) + "\n")
    return 0


def write_ply(path: Path, points: np.ndarray) -> None:
    """Binary little-endian PLY of (n, 3) float32 points (mm), written atomically."""
    points = np.ascontiguousarray(points, dtype="<f4").reshape(-1, 3)
    header = ("ply\nformat binary_little_endian 1.0\ncomment packscan object points, mm\n"
              f"element vertex {len(points)}\nproperty float x\nproperty float y\n"
              "property float z\nend_header\n").encode("ascii")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(header)
            handle.write(points.tobytes())
        os.replace(tmp, path)
    except OSError as err:
        Path(tmp).unlink(missing_ok=True)
        raise PackscanError(f"{path}: cannot write: {err.strerror or err}") from None
