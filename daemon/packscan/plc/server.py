"""The Modbus TCP server the line PLC talks to (pymodbus 3.16, asyncio).

Use::

    server = PlcServer(PlcConfig(...), on_trigger=cycle.trigger)   # in the event loop
    await server.start()            # listens; server.port is the bound port
    server.set_recipe_ok(True); server.set_simulated(True); server.set_ready(True)
    server.loop_alive()             # call from the inspection loop, at least every 1 s
    server.publish(PlcResult(...))  # queued and presented per the handshake
    server.set_fault(FaultCode.CAMERA_LOST) ... server.set_fault(0)
    await server.stop()

``on_trigger(part_id, recipe_index) -> bool`` is called synchronously inside the Modbus
request that raised TRIGGER; it must not block (start the inspection as a task and return
True, or return False to refuse). Inside it, :attr:`PlcServer.gross_mass_g` is the
GROSS_MASS_G (register 103) latched with that trigger. After accepting, READY stays clear until the daemon
calls ``set_ready(True)`` again. ``on_clear_fault()`` (optional) is called on a CLEAR_FAULT
rising edge, ``on_verify()`` (optional, must not block) on a VERIFY_REQUEST rising edge;
``set_verification(state, age_min)`` shows VERIFY_STATE and VERIFY_AGE_MIN. ``first_seq``: the last RESULT_SEQ presented before a restart (e.g. the
store's last ``sequence``), so RESULT_SEQ goes on from there instead of repeating. Every public method is thread-safe (a re-entrant lock) and never blocks.

How the registers stay consistent: the server keeps the status block as one image
(a list of STATUS_COUNT registers) rebuilt under the lock whenever the state changes. The device's
pymodbus ``action`` hook runs before every request is served and copies that image into
the registers pymodbus answers from, with no ``await`` between the copy and the read, so
one request (e.g. addresses 0..27) is served from one image: it sees a whole result with
its RESULT_SEQ and STATUS, or the previous one, never half of each (test_plc_atomicity
hammers this). Writes are checked in the same hook before pymodbus stores them:

* function codes other than 3, 4, 6, 16 -> exception 01 (so a peer cannot, e.g., force
  listen-only mode with code 8);
* a write touching any address outside the control block (100..103) -> exception 02,
  nothing changes (addresses in no block -> 02 for reads too);
* CONTROL with a reserved bit set -> exception 03, nothing changes;
* a request to another unit id -> exception 0B;
* a connection from an address outside ``allow`` is closed at once (counted);
  beyond ``max_connections`` the oldest connection is closed.

HEARTBEAT counts every ``heartbeat_ms`` while :meth:`PlcServer.loop_alive` was called in
the last ``stale_s`` seconds (default 1 s), and freezes otherwise.
"""
from __future__ import annotations

import asyncio
import ipaddress
import logging
import socket
import threading
import time
from typing import Callable

from pymodbus.constants import ExcCodes
from pymodbus.pdu import ExceptionResponse
from pymodbus.server import ModbusTcpServer
from pymodbus.server.requesthandler import ServerRequestHandler
from pymodbus.simulator import DataType, SimData, SimDevice

from ..errors import PackscanError
from .config import PlcConfig
from .handshake import Counters, Handshake, PlcResult
from .registers import CONTROL_BASE, CONTROL_COUNT, CONTROL_MASK, STATUS_BASE, STATUS_COUNT, encode_status

log = logging.getLogger("packscan.plc")
ALLOWED_FUNCTION_CODES = frozenset({3, 4, 6, 16})
WRITE_FUNCTION_CODES = frozenset({6, 16})


class _GuardedHandler(ServerRequestHandler):
    """Per-connection handler: allow-list, connection limit, function codes, unit id."""

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        owner: PlcServer = self.server.packscan_owner
        peer = transport.get_extra_info("peername")
        if not owner._admit(peer, self, transport):
            if self.listener is not None:  # never tracked: nothing grows per refusal
                self.listener.active_connections.pop(self.unique_id, None)
            transport.abort()
            return
        sock = transport.get_extra_info("socket")
        if sock is not None:
            try:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_KEEPALIVE, 1)
            except OSError:
                pass
        super().connection_made(transport)

    def connection_lost(self, exc: Exception | None) -> None:
        self.server.packscan_owner._forget(self)
        super().connection_lost(exc)

    async def handle_request(self):
        pdu = self.last_pdu
        if pdu is None:
            return
        owner: PlcServer = self.server.packscan_owner
        code = None
        if pdu.function_code not in ALLOWED_FUNCTION_CODES:
            code = ExcCodes.ILLEGAL_FUNCTION
        elif owner.config.unit_id and pdu.dev_id != owner.config.unit_id:
            code = ExcCodes.GATEWAY_NO_RESPONSE
        if code is None:
            await super().handle_request()
            return
        response = ExceptionResponse(pdu.function_code & 0x7F, code)
        response.transaction_id = pdu.transaction_id
        response.dev_id = pdu.dev_id
        self.server_send(response, self.last_addr)


class _Server(ModbusTcpServer):
    packscan_owner: "PlcServer"

    def callback_new_connection(self):
        return _GuardedHandler(self, self.trace_packet, self.trace_pdu, self.trace_connect)


class PlcServer:
    """The appliance's side of ``packscan-plc/1``; see the module docstring."""

    def __init__(self, config: PlcConfig, on_trigger: Callable[[int, int], bool], *,
                 on_clear_fault: Callable[[], None] | None = None,
                 on_verify: Callable[[], None] | None = None,
                 clock: Callable[[], float] = time.monotonic, stale_s: float = 1.0,
                 first_seq: int = 0):
        self.config = config
        self._on_trigger = on_trigger
        self._on_clear_fault = on_clear_fault
        self.on_verify = on_verify
        self._clock = clock
        self._stale_s = stale_s
        self._lock = threading.RLock()
        self._hs = Handshake(config.queue_depth)
        self._hs.result_seq = int(first_seq) & 0xFFFF
        self._heartbeat = 0
        self._last_alive = -float("inf")
        self._networks = config.allowed_networks()
        self._connections: list[tuple[object, asyncio.BaseTransport]] = []
        self.refused_connections = 0
        self._image: list[int] = []
        self._server: _Server | None = None
        self._heartbeat_task: asyncio.Task | None = None
        self.port: int | None = None
        self._rebuild()

    # -- life cycle ----------------------------------------------------------
    async def start(self) -> None:
        """Listen on the configured address; raises PackscanError when it cannot."""
        cfg = self.config
        device = SimDevice(id=cfg.unit_id, action=self._on_request, simdata=[
            SimData(STATUS_BASE, count=STATUS_COUNT, values=0,
                    datatype=DataType.REGISTERS, readonly=True),
            SimData(CONTROL_BASE, count=CONTROL_COUNT, values=0, datatype=DataType.REGISTERS),
        ])
        server = _Server(device, address=(cfg.host, cfg.port))
        server.packscan_owner = self
        try:
            await server.serve_forever(background=True)
        except (RuntimeError, OSError) as err:
            raise PackscanError(f"plc: cannot listen on {cfg.host}:{cfg.port} "
                                f"(address in use or not on this machine): {err}") from None
        self._server = server
        self.port = server.transport.sockets[0].getsockname()[1]
        self._heartbeat_task = asyncio.create_task(self._beat(), name="plc heartbeat")
        log.info("plc: listening on %s:%d, unit id %d, word order %s%s", cfg.host, self.port,
                 cfg.unit_id, cfg.word_order,
                 f", allow {', '.join(cfg.allow)}" if cfg.allow else "")

    async def stop(self) -> None:
        if self._heartbeat_task is not None:
            self._heartbeat_task.cancel()
            try:
                await self._heartbeat_task
            except asyncio.CancelledError:
                pass
            self._heartbeat_task = None
        if self._server is not None:
            await self._server.shutdown()
            self._server = None

    async def __aenter__(self) -> "PlcServer":
        await self.start()
        return self

    async def __aexit__(self, *exc) -> None:
        await self.stop()

    # -- what the daemon calls -----------------------------------------------
    def set_ready(self, ready: bool) -> None:
        """Arm (True) or disarm for the next trigger; accepting a trigger disarms."""
        self._change(armed=bool(ready))

    def set_busy(self, busy: bool) -> None:
        """BUSY for work the PLC did not trigger (photo-eye, simulated line)."""
        self._change(daemon_busy=bool(busy))

    def set_fault(self, code: int) -> None:
        """Show fault ``code`` (see packscan.plc.faults) while it lasts; 0 when it clears."""
        self._change(daemon_fault=int(code) & 0xFFFF)

    def set_recipe_ok(self, ok: bool) -> None:
        self._change(recipe_ok=bool(ok))

    def set_simulated(self, simulated: bool) -> None:
        self._change(simulated=bool(simulated))

    def set_verification(self, state: int, age_min: int | None = None) -> None:
        """VERIFY_STATE (registers.VerifyState) and VERIFY_AGE_MIN (None: no check)."""
        age = 0xFFFF if age_min is None else max(0, min(int(age_min), 0xFFFE))
        self._change(verify_state=int(state), verify_age_min=age)

    @property
    def gross_mass_g(self) -> int:
        """GROSS_MASS_G as the PLC last wrote it, g (0: not measured); read inside
        ``on_trigger`` it is the value latched with that trigger."""
        with self._lock:
            return self._hs.gross_mass_g

    def loop_alive(self) -> None:
        """The inspection loop is healthy: keeps HEARTBEAT counting for ``stale_s``."""
        self._last_alive = self._clock()

    def publish(self, result: PlcResult) -> bool:
        """Queue ``result`` for the PLC; False (and RESULT_OVERRUN) when the queue was full."""
        with self._lock:
            ok = self._hs.publish(result, self._clock())
            self._rebuild()
        if not ok:
            log.warning("plc: result queue full (%d held): result for part %d not presented",
                        self._hs.queue_depth, result.part_id)
        return ok

    @property
    def counters(self) -> Counters:
        """refused_triggers, overruns, accepted_triggers, presented (a copy)."""
        with self._lock:
            return Counters(**vars(self._hs.counters))

    @property
    def ready(self) -> bool:
        with self._lock:
            return self._hs.ready

    @property
    def client_count(self) -> int:
        """Modbus clients connected now (admitted by the allow-list)."""
        return len(self._connections)

    def result_waiting_s(self) -> float:
        """How long the presented result has waited for RESULT_ACK (0 when none is):
        the daemon shows FaultCode.PLC_NOT_ACKNOWLEDGING when this grows too long."""
        with self._lock:
            if not self._hs.result_valid:
                return 0.0
            return max(0.0, self._clock() - self._hs.presented_at)

    def status_registers(self) -> list[int]:
        """The status block exactly as a client reads it now."""
        return list(self._image)

    # -- internals -------------------------------------------------------------
    def _change(self, **state) -> None:
        with self._lock:
            for name, value in state.items():
                setattr(self._hs, name, value)
            self._rebuild()

    def _rebuild(self) -> None:
        values = self._hs.status_values()
        values["HEARTBEAT"] = self._heartbeat
        self._image = encode_status(values, self.config.word_order)

    async def _beat(self) -> None:
        period = self.config.heartbeat_ms / 1000.0
        while True:
            await asyncio.sleep(period)
            if self._clock() - self._last_alive <= self._stale_s:
                with self._lock:
                    self._heartbeat = (self._heartbeat + 1) & 0xFFFF
                    self._rebuild()

    def _accept(self, part_id: int, recipe: int) -> bool:
        try:
            return bool(self._on_trigger(part_id, recipe))
        except Exception as err:  # the daemon's bug must not kill the Modbus server
            log.error("plc: trigger handler failed, trigger refused: %s: %s",
                      type(err).__name__, err)
            return False

    async def _on_request(self, function_code: int, start: int, address: int, count: int,
                          registers: list[int], set_values) -> ExcCodes | None:
        """pymodbus action hook, run before every request is served (see module doc)."""
        try:
            with self._lock:
                if function_code not in ALLOWED_FUNCTION_CODES:
                    return ExcCodes.ILLEGAL_FUNCTION
                if set_values is not None and function_code in WRITE_FUNCTION_CODES:
                    code = self._write_control(address, list(set_values), start, registers)
                    if code is not None:
                        return code
                at = STATUS_BASE - start
                registers[at:at + STATUS_COUNT] = self._image
            return None
        except Exception as err:  # never a traceback into the pymodbus log
            log.error("plc: request fc %d at %d failed: %s: %s", function_code, address,
                      type(err).__name__, err)
            return ExcCodes.DEVICE_FAILURE

    def _write_control(self, address: int, values: list[int], start: int,
                       registers: list[int]) -> ExcCodes | None:
        end = address + len(values)
        if address < CONTROL_BASE or end > CONTROL_BASE + CONTROL_COUNT:
            return ExcCodes.ILLEGAL_ADDRESS
        at = CONTROL_BASE - start
        block = list(registers[at:at + CONTROL_COUNT])
        block[address - CONTROL_BASE:end - CONTROL_BASE] = values
        control, part_id, recipe, gross_mass_g = block
        if control & ~CONTROL_MASK:
            return ExcCodes.ILLEGAL_VALUE
        events = self._hs.write_control(control, part_id, recipe, self._clock(), self._accept,
                                        gross_mass_g)
        if events["clear_fault"] and self._on_clear_fault is not None:
            try:
                self._on_clear_fault()
            except Exception as err:
                log.error("plc: clear-fault handler failed: %s: %s", type(err).__name__, err)
        if events["verify_request"] and self.on_verify is not None:
            try:
                self.on_verify()
            except Exception as err:
                log.error("plc: verify-request handler failed: %s: %s", type(err).__name__, err)
        self._rebuild()
        return None

    def _admit(self, peer, handler, transport) -> bool:
        host = peer[0] if isinstance(peer, tuple) and peer else None
        if self._networks:
            try:
                ip = ipaddress.ip_address(host)
            except (ValueError, TypeError):
                ip = None
            if getattr(ip, "ipv4_mapped", None) is not None:  # ::ffff:a.b.c.d
                ip = ip.ipv4_mapped
            if ip is None or not any(ip in net for net in self._networks):
                self.refused_connections += 1
                log.warning("plc: connection from %s refused (not in plc.allow)", host)
                return False
        while len(self._connections) >= self.config.max_connections:
            _, old = self._connections.pop(0)
            log.warning("plc: %d connections: closing the oldest for %s",
                        self.config.max_connections, host)
            old.abort()
        self._connections.append((handler, transport))
        return True

    def _forget(self, handler) -> None:
        self._connections = [(h, t) for h, t in self._connections if h is not handler]
