"""Fixtures shared by the device tests."""
from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from packscan.devices.trigger_launch import POSIX_BINARY

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def posix_binary() -> Path:
    """The posix build of the firmware (trigger board and projector bridge), built if
    missing (`make test` builds it first)."""
    if not POSIX_BINARY.is_file():
        subprocess.run(["make", "-s", "-C", str(ROOT), "firmware-posix"], check=True,
                       timeout=600)
    return POSIX_BINARY
