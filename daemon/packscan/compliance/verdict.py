"""Void ratio, plot ratio, uncertainty propagation and the guard-band decision.

Pure functions on plain data (see :mod:`.model`): no I/O. Volumes mm³, lengths mm,
ratios percent, uncertainties expanded (k = 2): in mm for lengths, mm³ for volumes,
percentage points for ratios. The three box dimensions come from one instrument, so
their errors may be correlated (a scale error enlarges all three): by default their
relative uncertainties add linearly, the upper bound for any correlation; the option
``dimensions="independent"`` combines them as a root sum of squares.
"""
from __future__ import annotations

import dataclasses
import math

from . import rules
from .model import BoxFigures, BoxUncertainty, JudgeOptions, Product, Recipe, Requirement, Verdict
from .requirements import other_requirements

#: X is compared with the limit after removing floating-point noise at this scale
#: (percentage points), so that a package computed to be exactly on the limit passes.
EDGE_TOLERANCE_PP = 1e-9


def void_ratio_2009(vn: float, v0: float, k: float = rules.K_2009) -> float:
    """GB 23350-2009 eq. (1): X = [Vn − (1+k)·V0] / Vn × 100, percent (Vn, V0 in mm³)."""
    return (vn - (1.0 + k) * v0) / vn * 100.0


def void_ratio_2021(vn: float, kv0: list[tuple[float, float]]) -> float:
    """GB 23350-2021: X = (Vn − Σ k_i·V0_i) / Vn × 100, percent; ``kv0`` is (k_i, V0_i mm³)."""
    return (vn - sum(k * v0 for k, v0 in kv0)) / vn * 100.0


def plot_ratio(commodity_volume: float, package_volume: float) -> float:
    """Seed eq. (2): ρ = V1 / V2 × 100, percent (commodity over sales package volume)."""
    return commodity_volume / package_volume * 100.0


def box_volume_uncertainty(box: BoxFigures, u: BoxUncertainty,
                           dimensions: str = "correlated") -> float:
    """Expanded uncertainty of Vn = L·W·H, mm³: ``correlated`` (default) adds the
    relative uncertainties, ``independent`` takes their root sum of squares."""
    rel = (u.length / box.length, u.width / box.width, u.height / box.height)
    if dimensions == "independent":
        return box.volume * math.sqrt(sum(r * r for r in rel))
    return box.volume * sum(rel)


def void_uncertainty_2009(vn: float, u_vn: float, v0: float, u_v0: float,
                          k: float = rules.K_2009) -> float:
    """U(X) for eq. (1), percentage points: ∂X/∂Vn = (1+k)V0/Vn², ∂X/∂V0 = −(1+k)/Vn."""
    return 100.0 * (1.0 + k) * math.hypot(v0 * u_vn / vn ** 2, u_v0 / vn)


def void_uncertainty_2021(vn: float, u_vn: float, kv0_sum: float) -> float:
    """U(X) for the 2021 formula, percentage points; V0 from declared content is exact."""
    return 100.0 * kv0_sum * u_vn / vn ** 2


def guard_band_decision(x: float, u: float | None, limit: float, guard_band: bool = True) -> str:
    """ISO 14253-1 decision for an upper limit: pass when X + U <= limit, fail when
    X − U > limit, otherwise indeterminate. With the guard band off, a plain
    comparison (pass when X <= limit). ``u`` None with the guard band on: indeterminate.
    All in percent / percentage points."""
    tol = EDGE_TOLERANCE_PP
    if not guard_band:
        return "pass" if x <= limit + tol else "fail"
    if u is None:
        return "indeterminate"
    if x + u <= limit + tol:
        return "pass"
    if x - u > limit + tol:
        return "fail"
    return "indeterminate"


def resolve_k(product: Product, recipe: Recipe) -> rules.KValue | None:
    """k for a product: 2009 -> 0.6; 2021 -> the recipe's stated k, else for a tea with
    a ``tea_kind`` Amendment 2's k of that kind, else the confirmed table entry for the
    product's ``kind`` (or the recipe's category); None if none of these."""
    if recipe.edition == "2009":
        return rules.KValue(rules.K_2009, rules.SOURCE_SEED)
    if product.k is not None:
        return rules.KValue(product.k, rules.SOURCE_RECIPE)
    if product.tea_kind is not None and recipe.kind_of(product) == "tea":
        return rules.tea_k(product.tea_kind)
    return rules.K_TABLE_2021.get(recipe.kind_of(product))


def recipe_problems(recipe: Recipe) -> list[str]:
    """Why a recipe cannot be used to judge (empty when it can)."""
    problems = []
    for i, p in enumerate(recipe.products):
        where = f"products[{i}]"
        if recipe.edition == "2009" and p.v0_mm3 is None:
            problems.append(f"{where}.v0_mm3: not taught (run packscan teach --sku {recipe.sku} CAPTURE)")
        if recipe.edition == "2021" and resolve_k(p, recipe) is None:
            problems.append(f"{where}.k: not stated and not in the confirmed k table "
                            f"({', '.join(rules.K_TABLE_2021)}); state k from GB 23350-2021 Appendix A")
    if recipe.edition == "2021" and len(recipe.products) > 1 and recipe.mixed_limit_basis is None:
        problems.append("mixed_limit_basis: a mixed package must state which piece's net content selects the limit")
    return problems


def _limit(recipe: Recipe) -> tuple[float, str]:
    qs = [p.q for p in recipe.products]
    unit = recipe.products[0].base_unit
    if recipe.edition == "2009":
        limit, why = rules.limit_2009(recipe.category, max(qs))
        return limit, f"{why} (largest single net content {max(qs):g} {unit})"
    if len(qs) == 1 or recipe.mixed_limit_basis == "largest":
        q = max(qs)
    else:
        q = min(qs)
    limit, why = rules.limit_2021(q)
    return limit, f"{why}, Q = {q:g} {unit}"


def _size_check(recipe: Recipe, box: BoxFigures) -> dict:
    if recipe.size_range is None:
        return {"checked": False}
    out = {"checked": True, "ok": True, "outside": []}
    for axis in ("length", "width", "height"):
        if getattr(recipe.size_range, axis) is None:
            continue
        lo, hi = getattr(recipe.size_range, axis)
        value = getattr(box, axis)
        if not lo <= value <= hi:
            out["ok"] = False
            out["outside"].append(f"{axis} {value:g} mm not in [{lo:g}, {hi:g}]")
    return out


def _void_requirement(v: Verdict, recipe: Recipe, uncertainty_known: bool) -> Requirement:
    source = (f"{rules.SOURCE_SEED}; limits: seed Table 1, project mission" if recipe.edition == "2009"
              else rules.SOURCE_2021)
    u = ("no uncertainty given" if v.uncertainty is None
         else f"U = {v.uncertainty:.2f} pp (k = 2)")
    decided = "guard band (ISO 14253-1)" if v.guard_band else "plain comparison, guard band off"
    reason = {"fail": "void_ratio_over_limit",
              "indeterminate": "void_ratio_within_uncertainty" if uncertainty_known or not v.guard_band
              else "uncertainty_unknown"}.get(v.void_check)
    return Requirement("void_ratio", f"void ratio at most {v.limit:g} %", v.void_check,
                       v.void_ratio, v.limit, "%", source,
                       f"X = {v.void_ratio:.2f} %, {u}; limit by {v.limit_basis}; {decided}",
                       reason)


def _layers(recipe: Recipe, layers: int | None) -> tuple[dict, Requirement]:
    count = recipe.layers if layers is None else layers
    limit, source = recipe.limits.layers, rules.SOURCE_RECIPE
    if limit is None:
        limit = rules.layer_limit(recipe.edition, recipe.category)
        source = rules.layer_source(recipe.edition, recipe.category)
    ok = count <= limit
    counted = "declared in the recipe" if layers is None else "given"
    requirement = Requirement("layers", f"at most {limit} packaging layers", "pass" if ok else "fail",
                              count, limit, "layers", source,
                              f"{count} layers ({counted})", None if ok else "layers_over_limit")
    return {"count": count, "limit": limit, "ok": ok, "source": counted}, requirement


def judge(recipe: Recipe, box: BoxFigures, uncertainty: BoxUncertainty | None,
          layers: int | None = None, options: JudgeOptions = JudgeOptions(), *,
          gross_mass_g: float | None = None) -> Verdict:
    """Judge one sales package against its recipe and edition.

    ``box``: the package's circumscribed cuboid (mm); ``uncertainty``: expanded (k = 2)
    uncertainty of its dimensions (mm) or None when unknown; ``layers``: counted layers
    (None: the recipe's declared count); ``gross_mass_g``: the package's measured gross
    mass, g (None or 0: not measured). Every requirement that applies is listed in
    ``requirements``. A package failing any one requirement fails; no requirement
    failing but one indeterminate gives indeterminate; a requirement that could not be
    checked (a figure it needs is not known) does not decide and is listed in the
    verdict's ``not_checked``."""
    v = Verdict(result="invalid", sku=recipe.sku, recipe_index=recipe.index,
                edition=recipe.edition, category=recipe.category, guard_band=options.guard_band)
    problems = recipe_problems(recipe)
    if problems:
        v.reasons.append("recipe_invalid")
        v.notes += [f"recipe {recipe.sku}: {p}" for p in problems]
        return v
    dims = (box.length, box.width, box.height)
    if not all(math.isfinite(d) and d > 0 for d in dims):
        v.reasons.append("object_not_found")
        v.notes.append("no valid package box (dimensions must be finite and > 0 mm)")
        return v

    vn = box.volume
    v.limit, v.limit_basis = _limit(recipe)
    u_vn = (None if uncertainty is None
            else box_volume_uncertainty(box, uncertainty, options.dimensions))
    if recipe.edition == "2009":
        v0 = sum(p.pieces * p.v0_mm3 for p in recipe.products)
        u_v0 = math.sqrt(sum((p.pieces * (p.v0_uncertainty_mm3 or 0.0)) ** 2 for p in recipe.products))
        v.void_ratio = void_ratio_2009(vn, v0)
        if u_vn is not None:
            v.uncertainty = void_uncertainty_2009(vn, u_vn, v0, u_v0)
        v.figures = {"vn_mm3": vn, "v0_mm3": v0, "k": rules.K_2009, "u_v0_mm3": u_v0}
        if options.guard_band and any(p.v0_uncertainty_mm3 is None for p in recipe.products):
            v.notes.append("the recipe states no uncertainty of the taught V0: taken as 0")
        commodity = v0
    else:
        terms = []
        for p in recipe.products:
            kv = resolve_k(p, recipe)
            v0_i = p.pieces * p.q * options.mm3_per(p.base_unit)
            terms.append({"name": p.name, "pieces": p.pieces, "q": p.q, "unit": p.base_unit,
                          "v0_mm3": v0_i, "k": kv.k, "k_source": kv.source})
            if p.k is None and p.tea_kind is None and recipe.kind_of(p) == "tea":
                v.notes.append(f"{p.name or 'tea'}: tea_kind not stated: k = {kv.k:g} (other tea); "
                               f"Amendment 2 gives pressed tea {rules.TEA_K_2025['pressed']:g}, named "
                               f"teas {rules.TEA_K_2025['named']:g}, substitute teas "
                               f"{rules.TEA_K_2025['substitute']:g}: state it in the recipe")
        kv0 = [(t["k"], t["v0_mm3"]) for t in terms]
        v.void_ratio = void_ratio_2021(vn, kv0)
        if u_vn is not None:
            v.uncertainty = void_uncertainty_2021(vn, u_vn, sum(k * x for k, x in kv0))
        commodity = sum(t["v0_mm3"] for t in terms)
        v.figures = {"vn_mm3": vn, "v0_mm3": commodity, "products": terms}
    v.figures["u_vn_mm3"] = u_vn
    v.figures["dimension_errors"] = options.dimensions
    v.plot_ratio = plot_ratio(commodity, vn)

    if gross_mass_g:
        v.figures["gross_mass_g"] = gross_mass_g

    v.void_check = guard_band_decision(v.void_ratio, v.uncertainty if options.guard_band else None,
                                       v.limit, options.guard_band)
    if options.guard_band and uncertainty is None:
        v.notes.append("the measurement states no uncertainty: the guard band cannot be applied")
    v.layers, layer_requirement = _layers(recipe, layers)
    v.size_check = _size_check(recipe, box)
    v.requirements = ([_void_requirement(v, recipe, uncertainty is not None), layer_requirement]
                      + other_requirements(recipe, gross_mass_g, options))

    if not v.size_check.get("ok", True):
        v.reasons.append("object_out_of_range")
        v.notes += v.size_check["outside"]
        return v  # result stays "invalid": not a verdict on this SKU
    for r in v.requirements:
        if r.status in ("fail", "indeterminate") and r.reason and r.reason not in v.reasons:
            v.reasons.append(r.reason)
        if r.status == "not_checked":
            v.notes.append(f"not checked: {r.title}: {r.why}")
    statuses = {r.status for r in v.requirements}
    v.result = "fail" if "fail" in statuses else "indeterminate" if "indeterminate" in statuses else "pass"
    return v


def recipe_rules(recipe: Recipe, options: JudgeOptions = JudgeOptions()) -> list[Requirement]:
    """The requirements that apply to a recipe, as they judge it (for reports): figures
    are the recipe's own where it states them (``status`` empty; ``why`` the void-ratio
    formula with each product's k and its source). A recipe that cannot be judged gives
    one entry, ``recipe``, saying why."""
    problems = recipe_problems(recipe)
    if problems:
        return [Requirement("recipe", "the recipe cannot be judged", "", None, None, "", "",
                            "; ".join(problems))]
    limit, basis = _limit(recipe)
    ks = "; ".join(f"{p.name or f'product {i + 1}'}: k = {kv.k:g} ({kv.source})"
                   for i, p in enumerate(recipe.products) for kv in (resolve_k(p, recipe),))
    void = Requirement("void_ratio", f"void ratio at most {limit:g} %", "", None, limit, "%",
                       rules.SOURCE_SEED if recipe.edition == "2009" else rules.SOURCE_2021,
                       f"{rules.formula(recipe.edition)}; limit by {basis}; {ks}")
    _, layers = _layers(recipe, None)
    others = other_requirements(recipe, None, options)
    return [void, dataclasses.replace(layers, status="")] + [
        dataclasses.replace(r, status="", figure=None, why="") for r in others]
