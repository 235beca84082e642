"""The trigger board client against a board that answers every request with random
replies: well-framed ones of any type, with the request's id or another, with bodies of
any length, and raw junk. Every request ends within its timeout with its reply or a
one-line TriggerBoardError — never another exception, never a hang — and nothing the
peer sends makes a buffer grow without bound. (The codec's own fuzzing, malformed
frames and shared vectors are in tests/daemon/devices/test_trigger_board_protocol.py.)"""
import time

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from packscan.devices import trigger_protocol as tp
from packscan.devices.trigger_board import TriggerBoard, TriggerBoardError

TIMEOUT_S = 0.05


def framed(type_byte: int, req_id: int, body: bytes) -> bytes:
    raw = bytes([type_byte, req_id]) + body
    return tp.cobs_encode(raw + tp.crc16(raw).to_bytes(2, "little")) + b"\x00"


reply = st.one_of(
    st.tuples(st.sampled_from([int(t) for t in tp.MsgType]) | st.integers(0, 255),
              st.sampled_from(["same", "other", "zero"]), st.binary(max_size=80)),
    st.binary(min_size=1, max_size=200).map(lambda junk: ("junk", junk)),
)


class RandomBoard:
    """A pyserial-like link: each write (a request) queues the next scripted replies."""

    def __init__(self, scripts):
        self.scripts = list(scripts)
        self.pending = bytearray()
        self.timeout = 0.001

    def write(self, data: bytes) -> int:
        raw = tp.cobs_decode(bytes(data).rstrip(b"\x00")) if data.strip(b"\x00") else b""
        req_id = raw[1] if len(raw) >= 2 else 0
        for item in (self.scripts.pop(0) if self.scripts else []):
            if item[0] == "junk":
                self.pending += item[1]
            else:
                type_byte, which, body = item
                rid = {"same": req_id, "other": (req_id + 1) % 256, "zero": 0}[which]
                self.pending += framed(type_byte, rid, body)
        return len(data)

    def flush(self) -> None:
        pass

    @property
    def in_waiting(self) -> int:
        return len(self.pending)

    def read(self, n: int) -> bytes:
        if not self.pending:
            time.sleep(0.001)
            return b""
        out, self.pending = bytes(self.pending[:n]), self.pending[n:]
        return out

    def close(self) -> None:
        pass


COMMANDS = {
    "hello": lambda b: b.hello(),
    "status": lambda b: b.status(),
    "fire": lambda b: b.fire(),
    "abort": lambda b: b.abort(),
    "arm": lambda b: b.arm("host"),
    "configure": lambda b: b.configure(tp.TriggerConfig(pattern_count=14, period_us=10000,
                                                        exposure_us=8333)),
}


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.lists(reply, max_size=6), min_size=1, max_size=6),
       st.lists(st.sampled_from(sorted(COMMANDS)), min_size=1, max_size=6))
def test_random_replies_end_in_a_reply_or_a_one_line_error(scripts, commands):
    board = TriggerBoard(RandomBoard(scripts), name="fuzz", timeout=TIMEOUT_S, event_backlog=64)
    for name in commands:
        start = time.monotonic()
        try:
            COMMANDS[name](board)
        except TriggerBoardError as err:
            text = str(err)
            assert text.startswith("trigger board fuzz: ") and "\n" not in text
        assert time.monotonic() - start < TIMEOUT_S + 1.0  # bounded: no hang
        assert len(board._events) <= 64 and len(board._replies) <= 256
        assert len(board._splitter._buf) <= tp.MAX_ENCODED
    while board.next_event(timeout=0.0) is not None:  # queued events are plain events
        pass
