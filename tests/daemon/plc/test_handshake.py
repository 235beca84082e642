"""The handshake state machine, without a network (times are passed in)."""
from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from packscan.plc.faults import FaultCode
from packscan.plc.handshake import Handshake, PlcResult
from packscan.plc.registers import Control, Reason, Status, VerdictCode

EN, TRIG, ACK, CLR = (int(Control.TRIGGER_ENABLE), int(Control.TRIGGER),
                      int(Control.RESULT_ACK), int(Control.CLEAR_FAULT))


def accept_all(part, recipe):
    return True


def armed(depth=8) -> Handshake:
    hs = Handshake(depth)
    hs.armed = True
    hs.write_control(EN, 0, 0, 0.0, accept_all)
    return hs


def result(part, verdict=VerdictCode.PASS, **kw):
    return PlcResult(verdict=verdict, part_id=part, void_ratio=10.0 + part, **kw)


def test_trigger_edge_latches_part_and_recipe_from_the_same_write():
    seen = []
    hs = armed()
    assert hs.status_bits() & Status.READY
    events = hs.write_control(EN | TRIG, 42, 3, 1.0, lambda p, r: seen.append((p, r)) or True)
    assert events["accepted"] and seen == [(42, 3)]
    bits = hs.status_bits()
    assert bits & Status.TRIGGER_ACK and bits & Status.BUSY and not bits & Status.READY
    hs.write_control(EN, 42, 3, 1.1, accept_all)       # PLC drops TRIGGER
    assert not hs.status_bits() & Status.TRIGGER_ACK
    assert not hs.ready                                  # disarmed until the daemon re-arms
    hs.armed = True
    assert hs.ready


def test_triggers_while_not_ready_are_refused_and_counted():
    hs = Handshake()
    hs.write_control(TRIG, 1, 0, 0.0, accept_all)       # not enabled, not armed
    assert hs.counters.refused_triggers == 1 and not hs.trigger_ack
    hs.armed = True
    hs.write_control(EN | TRIG, 1, 0, 0.1, accept_all)  # TRIGGER still high: no new edge
    assert hs.counters.accepted_triggers == 0
    hs.write_control(EN, 1, 0, 0.2, accept_all)
    hs.write_control(EN | TRIG, 1, 0, 0.3, lambda p, r: False)  # the daemon declines
    assert hs.counters.refused_triggers == 2 and not hs.trigger_ack
    assert hs.status_values()["REFUSED_TRIGGERS"] == 2


def test_result_presented_acknowledged_blanked_then_next():
    hs = armed()
    hs.publish(result(1), 0.0)
    hs.publish(result(2), 0.0)
    v = hs.status_values()
    assert v["STATUS"] & Status.RESULT_VALID and v["RESULT_SEQ"] == 1
    assert v["RESULT_PART_ID"] == 1 and v["RESULTS_WAITING"] == 2
    hs.write_control(EN | ACK, 0, 0, 0.1, accept_all)
    v = hs.status_values()
    assert not v["STATUS"] & Status.RESULT_VALID
    assert v.get("VERDICT", 0) == 0                     # no stale pass to read
    assert v["RESULT_SEQ"] == 1                          # next one waits for ACK to drop
    hs.write_control(EN, 0, 0, 0.2, accept_all)
    v = hs.status_values()
    assert v["RESULT_SEQ"] == 2 and v["RESULT_PART_ID"] == 2


def test_queue_overrun_sets_fault_keeps_order_and_clears_on_clear_fault():
    hs = armed(depth=8)
    for part in range(1, 9):
        assert hs.publish(result(part), 0.0)
    assert not hs.ready                                  # full: no more triggers
    assert not hs.status_bits() & Status.FAULT
    assert not hs.publish(result(9), 0.0)
    bits = hs.status_bits()
    assert bits & Status.RESULT_OVERRUN and bits & Status.FAULT
    assert hs.fault_code() == FaultCode.RESULT_OVERRUN and hs.counters.overruns == 1
    order = []
    for _ in range(10):
        if hs.result_valid:
            order.append(hs.presented.part_id)
        hs.write_control(EN | ACK, 0, 0, 0.0, accept_all)
        hs.write_control(EN, 0, 0, 0.0, accept_all)
    assert order == list(range(1, 9))
    assert hs.status_bits() & Status.RESULT_OVERRUN      # latched until CLEAR_FAULT
    hs.write_control(EN | CLR, 0, 0, 0.0, accept_all)
    assert not hs.status_bits() & (Status.RESULT_OVERRUN | Status.FAULT)


def test_daemon_fault_code_wins_and_fail_safe_downgrades():
    hs = armed()
    hs.daemon_fault = int(FaultCode.CAMERA_LOST)
    assert hs.status_values()["FAULT_CODE"] == 100 and hs.status_bits() & Status.FAULT
    hs.publish(PlcResult(verdict=1, part_id=5), 0.0)     # a pass without a void ratio
    assert hs.presented.verdict == VerdictCode.NO_MEASUREMENT
    assert hs.presented.reasons == Reason.DEVICE_FAULT
    assert PlcResult(verdict=9).fail_safe().verdict == 4
    assert PlcResult.no_measurement(3, 1, 0).reasons == Reason.DEVICE_FAULT


def test_cycle_ms_is_measured_to_presentation_when_trigger_time_is_given():
    hs = armed()
    hs.publish(result(1), 0.0)
    hs.publish(result(2, trigger_time=10.0), 10.1)      # waits behind result 1
    hs.write_control(EN | ACK, 0, 0, 10.2, accept_all)
    hs.write_control(EN, 0, 0, 10.5, accept_all)
    assert math.isclose(hs.status_values()["CYCLE_MS"], 500.0)


ops = st.lists(st.one_of(
    st.tuples(st.just("w"), st.integers(0, 15), st.integers(0, 65535), st.integers(0, 65535)),
    st.tuples(st.just("p"), st.integers(0, 65535), st.integers(0, 5), st.booleans()),
    st.tuples(st.just("arm"), st.booleans(), st.just(0), st.just(0))), max_size=60)


@settings(max_examples=300, deadline=None)
@given(ops)
def test_random_sequences_keep_the_invariants(sequence):
    hs = Handshake(8)
    published, presented, last_seq = [], [], 0
    for i, (kind, a, b, c) in enumerate(sequence):
        if kind == "w":
            hs.write_control(a, b, c, float(i), lambda p, r: p % 2 == 0)
        elif kind == "p":
            if hs.publish(PlcResult(verdict=b, part_id=a, void_ratio=1.0, plc_triggered=c),
                          float(i)):
                published.append(a)
        else:
            hs.armed = a
        assert hs.held <= hs.queue_depth
        seq = hs.status_values()["RESULT_SEQ"]
        assert seq in (last_seq, (last_seq + 1) & 0xFFFF)  # +1 per presentation, never skips
        if seq != last_seq:
            presented.append(hs.presented.part_id)
            assert hs.presented.verdict in (1, 2, 3, 4)
        last_seq = seq
        if hs.ready:
            assert hs.control & EN and hs.armed and not hs.trigger_ack
    assert presented == published[:len(presented)]       # in order, nothing skipped


def test_arming_again_inside_the_trigger_callback_stands():
    hs = armed()

    def accept_and_rearm(part, recipe):
        hs.armed = True
        return True

    hs.write_control(EN | TRIG, 1, 0, 0.0, accept_and_rearm)
    assert hs.trigger_ack and hs.armed
    hs.write_control(EN, 1, 0, 0.1, accept_all)
    assert hs.ready
