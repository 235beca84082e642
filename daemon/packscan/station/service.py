"""The service shell: logging, systemd notification, signals and config reload.

Everything here is the imperative edge of the daemon; the inspection itself is
:mod:`packscan.station.cycle`. Nothing in this module blocks the event loop.

- **Logging** goes to stdout, one line per record. Under systemd (``$JOURNAL_STREAM``
  set, or ``logging.format = "journal"``) each line starts with the syslog priority
  ``<N>`` that journald turns into the entry's priority (sd-daemon(3)); on a terminal
  the lines carry a time stamp instead.
- **sd_notify** is the datagram protocol of sd_notify(3), implemented here without
  libsystemd: ``READY=1`` once the line is up, ``WATCHDOG=1`` at half of
  ``$WATCHDOG_USEC`` *only while the cycle reports itself healthy* (so systemd restarts
  a wedged daemon), ``RELOADING=1``/``READY=1`` around a reload, ``STOPPING=1`` at exit,
  and ``STATUS=`` lines.
- **Signals**: SIGHUP reloads the config file and keeps the last good one when the new
  one is bad (every problem logged, one line each); SIGINT and SIGTERM stop cleanly.
"""
from __future__ import annotations

import asyncio
import logging
import os
import signal
import socket
import sys
import time
from typing import Callable

log = logging.getLogger("packscan")

# syslog priorities of logging levels (sd-daemon(3): "<3>" err, "<4>" warning, ...)
_PRIORITY = {logging.CRITICAL: 2, logging.ERROR: 3, logging.WARNING: 4,
             logging.INFO: 6, logging.DEBUG: 7}


class JournalFormatter(logging.Formatter):
    """``<priority>logger: message`` — one physical line per record."""

    def format(self, record: logging.LogRecord) -> str:
        priority = _PRIORITY.get(record.levelno, 6)
        text = " ".join(super().format(record).split("\n"))
        return f"<{priority}>{text}"


class TerminalFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        stamp = time.strftime("%H:%M:%S", time.localtime(record.created))
        text = " ".join(super().format(record).split("\n"))
        level = "" if record.levelno == logging.INFO else f"{record.levelname.lower()}: "
        return f"{stamp} {level}{text}"


def setup_logging(level: str = "info", style: str = "auto", stream=None) -> None:
    """Send the ``packscan`` loggers to ``stream`` (stdout) in ``style``
    ("journal", "plain" or "auto": journal under systemd, plain otherwise)."""
    if style == "auto":
        style = "journal" if os.environ.get("JOURNAL_STREAM") else "plain"
    handler = logging.StreamHandler(stream or sys.stdout)
    handler.setFormatter(JournalFormatter("%(name)s: %(message)s") if style == "journal"
                         else TerminalFormatter("%(name)s: %(message)s"))
    root = logging.getLogger("packscan")
    for old in list(root.handlers):
        root.removeHandler(old)
    root.addHandler(handler)
    root.setLevel(level.upper())
    root.propagate = False


class SystemdNotifier:
    """sd_notify(3) over ``$NOTIFY_SOCKET``; silent no-op when not run by systemd.

    ``$NOTIFY_SOCKET`` is a path, or an abstract socket name starting with ``@``.
    """

    def __init__(self, environ: dict | None = None):
        env = os.environ if environ is None else environ
        self.address = env.get("NOTIFY_SOCKET") or None
        if self.address and self.address.startswith("@"):
            self.address = "\0" + self.address[1:]
        usec = env.get("WATCHDOG_USEC", "")
        pid = env.get("WATCHDOG_PID", "")
        self.watchdog_interval: float | None = None
        if usec.isdigit() and int(usec) > 0 and (not pid or pid == str(os.getpid())):
            self.watchdog_interval = int(usec) / 1e6 / 2.0
        self._sock: socket.socket | None = None

    @property
    def enabled(self) -> bool:
        return self.address is not None

    def notify(self, *fields: str) -> bool:
        """Send ``KEY=value`` fields in one datagram; False when not possible."""
        if not self.address:
            return False
        try:
            if self._sock is None:
                self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
            self._sock.sendto("\n".join(fields).encode(), self.address)
            return True
        except OSError as err:
            log.debug("sd_notify %s failed: %s", fields, err)
            return False

    def ready(self, status: str = "") -> bool:
        return self.notify("READY=1", *([f"STATUS={status}"] if status else []))

    def reloading(self) -> bool:
        usec = time.clock_gettime_ns(time.CLOCK_MONOTONIC) // 1000
        return self.notify("RELOADING=1", f"MONOTONIC_USEC={usec}")

    def watchdog(self) -> bool:
        return self.notify("WATCHDOG=1")

    def status(self, text: str) -> bool:
        return self.notify(f"STATUS={text}")

    def stopping(self) -> bool:
        return self.notify("STOPPING=1")

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None


async def watchdog_loop(notifier: SystemdNotifier, healthy: Callable[[], bool],
                        interval: float | None = None,
                        status: Callable[[], str] | None = None) -> None:
    """Pet the systemd watchdog at ``interval`` (default: half of WatchdogSec) only
    while ``healthy()`` is true; a wedged cycle lets systemd restart us. ``status()``
    (e.g. parts inspected, fault) goes out as STATUS= when it changes."""
    interval = interval or notifier.watchdog_interval
    if not notifier.enabled or not interval:
        return
    was_healthy = True
    last_status = ""
    while True:
        ok = bool(healthy())
        if ok:
            notifier.watchdog()
        text = status() if status is not None else ""
        if text and text != last_status:
            notifier.status(text)
            last_status = text
        if ok != was_healthy:
            log.warning("cycle %s: systemd watchdog %s", "healthy again" if ok else "unhealthy",
                        "resumed" if ok else "no longer petted")
            was_healthy = ok
        await asyncio.sleep(interval)


def install_signal_handlers(loop: asyncio.AbstractEventLoop, stop: Callable[[str], None],
                            reload: Callable[[], None] | None) -> None:
    """SIGINT/SIGTERM call ``stop(signal name)``; SIGHUP calls ``reload()``."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop, sig.name)
    if reload is not None:
        loop.add_signal_handler(signal.SIGHUP, reload)


def remove_signal_handlers(loop: asyncio.AbstractEventLoop) -> None:
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        try:
            loop.remove_signal_handler(sig)
        except (ValueError, RuntimeError):
            pass


class Daemon:
    """Runs a line built from a config file until stopped: READY once up, the watchdog
    while healthy, SIGHUP reloads, SIGINT/SIGTERM stop after the parts in flight are
    presented. ``build(cfg)`` returns the line: an object with ``async start()``,
    ``async stop()``, ``cycle`` (:class:`~packscan.station.cycle.InspectionCycle`),
    ``apply(cfg) -> list[str]`` (live reload; returns the keys that need a restart)
    and ``async finished()`` (returns when the line has done its bounded run)."""

    def __init__(self, config_path: str, load: Callable[[str], dict], build: Callable[[dict], object],
                 notifier: SystemdNotifier | None = None):
        self.config_path = config_path
        self._load, self._build = load, build
        self.notifier = notifier or SystemdNotifier()
        self.config: dict | None = None
        self.line = None
        self.reloads_ok = 0
        self.reloads_refused = 0
        self._stop = asyncio.Event()
        self.stop_reason = ""

    def stop(self, reason: str = "stop requested") -> None:
        if not self._stop.is_set():
            log.info("stopping: %s", reason)
            self.stop_reason = reason
        self._stop.set()

    def reload(self) -> bool:
        """Re-read the config file; keep the last good config if the new one is bad."""
        from ..config.schema import ConfigError
        from ..plc.faults import FaultCode

        self.notifier.reloading()
        try:
            new = self._load(self.config_path)
        except ConfigError as err:
            self.reloads_refused += 1
            for line in err.errors:
                log.error("reload refused: %s", line)
            log.error("reload refused: keeping the last good config (%d problem(s))", len(err.errors))
            if self.line is not None:
                self.line.cycle.set_fault(FaultCode.CONFIG_RELOAD_REJECTED,
                                          f"{self.config_path}: reload refused")
            self.notifier.ready("running; last reload refused")
            return False
        if self.line is not None:
            self.line.cycle.clear_fault(FaultCode.CONFIG_RELOAD_REJECTED, "cleared: good reload")
        restart_needed = self.line.apply(new) if self.line is not None else []
        self.config = new
        self.reloads_ok += 1
        for key in restart_needed:
            log.warning("reload: %s changed: takes effect after a restart", key)
        log.info("reload: %s applied", self.config_path)
        self.notifier.ready("running; config reloaded")
        return True

    async def run(self) -> int:
        """Load, start, run, stop. A bad config raises ConfigError before anything
        starts (the daemon refuses to start)."""
        self.config = self._load(self.config_path)
        loop = asyncio.get_running_loop()
        self.line = self._build(self.config)
        install_signal_handlers(loop, self.stop, self.reload)
        watchdog = None
        try:
            await self.line.start()
            cycle = self.line.cycle
            self.notifier.ready("inspecting")
            log.info("ready: %s", self.config_path)
            watchdog = asyncio.create_task(watchdog_loop(
                self.notifier, lambda: cycle.healthy,
                status=lambda: f"inspecting: {cycle.presented} parts"
                               + (f", FAULT_CODE {cycle.fault_code}" if cycle.fault_code else "")))
            finished = asyncio.create_task(self.line.finished())
            stopped = asyncio.create_task(self._stop.wait())
            done, _ = await asyncio.wait({finished, stopped}, return_when=asyncio.FIRST_COMPLETED)
            for task in (finished, stopped):
                task.cancel()
            if finished in done and not self.stop_reason:
                self.stop_reason = "run complete"
        finally:
            self.notifier.stopping()
            remove_signal_handlers(loop)
            # a second Ctrl-C while the parts in flight drain stops at once
            loop.add_signal_handler(signal.SIGINT, self.line.cycle.abandon)
            if watchdog is not None:
                watchdog.cancel()
            try:
                await self.line.stop()
            finally:
                remove_signal_handlers(loop)
                self.notifier.close()
        return 0
