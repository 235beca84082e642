"""The trigger board as the inspection cycle uses it: asynchronous, reconnecting.

:class:`~packscan.devices.trigger_board.TriggerBoard` is a blocking, single-owner
client. :class:`BoardPort` gives it one thread of its own that runs the cycle's
commands (HELLO, CONFIGURE, ARM, FIRE, SIM_INPUT) and, between commands, reads the
board's events into an asyncio queue, so the event loop never waits on the serial
link. When the link breaks (cable pulled, board reset, pty closed), every command
raises :class:`~packscan.station.acquisition.BoardLost` and the thread reopens the port
every ``reconnect_s`` until the board answers HELLO again.

Where the board is (``[trigger_board] kind``): ``serial`` — a real board on ``port``;
``posix`` — the firmware's host build on a pty; ``qemu`` — the ELF in
``qemu-system-arm -M netduinoplus2``; both started by the daemon with the firmware's
launchers (:mod:`packscan.devices.trigger_launch`).
"""
from __future__ import annotations

import asyncio
import logging
import queue
import threading
import time
from concurrent.futures import Future
from typing import Callable

from ..devices.trigger_board import TriggerBoard, TriggerBoardError
from ..errors import PackscanError
from .acquisition import BoardLost, BoardRefused

log = logging.getLogger("packscan.station.board")


class LaunchedBoard:
    """A board this daemon starts itself: the posix build on a pty, or the ELF in QEMU
    (launched by :mod:`packscan.devices.trigger_launch`). QEMU waits halted until its
    serial port is open, so no boot output is lost; ``after_open`` resumes it."""

    def __init__(self, kind: str, image: str):
        self.kind, self.image = kind, image
        self.board = None
        self.port = ""
        self._resumed = False

    def start(self, timeout_s: float) -> str:
        from ..devices.trigger_launch import spawn_posix_board, spawn_qemu_board

        if self.kind == "posix":
            self.board = spawn_posix_board(self.image, timeout=timeout_s)
        else:
            self.board = spawn_qemu_board(self.image, timeout=max(timeout_s, 20.0))
        self.port = self.board.port
        return self.port

    def alive(self) -> bool:
        return self.board is not None and self.board.process.poll() is None

    def restart(self, timeout_s: float) -> str:
        """The process died (a crashed or killed board): start a new one."""
        self.stop()
        self._resumed = False
        return self.start(timeout_s)

    def after_open(self) -> None:
        if self.kind == "qemu" and not self._resumed:
            self.board.resume()
            self._resumed = True

    def stop(self) -> None:
        if self.board is not None:
            self.board.close()
            self.board = None


class BoardPort:
    """``await open()``, then ``await configure(cfg)``, ``arm(source)``, ``fire()``,
    ``sim_photo_eye()``; events arrive in ``events`` (an asyncio queue)."""

    def __init__(self, open_link: Callable[[], TriggerBoard], *, name: str,
                 process=None, reconnect_s: float = 0.5, start_timeout_s: float = 5.0):
        self._open_link = open_link
        self.name = name
        self.process = process
        self.reconnect_s = reconnect_s
        self.start_timeout_s = start_timeout_s
        self.events: asyncio.Queue = asyncio.Queue(maxsize=4096)
        self.hello = None
        self.connected = False
        self.reconnects = 0
        self._commands: queue.Queue = queue.Queue()
        self._thread: threading.Thread | None = None
        self._running = False
        self._loop: asyncio.AbstractEventLoop | None = None
        self._board: TriggerBoard | None = None
        self._opening: TriggerBoard | None = None
        self.on_connection: Callable[[bool], None] | None = None

    async def open(self) -> None:
        self._loop = asyncio.get_running_loop()
        if self.process is not None:
            await asyncio.to_thread(self.process.start, self.start_timeout_s)
        self._running = True
        self._thread = threading.Thread(target=self._serve, name=f"board {self.name}", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + self.start_timeout_s
        while not self.connected:
            if time.monotonic() > deadline:
                raise PackscanError(f"trigger board {self.name}: no answer to HELLO within "
                                    f"{self.start_timeout_s:g} s")
            await asyncio.sleep(0.02)
        log.info("trigger board %s: protocol %d, firmware %d.%d.%d, board %d, reset cause %d",
                 self.name, self.hello.protocol_version, self.hello.fw_major,
                 self.hello.fw_minor, self.hello.fw_patch, self.hello.board,
                 self.hello.reset_cause)

    async def close(self) -> None:
        self._running = False
        if self._thread is not None:
            await asyncio.to_thread(self._thread.join, 5.0)
            self._thread = None
        if self.process is not None:
            await asyncio.to_thread(self.process.stop)

    # ------------------------------------------------------------------ commands
    async def configure(self, config) -> None:
        await self._call(lambda b: b.configure(config))

    async def arm(self, source) -> None:
        await self._call(lambda b: b.arm(source))

    async def fire(self) -> int:
        return await self._call(lambda b: b.fire())

    async def abort(self) -> bool:
        return await self._call(lambda b: b.abort())

    async def status(self):
        return await self._call(lambda b: b.status())

    async def sim_photo_eye(self, blocked_s: float) -> None:
        """A part passing the simulated photo-eye (posix build only): the beam is
        blocked for ``blocked_s`` (longer than the debounce, or the board ignores it)."""
        await self._call(lambda b: b.sim_input(True))
        await asyncio.sleep(blocked_s)
        await self._call(lambda b: b.sim_input(False))

    async def _call(self, fn):
        if not self.connected:
            raise BoardLost(f"{self.name}: link down (reconnecting)")
        future: Future = Future()
        self._commands.put((fn, future))
        try:
            return await asyncio.wrap_future(future)
        except TriggerBoardError as err:
            if self.connected and "refused" in str(err):
                raise BoardRefused(str(err)) from None
            raise BoardLost(str(err)) from None

    # ------------------------------------------------------------------ the thread
    def _serve(self) -> None:
        while self._running:
            if self._board is None and not self._connect():
                time.sleep(self.reconnect_s)
                continue
            try:
                self._serve_connected()
            except TriggerBoardError as err:
                log.error("trigger board %s: link lost: %s", self.name, err)
                self._disconnect()
        self._disconnect()

    def _serve_connected(self) -> None:
        board = self._board
        try:
            fn, future = self._commands.get_nowait()
        except queue.Empty:
            event = board.next_event(timeout=0.002)
            if event is not None:
                self._loop.call_soon_threadsafe(self._put_event, event)
            return
        if future.set_running_or_notify_cancel():
            try:
                future.set_result(fn(board))
            except TriggerBoardError as err:
                future.set_exception(err)
                if "write failed" in str(err) or "read failed" in str(err):
                    raise
            except Exception as err:  # noqa: BLE001 - reaches the caller as one line
                future.set_exception(TriggerBoardError(f"{self.name}: {err}"))
        while True:  # events that arrived while the command waited for its reply
            event = board.next_event(timeout=0.0)
            if event is None:
                return
            self._loop.call_soon_threadsafe(self._put_event, event)

    def _put_event(self, event) -> None:
        try:
            self.events.put_nowait(event)
        except asyncio.QueueFull:
            log.error("trigger board %s: event queue full, event dropped: %s", self.name, event)

    def _connect(self) -> bool:
        """Open the link (once) and ask HELLO until the board answers. The link stays
        open between attempts: a pty whose last reader closes loses what is sent."""
        try:
            if self.process is not None and self._opening is None and not self.process.alive():
                log.error("trigger board %s: its process ended; starting it again", self.name)
                self.process.restart(self.start_timeout_s)
            if self._opening is None:
                self._opening = self._open_link()
                if self.process is not None:
                    self.process.after_open()
            self.hello = self._opening.hello()
        except (TriggerBoardError, PackscanError) as err:
            log.debug("trigger board %s: not there yet: %s", self.name, err)
            if self._opening is not None and ("read failed" in str(err) or "write failed" in str(err)):
                self._close_quietly(self._opening)
                self._opening = None
            return False
        self._board, self._opening = self._opening, None
        if self.reconnects:
            log.warning("trigger board %s: link back", self.name)
        self.connected = True
        self.reconnects += 1
        if self.on_connection is not None:
            self._loop.call_soon_threadsafe(self.on_connection, True)
        return True

    @staticmethod
    def _close_quietly(board) -> None:
        try:
            board.close()
        except Exception:  # noqa: BLE001 - the link is gone anyway
            pass

    def _disconnect(self) -> None:
        for board in (self._board, self._opening):
            if board is not None:
                self._close_quietly(board)
        self._board = self._opening = None
        was = self.connected and self._running  # closing on purpose is not a lost link
        self.connected = False
        while True:  # commands waiting for a link that is gone
            try:
                _, future = self._commands.get_nowait()
            except queue.Empty:
                break
            if future.set_running_or_notify_cancel():
                future.set_exception(TriggerBoardError(f"{self.name}: link lost"))
        if was and self.on_connection is not None and self._loop is not None:
            self._loop.call_soon_threadsafe(self.on_connection, False)


def _opener(port_of: Callable[[], str], baud: int, timeout: float) -> Callable[[], TriggerBoard]:
    def open_link() -> TriggerBoard:
        # idle reads return fast so commands wait little behind the event reader
        return TriggerBoard.open(port_of(), baud, timeout=timeout, poll_s=0.002)
    return open_link


def board_port(cfg: dict) -> BoardPort:
    """The board of the ``[trigger_board]`` config."""
    tb = cfg["trigger_board"]
    timeout = tb["reply_timeout_ms"] / 1000.0
    start = tb["start_timeout_ms"] / 1000.0
    if tb["kind"] == "serial":
        port = tb["port"]
        return BoardPort(_opener(lambda: port, tb["baud"], timeout), name=port,
                         start_timeout_s=start)
    process = LaunchedBoard(tb["kind"], tb["program"] if tb["kind"] == "posix" else tb["elf"])
    return BoardPort(_opener(lambda: process.port, tb["baud"], timeout), name=tb["kind"],
                     process=process, start_timeout_s=start)
