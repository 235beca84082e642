"""Property tests of the amended rules: monotone decisions, honest guard band on mass,
k ordering by kind of tea, bit 8 exactly when another requirement is why."""
from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from packscan.compliance import BoxFigures, BoxUncertainty, JudgeOptions, Materials, judge, rules
from packscan.compliance.codes import Reason
from packscan.compliance.requirements import design_failures, packaging_cost, packaging_mass

PROPS = settings(max_examples=200, deadline=None,
                 suppress_health_check=[HealthCheck.function_scoped_fixture])
ORDER = {"pass": 0, "indeterminate": 1, "fail": 2}
OTHER = {"packaging_mass", "packaging_cost", "materials", "mooncake_alone", "zongzi_with_cheaper"}

tea_q = st.floats(min_value=1.0, max_value=2000.0, allow_nan=False)
grams = st.floats(min_value=1.0, max_value=30000.0, allow_nan=False)
yuan = st.floats(min_value=0.01, max_value=5000.0, allow_nan=False)
dims = st.floats(min_value=20.0, max_value=600.0, allow_nan=False)
maybe_bool = st.sampled_from([None, False, True])


@PROPS
@given(q=tea_q, g1=grams, g2=grams, u=st.floats(0.0, 20.0), guard=st.booleans())
def test_more_gross_mass_never_improves_the_mass_decision(recipe, q, g1, g2, u, guard):
    tea = recipe("2021", "tea", q=q)
    options = JudgeOptions(guard_band=guard, gross_mass_uncertainty_g=u)
    lo, hi = sorted((g1, g2))
    a, b = packaging_mass(tea, lo, options), packaging_mass(tea, hi, options)
    if a.figure >= 0 and b.figure >= 0:  # below the net content is its own case
        assert ORDER[a.status] <= ORDER[b.status]


@PROPS
@given(q=tea_q, g=grams, u=st.floats(0.0, 20.0))
def test_mass_guard_band_agrees_with_plain_comparison_when_decided(recipe, q, g, u):
    tea = recipe("2021", "tea", q=q)
    banded = packaging_mass(tea, g, JudgeOptions(gross_mass_uncertainty_g=u))
    plain = packaging_mass(tea, g, JudgeOptions(guard_band=False))
    if banded.status in ("pass", "fail") and plain.status in ("pass", "fail"):
        assert banded.status == plain.status


@PROPS
@given(price=yuan, c1=yuan, c2=yuan, category=st.sampled_from(["tea", "mooncake", "zongzi"]))
def test_more_packaging_cost_never_improves_the_cost_decision(recipe, price, c1, c2, category):
    lo, hi = sorted((c1, c2))
    a = packaging_cost(recipe("2021", category, price_yuan=price, packaging_cost_yuan=lo))
    b = packaging_cost(recipe("2021", category, price_yuan=price, packaging_cost_yuan=hi))
    assert a.status == b.status == "not_applicable" or ORDER[a.status] <= ORDER[b.status]


@PROPS
@given(l=dims, w=dims, h=dims, q=tea_q)
def test_a_larger_k_of_the_kind_of_tea_never_raises_x(recipe, l, w, h, q):
    box = BoxFigures(l, w, h)
    plain = JudgeOptions(guard_band=False)
    by_k = sorted(rules.TEA_KINDS, key=lambda kind: rules.TEA_K_2025[kind])
    xs = [judge(recipe("2021", "tea", q=q, tea_kind=kind), box, None, options=plain).void_ratio
          for kind in by_k]
    assert all(a >= b - 1e-9 for a, b in zip(xs, xs[1:]))


@PROPS
@given(l=dims, w=dims, h=dims, q=tea_q, declared=st.one_of(st.none(), grams),
       gross=st.one_of(st.none(), grams), price=st.one_of(st.none(), yuan),
       cost=st.one_of(st.none(), yuan), metal=maybe_bool, redwood=maybe_bool,
       category=st.sampled_from(["tea", "mooncake", "zongzi", "candy"]))
def test_bit_8_exactly_when_another_requirement_is_why(recipe, l, w, h, q, declared, gross, price,
                                                      cost, metal, redwood, category):
    r = recipe("2021", category, q=q, layers=2, packaging_mass_g=declared, price_yuan=price,
               packaging_cost_yuan=cost, materials=Materials(metal, redwood))
    v = judge(r, BoxFigures(l, w, h), BoxUncertainty(0.5, 0.5, 0.5), gross_mass_g=gross)
    why = {x.name for x in v.requirements if x.status in ("fail", "indeterminate")}
    bit8 = bool(v.to_json()["plc_reasons"] & int(Reason.OTHER_REQUIREMENT))
    assert bit8 == bool(why & OTHER)
    if design_failures(r) and gross is None:  # refused at load: every package of it fails
        # (a weighed gross mass stands in for a declared packaging mass)
        assert v.result == "fail" and bit8
