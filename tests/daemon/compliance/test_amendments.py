"""GB 23350-2021's amendments as press reports them: tea by kind (k, layers, packaging
mass, cost, materials), mooncake and zongzi (cost, materials, mixing), and the 2025
county enforcement case. Every row carries its arithmetic."""
from __future__ import annotations

import pytest

from packscan.compliance import JudgeOptions, LimitOverrides, Materials, Product, judge, rules
from packscan.compliance.codes import Reason
from packscan.compliance.model import REQUIREMENT_STATUSES

PLAIN = JudgeOptions(guard_band=False)
BANDED = JudgeOptions()  # guard band on, gross mass U = 0.5 g


def requirement(verdict, name):
    found = [r for r in verdict.requirements if r.name == name]
    assert len(found) == 1, [r.name for r in verdict.requirements]
    return found[0]


# --- k by kind of tea (Amendment 2) ---------------------------------------------------
TEA_KINDS = [  # tea_kind, Q g, box mm, k, X %, limit %, result  (V0 = Q x 1000 mm³)
    # pressed, k 9: 9 x 100 000 = 900 000; box 1 300 000: X = 400 000 / 1 300 000 = 30.77 %
    ("pressed", 100.0, (100, 100, 130), 9.0, 400_000 / 1_300_000 * 100, 30.0, "fail"),
    # the same box as "other" tea, k 13: 1 300 000 - 1 300 000 = 0 %
    ("other", 100.0, (100, 100, 130), 13.0, 0.0, 30.0, "pass"),
    # named, k 20: 2 000 000; box 200 x 120 x 120 = 2 880 000: X = 880 000 / 2 880 000 = 30.56 %
    ("named", 100.0, (200, 120, 120), 20.0, 880_000 / 2_880_000 * 100, 30.0, "fail"),
    # 1 mm lower, 2 856 000: X = 856 000 / 2 856 000 = 29.97 %
    ("named", 100.0, (200, 120, 119), 20.0, 856_000 / 2_856_000 * 100, 30.0, "pass"),
    # substitute, k 60, Q = 20 g (15 < Q <= 30: 50 %): 60 x 20 000 = 1 200 000;
    # box 2 400 000: X = 50 % exactly, on the limit
    ("substitute", 20.0, (200, 120, 100), 60.0, 50.0, 50.0, "pass"),
    # 0.1 mm taller, 2 402 400: X = 1 202 400 / 2 402 400 = 50.05 %
    ("substitute", 20.0, (200, 120, 100.1), 60.0, 1_202_400 / 2_402_400 * 100, 50.0, "fail"),
    # no tea_kind stated: Appendix A's tea 13, as before Amendment 2
    (None, 100.0, (100, 100, 130), 13.0, 0.0, 30.0, "pass"),
]


@pytest.mark.parametrize("tea_kind,q,dims,k,x,limit,result", TEA_KINDS)
def test_k_by_kind_of_tea(recipe, box, tea_kind, q, dims, k, x, limit, result):
    v = judge(recipe("2021", "tea", q=q, tea_kind=tea_kind), box(*dims), None, options=PLAIN)
    assert v.figures["products"][0]["k"] == k
    assert v.void_ratio == pytest.approx(x) and v.limit == limit and v.result == result
    source = v.figures["products"][0]["k_source"]
    assert ("Amendment 2" in source and "press" in source) if tea_kind else "Appendix A" in source


def test_every_tea_kind_is_covered():
    assert {row[0] for row in TEA_KINDS} - {None} == set(rules.TEA_KINDS)
    assert rules.TEA_K_2025 == {"pressed": 9.0, "named": 20.0, "substitute": 60.0, "other": 13.0}
    assert len(rules.NAMED_TEAS) == 11 and "武夷岩茶" in rules.NAMED_TEAS


def test_stated_k_overrides_the_kind_of_tea(recipe, box):
    """k = 6 stated beside tea_kind "named": (1 000 000 - 6 x 100 000) / 1 000 000 = 40 %."""
    v = judge(recipe("2021", "tea", q=100.0, k=6.0, tea_kind="named"), box(100, 100, 100), None,
              options=PLAIN)
    assert v.void_ratio == pytest.approx(40.0)
    assert v.figures["products"][0]["k_source"] == rules.SOURCE_RECIPE


def test_tea_kind_of_a_tea_in_a_mixed_package(recipe, box):
    """Gift box: a pressed tea of 100 g (k 9) and 10 candies of 10 g (k 10):
    Σ k·V0 = 9 x 100 000 + 10 x 100 000 = 1 900 000; box 3 000 000 mm³:
    X = 1 100 000 / 3 000 000 = 36.67 %."""
    products = (Product(100.0, "g", 1, kind="tea", tea_kind="pressed"), Product(10.0, "g", 10, kind="candy"))
    v = judge(recipe("2021", "other_food", products=products, basis="smallest"), box(200, 150, 100),
              None, options=PLAIN)
    assert [p["k"] for p in v.figures["products"]] == [9.0, 10.0]
    assert v.void_ratio == pytest.approx(1_100_000 / 3_000_000 * 100)


# --- layers ---------------------------------------------------------------------------
@pytest.mark.parametrize("category,layers,limits,ok,source", [
    ("tea", 3, LimitOverrides(), True, rules.SOURCE_AMENDMENT_2),
    ("tea", 4, LimitOverrides(), False, rules.SOURCE_AMENDMENT_2),
    ("tea", 4, LimitOverrides(layers=4), True, rules.SOURCE_RECIPE),  # a recipe may override
    ("candy", 4, LimitOverrides(), True, rules.SOURCE_2021),
])
def test_tea_layers(recipe, box, category, layers, limits, ok, source):
    v = judge(recipe("2021", category, layers=layers, limits=limits), box(100, 100, 100), None,
              options=PLAIN)
    r = requirement(v, "layers")
    assert (r.status == "pass") is ok and r.figure == layers and r.source == source
    if not ok:
        assert v.result == "fail" and v.to_json()["plc_reasons"] == int(Reason.LAYERS_OVER_LIMIT)


# --- packaging mass at most 8 x the tea's mass (Amendment 2) --------------------------
# Tea 250 g: limit 8 x 250 = 2000 g. Box 250 x 180 x 100 mm +-0.1 mm: X = 27.78 %,
# U = 100 x 3 250 000 x 8 800 / 4 500 000² = 0.14 pp: the void ratio passes, so the mass
# alone decides. A measured packaging mass is gross - 250 g, with U = 0.5 g.
MASS = [  # declared packaging g, gross g, guard band, status, packaging g
    (2000.0, None, True, "pass", 2000.0),         # exactly 8 x: passes (<=); declared: exact
    (2000.5, None, True, "fail", 2000.5),
    (1999.9, None, True, "pass", 1999.9),
    (None, 2250.0, True, "indeterminate", 2000.0),  # 2000 +- 0.5 straddles 2000: by hand
    (None, 2249.0, True, "pass", 1999.0),         # 1999 + 0.5 <= 2000
    (None, 2251.0, True, "fail", 2001.0),         # 2001 - 0.5 > 2000
    (None, 2250.0, False, "pass", 2000.0),        # plain comparison: 2000 <= 2000
    (None, 2251.0, False, "fail", 2001.0),
    (300.0, 2251.0, True, "fail", 2001.0),        # the weighed mass beats the declared one
    (None, 240.0, True, "indeterminate", -10.0),  # gross below the net 250 g: check by hand
    (None, None, True, "not_checked", None),
]


@pytest.mark.parametrize("declared,gross,guard,status,figure", MASS)
def test_packaging_mass_edge(recipe, box, unc, declared, gross, guard, status, figure):
    options = JudgeOptions(guard_band=guard)
    v = judge(recipe("2021", "tea", q=250.0, tea_kind="other", packaging_mass_g=declared),
              box(250, 180, 100), unc(0.1), options=options, gross_mass_g=gross)
    assert v.void_check == "pass"
    r = requirement(v, "packaging_mass")
    assert r.status == status and r.figure == figure and r.limit == 2000.0 and r.unit == "g"
    assert "Amendment 2" in r.source and "press" in r.source
    plc = v.to_json()["plc_reasons"]
    if status in ("fail", "indeterminate"):
        assert v.result == status and plc == int(Reason.OTHER_REQUIREMENT)
    else:
        assert v.result == "pass" and plc == 0
    if status == "not_checked":
        assert v.to_json()["not_checked"] == ["packaging_mass", "packaging_cost", "materials"]


def test_packaging_mass_ratio_override_and_volume_contents(recipe, box):
    """limits.packaging_mass_ratio = 4: 250 g tea -> at most 1000 g; a tea declared in mL
    has no declared mass: not checked."""
    v = judge(recipe("2021", "tea", q=250.0, packaging_mass_g=1200.0,
                     limits=LimitOverrides(packaging_mass_ratio=4.0)), box(250, 180, 100), None,
              options=PLAIN)
    r = requirement(v, "packaging_mass")
    assert r.limit == 1000.0 and r.status == "fail" and r.source == rules.SOURCE_RECIPE
    v = judge(recipe("2021", "tea", q=250.0, unit="mL", packaging_mass_g=10.0), box(250, 180, 100),
              None, options=PLAIN)
    assert requirement(v, "packaging_mass").status == "not_checked"


def test_mass_rule_is_for_tea_only(recipe, box):
    v = judge(recipe("2021", "candy", q=5.0, pieces=20, packaging_mass_g=1e6), box(100, 100, 100),
              None, options=PLAIN)
    assert "packaging_mass" not in [r.name for r in v.requirements]


# --- packaging cost --------------------------------------------------------------------
COST = [  # edition, category, price yuan, cost yuan, status, share %
    ("2021", "tea", 200.0, 40.0, "not_applicable", None),  # 200 is not above 200
    ("2021", "tea", 300.0, 45.0, "pass", 15.0),             # 45 / 300 = 15 %: on the limit
    ("2021", "tea", 300.0, 45.03, "fail", 15.01),           # 45.03 / 300 = 15.01 %
    ("2021", "mooncake", 100.0, 50.0, "not_applicable", None),
    ("2021", "mooncake", 120.0, 18.0, "pass", 15.0),        # 18 / 120 = 15 %
    ("2021", "mooncake", 120.0, 18.12, "fail", 15.1),       # 18.12 / 120 = 15.1 %
    ("2021", "zongzi", 100.01, 15.0, "pass", 15.0 / 100.01 * 100),  # just above 100: applies
    ("2009", "pastry", 50.0, 10.0, "pass", 20.0),           # 2009: 20 % of every price
    ("2009", "pastry", 50.0, 10.05, "fail", 20.1),
    ("2021", "tea", None, 10.0, "not_checked", None),
    ("2021", "tea", 300.0, None, "not_checked", None),
]


@pytest.mark.parametrize("edition,category,price,cost,status,share", COST)
def test_packaging_cost_edges(recipe, box, edition, category, price, cost, status, share):
    r0 = recipe(edition, category, q=60.0, pieces=6, v0=100_000.0 if edition == "2009" else None,
                price_yuan=price, packaging_cost_yuan=cost)
    v = judge(r0, box(300, 200, 100), None, options=PLAIN)
    r = requirement(v, "packaging_cost")
    assert r.status == status
    assert (r.figure is None) if share is None else r.figure == pytest.approx(share)
    assert r.limit == (20.0 if edition == "2009" else 15.0)
    if status == "fail":
        assert "packaging_cost_over_limit" in v.reasons
        assert v.to_json()["plc_reasons"] & int(Reason.OTHER_REQUIREMENT)


def test_cost_rule_overrides_and_where_none_is_known(recipe, box):
    """A recipe stating 10 % above 0 yuan: 45 / 300 = 15 % > 10 % fails; candy (2021) has
    no cost rule in our sources: the requirement is not listed at all."""
    v = judge(recipe("2021", "tea", price_yuan=300.0, packaging_cost_yuan=45.0,
                     limits=LimitOverrides(packaging_cost_share=10.0, cost_rule_above_yuan=0.0)),
              box(100, 100, 100), None, options=PLAIN)
    r = requirement(v, "packaging_cost")
    assert r.status == "fail" and r.limit == 10.0 and r.source.startswith(rules.SOURCE_RECIPE)
    v = judge(recipe("2021", "candy", q=5.0, price_yuan=300.0, packaging_cost_yuan=200.0),
              box(100, 100, 100), None, options=PLAIN)
    assert "packaging_cost" not in [r.name for r in v.requirements]


# --- materials ----------------------------------------------------------------------------
@pytest.mark.parametrize("category", ["tea", "mooncake", "zongzi"])
@pytest.mark.parametrize("materials,status", [
    (Materials(precious_metal=False, redwood=False), "pass"),
    (Materials(precious_metal=True, redwood=False), "fail"),
    (Materials(precious_metal=False, redwood=True), "fail"),
    (Materials(precious_metal=False), "not_checked"),
    (Materials(), "not_checked"),
])
def test_no_precious_metals_or_redwood(recipe, box, category, materials, status):
    v = judge(recipe("2021", category, layers=2, materials=materials), box(100, 100, 100), None,
              options=PLAIN)
    r = requirement(v, "materials")
    assert r.status == status
    if status == "fail":
        assert v.reasons[-1] == "restricted_material" and v.result == "fail"


def test_materials_rule_only_where_reported(recipe, box):
    v = judge(recipe("2021", "candy", materials=Materials(precious_metal=True)), box(100, 100, 100),
              None, options=PLAIN)
    assert "materials" not in [r.name for r in v.requirements] and v.result == "pass"


# --- what a mooncake or zongzi package may hold (Amendment 1) -----------------------------
def test_mooncakes_with_another_product_fail(recipe, box):
    products = (Product(100.0, "g", 4), Product(50.0, "g", 2, kind="tea", name="tea tin"))
    v = judge(recipe("2021", "mooncake", products=products, basis="largest", layers=2),
              box(300, 300, 100), None, options=PLAIN)
    r = requirement(v, "mooncake_alone")
    assert r.status == "fail" and r.figure == "products[1] tea (tea tin)"
    assert v.result == "fail" and "mixed_with_other_products" in v.reasons
    assert v.to_json()["plc_reasons"] & int(Reason.OTHER_REQUIREMENT)


def test_mooncakes_of_two_sizes_and_mooncakes_in_another_category(recipe, box):
    two = (Product(100.0, "g", 4), Product(50.0, "g", 4))
    v = judge(recipe("2021", "mooncake", products=two, basis="largest"), box(300, 300, 100), None,
              options=PLAIN)
    assert requirement(v, "mooncake_alone").status == "pass"
    mixed = (Product(100.0, "g", 4, kind="mooncake"), Product(10.0, "g", 5, kind="candy"))
    v = judge(recipe("2021", "other_food", products=mixed, basis="largest"), box(300, 300, 100), None,
              options=PLAIN)
    assert requirement(v, "mooncake_alone").status == "fail"


ZONGZI = [  # other products' declared value, zongzi's, status (k 5 for the eggs is a test figure)
    (40.0, 60.0, "pass"),
    (60.0, 60.0, "pass"),   # worth as much, not more
    (80.0, 60.0, "fail"),
    (None, 60.0, "not_checked"),
]


@pytest.mark.parametrize("others,zongzi,status", ZONGZI)
def test_zongzi_with_products_worth_more(recipe, box, others, zongzi, status):
    products = (Product(150.0, "g", 6, value_yuan=zongzi),
                Product(60.0, "g", 4, kind="other_food", k=5.0, name="salted egg", value_yuan=others))
    v = judge(recipe("2021", "zongzi", products=products, basis="largest"), box(300, 200, 150), None,
              options=PLAIN)
    r = requirement(v, "zongzi_with_cheaper")
    assert r.status == status
    if status != "not_checked":
        assert (r.figure, r.limit) == (others, zongzi)


# --- the 2025 county enforcement case ----------------------------------------------------
def test_enforcement_case_mooncake_43x33x7(recipe, box, unc):
    """A regulator measured a mooncake box by hand: 43 x 33 x 7 cm, 8 x 120 g, k 7.
    Vn = 430 x 330 x 70 = 9 933 000 mm³; V0 = 8 x 120 x 1000 = 960 000 mm³ (the total
    net content, 1 g = 1 cm³); the band follows the single piece, Q = 120 g > 50: 30 %.
    X = (9 933 000 - 7 x 960 000) / 9 933 000 = 3 213 000 / 9 933 000 = 32.35 % > 30 %.
    With 1 mm on each side of the ruler: U(Vn) = Vn (1/430 + 1/330 + 1/70) = 195 100 mm³,
    U = 100 x 6 720 000 x 195 100 / 9 933 000² = 1.33 pp, and 32.35 - 1.33 > 30: still fail."""
    r = recipe("2021", "mooncake", q=120.0, pieces=8, layers=2)
    v = judge(r, box(430, 330, 70), None, options=PLAIN)
    assert v.figures["vn_mm3"] == 9_933_000 and v.figures["v0_mm3"] == 960_000
    assert v.void_ratio == pytest.approx(3_213_000 / 9_933_000 * 100)
    assert round(v.void_ratio, 1) == 32.3
    assert v.limit == 30.0 and "Q = 120 g" in v.limit_basis and "Q > 50" in v.limit_basis
    assert v.result == "fail" and v.reasons == ["void_ratio_over_limit"]
    v = judge(r, box(430, 330, 70), unc(1.0), options=BANDED)
    u_vn = 9_933_000 * (1 / 430 + 1 / 330 + 1 / 70)
    assert v.uncertainty == pytest.approx(100 * 6_720_000 * u_vn / 9_933_000 ** 2)
    assert v.uncertainty == pytest.approx(1.33, abs=0.005)
    assert v.void_check == "fail" and v.result == "fail"


# --- the verdict JSON ------------------------------------------------------------------------
def test_every_requirement_is_listed_with_figure_limit_source_status(recipe, box, unc):
    v = judge(recipe("2021", "tea", q=250.0, tea_kind="named", layers=3, price_yuan=268.0,
                     packaging_cost_yuan=32.0, materials=Materials(False, False)),
              box(250, 180, 100), unc(0.5), options=BANDED, gross_mass_g=700.0).to_json()
    names = [r["name"] for r in v["requirements"]]
    assert names == ["void_ratio", "layers", "packaging_mass", "packaging_cost", "materials"]
    for r in v["requirements"]:
        assert set(r) == {"name", "title", "status", "figure", "limit", "unit", "source", "why"}
        assert r["status"] in REQUIREMENT_STATUSES and r["source"] and r["why"]
    assert v["figures"]["gross_mass_g"] == 700.0 and v["not_checked"] == []
    mass = v["requirements"][2]
    assert mass["figure"] == 450.0 and mass["why"].startswith("packaging 450 g = gross 700 g")


def test_an_out_of_range_package_is_still_no_verdict(recipe, box):
    from packscan.compliance import SizeRange

    v = judge(recipe("2021", "tea", packaging_mass_g=1e6, size_range=SizeRange((10, 20), None, None)),
              box(100, 100, 100), None, options=PLAIN)
    assert v.result == "invalid" and v.reasons == ["object_out_of_range"]


def test_a_tea_without_its_kind_says_so(recipe, box):
    v = judge(recipe("2021", "tea", q=100.0), box(100, 100, 130), None, options=PLAIN)
    assert any("tea_kind not stated: k = 13" in n and "pressed tea 9" in n for n in v.notes)
    v = judge(recipe("2021", "tea", q=100.0, tea_kind="other"), box(100, 100, 130), None, options=PLAIN)
    assert not any("tea_kind" in n for n in v.notes)
