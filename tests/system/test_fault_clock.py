"""A wall-clock jump: timings use the monotonic clock, so no part is affected; FAULT_CODE
700 is shown for one cycle; stored times follow the new clock; the store's chain and
order are unaffected. The supervisor's detection is also checked on its own."""
from types import SimpleNamespace

from packscan.plc.faults import ActiveFaults, FaultCode
from packscan.station.supervision import Supervisor, WallClock

from .faultline import one_fault


def test_a_wall_clock_jump_affects_no_part(tmp_path):
    run = one_fault(tmp_path, "clock_jump")
    assert all(p.verdict in (1, 2, 3) for p in run.parts)
    times = [r["time_unix"] for r in run.stored]
    steps = [b - a for a, b in zip(times, times[1:])]
    assert any(s > 3000 for s in steps)  # stored times follow the new clock
    assert [r["id"] for r in run.stored] == list(range(1, len(run.parts) + 1))


class FakeCycle:
    def __init__(self):
        self._faults = ActiveFaults()
        self.presented = 0

    def set_fault(self, code, message=""):
        self._faults.raise_fault(code)

    def clear_fault(self, code=None, why=""):
        self._faults.clear(code)


def test_supervisor_raises_and_clears_clock_ack_and_link_faults():
    cycle = FakeCycle()
    plc = SimpleNamespace(waiting=0.0, client_count=1)
    plc.result_waiting_s = lambda: plc.waiting
    clock = WallClock()
    sup = Supervisor(cycle, plc, ack_timeout_s=5.0, link_grace_s=1.0, wall_clock=clock)
    sup.check(0.0)
    sup.check(0.1)
    assert cycle._faults.current() == 0
    clock.jump(-3600.0)
    sup.check(0.2)
    assert FaultCode.CLOCK_JUMP in cycle._faults
    cycle.presented += 1           # one cycle later
    sup.check(0.3)
    assert FaultCode.CLOCK_JUMP not in cycle._faults
    plc.waiting = 6.0
    sup.check(0.4)
    assert FaultCode.PLC_NOT_ACKNOWLEDGING in cycle._faults
    plc.waiting = 0.0
    sup.check(0.5)
    assert FaultCode.PLC_NOT_ACKNOWLEDGING not in cycle._faults
    plc.client_count = 0
    sup.check(0.6)
    sup.check(1.2)
    assert FaultCode.PLC_LINK_LOST not in cycle._faults   # within the grace
    sup.check(1.7)
    assert FaultCode.PLC_LINK_LOST in cycle._faults
    plc.client_count = 1
    sup.check(1.8)
    assert cycle._faults.current() == 0
