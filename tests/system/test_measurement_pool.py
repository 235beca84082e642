"""The measurement pool: results from a spawned process, "no object" as its own reason,
a killed worker and a hung measurement each cost one part (VERDICT 4) and the pool is
usable again at once. Captures are rendered at 320 x 200 (fast; coarse figures)."""
import asyncio
import os
import signal

import pytest

from packscan.measure import MeasureOptions
from packscan.plc.faults import FaultCode
from packscan.sim import default_rig, render_capture, scene_by_name
from packscan.station.cycle import CycleFault
from packscan.station.workers import MeasurementPool


@pytest.fixture(scope="module")
def captures():
    rig = default_rig().scaled_cameras(0.25)  # 320 x 200: fast
    return {name: render_capture(scene_by_name(name), rig) for name in ("box", "belt")}


def test_pool_measures_reports_no_object_and_survives_a_killed_worker(captures):
    async def main():
        pool = MeasurementPool("process", 1, MeasureOptions(), timeout=60.0)
        await pool.start()
        try:
            m = await pool.measure(captures["box"])
            assert abs(m["box"]["height"] - 80.0) < 2.0
            with pytest.raises(CycleFault) as empty:
                await pool.measure(captures["belt"])
            assert empty.value.reasons == ("object_not_found",) and empty.value.fault_code == 0

            for pid in list(pool._executor._processes):  # the worker this test started
                os.kill(pid, signal.SIGKILL)
            await asyncio.sleep(0.5)
            with pytest.raises(CycleFault) as died:
                await pool.measure(captures["box"])
            assert died.value.fault_code == FaultCode.INTERNAL_ERROR
            m = await pool.measure(captures["box"])  # the replaced pool works
            assert abs(m["box"]["length"] - 200.0) < 5.0
        finally:
            pool.close()
    asyncio.run(asyncio.wait_for(main(), 240))


def test_hung_measurement_times_out_and_the_pool_recovers(captures):
    async def main():
        pool = MeasurementPool("process", 1, MeasureOptions(), timeout=0.001)
        await pool.start()
        try:
            with pytest.raises(CycleFault) as late:
                await pool.measure(captures["box"])
            assert late.value.fault_code == FaultCode.MEASUREMENT_TIMEOUT
            pool.timeout = 60.0
            m = await pool.measure(captures["box"])
            assert abs(m["box"]["width"] - 120.0) < 5.0
        finally:
            pool.close()
    asyncio.run(asyncio.wait_for(main(), 240))
