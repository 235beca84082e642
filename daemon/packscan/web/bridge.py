"""The daemon's side of the web interface: starts its process and feeds it, never waiting.

:class:`WebBridge` is one of the :class:`~packscan.station.line.Line`'s companions. It
starts the web server in a process of its own (``spawn``, niced, so its rendering and
its browsers never take a core from the cycle), and talks to it over two bounded
queues:

* to the web: the station's state every :data:`STATE_S` (READY/BUSY/FAULT, the active
  faults, the self-check, the recipe, devices), every presented part (its figures,
  verdict, the preview the measurement worker made and one camera's white image), and
  fault raised/cleared events. ``put_nowait`` only: when the web process falls behind
  the queue fills and messages are dropped (counted, logged once a minute); the cycle
  never waits;
* from the web: requests — the self-check, a config reload — polled every
  :data:`POLL_S` without blocking.

A web process that dies is started again (after :data:`RESTART_S`); the line goes on.
"""
from __future__ import annotations

import asyncio
import logging
import multiprocessing
import queue
import time

import numpy as np

from ..plc.faults import FaultCode
from .settings import WebSettings
from .view import station_view

log = logging.getLogger("packscan.web.bridge")

STATE_S = 0.5
POLL_S = 0.2
RESTART_S = 5.0
MAX_WHITE_WIDTH = 800


def white_image(capture) -> np.ndarray | None:
    """The first camera's frame under the white pattern, uint8, at most
    :data:`MAX_WHITE_WIDTH` px wide (every other pixel), or None."""
    if capture is None or not getattr(capture, "images", None):
        return None
    index = next((i for i, p in enumerate(capture.patterns) if p.kind == "white"), None)
    name = capture.cameras[0].name if capture.cameras else None
    images = capture.images.get(name) if name else None
    if index is None or images is None or index >= len(images):
        return None
    image = images[index]
    while image.shape[1] > MAX_WHITE_WIDTH:
        image = image[::2, ::2]
    if image.dtype != np.uint8:  # 16-bit sensors: scale to 8 bits
        image = (image.astype(np.float32) * (255.0 / max(1.0, float(image.max())))).astype(np.uint8)
    return np.ascontiguousarray(image)


def part_message(result, wall_time: float) -> dict:
    """What the web gets of one presented part (the preview taken out of the
    measurement, so the part result no longer holds it)."""
    measurement = dict(result.measurement) if result.measurement else None
    preview = measurement.pop("preview", None) if measurement else None
    if result.measurement is not None:
        result.measurement.pop("preview", None)
    t = result.trigger
    return {"kind": "part", "time": wall_time, "seq": t.index, "part_id": t.part_id,
            "recipe_index": t.recipe_index, "source": t.source, "verdict_code": result.verdict_code,
            "reasons": result.reasons, "verdict": result.verdict, "measurement": measurement,
            "fault_code": result.fault_code, "message": result.message, "cycle_ms": result.cycle_ms,
            "preview": preview, "white": white_image(result.capture)}


def device_status(line) -> dict:
    """Trigger board, cameras, projector and PLC link as plain data (attributes read,
    never a device call)."""
    acq = line.acquisition
    board = getattr(acq, "board", None)
    hello = getattr(board, "hello", None)
    faults = set(line.cycle.active_faults)
    board_info = {"name": getattr(board, "name", "?"), "kind": line.cfg["trigger_board"]["kind"],
                  "link": FaultCode.TRIGGER_BOARD_LOST not in faults}
    if hello is not None:
        board_info.update(firmware=f"{hello.fw_major}.{hello.fw_minor}.{hello.fw_patch}",
                          protocol=hello.protocol_version, board=hello.board,
                          reset_cause=hello.reset_cause)
    cameras = [{"name": entry["name"], "kind": entry["kind"], "open": bool(getattr(cam, "is_open", True)),
                "reconnects": int(getattr(cam, "reconnects", 0))}
               for cam, entry in zip(acq.cameras, line.cfg["cameras"])]
    projector = {"kind": line.cfg["projector"]["kind"],
                 "ok": not faults & {FaultCode.PROJECTOR_LOST, FaultCode.PROJECTOR_ERROR}}
    return {"board": board_info, "cameras": cameras, "projector": projector,
            "plc": {"clients": line.plc.client_count, "port": line.plc.port}}


class WebBridge:
    """``reload()``: the daemon's config reload (returns True when applied)."""

    def __init__(self, settings: WebSettings, view: dict, reload=None, counters=None):
        self.settings, self.view = settings, view
        self._reload, self._counters = reload, counters or (lambda: (0, 0))
        self._ctx = multiprocessing.get_context("spawn")
        self._to_web = self._ctx.Queue(settings.queue)
        self._from_web = self._ctx.Queue(settings.queue)
        self._process = None
        self._tasks: list[asyncio.Task] = []
        self.line = None
        self.dropped = 0
        self._dropped_logged = 0.0
        self._reloads_seen = (0, 0)
        self._process_started = 0.0

    # ------------------------------------------------------------------ life cycle
    def launch(self) -> None:
        """Start the web process now, before the line (else :meth:`start` does)."""
        if self._process is None:
            self._start_process()

    async def start(self, line) -> None:
        self.line = line
        self.launch()
        line.cycle.on_result.append(self._on_result)
        line.cycle.on_fault.append(self._on_fault)
        self._reloads_seen = self._counters()
        for code in line.cycle.active_faults:  # raised before the bridge was there
            self._on_fault(code, True, "active when the web interface started")
        self._tasks = [asyncio.create_task(self._state_loop(), name="web state"),
                       asyncio.create_task(self._request_loop(), name="web requests")]

    def _start_process(self) -> None:
        from .process import serve  # the web process's entry; aiohttp is loaded only there

        self._process = self._ctx.Process(target=serve, name="packscan-web", daemon=True,
                                          args=(self.settings, self.view, self._to_web, self._from_web))
        self._process.start()
        self._process_started = time.monotonic()
        log.info("web interface: process %d, %s://%s:%d/", self._process.pid, self.settings.scheme,
                 self.settings.host, self.settings.port)

    async def stop(self) -> None:
        for task in self._tasks:
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        self._tasks = []
        if self.line is not None:
            for hooks, fn in ((self.line.cycle.on_result, self._on_result),
                              (self.line.cycle.on_fault, self._on_fault)):
                if fn in hooks:
                    hooks.remove(fn)
        self.post({"kind": "stop"})
        if self._process is not None:
            await asyncio.to_thread(self._process.join, 5.0)
            if self._process.is_alive():
                self._process.terminate()
                await asyncio.to_thread(self._process.join, 2.0)
            self._process = None
        for q in (self._to_web, self._from_web):
            q.cancel_join_thread()  # never wait at exit for a dead reader
            q.close()

    # ------------------------------------------------------------------ to the web
    def post(self, message: dict) -> bool:
        """Queue a message for the web process; False (and counted) when it is full."""
        try:
            self._to_web.put_nowait(message)
            return True
        except (queue.Full, ValueError, OSError):
            self.dropped += 1
            now = time.monotonic()
            if now - self._dropped_logged > 60.0:
                log.warning("web interface: behind, %d message(s) dropped so far", self.dropped)
                self._dropped_logged = now
            return False

    def _on_result(self, result) -> None:
        self.post(part_message(result, time.time()))

    def _on_fault(self, code: int, raised: bool, message: str) -> None:
        self.post({"kind": "fault", "time": time.time(), "code": int(code), "raised": raised,
                   "message": message})

    def state(self) -> dict:
        line = self.line
        cycle, verifier = line.cycle, line.verifier
        record = verifier.record or {}
        return {"kind": "state", "time": time.time(), "station": line.cfg["appliance"]["name"],
                "simulated": line.simulated, "ready": cycle.ready, "healthy": cycle.healthy,
                "busy": cycle.in_flight > 0, "in_flight": cycle.in_flight,
                "fault_code": cycle.fault_code, "faults": cycle.active_faults,
                "presented": cycle.presented, "dropped": self.dropped,
                "verify": {"state": "running" if verifier.running else verifier.state,
                           "time": record.get("time"), "passed": record.get("passed"),
                           "required": line.cfg["verify"]["required"]},
                "devices": device_status(line)}

    async def _state_loop(self) -> None:
        while True:
            try:
                self.post(self.state())
                self._audit_signal_reloads()
                if not self._process.is_alive() and time.monotonic() - self._process_started > RESTART_S:
                    log.error("web interface: process ended (exit code %s); starting it again",
                              self._process.exitcode)
                    self._start_process()
            except Exception as err:  # noqa: BLE001 - the web must never stop the line
                log.error("web interface: %s: %s", type(err).__name__, err)
            await asyncio.sleep(STATE_S)

    def _audit_signal_reloads(self) -> None:
        """Reloads the web did not ask for (SIGHUP) go to the audit trail too."""
        now = self._counters()
        if now != self._reloads_seen:
            ok = now[0] > self._reloads_seen[0]
            self.post({"kind": "reload", "by": "(SIGHUP)", "ok": ok, "time": time.time()})
            self._reloads_seen = now
            self._post_view()

    def _post_view(self) -> None:
        """The active config as the web shows it, after a reload."""
        self.post({"kind": "view", "view": station_view(self.line.cfg)})

    # ------------------------------------------------------------------ from the web
    async def _request_loop(self) -> None:
        while True:
            await asyncio.sleep(POLL_S)
            while True:
                try:
                    request = self._from_web.get_nowait()
                except (queue.Empty, ValueError, OSError):
                    break
                try:
                    self._handle(request)
                except Exception as err:  # noqa: BLE001
                    log.error("web interface: request %r: %s", request.get("kind"), err)

    def _handle(self, request: dict) -> None:
        kind, user = request.get("kind"), str(request.get("user", "?"))
        if kind == "verify":
            started = self.line.verifier.request(by=f"web user {user}")
            self.post({"kind": "answer", "id": request.get("id"), "ok": started,
                       "text": "self-check started" if started else "a self-check is running already"})
        elif kind == "reload":
            ok = bool(self._reload()) if self._reload is not None else False
            self._reloads_seen = self._counters()
            self._post_view()
            self.post({"kind": "answer", "id": request.get("id"), "ok": ok,
                       "text": "config reloaded" if ok else "reload refused: the last good config "
                       "stays (the journal names file, key and allowed values)"})
        else:
            log.warning("web interface: unknown request %r ignored", kind)
