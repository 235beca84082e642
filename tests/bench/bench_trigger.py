"""Trigger board figures: command round trips and edge lateness of the posix build on a
pty, HELLO round trip of the STM32 image in QEMU, and the image's flash and RAM. The
posix build's lateness is the host scheduler's, not the board's: on the STM32 the edges
fall on SysTick wraps (tests/firmware/test_stm32_timebase.c checks the exact cycles)."""
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

from packscan.devices.trigger_board import Boot, SequenceDone, TriggerBoard, TriggerConfig
from packscan.devices.trigger_launch import FIRMWARE_ELF, POSIX_BINARY, spawn_posix_board, spawn_qemu_board


def _round_trips(board: TriggerBoard, repeat: int) -> tuple[float, float]:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        board.status()
        times.append((time.perf_counter() - t0) * 1000.0)
    return statistics.median(times), max(times)


def _posix() -> None:
    config = TriggerConfig(pattern_count=24, period_us=10000, exposure_us=8333, strobe_us=100)
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "gpio.log"
        with spawn_posix_board(POSIX_BINARY, gpio_log=log) as sim, \
                TriggerBoard.open(sim.port) as board:
            med, worst = _round_trips(board, 200)
            print(f"posix board STATUS round trip: median {med:.3f} ms, max {worst:.3f} ms")
            board.configure(config)
            board.arm("host")
            board.fire()
            board.wait_for(SequenceDone, timeout=10.0)
        late = [int(actual) - int(planned)
                for planned, actual, *_ in (line.split() for line in log.read_text().splitlines())]
    print(f"posix board edge lateness over {len(late)} edges: median "
          f"{statistics.median(late)} us, max {max(late)} us (host scheduling)")


def _qemu() -> None:
    if shutil.which("qemu-system-arm") is None or not FIRMWARE_ELF.is_file():
        print("qemu: skipped (qemu-system-arm or the firmware ELF missing)")
        return
    with spawn_qemu_board(FIRMWARE_ELF) as vm:
        board = TriggerBoard.open(vm.port, timeout=10.0)
        vm.resume()
        board.wait_for(Boot, timeout=30.0)
        board.hello()  # the first request also waits for QEMU to start reading its pty
        med, worst = _round_trips(board, 50)
        print(f"QEMU netduinoplus2 STATUS round trip: median {med:.3f} ms, max {worst:.3f} ms")
        board.close()


def main() -> None:
    if not POSIX_BINARY.is_file():
        print("posix board not built (make firmware-posix): skipped")
    else:
        _posix()
    _qemu()
    if FIRMWARE_ELF.is_file() and shutil.which("arm-none-eabi-size"):
        flash = ram = 0
        out = subprocess.run(["arm-none-eabi-size", "-A", str(FIRMWARE_ELF)],
                             capture_output=True, text=True, check=True).stdout
        for name, size, addr in (line.split() for line in out.splitlines()[2:] if line.strip()
                                 and not line.startswith("Total")):
            in_flash = 0x08000000 <= int(addr) < 0x08100000
            in_ram = 0x20000000 <= int(addr) < 0x20020000
            flash += int(size) if in_flash or name == ".data" else 0
            ram += int(size) if in_ram else 0
        print(f"STM32 image: flash {flash} B of 32768, RAM {ram} B of 8192 (stack included)")
