"""The projector bridge firmware without hardware: the posix build of the firmware
(``packscan-trigger-posix --bridge``) runs the real bridge code of ``firmware/core`` on
a second pty, in front of a simulated DLPC350 I2C target (a C port of
:class:`.sim_projector.SimDLPC350`) on a simulated I2C bus with injectable faults.

    with spawn_posix_bridge(flash_from_plan(plan)) as bridge:
        projector = DLPC350Projector.open(bridge.path)
        projector.program(plan)
        assert bridge.controller.running
        bridge.controller.trigger().pattern      # what the next TRIG_IN_1 pulse shows

:attr:`PosixProjectorBridge.controller` reads the simulated controller through the
board's control lines (stdin/stdout, see ``firmware/board/posix/bridge_posix.h``) and
offers the attributes the driver's tests read on the Python twin: ``display_mode``,
``source``, ``trigger_mode``, ``running``, ``entries()``, ``refusals``, ``trigger()``.
The same process is a trigger board too (:attr:`PosixProjectorBridge.trigger_port`);
its projector pulses advance the simulated controller.
"""
from __future__ import annotations

import os
import subprocess
from dataclasses import dataclass
from typing import Mapping

from . import dlpc350 as d
from .sim_projector import DisplayedPattern
from .trigger_launch import LaunchError, _read_line, _stop, start_posix_binary

FAULTS = ("absent", "stretch-us", "stuck-sda", "nak-data", "busy", "bus-error")
STUCK_FOREVER = 255


def flash_spec(flash: Mapping[int, d.FlashImage]) -> str:
    """``--flash`` of the posix board: ``index:bit_depth:patterns`` per stored image."""
    return ",".join(f"{index}:{image.bit_depth}:{len(image.slots)}"
                    for index, image in sorted(flash.items()))


@dataclass(frozen=True)
class ControllerState:
    """One ``state`` line of the simulated controller."""

    display_mode: int
    source: int
    trigger_mode: int
    action: int
    exposure_us: int
    period_us: int
    lut_config: bytes
    validation: int
    hardware_status: int
    pattern_written: int
    image_written: int
    refusal_count: int
    triggers_ignored: int

    @classmethod
    def parse(cls, line: str) -> "ControllerState":
        f = dict(item.split("=", 1) for item in line.split()[1:])
        return cls(int(f["display"]), int(f["source"]), int(f["trigger"]), int(f["action"]),
                   int(f["exposure"]), int(f["period"]), bytes.fromhex(f["lut"]),
                   int(f["validation"], 16), int(f["hw"], 16), int(f["written"]),
                   int(f["images"]), int(f["refusals"]), int(f["ignored"]))


class PosixController:
    """The simulated DLPC350 inside the posix board, read through control lines."""

    def __init__(self, bridge: "PosixProjectorBridge"):
        self._bridge = bridge

    def state(self) -> ControllerState:
        return ControllerState.parse(self._bridge.control("state", "state"))

    @property
    def display_mode(self) -> int:
        return self.state().display_mode

    @property
    def source(self) -> int:
        return self.state().source

    @property
    def trigger_mode(self) -> int:
        return self.state().trigger_mode

    @property
    def running(self) -> bool:
        return self.state().action == d.ACTION_START

    def entries(self) -> list[d.LutEntry]:
        words = self._bridge.control("lut", "lut").split()[1:]
        return [d.LutEntry.from_word(int(w, 16)) for w in words]

    @property
    def refusals(self) -> list[str]:
        """What the controller refused, oldest first (the last eight)."""
        text = self._bridge.control("refusals", "refusals")[len("refusals"):].strip()
        return list(reversed(text.split("|"))) if text else []

    def trigger(self) -> DisplayedPattern | None:
        """One TRIG_IN_1 pulse (as the trigger board's projector output gives it)."""
        words = self._bridge.control("trigger", "shown").split()
        if words[1] == "none":
            return None
        index, image, number, _depth, invert = (int(w) for w in words[1:])
        stored = self._bridge.flash[image].slots[number]
        return DisplayedPattern(index, image, stored, bool(invert))


class PosixProjectorBridge:
    """A running posix board with its bridge: ``path`` is the bridge's pty."""

    def __init__(self, process: subprocess.Popen, trigger_port: str, path: str,
                 flash: Mapping[int, d.FlashImage]):
        self.process = process
        self.trigger_port = trigger_port
        self.path = path
        self.flash = dict(flash)
        self.controller = PosixController(self)

    def control(self, line: str, expect: str) -> str:
        """One control line; returns the board's reply, which must start with ``expect``."""
        try:
            self.process.stdin.write(line.encode() + b"\n")
            self.process.stdin.flush()
        except (OSError, ValueError) as err:
            raise LaunchError(f"posix bridge: control {line!r}: {err}") from None
        reply = _read_line(self.process.stdout, 5.0, "posix bridge")
        if not reply.startswith(expect):
            raise LaunchError(f"posix bridge: control {line!r} answered {reply!r}")
        return reply

    def power_cycle(self) -> None:
        """The controller loses power and comes back: every setting gone, flash kept."""
        self.control("power-cycle", "ok")

    def fault(self, name: str, value: int) -> None:
        """Inject a bus or controller fault (``FAULTS``; see bridge_posix.h)."""
        if name not in FAULTS:
            raise ValueError(f"fault {name!r}: one of {', '.join(FAULTS)}")
        self.control(f"fault {name} {int(value)}", "ok")

    def counters(self) -> dict[str, str]:
        """The bridge core's counters (frames, errors per code, recoveries, ...)."""
        line = self.control("counters", "counters")
        return dict(item.split("=", 1) for item in line.split()[1:])

    def close(self) -> None:
        _stop(self.process)

    def __enter__(self) -> "PosixProjectorBridge":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def spawn_posix_bridge(flash: Mapping[int, d.FlashImage], *, i2c_khz: int = 100,
                       binary: str | os.PathLike | None = None,
                       timeout: float = 10.0) -> PosixProjectorBridge:
    """Starts the posix build with its bridge (:func:`.trigger_launch.start_posix_binary`)
    whose simulated controller's flash holds ``flash``; returns once both ptys exist."""
    args = ["--bridge", "--i2c-khz", str(i2c_khz)]
    if flash:
        args += ["--flash", flash_spec(flash)]
    process, (trigger_port, bridge_port) = start_posix_binary(binary, args, 2, timeout)
    return PosixProjectorBridge(process, trigger_port, bridge_port, flash)


__all__ = ["ControllerState", "PosixController", "PosixProjectorBridge", "flash_spec",
           "spawn_posix_bridge"]
