"""GB 23350-2021 with Amendment 1: every net-content band edge, k, layers, mixed packages."""
from __future__ import annotations

import pytest

from packscan.compliance import JudgeOptions, Product, judge, rules, void_ratio_2021

PLAIN = JudgeOptions(guard_band=False)

BAND_EDGES = [  # single-piece net content Q, unit, expected limit %
    (0.5, "g", 85.0),
    (1.0, "g", 85.0),        # Q <= 1: the edge belongs to the 85 % band
    (1.001, "g", 70.0),      # just beyond
    (5.0, "g", 70.0),        # "1 < Q <= 5": 5 itself is in the 70 % band
    (5.001, "g", 60.0),
    (15.0, "mL", 60.0),
    (15.001, "mL", 50.0),
    (30.0, "g", 50.0),
    (30.001, "g", 40.0),
    (50.0, "mL", 40.0),
    (50.001, "mL", 30.0),
    (5000.0, "g", 30.0),
    (0.005, "kg", 70.0),     # 0.005 kg = 5 g exactly, not a hair above it
    (0.0050001, "kg", 60.0),
    (0.05, "L", 40.0),       # 0.05 L = 50 mL
    (0.001, "L", 85.0),      # 1 mL
]


@pytest.mark.parametrize("q,unit,limit", BAND_EDGES)
def test_net_content_band_edges(recipe, box, q, unit, limit):
    v = judge(recipe("2021", "tea", q=q, unit=unit), box(100, 100, 100), None, options=PLAIN)
    assert v.limit == limit, v.limit_basis


def test_every_band_edge_is_covered():
    edges = {e for e, _ in rules.BANDS_2021}
    tested = {q for q, unit, _ in BAND_EDGES if unit in ("g", "mL")}
    assert edges <= tested
    assert all(e + 0.001 in {round(t, 3) for t in tested} for e in edges)


def test_band_edges_of_the_rules_function():
    assert rules.limit_2021(1.0)[0] == 85.0 and rules.limit_2021(1.0 + 1e-9)[0] == 70.0
    assert rules.limit_2021(50.0)[0] == 40.0 and rules.limit_2021(50.0 + 1e-9)[0] == 30.0
    assert rules.limit_2021(5.0)[1] == "single-piece net content band 1 < Q <= 5"


def test_worked_example_tea(recipe, box):
    """Tea 250 g, k = 13 (Appendix A as reported): V0 = 250 × 1000 = 250 000 mm³,
    k·V0 = 3 250 000 mm³. Gift box 250 × 180 × 100 = 4 500 000 mm³:
    X = (4 500 000 − 3 250 000) / 4 500 000 = 27.78 % <= 30 % (Q > 50) -> pass."""
    v = judge(recipe("2021", "tea", q=250.0), box(250, 180, 100), None, options=PLAIN)
    assert v.void_ratio == pytest.approx(1_250_000 / 4_500_000 * 100)
    assert v.limit == 30.0
    assert v.figures["products"][0]["k"] == 13.0
    assert v.result == "pass"


def test_worked_example_candy_on_the_band_edge(recipe, box):
    """Candy 20 × 5 g, k = 10: Σ k·V0 = 10 × 20 × 5 000 = 1 000 000 mm³.
    Q = 5 g -> 70 % band. Box 200 × 100 × 50 = 1 000 000 mm³ -> X = 0 %.
    Box 200 × 100 × 166.666... would be 70 %: take 250 × 200 × 66.666 mm:
    Vn = 3 333 300 mm³, X = 2 333 300 / 3 333 300 = 69.9997 % -> pass."""
    r = recipe("2021", "candy", q=5.0, pieces=20)
    assert judge(r, box(200, 100, 50), None, options=PLAIN).void_ratio == pytest.approx(0.0)
    v = judge(r, box(250, 200, 66.666), None, options=PLAIN)
    assert v.limit == 70.0
    assert v.void_ratio == pytest.approx(2_333_300 / 3_333_300 * 100)
    assert v.result == "pass"


def test_exactly_on_the_limit_passes(recipe, box):
    """Mooncake 4 × 100 g, k = 7 (Amendment 1): Σ k·V0 = 7 × 400 000 = 2 800 000 mm³.
    Box 200 × 200 × 100 = 4 000 000 mm³: X = 1 200 000 / 4 000 000 = 30 % = limit -> pass
    (X <= limit), plain comparison; a 0.01 mm taller box is over it -> fail."""
    r = recipe("2021", "mooncake", q=100.0, pieces=4, layers=3)
    v = judge(r, box(200, 200, 100), None, options=PLAIN)
    assert v.void_ratio == pytest.approx(30.0) and v.limit == 30.0
    assert v.result == "pass"
    assert judge(r, box(200, 200, 100.01), None, options=PLAIN).result == "fail"


AMENDMENT_1 = [  # category, layers, expected layer check, k
    ("mooncake", 3, True, 7.0),
    ("mooncake", 4, False, 7.0),
    ("zongzi", 3, True, 5.0),
    ("zongzi", 4, False, 5.0),
]


@pytest.mark.parametrize("category,layers,ok,k", AMENDMENT_1)
def test_amendment_1(recipe, box, category, layers, ok, k):
    v = judge(recipe("2021", category, q=100.0, layers=layers), box(100, 100, 60), None,
              options=PLAIN)
    assert v.layers == {"count": layers, "limit": 3, "ok": ok, "source": "declared in the recipe"}
    assert v.figures["products"][0]["k"] == k
    assert "Amendment 1" in v.figures["products"][0]["k_source"]
    assert v.result == ("pass" if ok else "fail")


def test_worked_example_zongzi(recipe, box):
    """Zongzi 6 × 150 g, k = 5: Σ k·V0 = 5 × 900 000 = 4 500 000 mm³; bag 250 × 200 × 120
    = 6 000 000 mm³: X = 1 500 000 / 6 000 000 = 25 % <= 30 % -> pass."""
    v = judge(recipe("2021", "zongzi", q=150.0, pieces=6), box(250, 200, 120), None,
              options=PLAIN)
    assert v.void_ratio == pytest.approx(25.0)
    assert v.result == "pass"


@pytest.mark.parametrize("category,layers,ok", [
    ("grain", 3, True), ("grain", 4, False),
    ("other_food", 4, True), ("other_food", 5, False),
    ("cosmetics", 4, True), ("cosmetics", 5, False),
    ("tea", 3, True), ("tea", 4, False),  # Amendment 2 (press): tea at most 3 layers
])
def test_layers_2021(recipe, box, category, layers, ok):
    v = judge(recipe("2021", category, k=1.0, layers=layers), box(100, 100, 100), None,
              options=PLAIN)
    assert v.layers["ok"] is ok


def test_layers_given_override_the_recipe(recipe, box):
    v = judge(recipe("2021", "tea", layers=2), box(100, 100, 100), None, layers=5, options=PLAIN)
    assert v.layers["source"] == "given" and not v.layers["ok"] and v.result == "fail"


def test_worked_example_mixed_package(recipe, box):
    """Gift box: 2 tea tins of 100 g (k = 13) and 10 candies of 10 g (k = 10).
    Σ k_i·V0_i = 13 × 200 000 + 10 × 100 000 = 3 600 000 mm³; box 300 × 200 × 100
    = 6 000 000 mm³: X = 2 400 000 / 6 000 000 = 40 %.
    Basis "largest" (Q = 100 g): limit 30 % -> fail; "smallest" (Q = 10 g): 60 % -> pass.
    Plot ratio = (200 000 + 100 000) / 6 000 000 = 5 %."""
    products = (Product(100.0, "g", 2, kind="tea"), Product(10.0, "g", 10, kind="candy"))
    largest = recipe("2021", "other_food", products=products, basis="largest")
    v = judge(largest, box(300, 200, 100), None, options=PLAIN)
    assert v.void_ratio == pytest.approx(40.0)
    assert v.limit == 30.0 and v.result == "fail"
    assert v.plot_ratio == pytest.approx(5.0)
    smallest = recipe("2021", "other_food", products=products, basis="smallest")
    v = judge(smallest, box(300, 200, 100), None, options=PLAIN)
    assert v.limit == 60.0 and v.result == "pass"
    assert void_ratio_2021(6e6, [(13, 2e5), (10, 1e5)]) == pytest.approx(40.0)


def test_stated_k_overrides_the_table(recipe, box):
    v = judge(recipe("2021", "tea", q=100.0, k=6.0), box(100, 100, 100), None, options=PLAIN)
    assert v.void_ratio == pytest.approx(40.0)  # (1e6 − 6 × 1e5) / 1e6
    assert v.figures["products"][0]["k_source"] == "stated in the recipe"


def test_unit_rule_is_configurable(recipe, box):
    """1 g counted as 2 cm³ instead of 1: k·V0 = 13 × 100 × 2000 = 2 600 000 mm³;
    box 2 000 000 mm³ gives X = −30 %."""
    options = JudgeOptions(guard_band=False, mm3_per_g=2000.0)
    v = judge(recipe("2021", "tea", q=100.0), box(200, 100, 100), None, options=options)
    assert v.void_ratio == pytest.approx(-30.0)


def test_k_unknown_is_no_verdict(recipe, box):
    v = judge(recipe("2021", "other_food"), box(100, 100, 100), None, options=PLAIN)
    assert v.result == "invalid" and v.reasons == ["recipe_invalid"]
    assert "Appendix A" in v.notes[0]


def test_confirmed_k_table_cites_its_sources():
    assert {n: v.k for n, v in rules.K_TABLE_2021.items()} == {
        "tea": 13.0, "candy": 10.0, "mooncake": 7.0, "zongzi": 5.0}
    assert all("GB 23350-2021" in v.source for v in rules.K_TABLE_2021.values())
