"""The daemon's reference-box self-check on the simulated line, through the PLC contract:
no check yet (stale) -> parts get VERDICT 4, reason 5, FAULT_CODE 801; the PLC's
VERIFY_REQUEST (CONTROL bit 4) runs the check (the simulated line places the reference
box), which passes, writes the record and the picture, clears the fault and parts are
judged again. A deliberately mis-set calibration (camera moved 5 mm along the
baseline) fails the start-up check: VERDICT 4 with FAULT_CODE 800."""
import asyncio
import json
import time
from dataclasses import replace

import numpy as np

from packscan.calibrate import Calibration, write_calibration
from packscan.calibrate.calibration import CalibrationLimits
from packscan.plc.registers import Control, VerifyState, address
from packscan.sim import rig_from_config
from packscan.station.build import build_line, load_config

from .contract_plc import CONTROL, FAULT_CODE, TRIGGER_ENABLE, ContractPlc
from .simline import need_posix_board, run, sim_config

VERIFY_REQUEST = int(Control.VERIFY_REQUEST)
VERIFY_STATE = address("VERIFY_STATE")
DEVICE_FAULT = 1 << 5


def _recipe_at_station(line) -> int:
    recipe = line.recipes.recipes.get(line.conveyor.at_station(0).sku)
    return recipe.index if recipe else 0


async def _wait_verify_state(plc, line, wanted: int, timeout: float = 120.0) -> list[int]:
    deadline = time.monotonic() + timeout
    while True:
        regs = await plc.read(0, VERIFY_STATE + 2)
        if regs[VERIFY_STATE] == wanted:
            return regs
        assert time.monotonic() < deadline, (f"VERIFY_STATE {regs[VERIFY_STATE]}, wanted "
                                             f"{wanted}; record {line.verifier.record}")
        await asyncio.sleep(0.05)


async def _started(cfg_path):
    line = build_line(load_config(str(cfg_path)), plc_sim=False)
    await line.start()
    plc = ContractPlc("127.0.0.1", line.plc.port, timeout=120.0)
    await plc.connect()
    await plc.enable()
    return line, plc


def test_stale_gives_verdict_4_until_the_plc_requested_check_passes(tmp_path):
    need_posix_board()
    cfg_path = sim_config(tmp_path, **{"verify.required": "true", "verify.at_start": "false"})

    async def main():
        line, plc = await _started(cfg_path)
        try:
            regs = await plc.read(0, VERIFY_STATE + 2)
            assert regs[VERIFY_STATE] == VerifyState.STALE and regs[FAULT_CODE] == 801
            assert regs[VERIFY_STATE + 1] == 0xFFFF  # no check yet
            before = await plc.inspect(part_id=11, recipe=_recipe_at_station(line))
            assert before.verdict == 4 and before.reasons & DEVICE_FAULT, before

            await plc.write(CONTROL, TRIGGER_ENABLE | VERIFY_REQUEST)
            await plc.write(CONTROL, TRIGGER_ENABLE)
            regs = await _wait_verify_state(plc, line, VerifyState.OK)
            assert regs[FAULT_CODE] == 0 and regs[VERIFY_STATE + 1] == 0
            after = await plc.inspect(part_id=12, recipe=_recipe_at_station(line))
            assert after.verdict in (1, 2, 3), after
            return line
        finally:
            plc.close()
            await line.stop()

    line = run(main())
    record = json.loads((tmp_path / "data" / "verification.json").read_text())
    assert record["passed"] is True and record["reason"] == "PLC request", record
    assert all(abs(e) <= record["tolerance_mm"] for e in record["error"].values())
    assert (tmp_path / "data" / "verification.png").read_bytes()[:4] == b"\x89PNG"
    assert line.verifier.runs == 1


def _mis_set_calibration(cfg_path, out, baseline_mm: float = 5.0):
    """The rig's true calibration with the camera moved along the baseline, as a file."""
    cfg = load_config(str(cfg_path))
    rig = rig_from_config(cfg["sim"]["rig"])
    cam = replace(rig.cameras[0], name=cfg["cameras"][0]["name"])
    centre = cam.centre_world()
    direction = centre - rig.projector.centre_world()
    direction[2] = 0.0
    moved = centre + baseline_mm * direction / np.linalg.norm(direction)
    projector = replace(rig.projector, gamma=rig.optics.projector_gamma)
    calibration = Calibration(projector, [replace(cam, t=-cam.R @ moved)],
                              created="2026-12-12T12:00:00+00:00")
    return write_calibration(out, calibration, CalibrationLimits())


def test_mis_set_calibration_fails_the_start_up_check(tmp_path):
    need_posix_board()
    bad = _mis_set_calibration(sim_config(tmp_path), tmp_path / "mis-set.json")
    cfg_path = sim_config(tmp_path, **{"verify.required": "true", "verify.at_start": "true",
                                       "calibration.file": f'"{bad}"'})

    async def main():
        line, plc = await _started(cfg_path)
        try:
            regs = await plc.read(0, VERIFY_STATE + 2)
            assert regs[VERIFY_STATE] == VerifyState.FAILED and regs[FAULT_CODE] == 800, (
                regs[VERIFY_STATE], regs[FAULT_CODE], line.verifier.record)
            part = await plc.inspect(part_id=21, recipe=_recipe_at_station(line))
            assert part.verdict == 4 and part.reasons & DEVICE_FAULT, part
        finally:
            plc.close()
            await line.stop()

    run(main())
    record = json.loads((tmp_path / "data" / "verification.json").read_text())
    assert record["passed"] is False and record["measured"], record  # measured, and off
    assert record["failed_dimensions"], record
    assert record["reason"] == "start-up"
