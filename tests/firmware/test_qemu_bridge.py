"""The projector bridge in the real STM32 image under QEMU (netduinoplus2): USART3
answers the version check while USART1 keeps serving the trigger link, and since QEMU
models no I2C (its registers read 0, nothing ever sets a ready bit), every command ends
in the bridge's own deadline as a one-line bus error, never a hang: the image boots,
times out, runs its bus recovery and keeps answering. A real DLPC350 behind I2C1 was not
available here (see daemon/packscan/devices/HARDWARE.md)."""

from __future__ import annotations

import shutil

import pytest

from packscan.devices import projector_link as link
from packscan.devices.projector import DLPC350Projector, ProjectorError
from packscan.devices.trigger_board import Boot, TriggerBoard
from packscan.devices.trigger_launch import spawn_qemu_board
from packscan.devices.trigger_protocol import BoardId

pytestmark = pytest.mark.skipif(shutil.which("qemu-system-arm") is None,
                                reason="qemu-system-arm is not installed (Debian qemu-system-arm)")


def test_bridge_in_qemu_checks_version_and_bounds_every_command(firmware_elf):
    with spawn_qemu_board(firmware_elf, bridge=True) as vm:
        board = TriggerBoard.open(vm.port, timeout=15.0)
        vm.resume()
        assert board.wait_for(Boot, timeout=30.0).board == BoardId.STM32F4
        projector = DLPC350Projector.open(vm.bridge_port, reply_timeout_ms=2000)
        try:
            info = projector.link.info
            assert (info.link_version, info.board) == (link.LINK_VERSION, "stm32f4")
            assert (info.i2c_address, info.i2c_khz) == (0x1A, 100)
            for _ in range(3):
                with pytest.raises(ProjectorError) as err:
                    projector.status()
                assert str(err.value) == (f"projector {vm.bridge_port}: controller bus "
                                          f"(USB/I2C) error")
                assert board.hello().board == BoardId.STM32F4   # the trigger link is unaffected
            assert projector.link.check_bridge().board == "stm32f4"
            assert not any(isinstance(e, Boot) for e in board.events(timeout=0.3))  # no reset
        finally:
            projector.close()
            board.close()
