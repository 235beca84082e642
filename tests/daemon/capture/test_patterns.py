"""The shared pattern formulas: forward values and their inverses agree."""
import numpy as np
import pytest

from packscan.capture.patterns import (
    FlatPattern,
    GrayPattern,
    PhasePattern,
    beat_period,
    gray_decode,
    gray_encode,
    gray_phase_sequence,
    group_patterns,
    hierarchical_sequence,
    pattern_from_dict,
    pattern_image,
    pattern_to_dict,
    pattern_values,
    phase_set,
    wrapped_phase,
)
from packscan.errors import PackscanError


@pytest.mark.parametrize("steps", [3, 4, 5, 12])
def test_wrapped_phase_inverts_phase_patterns(steps):
    s = np.linspace(0, 1279, 4001).reshape(1, -1)
    period = 37.5
    stack = np.stack([40 + 180 * pattern_values(p, s) for p in phase_set("u", period, steps)])
    phase, modulation, offset = wrapped_phase(stack, list(range(steps)), steps)
    expected = np.mod(2 * np.pi * s / period, 2 * np.pi)
    diff = np.angle(np.exp(1j * (phase - expected)))
    assert np.abs(diff).max() < 2e-4  # OpenCV's phase: under 2e-4 rad (0.0012 projector px at this period)
    assert np.allclose(modulation, 90, atol=1e-3)
    assert np.allclose(offset, 130, atol=1e-3)


def test_wrapped_phase_any_image_order():
    s = np.arange(100.0).reshape(1, -1)
    pats = phase_set("u", 20, 4)[::-1]
    stack = np.stack([pattern_values(p, s) for p in pats])
    phase, _, _ = wrapped_phase(stack, [p.shift for p in pats], 4)
    assert np.allclose(np.angle(np.exp(1j * (phase - 2 * np.pi * s / 20))), 0, atol=2e-4)  # see above


def test_gray_code_roundtrip_and_stripe_index():
    idx = np.arange(128)
    assert (gray_encode(idx) ^ (gray_encode(idx) >> 1)).dtype.kind == "i"
    bits = 7
    s = idx * 10.0 + 3
    planes = np.stack([pattern_values(GrayPattern("u", bits, b, 10.0), s) > 0.5 for b in range(bits)])
    assert np.array_equal(gray_decode(planes), idx)
    inverted = np.stack([pattern_values(GrayPattern("u", bits, b, 10.0, True), s) > 0.5 for b in range(bits)])
    assert np.array_equal(gray_decode(~inverted), idx)


def test_sequences_and_grouping():
    seq = hierarchical_sequence("u", 1280, [1280, 160, 20], steps=4)
    phase_sets, gray_sets, flats = group_patterns(seq)
    assert [p.period for p in phase_sets] == [1280, 160, 20] and not gray_sets and not flats
    seq = gray_phase_sequence("u", 1280, 20, steps=4, complementary=True)
    phase_sets, gray_sets, _ = group_patterns(seq)
    assert gray_sets[0].width == 10 and gray_sets[0].bits == 7
    with pytest.raises(PackscanError, match=r"patterns\[0\].*shifts"):
        group_patterns(phase_set("u", 20, 4)[:3])
    assert beat_period(20, 21) == pytest.approx(420)


def test_gray_sequence_with_finer_sets_as_opencv_style_captures_have():
    seq = gray_phase_sequence("u", 1920, 100, steps=3, complementary=False, inverted_too=True,
                              finer=[200 / 3])
    phase_sets, gray_sets, _ = group_patterns(seq)
    assert [p.period for p in phase_sets] == [100, pytest.approx(66.667, abs=1e-3)]
    assert gray_sets[0].width == 100 and gray_sets[0].bits == 5 and gray_sets[0].inverted_indices
    with pytest.raises(PackscanError, match="finer periods"):
        gray_phase_sequence("u", 1920, 100, finer=[150])


def test_pattern_image_shape_and_gamma():
    img = pattern_image(PhasePattern("v", 16, 4, 1), (64, 32), gamma=2.2)
    assert img.shape == (32, 64) and img.dtype == np.float32
    assert np.allclose(img[:, 0], img[:, 63]) and 0 <= img.min() and img.max() <= 1
    assert pattern_image(FlatPattern("white"), (4, 2)).min() == 1


@pytest.mark.parametrize("d, message", [
    ({"kind": "stripes"}, r"patterns\[0\]\.kind"),
    ({"kind": "phase", "axis": "w", "period": 1, "steps": 4, "shift": 0}, r"\.axis"),
    ({"kind": "phase", "axis": "u", "period": -1, "steps": 4, "shift": 0}, r"\.period"),
    ({"kind": "phase", "axis": "u", "period": 10, "steps": 2, "shift": 0}, r"\.steps"),
    ({"kind": "phase", "axis": "u", "period": 10, "steps": 4, "shift": 4}, r"\.shift"),
    ({"kind": "gray", "axis": "u", "bits": 6, "bit": 6, "width": 30}, r"\.bit:"),
    ({"kind": "gray", "axis": "u", "bits": 6, "bit": 0, "width": 30, "inverted": "no"}, r"\.inverted"),
])
def test_pattern_from_dict_errors(d, message):
    with pytest.raises(PackscanError, match=message):
        pattern_from_dict(d, "patterns[0]")


def test_pattern_dict_roundtrip():
    for p in gray_phase_sequence("v", 800, 16) + [FlatPattern("black")]:
        assert pattern_from_dict(pattern_to_dict(p), "p") == p
