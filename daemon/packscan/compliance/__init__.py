"""GB 23350 compliance: void ratio, limits, layers, uncertainty and verdicts.

Pure functions on plain data (:mod:`.rules`, :mod:`.model`, :mod:`.verdict`,
:mod:`.requirements`, :mod:`.measurement`); the PLC contract's verdict and reason numbers are in
:mod:`.codes`. Recipes files are read by :mod:`packscan.config.recipes`.
"""
from __future__ import annotations

from .measurement import figures_from_measurement, judge_measurement, missing_recipe_verdict
from .model import (
    BoxFigures,
    BoxUncertainty,
    JudgeOptions,
    LimitOverrides,
    Materials,
    Product,
    Recipe,
    Requirement,
    SizeRange,
    Verdict,
)
from .reasons import PLC_VERDICT, REASONS, plc_reasons
from .verdict import guard_band_decision, judge, plot_ratio, void_ratio_2009, void_ratio_2021

__all__ = [
    "BoxFigures", "BoxUncertainty", "JudgeOptions", "LimitOverrides", "Materials", "PLC_VERDICT",
    "Product", "REASONS", "Recipe", "Requirement", "SizeRange", "Verdict", "figures_from_measurement", "guard_band_decision",
    "judge", "judge_measurement", "missing_recipe_verdict", "plc_reasons", "plot_ratio",
    "void_ratio_2009", "void_ratio_2021",
]
