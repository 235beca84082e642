"""A simulated DLPC350 behind our bridge framing, on a pty.

:class:`SimDLPC350` is the controller model: it keeps the pattern-sequence state the
real controller keeps (display mode, source, trigger mode, exposure/period, mailboxes,
image and pattern LUTs, LUT config, validation result, run state) and refuses what a
real DLPC350 refuses: an unknown command, a data length other than the command's, a
write to a read-only register, configuration while the sequence runs, a mailbox write
out of range, a start without a passed validation. Validation sets the documented bits
(bad exposure/period, bad pattern numbers, missing black before a triggered pattern,
period - exposure < 230 µs). :meth:`SimDLPC350.trigger` advances the sequence by one
trigger pulse and says which stored pattern is displayed (the simulated camera renders
it). :class:`SimProjectorBridge` serves the controller on a pty with our framing and
answers as the bridge firmware does (HELLO -> INFO, BRIDGE_ERROR 7 for a command with no
I2C form). The firmware's posix build runs a C port of this controller behind the real
bridge code (``firmware/board/posix/sim_dlpc350.c``, :mod:`.projector_posix`); the two
are kept in step by running the driver's tests against both.
"""
from __future__ import annotations

import os
import select
import struct
import threading
import tty
from dataclasses import dataclass

from ..capture.patterns import FlatPattern, GrayPattern, Pattern, PhasePattern
from . import dlpc350 as d
from .projector_link import (
    HOST_TYPES,
    TYPE_BRIDGE_ERROR,
    TYPE_COMMAND,
    TYPE_FORWARDED,
    TYPE_HELLO,
    TYPE_INFO,
    TYPE_REPLY,
    FrameDecoder,
    FrameFault,
    encode_frame,
    encode_info,
)

TWIN_BOARD_ID = 3  # projector_link.BRIDGE_BOARDS: "python twin"
_CONFIG_COMMANDS = {d.CMD_DISPLAY_MODE, d.CMD_PATTERN_SOURCE, d.CMD_TRIGGER_MODE,
                    d.CMD_EXPOSURE_PERIOD, d.CMD_LUT_CONFIG, d.CMD_MAILBOX_CONTROL,
                    d.CMD_MAILBOX_ADDRESS, d.CMD_MAILBOX_DATA}


@dataclass(frozen=True)
class DisplayedPattern:
    """What one trigger pulse put on the DMD: LUT position, flash image, stored
    pattern and the invert bit; :attr:`pattern` is the equivalent product pattern."""

    lut_index: int
    image: int
    stored: Pattern
    inverted: bool

    @property
    def pattern(self) -> Pattern:
        if not self.inverted:
            return self.stored
        p = self.stored
        if isinstance(p, GrayPattern):
            return GrayPattern(p.axis, p.bits, p.bit, p.width, not p.inverted)
        if isinstance(p, FlatPattern):
            return FlatPattern("black" if p.kind == "white" else "white")
        if isinstance(p, PhasePattern) and p.steps % 2 == 0:
            return PhasePattern(p.axis, p.period, p.steps, (p.shift + p.steps // 2) % p.steps)
        raise ValueError(f"inverted {p} has no product pattern")


class SimDLPC350:
    """The controller model. ``flash`` maps flash image index -> stored image (what a
    technician programmed, e.g. from :func:`flash_from_plan`)."""

    def __init__(self, flash: dict[int, d.FlashImage]):
        self.flash = dict(flash)
        self.lock = threading.Lock()
        self.display_mode = d.DISPLAY_VIDEO
        self.source = d.SOURCE_VIDEO_PORT
        self.trigger_mode = d.TRIGGER_MODE_VSYNC
        self.exposure_us, self.period_us = 0, 0
        self.mailbox = d.MAILBOX_CLOSED
        self.mailbox_address = 0
        self.pattern_lut: list[int] = [0] * d.MAX_LUT_ENTRIES
        self.pattern_written = 0
        self.image_lut: list[int] = [0] * d.MAX_IMAGE_LUT_ENTRIES
        self.image_written = 0
        self.lut_config = bytes(4)
        self.validation = 0x1F  # nothing validated yet: every error bit set
        self.validation_polls = 0
        self.validated_ok = False
        self.action = d.ACTION_STOP
        self.position = 0
        self.image_pointer = -1
        self.hardware_status = 0x01
        self.refusals: list[str] = []  # what was NACKed, for tests and logs
        self.triggers_ignored = 0

    # --------------------------------------------------------------- state view
    @property
    def running(self) -> bool:
        return self.action == d.ACTION_START

    @property
    def n_entries(self) -> int:
        return self.lut_config[0] + 1

    @property
    def repeat(self) -> bool:
        return bool(self.lut_config[1])

    def entries(self) -> list[d.LutEntry]:
        return [d.LutEntry.from_word(w) for w in self.pattern_lut[:self.n_entries]]

    # ------------------------------------------------------------------ packets
    def handle(self, packet: bytes) -> bytes | None:
        """One command packet in; the reply packet out (None when none was wanted)."""
        try:
            request = d.decode_command(packet)
        except d.ProtocolError as err:
            self.refusals.append(str(err))
            if len(packet) >= 2:
                fake = d.Command(packet[0], packet[1], 0, b"")
                return d.encode_reply(fake, nack=True) if packet[0] & d.FLAG_REPLY else None
            return None
        with self.lock:
            reason, data = self._execute(request)
        if reason:
            self.refusals.append(f"{d.command_name(request.cmd)}: {reason}")
        if not request.reply_wanted:
            return None
        return d.encode_reply(request, data, nack=reason is not None)

    def _execute(self, req: d.Command) -> tuple[str | None, bytes]:
        spec = d.COMMANDS.get(req.cmd)
        if spec is None:
            return "unknown command", b""
        if req.read:
            return self._read(req, spec)
        if spec.write_len is None:
            return "read-only", b""
        if spec.write_len != d.VARIABLE and len(req.data) != spec.write_len:
            return f"needs {spec.write_len} data bytes, got {len(req.data)}", b""
        if req.cmd in _CONFIG_COMMANDS and self.running:
            return "stop the pattern sequence first", b""
        return self._write(req), b""

    def _read(self, req: d.Command, spec: d.CommandSpec) -> tuple[str | None, bytes]:
        if spec.read_len is None or req.data:
            return "not readable this way", b""
        values = {
            d.CMD_GET_VERSION: struct.pack("<IIII", 0x03000000, 0x03000000, 0, 0),
            d.CMD_HW_STATUS: bytes([self.hardware_status]),
            d.CMD_SYS_STATUS: b"\x01",
            d.CMD_MAIN_STATUS: bytes([0x02 if self.running else 0x00]),
            d.CMD_DISPLAY_MODE: bytes([self.display_mode]),
            d.CMD_PATTERN_SOURCE: bytes([self.source]),
            d.CMD_TRIGGER_MODE: bytes([self.trigger_mode]),
            d.CMD_START_STOP: bytes([self.action]),
            d.CMD_EXPOSURE_PERIOD: d.encode_exposure_period(self.exposure_us, self.period_us),
            d.CMD_LUT_CONFIG: self.lut_config,
            d.CMD_MAILBOX_ADDRESS: bytes([self.mailbox_address]),
            d.CMD_MAILBOX_CONTROL: bytes([self.mailbox]),
        }
        if req.cmd == d.CMD_VALIDATE:
            self.validation_polls += 1  # the first poll after a validate reports busy
            busy = d.VALIDATION_BUSY if self.validation_polls == 1 else 0
            return None, bytes([self.validation | busy])
        if req.cmd == d.CMD_MAILBOX_DATA:
            if self.mailbox == d.MAILBOX_PATTERN:
                words = self.pattern_lut[self.mailbox_address:self.pattern_written]
                return None, b"".join(w.to_bytes(3, "little") for w in words)
            if self.mailbox == d.MAILBOX_IMAGE:
                return None, bytes(self.image_lut[self.mailbox_address:self.image_written])
            return "no mailbox open", b""
        return None, values[req.cmd]

    def _write(self, req: d.Command) -> str | None:
        cmd, data = req.cmd, req.data
        value = data[0] if data else 0
        if cmd == d.CMD_START_STOP:
            return self._start_stop(value)
        if cmd == d.CMD_VALIDATE:
            self.validation = self._validate()
            self.validation_polls = 0
            self.validated_ok = not d.Validation(self.validation).errors
            return None
        self.validated_ok = False
        if cmd == d.CMD_DISPLAY_MODE:
            if value not in (d.DISPLAY_VIDEO, d.DISPLAY_PATTERN):
                return f"display mode {value} not 0 or 1"
            self.display_mode = value
        elif cmd == d.CMD_PATTERN_SOURCE:
            if value not in (d.SOURCE_VIDEO_PORT, d.SOURCE_FLASH):
                return f"pattern source {value} not 0 or 3"
            self.source = value
        elif cmd == d.CMD_TRIGGER_MODE:
            if value > 4:
                return f"trigger mode {value} not 0..4"
            self.trigger_mode = value
        elif cmd == d.CMD_EXPOSURE_PERIOD:
            self.exposure_us, self.period_us = struct.unpack("<II", data)
        elif cmd == d.CMD_LUT_CONFIG:
            self.lut_config = bytes(data)
        elif cmd == d.CMD_MAILBOX_CONTROL:
            if value > 3:
                return f"mailbox {value} not 0..3"
            self.mailbox, self.mailbox_address = value, 0
        elif cmd == d.CMD_MAILBOX_ADDRESS:
            if value >= d.MAX_LUT_ENTRIES:
                return f"mailbox address {value} beyond 0..{d.MAX_LUT_ENTRIES - 1}"
            self.mailbox_address = value
        elif cmd == d.CMD_MAILBOX_DATA:
            return self._mailbox_data(data)
        return None

    def _mailbox_data(self, data: bytes) -> str | None:
        if self.mailbox == d.MAILBOX_PATTERN:
            if not data or len(data) % 3:
                return f"pattern LUT data of {len(data)} bytes is not whole 3-byte entries"
            count = len(data) // 3
            if self.mailbox_address + count > d.MAX_LUT_ENTRIES:
                return f"pattern LUT entries {self.mailbox_address}..{self.mailbox_address + count - 1} " \
                       f"beyond {d.MAX_LUT_ENTRIES}"
            for i in range(count):
                self.pattern_lut[self.mailbox_address + i] = int.from_bytes(data[3 * i:3 * i + 3], "little")
            self.mailbox_address += count
            self.pattern_written = max(self.pattern_written, self.mailbox_address)
            return None
        if self.mailbox == d.MAILBOX_IMAGE:
            if not data or self.mailbox_address + len(data) > d.MAX_IMAGE_LUT_ENTRIES:
                return f"image LUT of {len(data)} entries at {self.mailbox_address} beyond " \
                       f"{d.MAX_IMAGE_LUT_ENTRIES}"
            self.image_lut[self.mailbox_address:self.mailbox_address + len(data)] = list(data)
            self.mailbox_address += len(data)
            self.image_written = max(self.image_written, self.mailbox_address)
            return None
        return "no mailbox open"

    def _start_stop(self, value: int) -> str | None:
        if value not in (d.ACTION_STOP, d.ACTION_PAUSE, d.ACTION_START):
            return f"action {value} not 0, 1 or 2"
        if value == d.ACTION_START:
            if self.display_mode != d.DISPLAY_PATTERN:
                return "not in pattern display mode"
            if not self.validated_ok:
                self.hardware_status |= 0x80  # sequencer error
                return "the sequence has not passed validation"
            if self.action == d.ACTION_STOP:
                self.position, self.image_pointer = 0, -1
        elif value == d.ACTION_STOP:
            self.position, self.image_pointer = 0, -1
        self.action = value
        return None

    def _validate(self) -> int:
        """The validation bits for the current configuration."""
        bits = 0
        entries = self.entries()
        depths = {e.bit_depth for e in entries}
        if (self.exposure_us == 0 or self.exposure_us > self.period_us
                or any(not 1 <= dep <= 8 for dep in depths)
                or self.exposure_us < max(d.MIN_EXPOSURE_US.get(dep, 0) for dep in depths)):
            bits |= 1 << 0
        swaps = sum(e.buffer_swap for e in entries)
        if (self.n_entries > self.pattern_written
                or any(not 1 <= e.bit_depth <= 8 or e.number >= d.patterns_per_image(e.bit_depth)
                       for e in entries)):
            bits |= 1 << 1
        elif self.source == d.SOURCE_FLASH:
            n_images = self.lut_config[3] + 1
            images = self.image_lut[:n_images]
            if (not entries[0].buffer_swap or swaps > n_images or n_images > self.image_written
                    or any(self._slot(img, e) is None for img, e in self._walk(entries, images))):
                bits |= 1 << 1
        for i, entry in enumerate(entries):
            before = entries[i - 1]
            if entry.trigger in (d.TRIGGER_EXTERNAL_POSITIVE, d.TRIGGER_EXTERNAL_NEGATIVE) \
                    and not before.insert_black:
                bits |= 1 << 3
        black = any(e.insert_black for e in entries)
        if (black or self.exposure_us != self.period_us) \
                and self.period_us - self.exposure_us < d.BLACK_FILL_US:
            bits |= 1 << 4
        return bits

    def _walk(self, entries: list[d.LutEntry], images: list[int]):
        pointer = -1
        for entry in entries:
            if entry.buffer_swap:
                pointer = (pointer + 1) % len(images)
            yield images[pointer], entry

    def _slot(self, image: int, entry: d.LutEntry) -> Pattern | None:
        stored = self.flash.get(image)
        if stored is None or stored.bit_depth != entry.bit_depth or entry.number >= len(stored.slots):
            return None
        return stored.slots[entry.number]

    # ----------------------------------------------------------------- triggers
    def trigger(self) -> DisplayedPattern | None:
        """One TRIG_IN_1 pulse: the next LUT entry is displayed (None when the
        sequence is not running or has ended)."""
        with self.lock:
            if not self.running or self.trigger_mode != d.TRIGGER_MODE_EXTERNAL:
                self.triggers_ignored += 1
                return None
            entries = self.entries()
            n_images = self.lut_config[3] + 1
            entry = entries[self.position]
            if entry.buffer_swap:
                self.image_pointer = (self.image_pointer + 1) % n_images
            image = self.image_lut[self.image_pointer]
            shown = DisplayedPattern(self.position, image, self._slot(image, entry), entry.invert)
            self.position += 1
            if self.position >= self.n_entries:
                self.position, self.image_pointer = 0, -1
                if not self.repeat:
                    self.action = d.ACTION_STOP
            return shown


def flash_from_plan(plan: d.SequencePlan) -> dict[int, d.FlashImage]:
    """The flash contents a technician programs for ``plan`` (index -> image)."""
    return {plan.first_image + i: image for i, image in enumerate(plan.images)}


class SimProjectorBridge:
    """Serves a :class:`SimDLPC350` with our bridge framing on a pty (a thread).

    ``path`` is the pty's slave device: open it with the driver like a serial port.
    Bad frames get a bridge error frame, as the real bridge answers them.
    """

    def __init__(self, controller: SimDLPC350):
        self.controller = controller
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.path = os.ttyname(self.slave)
        self._stop_r, self._stop_w = os.pipe()
        self._thread = threading.Thread(target=self._serve, name="sim-projector", daemon=True)
        self.frames_in = 0
        self._closed = False

    def start(self) -> "SimProjectorBridge":
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop serving and close the pty (the driver then sees a vanished port)."""
        if self._closed:
            return
        self._closed = True
        os.write(self._stop_w, b"x")
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        for fd in (self.master, self.slave, self._stop_r, self._stop_w):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()

    def power_cycle(self) -> None:
        """The controller loses power and comes back: every setting gone, flash kept."""
        self.controller = SimDLPC350(self.controller.flash)

    def _serve(self) -> None:
        decoder = FrameDecoder(HOST_TYPES)
        while True:
            ready, _, _ = select.select([self.master, self._stop_r], [], [])
            if self._stop_r in ready:
                return
            try:
                chunk = os.read(self.master, 4096)
            except OSError:
                return
            for item in decoder.feed(chunk):
                self._answer(item)

    def _answer(self, item) -> None:
        if isinstance(item, FrameFault):
            code = 2 if "length" in item.text else 3 if "type" in item.text else 1
            out = encode_frame(TYPE_BRIDGE_ERROR, bytes([code]))
        elif item.type == TYPE_HELLO:
            out = encode_frame(TYPE_INFO, encode_info(TWIN_BOARD_ID))
        else:
            self.frames_in += 1
            assert item.type == TYPE_COMMAND
            code = _bridge_refusal(item.payload)
            if code:
                out = encode_frame(TYPE_BRIDGE_ERROR, bytes([code]))
            else:
                reply = self.controller.handle(item.payload)
                out = encode_frame(TYPE_FORWARDED) if reply is None else encode_frame(TYPE_REPLY, reply)
        os.write(self.master, out)


def _bridge_refusal(packet: bytes) -> int:
    """The bridge error the firmware gives ``packet`` before the controller sees it (0:
    none): 6 for a malformed packet, 7 for a command it has no I2C form of."""
    if len(packet) < 6 or struct.unpack_from("<H", packet, 2)[0] != len(packet) - 4:
        return 6
    spec = d.COMMANDS.get(struct.unpack_from("<H", packet, 4)[0])
    if spec is None:
        return 7
    if packet[0] & d.FLAG_READ:
        return 7 if spec.read_len in (None, d.VARIABLE) else 0
    return 7 if spec.write_len is None else 0


def serve_plan(plan: d.SequencePlan) -> SimProjectorBridge:
    """A started simulated projector whose flash holds ``plan``'s images."""
    return SimProjectorBridge(SimDLPC350(flash_from_plan(plan))).start()


__all__ = ["DisplayedPattern", "SimDLPC350", "SimProjectorBridge", "flash_from_plan",
           "serve_plan"]
