"""From a ``packscan-measurement/1`` dict (capture contract) to a verdict dict.

Pure: plain dicts in, plain dicts out. The measurement's ``box`` gives the package's
circumscribed cuboid (mm) and its optional ``uncertainty`` object the expanded (k = 2)
uncertainty of ``length``, ``width``, ``height`` (mm) and ``volume`` (mm³).
"""
from __future__ import annotations

import math

from ..errors import PackscanError
from .model import BoxFigures, BoxUncertainty, JudgeOptions, Recipe, Verdict
from .verdict import judge


def _number(obj: dict, key: str, where: str) -> float:
    value = obj.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise PackscanError(f"measurement: {where}.{key}: {value!r} is not a finite number")
    return float(value)


def figures_from_measurement(measurement: dict) -> tuple[BoxFigures | None, BoxUncertainty | None]:
    """(box or None when the measurement found no object, uncertainty or None)."""
    if not isinstance(measurement, dict):
        raise PackscanError("measurement: not a JSON object")
    box = measurement.get("box")
    if box is None:
        return None, None
    if not isinstance(box, dict):
        raise PackscanError("measurement: box: not an object")
    figures = BoxFigures(*(_number(box, k, "box") for k in ("length", "width", "height")))
    u = measurement.get("uncertainty")
    if u is None:
        return figures, None
    if not isinstance(u, dict):
        raise PackscanError("measurement: uncertainty: not an object")
    unc = BoxUncertainty(*(_number(u, k, "uncertainty") for k in ("length", "width", "height")))
    if min(unc.length, unc.width, unc.height) < 0:
        raise PackscanError("measurement: uncertainty: expanded uncertainties must be >= 0 mm")
    return figures, unc


def judge_measurement(measurement: dict, recipe: Recipe, options: JudgeOptions,
                      layers: int | None = None, gross_mass_g: float | None = None) -> Verdict:
    """Verdict for a measurement dict; no box means VERDICT 4, object not found.
    ``gross_mass_g``: the part's measured gross mass (GROSS_MASS_G; None or 0: none)."""
    box, unc = figures_from_measurement(measurement)
    if box is None:
        v = Verdict(result="invalid", sku=recipe.sku, recipe_index=recipe.index,
                    edition=recipe.edition, category=recipe.category,
                    guard_band=options.guard_band)
        v.reasons.append("object_not_found")
        return v
    return judge(recipe, box, unc, layers, options, gross_mass_g=gross_mass_g)


def missing_recipe_verdict(what: str, guard_band: bool = True) -> Verdict:
    """VERDICT 4 / recipe missing or invalid, e.g. for an unknown RECIPE_SELECT index."""
    return Verdict(result="invalid", reasons=["recipe_invalid"], notes=[what], guard_band=guard_band)


def v0_from_measurement(measurement: dict, dimensions: str = "correlated"
                        ) -> tuple[float, float | None]:
    """(V0 mm³, its expanded uncertainty mm³ or None) of a measured initial package:
    the volume L·W·H of its circumscribed cuboid (GB 23350-2009's V0)."""
    box, unc = figures_from_measurement(measurement)
    if box is None:
        raise PackscanError("measurement: box: no object was found, nothing to teach")
    if min(box.length, box.width, box.height) <= 0:
        raise PackscanError("measurement: box: dimensions must be > 0 mm")
    if unc is None:
        return box.volume, None
    from .verdict import box_volume_uncertainty

    return box.volume, box_volume_uncertainty(box, unc, dimensions)
