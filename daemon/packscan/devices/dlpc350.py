"""The TI DLPC350 (LightCrafter 4500) command set as pure functions: no I/O.

Packet layout (the controller's USB HID payload, also what our serial bridge carries)::

    [flags][seq][len lo][len hi][cmd lo][cmd hi][data ...]      host -> controller
    [flags][seq][len lo][len hi][data ...]                      controller -> host

``flags``: bit 7 = read (1) / write (0), bit 6 = reply wanted, bit 5 (replies only) =
NACK (command unknown or refused), bits 2..0 = destination (0 = projector control).
``len`` counts the bytes after the length field: in a command the two command bytes
plus the data; in a reply the data only. Numbers inside ``data`` are little-endian.

Also here: the pattern-LUT entry word, the validation and status bits, the minimum
exposure per bit depth, and :func:`plan_sequence`, which maps the product's pattern
sequence (``packscan.capture.patterns`` objects) onto the projector's stored-pattern flash
images, image LUT and pattern LUT.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..capture.patterns import FlatPattern, GrayPattern, Pattern, PhasePattern, pattern_values
from ..errors import PackscanError

# ----------------------------------------------------------------------- commands
CMD_GET_VERSION = 0x0205
CMD_HW_STATUS = 0x1A0A
CMD_SYS_STATUS = 0x1A0B
CMD_MAIN_STATUS = 0x1A0C
CMD_VALIDATE = 0x1A1A
CMD_DISPLAY_MODE = 0x1A1B
CMD_PATTERN_SOURCE = 0x1A22
CMD_TRIGGER_MODE = 0x1A23
CMD_START_STOP = 0x1A24
CMD_EXPOSURE_PERIOD = 0x1A29
CMD_LUT_CONFIG = 0x1A31
CMD_MAILBOX_ADDRESS = 0x1A32
CMD_MAILBOX_CONTROL = 0x1A33
CMD_MAILBOX_DATA = 0x1A34

VARIABLE = -1  # data length decided by the mailbox contents


@dataclass(frozen=True)
class CommandSpec:
    name: str
    write_len: int | None  # None: read-only
    read_len: int | None   # None: write-only


COMMANDS: dict[int, CommandSpec] = {
    CMD_GET_VERSION: CommandSpec("version", None, 16),
    CMD_HW_STATUS: CommandSpec("hardware status", None, 1),
    CMD_SYS_STATUS: CommandSpec("system status", None, 1),
    CMD_MAIN_STATUS: CommandSpec("main status", None, 1),
    CMD_VALIDATE: CommandSpec("validate", 1, 1),
    CMD_DISPLAY_MODE: CommandSpec("display mode", 1, 1),
    CMD_PATTERN_SOURCE: CommandSpec("pattern source", 1, 1),
    CMD_TRIGGER_MODE: CommandSpec("trigger mode", 1, 1),
    CMD_START_STOP: CommandSpec("pattern start/stop", 1, 1),
    CMD_EXPOSURE_PERIOD: CommandSpec("exposure/period", 8, 8),
    CMD_LUT_CONFIG: CommandSpec("LUT config", 4, 4),
    CMD_MAILBOX_ADDRESS: CommandSpec("mailbox address", 1, 1),
    CMD_MAILBOX_CONTROL: CommandSpec("mailbox control", 1, 1),
    CMD_MAILBOX_DATA: CommandSpec("mailbox data", VARIABLE, VARIABLE),
}

FLAG_READ = 0x80
FLAG_REPLY = 0x40
FLAG_NACK = 0x20
MAX_PACKET = 512                     # the controller's HID message limit
MAX_DATA = MAX_PACKET - 6

DISPLAY_VIDEO, DISPLAY_PATTERN = 0, 1
SOURCE_VIDEO_PORT, SOURCE_FLASH = 0, 3
TRIGGER_MODE_VSYNC, TRIGGER_MODE_EXTERNAL = 0, 1
ACTION_STOP, ACTION_PAUSE, ACTION_START = 0, 1, 2
MAILBOX_CLOSED, MAILBOX_IMAGE, MAILBOX_PATTERN = 0, 1, 2

MAX_LUT_ENTRIES = 128
MAX_IMAGE_LUT_ENTRIES = 64
BLACK_FILL_US = 230                  # exposure must equal the period or be this much shorter
# Minimum exposure per bit depth (µs) from the DLPC350 programmer's guide pattern-rate
# table; see HARDWARE.md (not yet checked against a unit).
MIN_EXPOSURE_US = {1: 235, 2: 700, 3: 1570, 4: 1700, 5: 2000, 6: 2500, 7: 4500, 8: 8333}
MAX_EXPOSURE_US = 2_000_000
PHASE_BITS = (8,)  # grey levels of stored phase patterns (flash images are rendered for these)

TRIGGER_INTERNAL, TRIGGER_EXTERNAL_POSITIVE, TRIGGER_EXTERNAL_NEGATIVE, TRIGGER_CONTINUE = 0, 1, 2, 3
TRIGGER_TYPES = {"internal": 0, "external_positive": 1, "external_negative": 2}
LEDS = {"none": 0, "red": 1, "green": 2, "yellow": 3, "blue": 4, "magenta": 5, "cyan": 6,
        "white": 7}


class ProtocolError(PackscanError):
    """A malformed or refused DLPC350 packet; the message is one line."""


def command_name(cmd: int) -> str:
    spec = COMMANDS.get(cmd)
    return f"0x{cmd:04X} ({spec.name})" if spec else f"0x{cmd:04X} (unknown)"


# ------------------------------------------------------------------------ packets
def encode_command(cmd: int, data: bytes = b"", seq: int = 0, read: bool = False,
                   reply: bool = True) -> bytes:
    """One command packet (layout in the module docstring)."""
    if not 0 <= cmd <= 0xFFFF:
        raise ProtocolError(f"DLPC350 command {cmd!r}: not a 16-bit code")
    if len(data) > MAX_DATA:
        raise ProtocolError(f"DLPC350 command {command_name(cmd)}: {len(data)} data bytes "
                            f"exceed {MAX_DATA}")
    flags = (FLAG_READ if read else 0) | (FLAG_REPLY if reply else 0)
    return struct.pack("<BBHH", flags, seq & 0xFF, 2 + len(data), cmd) + bytes(data)


@dataclass(frozen=True)
class Command:
    flags: int
    seq: int
    cmd: int
    data: bytes

    @property
    def read(self) -> bool:
        return bool(self.flags & FLAG_READ)

    @property
    def reply_wanted(self) -> bool:
        return bool(self.flags & FLAG_REPLY)


def decode_command(packet: bytes) -> Command:
    """Parse a command packet; a short packet or a length that disagrees raises."""
    if len(packet) < 6:
        raise ProtocolError(f"DLPC350 command packet: {len(packet)} bytes, needs at least 6")
    flags, seq, length, cmd = struct.unpack_from("<BBHH", packet)
    if length != len(packet) - 4:
        raise ProtocolError(f"DLPC350 command packet: length field {length} but "
                            f"{len(packet) - 4} bytes follow it")
    return Command(flags, seq, cmd, bytes(packet[6:]))


def encode_reply(request: Command, data: bytes = b"", nack: bool = False) -> bytes:
    """The controller's reply to ``request``: its flags (plus NACK), seq, data."""
    flags = (request.flags & (FLAG_READ | FLAG_REPLY | 0x07)) | (FLAG_NACK if nack else 0)
    return struct.pack("<BBH", flags, request.seq, len(data)) + bytes(data)


@dataclass(frozen=True)
class Reply:
    flags: int
    seq: int
    data: bytes

    @property
    def nack(self) -> bool:
        return bool(self.flags & FLAG_NACK)


def decode_reply(packet: bytes, cmd: int, seq: int, read: bool,
                 expected_len: int | None = None) -> Reply:
    """Parse and check a reply to command ``cmd`` sent with sequence byte ``seq``.

    Raises :class:`ProtocolError` (one line naming the command) on a short packet, a
    length that disagrees, a foreign sequence byte, a read/write mismatch, a NACK or
    (``expected_len``) a data length other than the command's.
    """
    name = command_name(cmd)
    if len(packet) < 4:
        raise ProtocolError(f"DLPC350 reply to {name}: {len(packet)} bytes, needs at least 4")
    flags, rseq, length = struct.unpack_from("<BBH", packet)
    if length != len(packet) - 4:
        raise ProtocolError(f"DLPC350 reply to {name}: length field {length} but "
                            f"{len(packet) - 4} data bytes")
    if rseq != (seq & 0xFF):
        raise ProtocolError(f"DLPC350 reply to {name}: sequence byte {rseq} answers another "
                            f"command (sent {seq & 0xFF})")
    if bool(flags & FLAG_READ) != read:
        raise ProtocolError(f"DLPC350 reply to {name}: read flag {bool(flags & FLAG_READ)} "
                            f"does not match the request")
    if flags & FLAG_NACK:
        raise ProtocolError(f"DLPC350 refused {name} (NACK)")
    if expected_len is not None and length != expected_len:
        raise ProtocolError(f"DLPC350 reply to {name}: {length} data bytes, expected "
                            f"{expected_len}")
    return Reply(flags, rseq, bytes(packet[4:]))


# ---------------------------------------------------------------- pattern LUT word
@dataclass(frozen=True)
class LutEntry:
    """One pattern-LUT entry (24-bit word, sent as 3 little-endian bytes).

    bits 1..0 trigger type (0 internal, 1 external positive, 2 external negative,
    3 continue), 7..2 pattern number within the 24-bit image, 11..8 bit depth (1..8),
    14..12 LEDs (b0 red, b1 green, b2 blue), 16 invert, 17 insert black after the
    exposure, 18 buffer swap (advance to the next image of the image LUT),
    19 keep TRIG_OUT_1 high from the previous pattern.
    """

    trigger: int
    number: int
    bit_depth: int
    led: int = LEDS["white"]
    invert: bool = False
    insert_black: bool = True
    buffer_swap: bool = False
    trig_out_prev: bool = False

    def word(self) -> int:
        if not 0 <= self.trigger <= 3 or not 0 <= self.number <= 0x3F \
                or not 1 <= self.bit_depth <= 8 or not 0 <= self.led <= 7:
            raise ProtocolError(f"DLPC350 LUT entry {self}: a field is out of range")
        return (self.trigger | self.number << 2 | self.bit_depth << 8 | self.led << 12
                | self.invert << 16 | self.insert_black << 17 | self.buffer_swap << 18
                | self.trig_out_prev << 19)

    def to_bytes(self) -> bytes:
        return self.word().to_bytes(3, "little")

    @classmethod
    def from_word(cls, word: int) -> "LutEntry":
        return cls(trigger=word & 3, number=(word >> 2) & 0x3F, bit_depth=(word >> 8) & 0xF,
                   led=(word >> 12) & 7, invert=bool(word >> 16 & 1),
                   insert_black=bool(word >> 17 & 1), buffer_swap=bool(word >> 18 & 1),
                   trig_out_prev=bool(word >> 19 & 1))


def patterns_per_image(bit_depth: int) -> int:
    """How many patterns of ``bit_depth`` one 24-bit flash image holds (24 // depth,
    but 5- and 6-bit patterns use 4 slots and 7-bit 3, as in the guide's table)."""
    return {1: 24, 2: 12, 3: 8, 4: 6, 5: 4, 6: 4, 7: 3, 8: 3}[bit_depth]


def encode_lut_config(n_entries: int, repeat: bool, n_trig_out2: int, n_images: int) -> bytes:
    """0x1A31 data: entries-1, repeat, patterns per TRIG_OUT_2 - 1, images-1."""
    for name, value, hi in (("entries", n_entries, MAX_LUT_ENTRIES), ("patterns per trigger out 2",
                            n_trig_out2, 256), ("images", n_images, MAX_IMAGE_LUT_ENTRIES)):
        if not 1 <= value <= hi:
            raise ProtocolError(f"DLPC350 LUT config: {name} {value} out of 1..{hi}")
    return bytes([n_entries - 1, int(bool(repeat)), n_trig_out2 - 1, n_images - 1])


def encode_exposure_period(exposure_us: int, period_us: int) -> bytes:
    return struct.pack("<II", exposure_us, period_us)


# ---------------------------------------------------------------- validation/status
VALIDATION_BUSY = 0x80
VALIDATION_BITS = {
    0: (True, "exposure or frame period settings are invalid"),
    1: (True, "pattern numbers in the LUT are invalid"),
    2: (False, "continuous TRIG_OUT_1 request or overlapping black sectors"),
    3: (True, "no black post vector before an externally triggered pattern"),
    4: (True, "frame period and exposure differ by less than 230 µs"),
}


@dataclass(frozen=True)
class Validation:
    """The 0x1A1A read-back: ``errors`` refuse a start, ``warnings`` do not."""

    value: int

    @property
    def busy(self) -> bool:
        return bool(self.value & VALIDATION_BUSY)

    @property
    def errors(self) -> list[str]:
        return [text for bit, (fatal, text) in VALIDATION_BITS.items()
                if fatal and self.value >> bit & 1]

    @property
    def warnings(self) -> list[str]:
        return [text for bit, (fatal, text) in VALIDATION_BITS.items()
                if not fatal and self.value >> bit & 1]


@dataclass(frozen=True)
class Status:
    """0x1A0A hardware, 0x1A0B system and 0x1A0C main status bytes."""

    hardware: int
    system: int
    main: int

    @property
    def sequencer_running(self) -> bool:
        return bool(self.main & 0x02)

    @property
    def dmd_parked(self) -> bool:
        return bool(self.main & 0x01)

    @property
    def errors(self) -> list[str]:
        out = []
        if not self.hardware & 0x01:
            out.append("controller initialisation failed")
        for bit, text in ((2, "DMD reset waveform controller (DRC) error"),
                          (3, "forced buffer swap error"), (6, "sequencer abort"),
                          (7, "sequencer error")):
            if self.hardware >> bit & 1:
                out.append(text)
        if not self.system & 0x01:
            out.append("internal memory test failed")
        if self.dmd_parked:
            out.append("DMD parked")
        return out


# ------------------------------------------------------------ pattern -> flash map
@dataclass(frozen=True)
class FlashImage:
    """One 24-bit stored image: ``slots[n]`` is the pattern shown by pattern number
    ``n`` at ``bit_depth`` (8-bit: 0 = green, 1 = red, 2 = blue channel; 1-bit: bit
    planes G0..G7, R0..R7, B0..B7)."""

    bit_depth: int
    slots: tuple[Pattern, ...]


@dataclass(frozen=True)
class SequencePlan:
    """What :func:`plan_sequence` decided: ``images`` are the flash contents (index
    ``first_image + i``), ``image_lut`` the flash image order the LUT swaps through,
    ``entries[i]`` the LUT entry that projects ``patterns[i]``."""

    patterns: tuple[Pattern, ...]
    images: tuple[FlashImage, ...]
    image_lut: tuple[int, ...]
    entries: tuple[LutEntry, ...]
    exposure_us: int
    period_us: int
    repeat: bool = True
    first_image: int = 0
    notes: tuple[str, ...] = field(default_factory=tuple)


def _stored_form(pattern: Pattern, phase_bits: int) -> tuple[Pattern, int, bool]:
    """(pattern to store, bit depth, invert bit): inverted Gray images and black reuse
    the plane of their positive counterpart with the LUT's invert bit."""
    if isinstance(pattern, PhasePattern):
        return pattern, phase_bits, False
    if isinstance(pattern, GrayPattern):
        if pattern.inverted:
            return GrayPattern(pattern.axis, pattern.bits, pattern.bit, pattern.width, False), 1, True
        return pattern, 1, False
    if pattern.kind == "black":
        return FlatPattern("white"), 1, True
    return FlatPattern("white"), 1, False


def plan_sequence(patterns: Sequence[Pattern], exposure_us: int, period_us: int,
                  trigger: str = "external_positive", led: str = "white", repeat: bool = True,
                  phase_bits: int = 8, first_image: int = 0) -> SequencePlan:
    """Map the product's pattern sequence onto DLPC350 stored patterns.

    Phase patterns are ``phase_bits``-bit grey images (3 per flash image, one per
    colour channel); Gray-code and flat patterns are 1-bit planes (24 per image).
    Each distinct stored pattern is kept once; an inverted Gray image or black uses
    the positive plane with the invert bit. Consecutive sequence entries in another
    image carry the buffer-swap bit and append that image to the image LUT, so the
    LUT plays the sequence in its own order. Every entry waits for the trigger type
    ``trigger`` (one pulse from the trigger board per pattern) and inserts black
    after its exposure. Raises :class:`PackscanError` when the sequence does not fit
    (128 LUT entries, 64 image-LUT entries) or the exposure violates the controller's
    timing rules.
    """
    if not patterns:
        raise PackscanError("projector: the pattern sequence is empty")
    if len(patterns) > MAX_LUT_ENTRIES:
        raise PackscanError(f"projector: {len(patterns)} patterns exceed the DLPC350 LUT "
                            f"({MAX_LUT_ENTRIES} entries)")
    if phase_bits not in PHASE_BITS:
        raise PackscanError(f"projector: phase_bits {phase_bits} is not one of {PHASE_BITS}")
    if trigger not in TRIGGER_TYPES:
        raise PackscanError(f"projector: trigger {trigger!r} is not one of {', '.join(TRIGGER_TYPES)}")
    if led not in LEDS:
        raise PackscanError(f"projector: led {led!r} is not one of {', '.join(LEDS)}")
    stored = [_stored_form(p, phase_bits) for p in patterns]
    depths = {depth for _, depth, _ in stored}
    check_timing(exposure_us, period_us, depths, insert_black=True)

    slot_of: dict[tuple[Pattern, int], tuple[int, int]] = {}
    images: list[list] = []  # [bit_depth, [patterns]]
    for content, depth, _ in stored:
        if (content, depth) in slot_of:
            continue
        current = next((i for i in range(len(images) - 1, -1, -1) if images[i][0] == depth
                        and len(images[i][1]) < patterns_per_image(depth)), None)
        if current is None:
            images.append([depth, []])
            current = len(images) - 1
        slot_of[(content, depth)] = (current, len(images[current][1]))
        images[current][1].append(content)
    if first_image + len(images) > 256:
        raise PackscanError(f"projector: images {first_image}..{first_image + len(images) - 1} "
                            f"exceed the flash image index range 0..255")

    entries, image_lut, shown = [], [], None
    for content, depth, invert in stored:
        image, number = slot_of[(content, depth)]
        swap = image != shown
        if swap:
            image_lut.append(first_image + image)
            shown = image
        entries.append(LutEntry(TRIGGER_TYPES[trigger], number, depth, LEDS[led], invert,
                                True, swap))
    if len(image_lut) > MAX_IMAGE_LUT_ENTRIES:
        raise PackscanError(f"projector: the sequence swaps images {len(image_lut)} times, "
                            f"the image LUT holds {MAX_IMAGE_LUT_ENTRIES}")
    return SequencePlan(tuple(patterns), tuple(FlashImage(d, tuple(s)) for d, s in images),
                        tuple(image_lut), tuple(entries), int(exposure_us), int(period_us),
                        bool(repeat), int(first_image))


def check_timing(exposure_us: int, period_us: int, depths: set[int], insert_black: bool) -> None:
    """The controller's exposure rules, as one-line errors (what validation bits 0/4 say)."""
    if not 1 <= exposure_us <= MAX_EXPOSURE_US or not 1 <= period_us <= MAX_EXPOSURE_US:
        raise PackscanError(f"projector: exposure {exposure_us} µs and period {period_us} µs "
                            f"must be in 1..{MAX_EXPOSURE_US}")
    need = max(MIN_EXPOSURE_US[d] for d in depths)
    if exposure_us < need:
        raise PackscanError(f"projector: exposure {exposure_us} µs is below the {need} µs "
                            f"minimum for {max(depths)}-bit patterns")
    if exposure_us > period_us:
        raise PackscanError(f"projector: exposure {exposure_us} µs exceeds the period "
                            f"{period_us} µs")
    if (insert_black or exposure_us != period_us) and period_us - exposure_us < BLACK_FILL_US:
        raise PackscanError(f"projector: period {period_us} µs must exceed the exposure "
                            f"{exposure_us} µs by at least {BLACK_FILL_US} µs")


def render_flash_image(image: FlashImage, size: tuple[int, int]) -> np.ndarray:
    """The 24-bit RGB image (H, W, 3) uint8 to program into flash for ``image``.

    8-bit slots fill whole channels (slot 0 green, 1 red, 2 blue) with round(value·255);
    1-bit slot n sets bit n % 8 of channel G, R, B (n // 8) where the pattern is bright
    (value >= 0.5). ``size`` is (width, height) of the DMD image, e.g. (912, 1140).
    """
    width, height = size
    rgb = np.zeros((height, width, 3), dtype=np.uint8)
    channel_of = (1, 0, 2)  # slot group -> RGB array channel (G, R, B order)
    for n, pattern in enumerate(image.slots):
        values = _values(pattern, size)
        if image.bit_depth == 1:
            rgb[..., channel_of[n // 8]] |= (values >= 0.5).astype(np.uint8) << (n % 8)
        else:
            rgb[..., channel_of[n]] = np.round(values * 255.0).astype(np.uint8)
    return rgb


def _values(pattern: Pattern, size: tuple[int, int]) -> np.ndarray:
    width, height = size
    if isinstance(pattern, FlatPattern):
        return pattern_values(pattern, np.zeros((height, width)))
    axis_len = width if pattern.axis == "u" else height
    line = pattern_values(pattern, np.arange(axis_len, dtype=np.float64))
    return np.broadcast_to(line[None, :] if pattern.axis == "u" else line[:, None], (height, width))
