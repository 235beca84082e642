"""Decoding: N-step phase, masks and the contract's three fringe-order schemes."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from measure_synthetic import coordinate_field, render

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
