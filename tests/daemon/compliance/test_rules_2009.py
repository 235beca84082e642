"""GB 23350-2009: every category, the small-content rule, layers, eq. (1) worked out."""
from __future__ import annotations

import pytest

from packscan.compliance import JudgeOptions, Product, judge, rules, void_ratio_2009

PLAIN = JudgeOptions(guard_band=False)

CATEGORY_LIMITS = [  # category, limit % (Q = 100 g: no small-content rule)
    ("alcoholic_drink", 55.0),
    ("pastry", 60.0),
    ("grain", 10.0),
    ("health_food", 50.0),
    ("cosmetics", 50.0),
    ("other_food", 45.0),
]


@pytest.mark.parametrize("category,limit", CATEGORY_LIMITS)
def test_category_limit(recipe, box, category, limit):
    v = judge(recipe("2009", category, q=100.0, v0=1.0e6), box(200, 100, 100), None,
              options=PLAIN)
    assert v.limit == limit
    assert "category" in v.limit_basis


def test_every_2009_category_is_covered():
    assert {c for c, _ in CATEGORY_LIMITS} == set(rules.CATEGORIES_2009)


SMALL_CONTENT = [  # category, largest single net content, unit, expected limit %
    ("other_food", 0.5, "g", 75.0),
    ("other_food", 30.0, "g", 75.0),        # on the edge: "not greater than 30"
    ("other_food", 30.001, "g", 60.0),      # just beyond
    ("cosmetics", 30.0, "mL", 75.0),
    ("grain", 30.0, "g", 75.0),             # the note replaces the category limit
    ("alcoholic_drink", 50.0, "mL", 60.0),  # on the edge: "not more than 50"
    ("alcoholic_drink", 50.001, "mL", 55.0),  # just beyond: category limit again
    ("pastry", 50.001, "g", 60.0),
    ("health_food", 50.001, "g", 50.0),
    ("other_food", 0.03, "kg", 75.0),       # 0.03 kg = 30 g exactly
    ("other_food", 0.05, "L", 60.0),        # 0.05 L = 50 mL exactly
]


@pytest.mark.parametrize("category,q,unit,limit", SMALL_CONTENT)
def test_small_content_rule(recipe, box, category, q, unit, limit):
    v = judge(recipe("2009", category, q=q, unit=unit, v0=1.0e4), box(100, 50, 20), None,
              options=PLAIN)
    assert v.limit == limit


def test_small_content_uses_the_largest_piece(recipe, box):
    # "when ALL single net contents are <= 30": one 40 g piece beside 20 g ones -> 60 %
    products = (Product(20.0, "g", 3, v0_mm3=1e4), Product(40.0, "g", 1, v0_mm3=2e4))
    v = judge(recipe("2009", "other_food", products=products), box(100, 100, 50), None,
              options=PLAIN)
    assert v.limit == 60.0
    products = (Product(20.0, "g", 3, v0_mm3=1e4), Product(60.0, "g", 1, v0_mm3=2e4))
    v = judge(recipe("2009", "other_food", products=products), box(100, 100, 50), None,
              options=PLAIN)
    assert v.limit == 45.0


@pytest.mark.parametrize("category,layers,ok", [
    ("grain", 2, True), ("grain", 3, False),
    ("pastry", 3, True), ("pastry", 4, False),
    ("cosmetics", 3, True), ("other_food", 4, False),
])
def test_layers_2009(recipe, box, category, layers, ok):
    v = judge(recipe("2009", category, v0=1.0e5, layers=layers), box(100, 100, 17), None,
              options=PLAIN)
    assert v.layers["ok"] is ok
    assert v.result == ("pass" if ok else "fail")
    assert ("layers_over_limit" in v.reasons) is (not ok)


def test_worked_example_2009_pastry(recipe, box):
    """Pastry, 6 pieces of 60 g, each initial package 100 × 80 × 30 mm = 240 000 mm³.

    V0 = 6 × 240 000 = 1 440 000 mm³; sales package 300 × 200 × 80 = 4 800 000 mm³.
    X = [4 800 000 − 1.6 × 1 440 000] / 4 800 000 = (4 800 000 − 2 304 000) / 4 800 000
      = 52.0 %  <= 60 % (pastry, Q = 60 g > 50 so no small-content rule)  -> pass.
    Plot ratio ρ = 1 440 000 / 4 800 000 = 30.0 %."""
    v = judge(recipe("2009", "pastry", q=60.0, pieces=6, v0=240000.0), box(300, 200, 80),
              None, options=PLAIN)
    assert v.void_ratio == pytest.approx(52.0, abs=1e-12)
    assert v.limit == 60.0
    assert v.plot_ratio == pytest.approx(30.0, abs=1e-12)
    assert v.result == "pass"
    assert void_ratio_2009(4_800_000.0, 1_440_000.0) == pytest.approx(52.0, abs=1e-12)


def test_worked_example_2009_grain_fails(recipe, box):
    """Rice 2 kg, V0 = 2 600 000 mm³; sales package 250 × 150 × 120 = 4 500 000 mm³.

    X = [4 500 000 − 1.6 × 2 600 000] / 4 500 000 = 340 000 / 4 500 000 = 7.56 % <= 10 %
    -> pass; a 250 × 160 × 120 = 4 800 000 mm³ box: 640 000 / 4 800 000 = 13.33 % -> fail."""
    r = recipe("2009", "grain", q=2.0, unit="kg", v0=2_600_000.0, layers=1)
    v = judge(r, box(250, 150, 120), None, options=PLAIN)
    assert v.void_ratio == pytest.approx(340000 / 4500000 * 100)
    assert v.result == "pass"
    v = judge(r, box(250, 160, 120), None, options=PLAIN)
    assert v.void_ratio == pytest.approx(13.3333333, abs=1e-6)
    assert v.result == "fail" and v.reasons == ["void_ratio_over_limit"]


def test_untaught_v0_is_no_verdict(recipe, box):
    v = judge(recipe("2009", "pastry", v0=None), box(100, 100, 100), None, options=PLAIN)
    assert v.result == "invalid"
    assert v.reasons == ["recipe_invalid"]
    assert "not taught" in v.notes[0]
    j = v.to_json()
    assert j["plc_verdict"] == 4 and j["plc_reasons"] == 1 << 2
