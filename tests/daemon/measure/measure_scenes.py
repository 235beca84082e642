"""Simulated captures for the accuracy tests, rendered once per test session."""
from __future__ import annotations

from functools import lru_cache

from packscan.sim import Placement, Scene, default_rig, imaging_model, product, render_capture, scene_by_name

# name -> scene; few full-size renders (about 1-4 s each): boxes from 50 to 450 mm at
# several yaws, a cylinder, a handle.
SCENES = {
    "box_200_yaw12": lambda: scene_by_name("box"),
    "box_200_yaw0": lambda: Scene("box_200_yaw0", (Placement(product("box", length=200, width=120, height=80), 5, 3, 0.0, 1),)),
    "box_50_yaw20": lambda: Scene("box_50_yaw20", (Placement(product("box", length=50, width=50, height=50), 0, 0, 20.0, 3),)),
    "box_450_yaw8": lambda: Scene("box_450_yaw8", (Placement(product("box", length=450, width=160, height=60), 0, 0, 8.0, 4),)),
    "box_300_yaw-35": lambda: scene_by_name("box_flat"),
    "tin": lambda: scene_by_name("tin"),
    "handle_box": lambda: scene_by_name("handle_box"),
    "lying_bottle": lambda: scene_by_name("lying_bottle"),
    "pouch": lambda: scene_by_name("pouch"),
    # its neck hides the far shoulder from one camera
    "bottle": lambda: scene_by_name("bottle"),
    # a long box across the belt: its handle's shadow on the lid, hidden from the
    # camera, reaches the lid's far edge (4.7 % of the volume was lost there)
    "handle_box_across": lambda: Scene("handle_box_across", (Placement(
        product("handle_box", length=267, width=96, height=107, handle_span=135,
                handle_diameter=5), 0, 0, 82.0, 5),)),
    # a tall box whose bright top, near the projector, saturates the camera at one end
    "box_tall_glare": lambda: Scene("box_tall_glare", (Placement(
        product("box", length=294.33, width=32.01, height=263.29), 65.5, -18.73, -34.85,
        265827164),)),
    # a tall arch along the length seen across by the camera: the lid shows through it
    "handle_box_tall_arch": lambda: Scene("handle_box_tall_arch", (Placement(
        product("handle_box", length=188.8, width=162.6, height=142.0, handle_span=83.5,
                handle_diameter=5.6), -160.3, -52.3, 80.7, 7),)),
    # a lying cylinder whose samples stop 3 mm short of its widest line on both sides:
    # the hollow below it must be taken out along every segment (+3.0 % else)
    "lying_cylinder_long": lambda: Scene("lying_cylinder_long", (Placement(
        product("lying_cylinder", diameter=80.77, length=258.02), -150.53, 50.54, 43.23,
        750619890),)),
    # a tall pouch: circles through its upper flanks turn vertical high above the belt,
    # short of the seams (box 5 and 8 mm short, volume -11 % else)
    "pouch_tall": lambda: Scene("pouch_tall", (Placement(
        product("pouch", length=163.11, width=85.33, height=63.19), -16.13, 16.20, -32.01,
        882519748),)),
    # a lying cylinder at the view's end: the second camera sees one flank further than
    # the first, whose outermost samples then lie inside the fused outline (its hull
    # came out short, and its growth, 1.1 mm all round, made the box 1.0 and 1.2 mm long)
    "lying_cylinder_far": lambda: Scene("lying_cylinder_far", (Placement(
        product("lying_cylinder", diameter=94.08, length=167.92), 146.24, 21.16, 51.61,
        1117375826),)),
    # a tall box near the view's end: the second camera sees a 169 mm wall face on,
    # whose pixels cover no belt (the fused box came out 1.1 mm long)
    "box_tall_wall": lambda: Scene("box_tall_wall", (Placement(
        product("box", length=169.99, width=113.80, height=168.57), -177.50, 42.17, 75.67,
        1302086933),)),
    # a tall narrow box whose bright top saturates along its rim and in stripes: the
    # footprint stopped short of the glare (volume 18 % short with one camera)
    "box_tall_narrow_glare": lambda: Scene("box_tall_narrow_glare", (Placement(
        product("box", length=117.33, width=32.96, height=270.32), 49.06, 58.43, 41.97,
        1966322174),)),
    # a slim tin: the hull of its whole rim's samples lies outside the rim by their noise
    # (a fitted circle 0.33 mm large, +3 % of its volume)
    "tin_slim": lambda: Scene("tin_slim", (Placement(
        product("cylinder", diameter=44.94, height=218.79), -48.73, -64.14, 0.93, 380224387),)),
    # a tall bottle whose neck top saturates: filled from the shoulder around, 4 % short
    "bottle_neck_glare": lambda: Scene("bottle_neck_glare", (Placement(
        product("bottle", diameter=101.5, height=257.13), -100.66, 53.34, 64.47, 475803884),)),
    # a wide pouch whose far flanks are seen down to z = 20 mm: a line through z² put
    # their seams 3 mm too far out (volume +2.3 %)
    "pouch_wide": lambda: Scene("pouch_wide", (Placement(
        product("pouch", length=186.82, width=205.47, height=37.96), -165.41, 69.11, -6.09,
        752587133),)),
    # lying cylinders whose far flank is seen over a short arc only: its own circle put
    # the far side 0.8 and 0.7 mm out (box volume +1.2 and +1.5 % with one camera)
    "lying_cylinder_60": lambda: Scene("lying_cylinder_60", (Placement(
        product("lying_cylinder", diameter=59.71, length=258.11), 152.24, 21.11, -65.21,
        1942236769),)),
    "lying_cylinder_43": lambda: Scene("lying_cylinder_43", (Placement(
        product("lying_cylinder", diameter=42.99, length=213.31), 136.68, -59.68, 39.05,
        91195515),)),
    # a low box with a handle the camera sees the lid under (+1.0 % counted solid)
    "handle_box_low": lambda: Scene("handle_box_low", (Placement(
        product("handle_box", length=183.45, width=134.23, height=66.1, handle_span=95.7,
                handle_diameter=6.12), 78.15, -19.71, -51.29, 826391149),)),
}


@lru_cache(maxsize=None)
def capture_of(name: str, cameras: int = 1, seed: int = 0, model: str = "today"):
    """The capture of a fixed scene through a named imaging model
    (``packscan.sim.IMAGING_MODELS``; "today": the rig's optics alone)."""
    return render_capture(SCENES[name](), default_rig(cameras), seed=seed, imaging=imaging_model(model))
