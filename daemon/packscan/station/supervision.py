"""Conditions no single part shows, watched while the line runs.

:class:`Supervisor` ticks on the event loop (every ``tick_s``) and raises and clears
three faults on the inspection cycle (the PLC sees them as FAULT / FAULT_CODE):

- **601 PLC_NOT_ACKNOWLEDGING** while the presented result has waited longer than
  ``ack_timeout_s`` for RESULT_ACK; clears once the PLC acknowledges;
- **602 PLC_LINK_LOST** while no Modbus client has been connected for longer than
  ``link_grace_s`` (only once a client had connected: a line waiting for its PLC
  at start is not faulted); clears when one connects;
- **700 CLOCK_JUMP** when the wall clock moved more than ``jump_s`` away from the
  monotonic clock between two ticks (an NTP step, a manual change). Timings never use
  the wall clock, so no part is affected; stored times follow the new clock. It clears
  after one cycle: at the next result presented, or after ``jump_hold_s`` without one.

``wall_clock`` is the clock the store stamps results with (``time.time``; the fault
injection shifts it to simulate a jump).
"""
from __future__ import annotations

import asyncio
import logging
import time
from typing import Callable

from ..plc.faults import FaultCode

log = logging.getLogger("packscan.station.supervision")


class WallClock:
    """``time.time()`` plus an offset that :meth:`jump` changes (for fault injection)."""

    def __init__(self) -> None:
        self.offset_s = 0.0

    def __call__(self) -> float:
        return time.time() + self.offset_s

    def jump(self, seconds: float) -> None:
        self.offset_s += seconds


class Supervisor:
    def __init__(self, cycle, plc, *, ack_timeout_s: float = 5.0, link_grace_s: float = 1.0,
                 jump_s: float = 1.0, jump_hold_s: float = 2.0, tick_s: float = 0.1,
                 wall_clock: Callable[[], float] = time.time):
        self.cycle, self.plc = cycle, plc
        self.ack_timeout_s, self.link_grace_s = ack_timeout_s, link_grace_s
        self.jump_s, self.jump_hold_s, self.tick_s = jump_s, jump_hold_s, tick_s
        self.wall_clock = wall_clock
        self.clock_jumps = 0
        self._had_client = False
        self._no_client_since: float | None = None
        self._jump_at: tuple[float, int] | None = None  # (monotonic, results presented)
        self._last: tuple[float, float] | None = None

    async def run(self) -> None:
        while True:
            self.check(time.monotonic())
            await asyncio.sleep(self.tick_s)

    def check(self, now: float) -> None:
        """One tick (``now``: monotonic seconds)."""
        self._check_ack()
        self._check_link(now)
        self._check_clock(now)

    def _check_ack(self) -> None:
        waiting = self.plc.result_waiting_s()
        if waiting > self.ack_timeout_s:
            if FaultCode.PLC_NOT_ACKNOWLEDGING not in self.cycle._faults:
                self.cycle.set_fault(FaultCode.PLC_NOT_ACKNOWLEDGING,
                                     f"a result has waited {waiting:.1f} s for RESULT_ACK")
        elif FaultCode.PLC_NOT_ACKNOWLEDGING in self.cycle._faults:
            self.cycle.clear_fault(FaultCode.PLC_NOT_ACKNOWLEDGING,
                                   "cleared: the PLC acknowledges again")

    def _check_link(self, now: float) -> None:
        if self.plc.client_count:
            self._had_client = True
            self._no_client_since = None
            if FaultCode.PLC_LINK_LOST in self.cycle._faults:
                self.cycle.clear_fault(FaultCode.PLC_LINK_LOST, "cleared: a PLC is connected")
            return
        if not self._had_client:
            return
        if self._no_client_since is None:
            self._no_client_since = now
        elif (now - self._no_client_since > self.link_grace_s
              and FaultCode.PLC_LINK_LOST not in self.cycle._faults):
            self.cycle.set_fault(FaultCode.PLC_LINK_LOST,
                                 f"no Modbus client for {now - self._no_client_since:.1f} s")

    def _check_clock(self, now: float) -> None:
        wall = self.wall_clock()
        if self._last is not None:
            drift = (wall - self._last[1]) - (now - self._last[0])
            if abs(drift) > self.jump_s:
                self.clock_jumps += 1
                self._jump_at = (now, self.cycle.presented)
                self.cycle.set_fault(FaultCode.CLOCK_JUMP,
                                     f"the wall clock jumped {drift:+.1f} s")
        self._last = (now, wall)
        if self._jump_at is not None:
            since, presented = self._jump_at
            if self.cycle.presented > presented or now - since > self.jump_hold_s:
                self._jump_at = None
                self.cycle.clear_fault(FaultCode.CLOCK_JUMP, "cleared: one cycle after the jump")
