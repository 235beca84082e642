"""DLPC350 projector driver over our serial bridge, and its config section.

The driver speaks the controller's command set (packets in :mod:`.dlpc350`) through
:class:`.projector_link.SerialLink`, which refuses a bridge of another link version when
it opens. The same bytes drive the bridge firmware (the STM32 board, or its posix build
in front of a simulated DLPC350 I2C target: :mod:`.projector_posix`) or the Python twin
of bridge and controller (:mod:`.sim_projector`) on a pty. Programming always follows the
controller's order: stop -> display mode -> configure -> validate -> start, and a start
is refused unless the last validation passed.
"""
from __future__ import annotations

import logging
import struct
import time
from typing import Sequence

from ..capture.patterns import Pattern
from ..config.schema import Key, Section
from ..errors import PackscanError
from . import dlpc350 as d
from .projector_link import TYPE_REPLY, LinkError, SerialLink

log = logging.getLogger("packscan.projector")


class ProjectorError(PackscanError):
    """Anything the projector or its link refused; one line naming the device."""


class DLPC350Projector:
    """The driver. ``link`` carries packets (a :class:`SerialLink`); ``reply_timeout_s``
    bounds every command; ``validate_timeout_s`` bounds the validation poll."""

    def __init__(self, link: SerialLink, reply_timeout_s: float = 0.5,
                 validate_timeout_s: float = 2.0):
        self.link = link
        self.name = link.name
        self.reply_timeout_s = reply_timeout_s
        self.validate_timeout_s = validate_timeout_s
        self._seq = 0
        self._validated = False
        self.plan: d.SequencePlan | None = None

    @classmethod
    def open(cls, port: str, baudrate: int = 115200, reply_timeout_ms: int = 500,
             validate_timeout_ms: int = 2000) -> "DLPC350Projector":
        try:
            link = SerialLink.open(port, baudrate, hello_timeout_s=reply_timeout_ms / 1000.0)
        except LinkError as err:
            raise ProjectorError(str(err)) from None
        return cls(link, reply_timeout_ms / 1000.0, validate_timeout_ms / 1000.0)

    @classmethod
    def from_config(cls, section: dict) -> "DLPC350Projector":
        """Open from a validated :data:`PROJECTOR_SCHEMA` section."""
        return cls.open(section["port"], section["baudrate"], section["reply_timeout_ms"],
                        section["validate_timeout_ms"])

    def close(self) -> None:
        self.link.close()

    # ------------------------------------------------------------------ transport
    def command(self, cmd: int, data: bytes = b"", read: bool = False) -> bytes:
        """One command with a reply; returns the reply data (empty for a write ack)."""
        spec = d.COMMANDS.get(cmd)
        expected = None
        if spec is not None:
            length = spec.read_len if read else 0
            expected = None if length == d.VARIABLE else length
        self._seq = self._seq % 255 + 1
        try:
            packet = d.encode_command(cmd, data, self._seq, read=read, reply=True)
            answer = self.link.transact(packet, self.reply_timeout_s)
            if answer.type != TYPE_REPLY:
                raise ProjectorError(f"projector {self.name}: {d.command_name(cmd)} got no "
                                     f"controller reply (bridge said forwarded only)")
            return d.decode_reply(answer.payload, cmd, self._seq, read, expected).data
        except (LinkError, d.ProtocolError) as err:
            text = str(err)
            raise ProjectorError(text if text.startswith("projector ")
                                 else f"projector {self.name}: {text}") from None

    def write(self, cmd: int, data: bytes) -> None:
        if cmd not in (d.CMD_VALIDATE, d.CMD_START_STOP) and cmd in d.COMMANDS:
            self._validated = False  # any configuration change needs a new validation
        self.command(cmd, data)

    def read(self, cmd: int) -> bytes:
        return self.command(cmd, read=True)

    # ----------------------------------------------------------------- commands
    def stop(self) -> None:
        self.command(d.CMD_START_STOP, bytes([d.ACTION_STOP]))

    def pause(self) -> None:
        self.command(d.CMD_START_STOP, bytes([d.ACTION_PAUSE]))

    def start(self) -> None:
        """Start the sequence; refused unless the last validation passed."""
        if not self._validated:
            raise ProjectorError(f"projector {self.name}: start refused: the pattern "
                                 f"sequence has not passed validation since its last change")
        self.command(d.CMD_START_STOP, bytes([d.ACTION_START]))

    def restart(self) -> None:
        """Stop and start: the next trigger shows the sequence's first pattern.

        When that fails and a sequence was programmed (the bridge was replugged, the
        controller lost power and its configuration), the link is reopened and the
        sequence programmed again once; only if that fails too does it raise."""
        try:
            self.stop()
            self.start()
        except ProjectorError as first:
            if self.plan is None:
                raise
            log.warning("%s; reopening and programming the sequence again", first)
            try:
                self.recover()
            except ProjectorError as err:
                raise ProjectorError(f"{first}; recovery failed: {err}") from None

    def recover(self) -> None:
        """Reopen the link and program the last sequence again (it starts)."""
        try:
            self.link.reopen()
        except LinkError as err:
            raise ProjectorError(str(err)) from None
        self.program(self.plan)

    def version(self) -> dict[str, str]:
        """0x0205: application, API, software-config and sequence-config versions."""
        words = struct.unpack("<IIII", self.read(d.CMD_GET_VERSION))
        return {name: f"{w >> 24}.{(w >> 16) & 0xFF}.{w & 0xFFFF}" for name, w in
                zip(("application", "api", "software_config", "sequence_config"), words)}

    def set_display_mode(self, pattern: bool = True) -> None:
        self.write(d.CMD_DISPLAY_MODE, bytes([d.DISPLAY_PATTERN if pattern else d.DISPLAY_VIDEO]))

    def set_pattern_source(self, flash: bool = True) -> None:
        self.write(d.CMD_PATTERN_SOURCE, bytes([d.SOURCE_FLASH if flash else d.SOURCE_VIDEO_PORT]))

    def set_trigger_mode(self, mode: int = d.TRIGGER_MODE_EXTERNAL) -> None:
        self.write(d.CMD_TRIGGER_MODE, bytes([mode]))

    def set_exposure_period(self, exposure_us: int, period_us: int) -> None:
        self.write(d.CMD_EXPOSURE_PERIOD, d.encode_exposure_period(exposure_us, period_us))

    def _write_mailbox(self, mailbox: int, payload: bytes) -> None:
        self.write(d.CMD_MAILBOX_CONTROL, bytes([mailbox]))
        try:
            self.write(d.CMD_MAILBOX_ADDRESS, bytes([0]))
            self.write(d.CMD_MAILBOX_DATA, payload)
        finally:
            self.write(d.CMD_MAILBOX_CONTROL, bytes([d.MAILBOX_CLOSED]))

    def write_image_lut(self, images: Sequence[int]) -> None:
        self._write_mailbox(d.MAILBOX_IMAGE, bytes(images))

    def write_pattern_lut(self, entries: Sequence[d.LutEntry]) -> None:
        self._write_mailbox(d.MAILBOX_PATTERN, b"".join(e.to_bytes() for e in entries))

    def set_lut_config(self, n_entries: int, repeat: bool, n_images: int) -> None:
        self.write(d.CMD_LUT_CONFIG, d.encode_lut_config(n_entries, repeat, n_entries, n_images))

    def validate(self) -> d.Validation:
        """Run the controller's validation; raise on errors, log warnings."""
        self.command(d.CMD_VALIDATE, b"\x00")
        deadline = time.monotonic() + self.validate_timeout_s
        while True:
            result = d.Validation(self.read(d.CMD_VALIDATE)[0])
            if not result.busy:
                break
            if time.monotonic() > deadline:
                raise ProjectorError(f"projector {self.name}: validation still busy after "
                                     f"{self.validate_timeout_s * 1000:.0f} ms")
            time.sleep(0.01)
        if result.errors:
            self._validated = False
            raise ProjectorError(f"projector {self.name}: validation failed "
                                 f"(0x{result.value:02X}): {'; '.join(result.errors)}")
        for text in result.warnings:
            log.warning("projector %s: validation warning: %s", self.name, text)
        self._validated = True
        return result

    def status(self) -> d.Status:
        return d.Status(self.read(d.CMD_HW_STATUS)[0], self.read(d.CMD_SYS_STATUS)[0],
                        self.read(d.CMD_MAIN_STATUS)[0])

    def check(self) -> d.Status:
        """Read the status; raise a one-line error listing every fault."""
        status = self.status()
        if status.errors:
            raise ProjectorError(f"projector {self.name}: {'; '.join(status.errors)}")
        return status

    def exposure_period(self) -> tuple[int, int]:
        return struct.unpack("<II", self.read(d.CMD_EXPOSURE_PERIOD))

    # ---------------------------------------------------------------- the sequence
    def program(self, plan: d.SequencePlan, start: bool = True) -> None:
        """stop -> pattern mode -> flash source -> external trigger -> exposure/period
        -> image LUT -> pattern LUT -> LUT config -> validate -> start."""
        self.stop()
        self.set_display_mode(pattern=True)
        self.set_pattern_source(flash=True)
        self.set_trigger_mode(d.TRIGGER_MODE_EXTERNAL)
        self.set_exposure_period(plan.exposure_us, plan.period_us)
        self.write_image_lut(plan.image_lut)
        self.write_pattern_lut(plan.entries)
        self.set_lut_config(len(plan.entries), plan.repeat, len(plan.image_lut))
        self.validate()
        self.plan = plan
        if start:
            self.start()

    def load_sequence(self, patterns: Sequence[Pattern], exposure_us: int, period_us: int,
                      trigger: str = "external_positive", led: str = "white",
                      repeat: bool = True, first_image: int = 0, start: bool = True
                      ) -> d.SequencePlan:
        """Plan (:func:`.dlpc350.plan_sequence`) and program the product's sequence."""
        plan = d.plan_sequence(patterns, exposure_us, period_us, trigger=trigger, led=led,
                               repeat=repeat, first_image=first_image)
        self.program(plan, start=start)
        return plan


PROJECTOR_SCHEMA = Section({
    "kind": Key("str", "dlpc350", "dlpc350: a DLPC350 behind the serial bridge; sim: the "
                "simulated controller on a pty", choices=("dlpc350", "sim")),
    "port": Key("str", "/dev/packscan-projector", "serial device of the bridge (udev name)"),
    "baudrate": Key("int", 115200, "bridge UART speed (bit/s)",
                    choices=(57600, 115200, 230400, 460800, 921600)),
    "reply_timeout_ms": Key("int", 500, "deadline for each command's reply (ms)", lo=10, hi=5000),
    "validate_timeout_ms": Key("int", 2000, "deadline for the controller's validation (ms)",
                               lo=10, hi=10000),
    "exposure_us": Key("int", 8333, "pattern exposure (µs); at least 8333 for 8-bit phase "
                       "patterns, 235 for 1-bit", lo=235, hi=d.MAX_EXPOSURE_US),
    "period_us": Key("int", 10000, "pattern period (µs); >= exposure + 230 (black fill); "
                     "the trigger board's pulse spacing must not be shorter",
                     lo=235, hi=d.MAX_EXPOSURE_US),
    "trigger": Key("str", "external_positive", "which TRIG_IN_1 edge advances a pattern",
                   choices=("external_positive", "external_negative")),
    "led": Key("str", "white", "LEDs lit for every pattern", choices=tuple(d.LEDS)),
    "repeat": Key("bool", True, "repeat the LUT; the cycle restarts it before each part"),
    "first_image": Key("int", 0, "flash index of the first stored pattern image (the "
                       "product's images are programmed from there on)", lo=0, hi=255),
    "dmd_size": Key("list[int]", [912, 1140], "DMD image size [width, height] for the "
                    "flash images", lo=1, hi=4096, length=2),
}, doc="The DLPC350 pattern projector behind its serial bridge.", optional=True)
