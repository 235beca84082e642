"""Why a part got its verdict, in words an operator reads at the line (pure functions).

From the stored or live verdict object (``packscan.compliance``'s ``Verdict.to_json``),
VERDICT, FAULT_CODE and the cycle's message: the comparison with the limit and its
uncertainty for pass/fail/indeterminate, and for VERDICT 4 every reason, the fault
from the fault table and what the station said.
"""
from __future__ import annotations

from ..compliance.reasons import REASONS
from ..plc.faults import FAULTS, FaultCode, describe

VERDICT_WORDS = {0: "none", 1: "PASS", 2: "FAIL", 3: "INDETERMINATE", 4: "NO MEASUREMENT"}


def fault_text(code: int) -> str:
    """``code NAME: cause`` from the fault table ('' for 0)."""
    return describe(code) if code else ""


def fault_name(code: int) -> str:
    try:
        return FaultCode(code).name
    except ValueError:
        return "UNKNOWN"


def fault_row(code: int) -> dict:
    """The fault table's row of ``code`` (cause, effect, what the PLC does, clears)."""
    try:
        return FAULTS[FaultCode(code)].as_dict()
    except (ValueError, KeyError):
        return {"code": code, "name": "UNKNOWN", "cause": "not in this version's fault table",
                "effect": "", "plc_action": "", "clears": ""}


def why(verdict: dict | None, verdict_code: int, fault_code: int = 0, message: str = "") -> list[str]:
    """Sentences, most important first."""
    v = verdict or {}
    x, limit, u = v.get("void_ratio"), v.get("limit"), v.get("uncertainty")
    out: list[str] = []
    if verdict_code in (1, 2, 3) and x is not None and limit is not None:
        band = f" ± {u:.1f}" if u is not None else ""
        if verdict_code == 1:
            out.append(f"void ratio {x:.1f} %{band} is within the limit of {limit:.1f} %"
                       + (f" even at its upper bound {x + u:.1f} %" if u is not None and v.get("guard_band") else ""))
        elif verdict_code == 2 and v.get("void_check") == "fail":
            out.append(f"void ratio {x:.1f} %{band} is over the limit of {limit:.1f} %"
                       + (f" even at its lower bound {x - u:.1f} %" if u is not None and v.get("guard_band") else ""))
        elif verdict_code == 3 and u is not None:
            out.append(f"indeterminate: the void ratio {x:.1f} % is within its measurement uncertainty "
                       f"± {u:.1f} of the limit {limit:.1f} % ({x - u:.1f} .. {x + u:.1f} % straddles it): "
                       f"check this package by hand")
    for code in v.get("reasons", []):
        text = REASONS.get(code, (None, code))[1]
        if verdict_code == 3 and code == "void_ratio_within_uncertainty" and out:
            continue
        if verdict_code == 2 and code == "void_ratio_over_limit" and out:
            continue
        out.append(text)
    if verdict_code == 4:
        if fault_code:
            row = fault_row(fault_code)
            out.append(f"FAULT_CODE {fault_code} {row['name']}: {row['cause']}")
        if message:
            out.append(f"the station said: {message}")
    for note in v.get("notes", []):
        if note not in out and all(note != REASONS.get(c, (0, ""))[1] for c in v.get("reasons", [])):
            out.append(note)
    return out
