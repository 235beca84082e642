"""The PLC register map ``packscan-plc/1`` — the single source of truth.

Everything that knows an address, a type, a bit or a meaning reads it from here: the
Modbus server, the simulated PLC client, ``packscan plc-map`` (Markdown and JSON) and the
tests. The binding contract is the project's ``plc-interface.md``; this module repeats
its status block (0..27) and control block (100..103: 103 ``GROSS_MASS_G``, the part's
gross mass in g from an upstream checkweigher, latched with TRIGGER) exactly and
appends, as the contract allows after the last register of a block:

* 28 ``REFUSED_TRIGGERS`` — triggers raised while READY was clear (wraps at 65536);
* 29 ``OVERRUN_COUNT`` — results not presented because the queue was full (wraps);
* 30 ``RESULTS_WAITING`` — results held for the PLC (presented one included);
* 31 ``VERIFY_STATE`` — the reference-box self-check (:class:`VerifyState`): parts are
  judged only while it is 1 OK (or the check is not required);
* 32 ``VERIFY_AGE_MIN`` — minutes since the last check (65535: none);
* CONTROL bit 4 ``VERIFY_REQUEST`` — a rising edge runs the self-check (the reference
  box must be at the station; READY clears while it runs).

Addresses are 0-based protocol addresses. ``float32`` is IEEE 754 in two registers,
word order ``"big"`` (high word first, ABCD) or ``"little"`` (CDAB); a value that is not
known (e.g. the figures of a VERDICT 4 result) is NaN.

:func:`encode_status` turns a ``{register name: value}`` mapping into the status block's
registers and :func:`decode_status` reverses it; both are pure.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence

from pymodbus.client.mixin import ModbusClientMixin

from ..compliance.codes import Reason, VerdictCode  # noqa: F401  (part of the register map's API)

PROTOCOL = "packscan-plc/1"
STATUS_BASE = 0
CONTROL_BASE = 100
FLOAT_TEST_VALUE = 1234.5
WORD_ORDERS = ("big", "little")
_FLOAT32 = ModbusClientMixin.DATATYPE.FLOAT32
_FLOAT32_MAX = 3.4028234663852886e38


class Status(enum.IntFlag):
    """STATUS (address 1) bits."""

    READY = 1 << 0
    BUSY = 1 << 1
    RESULT_VALID = 1 << 2
    FAULT = 1 << 3
    TRIGGER_ACK = 1 << 4
    RECIPE_OK = 1 << 5
    SIMULATED = 1 << 6
    RESULT_OVERRUN = 1 << 7


class Control(enum.IntFlag):
    """CONTROL (address 100) bits; every other bit is reserved (writing one: exception 03)."""

    TRIGGER_ENABLE = 1 << 0
    TRIGGER = 1 << 1
    RESULT_ACK = 1 << 2
    CLEAR_FAULT = 1 << 3
    VERIFY_REQUEST = 1 << 4  # appended after the contract's bits


CONTROL_MASK = int(Control.TRIGGER_ENABLE | Control.TRIGGER | Control.RESULT_ACK
                   | Control.CLEAR_FAULT | Control.VERIFY_REQUEST)




class VerifyState(enum.IntEnum):
    """VERIFY_STATE (address 31): the last reference-box self-check."""

    UNKNOWN = 0   # not known yet (start-up) or no check required
    OK = 1        # passed and recent: parts are judged
    FAILED = 2    # the last check failed (verify.required: VERDICT 4, FAULT_CODE 800)
    STALE = 3     # no check, or older than verify.max_age_h (required: VERDICT 4, 801)
    RUNNING = 4   # a check is running now (READY is clear)


VERIFY_AGE_NONE = 0xFFFF




# meanings by flag class and member name (IntFlag members of different classes compare
# equal as numbers, so they cannot share one dict)
_BIT_MEANINGS = {
    Status: {"READY": "armed, a trigger will be accepted",
             "BUSY": "acquiring or processing",
             "RESULT_VALID": "a result is presented in 4..25",
             "FAULT": "a fault is active (FAULT_CODE says which)",
             "TRIGGER_ACK": "the trigger was accepted; drop TRIGGER",
             "RECIPE_OK": "the selected recipe is valid",
             "SIMULATED": "devices are simulated",
             "RESULT_OVERRUN": "a result was not presented: queue full (latched until "
                               "CLEAR_FAULT)"},
    Control: {"TRIGGER_ENABLE": "the PLC allows triggers",
              "TRIGGER": "rising edge starts one inspection",
              "RESULT_ACK": "rising edge releases the presented result",
              "CLEAR_FAULT": "rising edge clears latched faults (RESULT_OVERRUN)",
              "VERIFY_REQUEST": "rising edge runs the reference-box self-check (put the "
                                "reference box at the station first; READY clears while "
                                "it runs; VERIFY_STATE shows the outcome)"},
    Reason: {"VOID_RATIO_OVER_LIMIT": "void ratio over limit",
             "LAYERS_OVER_LIMIT": "layer count over limit",
             "RECIPE_INVALID": "recipe missing or invalid",
             "OBJECT_NOT_FOUND": "object not found",
             "OUT_OF_VOLUME": "object out of the measuring volume",
             "DEVICE_FAULT": "device fault during acquisition",
             "OTHER_REQUIREMENT": "another requirement of the standard failed (see the "
                                  "stored verdict)"},
}


@dataclass(frozen=True)
class Bit:
    index: int
    name: str
    meaning: str


@dataclass(frozen=True)
class Register:
    """One register (or a float32 pair): ``field`` names the :class:`PlcResult`
    attribute it carries, when it carries one."""

    address: int
    name: str
    type: str  # "uint16" | "bits" | "float32"
    meaning: str
    unit: str = ""
    field: str | None = None
    bits: tuple[Bit, ...] = ()
    appended: bool = False  # added after the contract's last register of the block

    @property
    def size(self) -> int:
        return 2 if self.type == "float32" else 1

    def as_dict(self) -> dict:
        out = {"address": self.address, "name": self.name, "type": self.type,
               "registers": self.size, "unit": self.unit, "meaning": self.meaning}
        if self.bits:
            out["bits"] = [{"bit": b.index, "name": b.name, "meaning": b.meaning}
                           for b in self.bits]
        return out


def _bits(flags: type[enum.IntFlag]) -> tuple[Bit, ...]:
    return tuple(Bit(int(f).bit_length() - 1, f.name, _BIT_MEANINGS[flags][f.name])
                 for f in flags)


def _verdict_meaning() -> str:
    return " · ".join(f"{int(v)} {v.name.lower().replace('_', ' ')}" for v in VerdictCode) + \
        " (3: within the measurement uncertainty of the limit, check by hand; " \
        "the PLC must treat 2, 3 and 4 as reject)"


STATUS_REGISTERS: tuple[Register, ...] = (
    Register(0, "HEARTBEAT", "uint16", "+1 at least every 250 ms while the inspection loop "
             "is healthy; freezes if it is not"),
    Register(1, "STATUS", "bits", "appliance state", bits=_bits(Status)),
    Register(2, "FAULT_CODE", "uint16", "0 none; see the fault table (packscan plc-map)"),
    Register(3, "RESULT_SEQ", "uint16", "+1 for every result presented (wraps)"),
    Register(4, "RESULT_PART_ID", "uint16", "the PART_ID latched when this result's trigger "
             "was accepted (0: photo-eye trigger)", field="part_id"),
    Register(5, "VERDICT", "uint16", _verdict_meaning(), field="verdict"),
    Register(6, "VERDICT_REASONS", "bits", "why the verdict is not pass", field="reasons",
             bits=_bits(Reason)),
    Register(7, "RECIPE_ACTIVE", "uint16", "index of the recipe the result was judged with",
             field="recipe_index"),
    Register(8, "VOID_RATIO", "float32", "void ratio", "%", field="void_ratio"),
    Register(10, "VOID_LIMIT", "float32", "limit from the recipe and the standard", "%",
             field="void_limit"),
    Register(12, "LENGTH_MM", "float32", "circumscribed cuboid, upright on the belt", "mm",
             field="length_mm"),
    Register(14, "WIDTH_MM", "float32", "circumscribed cuboid", "mm", field="width_mm"),
    Register(16, "HEIGHT_MM", "float32", "circumscribed cuboid", "mm", field="height_mm"),
    Register(18, "BOX_VOLUME_CM3", "float32", "Vn, the circumscribed cuboid's volume", "cm3",
             field="box_volume_cm3"),
    Register(20, "OBJECT_VOLUME_CM3", "float32", "volume of the object's own surface", "cm3",
             field="object_volume_cm3"),
    Register(22, "VOID_UNCERTAINTY", "float32", "expanded uncertainty (k = 2) of VOID_RATIO",
             "percentage points", field="void_uncertainty"),
    Register(24, "CYCLE_MS", "float32", "trigger accepted -> result presented", "ms",
             field="cycle_ms"),
    Register(26, "FLOAT_TEST", "float32", "always 1234.5: checks the word order"),
    Register(28, "REFUSED_TRIGGERS", "uint16", "triggers raised while READY was clear "
             "(not accepted, no TRIGGER_ACK; wraps)", appended=True),
    Register(29, "OVERRUN_COUNT", "uint16", "results not presented because the queue was "
             "full (wraps)", appended=True),
    Register(30, "RESULTS_WAITING", "uint16", "results held for the PLC, the presented one "
             "included", appended=True),
    Register(31, "VERIFY_STATE", "uint16", "reference-box self-check: " + " · ".join(
        f"{int(v)} {v.name.lower()}" for v in VerifyState) + " (2 and 3 with verify.required: "
        "parts get VERDICT 4, FAULT_CODE 800/801)",
        appended=True),
    Register(32, "VERIFY_AGE_MIN", "uint16", "minutes since the last self-check "
             "(65535: none)", "min", appended=True),
)

CONTROL_REGISTERS: tuple[Register, ...] = (
    Register(100, "CONTROL", "bits", "written by the PLC", bits=_bits(Control)),
    Register(101, "PART_ID", "uint16", "tracking number of the part at the station, "
             "latched with TRIGGER"),
    Register(102, "RECIPE_SELECT", "uint16", "recipe index; takes effect at the next trigger"),
    Register(103, "GROSS_MASS_G", "uint16", "optional: the part's gross mass from an upstream "
             "checkweigher, latched with TRIGGER (0: not measured); used by mass-based "
             "requirements of the standard", "g"),
)

REGISTERS = {r.name: r for r in STATUS_REGISTERS + CONTROL_REGISTERS}
STATUS_COUNT = STATUS_REGISTERS[-1].address + STATUS_REGISTERS[-1].size - STATUS_BASE
CONTROL_COUNT = CONTROL_REGISTERS[-1].address + CONTROL_REGISTERS[-1].size - CONTROL_BASE
#: the contract's result span: a client reading 0..RESULT_SPAN-1 at once sees one result.
RESULT_SPAN = REGISTERS["FLOAT_TEST"].address + 2
#: PlcResult field -> register
RESULT_FIELDS = {r.field: r for r in STATUS_REGISTERS if r.field}


def address(name: str) -> int:
    """Protocol address of the register called ``name``."""
    return REGISTERS[name].address


def _check_order(word_order: str) -> str:
    if word_order not in WORD_ORDERS:
        raise ValueError(f"word_order: {word_order!r} (allowed: 'big', 'little')")
    return word_order


def float_to_registers(value: float, word_order: str = "big") -> list[int]:
    """Two registers for ``value`` as float32; beyond float32's range gives +-inf."""
    value = float(value)
    if math.isfinite(value) and abs(value) > _FLOAT32_MAX:
        value = math.copysign(math.inf, value)
    return ModbusClientMixin.convert_to_registers(value, _FLOAT32,
                                                  word_order=_check_order(word_order))


def registers_to_float(regs: Sequence[int], word_order: str = "big") -> float:
    return float(ModbusClientMixin.convert_from_registers(list(regs), _FLOAT32,
                                                          word_order=_check_order(word_order)))


def encode_status(values: Mapping[str, float], word_order: str = "big") -> list[int]:
    """The status block (STATUS_COUNT registers) for ``values`` by register name.

    Missing uint16/bits registers are 0, missing floats NaN; FLOAT_TEST is always
    1234.5; uint16 values wrap modulo 65536."""
    regs = [0] * STATUS_COUNT
    for reg in STATUS_REGISTERS:
        at = reg.address - STATUS_BASE
        if reg.type == "float32":
            value = FLOAT_TEST_VALUE if reg.name == "FLOAT_TEST" else values.get(reg.name, math.nan)
            regs[at:at + 2] = float_to_registers(value, word_order)
        else:
            regs[at] = int(values.get(reg.name, 0)) & 0xFFFF
    return regs


def decode_status(regs: Sequence[int], word_order: str = "big",
                  base: int = STATUS_BASE) -> dict[str, float]:
    """``{name: value}`` for every status register fully inside ``regs`` (read from
    address ``base``)."""
    out: dict[str, float] = {}
    for reg in STATUS_REGISTERS:
        at = reg.address - base
        if at < 0 or at + reg.size > len(regs):
            continue
        if reg.type == "float32":
            out[reg.name] = registers_to_float(regs[at:at + 2], word_order)
        else:
            out[reg.name] = int(regs[at])
    return out


def bit_names(value: int, flags: type[enum.IntFlag]) -> list[str]:
    """Names of the bits of ``flags`` set in ``value``."""
    return [f.name for f in flags if value & f]


def map_as_dict(fault_rows: Iterable[dict] = ()) -> dict:
    """The whole map (and optionally the fault table) as plain data for JSON."""
    return {
        "protocol": PROTOCOL,
        "addressing": "0-based protocol addresses (register 0 is 40001)",
        "function_codes": {"3": "read holding registers (status and control blocks)",
                           "4": "read input registers (same registers)",
                           "6": "write single register (control block only)",
                           "16": "write multiple registers (control block only)"},
        "float32": "IEEE 754, two registers, word order configurable: big (ABCD, default) "
                   "or little (CDAB); NaN when not known",
        "status_block": [r.as_dict() for r in STATUS_REGISTERS],
        "control_block": [r.as_dict() for r in CONTROL_REGISTERS],
        "faults": list(fault_rows),
    }
