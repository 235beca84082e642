"""Rendering: determinism, the pattern lookup, radiometry, shadows, noise and bit depth
(small renders of the default geometry)."""
from dataclasses import replace

import numpy as np
import pytest

from packscan import sim
from packscan.capture.patterns import FlatPattern, PhasePattern, default_sequence, pattern_values

WHITE, BLACK = FlatPattern("white"), FlatPattern("black")


def small_rig(n=1, factor=0.25, **optics):
    rig = sim.default_rig(n).scaled_cameras(factor)
    return sim.Rig(rig.projector, rig.cameras, replace(rig.optics, **optics)) if optics else rig


def test_deterministic_for_a_seed():
    rig = small_rig()
    scene = sim.scene_by_name("gift_box")
    a = sim.render_capture(scene, rig, seed=5).images["cam0"]
    b = sim.render_capture(scene, rig, seed=5).images["cam0"]
    c = sim.render_capture(scene, rig, seed=6).images["cam0"]
    np.testing.assert_array_equal(a, b)
    assert np.any(a != c)
    # the noise-free part does not depend on the seed
    assert abs(a.astype(float).mean() - c.astype(float).mean()) < 0.1


def test_each_frame_has_fresh_noise():
    renderer = sim.SceneRenderer(sim.scene_by_name("belt"), small_rig(), seed=1)
    first, second = renderer.image(0, WHITE), renderer.image(0, WHITE)
    assert np.any(first != second)
    diff = first.astype(float) - second
    lit = renderer.geometry(0).lit
    # shot + read noise of a ~100 DN pixel: sqrt(100 / 23.5 + 0.49) ~ 2.2 DN per frame
    assert 1.0 < diff[lit].std() / np.sqrt(2) < 3.5


def test_pattern_value_at_the_projector_coordinate_with_gamma():
    """(I - black) / (white - black) is the projected value ** gamma at the pixel's
    projector column (a coarse period, where blur does not matter)."""
    gamma = 2.2
    rig = small_rig(projector_gamma=gamma, camera_blur_px=0.0)
    renderer = sim.SceneRenderer(sim.scene_by_name("box"), rig)
    geo = renderer.geometry(0)
    white, black = renderer.expected(0, WHITE), renderer.expected(0, BLACK)
    pw, ph = rig.projector.size
    inside = (geo.u > 5) & (geo.u < pw - 6) & (geo.v > 5) & (geo.v < ph - 6)  # not the frame's blurred edge
    lit = geo.lit & (white - black > 5) & inside
    for pattern, s in ((PhasePattern("u", 1408.0, 4, 1), geo.u), (PhasePattern("v", 900.0, 3, 2), geo.v)):
        # only where lit: elsewhere white equals black (0/0)
        ratio = (renderer.expected(0, pattern)[lit] - black[lit]) / (white[lit] - black[lit])
        expect = pattern_values(pattern, np.rint(s[lit])) ** gamma
        np.testing.assert_allclose(ratio, expect, atol=0.01, err_msg=pattern.axis)


def test_shadowed_and_unlit_pixels_get_ambient_only():
    rig = small_rig(camera_blur_px=0.0)
    renderer = sim.SceneRenderer(sim.scene_by_name("box_large"), rig)
    geo = renderer.geometry(0)
    dark = geo.hit & ~geo.lit
    assert dark.sum() > 100  # the carton's side faces and the belt beyond the projector
    white, black = renderer.expected(0, WHITE), renderer.expected(0, BLACK)
    np.testing.assert_allclose(white[dark], black[dark])
    assert np.all(black[geo.hit] > 0)  # ambient light everywhere


def test_closer_surfaces_are_brighter_inverse_square():
    """Radiometry: a surface 150 mm closer to the projector gets ~(800/650)² more light
    per unit albedo."""
    rig = small_rig(camera_blur_px=0.0, vignetting_power=0.0)
    renderer = sim.SceneRenderer(sim.scene_by_name("box_large"), rig)
    geo = renderer.geometry(0)
    gain_per_albedo = geo.gain / np.maximum(geo.offset / rig.optics.ambient / rig.optics.exposure_dn, 1e-9)
    top = (geo.object_index == 0) & (np.abs(geo.points[..., 2] - 150) < 1e-3) & geo.lit
    centre_top = top & (np.hypot(geo.points[..., 0], geo.points[..., 1]) < 40)
    assert np.median(gain_per_albedo[centre_top]) / rig.optics.exposure_dn == pytest.approx(
        (800 / 650) ** 2, rel=0.01)


def test_saturation_and_bit_depth():
    scene = sim.scene_by_name("box")
    hot = sim.SceneRenderer(scene, small_rig(exposure_dn=2000.0))
    assert hot.image(0, WHITE).max() == 255
    deep = sim.SceneRenderer(scene, small_rig(bit_depth=12))
    image = deep.image(0, WHITE)
    assert image.dtype == np.uint16 and 255 < image.max() <= 4095


def test_defocus_lowers_fine_fringe_contrast():
    def modulation(defocus):
        rig = small_rig(projector_defocus_px=defocus, projector_aperture_mm=0.0, camera_blur_px=0.0)
        r = sim.SceneRenderer(sim.scene_by_name("belt"), rig)
        stack = np.stack([r.expected(0, PhasePattern("u", 12.0, 4, n)) for n in range(4)])
        lit = r.geometry(0).lit
        return float(np.median((stack.max(0) - stack.min(0))[lit] / r.expected(0, WHITE)[lit]))

    sharp, blurred = modulation(0.3), modulation(2.5)
    # a Gaussian of sigma s passes exp(-2 pi² s² / P²) of a period-P fringe
    assert blurred / sharp == pytest.approx(np.exp(-2 * np.pi ** 2 * (2.5 ** 2 - 0.3 ** 2) / 144), rel=0.15)


def test_every_builtin_scene_is_fully_in_view():
    from packscan.sim.scene import in_view

    rig = sim.default_rig(2)
    for name in sim.builtin_scene_names():
        assert all(in_view(p, rig) for p in sim.scene_by_name(name).placements), name


def test_every_builtin_scene_renders_its_objects():
    rig = small_rig(2, factor=0.1)
    for name in sim.builtin_scene_names():
        scene = sim.scene_by_name(name)
        renderer = sim.SceneRenderer(scene, rig)
        for ci in (0, 1):
            seen = renderer.geometry(ci).object_index
            for i in range(len(scene.placements)):
                assert (seen == i).sum() > 3, (name, ci, i)
        assert renderer.image(0, default_sequence(rig.projector.size)[8]).shape == (80, 128)


def test_random_scenes_are_reproducible_and_inside_the_field():
    from packscan.sim.scene import in_view

    a = sim.random_scene(np.random.default_rng(9))
    b = sim.random_scene(np.random.default_rng(9))
    assert a.truth() == b.truth()
    rng = np.random.default_rng(1)
    rig = sim.default_rig(2)
    types, longest = set(), 0.0
    for _ in range(80):
        scene = sim.random_scene(rng)
        (p,) = scene.placements
        types.add(p.product.type)
        longest = max(longest, p.truth()["length"])
        assert in_view(p, rig)
    assert len(types) >= 6 and longest > 380


def test_random_scene_is_fully_seen():
    """Every cuboid corner of a random scene is in view: the rendered object never
    touches the image border or the projector frame's edge."""
    rig = small_rig(2, factor=0.1)
    rng = np.random.default_rng(4)
    for _ in range(5):
        renderer = sim.SceneRenderer(sim.random_scene(rng), rig)
        for ci in (0, 1):
            seen = renderer.geometry(ci).object_index == 0
            assert seen.sum() > 3
            assert not (seen[0].any() or seen[-1].any() or seen[:, 0].any() or seen[:, -1].any())


def test_unknown_scene_is_one_line():
    from packscan.errors import PackscanError

    with pytest.raises(PackscanError) as err:
        sim.scene_by_name("no-such-scene")
    assert "no-such-scene" in str(err.value) and "box" in str(err.value)


def test_a_tilted_board_renders_with_its_printed_albedo():
    """The calibration hook: a board held 300 mm above the belt, tilted 20° about x,
    printed dark where x < 0; pixels land on the tilted plane with that albedo."""
    import math

    tilt = math.radians(20)
    # board frame: +z into the board; face up towards the cameras => board z = -world z
    R = np.array([[1, 0, 0], [0, -math.cos(tilt), math.sin(tilt)], [0, -math.sin(tilt), -math.cos(tilt)]])
    board = sim.Board((-150, 150, -100, 100), R, np.array([0.0, 0.0, 300.0]),
                      lambda xy: np.where(xy[:, 0] < 0, 0.2, 0.8))
    scene = sim.Scene("board", boards=(board,))
    renderer = sim.SceneRenderer(scene, small_rig(camera_blur_px=0.0))
    geo = renderer.geometry(0)
    on = geo.object_index == 0
    assert on.sum() > 500
    local = (geo.points[on].astype(float) - board.t) @ R
    face = np.abs(local[:, 2]) < 1e-2
    assert face.mean() > 0.95
    white, black = renderer.expected(0, WHITE)[on][face], renderer.expected(0, BLACK)[on][face]
    x = local[face, 0]
    dark, bright = (x < -5) & (x > -30), (x > 5) & (x < 30)  # close pairs: same light
    ratio = np.median((white - black)[bright]) / np.median((white - black)[dark])
    assert ratio == pytest.approx(4.0, rel=0.05)
    assert scene.truth()["boards"][0]["t"] == [0.0, 0.0, 300.0]


def test_casting_only_near_objects_equals_casting_every_pixel(monkeypatch):
    """The per-camera empty-belt cache plus rays cast only inside the objects' image
    regions give the same geometry as casting every pixel."""
    import packscan.sim.cast as cast

    rig = small_rig(2, factor=0.2)
    scene = sim.scene_by_name("two_boxes")
    fast = sim.SceneRenderer(scene, rig).geometry(1)
    monkeypatch.setattr(cast, "_roi_mask", lambda *args: None)
    full = sim.SceneRenderer(scene, rig).geometry(1)
    np.testing.assert_array_equal(fast.object_index, full.object_index)
    np.testing.assert_array_equal(fast.lit, full.lit)
    for name in ("points", "u", "v", "gain", "offset", "level_u", "level_v", "map_u"):
        np.testing.assert_allclose(getattr(fast, name), getattr(full, name), rtol=1e-5, atol=1e-3,
                                   err_msg=name)


def test_projector_black_is_not_perfectly_dark():
    """A DLP's 'black' still lets 1/contrast of its light through."""
    rig = small_rig(camera_blur_px=0.0, projector_contrast=500.0)
    renderer = sim.SceneRenderer(sim.scene_by_name("belt"), rig)
    geo = renderer.geometry(0)
    lit = geo.lit
    black = renderer.expected(0, BLACK)
    np.testing.assert_allclose(black[lit], geo.offset[lit] + geo.gain[lit] / 500.0, rtol=1e-5)
