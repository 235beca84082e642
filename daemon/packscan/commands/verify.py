"""``packscan verify``: measure a reference box of known size and check the calibration.

    packscan verify CAPTURE --calibration calib.json --reference L W H --tolerance T
    packscan verify CAPTURE --config appliance.toml        ([calibration] file, [verify])

Measures the capture with the calibration's devices, compares length, width and height
with the reference and prints the result (JSON). Exit 0 when every dimension is within
the tolerance, 1 when one is not. ``--record`` keeps the result as the last check the
daemon consults (with ``--config``, by default the daemon's own record: ``[verify]
record_file``, else verification.json in ``[storage] data_dir``); ``--report`` writes a
PNG of the box with its figures.
"""
from __future__ import annotations

import argparse
import json
import sys
from datetime import datetime, timezone
from pathlib import Path

from ..errors import PackscanError


def register(subparsers) -> None:
    p = subparsers.add_parser("verify", help="check the calibration on a reference box",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("capture", help="capture folder of the reference box")
    p.add_argument("--calibration", metavar="FILE", help="calibration file (default: the "
                   "config's [calibration] file)")
    p.add_argument("--reference", type=float, nargs=3, metavar=("L", "W", "H"),
                   help="reference box size, mm")
    p.add_argument("--tolerance", type=float, metavar="MM", help="largest error that passes, mm")
    p.add_argument("--config", metavar="FILE", help="TOML with [calibration] and [verify] tables")
    p.add_argument("--record", metavar="FILE", help="write the result as the last-check record")
    p.add_argument("--report", metavar="PNG", help="also write the report picture")
    p.set_defaults(func=run)


def _config(path: str | None) -> tuple[dict, dict, Path | None, str]:
    from ..calibrate import VERIFY_SCHEMA
    from ..config.schema import ConfigError, parse_toml, validate
    from .calibrate import load_calibration_config

    if not path:
        value, _ = validate({}, VERIFY_SCHEMA, "defaults")
        return load_calibration_config(None), value, None, ""
    doc = parse_toml(path)
    section = doc.get("verify", {})
    if not isinstance(section, dict):
        raise PackscanError(f"{path}: verify: must be a table")
    value, errors = validate(section, VERIFY_SCHEMA, f"{path}: verify")
    if errors:
        raise ConfigError([e.replace(": verify: ", ": verify.", 1) for e in errors])
    storage = doc.get("storage", {})
    data_dir = storage.get("data_dir", "") if isinstance(storage, dict) else ""
    return load_calibration_config(path), value, Path(path).resolve().parent, str(data_dir)


def default_record(ver_cfg: dict, base: Path | None, data_dir: str) -> str | None:
    """The record the daemon consults: ``[verify] record_file``, else verification.json
    in the config's ``[storage] data_dir`` (both relative to the config's folder)."""
    if base is None:
        return None
    if ver_cfg["record_file"]:
        return str(base / ver_cfg["record_file"])  # an absolute record_file stays as it is
    return str(base / data_dir / "verification.json") if data_dir else None


def run(args) -> int:
    from ..calibrate import apply_calibration, check_reference_box, read_calibration, write_record
    from ..calibrate.report import verification_report, write_png
    from ..capture import read_capture
    from ..measure import measure_capture

    cal_cfg, ver_cfg, base, data_dir = _config(args.config)
    cal_file = args.calibration or cal_cfg["file"]
    if not cal_file:
        raise PackscanError("verify: no calibration: give --calibration FILE or [calibration] file")
    if base is not None and not args.calibration and not Path(cal_file).is_absolute():
        cal_file = str(base / cal_file)
    reference = args.reference or ver_cfg["reference_mm"]
    if len(reference) != 3:
        raise PackscanError("verify: no reference box: give --reference L W H or [verify] "
                            "reference_mm = [L, W, H]")
    tolerance = args.tolerance if args.tolerance is not None else ver_cfg["tolerance_mm"]
    if not tolerance > 0:
        raise PackscanError(f"verify --tolerance: must be > 0 mm, got {tolerance:g}")
    calibration = read_calibration(cal_file)
    capture = apply_calibration(read_capture(args.capture), calibration, where=cal_file)
    measurement = measure_capture(capture)
    box = measurement.box.to_json()
    result = check_reference_box(box, tuple(reference), tolerance, datetime.now(timezone.utc),
                                 {"file": str(cal_file), "created": calibration.created})
    record = args.record or default_record(ver_cfg, base, data_dir)
    if record:
        write_record(record, result)
    if args.report:
        write_png(args.report, verification_report(result, measurement.points, box))
    sys.stdout.write(json.dumps(result.to_json(), indent=1) + "\n")
    return 0 if result.passed else 1
