"""Starting a trigger board without hardware: the posix build on a pty, or the
real firmware image in QEMU (netduinoplus2, an STM32F405). Both return an object
with `.port` for TriggerBoard.open() and `.close()`; both are context managers.

    with spawn_posix_board() as sim, TriggerBoard.open(sim.port) as board:
        board.hello()

    with spawn_qemu_board() as vm:
        board = TriggerBoard.open(vm.port)
        vm.resume()                     # start the CPU once the port is open
        board.wait_for(Boot)
"""

from __future__ import annotations

import json
import os
import re
import select
import shutil
import socket
import subprocess
import tempfile
import time
from pathlib import Path

from packscan.errors import PackscanError

REPO_ROOT = Path(__file__).resolve().parents[3]
POSIX_BINARY = REPO_ROOT / "firmware" / "build" / "posix" / "packscan-trigger-posix"
# The image QEMU can run (SysTick pulse engine); build/stm32f4/ holds the shipped one.
FIRMWARE_ELF = REPO_ROOT / "firmware" / "build" / "stm32f4-qemu" / "board" / "stm32f4" / \
    "packscan-trigger.elf"


class LaunchError(PackscanError):
    """A simulated board could not be started (one line, naming what failed)."""


def _read_line(stream, timeout: float, what: str) -> str:
    """One line from a subprocess pipe within `timeout` seconds."""
    deadline = time.monotonic() + timeout
    buf = b""
    fd = stream.fileno()
    while not buf.endswith(b"\n"):
        left = deadline - time.monotonic()
        if left <= 0 or not select.select([fd], [], [], left)[0]:
            raise LaunchError(f"{what}: no output within {timeout:g} s")
        chunk = os.read(fd, 1)
        if not chunk:
            raise LaunchError(f"{what}: exited before printing its port")
        buf += chunk
    return buf.decode(errors="replace").strip()


def _stop(process: subprocess.Popen) -> None:
    for pipe in (process.stdin, process.stdout):
        if pipe is not None:
            pipe.close()
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=5)


class PosixBoard:
    """A running packscan-trigger-posix process and its pty."""

    def __init__(self, process: subprocess.Popen, port: str, gpio_log: Path | None):
        self.process = process
        self.port = port
        self.gpio_log = gpio_log

    def close(self) -> None:
        _stop(self.process)

    def __enter__(self) -> PosixBoard:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def start_posix_binary(binary: str | os.PathLike | None, args: list[str], lines: int,
                       timeout: float) -> tuple[subprocess.Popen, list[str]]:
    """Starts the posix build (default: firmware/build/posix/, `make firmware-posix`; or
    $PACKSCAN_TRIGGER_POSIX) with `args`, tied to our stdin pipe; returns the process and
    the first `lines` lines it prints (its ptys)."""
    path = Path(binary or os.environ.get("PACKSCAN_TRIGGER_POSIX") or POSIX_BINARY)
    if not path.is_file():
        raise LaunchError(f"{path}: posix trigger board not built (run `make firmware-posix`)")
    cmd = [str(path), "--watch-stdin", *args]  # exits when our end of its stdin pipe closes
    try:
        process = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    except OSError as err:
        raise LaunchError(f"{path}: cannot start: {err.strerror}") from None
    try:
        return process, [_read_line(process.stdout, timeout, str(path)) for _ in range(lines)]
    except LaunchError:
        _stop(process)
        raise


def spawn_posix_board(binary: str | os.PathLike | None = None, *,
                      gpio_log: str | os.PathLike | None = None,
                      projector_feedback: bool = True, link: str | None = None,
                      timeout: float = 10.0) -> PosixBoard:
    """Starts the posix build (:func:`start_posix_binary`) and returns once its pty exists."""
    args = []
    if gpio_log:
        args += ["--gpio-log", str(gpio_log)]
    if not projector_feedback:
        args.append("--no-projector-feedback")
    if link:
        args += ["--link", link]
    process, (port,) = start_posix_binary(binary, args, 1, timeout)
    return PosixBoard(process, port, Path(gpio_log) if gpio_log else None)


class QemuBoard:
    """qemu-system-arm running the firmware ELF, halted until resume()."""

    def __init__(self, process: subprocess.Popen, port: str, qmp: socket.socket,
                 workdir: tempfile.TemporaryDirectory, trace_log: Path,
                 bridge_port: str | None = None):
        self.process = process
        self.port = port
        self.bridge_port = bridge_port  # USART3, the projector bridge (bridge=True)
        self.trace_log = trace_log
        self._qmp = qmp
        self._qmp_buf = b""
        self._workdir = workdir

    def resume(self) -> None:
        """Starts the CPU (QEMU was launched with -S so no boot output is lost)."""
        self._qmp_command("cont")

    def _qmp_command(self, command: str) -> dict:
        self._qmp.sendall(json.dumps({"execute": command}).encode() + b"\n")
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            while b"\n" in self._qmp_buf:
                line, self._qmp_buf = self._qmp_buf.split(b"\n", 1)
                reply = json.loads(line) if line.strip() else {}
                if "error" in reply:
                    raise LaunchError(f"qemu: {command}: {reply['error'].get('desc')}")
                if "return" in reply:
                    return reply
            chunk = self._qmp.recv(4096)
            if not chunk:
                break
            self._qmp_buf += chunk
        raise LaunchError(f"qemu: no QMP reply to {command}")

    def gpio_writes(self) -> list[tuple[str, int, int]]:
        """(port, register offset, value) of every GPIO write QEMU logged so far."""
        pattern = re.compile(r"(?i)(gpio[a-k]): unimplemented device write "
                             r"\(size \d+, offset 0x([0-9a-f]+), value 0x([0-9a-f]+)\)")
        text = self.trace_log.read_text(errors="replace") if self.trace_log.exists() else ""
        return [(m.group(1), int(m.group(2), 16), int(m.group(3), 16))
                for m in pattern.finditer(text)]

    def close(self) -> None:
        try:
            try:
                self._qmp_command("quit")  # clean exit; terminate() below if it hangs
            except (LaunchError, OSError, ValueError):
                pass
            self._qmp.close()
        finally:
            _stop(self.process)
            self._workdir.cleanup()

    def __enter__(self) -> QemuBoard:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def spawn_qemu_board(elf: str | os.PathLike | None = None, *,
                     timeout: float = 20.0, bridge: bool = False) -> QemuBoard:
    """Boots the firmware ELF (default: firmware/build/stm32f4-qemu/, `make firmware-elf`) in
    `qemu-system-arm -M netduinoplus2`, USART1 on a pty, GPIO writes logged; with
    `bridge`, USART3 (the projector bridge) on a second pty."""
    qemu = shutil.which("qemu-system-arm")
    if not qemu:
        raise LaunchError("qemu-system-arm: not installed")
    image = Path(elf or FIRMWARE_ELF)
    if not image.is_file():
        raise LaunchError(f"{image}: firmware ELF not built (run `make firmware-elf`)")
    workdir = tempfile.TemporaryDirectory(prefix="packscan-qemu-")
    qmp_path = Path(workdir.name) / "qmp.sock"
    trace = Path(workdir.name) / "unimp.log"
    cmd = [qemu, "-M", "netduinoplus2", "-nographic", "-S", "-kernel", str(image),
           "-serial", "pty", *(["-serial", "null", "-serial", "pty"] if bridge else []),
           "-monitor", "none",
           "-qmp", f"unix:{qmp_path},server=on,wait=off", "-d", "unimp", "-D", str(trace)]
    try:
        process = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                   stderr=subprocess.STDOUT)
    except OSError as err:
        workdir.cleanup()
        raise LaunchError(f"{qemu}: cannot start: {err.strerror}") from None
    try:
        ports: list[str] = []
        while len(ports) < (2 if bridge else 1):
            line = _read_line(process.stdout, timeout, "qemu-system-arm")
            found = re.search(r"char device redirected to (\S+)", line)
            ports += [found.group(1)] if found else []
        qmp = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        qmp.settimeout(10)
        deadline = time.monotonic() + timeout
        while True:
            try:
                qmp.connect(str(qmp_path))
                break
            except (FileNotFoundError, ConnectionRefusedError):
                if time.monotonic() > deadline:
                    raise LaunchError("qemu: QMP socket did not appear") from None
                time.sleep(0.05)
        board = QemuBoard(process, ports[0], qmp, workdir, trace, ports[1] if bridge else None)
        board._qmp_command("qmp_capabilities")  # the greeting line is skipped
        return board
    except BaseException:
        _stop(process)
        workdir.cleanup()
        raise
