"""Today's accuracy targets on fixed scenes under three more imaging models.

A real lens and sensor are not the simulator's default model, so the figures must
hold across models (``packscan.sim.IMAGING_MODELS``): ``sharp`` (0.3 px PSF, 4 x 4
area-integrated edge pixels, projector response 0.2 above its declared gamma, one
diffuse bounce, 10-bit), ``soft`` (1.5 px PSF with a 2 % halo, a dim exposure, the
projector focused 180 mm above the belt with a wide aperture and a pillbox blur,
response 0.2 below its gamma, 8-bit) and ``video`` (a projector declared at gamma 2.2
whose response is 2.35, 0.8 px PSF). The checks are ``test_measure_sim``'s.

Where a target does not hold today the case is marked (strict: it fails once it
passes, so the mark goes when the measurement is fixed) with the figure measured.
"""
from __future__ import annotations

import pytest
from measure_checks import check_box, check_handle_box, check_upright_cylinder
from measure_scenes import capture_of

from packscan.measure import measure_capture

MODELS = ["sharp", "soft", "video"]
BOXES = ["box_200_yaw12", "box_200_yaw0", "box_50_yaw20", "box_450_yaw8", "box_300_yaw-35"]
CHECKS = {**{name: check_box for name in BOXES}, "tin": check_upright_cylinder, "handle_box": check_handle_box}

# (model, scene) -> what misses its target today (measured before any change to measure/)
MISSES = {
    ("sharp", "box_450_yaw8"): "L +0.79 mm, beyond its U95 0.67 mm (+0.1)",
    ("soft", "box_200_yaw12"): "L -0.98 mm beyond its U95 0.82 mm; points up to 1 mm outside the box",
    ("soft", "box_50_yaw20"): "W -1.25 mm; box volume -3.6 %, object volume -6.0 %",
    ("soft", "box_450_yaw8"): "H +1.02 mm; box volume +1.9 %",
    ("soft", "box_300_yaw-35"): "L +13.2 mm, W +4.9 mm: 23 stray points 3-13 mm beyond the outline "
                                "(fringe orders off by one at its blurred edges)",
    ("video", "box_200_yaw0"): "L +0.96 mm beyond its U95 0.65 mm; box volume +1.3 %",
}


def _cases():
    for model in MODELS:
        for name in CHECKS:
            miss = MISSES.get((model, name))
            marks = [pytest.mark.xfail(strict=True, reason=f"not met today: {miss}")] if miss else []
            yield pytest.param(model, name, marks=marks, id=f"{model}-{name}")


@pytest.mark.parametrize("model,name", list(_cases()))
def test_fixed_scenes_meet_todays_targets_under_other_imaging_models(model, name):
    capture = capture_of(name, 1, 0, model)
    m = measure_capture(capture)
    CHECKS[name](m, capture.truth["objects"][0], m.to_json()["box"])
