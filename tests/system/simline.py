"""Helpers for the system tests: a sim config in a temporary folder, the line in-process."""
from __future__ import annotations

import asyncio
import re
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SIM_TOML = ROOT / "config" / "sim.toml"
POSIX_BINARY = ROOT / "firmware" / "build" / "posix" / "packscan-trigger-posix"
FIRMWARE_ELF = ROOT / "firmware" / "build" / "stm32f4-qemu" / "board" / "stm32f4" / "packscan-trigger.elf"


def set_key(text: str, section: str, key: str, value: str) -> str:
    """``text`` (a TOML file) with ``key = value`` in ``[section]`` (replaced or added)."""
    lines = text.splitlines()
    headers = (f"[{section}]", f"[[{section}]]")  # a table, or the first of an array
    try:
        start = next(i for i, line in enumerate(lines) if line.split("#")[0].strip() in headers)
    except StopIteration:
        return text + f"\n[{section}]\n{key} = {value}\n"
    end = next((i for i in range(start + 1, len(lines)) if lines[i].lstrip().startswith("[")),
               len(lines))
    for i in range(start + 1, end):
        if re.match(rf"\s*{re.escape(key)}\s*=", lines[i]):
            lines[i] = f"{key} = {value}"
            return "\n".join(lines) + "\n"
    lines.insert(start + 1, f"{key} = {value}")
    return "\n".join(lines) + "\n"


def sim_config(tmp_path: Path, **changes: str) -> Path:
    """config/sim.toml, with absolute paths, a free Modbus port, data in ``tmp_path``,
    no built-in PLC client, no web interface (on a free port when turned on), and ``changes`` ("section.key" -> TOML value) applied."""
    text = SIM_TOML.read_text()
    text = set_key(text, "trigger_board", "program", f'"{POSIX_BINARY}"')
    text = set_key(text, "trigger_board", "elf", f'"{FIRMWARE_ELF}"')
    text = set_key(text, "recipes", "file", f'"{ROOT / "config" / "recipes.toml"}"')
    text = set_key(text, "storage", "data_dir", f'"{tmp_path / "data"}"')
    text = set_key(text, "plc", "port", "0")
    text = set_key(text, "sim.plc_client", "enabled", "false")
    text = set_key(text, "cameras", "frame_timeout_ms", "10000")  # a loaded machine renders slowly
    text = set_key(text, "web", "enabled", "false")  # the web tests turn it on
    text = set_key(text, "web", "port", "0")
    for dotted, value in changes.items():
        section, key = dotted.rsplit(".", 1)
        text = set_key(text, section, key, value)
    path = tmp_path / "sim.toml"
    path.write_text(text)
    return path


def need_posix_board() -> None:
    if not POSIX_BINARY.is_file():
        pytest.skip(f"{POSIX_BINARY.relative_to(ROOT)} not built (make firmware-posix)")


def need_qemu() -> None:
    if shutil.which("qemu-system-arm") is None:
        pytest.skip("qemu-system-arm is not installed (Debian qemu-system-arm)")
    if not FIRMWARE_ELF.is_file():
        pytest.skip(f"{FIRMWARE_ELF.relative_to(ROOT)} not built (make firmware-elf)")


def run(coro, timeout: float = 240.0):
    return asyncio.run(asyncio.wait_for(coro, timeout))
