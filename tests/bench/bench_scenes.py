"""Accuracy on random simulated scenes across imaging models, per product type.

``python -m tests.bench.bench_scenes [N] [SEED] [--models a,b] [--cameras 1,2] [--types t,u]``
(default 12 scenes, seed 21, every named model of ``packscan.sim.IMAGING_MODELS`` plus
``random``: a model drawn per scene by ``draw_imaging_model``; one and two cameras;
``--types box`` keeps only the random scenes of those product types, N of them).
The same random products, poses and labels (``random_scene``) are rendered through
each model and measured. Per model and type: the mean signed error of the length and
width (bias) and of the height beside their ranges, box and object volume errors
(%), and how often the expanded uncertainty (U95) covers the side errors; per model,
the issue's box figures (sides 50-450 mm: |error| <= 0.5 mm on 95 %, <= 1.0 mm on
all, bias within ±0.2 mm). A capture refused (glare) is counted apart.

:func:`errors` and :func:`report` serve ``bench_mitsuba`` too (same figures).
"""
from __future__ import annotations

import argparse
import sys
from collections import defaultdict

import numpy as np

from packscan.errors import PackscanError
from packscan.measure import measure_capture
from packscan.sim import IMAGING_MODELS, default_rig, draw_imaging_model, render_capture
from packscan.sim.scene import random_scene

SIDES = ("length", "width", "height")
BOX_SIDE_RANGE_MM = (50.0, 450.0)


def errors(capture) -> dict:
    """Side errors (mm, measured - truth), volume errors (%), and which sides the
    expanded uncertainty covers, of the first object of a capture with truth."""
    truth = capture.truth["objects"][0]
    try:
        m = measure_capture(capture)
    except PackscanError as err:
        return {"refused": str(err)}
    box, unc = m.to_json()["box"], m.uncertainty.to_json()
    side = [box[k] - truth["box"][k] for k in SIDES]
    return {"side": side, "true_side": [truth["box"][k] for k in SIDES],
            "box_volume": 100.0 * (box["volume"] / truth["box"]["volume"] - 1.0),
            "volume": 100.0 * (m.volume / truth["volume"] - 1.0),
            "covered": [abs(side[i]) <= unc[k] for i, k in enumerate(SIDES)]}


def survey(n: int, seed: int, cameras: int, model_name: str, types: set[str] | None = None) -> dict[str, list]:
    """Errors per product type of ``n`` random scenes (of ``types`` only, when given)
    through one imaging model."""
    rng, draws = np.random.default_rng(seed), np.random.default_rng(seed + 1000)
    rig, fits = default_rig(cameras), default_rig(2)   # poses that suit both stations
    found = defaultdict(list)
    for k in range(n):
        scene = random_scene(rng, rig=fits)
        while types and scene.placements[0].product.type not in types:
            scene = random_scene(rng, rig=fits)
        model = draw_imaging_model(draws, f"random{k}") if model_name == "random" else IMAGING_MODELS[model_name]
        capture = render_capture(scene, rig, seed=k + 1, imaging=model)
        found[scene.placements[0].product.type].append(errors(capture))
    return found


def _box_figures(runs: list[dict]) -> str:
    """The issue's box side figures over the sides of boxes within 50-450 mm (the
    bias of the length and width apart from the height's: edges and heights err
    differently)."""
    lo, hi = BOX_SIDE_RANGE_MM
    sides = [(err, i) for r in runs for i, (err, true) in enumerate(zip(r["side"], r["true_side"]))
             if lo <= true <= hi]
    if not sides:
        return "no box sides in range"
    e = np.array([err for err, _ in sides])
    lw = np.array([err for err, i in sides if i < 2])
    h = np.array([err for err, i in sides if i == 2])
    a = np.abs(e)
    bias_lw, bias_h = (f"{x.mean():+.2f}" if len(x) else "-" for x in (lw, h))
    return (f"{len(e)} sides: bias L/W {bias_lw}, H {bias_h} mm (target ±0.2), |e| <= 0.5 on "
            f"{100 * (a <= 0.5).mean():.0f} % (target 95), p95 {np.percentile(a, 95):.2f}, max {a.max():.2f} mm "
            f"(target 1.0)")


def report(found: dict[str, list], label: str) -> list[dict]:
    """Print one table (per product type) and the model's box figures; returns the runs."""
    print(f"{label}: type, n, L/W bias [range] mm, H bias [range] mm, box volume %, object volume %, "
          f"U95 covers L/W/H")
    every = []
    for kind in sorted(found):
        runs = [r for r in found[kind] if "side" in r]
        every += runs
        refused = len(found[kind]) - len(runs)
        if not runs:
            print(f"  {kind:15s} {len(found[kind]):3d}  all refused")
            continue
        side = np.array([r["side"] for r in runs])
        bv = np.array([r["box_volume"] for r in runs])
        ov = np.array([r["volume"] for r in runs])
        covered = np.array([r["covered"] for r in runs])
        lw = side[:, :2]
        print(f"  {kind:15s} {len(runs):3d}  L/W {lw.mean():+5.2f} [{lw.min():+6.2f}..{lw.max():+6.2f}]"
              f"  H {side[:, 2].mean():+5.2f} [{side[:, 2].min():+5.2f}..{side[:, 2].max():+5.2f}]"
              f"  box {bv.min():+6.2f}..{bv.max():+6.2f}  object {ov.min():+6.2f}..{ov.max():+6.2f}"
              f"  {covered.sum()}/{covered.size}" + (f"  ({refused} refused)" if refused else ""))
    boxes = [r for r in found.get("box", []) if "side" in r]
    print(f"  boxes 50-450 mm: {_box_figures(boxes)}")
    if every:
        covered = np.array([r["covered"] for r in every])
        print(f"  U95 covers {covered.sum()}/{covered.size} sides ({100 * covered.mean():.0f} %, target 95)")
    return every


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m tests.bench.bench_scenes")
    parser.add_argument("n", nargs="?", type=int, default=12)
    parser.add_argument("seed", nargs="?", type=int, default=21)
    parser.add_argument("--models", default=",".join(list(IMAGING_MODELS) + ["random"]))
    parser.add_argument("--cameras", default="1,2")
    parser.add_argument("--types", help="only random scenes of these product types")
    args = parser.parse_args(argv or [])
    models = args.models.split(",")
    unknown = [m for m in models if m not in IMAGING_MODELS and m != "random"]
    if unknown:
        raise SystemExit(f"bench_scenes: unknown models {', '.join(unknown)} "
                         f"(known: {', '.join(IMAGING_MODELS)}, random)")
    print(f"{args.n} random scenes, seed {args.seed}, models {', '.join(models)} (targets: box sides "
          f"50-450 mm |e| <= 0.5 mm on 95 %, <= 1 mm on all, bias ±0.2 mm; box volume 1 %; object volume "
          f"1 % boxes, 1.5 % handle boxes, 2 % cylinders and bottles; U95 covers 95 % of sides)")
    for cameras in (int(c) for c in args.cameras.split(",")):
        every = []
        for model in models:
            types = set(args.types.split(",")) if args.types else None
            every += report(survey(args.n, args.seed, cameras, model, types), f"{cameras} camera(s), model {model}")
        if every:
            covered = np.array([r["covered"] for r in every])
            print(f"{cameras} camera(s), all models: U95 covers {covered.sum()}/{covered.size} sides "
                  f"({100 * covered.mean():.0f} %)")


if __name__ == "__main__":
    main(sys.argv[1:])
