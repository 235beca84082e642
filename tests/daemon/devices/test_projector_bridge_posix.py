"""The DLPC350 driver against the bridge firmware's posix build (the real bridge code
of firmware/core on a pty, a simulated DLPC350 I2C target behind it): the version check,
I2C faults injected on the simulated bus as one-line errors the driver recovers from,
and the station's wiring: the trigger board's projector pulses advance the controller
that the bridge programmed. Time is asserted on nothing but the bridge's own bounds."""
from __future__ import annotations

import pytest

from packscan.capture.patterns import gray_phase_sequence, with_flats
from packscan.devices import dlpc350 as d
from packscan.devices import projector_link as link
from packscan.devices.projector import DLPC350Projector, ProjectorError
from packscan.devices.projector_posix import STUCK_FOREVER, flash_spec, spawn_posix_bridge
from packscan.devices.sim_projector import flash_from_plan
from packscan.devices.trigger_board import SequenceDone, TriggerBoard, TriggerConfig

SEQ = with_flats(gray_phase_sequence("u", 912, 76, 4))


@pytest.fixture
def plan():
    return d.plan_sequence(SEQ, 8333, 10000)


@pytest.fixture
def bridge(posix_binary, plan):
    with spawn_posix_bridge(flash_from_plan(plan), binary=posix_binary) as running:
        yield running


@pytest.fixture
def projector(bridge):
    driver = DLPC350Projector.open(bridge.path, reply_timeout_ms=1000)
    yield driver
    driver.close()


def one_line_error(call) -> str:
    with pytest.raises(ProjectorError) as err:
        call()
    text = str(err.value)
    assert "\n" not in text
    return text


def test_open_checks_the_bridge_version(projector, bridge):
    info = projector.link.info
    assert info.link_version == link.LINK_VERSION
    assert (info.board, info.i2c_address, info.i2c_khz) == ("posix", 0x1A, 100)
    assert bridge.counters()["infos"] == "1"


def test_flash_spec_names_depth_and_patterns_per_image(plan):
    spec = flash_spec(flash_from_plan(plan))
    assert spec.split(",")[0] == f"0:{plan.images[0].bit_depth}:{len(plan.images[0].slots)}"


def test_absent_controller_is_a_one_line_error_then_works_again(projector, bridge, plan):
    bridge.fault("absent", 1)                     # the DLPC350 is off or unplugged
    text = one_line_error(projector.status)
    assert text == f"projector {bridge.path}: controller did not answer the bridge"
    bridge.fault("absent", 0)
    projector.program(plan)
    assert bridge.controller.running


def test_stuck_sda_is_recovered_and_the_driver_reprograms(projector, bridge, plan):
    projector.program(plan)
    bridge.fault("stuck-sda", 6)                  # a target cut off mid-byte
    bridge.power_cycle()                          # ... and its configuration lost
    projector.restart()                           # bus error -> reopen, program again
    counters = bridge.counters()
    assert counters["errors"].split(",")[4] == "1"            # one BRIDGE_ERROR 5
    assert (counters["recoveries"], counters["failed"]) == ("1", "0")
    assert int(counters["scl_pulses"]) >= 6
    assert bridge.controller.running
    assert bridge.controller.trigger().pattern == SEQ[0]


def test_bus_stuck_for_ever_is_a_one_line_bus_error(projector, bridge):
    bridge.fault("stuck-sda", STUCK_FOREVER)
    text = one_line_error(projector.status)
    assert text == f"projector {bridge.path}: controller bus (USB/I2C) error"
    assert bridge.counters()["failed"] == "1"


def test_clock_stretching_within_bounds_is_waited_for(projector, bridge, plan):
    bridge.fault("stretch-us", 100)               # per byte: 3.5 ms on the pattern LUT's 34
    projector.program(plan)
    assert bridge.controller.running
    assert bridge.counters()["timeouts"] == "0"


def test_clock_stretched_beyond_the_deadline_is_a_bus_error(projector, bridge):
    bridge.fault("stretch-us", 50000)
    assert "controller bus (USB/I2C) error" in one_line_error(projector.status)
    assert bridge.counters()["timeouts"] == "1"
    bridge.fault("stretch-us", 0)
    assert projector.check().hardware == 0x01


def test_not_ready_status_is_polled_and_data_nak_is_reported(projector, bridge):
    bridge.fault("busy", 4)
    assert projector.status().hardware == 0x01
    assert bridge.counters()["status_retries"] == "4"
    bridge.fault("nak-data", 2)
    text = one_line_error(lambda: projector.set_exposure_period(8333, 10000))
    assert text.endswith("controller bus (USB/I2C) error")


def test_a_command_without_an_i2c_form_is_refused_by_the_bridge(projector):
    text = one_line_error(lambda: projector.read(d.CMD_MAILBOX_DATA))
    assert text.endswith("command not supported by the bridge")


def test_trigger_board_pulses_advance_the_programmed_controller(bridge, projector, plan):
    """The station's wiring in one process: projector output -> TRIG_IN_1."""
    projector.program(plan)
    config = TriggerConfig(pattern_count=5, period_us=12000, exposure_us=5000,
                           pre_delay_us=400, post_delay_us=200, strobe_us=150)
    with TriggerBoard.open(bridge.trigger_port, timeout=10.0) as board:
        board.configure(config)
        board.arm("host")
        board.fire()
        while not isinstance(board.next_event(timeout=20.0), SequenceDone):
            pass
    assert bridge.controller.trigger().pattern == SEQ[5]      # five pulses were shown
    assert bridge.controller.state().triggers_ignored == 0
