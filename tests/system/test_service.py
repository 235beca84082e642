"""The service shell: sd_notify datagrams, watchdog only while healthy, journald lines,
SIGHUP reload keeping the last good config, clean stop on SIGTERM."""
import asyncio
import io
import logging
import os
import signal
import socket

import pytest

from packscan.config.schema import ConfigError
from packscan.station.service import Daemon, SystemdNotifier, setup_logging, watchdog_loop


@pytest.fixture
def notify_socket(tmp_path):
    path = str(tmp_path / "notify")
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(path)
    sock.settimeout(2)
    yield path, sock
    sock.close()


def received(sock) -> list[str]:
    out = []
    sock.setblocking(False)
    try:
        while True:
            out.append(sock.recv(4096).decode())
    except BlockingIOError:
        pass
    sock.setblocking(True)
    return out


def test_notifier_sends_datagrams(notify_socket):
    path, sock = notify_socket
    notifier = SystemdNotifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "2000000"})
    assert notifier.enabled and notifier.watchdog_interval == pytest.approx(1.0)
    assert notifier.ready("inspecting")
    assert sock.recv(4096) == b"READY=1\nSTATUS=inspecting"
    notifier.watchdog()
    assert sock.recv(4096) == b"WATCHDOG=1"
    notifier.reloading()
    assert sock.recv(4096).startswith(b"RELOADING=1\nMONOTONIC_USEC=")
    notifier.close()


def test_notifier_abstract_socket_and_absent():
    name = f"packscan-test-{os.getpid()}"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind("\0" + name)
    sock.settimeout(2)
    try:
        notifier = SystemdNotifier({"NOTIFY_SOCKET": "@" + name})
        assert notifier.stopping() and sock.recv(100) == b"STOPPING=1"
    finally:
        sock.close()
    assert not SystemdNotifier({}).ready() and not SystemdNotifier({}).enabled
    # a watchdog meant for another process is not ours to pet
    assert SystemdNotifier({"NOTIFY_SOCKET": "/x", "WATCHDOG_USEC": "100",
                            "WATCHDOG_PID": "1"}).watchdog_interval is None


def test_watchdog_only_while_healthy(notify_socket):
    path, sock = notify_socket
    notifier = SystemdNotifier({"NOTIFY_SOCKET": path})
    health = {"ok": True}

    async def main():
        task = asyncio.create_task(watchdog_loop(notifier, lambda: health["ok"], 0.01))
        await asyncio.sleep(0.1)
        healthy_count = len(received(sock))
        health["ok"] = False
        await asyncio.sleep(0.03)
        received(sock)  # drain anything sent before the flag was seen
        await asyncio.sleep(0.1)
        unhealthy_count = len(received(sock))
        task.cancel()
        return healthy_count, unhealthy_count

    healthy_count, unhealthy_count = asyncio.run(main())
    assert healthy_count >= 2 and unhealthy_count == 0


def test_journal_lines_carry_priority():
    out = io.StringIO()
    setup_logging("info", "journal", out)
    logging.getLogger("packscan.test").error("camera lost\nsecond line")
    logging.getLogger("packscan.test").debug("hidden")
    logging.getLogger("packscan.test").info("part 3 pass")
    assert out.getvalue().splitlines() == ["<3>packscan.test: camera lost second line",
                                           "<6>packscan.test: part 3 pass"]


class FakeCycle:
    healthy = True
    presented = 0
    fault_code = 0

    def __init__(self):
        self.faults = []

    def set_fault(self, code, message=""):
        self.faults.append(int(code))

    def clear_fault(self, code=None, why=""):
        self.faults.append(-int(code))

    def abandon(self):
        pass


class FakeLine:
    def __init__(self, cfg):
        self.cfg, self.cycle, self.applied, self.stopped = cfg, FakeCycle(), [], False
        self.done = asyncio.Event()

    async def start(self):
        pass

    async def stop(self):
        self.stopped = True

    def apply(self, cfg):
        self.applied.append(cfg)
        return ["trigger_board.port"] if cfg["v"] == 3 else []

    async def finished(self):
        await self.done.wait()


def test_sighup_reload_keeps_last_good_config_and_sigterm_stops(notify_socket):
    path, sock = notify_socket
    versions = iter([{"v": 1}, {"v": 2}, ConfigError(["f.toml: cycle.x: unknown key"]), {"v": 3}])

    def load(_path):
        item = next(versions)
        if isinstance(item, Exception):
            raise item
        return item

    daemon = Daemon("f.toml", load, FakeLine, SystemdNotifier({"NOTIFY_SOCKET": path}))

    async def main():
        run = asyncio.create_task(daemon.run())
        await asyncio.sleep(0.05)
        for _ in range(3):
            os.kill(os.getpid(), signal.SIGHUP)
            await asyncio.sleep(0.05)
        assert not run.done()
        os.kill(os.getpid(), signal.SIGTERM)
        return await asyncio.wait_for(run, 10)

    assert asyncio.run(main()) == 0
    assert daemon.config == {"v": 3}
    assert daemon.reloads_ok == 2 and daemon.reloads_refused == 1
    assert [c["v"] for c in daemon.line.applied] == [2, 3]
    assert daemon.line.cycle.faults == [-400, 400, -400]  # FAULT_CODE 400 while refused
    assert daemon.line.stopped and daemon.stop_reason == "SIGTERM"
    messages = "\n".join(received(sock))
    assert messages.startswith("READY=1") and "RELOADING=1" in messages
    assert messages.rstrip().endswith("STOPPING=1")


def test_bad_config_refuses_to_start():
    def load(_path):
        raise ConfigError(["f.toml: plc.port: 70000 is out of range (allowed: int 0..65535)"])

    daemon = Daemon("f.toml", load, FakeLine, SystemdNotifier({}))
    with pytest.raises(ConfigError, match="plc.port"):
        asyncio.run(daemon.run())
    assert daemon.line is None
