"""The recipes file (config/recipes.toml): schema, loader and the teach write-back.

One entry per SKU under ``[recipes.SKU]`` with its products under
``[[recipes.SKU.products]]``; ``[settings]`` holds the guard-band switch and the
net-content-to-volume rule. Every problem is reported as one line
``FILE: recipes.SKU.key: what (allowed: ...)``. This module is the I/O shell; the rules
themselves are in :mod:`packscan.compliance`.
"""
from __future__ import annotations

import os
import re
import tempfile
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

from ..compliance import rules
from ..compliance.measurement import judge_measurement
from ..compliance.model import JudgeOptions, LimitOverrides, Materials, Product, Recipe, SizeRange
from ..compliance.requirements import design_failures
from ..errors import PackscanError
from .schema import ConfigError, Key, ListOf, MapOf, Section, parse_toml, validate

FORMAT = "packscan-recipes/1"
SKU_PATTERN = r"[A-Za-z0-9_-]+"

_range = Key("list[float]", None, "expected (min, max) in mm", lo=0.0, length=2)

PRODUCT = Section({
    "name": Key("str", "", "what the piece is"),
    "net_content": Key("float", doc="declared net content of ONE piece", lo=1e-9),
    "unit": Key("str", doc="unit of net_content", choices=tuple(rules.NET_UNITS)),
    "pieces": Key("int", 1, "number of such pieces in the package", lo=1, hi=100000),
    "k": Key("float", None, "necessary spatial coefficient (2021; GB 23350-2021 Appendix A)", lo=1e-9),
    "kind": Key("str", None, "what the piece is when not of the recipe's category (2021); "
                "also the k table entry when k is not stated", choices=rules.CATEGORIES_2021),
    "tea_kind": Key("str", None, "2021 tea: kind of tea, sets k by Amendment 2 unless k is stated",
                    choices=rules.TEA_KINDS),
    "value_yuan": Key("float", None, "declared value of all this product's pieces, yuan", lo=0.0),
    "v0_mm3": Key("float", None, "measured V0 of one piece's initial package (2009; written by teach)", lo=1e-9),
    "v0_uncertainty_mm3": Key("float", None, "expanded uncertainty (k = 2) of v0_mm3", lo=0.0),
})

MATERIALS = Section({name: Key("bool", None, f"the packaging uses {name.replace('_', ' ')}")
                     for name in rules.RESTRICTED_MATERIALS},
                    "declared restricted packaging materials", optional=True)

LIMITS = Section({
    "layers": Key("int", None, "layer limit in place of the standard's", lo=1, hi=50),
    "packaging_mass_ratio": Key("float", None, "tea: packaging mass limit over the tea's mass", lo=1e-9),
    "packaging_cost_share": Key("float", None, "packaging cost limit, percent of the price", lo=0.0, hi=100.0),
    "cost_rule_above_yuan": Key("float", None, "price above which the cost rule applies", lo=0.0),
}, "figures the recipe states in place of the reported ones", optional=True)

RECIPE = Section({
    "index": Key("int", doc="stable recipe number the PLC selects (RECIPE_SELECT)", lo=0, hi=65535),
    "name": Key("str", "", "product name"),
    "edition": Key("str", doc="GB 23350 edition", choices=rules.EDITIONS),
    "category": Key("str", doc="product category", choices=rules.CATEGORIES),
    "layers": Key("int", doc="declared number of packaging layers", lo=1, hi=50),
    "mixed_limit_basis": Key("str", None, "2021 mixed package: whose Q selects the limit",
                             choices=("largest", "smallest")),
    "notes": Key("str", "", "free text"),
    "price_yuan": Key("float", None, "declared sales price of the package, yuan", lo=1e-9),
    "packaging_cost_yuan": Key("float", None, "declared packaging cost, yuan", lo=0.0),
    "packaging_mass_g": Key("float", None, "declared packaging mass, g", lo=0.0),
    "materials": MATERIALS,
    "limits": LIMITS,
    "size_mm": Section({"length": _range, "width": _range, "height": _range},
                       "expected outer size of the sales package", optional=True),
    "products": ListOf(PRODUCT, "what the package holds", min_count=1),
})

SCHEMA = Section({
    "format": Key("str", FORMAT, "file format", choices=(FORMAT,)),
    "settings": Section({
        "guard_band": Key("bool", True, "decide with the ISO 14253-1 guard band"),
        "mm3_per_g": Key("float", rules.DEFAULT_MM3_PER_BASE_UNIT["g"], "V0 per g of net content", lo=1e-9),
        "mm3_per_ml": Key("float", rules.DEFAULT_MM3_PER_BASE_UNIT["mL"], "V0 per mL of net content", lo=1e-9),
        "dimension_errors": Key("str", "correlated", "how the box dimensions' uncertainties combine",
                                choices=("correlated", "independent")),
        "gross_mass_uncertainty_g": Key("float", rules.DEFAULT_GROSS_MASS_UNCERTAINTY_G,
                                        "expanded uncertainty of a measured gross mass, g", lo=0.0),
    }, optional=True),
    "recipes": MapOf(RECIPE, "one entry per SKU", min_count=1, name_pattern=SKU_PATTERN),
})


@dataclass
class RecipeBook:
    """Validated recipes by SKU and by PLC index, plus the file's judge options."""

    path: str
    recipes: dict[str, Recipe]
    options: JudgeOptions = field(default_factory=JudgeOptions)

    def __post_init__(self):
        self._by_index = {r.index: r for r in self.recipes.values()}

    def by_sku(self, sku: str) -> Recipe:
        try:
            return self.recipes[sku]
        except KeyError:
            raise PackscanError(f"{self.path}: recipes.{sku}: no such recipe "
                                f"(known: {', '.join(self.recipes) or 'none'})") from None

    def by_index(self, index: int) -> Recipe | None:
        """The recipe the PLC selects with RECIPE_SELECT = index, or None."""
        return self._by_index.get(index)


def _semantic_errors(name: str, r: dict) -> list[str]:
    at = f"recipes.{name}"
    err = []
    edition, category = r["edition"], r["category"]
    allowed = rules.CATEGORIES_2009 if edition == "2009" else rules.CATEGORIES_2021
    if category not in allowed:
        err.append(f"{at}.category: {category!r} is not a category of the {edition} edition "
                   f"(allowed: {', '.join(allowed)})")
    for axis, rng in (r["size_mm"] or {}).items():
        if rng is not None and rng[0] > rng[1]:
            err.append(f"{at}.size_mm.{axis}: min {rng[0]:g} > max {rng[1]:g}")
    products = r["products"]
    if edition == "2021" and len(products) > 1 and r["mixed_limit_basis"] is None:
        err.append(f"{at}.mixed_limit_basis: missing for a mixed package: the project has no "
                   f"confirmed rule for which piece's net content selects the limit "
                   f"(allowed: 'largest', 'smallest')")
    for i, p in enumerate(products):
        pat = f"{at}.products[{i}]"
        if edition == "2009":
            for key in ("k", "kind", "tea_kind"):
                if p[key] is not None:
                    err.append(f"{pat}.{key}: not used by the 2009 edition (k = 0.6 by eq. (1)); remove it")
        else:
            for key in ("v0_mm3", "v0_uncertainty_mm3"):
                if p[key] is not None:
                    err.append(f"{pat}.{key}: not used by the 2021 edition (V0 comes from the "
                               f"declared net content); remove it")
            kind = p["kind"] or category
            if p["tea_kind"] is not None and kind != "tea":
                err.append(f"{pat}.tea_kind: only for tea (this product is {kind}); remove it")
            if p["k"] is None and p["tea_kind"] is None and kind not in rules.K_TABLE_2021:
                err.append(f"{pat}.k: missing: state k from GB 23350-2021 Appendix A (confirmed "
                           f"table: {', '.join(f'{n} {v.k:g}' for n, v in rules.K_TABLE_2021.items())})")
    return err


def _design_errors(recipe: Recipe) -> list[str]:
    """A recipe that fails a requirement by its own declarations is refused, one line
    per rule: every package of it would be excessive."""
    return [f"recipes.{recipe.sku}: refused as non-compliant by design: {r.title} "
            f"({r.why}; {r.source})" for r in design_failures(recipe)]


def _recipe(name: str, r: dict) -> Recipe:
    size = r["size_mm"] or {}
    size_range = None
    if any(size.get(a) is not None for a in ("length", "width", "height")):
        size_range = SizeRange(*(tuple(size[a]) if size.get(a) is not None else None
                                 for a in ("length", "width", "height")))
    products = tuple(Product(**p) for p in r["products"])
    return Recipe(sku=name, index=r["index"], name=r["name"], edition=r["edition"],
                  category=r["category"], layers=r["layers"], products=products,
                  size_range=size_range, mixed_limit_basis=r["mixed_limit_basis"], notes=r["notes"],
                  price_yuan=r["price_yuan"], packaging_cost_yuan=r["packaging_cost_yuan"],
                  packaging_mass_g=r["packaging_mass_g"], materials=Materials(**(r["materials"] or {})),
                  limits=LimitOverrides(**(r["limits"] or {})))


def recipes_from_document(doc: dict, file: str) -> RecipeBook:
    """Validate a parsed recipes document; raises ConfigError listing every problem."""
    value, errors = validate(doc, SCHEMA, file)
    if not errors:
        seen: dict[int, str] = {}
        for name, r in value["recipes"].items():
            if r is None:
                continue
            errors += [f"{file}: {e}" for e in _semantic_errors(name, r)]
            errors += [f"{file}: {e}" for e in _design_errors(_recipe(name, r))]
            if r["index"] in seen:
                errors.append(f"{file}: recipes.{name}.index: {r['index']} is already used by "
                              f"recipes.{seen[r['index']]} (indices must be unique)")
            seen.setdefault(r["index"], name)
    if errors:
        raise ConfigError(errors)
    recipes = {name: _recipe(name, r) for name, r in value["recipes"].items()}
    s = value["settings"] or {}
    options = JudgeOptions(guard_band=s.get("guard_band", True),
                           mm3_per_g=s.get("mm3_per_g", rules.DEFAULT_MM3_PER_BASE_UNIT["g"]),
                           mm3_per_ml=s.get("mm3_per_ml", rules.DEFAULT_MM3_PER_BASE_UNIT["mL"]),
                           dimensions=s.get("dimension_errors", "correlated"),
                           gross_mass_uncertainty_g=s.get("gross_mass_uncertainty_g",
                                                          rules.DEFAULT_GROSS_MASS_UNCERTAINTY_G))
    return RecipeBook(file, recipes, options)


def load_recipes(path: str | os.PathLike) -> RecipeBook:
    """Read and validate a recipes file; raises ConfigError (one line per problem)."""
    return recipes_from_document(parse_toml(path), str(path))


# --- teach write-back ----------------------------------------------------------------

_HEADER = re.compile(r"^\s*\[")


def _products_header(sku: str) -> re.Pattern:
    q = re.escape(sku)
    return re.compile(rf"^\s*\[\[\s*recipes\s*\.\s*(?:{q}|\"{q}\"|'{q}')\s*\.\s*products\s*\]\]\s*(#.*)?$")


def set_taught_v0(text: str, sku: str, product: int, v0_mm3: float, u_v0_mm3: float | None,
                  comment: str, file: str = "recipes") -> str:
    """Return ``text`` with ``v0_mm3`` (and ``v0_uncertainty_mm3``) of product
    ``product`` (0-based) of ``sku`` set, preceded by ``# comment``; every other line,
    comment included, is kept as it is. Pure text edit; raises PackscanError when the
    product table cannot be found as a ``[[recipes.SKU.products]]`` header."""
    lines = text.splitlines(keepends=True)
    header = _products_header(sku)
    starts = [i for i, line in enumerate(lines) if header.match(line)]
    if product >= len(starts):
        raise PackscanError(f"{file}: recipes.{sku}.products[{product}]: no "
                            f"[[recipes.{sku}.products]] table to write v0_mm3 into")
    begin = starts[product] + 1
    end = next((i for i in range(begin, len(lines)) if _HEADER.match(lines[i])), len(lines))
    body = lines[begin:end]
    keys = {"v0_mm3": v0_mm3, "v0_uncertainty_mm3": u_v0_mm3}
    assign = {k: re.compile(rf"^\s*{k}\s*=") for k in keys}
    # drop the previous values and the teach comment directly above them
    kept: list[str] = []
    for line in body:
        if any(p.match(line) for p in assign.values()):
            while kept and kept[-1].lstrip().startswith("# taught "):
                kept.pop()
            continue
        kept.append(line)
    # insert after the table's last key, before any trailing blank or comment lines
    # (they usually introduce what follows)
    cut = len(kept)
    while cut and (kept[cut - 1].strip() == "" or kept[cut - 1].lstrip().startswith("#")):
        cut -= 1
    if cut and not kept[cut - 1].endswith("\n"):
        kept[cut - 1] += "\n"
    new = [f"# {comment}\n", f"v0_mm3 = {v0_mm3:.1f}\n"]
    if u_v0_mm3 is not None:
        new.append(f"v0_uncertainty_mm3 = {u_v0_mm3:.1f}\n")
    out = lines[:begin] + kept[:cut] + new + kept[cut:] + lines[end:]
    return "".join(out)


def teach_v0(path: str | os.PathLike, sku: str, v0_mm3: float, u_v0_mm3: float | None,
             source: str, when: datetime, product: int | None = None) -> int:
    """Store a measured V0 into recipe ``sku`` of the recipes file, in place.

    Keeps every other line and comment; adds ``# taught <when> from <source>``. The
    edited text is validated before it replaces the file (atomically), so a failure
    leaves the file untouched. ``product`` (0-based) is needed when the recipe has
    several products. Returns the product index written."""
    path = Path(path)
    book = load_recipes(path)
    recipe = book.by_sku(sku)
    if recipe.edition != "2009":
        raise PackscanError(f"{path}: recipes.{sku}.edition: teach stores the measured V0 of the "
                            f"2009 edition; the {recipe.edition} edition takes V0 from the net content")
    if product is None:
        if len(recipe.products) > 1:
            raise PackscanError(f"{path}: recipes.{sku}.products: {len(recipe.products)} products; "
                                f"say which one was measured (--product 1..{len(recipe.products)})")
        product = 0
    if not 0 <= product < len(recipe.products):
        raise PackscanError(f"{path}: recipes.{sku}.products: no product {product + 1} "
                            f"(allowed: 1..{len(recipe.products)})")
    text = path.read_text(encoding="utf-8")
    comment = f"taught {when.isoformat(timespec='seconds')} from {source}"
    new_text = set_taught_v0(text, sku, product, v0_mm3, u_v0_mm3, comment, str(path))
    import tomllib

    try:
        recipes_from_document(tomllib.loads(new_text), str(path))
    except (tomllib.TOMLDecodeError, ConfigError) as exc:
        raise PackscanError(f"{path}: teach: the edited file would not be valid "
                            f"({' '.join(str(exc).split())}); file left unchanged") from None
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(new_text)
        os.chmod(tmp, path.stat().st_mode & 0o7777)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return product


def verdict_json(measurement_json: dict, recipes_path: str, sku: str) -> dict:
    """The contract's ``verdict`` object for a ``packscan-measurement/1`` dict, judged
    with recipe ``sku`` of the recipes file ``recipes_path``. A malformed recipes file or
    an unknown SKU raises a one-line :class:`~packscan.errors.PackscanError`."""
    book = load_recipes(recipes_path)
    recipe = book.by_sku(sku)
    return judge_measurement(measurement_json, recipe, book.options).to_json()
