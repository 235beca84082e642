"""The Python codec of the trigger protocol against the shared byte-exact vectors
(tests/vectors/trigger_frames.json, also read by tests/firmware/test_vectors.c),
and the client's handling of malformed frames from a board."""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import pytest
import serial
from hypothesis import given, settings
from hypothesis import strategies as st

from packscan.devices import trigger_protocol as tp
from packscan.devices.trigger_board import TriggerBoard, TriggerBoardError

VECTORS = json.loads((Path(__file__).resolve().parents[2] / "vectors" /
                      "trigger_frames.json").read_text())
BODY_TYPES = {
    "HELLO": tp.Empty, "FIRE": tp.Empty, "ABORT": tp.Empty, "STATUS": tp.Empty,
    "CONFIGURE": tp.TriggerConfig, "ARM": tp.Arm, "SIM_INPUT": tp.SimInput, "ACK": tp.Ack,
    "NAK": tp.Nak, "HELLO_REPLY": tp.Hello, "STATUS_REPLY": tp.Status, "BOOT": tp.Boot,
    "PART_DETECTED": tp.PartDetected, "FRAME": tp.Frame, "SEQUENCE_DONE": tp.SequenceDone,
    "FAULT": tp.Fault,
}


@pytest.mark.parametrize("vector", VECTORS["vectors"], ids=lambda v: v["name"])
def test_python_frames_are_byte_identical_to_the_shared_vectors(vector):
    body = BODY_TYPES[vector["type"]](**vector["fields"])
    wire = tp.encode(tp.MsgType[vector["type"]], vector["req_id"], body)
    assert wire.hex() == vector["wire_hex"]
    msg = tp.decode(bytes.fromhex(vector["wire_hex"])[:-1])
    assert msg.type == tp.MsgType[vector["type"]]
    assert msg.req_id == vector["req_id"]
    assert dataclasses.asdict(msg.body) == vector["fields"]


@pytest.mark.parametrize("vector", VECTORS["malformed"], ids=lambda v: v["name"])
def test_malformed_vectors_give_the_boards_nak_reason(vector):
    splitter = tp.FrameSplitter()
    items = splitter.feed(bytes.fromhex(vector["wire_hex"]))
    assert len(items) == 1
    item = items[0]
    if not isinstance(item, tp.FrameError):
        with pytest.raises(tp.FrameError) as caught:
            tp.decode(item)
        item = caught.value
    assert item.kind == vector["nak_reason"]
    assert "\n" not in str(item)


def test_crc_and_cobs_reference_values():
    assert tp.crc16(b"123456789") == 0x29B1
    assert tp.cobs_encode(b"\x11\x22\x00\x33") == b"\x03\x11\x22\x02\x33"
    for data in (b"", b"\x00", bytes(range(256)) * 2, b"\xab" * 254):
        encoded = tp.cobs_encode(data)
        assert 0 not in encoded
        assert tp.cobs_decode(encoded) == data


def test_config_problems_name_the_field():
    good = tp.TriggerConfig(pattern_count=4, period_us=8000, exposure_us=5000,
                            pre_delay_us=200, post_delay_us=300)
    assert good.problems() == []
    assert good.exposure_start_us(1000, 2) == 1000 + 2 * 8000 + 200
    bad = dataclasses.replace(good, pattern_count=65)
    assert bad.problems() == ["pattern_count: 65 not in 1..64"]
    assert any("period_us" in p for p in dataclasses.replace(good, period_us=5000).problems())
    assert dataclasses.replace(good, strobe_us=195).problems()  # 5 us from the exposure edge


def _looped_board() -> tuple[TriggerBoard, serial.SerialBase]:
    link = serial.serial_for_url("loop://", timeout=0.05)
    return TriggerBoard(link, name="loop", timeout=0.5), link


def test_malformed_frames_from_the_board_are_counted_not_raised():
    board, link = _looped_board()
    good = tp.encode(tp.MsgType.FRAME, 0, tp.Frame(7, 1, 123))
    damaged = bytearray(good)
    damaged[3] ^= 0x40
    link.write(b"\x05\x01\x00" + bytes(damaged) + b"\x11" * 90 + b"\x00" + good)
    event = board.next_event(timeout=1.0)
    assert event == tp.Frame(7, 1, 123)
    assert board.malformed == 3
    assert board.last_error.startswith("trigger board loop: malformed frame from the board")
    assert "\n" not in board.last_error
    assert board.next_event(timeout=0.1) is None


def test_requests_time_out_with_one_line():
    link = serial.serial_for_url("loop://", timeout=0.05)
    link.write = lambda data: len(data)  # type: ignore[method-assign]  # a board that never answers
    board = TriggerBoard(link, name="loop", timeout=0.3)
    with pytest.raises(TriggerBoardError, match=r"^trigger board loop: no reply to HELLO within 0.3 s$"):
        board.hello()


def test_local_config_check_and_bad_arm_source_are_one_line_errors():
    board, _ = _looped_board()
    with pytest.raises(TriggerBoardError, match="configuration: pattern_count: 0 not in 1..64"):
        board.configure(tp.TriggerConfig(pattern_count=0, period_us=8000, exposure_us=100))
    with pytest.raises(TriggerBoardError, match="arm source 'belt': use one of host, photo_eye"):
        board.arm("belt")


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=120))
def test_decoding_arbitrary_bytes_only_ever_raises_frame_error(data):
    for item in tp.FrameSplitter().feed(data + b"\x00"):
        if isinstance(item, bytes):
            try:
                tp.decode(item)
            except tp.FrameError as err:
                assert "\n" not in str(err)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 255), st.integers(0, 2**32 - 1), st.integers(0, 255), st.integers(0, 2**64 - 1))
def test_frame_events_roundtrip(req_id, sequence, index, start_us):
    body = tp.Frame(sequence, index, start_us)
    wire = tp.encode(tp.MsgType.FRAME, req_id, body)
    assert wire.count(0) == 1 and wire.endswith(b"\x00")
    assert tp.decode(wire[:-1]) == tp.Message(tp.MsgType.FRAME, req_id, body)


class _LateReader:
    """A link whose peer ignores what is written in its first `deaf_writes` writes
    (like QEMU's pty before it notices the open), then answers HELLO."""

    def __init__(self, deaf_writes: int):
        self.deaf_writes = deaf_writes
        self.inbox = bytearray()
        self.in_waiting = 0
        self.writes = 0

    def write(self, data: bytes) -> int:
        self.writes += 1
        if self.writes > self.deaf_writes:
            for frame in tp.FrameSplitter().feed(data):
                msg = tp.decode(frame)
                self.inbox += tp.encode(tp.MsgType.HELLO_REPLY, msg.req_id,
                                        tp.Hello(1, 1, 0, 0, 2, 1, 64, 0, 0, 3000))
        self.in_waiting = len(self.inbox)
        return len(data)

    def read(self, n: int) -> bytes:
        out, self.inbox = bytes(self.inbox[:n]), self.inbox[n:]
        self.in_waiting = len(self.inbox)
        return out

    def flush(self) -> None:
        pass


def test_idempotent_requests_are_resent_while_a_fresh_link_settles():
    link = _LateReader(deaf_writes=3)
    board = TriggerBoard(link, name="late", timeout=0.2, settle_s=2.0)
    assert board.hello().board == tp.BoardId.POSIX
    assert link.writes >= 4
    deaf = TriggerBoard(_LateReader(deaf_writes=10**6), name="deaf", timeout=0.2)
    with pytest.raises(TriggerBoardError, match="no reply to HELLO within 0.2 s"):
        deaf.hello()


def test_unread_events_beyond_the_backlog_are_counted():
    link = serial.serial_for_url("loop://", timeout=0.05)
    board = TriggerBoard(link, name="loop", timeout=0.5, event_backlog=2)
    for index in range(3):
        link.write(tp.encode(tp.MsgType.FRAME, 0, tp.Frame(1, index, 100 * index)))
    board._pump(time.monotonic() + 0.5)
    assert board.events_lost == 1
    assert [e.index for e in board.events(timeout=0.05)] == [1, 2]
