"""Plain data the compliance rules work on: recipes, box figures, options, verdicts.

Lengths in mm, volumes in mm³, net contents in the recipe's unit (g, kg, mL, L),
masses in g, prices and costs in yuan, ratios and limits in percent, uncertainties
expanded (coverage factor k = 2).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from . import rules
from .reasons import PLC_VERDICT, REASONS, plc_reasons


@dataclass(frozen=True)
class Product:
    """One kind of commodity inside the sales package.

    ``net_content`` is the declared net content of ONE piece in ``unit``; ``pieces``
    how many such pieces the package holds. ``k`` is the necessary spatial coefficient
    the recipe states (2021 edition); ``kind`` names the k table entry to use when k is
    not stated. ``v0_mm3`` is the measured circumscribed-cuboid volume of one piece's
    initial package (2009 edition, written by ``packscan teach``) and
    ``v0_uncertainty_mm3`` its expanded uncertainty. ``kind`` also says what the piece
    is when it is not of the recipe's category (the mixing rules of Amendment 1).
    ``tea_kind`` (2021 tea: pressed, named, substitute, other) sets k by Amendment 2
    unless k is stated; ``value_yuan`` is the declared value of all this product's
    pieces in the package (the zongzi mixing rule)."""

    net_content: float
    unit: str
    pieces: int = 1
    name: str = ""
    k: float | None = None
    kind: str | None = None
    v0_mm3: float | None = None
    v0_uncertainty_mm3: float | None = None
    tea_kind: str | None = None
    value_yuan: float | None = None

    @property
    def q(self) -> float:
        """Single-piece net content in g or mL."""
        return rules.to_base_unit(self.net_content, self.unit)[0]

    @property
    def base_unit(self) -> str:
        return rules.to_base_unit(self.net_content, self.unit)[1]


@dataclass(frozen=True)
class SizeRange:
    """Expected outer size of the sales package, mm: (min, max) per axis, or None for
    an axis that is not checked."""

    length: tuple[float, float] | None
    width: tuple[float, float] | None
    height: tuple[float, float] | None


@dataclass(frozen=True)
class Materials:
    """Declared packaging materials the amendments restrict: True (used), False (not
    used) or None (not declared)."""

    precious_metal: bool | None = None
    redwood: bool | None = None


@dataclass(frozen=True)
class LimitOverrides:
    """Figures the recipe states in place of the ones the press reports (None: the
    reported figure). ``packaging_mass_ratio``: packaging mass over the tea's mass;
    ``packaging_cost_share``: percent of the price; ``cost_rule_above_yuan``: the price
    above which the cost rule applies."""

    layers: int | None = None
    packaging_mass_ratio: float | None = None
    packaging_cost_share: float | None = None
    cost_rule_above_yuan: float | None = None


@dataclass(frozen=True)
class Recipe:
    """One SKU: what the package holds and which rules judge it.

    ``index`` is the stable number the PLC selects it by (RECIPE_SELECT); ``layers``
    the declared number of packaging layers; ``mixed_limit_basis`` ("largest" or
    "smallest") says, for a 2021 mixed package, which piece's net content Q selects
    the limit band (the project has no confirmed rule for it, so the recipe states it).
    ``price_yuan`` / ``packaging_cost_yuan``: the package's declared sales price and
    packaging cost (the cost rules); ``packaging_mass_g``: its declared packaging mass
    (tea's mass rule, when no gross mass is measured); ``materials``: declared
    restricted materials; ``limits``: figures the recipe states itself.
    """

    sku: str
    index: int
    name: str
    edition: str
    category: str
    layers: int
    products: tuple[Product, ...]
    size_range: SizeRange | None = None
    mixed_limit_basis: str | None = None
    notes: str = ""
    price_yuan: float | None = None
    packaging_cost_yuan: float | None = None
    packaging_mass_g: float | None = None
    materials: Materials = Materials()
    limits: LimitOverrides = LimitOverrides()

    def kind_of(self, product: Product) -> str:
        """What a product is: its own ``kind``, else the recipe's category."""
        return product.kind or self.category


@dataclass(frozen=True)
class BoxFigures:
    """The sales package's circumscribed cuboid, mm (length >= width in the belt plane)."""

    length: float
    width: float
    height: float

    @property
    def volume(self) -> float:
        """Vn in mm³ (L·W·H)."""
        return self.length * self.width * self.height


@dataclass(frozen=True)
class BoxUncertainty:
    """Expanded uncertainty (k = 2) of each box dimension, mm."""

    length: float
    width: float
    height: float


@dataclass(frozen=True)
class JudgeOptions:
    """``guard_band``: decide with ISO 14253-1's guard band (True) or by plain
    comparison of X with the limit (False). ``mm3_per_g`` / ``mm3_per_ml``: the volume
    1 g or 1 mL of declared net content counts as (2021 edition's V0).
    ``gross_mass_uncertainty_g``: expanded uncertainty of a measured gross mass
    (GROSS_MASS_G), g. ``dimensions``: how the box dimensions' uncertainties combine into Vn's:
    "correlated" (linear sum of relative uncertainties, the safe upper bound) or
    "independent" (root sum of squares)."""

    guard_band: bool = True
    dimensions: str = "correlated"
    mm3_per_g: float = rules.DEFAULT_MM3_PER_BASE_UNIT["g"]
    mm3_per_ml: float = rules.DEFAULT_MM3_PER_BASE_UNIT["mL"]
    gross_mass_uncertainty_g: float = rules.DEFAULT_GROSS_MASS_UNCERTAINTY_G

    def mm3_per(self, base_unit: str) -> float:
        return self.mm3_per_g if base_unit == "g" else self.mm3_per_ml


REQUIREMENT_STATUSES = ("pass", "fail", "indeterminate", "not_checked", "not_applicable")


@dataclass(frozen=True)
class Requirement:
    """One requirement of the standard as judged for one package.

    ``status``: pass | fail | indeterminate (within the uncertainty of the limit: check
    by hand) | not_checked (it applies, but a figure it needs is not known: ``why`` says
    which) | not_applicable (e.g. a cost rule below its price threshold). ``figure`` and
    ``limit`` are in ``unit`` (None where there is none); ``reason`` is the verdict
    reason code it gives when it is why the package is not a pass."""

    name: str
    title: str
    status: str
    figure: float | str | None
    limit: float | str | None
    unit: str
    source: str
    why: str = ""
    reason: str | None = None

    def to_json(self) -> dict:
        figure = _rounded(self.figure) if isinstance(self.figure, float) else self.figure
        limit = _rounded(self.limit) if isinstance(self.limit, float) else self.limit
        return {"name": self.name, "title": self.title, "status": self.status,
                "figure": figure, "limit": limit, "unit": self.unit, "source": self.source,
                "why": self.why}


@dataclass
class Verdict:
    """The outcome of judging one package. ``result`` is pass | fail | indeterminate
    (within the uncertainty of the limit: check by hand) | invalid (no verdict:
    recipe invalid, object not found or out of range). ``reasons`` are codes from
    :data:`packscan.compliance.reasons.REASONS`, ``notes`` human sentences."""

    result: str
    reasons: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    sku: str = ""
    recipe_index: int | None = None
    edition: str | None = None
    category: str | None = None
    void_ratio: float | None = None       # percent
    limit: float | None = None            # percent
    limit_basis: str = ""
    uncertainty: float | None = None      # percentage points, k = 2
    guard_band: bool = True
    void_check: str | None = None         # pass | fail | indeterminate
    plot_ratio: float | None = None       # percent
    figures: dict = field(default_factory=dict)
    layers: dict = field(default_factory=dict)
    size_check: dict = field(default_factory=dict)
    requirements: list[Requirement] = field(default_factory=list)

    def to_json(self) -> dict:
        """The contract's ``verdict`` object; figures rounded to 1e-6 of their unit."""
        edition = self.edition
        return {
            "standard": rules.STANDARD_NAME.get(edition) if edition else None,
            "edition": edition,
            "rules": rules.RULES_NAME.get(edition) if edition else None,
            "formula": rules.formula(edition) if edition else None,
            "sku": self.sku,
            "recipe_index": self.recipe_index,
            "category": self.category,
            "result": self.result,
            "void_ratio": _rounded(self.void_ratio),
            "limit": _rounded(self.limit),
            "limit_basis": self.limit_basis,
            "uncertainty": _rounded(self.uncertainty),
            "guard_band": self.guard_band,
            "dimension_errors": self.figures.get("dimension_errors"),
            "void_check": self.void_check,
            "plot_ratio": _rounded(self.plot_ratio),
            "layers": self.layers,
            "size_check": self.size_check,
            "figures": self.figures,
            "requirements": [r.to_json() for r in self.requirements],
            "not_checked": [r.name for r in self.requirements if r.status == "not_checked"],
            "reasons": list(self.reasons),
            "notes": list(self.notes) + [REASONS[c][1] for c in self.reasons],
            "plc_verdict": PLC_VERDICT[self.result],
            "plc_reasons": plc_reasons(self.reasons),
        }


def _rounded(x: float | None, digits: int = 6) -> float | None:
    return None if x is None else round(x, digits)
