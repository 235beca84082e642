"""Imaging models: what each one changes in the images, checked against physics."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from packscan import sim
from packscan.capture.patterns import FlatPattern, default_sequence
from packscan.errors import PackscanError
from packscan.measure.decode import decode_camera
from packscan.sim.supersample import edge_pixels

FLAT = replace(sim.Optics(), prnu=0.0, camera_blur_px=0.0)


def test_the_default_model_is_todays_renderer_bit_for_bit():
    rig = sim.default_rig().scaled_cameras(0.25)
    scene = sim.scene_by_name("box")
    today = sim.render_capture(scene, rig, seed=4)
    same = sim.render_capture(scene, rig, seed=4, imaging=sim.ImagingModel())
    assert sim.ImagingModel().is_default and sim.IMAGING_MODELS["today"].is_default
    assert np.array_equal(today.images["cam0"], same.images["cam0"])
    assert "imaging" not in same.extra["simulator"]


def test_area_integrated_edge_pixels_match_a_four_times_finer_camera_binned():
    """A pixel across the box's outline holds the mean of what its area sees: the 4 x 4
    sub-pixel rays agree with a camera of 4x the resolution binned 4 x 4 (itself
    area-integrated at its own edges), where one central ray per pixel is far off."""
    big = sim.build_rig(optics=FLAT).scaled_cameras(0.5)
    small = big.scaled_cameras(0.25)
    scene = sim.scene_by_name("box")
    pattern = default_sequence(big.projector.size)[8]   # the finest fringes
    w, h = small.cameras[0].size
    fine = sim.SceneRenderer(scene, big, 0, sim.ImagingModel(name="k4", supersample=4)).expected(0, pattern)
    binned = fine.reshape(h, 4, w, 4).mean(axis=(1, 3))
    error = {}
    for k in (1, 4):
        renderer = sim.SceneRenderer(scene, small, 0, sim.ImagingModel(name=f"k{k}", supersample=k))
        edges = edge_pixels(renderer.geometry(0))
        error[k] = np.abs(renderer.expected(0, pattern).ravel()[edges] - binned.ravel()[edges]).mean()
    assert error[4] < 1.0 and error[4] < 0.25 * error[1], error


def test_a_projector_off_its_declared_gamma_shows_its_true_response():
    rig = sim.default_rig().scaled_cameras(0.25)
    scene = sim.scene_by_name("box")
    off = sim.ImagingModel(name="off", gamma_error=0.2)
    declared = sim.ImagingModel(name="declared", declared_gamma=1.2)
    a, b = sim.render_capture(scene, rig, seed=2, imaging=off), sim.render_capture(scene, rig, seed=2, imaging=declared)
    assert a.projector.gamma == 1.0 and b.projector.gamma == pytest.approx(1.2)
    assert np.array_equal(a.images["cam0"], b.images["cam0"])   # the same light, declared otherwise
    assert a.extra["simulator"]["optics"]["projector_gamma"] == pytest.approx(1.2)


def test_ten_bit_images_at_full_scale_decode_as_eight_bit_ones():
    rig = sim.default_rig().scaled_cameras(0.25)
    belt = sim.scene_by_name("belt")
    valid = {}
    for bits in (8, 10):
        capture = sim.render_capture(belt, rig, seed=3, imaging=sim.ImagingModel(name=f"b{bits}", bit_depth=bits,
                                                                               exposure_dn=500.0, sixteen_bit="full"))
        images = capture.images["cam0"]
        assert images.dtype == (np.uint8 if bits == 8 else np.uint16)
        white = images[[i for i, p in enumerate(capture.patterns) if getattr(p, "kind", "") == "white"][0]]
        assert white.max() == np.iinfo(images.dtype).max            # saturates at full scale
        if bits == 10:   # on the sensor's 1024 levels, scaled by 65535 / 1023
            levels = np.unique(np.rint(images.astype(np.float64) * 1023 / 65535))
            assert np.allclose(levels * 65535 / 1023, np.unique(images), atol=0.5)
        valid[bits] = decode_camera(images, capture.patterns, rig.projector.size)["u"].valid.mean()
    assert valid[10] == pytest.approx(valid[8], abs=0.02) and valid[8] > 0.4


def test_one_bounce_lights_a_walls_foot_as_the_belt_in_front_of_it_should():
    """A point at the foot of a Lambertian wall sees the belt before it as a half
    plane (form factor 1/2): it receives ≈ 0.5 x 0.6 (belt albedo) of the belt's own
    irradiance; a belt point far from the box and the box's top receive nothing."""
    rig = sim.build_rig(optics=FLAT)
    scene = sim.Scene("wall", (sim.Placement(sim.product("box", length=200, width=120, height=200), 150, 0, 0.0, 1),))
    model = sim.ImagingModel(name="bounce", interreflection=1.0)
    lit = sim.SceneRenderer(scene, rig, 0, model)
    dark = sim.SceneRenderer(scene, rig, 0, sim.ImagingModel(name="no bounce"))
    white = FlatPattern("white")
    added = lit.expected(0, white) - dark.expected(0, white)
    geo = lit.geometry(0)
    x, z = geo.points[..., 0], geo.points[..., 2]
    foot = (geo.object_index == 0) & (np.abs(x - 50.0) < 0.5) & (z > 2) & (z < 8)
    relative = added[foot] / geo.base[foot]          # irradiance / full white at the belt centre
    assert foot.sum() > 100 and np.median(relative) == pytest.approx(0.5 * 0.6, rel=0.2)
    far = (geo.object_index == -1) & (x < -300)
    top = (geo.object_index == 0) & (z > 199.9)
    assert np.abs(added[far]).max() < 1e-6 and np.abs(added[top]).max() < 1e-6


def test_random_models_stay_in_their_ranges_and_repeat_for_a_seed():
    draws = [sim.draw_imaging_model(np.random.default_rng(5)) for _ in range(2)]
    assert draws[0] == draws[1]
    for m in (sim.draw_imaging_model(np.random.default_rng(s)) for s in range(40)):
        assert 0.3 <= m.camera_blur_px <= 1.5 and abs(m.gamma_error) <= 0.2 and m.supersample == 4
        assert m.bit_depth in (8, 10) and m.projector_psf in ("gaussian", "disc") and m.sixteen_bit == "full"
        assert 600 <= m.projector_focus_mm <= 800 and 0.5 <= m.interreflection <= 1.0


def test_a_bad_model_is_refused_in_one_line():
    with pytest.raises(PackscanError, match="projector_psf 'square'"):
        sim.ImagingModel(name="bad", projector_psf="square")
    with pytest.raises(PackscanError, match="sixteen_bit 'msb'"):
        sim.ImagingModel(name="bad", sixteen_bit="msb")
    with pytest.raises(PackscanError, match="unknown keys colour"):
        sim.imaging.imaging_model_from_dict({"colour": 1})
    with pytest.raises(PackscanError, match="imaging model 'nope': unknown"):
        sim.imaging_model("nope")
