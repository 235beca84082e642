"""The simulated DLPC350 refuses what a real one would and plays the sequence per pulse."""
import pytest

from packscan.capture.patterns import gray_phase_sequence, with_flats
from packscan.devices import dlpc350 as d
from packscan.devices.sim_projector import SimDLPC350, flash_from_plan

SEQ = with_flats(gray_phase_sequence("u", 912, 76, 4, inverted_too=True))


class Host:
    """Sends packets straight to the controller model (no pty)."""

    def __init__(self, plan):
        self.sim = SimDLPC350(flash_from_plan(plan))
        self.seq = 0

    def send(self, cmd, data=b"", read=False):
        self.seq = self.seq % 255 + 1
        reply = self.sim.handle(d.encode_command(cmd, data, self.seq, read=read))
        flags, seq, length = reply[0], reply[1], int.from_bytes(reply[2:4], "little")
        assert seq == self.seq and length == len(reply) - 4
        return not flags & d.FLAG_NACK, reply[4:]

    def program(self, plan, exposure=None, period=None, entries=None, images=None):
        ops = [(d.CMD_START_STOP, b"\x00"), (d.CMD_DISPLAY_MODE, b"\x01"),
               (d.CMD_PATTERN_SOURCE, b"\x03"), (d.CMD_TRIGGER_MODE, b"\x01"),
               (d.CMD_EXPOSURE_PERIOD, d.encode_exposure_period(exposure or plan.exposure_us,
                                                                period or plan.period_us)),
               (d.CMD_MAILBOX_CONTROL, b"\x01"), (d.CMD_MAILBOX_ADDRESS, b"\x00"),
               (d.CMD_MAILBOX_DATA, bytes(images or plan.image_lut)),
               (d.CMD_MAILBOX_CONTROL, b"\x02"), (d.CMD_MAILBOX_ADDRESS, b"\x00"),
               (d.CMD_MAILBOX_DATA, b"".join(e.to_bytes() for e in (entries or plan.entries))),
               (d.CMD_MAILBOX_CONTROL, b"\x00"),
               (d.CMD_LUT_CONFIG, d.encode_lut_config(len(entries or plan.entries), plan.repeat,
                                                      1, len(images or plan.image_lut)))]
        for cmd, data in ops:
            assert self.send(cmd, data)[0], self.sim.refusals

    def validate(self):
        assert self.send(d.CMD_VALIDATE, b"\x00")[0]
        while True:
            value = self.send(d.CMD_VALIDATE, read=True)[1][0]
            if not value & d.VALIDATION_BUSY:
                return value


@pytest.fixture
def plan():
    return d.plan_sequence(SEQ, 8333, 10000)


def test_start_without_validate_is_refused(plan):
    host = Host(plan)
    host.program(plan)
    ok, _ = host.send(d.CMD_START_STOP, b"\x02")
    assert not ok and "not passed validation" in host.sim.refusals[-1]
    assert host.send(d.CMD_HW_STATUS, read=True)[1][0] & 0x80  # sequencer error flagged
    assert host.validate() == 0
    assert host.send(d.CMD_START_STOP, b"\x02")[0]
    assert host.send(d.CMD_MAIN_STATUS, read=True)[1] == b"\x02"


def test_configuration_change_needs_a_new_validation(plan):
    host = Host(plan)
    host.program(plan)
    host.validate()
    host.send(d.CMD_EXPOSURE_PERIOD, d.encode_exposure_period(8333, 10000))
    assert not host.send(d.CMD_START_STOP, b"\x02")[0]


def test_exposure_constraints_set_validation_bits(plan):
    host = Host(plan)
    host.program(plan, exposure=4000, period=10000)      # below the 8-bit minimum
    assert host.validate() & 0x01
    host.program(plan, exposure=8333, period=8400)       # black fill needs 230 µs
    assert host.validate() & 0x10
    host.program(plan, exposure=12000, period=10000)     # exposure above the period
    assert host.validate() & 0x01
    assert not host.send(d.CMD_START_STOP, b"\x02")[0]


def test_bad_lut_contents_set_the_pattern_bit(plan):
    host = Host(plan)
    bad = list(plan.entries)
    bad[1] = d.LutEntry(1, 3, 8, buffer_swap=False)         # 8-bit pattern number 3 > 2
    host.program(plan, entries=bad)
    assert host.validate() & 0x02
    no_swap = [d.LutEntry(1, 0, 8)] + list(plan.entries[1:])  # first entry loads no image
    host.program(plan, entries=no_swap)
    assert host.validate() & 0x02
    host.program(plan, images=[0, 1, 9])                      # image 9 is not in flash
    assert host.validate() & 0x02


def test_missing_black_before_triggered_pattern_is_flagged(plan):
    host = Host(plan)
    entries = [d.LutEntry(e.trigger, e.number, e.bit_depth, e.led, e.invert, False, e.buffer_swap)
               for e in plan.entries]
    host.program(plan, entries=entries)
    assert host.validate() & 0x08


def test_protocol_refusals(plan):
    host = Host(plan)
    assert not host.send(0x1A99, b"\x00")[0] and "unknown command" in host.sim.refusals[-1]
    assert not host.send(d.CMD_EXPOSURE_PERIOD, b"\x00" * 7)[0]
    assert "needs 8 data bytes, got 7" in host.sim.refusals[-1]
    assert not host.send(d.CMD_HW_STATUS, b"\x00")[0] and "read-only" in host.sim.refusals[-1]
    assert not host.send(d.CMD_DISPLAY_MODE, b"\x02")[0]
    assert not host.send(d.CMD_MAILBOX_DATA, b"\x00\x00\x00")[0]   # no mailbox open
    host.send(d.CMD_MAILBOX_CONTROL, b"\x02")
    assert not host.send(d.CMD_MAILBOX_ADDRESS, bytes([128]))[0]
    host.send(d.CMD_MAILBOX_ADDRESS, bytes([127]))
    assert not host.send(d.CMD_MAILBOX_DATA, bytes(6))[0]           # entries 127..128
    assert "beyond 128" in host.sim.refusals[-1]
    assert not host.send(d.CMD_MAILBOX_DATA, bytes(4))[0]           # not whole entries


def test_configuration_while_running_is_refused(plan):
    host = Host(plan)
    host.program(plan)
    host.validate()
    host.send(d.CMD_START_STOP, b"\x02")
    assert not host.send(d.CMD_TRIGGER_MODE, b"\x01")[0]
    assert "stop the pattern sequence first" in host.sim.refusals[-1]


def test_each_pulse_shows_the_next_pattern_and_repeat_wraps(plan):
    host = Host(plan)
    host.program(plan)
    host.validate()
    assert host.sim.trigger() is None                 # not started: nothing displayed
    host.send(d.CMD_START_STOP, b"\x02")
    shown = [host.sim.trigger() for _ in range(len(SEQ) + 2)]
    assert [s.pattern for s in shown[:len(SEQ)]] == SEQ
    assert [s.pattern for s in shown[len(SEQ):]] == SEQ[:2]
    assert [s.image for s in shown[:5]] == [0, 0, 0, 1, 2]


def test_single_run_stops_after_the_last_pattern():
    plan = d.plan_sequence(SEQ[:4], 8333, 10000, repeat=False)
    host = Host(plan)
    host.program(plan)
    host.validate()
    host.send(d.CMD_START_STOP, b"\x02")
    assert all(host.sim.trigger() is not None for _ in range(4))
    assert host.sim.trigger() is None and not host.sim.running
