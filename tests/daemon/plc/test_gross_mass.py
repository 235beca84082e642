"""Control register 103 GROSS_MASS_G: latched with TRIGGER, read by the daemon's handler."""
from __future__ import annotations

from pymodbus.client import AsyncModbusTcpClient

from packscan.plc import PlcConfig, PlcServer
from packscan.plc.handshake import Handshake
from packscan.plc.registers import CONTROL_BASE, CONTROL_COUNT, REGISTERS, Control

ENABLE, TRIGGER = int(Control.TRIGGER_ENABLE), int(Control.TRIGGER_ENABLE | Control.TRIGGER)


def test_register_103_is_in_the_control_block():
    assert REGISTERS["GROSS_MASS_G"].address == 103 and REGISTERS["GROSS_MASS_G"].unit == "g"
    assert CONTROL_BASE + CONTROL_COUNT == 104


def test_handshake_shows_the_written_mass_to_accept():
    hs = Handshake()
    hs.armed = True
    seen = []
    hs.write_control(ENABLE, 0, 0, 0.0, lambda p, r: True, gross_mass_g=0)
    hs.write_control(TRIGGER, 7, 3, 0.0, lambda p, r: seen.append((p, r, hs.gross_mass_g)) or True,
                     gross_mass_g=812)
    assert seen == [(7, 3, 812)] and hs.trigger_ack


def test_gross_mass_written_with_the_trigger_reaches_the_handler(run_async):
    """One write of 100..103 (TRIGGER, PART_ID, RECIPE_SELECT, GROSS_MASS_G), then one
    where the PLC wrote the mass first and TRIGGER alone after it: both latch the mass;
    a trigger with 0 there means not measured."""
    seen: list[tuple[int, int, int]] = []
    server: PlcServer

    def on_trigger(part_id: int, recipe: int) -> bool:
        seen.append((part_id, recipe, server.gross_mass_g))
        server.set_ready(True)
        return True

    async def body():
        nonlocal server
        server = PlcServer(PlcConfig(host="127.0.0.1", port=0), on_trigger)
        async with server:
            server.set_ready(True)
            client = AsyncModbusTcpClient("127.0.0.1", port=server.port, timeout=2, retries=0)
            assert await client.connect()
            try:
                for regs in ([ENABLE, 0, 0, 0], [TRIGGER, 11, 2, 1234], [ENABLE, 11, 2, 1234]):
                    assert not (await client.write_registers(CONTROL_BASE, regs, device_id=1)).isError()
                assert not (await client.write_register(103, 655, device_id=1)).isError()
                assert not (await client.write_register(101, 12, device_id=1)).isError()
                assert not (await client.write_register(CONTROL_BASE, TRIGGER, device_id=1)).isError()
                assert not (await client.write_registers(CONTROL_BASE, [ENABLE, 13, 2, 0],
                                                         device_id=1)).isError()
                assert not (await client.write_register(CONTROL_BASE, TRIGGER, device_id=1)).isError()
                rr = await client.read_holding_registers(CONTROL_BASE, count=CONTROL_COUNT, device_id=1)
                assert rr.registers == [TRIGGER, 13, 2, 0]
            finally:
                client.close()
        assert seen == [(11, 2, 1234), (12, 2, 655), (13, 2, 0)]
    run_async(body())
