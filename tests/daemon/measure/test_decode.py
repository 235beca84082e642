"""Decoding: N-step phase, masks and the contract's three fringe-order schemes."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from decode_reference import order_jumps, reference_decode, tile_roughness
from measure_synthetic import coordinate_field, ideal_decode, power_response, render, srgb_response

from packscan.capture.patterns import (
    FlatPattern,
    GrayPattern,
    PhasePattern,
    gray_phase_sequence,
    group_patterns,
    heterodyne_sequence,
    hierarchical_sequence,
    phase_set,
    with_flats,
    wrapped_phase,
)
from packscan.errors import PackscanError
from packscan.measure.decode import decode_camera, heterodyne_chain, plan_decoding

SHARED = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "real"
needs_real = pytest.mark.skipif(not SHARED.is_dir(), reason="shared real data (../shared/data/real) is absent")

H, W = 60, 80
EXTENT = (1920, 1080)


def _field(seed=0):
    rng = np.random.default_rng(seed)
    return coordinate_field(H, W, EXTENT[0], rng), coordinate_field(W, H, EXTENT[1], rng).T.copy()


SEQUENCES = {
    "hierarchical-4": hierarchical_sequence("u", 1920, [1920, 240, 30], 4),
    "hierarchical-3": hierarchical_sequence("u", 1920, [2000, 250, 32], 3),
    "gray-complementary-12": gray_phase_sequence("u", 1920, 60, 12, complementary=True),
    "gray-complementary-inverted": gray_phase_sequence("u", 1920, 40, 4, complementary=True, inverted_too=True),
    "heterodyne-3": heterodyne_sequence("u", [24, 26, 28], 4),
    # a Gray code of period-wide cells, then every finer set in turn, whatever the ratio
    "gray-two-period-3": with_flats(gray_phase_sequence("u", 1920, 100, 3, complementary=False,
                                                        inverted_too=True, finer=[200 / 3])),
    "gray-three-period": gray_phase_sequence("u", 1920, 96, 4, complementary=False, finer=[64, 40]),
    "gray-complementary-two-period": gray_phase_sequence("u", 1920, 60, 4, finer=[45]),
    "hierarchical-ratio-1.5": hierarchical_sequence("u", 1920, [1920, 150, 100, 200 / 3], 3),
}


@pytest.mark.parametrize("name", sorted(SEQUENCES))
def test_every_scheme_recovers_the_projector_coordinate(name):
    s_u, _ = _field()
    patterns = SEQUENCES[name]
    images = render(patterns, s_u, noise=0.8)
    dec = decode_camera(images, patterns, EXTENT)["u"]
    assert dec.valid.mean() > 0.98, name
    err = np.abs(dec.s - s_u)[dec.valid]
    finest = dec.finest_period
    fine_set = min(group_patterns(patterns)[0], key=lambda p: p.period)
    assert finest == fine_set.period, name  # every set is used, down to the finest
    fine_mod = wrapped_phase(images[list(fine_set.indices)], fine_set.shifts, fine_set.steps)[1]
    np.testing.assert_allclose(dec.modulation, fine_mod, rtol=1e-6)  # NAME_modulation's source
    assert np.percentile(err, 99) < 0.02 * finest, (name, np.percentile(err, 99))
    assert err.max() < 0.1 * finest, (name, err.max())  # no fringe-order errors


def test_sixteen_bit_images_and_both_axes_least_squares_input():
    s_u, s_v = _field(1)
    patterns = hierarchical_sequence("u", 1920, [1920, 120], 4) + hierarchical_sequence("v", 1080, [1080, 90], 4)
    images = render(patterns, s_u, s_v, noise=0.5, dtype=np.uint16)
    dec = decode_camera(images, patterns, EXTENT)
    assert set(dec) == {"u", "v"}
    for axis, truth in (("u", s_u), ("v", s_v)):
        assert np.nanmax(np.abs(dec[axis].s - truth)) < 0.6


def test_masks_reject_shadow_dark_and_saturated_pixels():
    s_u, _ = _field(2)
    patterns = with_flats(hierarchical_sequence("u", 1920, [1920, 60], 4))
    albedo = np.full((H, W), 0.8)
    albedo[:, :10] = 0.01      # black surface: no modulation
    images = render(patterns, s_u, albedo=albedo, noise=0.5)
    images[:, 20:30, 20:30] = 30  # cast shadow: only ambient light
    images[:, 40:45, 40:50] = np.maximum(images[:, 40:45, 40:50], 250)
    images[:3, 40:45, 40:50] = 255  # saturated
    dec = decode_camera(images, patterns, EXTENT)["u"]
    assert not dec.valid[:, :10].any()
    assert not dec.valid[20:30, 20:30].any()
    assert not dec.valid[40:45, 40:50].any()
    assert np.isnan(dec.s[~dec.valid]).all()
    assert dec.valid[:, 55:].mean() > 0.99


def test_complementary_gray_survives_stripe_edge_code_errors():
    s_u, _ = _field(3)
    patterns = gray_phase_sequence("u", 1920, 60, 4, complementary=True)
    phase_images = [i for i, p in enumerate(patterns) if isinstance(p, PhasePattern)]
    gray_images = [i for i, p in enumerate(patterns) if isinstance(p, GrayPattern)]
    # the code is read up to 8 px (0.27 of a stripe) off: neighbour stripes near every edge
    jitter = np.random.default_rng(5).uniform(-8, 8, s_u.shape)
    images = render(patterns, s_u, noise=0.3)
    images[gray_images] = render([patterns[i] for i in gray_images], s_u + jitter, noise=0.3)
    assert images[phase_images].shape[0] == 4
    dec = decode_camera(images, patterns, EXTENT)["u"]
    assert dec.valid.all()
    assert np.abs(dec.s - s_u).max() < 1.0


def test_plain_gray_code_orders_fringes_with_errors_only_at_stripe_edges():
    s_u, _ = _field(4)
    patterns = with_flats(gray_phase_sequence("u", 1920, 32, 5, complementary=False))
    dec = decode_camera(render(patterns, s_u, noise=0.5), patterns, EXTENT)["u"]
    wrong = np.abs(dec.s - s_u) > 1.0
    assert wrong.mean() < 0.01
    edge_distance = np.abs(s_u / 32.0 - np.rint(s_u / 32.0)) * 32.0
    assert (edge_distance[wrong] < 1.0).all()


def test_heterodyne_chain_reaches_the_extent():
    chain = heterodyne_chain([24.0, 26.0, 28.0], 1920)
    assert chain[0][0] >= 1920 and chain[-1][0] == 24.0
    assert heterodyne_chain([24.0, 48.0], 1920) is None


@pytest.mark.parametrize("patterns, words", [
    (phase_set("u", 30, 4), "neither hierarchically"),
    (phase_set("u", 60, 4) + [GrayPattern("u", 3, b, 45.0) for b in range(3)], "neither the period"),
    ([GrayPattern("u", 3, b, 30.0) for b in range(3)] + [FlatPattern("white")], "needs a phase set"),
])
def test_undecodable_sequences_give_one_line_errors(patterns, words):
    with pytest.raises(PackscanError) as err:
        plan_decoding(patterns, EXTENT)
    assert words in str(err.value) and "\n" not in str(err.value)


def _well_modulated(images, patterns, level=20.0):
    good = np.ones(images.shape[1:], bool)
    for pset in group_patterns(patterns)[0]:
        good &= wrapped_phase(images[list(pset.indices)], pset.shifts, pset.steps)[1] >= level
    return good


@needs_real
@pytest.mark.parametrize("name", ["cpsd_plane", "cpsd_object"])
def test_real_hierarchical_unwrapping_matches_the_authors_phase(name):
    from packscan.capture import read_capture

    capture = read_capture(SHARED / name)
    images = capture.images["cam0"]
    dec = decode_camera(images, capture.patterns, capture.projector.size)["u"]
    reference = np.load(SHARED / name / "reference_phase.npy")
    ours = dec.s * np.float32(2 * np.pi / 16.0)  # the finest period is 16 px
    good = _well_modulated(images, capture.patterns)
    agree = np.abs(ours - reference) < 0.05  # NaN (invalid) compares False
    assert (agree & good).sum() / good.sum() >= 0.99


# ---------------------------------------------------------- projector response off the declared one
GRAY_TWO_PERIOD = with_flats(gray_phase_sequence("u", 1920, 100, 3, complementary=False,
                                                 inverted_too=True, finer=[200 / 3]))
RESPONSES = {  # name: (true response, declared gamma)
    "kamino-like 0.93 v^2.5 + 0.02, declared linear": (power_response(2.5, 0.93, 0.02), 1.0),
    "gamma 2.0 declared 2.2": (power_response(2.0), 2.2),
    "sRGB curve declared 2.2": (srgb_response, 2.2),
    "gamma 2.5 with a bump, declared linear": (lambda v: 0.9 * v ** 2.5 + 0.05 * np.sin(np.pi * v) ** 2, 1.0),
}


def _gray_two_period_scene(response, seed=0):
    """A Gray + two-period 3-step capture whose pixels each integrate 1.5 projector px
    (soft Gray edges): (truth, images)."""
    s_u = coordinate_field(120, 160, EXTENT[0], np.random.default_rng(seed))
    images = render(GRAY_TWO_PERIOD, s_u, response=response, footprint=1.5, noise=0.8,
                    rng=np.random.default_rng(seed + 1))
    return s_u, images


@pytest.mark.parametrize("name", sorted(RESPONSES))
def test_gray_two_period_decode_under_a_wrong_gamma_meets_the_ideal_decode(name):
    response, declared = RESPONSES[name]
    s_u, images = _gray_two_period_scene(response)
    dec = decode_camera(images, GRAY_TWO_PERIOD, EXTENT, gamma=declared)["u"]
    ideal, modulation = ideal_decode(images, GRAY_TWO_PERIOD, s_u, "u", response)
    good = modulation >= 20.0  # well modulated
    assert dec.valid[good].mean() > 0.99
    assert np.mean(np.abs(dec.s - ideal)[good] < 0.5) >= 0.98, name  # NaN counts as a miss
    order_error = good & (np.abs(dec.s - s_u) > 0.25 * dec.finest_period)
    at_edges = np.abs(np.mod(s_u + 50.0, 100.0) - 50.0) < 2.0  # within 2 px of a Gray stripe edge
    assert order_error.mean() < 0.001 and order_error[at_edges].mean() < 0.001, name


def test_the_fitted_response_is_a_diagnostic_and_replaces_a_wrong_gamma_only():
    wrong = decode_camera(_gray_two_period_scene(power_response(2.5, 0.93, 0.02))[1], GRAY_TWO_PERIOD, EXTENT)["u"]
    assert wrong.response.used and abs(wrong.response.gamma - 2.5) < 0.05
    assert wrong.gamma == wrong.response.gamma and wrong.response.rms < 0.5 * wrong.response.rms_declared
    right = decode_camera(_gray_two_period_scene(power_response(2.2))[1], GRAY_TWO_PERIOD, EXTENT, gamma=2.2)["u"]
    assert not right.response.used and right.gamma == 2.2 and abs(right.response.gamma - 2.2) < 0.05
    assert right.refinement_px == 0.0


def test_a_response_off_any_power_law_is_refined_by_the_two_sets_harmonics():
    response, declared = RESPONSES["gamma 2.5 with a bump, declared linear"]
    s_u, images = _gray_two_period_scene(response)
    dec = decode_camera(images, GRAY_TWO_PERIOD, EXTENT, gamma=declared)["u"]
    assert dec.refinement_px > 0.2  # the power law alone leaves a ripple this large
    ideal, modulation = ideal_decode(images, GRAY_TWO_PERIOD, s_u, "u", response)
    assert np.percentile(np.abs(dec.s - ideal)[modulation >= 20.0], 99) < 0.1


def test_the_declared_gamma_is_honoured_without_flat_frames():
    s_u, _ = _field(6)
    patterns = gray_phase_sequence("u", 1920, 60, 3, complementary=True)  # no white, no black
    images = render(patterns, s_u, response=power_response(2.2), noise=0.5)
    declared = decode_camera(images, patterns, EXTENT, gamma=2.2)["u"]
    assert declared.response is None and declared.gamma == 2.2
    assert np.percentile(np.abs(declared.s - s_u)[declared.valid], 99) < 0.3
    ignored = decode_camera(images, patterns, EXTENT)["u"]  # as if linear: a ripple of px
    assert np.percentile(np.abs(ignored.s - s_u)[ignored.valid], 99) > 1.0


def test_a_single_set_under_plain_gray_corrects_stripe_edges_from_its_neighbours():
    s_u, _ = _field(7)
    patterns = with_flats(gray_phase_sequence("u", 1920, 32, 4, complementary=False, inverted_too=True))
    images = render(patterns, s_u, noise=0.8, footprint=2.0)  # soft edges: the code slips there
    dec = decode_camera(images, patterns, EXTENT)["u"]
    assert dec.valid.mean() > 0.97
    assert np.mean(np.abs(dec.s - s_u)[dec.valid] > 8.0) < 0.001


@needs_real
def test_real_gray_two_period_capture_decodes_at_its_finest_set():
    """kamino_object2: Gray code of 100 px cells, 3-step sets at 100 and 66.7 px, a
    projector response near 0.93 v^2.5 + 0.02 declared linear. Before: only the 100 px
    set, 1 % of pixels a period off at Gray edges, a ripple of several px."""
    from packscan.capture import read_capture

    capture = read_capture(SHARED / "kamino_object2")
    images = capture.images["cam0"][:, 400:1100, 200:1300]  # the white mug, the wall, the box (a third)
    decoded = decode_camera(images, capture.patterns, capture.projector.size, gamma=capture.projector.gamma)
    phase_sets = group_patterns(capture.patterns)[0]
    for axis, dec in decoded.items():
        fine = min((p for p in phase_sets if p.axis == axis), key=lambda p: p.period)
        assert dec.finest_period == fine.period
        np.testing.assert_allclose(dec.modulation, wrapped_phase(images[list(fine.indices)], fine.shifts,
                                                                 fine.steps)[1], rtol=1e-6)
        assert dec.response.used and 2.3 < dec.response.gamma < 2.9, dec.response
        assert order_jumps(dec.s, fine.period) < 5e-4  # main: 7e-3 (the rest: mixed pixels on rims)
    reference = reference_decode(images, capture.patterns, "u")
    ours = decoded["u"].s
    both = np.isfinite(ours) & reference.good
    assert both.sum() > 0.4 * both.size
    assert np.mean(np.abs(ours - reference.s)[both] < 0.5) >= 0.98
    common = np.where(both, ours, np.nan)
    assert tile_roughness(common) < min(0.35, tile_roughness(np.where(both, reference.s, np.nan)) + 0.05)


@needs_real
def test_real_gray_two_period_decode_output_follows_the_contract():
    from packscan.capture import read_capture
    from packscan.measure import decode_capture

    capture = read_capture(SHARED / "kamino_object2")
    arrays = decode_capture(capture)
    assert set(arrays) == {"cam0_u", "cam0_v", "cam0_modulation"}
    images = capture.images["cam0"]
    fine = min(group_patterns(capture.patterns)[0], key=lambda p: p.period)  # 66.7 px
    expected = wrapped_phase(images[list(fine.indices)], fine.shifts, fine.steps)[1]
    np.testing.assert_allclose(arrays["cam0_modulation"], expected, rtol=1e-6)
    for axis, extent in (("u", 1920), ("v", 1080)):
        s = arrays[f"cam0_{axis}"]
        assert s.dtype == np.float32 and s.shape == images.shape[1:]
        assert 0.5 < np.isfinite(s).mean() and np.nanmin(s) >= -0.5 and np.nanmax(s) < extent
