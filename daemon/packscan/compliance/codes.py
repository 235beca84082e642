"""The PLC contract's VERDICT and VERDICT_REASONS codes (contracts/plc-interface.md).

Plain enums with no I/O and no dependencies, so the pure verdict code
(:mod:`packscan.compliance`) and the Modbus register map (:mod:`packscan.plc.registers`)
share one definition of the numbers the PLC program is written against.
"""
from __future__ import annotations

import enum


class VerdictCode(enum.IntEnum):
    """VERDICT (address 5). The PLC must treat everything but PASS as reject."""

    NONE = 0
    PASS = 1
    FAIL = 2
    INDETERMINATE = 3
    NO_MEASUREMENT = 4


class Reason(enum.IntFlag):
    """VERDICT_REASONS (address 6) bits."""

    VOID_RATIO_OVER_LIMIT = 1 << 0
    LAYERS_OVER_LIMIT = 1 << 1
    RECIPE_INVALID = 1 << 2
    OBJECT_NOT_FOUND = 1 << 3
    OUT_OF_VOLUME = 1 << 4
    DEVICE_FAULT = 1 << 5
    # bits 6 (moved during capture) and 7 (exposure) belong to the acquisition
    OTHER_REQUIREMENT = 1 << 8  # another requirement of the standard failed (stored verdict)
