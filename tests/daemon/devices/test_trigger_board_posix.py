"""The Python client against the posix build of the firmware on a pty: the same
portable core as the STM32 image, with simulated clock and GPIO.

Timing is asserted on the board's own microsecond schedule (FRAME events and the
GPIO log's planned times), never on the wall clock."""

from __future__ import annotations

from pathlib import Path

import pytest

from packscan.devices.trigger_board import (
    ArmSource,
    Boot,
    Fault,
    Frame,
    PartDetected,
    SequenceDone,
    TriggerBoard,
    TriggerBoardError,
    TriggerBoardLinkLost,
    TriggerBoardRefused,
    TriggerConfig,
)
from packscan.devices.trigger_launch import spawn_posix_board
from packscan.devices.trigger_protocol import (
    OUT_CAMERA_A,
    OUT_PROJECTOR,
    START_LEAD_US,
    BoardId,
    BoardState,
    DoneStatus,
    FaultCode,
    MsgType,
    NakReason,
)

CONFIG = TriggerConfig(pattern_count=6, period_us=12000, exposure_us=5000, pre_delay_us=400,
                       post_delay_us=200, strobe_us=150, debounce_us=1000)


@pytest.fixture
def board(posix_binary, tmp_path):
    with spawn_posix_board(posix_binary, gpio_log=tmp_path / "gpio.log") as sim, \
            TriggerBoard.open(sim.port, timeout=10.0) as client:
        client.gpio_log = sim.gpio_log
        yield client


def _sequence_events(board: TriggerBoard) -> list:
    events = []
    while not events or not isinstance(events[-1], SequenceDone):
        event = board.next_event(timeout=20.0)
        assert event is not None, f"events so far: {events}"
        if not isinstance(event, Boot):
            events.append(event)
    return events


def _gpio_edges(log: Path) -> list[tuple[int, int, int]]:
    """(planned_us, set, clear) per logged output edge."""
    edges = []
    for line in log.read_text().splitlines():
        planned, _actual, set_, clear, _level = line.split()
        edges.append((int(planned), int(set_[4:], 16), int(clear[6:], 16)))
    return edges


def test_hello_configure_arm_fire_gives_frames_on_the_exact_schedule(board):
    hello = board.hello()
    assert hello.protocol_version == 1
    assert hello.board == BoardId.POSIX
    assert hello.start_lead_us == START_LEAD_US
    board.configure(CONFIG)
    board.arm(ArmSource.HOST)
    sequence = board.fire()
    events = _sequence_events(board)
    frames = [e for e in events if isinstance(e, Frame)]
    assert [f.index for f in frames] == list(range(CONFIG.pattern_count))
    assert {f.sequence for f in frames} == {sequence}
    t0 = frames[0].start_us - CONFIG.pre_delay_us
    assert [f.start_us for f in frames] == [CONFIG.exposure_start_us(t0, i) for i in range(6)]
    done = events[-1]
    assert done == SequenceDone(sequence, 6, DoneStatus.COMPLETE,
                                t0 + 5 * CONFIG.period_us + 400 + 5000 + 200)
    # The simulated pins saw every edge, in order, at the planned microsecond.
    expected = []
    for i in range(CONFIG.pattern_count):
        start = t0 + i * CONFIG.period_us
        expected += [(start, OUT_PROJECTOR, 0), (start + 150, 0, OUT_PROJECTOR),
                     (start + 400, OUT_CAMERA_A, 0), (start + 5400, 0, OUT_CAMERA_A)]
    assert _gpio_edges(board.gpio_log) == expected
    status = board.status()
    assert status.state == BoardState.ARMED
    assert (status.sequences, status.frames) == (1, 6)


def test_refused_commands_are_one_line_errors_and_the_board_stays_up(board):
    with pytest.raises(TriggerBoardError, match=r"FIRE refused: NOT_CONFIGURED$"):
        board.fire()
    board.configure(CONFIG)
    with pytest.raises(TriggerBoardError, match=r"FIRE refused: NOT_ARMED$"):
        board.fire()
    board.arm("host")
    board.fire()
    with pytest.raises(TriggerBoardRefused, match=r"FIRE refused: BUSY$") as refused:
        board.fire()
    assert (refused.value.command, refused.value.reason) == (MsgType.FIRE, NakReason.BUSY)
    _sequence_events(board)
    # Garbage on the line: NAKed and counted by the board, never fatal.
    board._write(b"\x07\x11\x22\x00" + b"\x55" * 200 + b"\x00")
    assert board.hello().board == BoardId.POSIX
    assert board.status().rx_bad == 2


def test_abort_mid_sequence_stops_the_outputs(board):
    slow = TriggerConfig(pattern_count=40, period_us=50000, exposure_us=20000)
    board.configure(slow)
    board.arm("host")
    board.fire()
    first = board.wait_for(Frame, timeout=20.0)
    assert first.index == 0
    assert board.abort() is True
    events = _sequence_events(board)
    done = events[-1]
    assert done.status == DoneStatus.ABORTED
    assert done.frames < slow.pattern_count
    assert board.status().state == BoardState.IDLE
    edges = _gpio_edges(board.gpio_log)
    assert edges[-1][2] != 0  # the last write drove outputs low


def test_photo_eye_part_triggers_a_sequence_on_schedule(board):
    config = TriggerConfig(pattern_count=4, period_us=15000, exposure_us=5000,
                           pre_delay_us=400, debounce_us=0)
    board.configure(config)
    board.arm(ArmSource.PHOTO_EYE)
    board.sim_input(photo_eye=True)
    events = _sequence_events(board)
    parts = [e for e in events if isinstance(e, PartDetected)]
    frames = [e for e in events if isinstance(e, Frame)]
    assert [p.part for p in parts] == [1]
    t0 = frames[0].start_us - config.pre_delay_us
    assert t0 >= parts[0].time_us + START_LEAD_US
    assert [f.start_us for f in frames] == [config.exposure_start_us(t0, i) for i in range(4)]
    assert events[-1].status == DoneStatus.COMPLETE
    assert board.status().state == BoardState.ARMED  # ready for the next part


def test_encoder_delay_and_a_part_arriving_while_waiting(board):
    config = TriggerConfig(pattern_count=2, period_us=10000, exposure_us=3000,
                           debounce_us=0, encoder_delay=500)
    board.configure(config)
    board.arm(ArmSource.ENCODER)
    board.sim_input(photo_eye=True)
    assert board.wait_for(PartDetected).part == 1
    assert board.status().state == BoardState.WAIT_ENCODER
    board.sim_input(photo_eye=False)
    board.sim_input(photo_eye=True)  # the next part before the first was captured
    board.sim_input(photo_eye=False, encoder_delta=499)
    assert board.status().state == BoardState.WAIT_ENCODER
    board.sim_input(photo_eye=False, encoder_delta=1)  # the belt has moved far enough
    events = _sequence_events(board)
    faults = [e for e in events if isinstance(e, Fault)]
    assert [(f.code, f.detail) for f in faults] == [(FaultCode.RETRIGGER_BUSY, 2)]
    assert [e.index for e in events if isinstance(e, Frame)] == [0, 1]
    assert events[-1].status == DoneStatus.COMPLETE
    assert board.status().retriggers == 1


def test_missing_projector_feedback_faults_the_sequence(posix_binary):
    config = TriggerConfig(pattern_count=3, period_us=10000, exposure_us=2000, flags=1)
    with spawn_posix_board(posix_binary, projector_feedback=False) as sim, \
            TriggerBoard.open(sim.port, timeout=10.0) as board:
        board.configure(config)
        board.arm("host")
        board.fire()
        events = _sequence_events(board)
    faults = [e for e in events if isinstance(e, Fault)]
    assert [f.code for f in faults] == [FaultCode.FEEDBACK_MISSING]
    assert faults[0].detail == 0
    assert events[-1].status == DoneStatus.FAULT


def test_a_board_that_goes_away_raises_link_lost_not_a_traceback(posix_binary):
    sim = spawn_posix_board(posix_binary)
    board = TriggerBoard.open(sim.port, timeout=5.0)
    assert board.hello().board == BoardId.POSIX
    sim.close()  # the process ends and its pty disappears
    with pytest.raises(TriggerBoardError) as lost:
        for _ in range(3):
            board.status()
    assert isinstance(lost.value, TriggerBoardLinkLost)
    assert "failed" in str(lost.value)
    assert "\n" not in str(lost.value) and str(lost.value).startswith("trigger board ")
    board.close()


def test_launch_problems_are_one_line_errors(tmp_path):
    from packscan.devices.trigger_launch import LaunchError

    with pytest.raises(LaunchError, match="posix trigger board not built"):
        spawn_posix_board(tmp_path / "missing")
    not_executable = tmp_path / "board"
    not_executable.write_text("")
    with pytest.raises(LaunchError, match=r"board: cannot start: Permission denied"):
        spawn_posix_board(not_executable)


def test_python_config_check_agrees_with_the_firmware(board):
    """TriggerConfig.problems() and the firmware's CONFIGURE check accept the same set."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    from packscan.devices.trigger_board import TriggerBoardRefused

    near = st.sampled_from([0, 1, 5, 9, 10, 11, 100, 190, 195, 200, 210, 5000, 5190, 5200,
                            8000, 999_999, 1_000_000, 1_000_001])

    @settings(max_examples=300, deadline=None, suppress_health_check=list(HealthCheck))
    @given(count=st.integers(0, 66), outputs=st.integers(0, 9), flags=st.integers(0, 2),
           strobe=near, pre=near, exposure=near, post=near, period=near,
           debounce=near, encoder=near)
    def agree(count, outputs, flags, strobe, pre, exposure, post, period, debounce, encoder):
        config = TriggerConfig(pattern_count=count, period_us=period, exposure_us=exposure,
                               pre_delay_us=pre, post_delay_us=post, strobe_us=strobe,
                               outputs=outputs, flags=flags, debounce_us=debounce,
                               encoder_delay=encoder)
        try:
            board._request(MsgType.CONFIGURE, config, object)  # bypasses the local check
            accepted = True
        except TriggerBoardRefused as err:
            assert err.reason == NakReason.BAD_VALUE
            accepted = False
        assert accepted == (config.problems() == []), config

    agree()
