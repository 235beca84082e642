"""``packscan simulate``: write simulated capture folders (contract format, truth included).

    packscan simulate SCENE OUT_DIR             one built-in scene -> capture folder OUT_DIR
    packscan simulate --random N OUT_DIR        N random products -> OUT_DIR/000 ... (N-1)
    packscan simulate --list                    the built-in scenes

With --evaluate each capture is also measured by the product's pipeline and compared
with its truth: one JSON line per capture on stdout, then a summary line — what
accuracy a mounting geometry (--rig) gives, before any hardware is bought.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..errors import PackscanError


def register(subparsers) -> None:
    p = subparsers.add_parser("simulate", help="write simulated captures (built-in or random scenes)",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("positional", nargs="*", metavar="SCENE OUT_DIR",
                   help="scene name and output folder (only OUT_DIR with --random)")
    p.add_argument("--list", action="store_true", help="list the built-in scenes and exit")
    p.add_argument("--random", type=int, metavar="N", help="write N random scenes")
    p.add_argument("--seed", type=int, default=0, help="random seed (scenes and noise; default 0)")
    p.add_argument("--cameras", type=int, choices=(1, 2), default=None,
                   help="number of cameras (default: the rig's, 1)")
    p.add_argument("--sequence", default="hierarchical",
                   help="pattern sequence: hierarchical (default), gray, heterodyne")
    p.add_argument("--rig", metavar="TOML|CAPTURE",
                   help="rig geometry/optics: a TOML file with a [rig] table, or a calibrated "
                        "capture folder whose devices to copy")
    p.add_argument("--overwrite", action="store_true", help="replace existing capture folders")
    p.add_argument("--calibration-error", action="store_true",
                   help="write a calibration off by typical errors (focal 2e-4, centre 0.2 px, "
                        "0.1 mrad, 0.05 mm) instead of the true one")
    p.add_argument("--evaluate", action="store_true",
                   help="measure every capture and print its errors against the truth (JSON lines)")
    p.set_defaults(func=run)


def _rig(args):
    from .. import sim
    from ..config.schema import parse_toml

    section, file = {}, "--cameras"
    if args.rig and (Path(args.rig).is_dir() or Path(args.rig).name == "capture.json"):
        from ..capture import read_capture

        if args.cameras is not None:
            raise PackscanError("simulate: --cameras does not apply to a rig taken from a capture")
        return sim.rig_from_capture(read_capture(args.rig, load_images=False))
    if args.rig:
        file = args.rig
        doc = parse_toml(args.rig)
        section = doc.get("rig")
        if not isinstance(section, dict):
            raise PackscanError(f"{args.rig}: rig: missing table [rig]")
    if args.cameras is not None:
        section = {**section, "cameras": args.cameras}
    return sim.rig_from_config(section, file)


def run(args) -> int:
    from .. import sim
    from ..capture import write_capture
    from ..capture.patterns import named_sequence

    if args.list:
        for name, desc in sim.builtin_scene_descriptions().items():
            print(f"{name:14s} {desc}")
        return 0
    pos = args.positional
    if args.random is not None:
        if len(pos) != 1:
            raise PackscanError("simulate --random N: give exactly one OUT_DIR")
        if args.random < 1:
            raise PackscanError(f"simulate --random: N must be at least 1, got {args.random}")
    elif len(pos) != 2:
        raise PackscanError("simulate: give SCENE OUT_DIR (or --random N OUT_DIR, or --list)")
    rig = _rig(args)
    patterns = named_sequence(args.sequence, rig.projector.size)

    if args.random is None:
        scene = sim.scene_by_name(pos[0])
        jobs = [(scene, Path(pos[1]), args.seed)]
    else:
        import numpy as np

        rng = np.random.default_rng(args.seed)
        out = Path(pos[0])
        jobs = [(sim.random_scene(rng, f"random-{args.seed}-{i:03d}", rig), out / f"{i:03d}",
                 args.seed * 100003 + i) for i in range(args.random)]
    for _, path, _ in jobs:
        if path.exists() and not args.overwrite:
            raise PackscanError(f"{path}: already exists (use --overwrite to replace it)")
    rows = []
    calibration = None
    if args.calibration_error:
        import numpy as np

        calibration = sim.perturbed_rig(rig, np.random.default_rng([args.seed, 0xCA1]))
    for scene, path, seed in jobs:
        capture = sim.render_capture(scene, rig, patterns, seed=seed, calibration=calibration)
        write_capture(path, capture, overwrite=args.overwrite)
        kinds = ", ".join(o["type"] for o in capture.truth["objects"]) or "empty belt"
        print(f"{path}: {scene.name} ({kinds}), {len(patterns)} images x {len(rig.cameras)} camera(s)",
              file=sys.stderr)
        if args.evaluate:
            rows.append(_evaluate(capture, str(path)))
            print(json.dumps(rows[-1]), flush=True)
    if args.evaluate:
        print(json.dumps(_summary(rows)))
    return 0


def _evaluate(capture, path: str) -> dict:
    """Measure one capture and compare with its (single-object) truth."""
    from ..measure import measure_capture

    objects = capture.truth["objects"]
    row: dict = {"capture": path, "scene": capture.truth["scene"]}
    if len(objects) != 1:
        return {**row, "error": f"{len(objects)} objects in the scene (evaluation needs one)"}
    truth = objects[0]
    try:
        result = measure_capture(capture).to_json()
    except PackscanError as err:
        return {**row, "type": truth["type"], "error": str(err)}
    row["type"] = truth["type"]
    for key in ("length", "width", "height"):
        row[f"{key}_truth"] = round(truth["box"][key], 3)
        row[f"{key}_error_mm"] = round(result["box"][key] - truth["box"][key], 3)
    row["box_volume_error_pct"] = round(100 * (result["box"]["volume"] / truth["box"]["volume"] - 1), 3)
    row["volume_error_pct"] = round(100 * (result["volume"] / truth["volume"] - 1), 3)
    return row


def _summary(rows: list[dict]) -> dict:
    """Median and largest absolute error of every figure over the measured captures."""
    import numpy as np

    done = [r for r in rows if "error" not in r]
    out: dict = {"summary": True, "captures": len(rows), "measured": len(done),
                 "refused": [r["capture"] + ": " + r["error"] for r in rows if "error" in r]}
    for key in ("length_error_mm", "width_error_mm", "height_error_mm", "box_volume_error_pct",
                "volume_error_pct"):
        values = np.abs([r[key] for r in done])
        if len(values):
            out[key] = {"median_abs": round(float(np.median(values)), 3),
                        "max_abs": round(float(values.max()), 3)}
    return out
