"""The real STM32 firmware image in QEMU (netduinoplus2 = STM32F405): the Python
client runs HELLO, CONFIGURE, ARM, FIRE over the emulated USART1 and gets the
FRAME events in order; the GPIO register writes QEMU logs (`-d unimp`) show the
pulses in the right order and number. QEMU models neither GPIO nor RCC, so the
pins are seen only as BSRR writes, and its SysTick runs near real time: no
assertion here depends on wall-clock time. The image is the SysTick pulse-engine
build (QEMU 7.2 has no usable TIM2); the shipped TIM2 output-compare engine is
tested against a register model in test_stm32_pulse_timer.c."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import pytest

from packscan.devices.trigger_board import Boot, Frame, SequenceDone, TriggerBoard, TriggerConfig
from packscan.devices.trigger_launch import spawn_qemu_board
from packscan.devices.trigger_protocol import (
    OUT_CAMERA_A,
    OUT_CAMERA_B,
    OUT_PROJECTOR,
    BoardId,
    BoardState,
    DoneStatus,
)

ROOT = Path(__file__).resolve().parents[2]
OUT_PORT_BSRR = 0x18  # GPIOA
PIN = {OUT_PROJECTOR: 5, OUT_CAMERA_A: 2, OUT_CAMERA_B: 3}
ALL_LOW = sum(1 << (pin + 16) for pin in PIN.values())

pytestmark = pytest.mark.skipif(shutil.which("qemu-system-arm") is None,
                                reason="qemu-system-arm is not installed (Debian qemu-system-arm)")


def _bsrr(set_mask: int = 0, clear_mask: int = 0) -> int:
    word = 0
    for bit, pin in PIN.items():
        word |= (1 << pin) if set_mask & bit else 0
        word |= (1 << (pin + 16)) if clear_mask & bit else 0
    return word


def _output_bsrr_writes(vm, want: int, timeout: float = 30.0) -> list[int]:
    deadline = time.monotonic() + timeout
    while True:
        writes = [value for port, offset, value in vm.gpio_writes()
                  if port.lower() == "gpioa" and offset == OUT_PORT_BSRR]
        if len(writes) >= want or time.monotonic() > deadline:
            return writes
        time.sleep(0.1)


@pytest.fixture(scope="module")
def qemu(firmware_elf):
    """(vm, client) of one QEMU boot shared by the tests of this module."""
    with spawn_qemu_board(firmware_elf) as vm:
        board = TriggerBoard.open(vm.port, timeout=15.0)
        vm.resume()
        boot = board.wait_for(Boot, timeout=30.0)
        assert boot.board == BoardId.STM32F4
        yield vm, board
        board.close()


def _until_done(board) -> list:
    events = []
    while not events or not isinstance(events[-1], SequenceDone):
        event = board.next_event(timeout=30.0)
        assert event is not None, f"no SEQUENCE_DONE; events so far: {events}"
        events.append(event)
    return events


def test_firmware_in_qemu_fires_frames_and_gpio_pulses_in_order(qemu):
    vm, board = qemu
    config = TriggerConfig(pattern_count=4, period_us=20000, exposure_us=6000,
                           pre_delay_us=500, post_delay_us=500, strobe_us=200,
                           outputs=OUT_PROJECTOR | OUT_CAMERA_A | OUT_CAMERA_B)
    hello = board.hello()
    assert (hello.protocol_version, hello.board) == (1, BoardId.STM32F4)
    board.configure(config)
    board.arm("host")
    sequence = board.fire()
    events = _until_done(board)
    frames = [e for e in events if isinstance(e, Frame)]
    assert [(f.sequence, f.index) for f in frames] == [(sequence, i) for i in range(4)]
    assert [b.start_us - a.start_us for a, b in zip(frames, frames[1:])] == [20000] * 3
    assert events[-1].status == DoneStatus.COMPLETE and events[-1].frames == 4
    assert board.status().state == BoardState.ARMED

    cameras = OUT_CAMERA_A | OUT_CAMERA_B
    pulses = [_bsrr(OUT_PROJECTOR), _bsrr(clear_mask=OUT_PROJECTOR),
              _bsrr(cameras), _bsrr(clear_mask=cameras)]
    expected = [ALL_LOW] + pulses * 4 + [ALL_LOW]  # safe at boot, 4 frames, safe at end
    assert _output_bsrr_writes(vm, len(expected)) == expected

    # Malformed input is NAKed and counted; the board neither hangs nor resets.
    board._write(bytes(range(1, 120)) + b"\x00" + b"\x03\x01\x00")
    assert board.hello().board == BoardId.STM32F4
    assert board.status().rx_bad == 2
    assert not any(isinstance(e, Boot) for e in board.events(timeout=0.5))


def test_long_periods_and_abort_in_qemu(qemu):
    vm, board = qemu
    board.abort()
    before = len(_output_bsrr_writes(vm, 0))
    # 150 ms frames: the gaps exceed SysTick's 24-bit range and are chunked.
    slow = TriggerConfig(pattern_count=2, period_us=150000, exposure_us=1000)
    board.configure(slow)
    board.arm("host")
    board.fire()
    frames = [e for e in _until_done(board) if isinstance(e, Frame)]
    assert [b.start_us - a.start_us for a, b in zip(frames, frames[1:])] == [150000]
    # No pre-delay: projector and camera rise on one edge.
    pulses = [_bsrr(OUT_PROJECTOR | OUT_CAMERA_A), _bsrr(clear_mask=OUT_PROJECTOR),
              _bsrr(clear_mask=OUT_CAMERA_A)]
    done_at = before + 2 * 3 + 1
    assert _output_bsrr_writes(vm, done_at)[before:] == pulses * 2 + [ALL_LOW]

    board.abort()
    board.configure(TriggerConfig(pattern_count=64, period_us=100000, exposure_us=20000))
    board.arm("host")
    board.fire()
    board.wait_for(Frame, timeout=30.0)
    assert board.abort() is True
    events = _until_done(board)
    assert events[-1].status == DoneStatus.ABORTED
    writes = _output_bsrr_writes(vm, done_at + 1)
    assert writes[-1] == ALL_LOW
    time.sleep(0.3)  # nothing fires after the ABORT
    assert len(_output_bsrr_writes(vm, 0)) == len(writes)


GPIO_MODER, GPIO_AFRL = 0x00, 0x20
SHIPPED_ELF = ROOT / "firmware" / "build" / "stm32f4" / "board" / "stm32f4" / "packscan-trigger.elf"


def _pin_fields(value: int, width: int) -> list[int]:
    """The output pins' fields (projector, camera A, camera B) of a GPIO register value."""
    return [(value >> (width * PIN[bit])) & ((1 << width) - 1)
            for bit in (OUT_PROJECTOR, OUT_CAMERA_A, OUT_CAMERA_B)]


def test_shipped_timer_image_boots_and_keeps_its_outputs_safe_in_qemu(firmware_elf):
    """The shipped image (TIM2 pulse engine) in QEMU: QEMU's TIM2 has no compare
    interrupts or pins, so no pulses show, but the image boots, answers, hands the pins
    to TIM2 on FIRE and takes them back, forced low, on ABORT."""
    if not SHIPPED_ELF.is_file():
        pytest.skip("the shipped image is not built (make firmware-elf)")
    with spawn_qemu_board(SHIPPED_ELF) as vm:
        board = TriggerBoard.open(vm.port, timeout=15.0)
        try:
            vm.resume()
            assert board.wait_for(Boot, timeout=30.0).board == BoardId.STM32F4
            assert board.hello().board == BoardId.STM32F4
            board.configure(TriggerConfig(pattern_count=64, period_us=100000, exposure_us=20000))
            board.arm("host")
            at_fire = len(vm.gpio_writes())
            board.fire()
            assert board.abort() is True
            assert _until_done(board)[-1].status == DoneStatus.ABORTED
            assert board.status().state == BoardState.IDLE
            writes = [(offset, value) for port, offset, value in vm.gpio_writes()[at_fire:]
                      if port.lower() == "gpioa"]
            assert [offset for offset, _ in writes] == [GPIO_AFRL, GPIO_MODER, OUT_PORT_BSRR,
                                                        GPIO_MODER]
            assert _pin_fields(writes[0][1], 4) == [1, 1, 1]  # FIRE: AF1 = TIM2 channels,
            assert _pin_fields(writes[1][1], 2) == [2, 2, 2]  # alternate-function mode
            assert writes[2][1] == ALL_LOW  # ABORT: forced inactive, then ODR low
            assert _pin_fields(writes[3][1], 2) == [1, 1, 1]  # and GPIO outputs again
        finally:
            board.close()
