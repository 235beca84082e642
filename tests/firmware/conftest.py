"""Fixtures shared by the firmware tests that boot the real image in QEMU."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from packscan.devices.trigger_launch import FIRMWARE_ELF

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def firmware_elf() -> Path:
    """The QEMU image (SysTick pulse engine), built if missing."""
    if not FIRMWARE_ELF.is_file():
        if shutil.which("arm-none-eabi-gcc") is None:
            pytest.skip("arm-none-eabi-gcc is not installed: cannot build the firmware ELF")
        subprocess.run(["make", "-s", "-C", str(ROOT), "firmware-elf"], check=True, timeout=600)
    return FIRMWARE_ELF
