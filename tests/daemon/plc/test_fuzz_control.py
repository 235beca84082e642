"""Fuzzing the Modbus control block and the framing: random writes and random bytes
never crash or hang the server; every refusal is a clear Modbus exception and changes
nothing."""
from __future__ import annotations

import socket
import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymodbus.client import ModbusTcpClient

from packscan.plc.registers import CONTROL_BASE, CONTROL_COUNT, CONTROL_MASK, STATUS_COUNT

FUZZ = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def running(server_thread):
    """One server (in its own thread) and one synchronous client for the whole module."""
    with server_thread() as st_:
        st_.server.set_ready(True)
        client = ModbusTcpClient("127.0.0.1", port=st_.port, timeout=2, retries=0)
        assert client.connect()
        yield st_, client
        client.close()


def status_without_heartbeat(client) -> list[int]:
    rr = client.read_holding_registers(0, count=STATUS_COUNT, device_id=1)
    assert not rr.isError(), rr
    return rr.registers[1:]


def control_block(client) -> list[int]:
    rr = client.read_holding_registers(CONTROL_BASE, count=CONTROL_COUNT, device_id=1)
    assert not rr.isError(), rr
    return rr.registers


writes = st.tuples(st.integers(CONTROL_BASE - 8, CONTROL_BASE + 8),
                   st.lists(st.integers(0, 0xFFFF), min_size=1, max_size=6),
                   st.booleans())


@FUZZ
@given(write=writes)
def test_random_control_block_writes(running, write):
    st_, client = running
    address, values, single = write
    if single:
        values = values[:1]
    before_ctl = control_block(client)
    before_status = status_without_heartbeat(client)
    rr = (client.write_register(address, values[0], device_id=1) if single
          else client.write_registers(address, values, device_id=1))
    inside = CONTROL_BASE <= address and address + len(values) <= CONTROL_BASE + CONTROL_COUNT
    expected = list(before_ctl)
    if inside:
        expected[address - CONTROL_BASE:address - CONTROL_BASE + len(values)] = values
    if not inside:
        assert rr.isError() and rr.exception_code == 2
    elif expected[0] & ~CONTROL_MASK:
        assert rr.isError() and rr.exception_code == 3
    else:
        assert not rr.isError(), rr
    after_ctl = control_block(client)
    if rr.isError():
        assert after_ctl == before_ctl
        assert status_without_heartbeat(client)[:27] == before_status[:27]
    else:
        assert after_ctl == expected
    st_.server.set_ready(True)   # re-arm after an accepted trigger


def mbap(transaction: int, unit: int, pdu: bytes, length: int | None = None) -> bytes:
    return struct.pack(">HHHB", transaction, 0, len(pdu) + 1 if length is None else length,
                       unit) + pdu


frames = st.one_of(
    st.binary(min_size=1, max_size=300),                                 # noise
    st.builds(lambda t, u, p: mbap(t, u, p), st.integers(0, 0xFFFF), st.integers(0, 255),
              st.binary(min_size=1, max_size=260)),                      # framed junk PDU
    st.builds(lambda t, p, n: mbap(t, 1, p, n), st.integers(0, 0xFFFF),
              st.binary(min_size=1, max_size=20), st.integers(0, 0xFFFF)))  # lying length


@FUZZ
@given(frame=frames)
def test_random_bytes_never_stop_the_server(running, frame):
    st_, client = running
    with socket.create_connection(("127.0.0.1", st_.port), timeout=2) as sock:
        sock.settimeout(0.05)
        sock.sendall(frame)
        try:
            sock.recv(512)   # an answer, a close or nothing: all fine, but bounded
        except (socket.timeout, ConnectionError):
            pass
    rr = client.read_holding_registers(26, count=2, device_id=1)
    assert not rr.isError() and rr.registers == [0x449A, 0x5000]


def test_listen_only_mode_and_other_function_codes_are_refused(running):
    st_, client = running
    with socket.create_connection(("127.0.0.1", st_.port), timeout=2) as sock:
        for pdu in (b"\x08\x00\x04\x00\x00",      # diagnostics: force listen-only mode
                    b"\x05\x00\x00\xff\x00",      # write single coil
                    b"\x17\x00\x00\x00\x01\x00\x64\x00\x01\x02\x00\x01"):  # code 23
            sock.sendall(mbap(7, 1, pdu))
            answer = sock.recv(64)
            assert answer[7] == pdu[0] | 0x80 and answer[8] == 1   # exception 01
    rr = client.read_holding_registers(26, count=2, device_id=1)
    assert not rr.isError() and rr.registers == [0x449A, 0x5000]


def test_a_megabyte_of_junk_is_dropped_not_buffered(running):
    st_, client = running
    with socket.create_connection(("127.0.0.1", st_.port), timeout=2) as sock:
        try:
            for _ in range(64):
                sock.sendall(b"\x00\x01\x00\x00\xff\xff" + b"\xa5" * 16378)
        except (ConnectionError, socket.timeout):
            pass            # the server may close the connection: fine
    rr = client.read_holding_registers(26, count=2, device_id=1)
    assert not rr.isError() and rr.registers == [0x449A, 0x5000]
