"""The cycle's guarantees with scripted collaborators: one result per accepted trigger,
in order, PART_ID kept, faults become VERDICT 4 with reasons, FAULT clears by itself."""
import asyncio
import random

from packscan.station.cycle import Acquired, CycleFault, InspectionCycle


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 60))


def make_cycle(acquire_fault=lambda t: None, measure_fault=lambda c: None, delays=None,
               **kw):
    rng = random.Random(1)
    presented = []

    async def acquire(trigger):
        await asyncio.sleep(0.001)
        fault = acquire_fault(trigger)
        if fault:
            raise fault
        return Acquired(capture={"part": trigger.part_id}, exposure_ms=1.0)

    async def measure(capture):
        await asyncio.sleep(rng.uniform(0, 0.02))  # out-of-order completion
        fault = measure_fault(capture)
        if fault:
            raise fault
        return {"box": {"length": capture["part"]}}

    def judge(measurement, trigger):
        return {"result": "pass" if trigger.part_id % 2 else "fail",
                "reasons": [] if trigger.part_id % 2 else ["void_ratio_over_limit"]}

    async def present(result):
        presented.append(result)

    cycle = InspectionCycle(acquire=acquire, measure=measure, judge=judge, present=present, **kw)
    return cycle, presented


async def feed(cycle, part_ids, force=False):
    accepted = []
    for pid in part_ids:
        while not (cycle.ready or force):
            await asyncio.sleep(0.001)
        trigger = cycle.submit(pid, 1, force=force)
        assert trigger is not None
        accepted.append(pid)
    await cycle.drained()
    return accepted


def test_every_trigger_one_result_in_order():
    async def main():
        cycle, presented = make_cycle(max_in_flight=4)
        await cycle.start()
        accepted = await feed(cycle, range(100, 140))
        await cycle.stop()
        assert [r.part_id for r in presented] == accepted
        assert [r.trigger.index for r in presented] == list(range(len(accepted)))
        assert all(r.verdict_code == (1 if r.part_id % 2 else 2) for r in presented)
        assert all(r.measurement["box"]["length"] == r.part_id for r in presented)
    run(main())


def test_forced_triggers_while_busy_still_get_results_in_order():
    async def main():
        cycle, presented = make_cycle(max_in_flight=2)
        await cycle.start()
        assert cycle.submit(1, 1) is not None
        assert cycle.submit(2, 1) is None and cycle.refused == 1  # busy: refused, counted
        await feed(cycle, range(3, 20), force=True)
        await cycle.stop()
        assert [r.part_id for r in presented] == [1] + list(range(3, 20))
    run(main())


def test_faults_give_verdict_4_with_reasons_and_fault_code_that_clears():
    states = []

    def acquire_fault(trigger):
        if trigger.part_id in (5, 6):
            return CycleFault("camera frame missing", ("device_fault",), fault_code=21)
        return None

    def measure_fault(capture):
        if capture["part"] == 9:
            return CycleFault("no object", ("object_not_found",))
        return None

    async def main():
        cycle, presented = make_cycle(acquire_fault, measure_fault, max_in_flight=3)
        cycle.on_state.append(lambda ready, code: states.append(code))
        await cycle.start()
        await feed(cycle, range(1, 12))
        await cycle.stop()
        by_id = {r.part_id: r for r in presented}
        assert [r.part_id for r in presented] == list(range(1, 12))
        for pid in (5, 6):
            assert by_id[pid].verdict_code == 4 and by_id[pid].reasons == 1 << 5
            assert by_id[pid].fault_code == 21
        assert by_id[9].verdict_code == 4 and by_id[9].reasons == 1 << 3
        assert by_id[9].fault_code == 0
        assert 21 in states and states[-1] == 0  # FAULT_CODE set, then cleared by itself
        assert cycle.fault_code == 0
    run(main())


def test_driver_exception_and_measure_timeout_do_not_lose_parts():
    async def main():
        cycle, presented = make_cycle(max_in_flight=3, measure_timeout=0.2)

        original = cycle._acquire

        async def flaky(trigger):
            if trigger.part_id == 2:
                raise RuntimeError("driver bug")
            return await original(trigger)

        async def slow_measure(capture):
            if capture["part"] == 3:
                await asyncio.sleep(5)
            return {"box": {}}

        cycle._acquire, cycle._measure = flaky, slow_measure
        await cycle.start()
        await feed(cycle, [1, 2, 3, 4])
        assert cycle.healthy
        await cycle.stop()
        codes = [(r.part_id, r.verdict_code) for r in presented]
        assert codes == [(1, 1), (2, 4), (3, 4), (4, 2)]
    run(main())


def test_stop_drains_in_flight_parts():
    async def main():
        cycle, presented = make_cycle(max_in_flight=5)
        await cycle.start()
        for pid in range(5):
            cycle.submit(pid, 0, force=True)
        await cycle.stop(drain=True)
        assert [r.part_id for r in presented] == list(range(5))
        assert cycle.submit(9, 0, force=True) is None
        assert not cycle.healthy
    run(main())
