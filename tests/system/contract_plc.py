"""A line PLC for the end-to-end tests, written from the contract page alone.

It deliberately does not use the daemon's register module: it is pymodbus' plain
client doing the handshake of ``plc-interface.md`` with the addresses printed there,
so a mistake in the daemon's map cannot hide behind the same mistake in the test.
"""
from __future__ import annotations

import asyncio
import time
from dataclasses import dataclass

from pymodbus.client import AsyncModbusTcpClient

# the contract's addresses and bits
HEARTBEAT, STATUS, FAULT_CODE, RESULT_SEQ, RESULT_PART_ID, VERDICT, VERDICT_REASONS = range(7)
RECIPE_ACTIVE, VOID_RATIO, VOID_LIMIT, LENGTH_MM, WIDTH_MM, HEIGHT_MM = 7, 8, 10, 12, 14, 16
BOX_VOLUME_CM3, OBJECT_VOLUME_CM3, VOID_UNCERTAINTY, CYCLE_MS, FLOAT_TEST = 18, 20, 22, 24, 26
CONTROL, PART_ID, RECIPE_SELECT, GROSS_MASS_G = 100, 101, 102, 103
READY, BUSY, RESULT_VALID, FAULT, TRIGGER_ACK = 1, 2, 4, 8, 16
TRIGGER_ENABLE, TRIGGER, RESULT_ACK = 1, 2, 4


@dataclass
class ContractResult:
    seq: int
    part_id: int
    verdict: int
    reasons: int
    recipe: int
    figures: dict
    trigger_to_valid_ms: float


class ContractPlc:
    def __init__(self, host: str, port: int, unit: int = 1, word_order: str = "big",
                 timeout: float = 30.0):
        self.client = AsyncModbusTcpClient(host, port=port, timeout=5)
        self.unit, self.word_order, self.timeout = unit, word_order, timeout

    async def connect(self) -> None:
        deadline = time.monotonic() + self.timeout
        while not await self.client.connect():
            if time.monotonic() > deadline:
                raise TimeoutError("PLC client: cannot connect")
            await asyncio.sleep(0.1)

    def close(self) -> None:
        self.client.close()

    async def read(self, address: int, count: int) -> list[int]:
        rr = await self.client.read_holding_registers(address, count=count, device_id=self.unit)
        assert not rr.isError(), rr
        return list(rr.registers)

    async def write(self, address: int, value: int):
        return await self.client.write_register(address, value, device_id=self.unit)

    def float_at(self, regs: list[int], address: int, word_order: str | None = None) -> float:
        return self.client.convert_from_registers(
            regs[address:address + 2], self.client.DATATYPE.FLOAT32,
            word_order=word_order or self.word_order)

    async def wait_status(self, mask: int, value: int, what: str) -> list[int]:
        deadline = time.monotonic() + self.timeout
        while True:
            regs = await self.read(0, 28)
            if regs[STATUS] & mask == value:
                return regs
            if time.monotonic() > deadline:
                raise TimeoutError(f"PLC client: waited {self.timeout:g} s for {what} "
                                   f"(STATUS {regs[STATUS]:#06x})")
            await asyncio.sleep(0.005)

    async def enable(self) -> None:
        await self.write(CONTROL, TRIGGER_ENABLE)

    async def inspect(self, part_id: int, recipe: int, gross_mass_g: int | None = None) -> ContractResult:
        """One whole handshake: trigger, ack, wait for the result, read, acknowledge
        (``gross_mass_g``: the checkweigher's mass, written to GROSS_MASS_G first)."""
        before = await self.wait_status(READY, READY, "READY")
        seq0 = before[RESULT_SEQ]
        await self.write(PART_ID, part_id)
        await self.write(RECIPE_SELECT, recipe)
        if gross_mass_g is not None:
            await self.write(GROSS_MASS_G, gross_mass_g)
        start = time.monotonic()
        await self.write(CONTROL, TRIGGER_ENABLE | TRIGGER)
        await self.wait_status(TRIGGER_ACK, TRIGGER_ACK, "TRIGGER_ACK")
        await self.write(CONTROL, TRIGGER_ENABLE)
        return await self.take_result(seq0, start)

    async def take_result(self, seq0: int, start: float) -> ContractResult:
        deadline = time.monotonic() + self.timeout
        while True:
            regs = await self.read(0, 28)
            if regs[STATUS] & RESULT_VALID and regs[RESULT_SEQ] != seq0:
                break
            if time.monotonic() > deadline:
                raise TimeoutError("PLC client: no RESULT_VALID")
            await asyncio.sleep(0.002)
        elapsed = (time.monotonic() - start) * 1000.0
        figures = {name: self.float_at(regs, addr) for name, addr in (
            ("void_ratio", VOID_RATIO), ("void_limit", VOID_LIMIT), ("length", LENGTH_MM),
            ("width", WIDTH_MM), ("height", HEIGHT_MM), ("box_volume_cm3", BOX_VOLUME_CM3),
            ("object_volume_cm3", OBJECT_VOLUME_CM3), ("uncertainty", VOID_UNCERTAINTY),
            ("cycle_ms", CYCLE_MS), ("float_test", FLOAT_TEST))}
        result = ContractResult(regs[RESULT_SEQ], regs[RESULT_PART_ID], regs[VERDICT],
                                regs[VERDICT_REASONS], regs[RECIPE_ACTIVE], figures, elapsed)
        await self.write(CONTROL, TRIGGER_ENABLE | RESULT_ACK)
        await self.wait_status(RESULT_VALID, 0, "RESULT_VALID to clear")
        await self.write(CONTROL, TRIGGER_ENABLE)
        return result
