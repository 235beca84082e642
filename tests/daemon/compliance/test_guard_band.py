"""The ISO 14253-1 guard band, uncertainty propagation, reasons and PLC codes."""
from __future__ import annotations

import math

import pytest

from packscan.compliance import JudgeOptions, SizeRange, guard_band_decision, judge, plc_reasons

GUARDED = JudgeOptions(guard_band=True)
PLAIN = JudgeOptions(guard_band=False)
TEA_KV0 = 13 * 250 * 1000.0  # tea 250 g, k = 13: Σ k·V0 = 3 250 000 mm³


def hand_u_2021(l, w, h, u, kv0, correlated=True):
    """U(X) = Σk·V0 · U(Vn) / Vn² × 100, U(Vn) = Vn · Σ(u/dim) (correlated, the default)
    or Vn · √Σ(u/dim)² (independent)."""
    vn = l * w * h
    rel = (u / l, u / w, u / h)
    u_vn = vn * (sum(rel) if correlated else math.sqrt(sum(r * r for r in rel)))
    return 100 * kv0 * u_vn / vn ** 2


GUARD_BAND_CASES = [
    # L, W, H (mm), U per dimension (mm), X (%), expected result, reasons, VERDICT
    # 4 500 000 mm³: X = 27.78 %, U = 1.41 pp, X + U = 29.19 <= 30 -> pass
    (250, 180, 100, 1.0, 27.777778, "pass", [], 1),
    # 4 625 000 mm³: X = 29.73 %, U = 1.36: 28.4 < 30 < 31.1 -> indeterminate
    (250, 185, 100, 1.0, 29.729730, "indeterminate", ["void_ratio_within_uncertainty"], 3),
    # 5 000 000 mm³: X = 35 %, U = 1.24, X − U = 33.8 > 30 -> fail
    (250, 200, 100, 1.0, 35.0, "fail", ["void_ratio_over_limit"], 2),
    # the same near-limit box measured 10× better: U = 0.136, X + U = 29.87 <= 30 -> pass
    (250, 185, 100, 0.1, 29.729730, "pass", [], 1),
]


@pytest.mark.parametrize("l,w,h,u,x,result,reasons,plc", GUARD_BAND_CASES)
def test_three_outcomes(recipe, box, unc, l, w, h, u, x, result, reasons, plc):
    v = judge(recipe("2021", "tea", q=250.0), box(l, w, h), unc(u), options=GUARDED)
    assert v.void_ratio == pytest.approx(x, abs=1e-6)
    assert v.uncertainty == pytest.approx(hand_u_2021(l, w, h, u, TEA_KV0), rel=1e-12)
    assert v.result == result and v.reasons == reasons
    j = v.to_json()
    assert j["plc_verdict"] == plc
    assert j["plc_reasons"] == (1 if reasons else 0)
    assert j["uncertainty"] == pytest.approx(v.uncertainty, abs=1e-6)


def test_worked_uncertainty_2021(recipe, box, unc):
    """250 × 180 × 100 mm, U = 1 mm each.
    Correlated: U(Vn)/Vn = 1/250 + 1/180 + 1/100 = 1.9556 %, U(Vn) = 88 000 mm³;
    U(X) = 3 250 000 × 88 000 / 4 500 000² × 100 = 1.4123 pp.
    Independent: U(Vn)/Vn = √(1/250² + 1/180² + 1/100²) = 1.2119 %, U(Vn) = 54 534 mm³;
    U(X) = 3 250 000 × 54 534 / 4 500 000² × 100 = 0.8752 pp."""
    assert hand_u_2021(250, 180, 100, 1, TEA_KV0) == pytest.approx(1.41235, abs=1e-4)
    assert hand_u_2021(250, 180, 100, 1, TEA_KV0, False) == pytest.approx(0.87525, abs=1e-4)
    tea = recipe("2021", "tea", q=250.0)
    v = judge(tea, box(250, 180, 100), unc(1.0), options=JudgeOptions(dimensions="independent"))
    assert v.uncertainty == pytest.approx(hand_u_2021(250, 180, 100, 1, TEA_KV0, False), rel=1e-12)
    assert v.to_json()["dimension_errors"] == "independent"


def test_worked_uncertainty_2009(recipe, box, unc):
    """Pastry V0 = 1 440 000 ± 14 400 mm³, box 300 × 200 × 80 ± 1 mm (4 800 000 mm³):
    U(Vn) = 4.8e6 × (1/300 + 1/200 + 1/80) = 100 000 mm³;
    U(X) = 100 × 1.6 × √((1.44e6 × 100 000 / 4.8e6²)² + (14 400 / 4.8e6)²)
         = 160 × √(0.00625² + 0.0030²) = 1.1092 pp. X = 52 %: 53.11 <= 60 -> pass.
    (V0 and Vn are combined as independent: a shared scale error would cancel in the
    ratio, so this is the larger estimate.)"""
    r = recipe("2009", "pastry", q=60.0, pieces=6, v0=240000.0, u_v0=2400.0)
    v = judge(r, box(300, 200, 80), unc(1.0), options=GUARDED)
    assert v.figures["u_v0_mm3"] == pytest.approx(14400.0)
    assert v.figures["u_vn_mm3"] == pytest.approx(100000.0)
    assert v.uncertainty == pytest.approx(1.10923, abs=1e-4)
    assert v.result == "pass"


def test_plain_comparison_ignores_uncertainty(recipe, box, unc):
    v = judge(recipe("2021", "tea", q=250.0), box(250, 185, 100), unc(1.0), options=PLAIN)
    assert v.result == "pass" and v.uncertainty is not None and not v.to_json()["guard_band"]


def test_missing_uncertainty_is_stated(recipe, box):
    # guard band on: no pass can be proven; the verdict says why
    v = judge(recipe("2021", "tea", q=250.0), box(250, 180, 100), None, options=GUARDED)
    assert v.result == "indeterminate" and v.reasons == ["uncertainty_unknown"]
    assert v.uncertainty is None
    assert any("no uncertainty" in n for n in v.notes)
    assert v.to_json()["plc_verdict"] == 3
    # guard band off: zero uncertainty is what the user asked for
    v = judge(recipe("2021", "tea", q=250.0), box(250, 180, 100), None, options=PLAIN)
    assert v.result == "pass"


DECISIONS = [  # X, U, limit, guard band, expected
    (29.0, 1.0, 30.0, True, "pass"),            # X + U = limit exactly: pass
    (31.0, 1.0, 30.0, True, "indeterminate"),   # X − U = limit exactly: not > limit
    (31.0001, 1.0, 30.0, True, "fail"),
    (30.0, 0.0, 30.0, True, "pass"),
    (30.0, 5.0, 30.0, False, "pass"),
    (30.0001, 0.0, 30.0, False, "fail"),
    (10.0, None, 30.0, True, "indeterminate"),
]


@pytest.mark.parametrize("x,u,limit,guard,expected", DECISIONS)
def test_decision_rule(x, u, limit, guard, expected):
    assert guard_band_decision(x, u, limit, guard) == expected


def test_failing_layers_beat_an_indeterminate_void_ratio(recipe, box, unc):
    v = judge(recipe("2021", "tea", q=250.0, layers=5), box(250, 185, 100), unc(1.0),
              options=GUARDED)
    assert v.result == "fail"
    assert v.reasons == ["void_ratio_within_uncertainty", "layers_over_limit"]
    assert v.to_json()["plc_reasons"] == 0b11


def test_out_of_range_is_no_verdict(recipe, box, unc):
    size = SizeRange((200.0, 260.0), (150.0, 200.0), (80.0, 120.0))
    r = recipe("2021", "tea", q=250.0, size_range=size)
    assert judge(r, box(250, 180, 100), unc(1.0)).result == "pass"
    v = judge(r, box(400, 180, 100), unc(1.0))
    assert v.result == "invalid" and v.reasons == ["object_out_of_range"]
    assert "length 400 mm not in [200, 260]" in v.notes
    j = v.to_json()
    assert j["plc_verdict"] == 4 and j["plc_reasons"] == 1 << 4
    assert j["void_ratio"] is not None  # the figures are still reported


def test_no_object_is_no_verdict(recipe, box):
    v = judge(recipe("2021", "tea"), box(0, 100, 100), None)
    assert v.result == "invalid" and v.to_json()["plc_reasons"] == 1 << 3


def test_reason_bits():
    assert plc_reasons(["device_fault", "recipe_invalid"]) == 0b100100
