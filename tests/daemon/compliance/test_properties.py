"""Property tests: monotonicity, the guard band's honesty, agreement with hand calculation."""
from __future__ import annotations

from fractions import Fraction

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from packscan.compliance import (
    BoxFigures,
    BoxUncertainty,
    JudgeOptions,
    Product,
    guard_band_decision,
    judge,
    void_ratio_2009,
    void_ratio_2021,
)

dims = st.floats(min_value=10.0, max_value=1000.0, allow_nan=False)
volumes = st.floats(min_value=1e3, max_value=1e9, allow_nan=False)
ks = st.floats(min_value=0.1, max_value=30.0, allow_nan=False)
ratios = st.floats(min_value=-500.0, max_value=100.0, allow_nan=False)
uncertainties = st.floats(min_value=0.0, max_value=50.0, allow_nan=False)
limits = st.sampled_from([10.0, 30.0, 40.0, 45.0, 50.0, 55.0, 60.0, 70.0, 75.0, 85.0])
net = st.floats(min_value=0.01, max_value=5000.0, allow_nan=False)

# the ``recipe`` fixture is a pure factory (conftest.build_recipe): safe to share
PROPS = settings(max_examples=200, deadline=None,
                 suppress_health_check=[HealthCheck.function_scoped_fixture])


@PROPS
@given(vn1=volumes, vn2=volumes, v0=volumes, k=ks)
def test_void_ratio_is_monotonic_in_vn(vn1, vn2, v0, k):
    lo, hi = sorted((vn1, vn2))
    assert void_ratio_2009(lo, v0) <= void_ratio_2009(hi, v0) + 1e-9
    assert void_ratio_2021(lo, [(k, v0)]) <= void_ratio_2021(hi, [(k, v0)]) + 1e-9


@PROPS
@given(x=ratios, u1=uncertainties, extra=uncertainties, limit=limits)
def test_more_uncertainty_never_decides_an_indeterminate(x, u1, extra, limit):
    if guard_band_decision(x, u1, limit) == "indeterminate":
        assert guard_band_decision(x, u1 + extra, limit) == "indeterminate"


@PROPS
@given(x=ratios, u=uncertainties, limit=limits)
def test_guard_band_agrees_with_plain_comparison_when_decided(x, u, limit):
    decided = guard_band_decision(x, u, limit)
    if decided != "indeterminate":
        assert decided == guard_band_decision(x, u, limit, guard_band=False)


@PROPS
@given(l=dims, w=dims, h=dims, u1=st.floats(0.0, 5.0), extra=st.floats(0.0, 5.0), q=net)
def test_more_box_uncertainty_never_decides_an_indeterminate(recipe, l, w, h, u1, extra, q):
    tea = recipe("2021", "tea", q=q)
    box = BoxFigures(l, w, h)
    first = judge(tea, box, BoxUncertainty(u1, u1, u1))
    if first.result == "indeterminate":
        u2 = u1 + extra
        assert judge(tea, box, BoxUncertainty(u2, u2, u2)).result == "indeterminate"


def hand_limit_2021(q: Fraction) -> int:
    # written out from the standard's table, independently of packscan.compliance.rules
    if q <= 1:
        return 85
    if q <= 5:
        return 70
    if q <= 15:
        return 60
    if q <= 30:
        return 50
    if q <= 50:
        return 40
    return 30


@PROPS
@given(l=dims, w=dims, h=dims, q=net, pieces=st.integers(1, 50), k=ks)
def test_2021_agrees_with_hand_calculation(recipe, l, w, h, q, pieces, k):
    v = judge(recipe("2021", "other_food", q=q, pieces=pieces, k=k),
              BoxFigures(l, w, h), None, options=JudgeOptions(guard_band=False))
    vn = Fraction(l) * Fraction(w) * Fraction(h)
    x = (vn - Fraction(k) * pieces * Fraction(q) * 1000) / vn * 100
    assert abs(v.void_ratio - float(x)) <= 1e-9 * max(1.0, abs(float(x)))
    assert v.limit == hand_limit_2021(Fraction(q))
    assert v.result == ("pass" if float(x) <= v.limit + 1e-9 else "fail")


def hand_limit_2009(category: str, q: Fraction) -> int:
    if q <= 30:
        return 75
    if q <= 50:
        return 60
    return {"alcoholic_drink": 55, "pastry": 60, "grain": 10, "health_food": 50,
            "cosmetics": 50, "other_food": 45}[category]


@PROPS
@given(l=dims, w=dims, h=dims, v0=st.floats(1e3, 1e8), q=net, pieces=st.integers(1, 20),
       category=st.sampled_from(["alcoholic_drink", "pastry", "grain", "health_food",
                                 "cosmetics", "other_food"]))
def test_2009_agrees_with_hand_calculation(recipe, l, w, h, v0, q, pieces, category):
    old = recipe("2009", category, products=(Product(q, "g", pieces, v0_mm3=v0),), layers=1)
    v = judge(old, BoxFigures(l, w, h), None, options=JudgeOptions(guard_band=False))
    vn = Fraction(l) * Fraction(w) * Fraction(h)
    x = (vn - Fraction(16, 10) * pieces * Fraction(v0)) / vn * 100
    assert abs(v.void_ratio - float(x)) <= 1e-9 * max(1.0, abs(float(x)))
    assert v.limit == hand_limit_2009(category, Fraction(q))
    rho = float(Fraction(pieces) * Fraction(v0) / vn * 100)
    assert abs(v.plot_ratio - rho) <= 1e-9 * max(1.0, rho)


@PROPS
@given(l=dims, w=dims, q=st.floats(60.0, 2000.0), delta=st.floats(-3.0, 3.0),
       u1=st.floats(0.0, 3.0), extra=st.floats(0.0, 3.0))
def test_near_the_limit_more_uncertainty_never_decides(recipe, l, w, q, delta, u1, extra):
    """Boxes built to have X = 30 % + delta (tea, Q > 50 g: limit 30 %), where the
    guard band matters: h = Σk·V0 / (1 − X/100) / (l·w)."""
    tea = recipe("2021", "tea", q=q)
    h = 13 * q * 1000 / (1 - (30 + delta) / 100) / (l * w)
    box = BoxFigures(l, w, h)
    first = judge(tea, box, BoxUncertainty(u1, u1, u1)).result
    u2 = u1 + extra
    second = judge(tea, box, BoxUncertainty(u2, u2, u2)).result
    if first == "indeterminate":
        assert second == "indeterminate"
    else:
        assert second in (first, "indeterminate")
