"""Our serial framing to the projector bridge (see PROJECTOR_LINK.md): pure encoder and
incremental decoder, plus :class:`SerialLink`, one request/answer transaction at a time,
which checks the bridge's link version (HELLO -> INFO) whenever it opens the port.

Frame: ``A5 5A | type u8 | length u16 LE | payload (length bytes) | CRC-16 u16 LE``;
the CRC (CCITT-FALSE: poly 0x1021, init 0xFFFF) covers type, length and payload.
"""
from __future__ import annotations

import struct
import time
from dataclasses import dataclass

from ..errors import PackscanError
from .trigger_protocol import crc16  # the same CRC-16/CCITT-FALSE as the trigger board

SYNC = b"\xA5\x5A"
HEADER = 5                      # sync (2) + type (1) + length (2)
MAX_PAYLOAD = 512               # one DLPC350 packet at most
TYPE_COMMAND = 0x01             # host -> bridge: forward this DLPC350 command packet
TYPE_HELLO = 0x02               # host -> bridge: empty; the bridge answers INFO
TYPE_FORWARDED = 0x80           # bridge -> host: forwarded, the packet wanted no reply
TYPE_REPLY = 0x81               # bridge -> host: the controller's reply packet
TYPE_INFO = 0x82                # bridge -> host: link version, firmware, board, I2C bus
TYPE_BRIDGE_ERROR = 0x8F        # bridge -> host: one byte, BRIDGE_ERRORS
HOST_TYPES = (TYPE_COMMAND, TYPE_HELLO)
BRIDGE_TYPES = (TYPE_FORWARDED, TYPE_REPLY, TYPE_INFO, TYPE_BRIDGE_ERROR)
BRIDGE_ERRORS = {
    1: "frame CRC mismatch at the bridge",
    2: "frame length out of range at the bridge",
    3: "unknown frame type at the bridge",
    4: "controller did not answer the bridge",
    5: "controller bus (USB/I2C) error",
    6: "malformed controller packet",
    7: "command not supported by the bridge",
}
LINK_VERSION = 1                # what this daemon speaks; INFO must say the same
INFO_FORMAT = "<BBBBBBHI"       # version, fw major/minor/patch, board, I2C address, kHz, build
BRIDGE_BOARDS = {1: "stm32f4", 2: "posix", 3: "python twin"}


class LinkError(PackscanError):
    """A framing fault or timeout on the projector link (one line)."""


@dataclass(frozen=True)
class BridgeInfo:
    """A bridge's INFO answer: what it speaks and where its controller hangs."""

    link_version: int
    firmware: str               # "major.minor.patch"
    board: str                  # BRIDGE_BOARDS name, or "board N"
    i2c_address: int            # the controller's 7-bit address
    i2c_khz: int
    build_id: int

    @classmethod
    def decode(cls, payload: bytes) -> "BridgeInfo":
        if len(payload) != struct.calcsize(INFO_FORMAT):
            raise LinkError(f"INFO of {len(payload)} bytes, expected "
                            f"{struct.calcsize(INFO_FORMAT)}")
        version, major, minor, patch, board, address, khz, build = struct.unpack(
            INFO_FORMAT, payload)
        return cls(version, f"{major}.{minor}.{patch}", BRIDGE_BOARDS.get(board, f"board {board}"),
                   address, khz, build)


def encode_info(board_id: int, firmware: tuple[int, int, int] = (1, 0, 0),
                i2c_address: int = 0x1A, i2c_khz: int = 100, build_id: int = 0,
                link_version: int = LINK_VERSION) -> bytes:
    """An INFO payload (what a bridge answers to HELLO)."""
    return struct.pack(INFO_FORMAT, link_version, *firmware, board_id, i2c_address, i2c_khz,
                       build_id)


def encode_frame(frame_type: int, payload: bytes = b"") -> bytes:
    if len(payload) > MAX_PAYLOAD:
        raise LinkError(f"projector link: payload {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    body = struct.pack("<BH", frame_type, len(payload)) + bytes(payload)
    return SYNC + body + struct.pack("<H", crc16(body))


@dataclass(frozen=True)
class Frame:
    type: int
    payload: bytes


@dataclass(frozen=True)
class FrameFault:
    """A rejected frame: ``text`` says what, and the decoder resynchronised."""

    text: str


class FrameDecoder:
    """Feed bytes, get frames and faults. Garbage before a sync is skipped (counted);
    a length above ``MAX_PAYLOAD``, a wrong type or a CRC mismatch gives a fault and the
    decoder resumes scanning one byte after the bad sync, so a corrupted frame never
    swallows the next good one. Memory is bounded by one maximal frame."""

    def __init__(self, allowed_types: tuple[int, ...]):
        self.allowed = allowed_types
        self.buffer = bytearray()
        self.skipped = 0

    def feed(self, data: bytes) -> list[Frame | FrameFault]:
        self.buffer += data
        out: list[Frame | FrameFault] = []
        while True:
            start = self.buffer.find(SYNC)
            if start < 0:
                keep = 1 if self.buffer[-1:] == SYNC[:1] else 0
                self.skipped += len(self.buffer) - keep
                del self.buffer[:len(self.buffer) - keep]
                return out
            if start:
                self.skipped += start
                del self.buffer[:start]
            if len(self.buffer) < HEADER:
                return out
            frame_type, length = struct.unpack_from("<BH", self.buffer, 2)
            if frame_type not in self.allowed:
                out.append(FrameFault(f"unexpected frame type 0x{frame_type:02X}"))
                del self.buffer[:1]
                continue
            if length > MAX_PAYLOAD:
                out.append(FrameFault(f"frame length {length} exceeds {MAX_PAYLOAD}"))
                del self.buffer[:1]
                continue
            total = HEADER + length + 2
            if len(self.buffer) < total:
                return out
            body = bytes(self.buffer[2:HEADER + length])
            (got,) = struct.unpack_from("<H", self.buffer, HEADER + length)
            if got != crc16(body):
                out.append(FrameFault(f"frame CRC 0x{got:04X} != 0x{crc16(body):04X}"))
                del self.buffer[:1]
                continue
            out.append(Frame(frame_type, body[3:]))
            del self.buffer[:total]


class SerialLink:
    """The host end: one DLPC350 packet out, one bridge frame back, within a deadline.

    ``port`` is a pyserial-like object (``write``, ``read(n)`` returning within its own
    short timeout, ``reset_input_buffer``) — a real ``serial.Serial`` or a pty opened
    with it. ``name`` (the device path) starts every error message.
    """

    def __init__(self, port, name: str, baudrate: int | None = None,
                 hello_timeout_s: float = 0.5):
        self.port = port
        self.name = name
        self.baudrate = baudrate  # set when opened by path: the link can then reopen
        self.hello_timeout_s = hello_timeout_s
        self.info: BridgeInfo | None = None

    def reopen(self) -> None:
        """Close and open the device path again (after a cable pull or a replug)."""
        if self.baudrate is None:
            raise LinkError(f"projector {self.name}: cannot reopen a port not opened by path")
        self.close()
        fresh = SerialLink.open(self.name, self.baudrate, self.hello_timeout_s)
        self.port, self.info = fresh.port, fresh.info

    @classmethod
    def open(cls, path: str, baudrate: int = 115200,
             hello_timeout_s: float = 0.5) -> "SerialLink":
        """Open the port and check the bridge (:meth:`check_bridge`)."""
        import serial

        try:
            port = serial.Serial(path, baudrate=baudrate, timeout=0.01, write_timeout=1.0)
        except (serial.SerialException, OSError, ValueError) as err:
            raise LinkError(f"projector {path}: cannot open: {err}") from None
        link = cls(port, path, baudrate, hello_timeout_s)
        try:
            link.check_bridge()
        except LinkError:
            link.close()
            raise
        return link

    def check_bridge(self) -> BridgeInfo:
        """HELLO -> INFO; refuse a bridge that speaks another link version (one line)."""
        try:
            answer = self._exchange(TYPE_HELLO, b"", self.hello_timeout_s)
        except LinkError as err:
            raise LinkError(f"{err} (to HELLO: is this a packscan projector bridge of link "
                            f"version {LINK_VERSION}?)") from None
        if answer.type != TYPE_INFO:
            raise LinkError(f"projector {self.name}: bridge answered HELLO with frame type "
                            f"0x{answer.type:02X}, not INFO: incompatible bridge firmware")
        try:
            info = BridgeInfo.decode(answer.payload)
        except LinkError as err:
            raise LinkError(f"projector {self.name}: bridge {err}: incompatible bridge "
                            f"firmware") from None
        if info.link_version != LINK_VERSION:
            raise LinkError(f"projector {self.name}: bridge speaks link version "
                            f"{info.link_version}, this daemon speaks {LINK_VERSION}: "
                            f"incompatible bridge firmware {info.firmware} ({info.board})")
        self.info = info
        return info

    def close(self) -> None:
        try:
            self.port.close()
        except Exception:  # closing a vanished device must not mask the first error
            pass

    def transact(self, packet: bytes, timeout_s: float) -> Frame:
        """Send one command frame; return the bridge's answer (forwarded or reply).

        Raises :class:`LinkError` on timeout, a bad frame, or a bridge error frame.
        """
        return self._exchange(TYPE_COMMAND, packet, timeout_s)

    def _exchange(self, frame_type: int, payload: bytes, timeout_s: float) -> Frame:
        try:
            self.port.reset_input_buffer()
            self.port.write(encode_frame(frame_type, payload))
        except Exception as err:
            raise LinkError(f"projector {self.name}: write failed: {err}") from None
        decoder = FrameDecoder(BRIDGE_TYPES)
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                # one byte (waits up to the port's short timeout), then what is buffered
                waiting = getattr(self.port, "in_waiting", 0)
                chunk = self.port.read(min(max(1, waiting), MAX_PAYLOAD + HEADER + 2))
            except Exception as err:
                raise LinkError(f"projector {self.name}: read failed: {err}") from None
            for item in decoder.feed(chunk) if chunk else ():
                if isinstance(item, FrameFault):
                    raise LinkError(f"projector {self.name}: bad reply frame: {item.text}")
                if item.type == TYPE_BRIDGE_ERROR:
                    code = item.payload[0] if len(item.payload) == 1 else None
                    what = BRIDGE_ERRORS.get(code, f"unknown bridge error {item.payload.hex()}")
                    raise LinkError(f"projector {self.name}: {what}")
                return item
            if time.monotonic() > deadline:
                raise LinkError(f"projector {self.name}: no reply within "
                                f"{timeout_s * 1000:.0f} ms")
