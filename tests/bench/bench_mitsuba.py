"""Accuracy on captures from Mitsuba 3, beside the own simulator on the same scenes.

``python -m tests.bench.bench_mitsuba [--out DIR | --captures DIR] [--scenes a,b] [--spp N] [--quick]``
(``make bench-mitsuba`` installs Mitsuba and runs it; a few minutes per capture).

1. Checks Mitsuba's pixel conventions against the capture contract before trusting
   it: the outline of a plain board's top, found to a fraction of a pixel in the
   image (the box-filtered pixels' area), against the contract's projection of its
   edges (camera: K, R, t, pixel (0, 0) the centre of the top-left pixel); the flat
   belt decoded by the product's own decoder against the projector coordinates its
   points must have (projector: K, R, t) and against z = 0.
2. Renders fixed scenes (boxes of 50-450 mm at several yaws, a handle box, an upright
   cylinder) with a one-camera station without lens distortion (Mitsuba's
   perspective sensor has none) and prints, as ``bench_scenes`` does, the side
   errors, their bias, box and object volume errors and U95 coverage, then the same
   figures of the own simulator's imaging models on the same scenes and station.
   ``--out DIR`` also writes each capture as a ``packscan-capture/1`` folder;
   ``--captures DIR`` measures the folders an earlier ``--out`` wrote instead of
   rendering again.
"""
from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict

import numpy as np

from packscan.capture import read_capture, write_capture
from packscan.capture.patterns import FlatPattern, default_sequence
from packscan.sim import IMAGING_MODELS, Placement, Scene, build_rig, product, render_capture, scene_by_name
from packscan.sim.lens import project
from packscan.sim.render import SceneRenderer
from packscan.sim.texture import BeltTexture
from tests.bench.bench_scenes import errors, report

# a handful of boxes (50-450 mm, several yaws), a handle box and a cylinder
SCENES = {
    "box_200_yaw12": lambda: scene_by_name("box"),
    "box_50_yaw20": lambda: Scene("box_50_yaw20", (Placement(product("box", length=50, width=50, height=50),
                                                             0, 0, 20.0, 3),)),
    "box_450_yaw8": lambda: Scene("box_450_yaw8", (Placement(product("box", length=450, width=160, height=60),
                                                             0, 0, 8.0, 4),)),
    "box_300_yaw-35": lambda: scene_by_name("box_flat"),
    "box_tall_120": lambda: Scene("box_tall_120", (Placement(product("box", length=150, width=100, height=200),
                                                             -40, 30, 61.0, 21),)),
    "handle_box": lambda: scene_by_name("handle_box"),
    "tin": lambda: scene_by_name("tin"),
}


def mitsuba_rig():
    """The default one-camera station without camera lens distortion."""
    return build_rig(1, camera_dist=(0.0, 0.0, 0.0, 0.0, 0.0))


def _outline(image: np.ndarray, lines: np.ndarray, inside: np.ndarray, direction: int, axis: int,
             reach: int = 6) -> np.ndarray:
    """Sub-pixel position of a bright-to-dark step along image ``axis`` (0: down the
    rows of column ``lines[i]``, 1: along the columns of row ``lines[i]``), from the
    area of box-filtered pixels: the edge lies ``Σ (I - dark) / (bright - dark)``
    pixels past the first pixel's edge. ``inside``: a position on the bright side;
    ``direction`` ±1."""
    out = np.full(len(lines), np.nan)
    for i, (line, start) in enumerate(zip(lines, inside)):
        steps = start + direction * np.arange(2 * reach)
        profile = (image[steps, line] if axis == 0 else image[line, steps]).astype(float)
        bright, dark = np.median(profile[:3]), np.median(profile[-3:])
        frac = np.clip((profile - dark) / (bright - dark), 0, 1)
        out[i] = start - direction * 0.5 + direction * frac.sum()
    return out


def _edge_offsets(image: np.ndarray, cam, ends: np.ndarray, direction: int, axis: int) -> np.ndarray:
    """Found minus projected position (px) of the straight top edge from ``ends[0]``
    to ``ends[1]`` (world mm), bright on the side opposite ``direction``."""
    points = ends[0] + np.linspace(0.05, 0.95, 80)[:, None] * (ends[1] - ends[0])
    px, _ = project(points, cam.K, cam.dist, cam.R, cam.t)
    along, across = 1 - axis, axis  # px columns: 0 = x (column), 1 = y (row)
    lines = np.unique(np.round(px[:, across]).astype(int))
    order = np.argsort(px[:, across])
    expected = np.interp(lines, px[order, across], px[order, along])
    found = _outline(image, lines, np.round(expected - direction * 6).astype(int), direction, axis)
    return found - expected


def check_conventions(settings) -> None:
    """Mitsuba's camera and projector conventions against the contract (printed)."""
    from tests.bench.mitsuba_render import MitsubaRenderer
    rig = mitsuba_rig()
    cam = rig.cameras[0]
    # camera: a plain 200 x 120 x 10 mm board (albedo 0.9) on a dark belt (0.15), lit white
    board = Scene("board", (Placement(product("box", length=200, width=120, height=10), 0, 0, 0.0, 1),),
                  belt=BeltTexture(base=0.15, variation=0.0))
    renderer = MitsubaRenderer(board, rig, settings, albedo=lambda p: np.full(len(p), 0.9))
    image = renderer.radiance(0, FlatPattern("white"))
    edges = {"-y": (np.array([[-90.0, -60, 10], [90, -60, 10]]), -1, 0),
             "+y": (np.array([[-90.0, 60, 10], [90, 60, 10]]), 1, 0),
             "+x": (np.array([[100.0, -50, 10], [100, 50, 10]]), 1, 1)}
    offsets = {name: _edge_offsets(image, cam, ends, direction, axis)
               for name, (ends, direction, axis) in edges.items()}
    print("camera convention: the board's top outline lies "
          + ", ".join(f"{np.mean(o):+.3f} px ({name} edge, sd {np.std(o):.3f})" for name, o in offsets.items())
          + " from the contract's projection of its edges (want 0 within 0.05)")
    # projector: the flat belt decoded by the product's decoder
    from tests.daemon.sim.sim_heights import world_points
    belt = Scene("belt")
    renderer = MitsubaRenderer(belt, rig, settings)
    capture = renderer.render_capture(default_sequence(rig.projector.size), seed=1)
    points = world_points(capture)
    truth_u = SceneRenderer(belt, rig).geometry(0).u
    valid = np.all(np.isfinite(points), axis=2)
    p = points[valid]
    u_decoded, _ = project(p, rig.projector.K, rig.projector.dist, rig.projector.R, rig.projector.t)
    du = u_decoded[:, 0] - truth_u[valid]
    z = p[:, 2]
    print(f"projector convention: flat belt decoded on {100 * valid.mean():.0f} % of pixels; u - true u "
          f"median {np.median(du):+.3f} px, p95 |.| {np.percentile(np.abs(du), 95):.3f} px; z median "
          f"{np.median(z):+.3f} mm, p99 |z| {np.percentile(np.abs(z), 99):.3f} mm (want 0 within 0.05 px / 0.05 mm)")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m tests.bench.bench_mitsuba")
    parser.add_argument("--out", help="write each Mitsuba capture into this folder")
    parser.add_argument("--captures", help="measure the captures an earlier --out wrote here")
    parser.add_argument("--scenes", default=",".join(SCENES))
    parser.add_argument("--spp", type=int, default=16)
    parser.add_argument("--quick", action="store_true", help="the convention checks only")
    args = parser.parse_args(argv or [])
    try:
        from tests.bench.mitsuba_render import MitsubaSettings, load_mitsuba
        mi = load_mitsuba()
    except ImportError as err:
        print(f"bench_mitsuba skipped: Mitsuba is not installed ({err}); `make bench-mitsuba` installs it")
        return
    settings = MitsubaSettings(spp=args.spp)
    print(f"Mitsuba {mi.__version__}, variant {mi.variant()}, {settings}")
    if not args.captures:
        check_conventions(settings)
    if args.quick:
        return
    from tests.bench.mitsuba_render import MitsubaRenderer
    rig = mitsuba_rig()
    patterns = default_sequence(rig.projector.size)
    names = args.scenes.split(",")
    found = defaultdict(list)
    own = {model: defaultdict(list) for model in IMAGING_MODELS}
    for name in names:
        scene = SCENES[name]()
        start = time.perf_counter()
        if args.captures:
            capture = read_capture(f"{args.captures}/{name}")
        else:
            capture = MitsubaRenderer(scene, rig, settings).render_capture(patterns, seed=1)
        took = time.perf_counter() - start
        if args.out:
            write_capture(f"{args.out}/{name}", capture, overwrite=True)
        result = errors(capture)
        kind = scene.placements[0].product.type
        found[kind].append(result)
        line = " ".join(f"{k[0].upper()} {e:+.2f}" for k, e in zip(("length", "width", "height"), result["side"])) \
            if "side" in result else result["refused"]
        own_line = []
        for model, table in own.items():
            mine = errors(render_capture(scene, rig, patterns, seed=1, imaging=IMAGING_MODELS[model]))
            table[kind].append(mine)
            if "side" in mine:
                own_line.append(f"{model} L {mine['side'][0]:+.2f} W {mine['side'][1]:+.2f}")
        print(f"{name}: mitsuba ({took:.0f} s) {line}"
              + (f", volume {result['volume']:+.2f} %" if "side" in result else "")
              + f"; own: {'; '.join(own_line)}", flush=True)
    report(found, "Mitsuba, 1 camera")
    for model, table in own.items():
        report(table, f"own simulator, same scenes and station, model {model}")


if __name__ == "__main__":
    main(sys.argv[1:])
