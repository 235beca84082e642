"""The inspection cycle: trigger → acquisition → measurement → verdict → PLC → store.

One asyncio task acquires parts one at a time (the projector and cameras are one
station); as soon as a part's frames are in, its measurement goes to a pool of
processes (or threads) and the next part can be acquired while the last one is
measured. A second task presents the results **in the order the triggers were
accepted**: every accepted trigger yields exactly one :class:`PartResult`, with the
PART_ID latched at the trigger, whatever happened to it. A part that could not be
measured (acquisition timeout, device fault, measurement failure or timeout, missing
recipe) gets VERDICT 4 with its reasons and, for device problems, a FAULT_CODE.

The event loop never runs CPU-heavy work: the heartbeat and the Modbus server stay
responsive while parts are measured. Collaborators are injected (see
:mod:`packscan.station.line`), so the cycle itself knows no device.
"""
from __future__ import annotations

import asyncio
import collections
import logging
import time
from dataclasses import dataclass, field
from typing import Any, Awaitable, Callable

from ..compliance import PLC_VERDICT, plc_reasons
from ..plc.faults import ActiveFaults, FaultCode

log = logging.getLogger("packscan.station.cycle")

VERDICT_INVALID = PLC_VERDICT["invalid"]


@dataclass
class Trigger:
    """One accepted trigger. ``index`` counts accepted triggers from 0; ``accepted`` is
    ``time.monotonic()`` at acceptance; ``context`` is what the trigger source knows
    about the part (the simulated line puts the part and its truth there)."""

    index: int
    part_id: int
    recipe_index: int
    source: str  # "plc" | "photo_eye"
    accepted: float
    context: Any = None
    board_time_us: int | None = None  # photo-eye: the board's time of the detection
    gross_mass_g: int | None = None  # GROSS_MASS_G latched with a PLC trigger (None: not measured)


class CycleFault(Exception):
    """A part could not be measured. ``reasons`` are compliance reason codes
    (e.g. "device_fault", "object_not_found"); ``fault_code`` is the PLC FAULT_CODE
    (0: the part failed but the devices are fine)."""

    def __init__(self, message: str, reasons: tuple[str, ...] = ("device_fault",),
                 fault_code: int = 0):
        super().__init__(message)
        self.reasons = tuple(reasons)
        self.fault_code = fault_code


@dataclass
class Acquired:
    """What the acquisition hands to the measurement: the capture (with images),
    the device state to store with the result, and the simulated exposure time."""

    capture: Any
    device_state: dict = field(default_factory=dict)
    exposure_ms: float = 0.0


@dataclass
class PartResult:
    """The one result of one accepted trigger (what the PLC, the store and the live
    display get). ``verdict_code``/``reasons`` are the PLC's VERDICT and
    VERDICT_REASONS; ``cycle_ms`` runs from the trigger's acceptance to this result
    being ready for presentation."""

    trigger: Trigger
    verdict_code: int
    reasons: int
    verdict: dict
    measurement: dict | None = None
    fault_code: int = 0
    message: str = ""
    cycle_ms: float = 0.0
    acquire_ms: float = 0.0
    measure_ms: float = 0.0
    exposure_ms: float = 0.0
    device_state: dict = field(default_factory=dict)
    capture: Any = None
    presented: float = 0.0

    @property
    def part_id(self) -> int:
        return self.trigger.part_id

    @property
    def truth(self) -> dict | None:
        ctx = self.trigger.context
        return getattr(ctx, "truth", None) if ctx is not None else None


Acquire = Callable[[Trigger], Awaitable[Acquired]]
Measure = Callable[[Any], Awaitable[dict]]
Judge = Callable[[dict | None, Trigger], dict]
Present = Callable[[PartResult], Awaitable[None]]


def invalid_verdict(reasons: tuple[str, ...], message: str) -> dict:
    """A VERDICT 4 verdict object for a part that has no valid measurement."""
    return {"result": "invalid", "reasons": list(reasons), "notes": [message]}


class InspectionCycle:
    """The ordered, overlapping pipeline. Call :meth:`start`, feed it with
    :meth:`submit`, and :meth:`stop` it; ``on_result`` callbacks see every result
    after it has been presented, ``on_state`` sees (ready, fault_code) changes."""

    def __init__(self, *, acquire: Acquire, measure: Measure, judge: Judge, present: Present,
                 max_in_flight: int = 3, measure_timeout: float = 10.0,
                 fault_clear_parts: int = 1, stall_timeout: float = 30.0):
        self._acquire, self._measure, self._judge, self._present = acquire, measure, judge, present
        self.max_in_flight = max_in_flight
        self.measure_timeout = measure_timeout
        self.fault_clear_parts = fault_clear_parts
        self.stall_timeout = stall_timeout
        self.on_result: list[Callable[[PartResult], None]] = []
        self.on_state: list[Callable[[bool, int], None]] = []
        #: ``(code, raised, message)`` when a fault is raised or cleared (the fault log)
        self.on_fault: list[Callable[[int, bool, str], None]] = []
        self._pending: asyncio.Queue[Trigger] = asyncio.Queue()
        self._ordered: collections.deque[tuple[Trigger, asyncio.Future]] = collections.deque()
        self._has_work = asyncio.Event()  # set by submit, cleared by the presenter
        self._progress = asyncio.Event()  # set by the presenter, cleared by drained()
        self._tasks: list[asyncio.Task] = []
        self._measuring: set[asyncio.Task] = set()
        self._acquiring_since: float | None = None
        self._presenting_since: float | None = None
        self._next_index = 0
        self._faults = ActiveFaults()
        self._stage_faults: dict[str, set[int]] = {"acquisition": set(), "measurement": set()}
        self._good_in_row = {"acquisition": 0, "measurement": 0}
        self.refused = 0
        self.presented = 0
        self._stopping = False
        self._holds: set[str] = set()
        self._abandon = asyncio.Event()
        self._last_state: tuple[bool, int] | None = None

    # ------------------------------------------------------------------ control
    async def start(self) -> None:
        self._tasks = [asyncio.create_task(self._acquisition_loop(), name="acquisition"),
                       asyncio.create_task(self._presentation_loop(), name="presentation")]
        self._publish_state()

    async def stop(self, drain: bool = True, timeout: float = 30.0) -> None:
        """Stop taking triggers; with ``drain`` wait (up to ``timeout`` s) until every
        accepted trigger has its result presented, then end the tasks."""
        self._stopping = True
        self._publish_state()
        if drain and self._ordered:
            drained = asyncio.create_task(self.drained())
            abandoned = asyncio.create_task(self._abandon.wait())
            await asyncio.wait({drained, abandoned}, timeout=timeout,
                               return_when=asyncio.FIRST_COMPLETED)
            drained.cancel()
            abandoned.cancel()
            if self._ordered:
                log.error("stop: %d part(s) still in flight left without a result", self.in_flight)
        for task in self._tasks + list(self._measuring):
            task.cancel()
        await asyncio.gather(*self._tasks, *self._measuring, return_exceptions=True)
        self._tasks = []

    def abandon(self) -> None:
        """Stop at once (a second Ctrl-C): :meth:`stop` no longer waits for the parts
        in flight."""
        self._abandon.set()

    async def drained(self) -> None:
        """Return once every accepted trigger has had its result presented."""
        while self._ordered:
            self._progress.clear()
            await self._progress.wait()

    # ------------------------------------------------------------------ state
    @property
    def in_flight(self) -> int:
        return len(self._ordered)

    @property
    def ready(self) -> bool:
        """A trigger would be accepted now (the PLC's READY bit)."""
        return (not self._stopping and not self._holds and self._acquiring_since is None
                and self._pending.empty() and self.in_flight < self.max_in_flight)

    def hold(self, reason: str) -> None:
        """Keep READY clear (e.g. "trigger board link down") until :meth:`release`."""
        self._holds.add(reason)
        self._publish_state()

    def release(self, reason: str) -> None:
        self._holds.discard(reason)
        self._publish_state()

    @property
    def healthy(self) -> bool:
        """The loop is alive and no stage is stuck beyond its timeouts (HEARTBEAT and
        the systemd watchdog follow this). A device FAULT alone does not make the loop
        unhealthy: the cycle keeps answering every part with VERDICT 4."""
        if not self._tasks or any(t.done() for t in self._tasks):
            return False
        now = time.monotonic()
        for since in (self._acquiring_since, self._presenting_since):
            if since is not None and now - since > self.stall_timeout:
                return False
        return True

    @property
    def fault_code(self) -> int:
        """FAULT_CODE now: the earliest raised of the active faults (0: none)."""
        return self._faults.current()

    def set_fault(self, code: int, message: str = "") -> None:
        """Raise a fault (kept until :meth:`clear_fault`, or for part faults until
        ``fault_clear_parts`` good parts in a row at the stage that failed)."""
        new = bool(code) and code not in self._faults
        if new:
            log.error("fault %d raised: %s", code, message)
        self._faults.raise_fault(code)
        if new:
            self._fault_changed(code, True, message)
        self._publish_state()

    def clear_fault(self, code: int | None = None, why: str = "cleared") -> None:
        """Clear one fault, or all of them (the PLC's CLEAR_FAULT)."""
        for active in ([code] if code is not None else self._faults.active()):
            if active in self._faults:
                log.warning("fault %d %s", active, why)
                self._faults.clear(active)
                self._fault_changed(active, False, why)
        self._publish_state()

    def _fault_changed(self, code: int, raised: bool, message: str) -> None:
        for callback in self.on_fault:
            try:
                callback(code, raised, message)
            except Exception:  # a listener must not break fault handling
                log.exception("fault listener failed")

    @property
    def active_faults(self) -> list[int]:
        """Every active FAULT_CODE, earliest raised first."""
        return self._faults.active()

    def _part_fault(self, stage: str, code: int, message: str) -> None:
        self._good_in_row[stage] = 0
        if code:
            self._stage_faults[stage].add(code)
            self.set_fault(code, message)

    def _part_good(self, stage: str) -> None:
        self._good_in_row[stage] += 1
        if self._good_in_row[stage] >= self.fault_clear_parts:
            for code in self._stage_faults[stage]:
                self.clear_fault(code, f"cleared by itself: {stage} good again")
            self._stage_faults[stage].clear()

    def _publish_state(self) -> None:
        state = (self.ready, self.fault_code)
        if state != self._last_state:
            self._last_state = state
            for callback in self.on_state:
                callback(*state)

    # ------------------------------------------------------------------ triggers
    def submit(self, part_id: int, recipe_index: int, source: str = "plc",
               context: Any = None, force: bool = False,
               board_time_us: int | None = None,
               gross_mass_g: int | None = None) -> Trigger | None:
        """Accept a trigger (None when refused: not ready). ``force`` accepts while
        busy — for triggers that cannot be refused, e.g. the photo-eye's, whose part is
        on its way anyway; it then gets its result (VERDICT 4 when it cannot be
        acquired) like every other."""
        if not (self.ready or (force and not self._stopping)):
            self.refused += 1
            return None
        trigger = Trigger(self._next_index, part_id & 0xFFFF, recipe_index, source,
                          time.monotonic(), context, board_time_us, gross_mass_g or None)
        self._next_index += 1
        future = asyncio.get_running_loop().create_future()
        self._ordered.append((trigger, future))
        self._pending.put_nowait(trigger)
        self._has_work.set()
        self._publish_state()
        return trigger

    # ------------------------------------------------------------------ stages
    async def _acquisition_loop(self) -> None:
        while True:
            trigger = await self._pending.get()
            future = self._future_of(trigger)
            self._acquiring_since = time.monotonic()
            self._publish_state()
            try:
                acquired = await self._acquire(trigger)
            except CycleFault as fault:
                self._part_fault("acquisition", fault.fault_code, str(fault))
                self._settle(future, self._fault_result(trigger, fault))
            except asyncio.CancelledError:
                raise
            except Exception as err:  # a driver bug must not lose the part
                log.exception("acquisition of part %d failed", trigger.part_id)
                fault = CycleFault(f"acquisition: {type(err).__name__}: {err}",
                                   fault_code=FaultCode.INTERNAL_ERROR)
                self._part_fault("acquisition", fault.fault_code, str(fault))
                self._settle(future, self._fault_result(trigger, fault))
            else:
                acquire_ms = (time.monotonic() - trigger.accepted) * 1000.0
                self._part_good("acquisition")
                task = asyncio.create_task(self._measure_and_judge(trigger, acquired, acquire_ms))
                self._measuring.add(task)
                task.add_done_callback(self._measuring.discard)
            finally:
                self._acquiring_since = None
                self._publish_state()

    async def _measure_and_judge(self, trigger: Trigger, acquired: Acquired,
                                 acquire_ms: float) -> None:
        future = self._future_of(trigger)
        start = time.monotonic()
        try:
            measurement = await asyncio.wait_for(self._measure(acquired.capture),
                                                 self.measure_timeout)
        except asyncio.TimeoutError:
            fault = CycleFault(f"measurement took longer than {self.measure_timeout:g} s",
                               ("device_fault",), FaultCode.MEASUREMENT_TIMEOUT)
            result = self._fault_result(trigger, fault, acquired)
        except CycleFault as fault:
            result = self._fault_result(trigger, fault, acquired)
        except asyncio.CancelledError:
            self._settle(future, self._fault_result(trigger, CycleFault("daemon stopping"), acquired))
            raise
        except Exception as err:
            log.exception("measurement of part %d failed", trigger.part_id)
            result = self._fault_result(trigger, CycleFault(
                f"measurement: {type(err).__name__}: {err}", fault_code=FaultCode.INTERNAL_ERROR),
                acquired)
        else:
            result = self._judged_result(trigger, measurement, acquired)
        if result.measurement is not None:
            self._part_good("measurement")
        elif result.fault_code:
            self._part_fault("measurement", result.fault_code, result.message)
        result.acquire_ms = acquire_ms
        result.measure_ms = (time.monotonic() - start) * 1000.0
        self._settle(future, result)

    def _judged_result(self, trigger: Trigger, measurement: dict, acquired: Acquired) -> PartResult:
        try:
            verdict = self._judge(measurement, trigger)
        except Exception as err:  # a malformed measurement or recipe: VERDICT 4, say why
            log.error("part %d: judging failed: %s", trigger.part_id, err)
            verdict = invalid_verdict(("recipe_invalid",), f"judging failed: {err}")
        return PartResult(trigger, PLC_VERDICT.get(verdict.get("result"), VERDICT_INVALID),
                          plc_reasons(verdict.get("reasons", [])), verdict, measurement,
                          device_state=acquired.device_state, capture=acquired.capture,
                          exposure_ms=acquired.exposure_ms)

    def _fault_result(self, trigger: Trigger, fault: CycleFault,
                      acquired: Acquired | None = None) -> PartResult:
        verdict = invalid_verdict(fault.reasons, str(fault))
        log.warning("part %d: no valid measurement: %s", trigger.part_id, fault)
        return PartResult(trigger, VERDICT_INVALID, plc_reasons(list(fault.reasons)), verdict,
                          None, fault_code=fault.fault_code, message=str(fault),
                          device_state=acquired.device_state if acquired else {},
                          capture=acquired.capture if acquired else None,
                          exposure_ms=acquired.exposure_ms if acquired else 0.0)

    def _future_of(self, trigger: Trigger) -> asyncio.Future:
        for t, future in self._ordered:
            if t is trigger:
                return future
        raise KeyError(trigger.index)

    def _settle(self, future: asyncio.Future, result: PartResult) -> None:
        if not future.done():
            result.cycle_ms = (time.monotonic() - result.trigger.accepted) * 1000.0
            future.set_result(result)

    async def _presentation_loop(self) -> None:
        while True:
            while not self._ordered:
                self._has_work.clear()
                await self._has_work.wait()
            trigger, future = self._ordered[0]
            result: PartResult = await future
            self._presenting_since = time.monotonic()
            try:
                await self._present(result)
            except asyncio.CancelledError:
                raise
            except Exception:  # the store or the PLC failing must not stop the line
                log.exception("presenting the result of part %d failed", trigger.part_id)
            finally:
                self._presenting_since = None
            result.presented = time.monotonic()
            self._ordered.popleft()
            self.presented += 1
            self._progress.set()
            self._publish_state()
            for callback in self.on_result:
                try:
                    callback(result)
                except Exception:
                    log.exception("result listener failed")
