"""Reason codes of a verdict and their VERDICT / VERDICT_REASONS values (PLC contract).

VERDICT: 1 pass, 2 fail, 3 indeterminate, 4 no valid measurement (our result
"invalid"). VERDICT_REASONS bits: 0 void ratio over limit, 1 layer count over limit,
2 recipe missing or invalid, 3 object not found, 4 object out of the measuring volume
(also used for a package outside its recipe's expected outer size), 5 device fault,
8 another requirement of the standard (packaging mass, packaging cost, materials,
mixing with other products; the stored verdict's ``requirements`` say which).
Bit 0 is set whenever the void ratio is why the package is not a pass: over the limit
(fail) or within the uncertainty of the limit (indeterminate); bit 8 likewise for the
other requirements.
"""
from __future__ import annotations

from .codes import Reason, VerdictCode

PLC_VERDICT = {"pass": int(VerdictCode.PASS), "fail": int(VerdictCode.FAIL),
               "indeterminate": int(VerdictCode.INDETERMINATE), "invalid": int(VerdictCode.NO_MEASUREMENT)}

#: reason code -> (VERDICT_REASONS bit, text)
REASONS = {
    "void_ratio_over_limit": (Reason.VOID_RATIO_OVER_LIMIT, "void ratio over the limit"),
    "void_ratio_within_uncertainty": (Reason.VOID_RATIO_OVER_LIMIT, "void ratio within the measurement uncertainty of the limit: check by hand"),
    "uncertainty_unknown": (Reason.VOID_RATIO_OVER_LIMIT, "the measurement states no uncertainty, so the guard band cannot be applied: check by hand"),
    "layers_over_limit": (Reason.LAYERS_OVER_LIMIT, "packaging layer count over the limit"),
    "recipe_invalid": (Reason.RECIPE_INVALID, "recipe missing or invalid"),
    "object_not_found": (Reason.OBJECT_NOT_FOUND, "object not found"),
    "object_out_of_range": (Reason.OUT_OF_VOLUME, "object out of the measuring volume or outside the recipe's expected outer size"),
    "device_fault": (Reason.DEVICE_FAULT, "device fault during acquisition"),
    "packaging_mass_over_limit": (Reason.OTHER_REQUIREMENT, "packaging mass over the limit"),
    "packaging_mass_indeterminate": (Reason.OTHER_REQUIREMENT, "packaging mass within the "
                                     "uncertainty of its limit, or not consistent with the "
                                     "declared net content: check by hand"),
    "packaging_cost_over_limit": (Reason.OTHER_REQUIREMENT, "packaging cost over its share of "
                                  "the price"),
    "restricted_material": (Reason.OTHER_REQUIREMENT, "packaging uses a restricted material "
                            "(precious metal or redwood)"),
    "mixed_with_other_products": (Reason.OTHER_REQUIREMENT, "packed with other products the "
                                  "standard does not allow"),
}


def plc_reasons(codes: list[str]) -> int:
    """VERDICT_REASONS bit mask for a list of reason codes."""
    mask = 0
    for code in codes:
        mask |= int(REASONS[code][0])
    return mask
