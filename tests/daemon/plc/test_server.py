"""The Modbus server through pymodbus' own client: handshake, word order, refusals,
allow-list, heartbeat, atomic publication, overrun. Every port is a free 127.0.0.1 one."""
from __future__ import annotations

import asyncio
import threading
import time

import pytest
from pymodbus.client import AsyncModbusTcpClient
from pymodbus.exceptions import ModbusException

from packscan.plc import PlcResult, SimulatedPlc, Status
from packscan.plc.registers import CONTROL_BASE, STATUS_COUNT, Control, decode_status, registers_to_float

DT = AsyncModbusTcpClient.DATATYPE


async def client_for(server, **kw) -> AsyncModbusTcpClient:
    client = AsyncModbusTcpClient("127.0.0.1", port=server.port, timeout=2, retries=0, **kw)
    assert await client.connect()
    return client


async def status(client, order="big") -> dict:
    rr = await client.read_holding_registers(0, count=STATUS_COUNT, device_id=1)
    assert not rr.isError(), rr
    return decode_status(rr.registers, order)


async def until(predicate, timeout_s=5.0, poll_s=0.01):
    """Poll an async predicate until it holds (bounded)."""
    for _ in range(int(timeout_s / poll_s)):
        value = await predicate()
        if value:
            return value
        await asyncio.sleep(poll_s)
    raise AssertionError("condition not reached within the bound")


def test_simulated_plc_through_the_handshake(run_async, plc_server, auto_line):
    async def body():
        line = auto_line()
        async with plc_server(line) as server:
            server.set_ready(True)
            server.loop_alive()
            readings = await SimulatedPlc("127.0.0.1", server.port).run(range(1, 13), recipe=2)
        assert [r.part_id for r in readings] == list(range(1, 13))
        assert [r.seq for r in readings] == list(range(1, 13))
        assert line.triggers == [(p, 2) for p in range(1, 13)]
        for r in readings:
            want = line.result_for(r.part_id, 2)
            assert r.verdict == want.verdict and r.recipe_index == 2
            assert r.values["VOID_RATIO"] == want.void_ratio
            assert r.values["LENGTH_MM"] == want.length_mm
            assert r.values["FLOAT_TEST"] == 1234.5
        assert server.counters.refused_triggers == 0
    run_async(body())


@pytest.mark.parametrize("order", ["big", "little"])
def test_float_test_in_both_word_orders_and_fc4_reads_the_same(run_async, plc_server, order):
    async def body():
        async with plc_server(word_order=order) as server:
            client = await client_for(server)
            rr = await client.read_holding_registers(26, count=2, device_id=1)
            assert client.convert_from_registers(rr.registers, DT.FLOAT32,
                                                 word_order=order) == 1234.5
            other = "little" if order == "big" else "big"
            assert registers_to_float(rr.registers, other) != 1234.5
            ri = await client.read_input_registers(0, count=28, device_id=1)
            rh = await client.read_holding_registers(0, count=28, device_id=1)
            assert ri.registers[1:] == rh.registers[1:]  # heartbeat may tick between
            client.close()
    run_async(body())


def test_writes_outside_the_control_block_get_exception_02_and_change_nothing(
        run_async, plc_server):
    async def body():
        async with plc_server() as server:
            client = await client_for(server)
            before = (await client.read_holding_registers(0, count=28, device_id=1)).registers
            for addr, values in [(0, [1]), (1, [0xFF]), (5, [1]), (27, [0]), (28, [9]),
                                 (50, [1]), (99, [1]), (104, [1]), (200, [1]),
                                 (99, [1, 1]), (103, [1, 1]), (0, [1] * 30)]:
                rr = (await client.write_register(addr, values[0], device_id=1) if len(values) == 1
                      else await client.write_registers(addr, values, device_id=1))
                assert rr.isError() and rr.exception_code == 2, (addr, values, rr)
            rr = await client.read_holding_registers(40, count=2, device_id=1)
            assert rr.isError() and rr.exception_code == 2       # a gap, not a register
            after = (await client.read_holding_registers(0, count=28, device_id=1)).registers
            assert after[1:] == before[1:]
            ctl = (await client.read_holding_registers(CONTROL_BASE, count=3, device_id=1))
            assert ctl.registers == [0, 0, 0]
            rr = await client.write_register(CONTROL_BASE, 0x0100, device_id=1)  # reserved bit
            assert rr.isError() and rr.exception_code == 3
            rr = await client.write_registers(CONTROL_BASE + 1, [7, 2], device_id=1)
            assert not rr.isError()
            ctl = (await client.read_holding_registers(CONTROL_BASE, count=3, device_id=1))
            assert ctl.registers == [0, 7, 2]
            rr = await client.read_coils(0, count=8, device_id=1)           # code 1
            assert rr.isError() and rr.exception_code == 1
            rr = await client.read_holding_registers(0, count=2, device_id=9)  # other unit
            assert rr.isError() and rr.exception_code == 0x0B
            client.close()
    run_async(body())


def test_queue_overrun_over_modbus(run_async, plc_server):
    async def body():
        async with plc_server(queue_depth=8) as server:
            for part in range(1, 10):
                server.publish(PlcResult(verdict=1, part_id=part, void_ratio=1.0,
                                         plc_triggered=False))
            client = await client_for(server)
            s = await status(client)
            assert s["STATUS"] & Status.RESULT_OVERRUN and s["STATUS"] & Status.FAULT
            assert s["FAULT_CODE"] == 600 and s["OVERRUN_COUNT"] == 1
            assert s["RESULTS_WAITING"] == 8
            client.close()
            plc = SimulatedPlc("127.0.0.1", server.port)
            async with plc:
                assert await plc.wait_results(8, timeout_s=10)
            assert [r.part_id for r in plc.readings] == list(range(1, 9))
            client = await client_for(server)
            await client.write_register(CONTROL_BASE, int(Control.CLEAR_FAULT), device_id=1)
            s = await status(client)
            assert not s["STATUS"] & (Status.RESULT_OVERRUN | Status.FAULT)
            client.close()
    run_async(body())


def test_allow_list_refuses_other_addresses(run_async, plc_server):
    async def body():
        async with plc_server(allow=("10.9.8.7", "192.168.0.0/16")) as server:
            client = await client_for(server)
            with pytest.raises(ModbusException):
                rr = await client.read_holding_registers(0, count=2, device_id=1)
                assert rr.isError()  # never reached: the connection is closed
            client.close()
            assert server.refused_connections >= 1
        async with plc_server(allow=("127.0.0.0/8",)) as server:
            client = await client_for(server)
            assert (await status(client))["FLOAT_TEST"] == 1234.5
            client.close()
    run_async(body())


def test_more_connections_than_allowed_close_the_oldest(run_async, plc_server):
    async def body():
        async with plc_server(max_connections=1) as server:
            first = await client_for(server)
            await status(first)
            second = await client_for(server)
            assert (await status(second))["FLOAT_TEST"] == 1234.5
            with pytest.raises(ModbusException):
                await first.read_holding_registers(0, count=2, device_id=1)
            first.close()
            second.close()
    run_async(body())


def test_heartbeat_counts_only_while_the_loop_reports_alive(run_async, plc_server):
    async def body():
        now = [100.0]
        server = plc_server(heartbeat_ms=20)
        server._clock = lambda: now[0]
        async with server:
            client = await client_for(server)
            server.loop_alive()
            first = (await status(client))["HEARTBEAT"]
            await until(lambda: _beats_past(client, first))
            now[0] += 5.0                        # the inspection loop went silent
            await asyncio.sleep(0.1)             # let a tick in flight land
            frozen = (await status(client))["HEARTBEAT"]
            for _ in range(5):
                await asyncio.sleep(0.03)
                assert (await status(client))["HEARTBEAT"] == frozen
            server.loop_alive()
            await until(lambda: _beats_past(client, frozen))
            client.close()
    run_async(body())


async def _beats_past(client, value):
    return (await status(client))["HEARTBEAT"] != value


def test_a_trigger_handler_that_raises_refuses_the_trigger(run_async, plc_server):
    async def body():
        def broken(part, recipe):
            raise RuntimeError("bug in the cycle")
        server = plc_server()
        server._on_trigger = broken
        async with server:
            server.set_ready(True)
            plc = SimulatedPlc("127.0.0.1", server.port)
            async with plc:
                assert not await plc.trigger(5)
            assert server.counters.refused_triggers == 1
            assert plc.refused == [5]
    run_async(body())


def test_one_read_never_sees_half_a_result(run_async, plc_server, auto_line):
    """Another thread publishes results as fast as they are released while a client
    reads 0..27 and acknowledges: every read's figures belong to the RESULT_PART_ID of
    that same read."""
    async def body():
        async with plc_server(queue_depth=8) as server:
            stop = threading.Event()

            def publisher():
                part = 0
                while not stop.is_set():
                    waiting = decode_status(server.status_registers())["RESULTS_WAITING"]
                    if waiting < 2:
                        part = part % 60000 + 1
                        server.publish(auto_line.result_for(part, 0))
                    else:
                        time.sleep(0.0005)

            thread = threading.Thread(target=publisher, daemon=True)
            thread.start()
            client = await client_for(server)
            seen, last_seq = [], None
            try:
                for _ in range(600):
                    s = await status(client)
                    if s["STATUS"] & Status.RESULT_VALID and s["RESULT_SEQ"] != last_seq:
                        last_seq = s["RESULT_SEQ"]
                        want = auto_line.result_for(s["RESULT_PART_ID"], 0)
                        assert (s["VOID_RATIO"], s["LENGTH_MM"], s["BOX_VOLUME_CM3"],
                                s["CYCLE_MS"], s["VERDICT"]) == (
                            want.void_ratio, want.length_mm, want.box_volume_cm3,
                            want.cycle_ms, want.verdict)
                        seen.append(s["RESULT_PART_ID"])
                        await client.write_register(CONTROL_BASE, int(Control.RESULT_ACK),
                                                    device_id=1)
                        await client.write_register(CONTROL_BASE, 0, device_id=1)
            finally:
                stop.set()
                thread.join(5)
                client.close()
            assert len(seen) > 50
            assert seen == sorted(seen)          # in publication order
            assert server.counters.overruns == 0
    run_async(body())


def test_plc_that_stops_acknowledging_then_resumes(run_async, plc_server):
    async def body():
        async with plc_server() as server:
            plc = SimulatedPlc("127.0.0.1", server.port)
            plc.acknowledging = False
            async with plc:
                server.publish(PlcResult(verdict=2, part_id=1, void_ratio=60.0))
                server.publish(PlcResult(verdict=1, part_id=2, void_ratio=20.0))
                assert await plc.wait_results(1, timeout_s=5)
                await asyncio.sleep(0.1)
                assert len(plc.readings) == 1 and server.result_waiting_s() > 0
                plc.acknowledging = True
                assert await plc.wait_results(2, timeout_s=5)
            assert [r.part_id for r in plc.readings] == [1, 2]
            assert server.result_waiting_s() == 0.0
    run_async(body())


def test_client_survives_the_server_going_away_and_back(run_async, plc_server):
    async def body():
        first = plc_server()
        await first.start()
        port = first.port
        plc = SimulatedPlc("127.0.0.1", port)
        async with plc:
            first.publish(PlcResult(verdict=1, part_id=1, void_ratio=1.0))
            assert await plc.wait_results(1, timeout_s=5)
            await first.stop()
            await asyncio.sleep(0.3)                      # the PLC sees the link gone
            second = plc_server(port=port)        # restarted: RESULT_SEQ starts over
            async with second:
                second.publish(PlcResult(verdict=2, part_id=2, void_ratio=2.0))
                assert await plc.wait_results(2, timeout_s=10)
        assert [r.part_id for r in plc.readings] == [1, 2]
        assert plc.connection_errors >= 1
    run_async(body())


def test_unit_id_zero_answers_every_unit_id(run_async, plc_server):
    async def body():
        async with plc_server(unit_id=0) as server:
            client = await client_for(server)
            for unit in (1, 7, 255):
                rr = await client.read_holding_registers(26, count=2, device_id=unit)
                assert not rr.isError() and rr.registers == [0x449A, 0x5000]
            client.close()
    run_async(body())
