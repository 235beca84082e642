"""The standard's requirements beyond the void ratio and the layers: packaging mass,
packaging cost, restricted materials, and what a package may hold besides the food.

Pure functions on plain data (:mod:`.model`). Each returns a
:class:`~.model.Requirement` (or None where the requirement does not apply to the
recipe's edition and category); :func:`design_failures` lists those a recipe fails by
its own declarations, which the recipes file refuses at load. Masses in g, prices and
costs in yuan, shares in percent. The figures are the ones press reports give for the
2021 edition's amendments (:mod:`.rules`); a recipe may state its own
(``[recipes.SKU.limits]``), and then the source says so.
"""
from __future__ import annotations

from . import rules
from .model import JudgeOptions, Recipe, Requirement

#: masses and money are compared after removing floating-point noise at this scale
EDGE_TOLERANCE = 1e-9


def _overridden(value, reported, source: str):
    """(figure, source): the recipe's own figure when it states one."""
    return (reported, source) if value is None else (value, rules.SOURCE_RECIPE)


def _decide(figure: float, limit: float, uncertainty: float | None, guard_band: bool) -> str:
    """Upper-limit decision: plain (``uncertainty`` None: a declared, exact figure) or
    with the ISO 14253-1 guard band."""
    if uncertainty is None or not guard_band:
        return "pass" if figure <= limit + EDGE_TOLERANCE else "fail"
    if figure + uncertainty <= limit + EDGE_TOLERANCE:
        return "pass"
    if figure - uncertainty > limit + EDGE_TOLERANCE:
        return "fail"
    return "indeterminate"


def tea_mass_g(recipe: Recipe) -> float | None:
    """Declared mass of the tea the package holds, g (None when a tea product's net
    content is a volume)."""
    total = 0.0
    for p in recipe.products:
        if recipe.kind_of(p) == "tea":
            if p.base_unit != "g":
                return None
            total += p.pieces * p.q
    return total


def net_mass_g(recipe: Recipe) -> float | None:
    """Declared net mass of everything the package holds, g (None when some net
    content is a volume)."""
    if any(p.base_unit != "g" for p in recipe.products):
        return None
    return sum(p.pieces * p.q for p in recipe.products)


def packaging_mass(recipe: Recipe, gross_mass_g: float | None,
                   options: JudgeOptions = JudgeOptions()) -> Requirement | None:
    """Tea (2021, Amendment 2): packaging mass at most 8 x the tea's mass.

    The packaging mass is the measured gross mass (GROSS_MASS_G, > 0) less the declared
    net content, judged with the gross mass's uncertainty; else the recipe's declared
    ``packaging_mass_g``, compared as it is; else not checked."""
    if recipe.edition != "2021" or recipe.category != "tea":
        return None
    ratio, source = _overridden(recipe.limits.packaging_mass_ratio,
                                rules.PACKAGING_MASS_RATIO_TEA, rules.SOURCE_AMENDMENT_2)
    title = f"packaging mass at most {ratio:g} x the tea's mass"

    def result(status, figure=None, limit=None, why="", reason=None):
        return Requirement("packaging_mass", title, status, figure, limit, "g", source, why, reason)

    tea = tea_mass_g(recipe)
    if tea is None:
        return result("not_checked", why="the tea's net content is declared as a volume, "
                                          "not a mass")
    limit = ratio * tea
    if gross_mass_g is not None and gross_mass_g > 0:
        net = net_mass_g(recipe)
        if net is None:
            return result("not_checked", limit=limit, why="a net content is declared as a "
                                                          "volume: the packaging mass cannot "
                                                          "be taken from the gross mass")
        mass = gross_mass_g - net
        u = options.gross_mass_uncertainty_g
        arithmetic = (f"packaging {mass:g} g = gross {gross_mass_g:g} g (measured, U = "
                      f"{u:g} g) - net {net:g} g; limit {ratio:g} x {tea:g} g = {limit:g} g")
        if mass + (u if options.guard_band else 0.0) < -EDGE_TOLERANCE:
            return result("indeterminate", mass, limit,
                          f"{arithmetic}: the gross mass is below the declared net content "
                          f"(checkweigher, or not this SKU): check by hand",
                          "packaging_mass_indeterminate")
        status = _decide(mass, limit, u, options.guard_band)
    elif recipe.packaging_mass_g is not None:
        mass = recipe.packaging_mass_g
        arithmetic = f"packaging {mass:g} g (declared); limit {ratio:g} x {tea:g} g = {limit:g} g"
        status = _decide(mass, limit, None, options.guard_band)
    else:
        return result("not_checked", limit=limit, why="no packaging mass declared "
                                                      "(packaging_mass_g) and no gross mass "
                                                      "measured (GROSS_MASS_G 0)")
    reason = {"fail": "packaging_mass_over_limit",
              "indeterminate": "packaging_mass_indeterminate"}.get(status)
    return result(status, mass, limit, arithmetic, reason)


def packaging_cost(recipe: Recipe) -> Requirement | None:
    """Packaging cost at most a share of the price: 2009 20 % (every price); 2021
    mooncake and zongzi 15 % above 100 yuan (Amendment 1), tea 15 % above 200 yuan
    (Amendment 2). None where no cost rule is known."""
    rule = rules.cost_rule(recipe.edition, recipe.category)
    if rule is None:
        return None
    share, source = _overridden(recipe.limits.packaging_cost_share, rule.share, rule.source)
    above, above_source = _overridden(recipe.limits.cost_rule_above_yuan, rule.above_yuan,
                                      rule.source)
    if above_source != source:
        source = f"{source}; price threshold {above_source}"
    scope = f" for a price above {above:g} yuan" if above > 0 else ""
    title = f"packaging cost at most {share:g} % of the price{scope}"

    def result(status, figure=None, why="", reason=None):
        return Requirement("packaging_cost", title, status, figure, share, "%", source, why, reason)

    price, cost = recipe.price_yuan, recipe.packaging_cost_yuan
    if price is None:
        return result("not_checked", why="the price is not declared (price_yuan)")
    if above > 0 and price <= above + EDGE_TOLERANCE:
        return result("not_applicable", why=f"price {price:g} yuan is not above {above:g} yuan")
    if cost is None:
        return result("not_checked", why="the packaging cost is not declared (packaging_cost_yuan)")
    figure = cost / price * 100.0
    status = _decide(figure, share, None, False)
    return result(status, figure, f"packaging cost {cost:g} yuan / price {price:g} yuan = "
                                  f"{figure:.2f} %", "packaging_cost_over_limit" if status == "fail" else None)


def materials(recipe: Recipe) -> Requirement | None:
    """No precious metals or redwood (2021: tea by Amendment 2, mooncake and zongzi by
    Amendment 1), from the recipe's declared materials flags."""
    source = rules.material_rule(recipe.edition, recipe.category)
    if source is None:
        return None
    flags = {name: getattr(recipe.materials, name) for name in rules.RESTRICTED_MATERIALS}
    used = [name.replace("_", " ") for name, on in flags.items() if on]
    title = "no precious metals or redwood in the packaging"
    limit = "none"
    if used:
        return Requirement("materials", title, "fail", ", ".join(used), limit, "", source,
                           f"declared: {', '.join(used)}", "restricted_material")
    missing = [f"materials.{name}" for name, on in flags.items() if on is None]
    if missing:
        return Requirement("materials", title, "not_checked", None, limit, "", source,
                           f"not declared ({', '.join(missing)})")
    return Requirement("materials", title, "pass", "none", limit, "", source,
                       "declared: neither is used")


def _others(recipe: Recipe, kind: str) -> list[str]:
    return [f"products[{i}] {recipe.kind_of(p)}" + (f" ({p.name})" if p.name else "")
            for i, p in enumerate(recipe.products) if recipe.kind_of(p) != kind]


def mooncake_alone(recipe: Recipe) -> Requirement | None:
    """Amendment 1: mooncakes are not packed with other products (2021)."""
    if recipe.edition != "2021" or not any(recipe.kind_of(p) == "mooncake" for p in recipe.products):
        return None
    others = _others(recipe, "mooncake")
    title = "mooncakes not packed with other products"
    if others:
        return Requirement("mooncake_alone", title, "fail", ", ".join(others), "none", "",
                           rules.SOURCE_AMENDMENT_1, "mooncakes packed with " + ", ".join(others),
                           "mixed_with_other_products")
    return Requirement("mooncake_alone", title, "pass", "none", "none", "",
                       rules.SOURCE_AMENDMENT_1, "mooncakes only")


def zongzi_with_cheaper(recipe: Recipe) -> Requirement | None:
    """Amendment 1: zongzi are not packed with other products worth more than the zongzi
    (2021). The other products' declared values are added up and compared with the
    zongzi's (a product worth more than the zongzi alone is then always caught)."""
    if recipe.edition != "2021" or not any(recipe.kind_of(p) == "zongzi" for p in recipe.products):
        return None
    title = "zongzi not packed with other products worth more than the zongzi"
    source = rules.SOURCE_AMENDMENT_1
    others = [p for p in recipe.products if recipe.kind_of(p) != "zongzi"]
    if not others:
        return Requirement("zongzi_with_cheaper", title, "pass", 0.0, None, "yuan", source,
                           "zongzi only")
    undeclared = [f"products[{i}].value_yuan" for i, p in enumerate(recipe.products)
                  if p.value_yuan is None]
    if undeclared:
        return Requirement("zongzi_with_cheaper", title, "not_checked", None, None, "yuan",
                           source, f"values not declared ({', '.join(undeclared)})")
    zongzi = sum(p.value_yuan for p in recipe.products if recipe.kind_of(p) == "zongzi")
    other = sum(p.value_yuan for p in others)
    status = _decide(other, zongzi, None, False)
    return Requirement("zongzi_with_cheaper", title, status, other, zongzi, "yuan", source,
                       f"other products {other:g} yuan, zongzi {zongzi:g} yuan",
                       "mixed_with_other_products" if status == "fail" else None)


def other_requirements(recipe: Recipe, gross_mass_g: float | None = None,
                       options: JudgeOptions = JudgeOptions()) -> list[Requirement]:
    """Every requirement beyond the void ratio and the layers that applies to the
    recipe's edition and category, judged (in a fixed order)."""
    found = (packaging_mass(recipe, gross_mass_g, options), packaging_cost(recipe),
             materials(recipe), mooncake_alone(recipe), zongzi_with_cheaper(recipe))
    return [r for r in found if r is not None]


def design_failures(recipe: Recipe) -> list[Requirement]:
    """The requirements a recipe fails by its own declarations (no package measured):
    such a recipe is non-compliant by design."""
    return [r for r in other_requirements(recipe) if r.status == "fail"]
