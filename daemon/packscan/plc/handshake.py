"""The contract's handshake as a pure state machine (no I/O, no clock of its own).

:class:`Handshake` holds the state the PLC sees and reacts to control-block writes and
to results from the inspection cycle; :meth:`Handshake.status_values` gives the status
block's values for :func:`packscan.plc.registers.encode_status`. Times are passed in
(seconds of a monotonic clock), so the server owns the clock and tests can step it.

Rules (``plc-interface.md`` plus what the contract leaves to us):

* **READY** = TRIGGER_ENABLE (from the PLC) and *armed* (from the daemon,
  ``set_ready(True)``) and no TRIGGER_ACK pending and fewer than ``queue_depth`` results
  held. Accepting a trigger disarms: the daemon arms again when it can take the next.
* **Trigger**: a rising edge of TRIGGER while READY asks the daemon's ``accept(part_id,
  recipe)``; if it returns True, PART_ID and RECIPE_SELECT (as written, also in the same
  write) are latched, TRIGGER_ACK and BUSY are set and READY clears (the daemon may arm
  again at once, even from inside ``accept``). TRIGGER_ACK clears
  when the PLC drops TRIGGER. A rising edge while READY is clear, or one the daemon
  declines, is refused: no TRIGGER_ACK and REFUSED_TRIGGERS +1. Holding TRIGGER high
  does nothing more: the next inspection needs a new edge.
* **BUSY** = a PLC-triggered inspection is awaiting its result, or the daemon said busy.
* **Results** are held in order, up to ``queue_depth`` (the presented one included).
  Presenting one writes its registers, RESULT_SEQ +1 and RESULT_VALID in one step.
  A rising RESULT_ACK while RESULT_VALID clears RESULT_VALID and blanks the result
  registers (VERDICT 0, figures NaN: a PLC that forgets to check RESULT_VALID still
  never reads a stale pass); the next held result is presented once RESULT_ACK is low.
* **Overrun**: a result arriving with the queue full is not presented (the store keeps
  it); RESULT_OVERRUN and FAULT latch (FAULT_CODE 600 unless a device fault is shown)
  until a CLEAR_FAULT rising edge; OVERRUN_COUNT +1.
* **Fail safe**: a result whose verdict is not 1..4, or a judged result (1..3) whose
  VOID_RATIO is not finite, is presented as VERDICT 4 (reason DEVICE_FAULT if it had none).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, fields, replace
from typing import Callable

from .faults import FaultCode
from .registers import CONTROL_MASK, RESULT_FIELDS, Control, Reason, Status, VerdictCode

NAN = math.nan


@dataclass(frozen=True)
class PlcResult:
    """One result as the PLC sees it (registers 4..25). Figures not known are NaN.

    ``trigger_time``: monotonic time (``time.monotonic()``) the trigger was accepted; when
    given, CYCLE_MS is computed at presentation (trigger accepted -> result presented),
    otherwise ``cycle_ms`` is shown as given. ``plc_triggered``: False for photo-eye or
    simulated-line triggers (then ``part_id`` is 0 and the result does not end a
    PLC-triggered inspection's BUSY)."""

    verdict: int
    reasons: int = 0
    part_id: int = 0
    recipe_index: int = 0
    void_ratio: float = NAN
    void_limit: float = NAN
    length_mm: float = NAN
    width_mm: float = NAN
    height_mm: float = NAN
    box_volume_cm3: float = NAN
    object_volume_cm3: float = NAN
    void_uncertainty: float = NAN
    cycle_ms: float = NAN
    trigger_time: float | None = None
    plc_triggered: bool = True

    @classmethod
    def no_measurement(cls, part_id: int, recipe_index: int, reasons: int,
                       **kw) -> "PlcResult":
        """The fail-safe result of a part that could not be measured (VERDICT 4)."""
        return cls(verdict=VerdictCode.NO_MEASUREMENT, reasons=int(reasons) or Reason.DEVICE_FAULT,
                   part_id=part_id, recipe_index=recipe_index, **kw)

    def fail_safe(self) -> "PlcResult":
        """This result, downgraded to VERDICT 4 when it cannot be trusted."""
        judged = self.verdict in (VerdictCode.PASS, VerdictCode.FAIL, VerdictCode.INDETERMINATE)
        if self.verdict == VerdictCode.NO_MEASUREMENT or (judged and math.isfinite(self.void_ratio)):
            return self
        return replace(self, verdict=VerdictCode.NO_MEASUREMENT,
                       reasons=(int(self.reasons) & 0xFFFF) or int(Reason.DEVICE_FAULT))

    def register_values(self) -> dict[str, float]:
        return {reg.name: getattr(self, name) for name, reg in RESULT_FIELDS.items()}


_RESULT_FIELD_NAMES = {f.name for f in fields(PlcResult)}
assert set(RESULT_FIELDS) <= _RESULT_FIELD_NAMES, "register map names an unknown field"


@dataclass
class Counters:
    refused_triggers: int = 0
    overruns: int = 0
    accepted_triggers: int = 0
    presented: int = 0


class Handshake:
    """State of the PLC handshake; see the module docstring for the rules."""

    def __init__(self, queue_depth: int = 8):
        if queue_depth < 1:
            raise ValueError("queue_depth must be >= 1")
        self.queue_depth = queue_depth
        self.counters = Counters()
        self.control = 0
        self.part_id = 0
        self.recipe_select = 0
        self.gross_mass_g = 0  # GROSS_MASS_G as written; read inside accept(): that trigger's
        self._armed = False
        self._arm_writes = 0
        self.trigger_ack = False
        self.awaiting_results = 0
        self.daemon_busy = False
        self.daemon_fault = 0
        self.recipe_ok = False
        self.simulated = False
        self.verify_state = 0          # VERIFY_STATE (registers.VerifyState)
        self.verify_age_min = 0xFFFF   # VERIFY_AGE_MIN
        self.overrun_latched = False
        self.result_seq = 0
        self.result_valid = False
        self.presented: PlcResult | None = None
        self.presented_cycle_ms = NAN
        self.presented_at = NAN
        self._waiting: deque[PlcResult] = deque()

    @property
    def armed(self) -> bool:
        """The daemon can take a trigger (``PlcServer.set_ready``)."""
        return self._armed

    @armed.setter
    def armed(self, value: bool) -> None:
        self._armed = bool(value)
        self._arm_writes += 1

    # -- what the PLC sees -------------------------------------------------
    @property
    def held(self) -> int:
        """Results held for the PLC: the presented one (until acknowledged) and the queue."""
        return len(self._waiting) + (1 if self.result_valid else 0)

    @property
    def ready(self) -> bool:
        # results of accepted triggers still to come count too: a PLC that stops
        # acknowledging fills the queue and READY clears before anything overruns
        return (bool(self.control & Control.TRIGGER_ENABLE) and self.armed
                and not self.trigger_ack
                and self.held + self.awaiting_results < self.queue_depth)

    def status_bits(self) -> int:
        bits = Status(0)
        for flag, on in ((Status.READY, self.ready),
                         (Status.BUSY, self.awaiting_results > 0 or self.daemon_busy),
                         (Status.RESULT_VALID, self.result_valid),
                         (Status.FAULT, self.fault_code() != 0),
                         (Status.TRIGGER_ACK, self.trigger_ack),
                         (Status.RECIPE_OK, self.recipe_ok),
                         (Status.SIMULATED, self.simulated),
                         (Status.RESULT_OVERRUN, self.overrun_latched)):
            if on:
                bits |= flag
        return int(bits)

    def fault_code(self) -> int:
        if self.daemon_fault:
            return self.daemon_fault
        return int(FaultCode.RESULT_OVERRUN) if self.overrun_latched else 0

    def status_values(self) -> dict[str, float]:
        """Every status register's value except HEARTBEAT (the server's)."""
        values: dict[str, float] = {
            "STATUS": self.status_bits(), "FAULT_CODE": self.fault_code(),
            "RESULT_SEQ": self.result_seq,
            "REFUSED_TRIGGERS": self.counters.refused_triggers,
            "OVERRUN_COUNT": self.counters.overruns, "RESULTS_WAITING": self.held,
            "VERIFY_STATE": self.verify_state, "VERIFY_AGE_MIN": self.verify_age_min,
        }
        if self.result_valid and self.presented is not None:
            values.update(self.presented.register_values())
            values["CYCLE_MS"] = self.presented_cycle_ms
        return values

    # -- inputs --------------------------------------------------------------
    def write_control(self, control: int, part_id: int, recipe_select: int, now: float,
                      accept: Callable[[int, int], bool], gross_mass_g: int = 0) -> dict[str, bool]:
        """The PLC wrote the control block (its registers, as they are after the write;
        ``gross_mass_g`` is GROSS_MASS_G, which ``accept`` may read as
        :attr:`gross_mass_g` to latch it with the trigger). Returns which edges happened: ``{"trigger", "accepted", "result_ack",
        "clear_fault", "verify_request"}``. ``control`` must have no reserved bits (the server refuses
        those writes with exception 03 before calling this)."""
        if control & ~CONTROL_MASK:
            raise ValueError(f"CONTROL: reserved bits set in {control:#06x}")
        rising = control & ~self.control
        falling = self.control & ~control
        self.control, self.part_id, self.recipe_select = control, part_id, recipe_select
        self.gross_mass_g = gross_mass_g
        events = {"trigger": False, "accepted": False, "result_ack": False,
                  "clear_fault": False, "verify_request": bool(rising & Control.VERIFY_REQUEST)}
        if rising & Control.CLEAR_FAULT:
            events["clear_fault"] = True
            self.overrun_latched = False
        if falling & Control.TRIGGER:
            self.trigger_ack = False
        if rising & Control.TRIGGER:
            events["trigger"] = True
            accepted = False
            if self.ready:
                self.armed = False          # disarmed while the daemon decides; if it
                writes = self._arm_writes   # arms again inside accept(), that stands
                accepted = bool(accept(part_id, recipe_select))
                if self._arm_writes == writes and not accepted:
                    self.armed = True
            if accepted:
                events["accepted"] = True
                self.trigger_ack = True
                self.awaiting_results += 1
                self.counters.accepted_triggers += 1
            else:
                self.counters.refused_triggers += 1
        if rising & Control.RESULT_ACK and self.result_valid:
            events["result_ack"] = True
            self.result_valid = False
            self.presented = None
        if not control & Control.RESULT_ACK:
            self._present_next(now)
        return events

    def publish(self, result: PlcResult, now: float) -> bool:
        """A result from the inspection cycle. False when it overran the queue."""
        result = result.fail_safe()
        if result.plc_triggered and self.awaiting_results:
            self.awaiting_results -= 1
        if self.held >= self.queue_depth:
            self.counters.overruns += 1
            self.overrun_latched = True
            return False
        self._waiting.append(result)
        self._present_next(now)
        return True

    def _present_next(self, now: float) -> None:
        if self.result_valid or not self._waiting or self.control & Control.RESULT_ACK:
            return
        result = self._waiting.popleft()
        self.presented = result
        self.presented_cycle_ms = (result.cycle_ms if result.trigger_time is None
                                   else max(0.0, (now - result.trigger_time) * 1000.0))
        self.presented_at = now
        self.result_seq = (self.result_seq + 1) & 0xFFFF
        self.result_valid = True
        self.counters.presented += 1
