"""A simulated line PLC: pymodbus' async client doing the contract's handshake.

``make run`` starts one beside the daemon (unless ``--no-plc-sim``); the tests use it as
the PLC. One task polls the status block (addresses 0..30 in one request, so a result is
always read whole), acknowledges every new result and raises triggers on request::

    async with SimulatedPlc("127.0.0.1", port) as plc:    # connects, sets TRIGGER_ENABLE
        accepted = await plc.trigger(part_id=17, recipe=0)  # waits READY, TRIGGER, ACK
        await plc.wait_results(1, timeout_s=5)
        plc.readings[-1].verdict

    readings = await SimulatedPlc(host, port).run([1, 2, 3])  # all of the above

Trigger: wait for READY, write PART_ID and RECIPE_SELECT, raise TRIGGER, wait for
TRIGGER_ACK, drop TRIGGER. A trigger counts as refused when REFUSED_TRIGGERS moves or no
TRIGGER_ACK comes within ``ack_timeout_s``. Result: when RESULT_VALID shows a new
RESULT_SEQ, record the registers of that same read, raise RESULT_ACK, drop it once
RESULT_VALID clears (after ``ack_delay_s``; never while ``acknowledging`` is False —
both for fault injection). A lost connection is retried (counted in
``connection_errors``); a result read twice after a reconnect is recognised by its
RESULT_SEQ and recorded once.
"""
from __future__ import annotations

import asyncio
import logging
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Iterable

from pymodbus.client import AsyncModbusTcpClient
from pymodbus.exceptions import ModbusException

from ..errors import PackscanError
from .registers import CONTROL_BASE, STATUS_BASE, STATUS_COUNT, Control, Status, decode_status

log = logging.getLogger("packscan.plc.sim")


class _OwnTimeouts(logging.Filter):
    """Drops pymodbus' report of a request that got no answer, with its hex dump of the
    last 20 frames: the simulated PLC counts those itself (``connection_errors``), and a
    fault test that pulls the appliance's link printed screens of them."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "No response received" not in record.getMessage()


_PYMODBUS_LOG = logging.getLogger("pymodbus.logging")
# a result is new when any of these differ (RESULT_SEQ alone may repeat after the
# appliance restarts); NaN never equals itself, so compare their text
_RESULT_KEY = ("RESULT_SEQ", "RESULT_PART_ID", "VERDICT", "VERDICT_REASONS", "RECIPE_ACTIVE",
               "VOID_RATIO", "LENGTH_MM", "WIDTH_MM", "HEIGHT_MM", "CYCLE_MS")


@dataclass(frozen=True)
class PlcReading:
    """One result as the simulated PLC read it (``values``: every status register)."""

    seq: int
    part_id: int
    verdict: int
    reasons: int
    recipe_index: int
    values: dict = field(repr=False)
    read_at: float = 0.0  # monotonic seconds


class SimulatedPlc:
    def __init__(self, host: str, port: int, *, unit_id: int = 1, word_order: str = "big",
                 poll_s: float = 0.005, ack_timeout_s: float = 2.0, timeout_s: float = 2.0,
                 ack_delay_s: float = 0.0,
                 on_result: Callable[[PlcReading], None] | None = None):
        self.host, self.port, self.unit_id, self.word_order = host, port, unit_id, word_order
        self.timeout_s = timeout_s
        self.poll_s, self.ack_timeout_s = poll_s, ack_timeout_s
        self.on_result = on_result
        #: seconds between reading a result and raising RESULT_ACK (a slow PLC)
        self.ack_delay_s = ack_delay_s
        #: False: results are read but never acknowledged (a PLC that stopped acking)
        self.acknowledging = True
        self._read_at: float | None = None
        self.readings: list[PlcReading] = []
        self.refused: list[int] = []
        self.connection_errors = 0
        self.last_status: dict = {}
        if not any(isinstance(f, _OwnTimeouts) for f in _PYMODBUS_LOG.filters):
            _PYMODBUS_LOG.addFilter(_OwnTimeouts())
        self._client = AsyncModbusTcpClient(host, port=port, timeout=timeout_s, retries=0,
                                            reconnect_delay=0.1, reconnect_delay_max=1.0)
        self._requests: deque[tuple[int, int, asyncio.Future]] = deque()
        self._pending: tuple[int, asyncio.Future, float, int] | None = None
        self._control = 0
        self._last_result: tuple | None = None  # registers 3..25 of the last one read
        self._task: asyncio.Task | None = None
        self._running = False
        self._new_reading = asyncio.Event()

    async def start(self) -> None:
        if not await self._client.connect():
            raise PackscanError(f"simulated PLC: cannot connect to {self.host}:{self.port}")
        self._control = int(Control.TRIGGER_ENABLE)
        await self._write(CONTROL_BASE, [self._control])
        self._running = True
        self._task = asyncio.create_task(self._loop(), name="simulated PLC")

    async def stop(self) -> None:
        if self._task is not None:
            self._running = False  # let the scan in progress finish its request
            try:
                await asyncio.wait_for(asyncio.shield(self._task), 5 * self.poll_s + 2.0)
            except asyncio.TimeoutError:
                self._task.cancel()
                try:
                    await self._task
                except asyncio.CancelledError:
                    pass
            self._task = None
        for _, _, fut in self._requests:
            if not fut.done():
                fut.set_result(False)
        self._client.close()

    async def __aenter__(self) -> "SimulatedPlc":
        await self.start()
        return self

    async def __aexit__(self, *exc) -> None:
        await self.stop()

    def request_trigger(self, part_id: int, recipe: int = 0) -> asyncio.Future:
        """Queue a trigger; the future gives True (TRIGGER_ACK) or False (refused)."""
        fut = asyncio.get_running_loop().create_future()
        self._requests.append((int(part_id) & 0xFFFF, int(recipe) & 0xFFFF, fut))
        return fut

    async def trigger(self, part_id: int, recipe: int = 0,
                      ready_timeout_s: float | None = None) -> bool:
        """Trigger one inspection through the handshake; True when it was accepted."""
        fut = self.request_trigger(part_id, recipe)
        try:
            return await asyncio.wait_for(asyncio.shield(fut), ready_timeout_s)
        except asyncio.TimeoutError:
            self._requests = deque(r for r in self._requests if r[2] is not fut)
            if self._pending is None or self._pending[1] is not fut:
                self.refused.append(int(part_id))
                return False
            return await fut

    async def request_verification(self) -> None:
        """Raise and drop CONTROL bit 4 VERIFY_REQUEST (a rising edge: the appliance
        runs its reference-box self-check)."""
        await self._write(CONTROL_BASE, [self._control | int(Control.VERIFY_REQUEST)])
        await self._write(CONTROL_BASE, [self._control])

    async def wait_results(self, count: int, timeout_s: float) -> bool:
        """Wait until ``count`` results have been read in total (bounded by timeout)."""
        deadline = time.monotonic() + timeout_s
        while len(self.readings) < count:
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            self._new_reading.clear()
            try:
                await asyncio.wait_for(self._new_reading.wait(), left)
            except asyncio.TimeoutError:
                return len(self.readings) >= count
        return True

    async def run(self, parts: Iterable[int], recipe: int = 0,
                  timeout_s: float = 30.0) -> list[PlcReading]:
        """Trigger each part in turn, wait for all accepted results, stop."""
        started = self._task is None
        if started:
            await self.start()
        try:
            before = len(self.readings)
            accepted = 0
            for part in parts:
                accepted += await self.trigger(part, recipe, ready_timeout_s=timeout_s)
            await self.wait_results(before + accepted, timeout_s)
            return self.readings[before:]
        finally:
            if started:
                await self.stop()

    # -- the PLC program ------------------------------------------------------
    async def _bounded(self, request):
        """A request that cannot hang: pymodbus may leave one unanswered for good when
        the connection drops under it (seen after the server closed the link)."""
        try:
            return await asyncio.wait_for(request, self.timeout_s + 1.0)
        except asyncio.TimeoutError:
            raise ModbusException(f"no answer within {self.timeout_s + 1.0:g} s") from None

    async def _write(self, address: int, values: list[int]) -> None:
        rr = await self._bounded(self._client.write_registers(address, values,
                                                              device_id=self.unit_id))
        if rr.isError():
            raise PackscanError(f"simulated PLC: write at {address} refused: {rr}")

    async def _loop(self) -> None:
        while self._running:
            try:
                await self._scan()
            except asyncio.CancelledError:
                raise
            except Exception as err:  # noqa: BLE001 - a PLC program keeps scanning
                self.connection_errors += 1
                log.warning("simulated PLC: %s: %s; retrying", type(err).__name__, err)
                await asyncio.sleep(0.2)
                try:
                    if not self._client.connected:
                        await asyncio.wait_for(self._client.connect(), self.timeout_s + 1.0)
                    if self._client.connected:  # (pymodbus may have reconnected by itself)
                        await self._resume()
                except Exception:  # noqa: BLE001 - retried at the next scan
                    pass
            await asyncio.sleep(self.poll_s)

    async def _resume(self) -> None:
        """After a reconnect: the appliance may have restarted, so raise TRIGGER_ENABLE
        again without any edge; a trigger in flight counts as refused (its part is
        treated as not inspected)."""
        self._control = int(Control.TRIGGER_ENABLE)
        self._read_at = None
        if self._pending is not None:
            part, fut, _, _ = self._pending
            self._pending = None
            self.refused.append(part)
            if not fut.done():
                fut.set_result(False)
        await self._write(CONTROL_BASE, [self._control])

    async def _scan(self) -> None:
        rr = await self._bounded(self._client.read_holding_registers(
            STATUS_BASE, count=STATUS_COUNT, device_id=self.unit_id))
        if rr.isError():
            raise ModbusException(f"status read refused: {rr}")
        values = decode_status(rr.registers, self.word_order)
        self.last_status = values
        status = values["STATUS"]
        await self._handle_result(values, status)
        await self._handle_trigger(values, status)

    async def _handle_result(self, values: dict, status: int) -> None:
        if self._control & Control.RESULT_ACK:
            if not status & Status.RESULT_VALID:
                self._control &= ~Control.RESULT_ACK
                await self._write(CONTROL_BASE, [self._control])
            return
        key = tuple(repr(values[name]) for name in _RESULT_KEY)
        if status & Status.RESULT_VALID and key != self._last_result:
            self._last_result = key
            reading = PlcReading(seq=values["RESULT_SEQ"], part_id=values["RESULT_PART_ID"],
                                 verdict=values["VERDICT"], reasons=values["VERDICT_REASONS"],
                                 recipe_index=values["RECIPE_ACTIVE"], values=values,
                                 read_at=time.monotonic())
            self.readings.append(reading)
            self._read_at = reading.read_at
            self._new_reading.set()
            if self.on_result is not None:
                self.on_result(reading)
        if (self._read_at is not None and self.acknowledging
                and time.monotonic() - self._read_at >= self.ack_delay_s):
            self._read_at = None
            self._control |= Control.RESULT_ACK
            await self._write(CONTROL_BASE, [self._control])

    async def _handle_trigger(self, values: dict, status: int) -> None:
        if self._pending is not None:
            part, fut, raised_at, refused_before = self._pending
            refused = values["REFUSED_TRIGGERS"] != refused_before
            late = time.monotonic() - raised_at > self.ack_timeout_s
            if status & Status.TRIGGER_ACK or refused or late:
                self._control &= ~Control.TRIGGER
                await self._write(CONTROL_BASE, [self._control])
                self._pending = None
                accepted = bool(status & Status.TRIGGER_ACK) and not refused
                if not accepted:
                    self.refused.append(part)
                if not fut.done():
                    fut.set_result(accepted)
            return
        while self._requests and self._requests[0][2].done():
            self._requests.popleft()
        if self._requests and status & Status.READY:
            part, recipe, fut = self._requests.popleft()
            await self._write(CONTROL_BASE + 1, [part, recipe])
            self._control |= Control.TRIGGER
            self._pending = (part, fut, time.monotonic(), values["REFUSED_TRIGGERS"])
            await self._write(CONTROL_BASE, [self._control])
