"""The rules of GB 23350, both editions, as plain data and small pure functions.

Every figure here is one the project has confirmed (the project mission's summary of
the standard and the seed paper's Table 1 and eq. (1)), or one that press and regulator
reports give for the amendments of the 2021 edition (cited as such, never as the
standard's text); each carries its source note. Nothing is guessed: a figure that is not
confirmed (most of the 2021 edition's Appendix A table of k) is not in this module, and a
recipe must state it. A recipe may override every figure reported by the press
(:data:`OVERRIDABLE`).

Units: net content Q in g or mL (kg and L are converted to g and mL), limits and void
ratios in percent, volumes in mm³.
"""
from __future__ import annotations

from dataclasses import dataclass

EDITIONS = ("2009", "2021")

STANDARD_NAME = {"2009": "GB 23350-2009", "2021": "GB 23350-2021"}
RULES_NAME = {
    "2009": "GB 23350-2009 (obsolete since 2023-09-01)",
    "2021": "GB 23350-2021 with Amendment 1 (in force 2022-08-15) and Amendment 2 (tea, in "
            "force 2025-03-01; as press reports it)",
}

#: Where a figure comes from (a requirement's ``source`` in the verdict JSON).
SOURCE_2009 = "GB 23350-2009, as summarised in the project mission"
SOURCE_SEED = "GB 23350-2009 eq. (1), seed paper"
SOURCE_2021 = "GB 23350-2021, as summarised in the project mission"
SOURCE_AMENDMENT_1 = "GB 23350-2021 Amendment 1 (in force 2022-08-15), as press reports it"
SOURCE_AMENDMENT_1_MISSION = "GB 23350-2021 Amendment 1, as reported in the project mission"
SOURCE_AMENDMENT_2 = "GB 23350-2021 Amendment 2 (tea, in force 2025-03-01), as press reports it"
SOURCE_RECIPE = "stated in the recipe"

#: Net-content units a recipe may use, and the factor to the base unit (g or mL).
NET_UNITS = {"g": ("g", 1.0), "kg": ("g", 1000.0), "mL": ("mL", 1.0), "L": ("mL", 1000.0)}

#: V0 from the declared net content (2021 edition): 1 g or 1 mL is counted as
#: 1 cm³ = 1000 mm³. Source: project mission, "as secondary sources report it".
#: The recipes file's [settings] may override it (mm3_per_g, mm3_per_ml); this is the
#: only place the default lives.
DEFAULT_MM3_PER_BASE_UNIT = {"g": 1000.0, "mL": 1000.0}

#: Expanded uncertainty of a measured gross mass (the PLC's GROSS_MASS_G, whole grams),
#: g: the register's rounding to the gram (at most 0.5 g). A site adds its checkweigher's
#: own in the recipes file's [settings] gross_mass_uncertainty_g.
DEFAULT_GROSS_MASS_UNCERTAINTY_G = 0.5

# --- GB 23350-2009 -------------------------------------------------------------------
#: k of eq. (1). Source: seed paper, eq. (1) ("k=0.6 in literature [2]"), GB 23350-2009.
K_2009 = 0.6

#: Void-ratio limits by category, percent. Source: seed paper Table 1; project mission.
LIMITS_2009 = {
    "alcoholic_drink": 55.0,
    "pastry": 60.0,
    "grain": 10.0,
    "health_food": 50.0,
    "cosmetics": 50.0,
    "other_food": 45.0,
}
CATEGORIES_2009 = tuple(LIMITS_2009)

#: Small-content rule (note to Table 1): when ALL single net contents are <= 30 g/mL
#: the limit is 75 %; when all are > 30 and <= 50 (i.e. the largest is in (30, 50]),
#: 60 %. It replaces the category limit. Source: seed paper, note to Table 1; mission.
SMALL_CONTENT_2009 = ((30.0, 75.0), (50.0, 60.0))

#: Layer limits. Source: project mission ("grain <= 2, others <= 3"). Note: the seed
#: paper's Table 1 prints "3 layers" for grain too; the mission's figure is used.
LAYERS_2009 = {"grain": 2}
LAYERS_2009_OTHERS = 3

#: Packaging cost at most 20 % of the price, every product. Source: project mission.
COST_SHARE_2009 = 20.0

# --- GB 23350-2021 + Amendment 1 -------------------------------------------------------
#: Limits by single-piece net content Q (g or mL): (upper edge inclusive, limit %).
#: Q <= 1 -> 85; 1 < Q <= 5 -> 70; 5 < Q <= 15 -> 60; 15 < Q <= 30 -> 50;
#: 30 < Q <= 50 -> 40; Q > 50 -> 30. Source: project mission (GB 23350-2021, 4.2).
BANDS_2021 = ((1.0, 85.0), (5.0, 70.0), (15.0, 60.0), (30.0, 50.0), (50.0, 40.0))
LIMIT_2021_ABOVE = 30.0

CATEGORIES_2021 = ("grain", "other_food", "cosmetics", "tea", "candy", "mooncake",
                   "zongzi", "pastry", "alcoholic_drink", "health_food")

#: Layer limits: grain products <= 3, other foods and cosmetics <= 4, mooncake and
#: zongzi <= 3 (Amendment 1). Source: project mission. Tea <= 3: Amendment 2 (press).
LAYERS_2021 = {"grain": 3, "mooncake": 3, "zongzi": 3, "tea": 3}
LAYERS_2021_OTHERS = 4
_LAYER_SOURCE_2021 = {"grain": SOURCE_2021, "mooncake": SOURCE_AMENDMENT_1_MISSION,
                      "zongzi": SOURCE_AMENDMENT_1_MISSION, "tea": SOURCE_AMENDMENT_2}

#: Amendment 2 (tea): k by kind of tea. Source: press reports (project mission).
TEA_KINDS = ("pressed", "named", "substitute", "other")
TEA_K_2025 = {"pressed": 9.0, "named": 20.0, "substitute": 60.0, "other": 13.0}
TEA_KIND_MEANING = {
    "pressed": "pressed tea",
    "named": "named tea",
    "substitute": "leaf and flower substitute tea",
    "other": "other tea and tea products",
}
#: The named teas Amendment 2 gives k = 20, as the press lists them.
NAMED_TEAS = ("太平猴魁", "六安瓜片", "安吉白茶", "武夷岩茶", "云南大叶种茶", "单丛茶", "毛峰",
              "白毫银针", "白牡丹", "寿(贡)眉", "陈皮")


@dataclass(frozen=True)
class CostRule:
    """Packaging cost at most ``share`` percent of the price, for packages priced above
    ``above_yuan`` (0: every price)."""

    share: float
    above_yuan: float
    source: str


#: Cost rules of the 2021 edition's amendments by category. Source: press reports.
COST_RULES_2021 = {
    "tea": CostRule(15.0, 200.0, SOURCE_AMENDMENT_2),
    "mooncake": CostRule(15.0, 100.0, SOURCE_AMENDMENT_1),
    "zongzi": CostRule(15.0, 100.0, SOURCE_AMENDMENT_1),
}
COST_RULE_2009 = CostRule(COST_SHARE_2009, 0.0, SOURCE_2009)

#: Tea (tea, tea products, flavoured tea): packaging mass at most 8 x the tea's mass.
#: Source: Amendment 2, press reports.
PACKAGING_MASS_RATIO_TEA = 8.0

#: Packaging materials the amendments forbid (precious metals, redwood), by category.
RESTRICTED_MATERIALS = ("precious_metal", "redwood")
MATERIAL_RULES_2021 = {"tea": SOURCE_AMENDMENT_2, "mooncake": SOURCE_AMENDMENT_1,
                       "zongzi": SOURCE_AMENDMENT_1}

#: Figures a recipe may state itself (``[recipes.SKU.limits]``) in place of the ones above.
OVERRIDABLE = ("layers", "packaging_mass_ratio", "packaging_cost_share", "cost_rule_above_yuan")


@dataclass(frozen=True)
class KValue:
    """A confirmed necessary spatial coefficient and where it comes from."""

    k: float
    source: str


#: The only k values of GB 23350-2021 Appendix A the project has confirmed.
#: Any other product must state k in its recipe (from the standard itself).
K_TABLE_2021 = {
    "tea": KValue(13.0, "GB 23350-2021 Appendix A, as reported in the project mission"),
    "candy": KValue(10.0, "GB 23350-2021 Appendix A, as reported in the project mission"),
    "mooncake": KValue(7.0, SOURCE_AMENDMENT_1_MISSION),
    "zongzi": KValue(5.0, SOURCE_AMENDMENT_1_MISSION),
}

CATEGORIES = tuple(dict.fromkeys(CATEGORIES_2009 + CATEGORIES_2021))


def tea_k(tea_kind: str) -> KValue:
    """k of a tea by its kind (Amendment 2, as press reports it)."""
    return KValue(TEA_K_2025[tea_kind], f"{SOURCE_AMENDMENT_2}: {TEA_KIND_MEANING[tea_kind]}")


def to_base_unit(net_content: float, unit: str) -> tuple[float, str]:
    """(Q in g or mL, "g" | "mL") for a declared net content in g, kg, mL or L.

    A converted value is rounded to 12 significant digits so that e.g. 0.005 kg is
    exactly the band edge 5 g (not 5.000000000000001)."""
    base, factor = NET_UNITS[unit]
    if factor == 1.0:
        return net_content, base
    return float(f"{net_content * factor:.12g}"), base


def limit_2009(category: str, largest_piece_q: float) -> tuple[float, str]:
    """(limit %, why) for GB 23350-2009: the small-content rule on the largest single
    net content Q (g or mL) of the package, else the category's limit."""
    for edge, limit in SMALL_CONTENT_2009:
        if largest_piece_q <= edge:
            low = "" if edge == SMALL_CONTENT_2009[0][0] else f"{SMALL_CONTENT_2009[0][0]:g} < "
            return limit, f"small-content rule: all single net contents {low}Q <= {edge:g}"
    return LIMITS_2009[category], f"category {category}"


def limit_2021(q: float) -> tuple[float, str]:
    """(limit %, why) for GB 23350-2021 from the single-piece net content Q (g or mL);
    each band's upper edge belongs to it ("1 < Q <= 5": 5 itself is in the 70 % band)."""
    lower = None
    for edge, limit in BANDS_2021:
        if q <= edge:
            band = f"Q <= {edge:g}" if lower is None else f"{lower:g} < Q <= {edge:g}"
            return limit, f"single-piece net content band {band}"
        lower = edge
    return LIMIT_2021_ABOVE, f"single-piece net content band Q > {lower:g}"


def layer_limit(edition: str, category: str) -> int:
    """Maximum number of packaging layers for a category under an edition."""
    if edition == "2009":
        return LAYERS_2009.get(category, LAYERS_2009_OTHERS)
    return LAYERS_2021.get(category, LAYERS_2021_OTHERS)


def layer_source(edition: str, category: str) -> str:
    """Where :func:`layer_limit`'s figure comes from."""
    if edition == "2009":
        return SOURCE_2009
    return _LAYER_SOURCE_2021.get(category, SOURCE_2021)


def cost_rule(edition: str, category: str) -> CostRule | None:
    """The packaging-cost rule for a category under an edition, or None (none known)."""
    if edition == "2009":
        return COST_RULE_2009
    return COST_RULES_2021.get(category)


def material_rule(edition: str, category: str) -> str | None:
    """Source of the no-precious-metals-or-redwood rule for a category, or None."""
    return MATERIAL_RULES_2021.get(category) if edition == "2021" else None


def formula(edition: str) -> str:
    """The void-ratio formula the edition prescribes, as text for reports."""
    if edition == "2009":
        return "X = [Vn - (1 + k)·V0] / Vn × 100 %"
    return "X = (Vn - Σ k_i·V0_i) / Vn × 100 %"
