"""Accuracy on random simulated scenes, per product type, one and two cameras.

``python -m tests.bench.bench_scenes [N] [SEED]`` (default 30 scenes, seed 21): the same
random products, poses and labels (``packscan.sim.scene.random_scene``) rendered for a
one- and a two-camera station and measured; per type the range of the box side errors
(mm), box and object volume errors (%), and how often the expanded uncertainty covers
the length and width errors. A capture refused (glare) is counted apart.
"""
from __future__ import annotations

import sys
from collections import defaultdict

import numpy as np

from packscan.errors import PackscanError
from packscan.measure import measure_capture
from packscan.sim import default_rig, render_capture
from packscan.sim.scene import random_scene

SIDES = ("length", "width", "height")


def _errors(capture) -> dict:
    truth = capture.truth["objects"][0]
    m = measure_capture(capture)
    box, unc = m.to_json()["box"], m.uncertainty.to_json()
    side = [box[k] - truth["box"][k] for k in SIDES]
    return {"side": side,
            "box_volume": 100.0 * (box["volume"] / truth["box"]["volume"] - 1.0),
            "volume": 100.0 * (m.volume / truth["volume"] - 1.0),
            "covered": sum(abs(side[i]) <= unc[k] for i, k in enumerate(SIDES[:2]))}


def survey(n: int, seed: int, cameras: int) -> dict[str, list]:
    rng = np.random.default_rng(seed)
    rig, fits = default_rig(cameras), default_rig(2)   # poses that suit both stations
    found = defaultdict(list)
    for k in range(n):
        scene = random_scene(rng, rig=fits)
        capture = render_capture(scene, rig, seed=k + 1)
        try:
            found[scene.placements[0].product.type].append(_errors(capture))
        except PackscanError as err:
            found[scene.placements[0].product.type].append({"refused": str(err)})
    return found


def report(found: dict[str, list], cameras: int) -> None:
    print(f"{cameras} camera(s): type, scenes, box side errors mm, box volume %, object volume %, "
          f"U95 covers L/W")
    for kind in sorted(found):
        runs = [r for r in found[kind] if "side" in r]
        refused = len(found[kind]) - len(runs)
        if not runs:
            print(f"  {kind:15s} {len(found[kind]):3d}  all refused")
            continue
        side = np.array([r["side"] for r in runs])
        bv = np.array([r["box_volume"] for r in runs])
        ov = np.array([r["volume"] for r in runs])
        covered = sum(r["covered"] for r in runs)
        print(f"  {kind:15s} {len(runs):3d}  L/W {side[:, :2].min():+6.2f}..{side[:, :2].max():+6.2f}"
              f"  H {side[:, 2].min():+5.2f}..{side[:, 2].max():+5.2f}"
              f"  box {bv.min():+6.2f}..{bv.max():+6.2f}  object {ov.min():+6.2f}..{ov.max():+6.2f}"
              f"  {covered}/{2 * len(runs)}" + (f"  ({refused} refused)" if refused else ""))


def main(argv: list[str] | None = None) -> None:
    argv = argv or []
    n = int(argv[0]) if argv else 30
    seed = int(argv[1]) if len(argv) > 1 else 21
    print(f"{n} random scenes, seed {seed} (targets: boxes 50-450 mm sides <= 1 mm, box volume 1 %, "
          f"object volume 1 % boxes / 2 % cylinders and rounded shapes)")
    for cameras in (1, 2):
        report(survey(n, seed, cameras), cameras)


if __name__ == "__main__":
    main(sys.argv[1:])
