"""``packscan calibrate``: camera, projector and belt calibration from capture folders.

    packscan calibrate [--target-config FILE] POSE_CAPTURE... --belt EMPTY_BELT_CAPTURE --out calib.json
    packscan calibrate --simulate --out calib.json [--save-captures DIR]
    packscan calibrate --live --config appliance.toml --out calib.json [--pose-count N]

Each pose capture shows the calibration target (an asymmetric circle grid, its size
in the ``[calibration.target]`` table of FILE) under phase patterns of both projector
axes plus white and black; the belt capture shows the empty belt. The calibration
file is written atomically, with its date and RMS errors, and refused (nothing
written, exit 2) when an error exceeds the ``[calibration]`` limits. ``--report``
also writes a PNG: error per pose and the belt plane's residual map. ``--simulate``
renders the poses and the belt with the simulator's default rig instead (its true
calibration is printed beside the recovered one). ``--live`` acquires the poses and the
belt through the devices of the appliance (or sim) config FILE, with the daemon
stopped: on a real station it prompts the technician to place the target at each pose
(and to clear the belt) and press Enter; on the simulated line the simulator places it.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..errors import PackscanError


def register(subparsers) -> None:
    p = subparsers.add_parser("calibrate", help="calibrate cameras, projector and belt from "
                              "target captures", description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("poses", nargs="*", metavar="POSE_CAPTURE", help="capture folders of the target")
    p.add_argument("--belt", metavar="CAPTURE", help="capture folder of the empty belt")
    p.add_argument("--out", required=True, metavar="calib.json", help="calibration file to write")
    p.add_argument("--target-config", "--config", dest="config", metavar="FILE",
                   help="TOML with a [calibration] table (target, limits), e.g. the appliance config")
    p.add_argument("--report", metavar="PNG", help="also write the report picture")
    p.add_argument("--simulate", action="store_true", help="render the poses and the belt with "
                   "the simulator instead of reading captures")
    p.add_argument("--live", action="store_true", help="acquire the poses and the belt through "
                   "the devices of the appliance config --config FILE (daemon stopped)")
    p.add_argument("--pose-count", type=int, metavar="N", help="with --live: target poses to "
                   "acquire (default: [calibration] min_poses)")
    p.add_argument("--cameras", type=int, choices=(1, 2), default=1, help="simulated cameras (1)")
    p.add_argument("--scale", type=float, default=1.0, help="simulated camera resolution factor")
    p.add_argument("--seed", type=int, default=0, help="simulator noise seed")
    p.add_argument("--save-captures", metavar="DIR", help="with --simulate: also write the "
                   "rendered captures (DIR/pose00 ..., DIR/belt)")
    p.set_defaults(func=run)


def load_calibration_config(path: str | None) -> dict:
    """The validated ``[calibration]`` table of ``path`` (defaults without a file)."""
    from ..calibrate import CALIBRATION_SCHEMA
    from ..config.schema import ConfigError, parse_toml, validate

    doc, file = {}, "defaults"
    if path:
        doc, file = parse_toml(path), path
    section = doc.get("calibration", {})
    if not isinstance(section, dict):
        raise PackscanError(f"{file}: calibration: must be a table")
    value, errors = validate(section, CALIBRATION_SCHEMA, f"{file}: calibration")
    if errors:
        raise ConfigError([e.replace(": calibration: ", ": calibration.", 1) for e in errors])
    return value


def simulated_captures(target, cameras: int, scale: float, seed: int):
    """Rendered pose captures and an empty-belt capture of the default rig."""
    from ..calibrate import calibration_sequence
    from ..sim import default_rig, render_capture, scene_by_name
    from ..sim.target import default_target_placements, render_target_capture

    rig = default_rig(cameras)
    if scale != 1.0:
        rig = rig.scaled_cameras(scale)
    seq = calibration_sequence(rig.projector.size)
    poses = [render_target_capture(p, rig, seq, seed=seed * 1000 + i)
             for i, p in enumerate(default_target_placements(target))]
    belt = render_capture(scene_by_name("belt"), rig, seq, seed=seed * 1000 + 999)
    return rig, poses, belt


def run(args) -> int:
    from ..calibrate import calibrate_captures, target_from_config
    from ..calibrate.config import settings_from_config
    from ..capture import read_capture, write_capture

    if args.live:
        cfg, run_ = live_run(args)
        return write_outputs(args, run_, cfg)
    cfg = load_calibration_config(args.config)
    target = target_from_config(cfg["target"])
    truth = None
    if args.simulate:
        if args.poses or args.belt:
            raise PackscanError("calibrate --simulate: give no POSE_CAPTURE and no --belt")
        if not 0.1 <= args.scale <= 1.0:
            raise PackscanError(f"calibrate --scale: {args.scale:g} is out of range 0.1..1")
        rig, poses, belt = simulated_captures(target, args.cameras, args.scale, args.seed)
        names = [f"pose{i:02d}" for i in range(len(poses))]
        belt_name = "belt"
        truth = rig
        if args.save_captures:
            root = Path(args.save_captures)
            for cap, name in zip(poses + [belt], names + [belt_name]):
                write_capture(root / name, cap, overwrite=True)
    else:
        if not args.belt:
            raise PackscanError("calibrate: --belt EMPTY_BELT_CAPTURE is required")
        poses = [read_capture(p) for p in args.poses]
        belt = read_capture(args.belt)
        names, belt_name = list(args.poses), args.belt
    run_ = calibrate_captures(poses, belt, target, settings_from_config(cfg), names, belt_name)
    return write_outputs(args, run_, cfg, truth)


def write_outputs(args, run_, cfg: dict, truth=None) -> int:
    """Write the calibration (refused beyond the ``[calibration]`` limits of ``cfg``) and
    the report; print the summary."""
    from ..calibrate import write_calibration
    from ..calibrate.config import limits_from_config
    from ..calibrate.report import calibration_report, write_png

    calibration = run_.calibration
    out = write_calibration(args.out, calibration, limits_from_config(cfg))
    if args.report:
        from dataclasses import replace

        shown = replace(calibration, limits=limits_from_config(cfg).to_dict())
        write_png(args.report, calibration_report(shown, run_.belt_points))
    summary = {"file": str(out), "created": calibration.created, "rms_px": calibration.rms_px,
               "stereo_rms_px": calibration.stereo_rms_px, "belt_rms_mm": calibration.belt["rms_mm"],
               "poses": len(calibration.poses)}
    if truth is not None:
        summary["errors_vs_truth"] = errors_vs_truth(calibration, truth)
    sys.stdout.write(json.dumps(summary, indent=1) + "\n")
    return 0


def live_run(args):
    """``--live``: (the config's ``[calibration]`` table, the calibration run) from
    captures acquired through the devices of ``--config``."""
    from ..calibrate import calibration_sequence
    from ..calibrate.live import calibrate_live, prompt_technician, uncalibrated_devices
    from ..config.appliance import load_appliance
    from ..station.build import open_acquisition, projector_size, simulated_devices

    if not args.config:
        raise PackscanError("calibrate --live: give the appliance config with --config FILE")
    if args.poses or args.belt or args.simulate:
        raise PackscanError("calibrate --live: give no POSE_CAPTURE, --belt or --simulate")
    cfg = load_appliance(args.config)
    minimum = cfg["calibration"]["min_poses"]
    if args.pose_count is not None and not minimum <= args.pose_count <= 100:
        raise PackscanError(f"calibrate --pose-count: {args.pose_count} is out of range "
                            f"{minimum}..100 (calibration.min_poses = {minimum})")
    size = projector_size(cfg)
    patterns = calibration_sequence(size)
    devices = uncalibrated_devices(size, cfg["cameras"])
    if cfg["appliance"]["simulated"]:
        from ..sim.staging import target_placer

        sim = simulated_devices(cfg, patterns)
        acquisition = open_acquisition(cfg, patterns, devices, sim=sim)

        def place_for(target, count):
            return target_placer(sim.world, target, count, cfg["sim"]["seed"])
    else:
        acquisition = open_acquisition(cfg, patterns, devices)

        def place_for(target, count):
            return prompt_technician
    return cfg["calibration"], calibrate_live(cfg["calibration"], acquisition, place_for,
                                              args.pose_count)


def errors_vs_truth(calibration, rig) -> dict:
    """Recovered minus true: focal lengths (%), principal points (px), device centres
    (mm) and orientations (deg), and the camera–projector pose."""
    import numpy as np

    def rot_deg(Ra, Rb):
        c = (np.trace(np.asarray(Ra) @ np.asarray(Rb).T) - 1.0) / 2.0
        return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))

    out = {}
    pairs = [("projector", calibration.projector, rig.projector)]
    pairs += [(c.name, c, t) for c, t in zip(calibration.cameras, rig.cameras)]
    for name, est, tru in pairs:
        K, Kt = np.asarray(est.K), np.asarray(tru.K)
        out[name] = {"fx_pct": round(100 * (K[0, 0] / Kt[0, 0] - 1), 4),
                     "fy_pct": round(100 * (K[1, 1] / Kt[1, 1] - 1), 4),
                     "cx_px": round(K[0, 2] - Kt[0, 2], 3), "cy_px": round(K[1, 2] - Kt[1, 2], 3),
                     "centre_mm": round(float(np.linalg.norm(est.centre_world() - tru.centre_world())), 3),
                     "rotation_deg": round(rot_deg(est.R, tru.R), 4)}
    for est, tru in zip(calibration.cameras, rig.cameras):
        rel = relative_pose(est, calibration.projector)
        rel_t = relative_pose(tru, rig.projector)
        out[est.name]["pose_to_projector_mm"] = round(float(np.linalg.norm(rel[1] - rel_t[1])), 3)
        out[est.name]["pose_to_projector_deg"] = round(rot_deg(rel[0], rel_t[0]), 4)
    return out


def relative_pose(camera, projector):
    """``(R, t)`` taking camera-frame points into the projector frame."""
    import numpy as np

    R = np.asarray(projector.R) @ np.asarray(camera.R).T
    return R, np.asarray(projector.t) - R @ np.asarray(camera.t)
