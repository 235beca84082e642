"""Plain data the compliance rules work on: recipes, box figures, options, verdicts.

Lengths in mm, volumes in mm³, net contents in the recipe's unit (g, kg, mL, L),
ratios and limits in percent, uncertainties expanded (coverage factor k = 2).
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
    ``v0_uncertainty_mm3`` its expanded uncertainty."""

    net_content: float
    unit: str
    pieces: int = 1
    name: str = ""
    k: float | None = None
    kind: str | None = None
    v0_mm3: float | None = None
    v0_uncertainty_mm3: float | None = None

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
class Recipe:
    """One SKU: what the package holds and which rules judge it.

    ``index`` is the stable number the PLC selects it by (RECIPE_SELECT); ``layers``
    the declared number of packaging layers; ``mixed_limit_basis`` ("largest" or
    "smallest") says, for a 2021 mixed package, which piece's net content Q selects
    the limit band (the project has no confirmed rule for it, so the recipe states it).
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
    ``dimensions``: how the box dimensions' uncertainties combine into Vn's:
    "correlated" (linear sum of relative uncertainties, the safe upper bound) or
    "independent" (root sum of squares)."""

    guard_band: bool = True
    dimensions: str = "correlated"
    mm3_per_g: float = rules.DEFAULT_MM3_PER_BASE_UNIT["g"]
    mm3_per_ml: float = rules.DEFAULT_MM3_PER_BASE_UNIT["mL"]

    def mm3_per(self, base_unit: str) -> float:
        return self.mm3_per_g if base_unit == "g" else self.mm3_per_ml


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
            "reasons": list(self.reasons),
            "notes": list(self.notes) + [REASONS[c][1] for c in self.reasons],
            "plc_verdict": PLC_VERDICT[self.result],
            "plc_reasons": plc_reasons(self.reasons),
        }


def _rounded(x: float | None, digits: int = 6) -> float | None:
    return None if x is None else round(x, digits)
