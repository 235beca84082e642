"""End to end: the simulated line with the firmware as the trigger board (its posix build
on a pty, or the ELF in QEMU) and pymodbus' plain client as the line PLC, going through
the contract's handshake. Bounded: a few parts, generous timeouts, no timing asserted."""
import asyncio
import math

from packscan.station.build import build_line, load_config

from .contract_plc import CONTROL, FLOAT_TEST, HEARTBEAT, ContractPlc
from .simline import need_posix_board, need_qemu, run, sim_config

PARTS = 6
LIMIT_MARGIN_PP = 2.0  # "away from the limit": the true void ratio this far from it
GROSS_MASS = 700  # g, as a checkweigher upstream writes it to GROSS_MASS_G


async def inspect_parts(cfg_path, parts: int, word_order: str):
    """Start the line, drive ``parts`` inspections through the handshake, check the
    register-level properties on the way; returns (PLC results, line results)."""
    cfg = load_config(str(cfg_path))
    line_results = []
    line = build_line(cfg, plc_sim=False,
                      on_part=lambda r, tv: line_results.append((r, line.truth_judgement(r))))
    await line.start()
    plc = ContractPlc("127.0.0.1", line.plc.port, word_order=word_order, timeout=60.0)
    try:
        await plc.connect()
        regs = await plc.read(0, 28)
        assert plc.float_at(regs, FLOAT_TEST) == 1234.5
        other = "little" if word_order == "big" else "big"
        assert plc.float_at(regs, FLOAT_TEST, other) != 1234.5
        beat0 = regs[HEARTBEAT]

        for address in (0, 1, 5, 27, 50, 99, 104, 200):  # outside the control block
            rr = await plc.client.write_register(address, 1, device_id=1)
            assert rr.isError() and rr.exception_code == 2, (address, rr)
        rr = await plc.client.write_registers(99, [0, 0], device_id=1)  # straddles 100
        assert rr.isError() and rr.exception_code == 2
        assert (await plc.read(0, 28))[2:26] == regs[2:26]  # nothing changed

        await plc.enable()
        results = []
        for i in range(parts):
            results.append(await plc.inspect(part_id=1000 + i, recipe=_recipe_of_next(line),
                                             gross_mass_g=GROSS_MASS + i))
        await asyncio.sleep(0.5)
        assert (await plc.read(0, 1))[0] != beat0  # HEARTBEAT advances
        await plc.write(CONTROL, 0)
        await line.cycle.drained()
    finally:
        plc.close()
        await line.stop()
    return results, line_results


def _recipe_of_next(line) -> int:
    """The recipe the line's PLC would select: that of the part at the station."""
    part = line.conveyor.at_station(0)
    recipe = line.recipes.recipes.get(part.sku)
    return recipe.index if recipe else 0


def check_results(results, line_results, parts: int):
    # every part exactly one result, in order, with its PART_ID
    assert [r.part_id for r in results] == [1000 + i for i in range(parts)]
    seqs = [r.seq for r in results]
    assert all((b - a) % 65536 == 1 for a, b in zip(seqs, seqs[1:])), seqs
    assert [r.trigger.part_id for r, _ in line_results] == [1000 + i for i in range(parts)]
    # the checkweigher's GROSS_MASS_G is latched with each trigger and reaches the judge
    assert [r.trigger.gross_mass_g for r, _ in line_results] == [GROSS_MASS + i for i in range(parts)]
    assert all(r.verdict["figures"]["gross_mass_g"] == GROSS_MASS + i
               for i, (r, _) in enumerate(line_results) if r.verdict.get("figures"))
    judged = 0
    for plc_result, (result, truth) in zip(results, line_results):
        assert plc_result.verdict == result.verdict_code
        assert plc_result.figures["float_test"] == 1234.5
        assert truth is not None
        if truth["result"] in ("pass", "fail") and \
                abs(truth["void_ratio"] - truth["limit"]) > LIMIT_MARGIN_PP:
            expected = 1 if truth["result"] == "pass" else 2
            assert plc_result.verdict == expected, (plc_result, truth)
            judged += 1
            box = result.measurement["box"]
            assert math.isclose(plc_result.figures["length"], box["length"], rel_tol=1e-6)
            assert math.isclose(plc_result.figures["height"], box["height"], rel_tol=1e-6)
    assert judged >= parts // 2  # the simulated SKUs are all well away from their limits


def test_simulated_line_with_posix_board_and_a_modbus_plc(tmp_path):
    need_posix_board()
    results, line_results = run(inspect_parts(sim_config(tmp_path), PARTS, "big"))
    check_results(results, line_results, PARTS)


def test_little_word_order(tmp_path):
    need_posix_board()
    path = sim_config(tmp_path, **{"plc.word_order": '"little"'})
    results, line_results = run(inspect_parts(path, 2, "little"))
    check_results(results, line_results, 2)
    assert all(math.isclose(r.figures["length"], lr.measurement["box"]["length"], rel_tol=1e-6)
               for r, (lr, _) in zip(results, line_results))


def test_simulated_line_with_the_firmware_in_qemu(tmp_path):
    need_qemu()
    path = sim_config(tmp_path, **{"trigger_board.kind": '"qemu"',
                                   "trigger_board.start_timeout_ms": "30000"})
    results, line_results = run(inspect_parts(path, 3, "big"))
    check_results(results, line_results, 3)


async def photo_eye_parts(cfg_path, parts: int):
    cfg = load_config(str(cfg_path))
    line = build_line(cfg, plc_sim=False, parts=parts)
    await line.start()
    plc = ContractPlc("127.0.0.1", line.plc.port, timeout=60.0)
    try:
        await plc.connect()
        await plc.enable()
        seq = (await plc.read(0, 28))[3]
        results = []
        for _ in range(parts):
            result = await plc.take_result(seq, 0.0)
            results.append(result)
            seq = result.seq
        await asyncio.wait_for(line.finished(), 60)
    finally:
        plc.close()
        await line.stop()
    return results


def test_photo_eye_triggers_carry_part_id_0_and_count_by_result_seq(tmp_path):
    need_posix_board()
    path = sim_config(tmp_path, **{"cycle.trigger_source": '"photo_eye"'})
    results = run(photo_eye_parts(path, 3))
    assert [r.part_id for r in results] == [0, 0, 0]
    assert all((b.seq - a.seq) % 65536 == 1 for a, b in zip(results, results[1:]))
    assert all(r.verdict in (1, 2, 3, 4) for r in results)
    assert any(r.verdict in (1, 2) for r in results)
