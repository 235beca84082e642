"""Reason codes of a verdict and their VERDICT / VERDICT_REASONS values (PLC contract).

VERDICT: 1 pass, 2 fail, 3 indeterminate, 4 no valid measurement (our result
"invalid"). VERDICT_REASONS bits: 0 void ratio over limit, 1 layer count over limit,
2 recipe missing or invalid, 3 object not found, 4 object out of the measuring volume
(also used for a package outside its recipe's expected outer size), 5 device fault.
Bit 0 is set whenever the void ratio is why the package is not a pass: over the limit
(fail) or within the uncertainty of the limit (indeterminate).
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
}


def plc_reasons(codes: list[str]) -> int:
    """VERDICT_REASONS bit mask for a list of reason codes."""
    mask = 0
    for code in codes:
        mask |= int(REASONS[code][0])
    return mask
