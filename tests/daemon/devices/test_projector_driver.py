"""The DLPC350 driver over a real pty against both simulated bridges: the Python twin of
bridge and controller (sim_projector) and the bridge firmware's posix build in front of
its simulated DLPC350 I2C target (projector_posix); and against malformed replies (every
fault is one line, nothing hangs)."""
import dataclasses
import random

import pytest

from packscan.capture.patterns import gray_phase_sequence, with_flats
from packscan.config.schema import validate
from packscan.devices import dlpc350 as d
from packscan.devices import projector_link as link
from packscan.devices.projector import PROJECTOR_SCHEMA, DLPC350Projector, ProjectorError
from packscan.devices.projector_posix import spawn_posix_bridge
from packscan.devices.sim_projector import SimDLPC350, SimProjectorBridge, flash_from_plan

SEQ = with_flats(gray_phase_sequence("u", 912, 76, 4))


def start_bridge(kind: str, plan: d.SequencePlan, request):
    """The Python twin, or the firmware's bridge code on the posix board."""
    if kind == "twin":
        return SimProjectorBridge(SimDLPC350(flash_from_plan(plan))).start()
    request.getfixturevalue("posix_binary")
    return spawn_posix_bridge(flash_from_plan(plan))


@pytest.fixture(params=["twin", "posix"])
def rig(request):
    plan = d.plan_sequence(SEQ, 8333, 10000)
    bridge = start_bridge(request.param, plan, request)
    projector = DLPC350Projector.open(bridge.path, reply_timeout_ms=1000)
    yield plan, bridge, projector
    projector.close()
    bridge.close()


def test_program_validate_start_and_trigger_over_pty(rig):
    plan, bridge, projector = rig
    projector.program(plan)
    sim = bridge.controller
    assert sim.display_mode == d.DISPLAY_PATTERN and sim.source == d.SOURCE_FLASH
    assert sim.trigger_mode == d.TRIGGER_MODE_EXTERNAL and sim.running
    assert projector.exposure_period() == (8333, 10000)
    assert projector.check().sequencer_running
    assert [sim.trigger().pattern for _ in SEQ] == SEQ
    projector.restart()                                  # next part: from the first pattern
    assert sim.trigger().pattern == SEQ[0]
    assert sim.refusals == []


def test_validation_failure_refuses_start(rig):
    plan, bridge, projector = rig
    bad = dataclasses.replace(plan, exposure_us=9900)   # period - exposure < 230 µs
    with pytest.raises(ProjectorError) as err:
        projector.program(bad)
    message = str(err.value)
    assert "\n" not in message and "validation failed (0x10)" in message
    assert "differ by less than 230" in message
    assert not bridge.controller.running
    with pytest.raises(ProjectorError, match="start refused: the pattern sequence has not passed"):
        projector.start()


def test_load_sequence_plans_and_programs(rig):
    _, bridge, projector = rig
    plan = projector.load_sequence(SEQ, 8333, 10000)
    assert bridge.controller.entries() == list(plan.entries)


def test_vanished_bridge_is_one_line(rig):
    _, bridge, projector = rig
    bridge.close()                                    # the cable is pulled
    projector.reply_timeout_s = 0.05
    with pytest.raises(ProjectorError) as err:
        projector.status()
    text = str(err.value)
    assert "\n" not in text and text.startswith(f"projector {bridge.path}: ")
    assert "write failed" in text or "read failed" in text or "no reply within 50 ms" in text


def test_open_missing_port_is_one_line():
    with pytest.raises(ProjectorError, match="cannot open"):
        DLPC350Projector.open("/dev/packscan-no-such-projector")


class ScriptedPort:
    """A serial port whose reads return a scripted answer, then nothing."""

    def __init__(self, answer: bytes):
        self.answer = answer
        self.written = b""

    def reset_input_buffer(self):
        pass

    def write(self, data):
        self.written += data

    def read(self, n):
        out, self.answer = self.answer[:n], self.answer[n:]
        return out

    def close(self):
        pass


def driver(answer: bytes) -> DLPC350Projector:
    return DLPC350Projector(link.SerialLink(ScriptedPort(answer), "fake"), reply_timeout_s=0.02)


def reply_frame(payload: bytes, frame_type=link.TYPE_REPLY) -> bytes:
    return link.encode_frame(frame_type, payload)


@pytest.mark.parametrize("answer, message", [
    (b"", "no reply within 20 ms"),
    (reply_frame(bytes.fromhex("c0 01 01 00")), "length field 1 but 0 data bytes"),
    (reply_frame(bytes.fromhex("c0 09 01 00 01")), "sequence byte 9 answers another command"),
    (reply_frame(bytes.fromhex("e0 01 00 00")), "refused 0x1A0A (hardware status) (NACK)"),
    (reply_frame(bytes.fromhex("c0 01 02 00 01 01")), "2 data bytes, expected 1"),
    (reply_frame(bytes.fromhex("40 01 01 00 01")), "read flag False does not match"),
    (reply_frame(b"", link.TYPE_FORWARDED), "got no controller reply"),
    (reply_frame(b"\x04", link.TYPE_BRIDGE_ERROR), "controller did not answer the bridge"),
    (reply_frame(b"\x63", link.TYPE_BRIDGE_ERROR), "unknown bridge error 63"),
    (reply_frame(bytes.fromhex("c0 01 01 00 01"))[:-1] + b"\x00", "bad reply frame: frame CRC"),
    (b"\xa5\x5a\x81\x00\x7f", "bad reply frame: frame length 32512 exceeds 512"),
    (b"\xa5\x5a\x42\x00\x00", "bad reply frame: unexpected frame type 0x42"),
])
def test_malformed_replies_are_one_line_errors(answer, message):
    with pytest.raises(ProjectorError) as err:
        driver(answer).read(d.CMD_HW_STATUS)
    text = str(err.value)
    assert text.startswith("projector fake: ") and "\n" not in text
    assert message in text


def test_fuzzed_replies_never_hang_or_leak_other_exceptions():
    rng = random.Random(7)
    good = reply_frame(bytes.fromhex("c0 01 01 00 01"))
    for _ in range(300):
        kind = rng.randrange(3)
        if kind == 0:
            answer = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 40)))
        elif kind == 1:
            answer = bytearray(good)
            answer[rng.randrange(len(answer))] ^= 1 << rng.randrange(8)
            answer = bytes(answer)
        else:
            payload = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 12)))
            answer = reply_frame(payload, rng.choice(link.BRIDGE_TYPES))
        try:
            driver(answer).read(d.CMD_HW_STATUS)
        except ProjectorError as err:
            assert "\n" not in str(err)


def test_projector_schema_defaults_and_ranges():
    value, errors = validate({}, PROJECTOR_SCHEMA, "appliance.toml")
    assert errors == [] and value["port"] == "/dev/packscan-projector"
    _, errors = validate({"exposure_us": 100, "baudrate": 1234, "colour": 1}, PROJECTOR_SCHEMA,
                         "appliance.toml")
    assert any("exposure_us: 100 is out of range" in e for e in errors)
    assert any("baudrate: 1234 is not allowed" in e for e in errors)
    assert any("colour: unknown key" in e for e in errors)


def test_restart_recovers_a_controller_that_lost_its_configuration(rig):
    plan, bridge, projector = rig
    projector.program(plan)
    bridge.power_cycle()                                       # all state gone
    projector.restart()                                        # start NACK -> reprogram
    assert bridge.controller.running
    assert bridge.controller.trigger().pattern == SEQ[0]


def test_restart_without_a_plan_raises(rig):
    _, bridge, projector = rig
    with pytest.raises(ProjectorError, match="start refused"):
        projector.restart()


def test_version(rig):
    _, _, projector = rig
    assert projector.version()["application"] == "3.0.0"


def checked_link(answer: bytes) -> link.SerialLink:
    return link.SerialLink(ScriptedPort(answer), "fake", hello_timeout_s=0.02)


def test_bridge_of_this_link_version_is_accepted():
    info = checked_link(reply_frame(link.encode_info(1, (1, 2, 3), 0x1B, 400, 0xCAFE),
                                    link.TYPE_INFO)).check_bridge()
    assert info == link.BridgeInfo(1, "1.2.3", "stm32f4", 0x1B, 400, 0xCAFE)


@pytest.mark.parametrize("answer, message", [
    (reply_frame(link.encode_info(1, link_version=2), link.TYPE_INFO),
     "bridge speaks link version 2, this daemon speaks 1: incompatible bridge firmware 1.0.0"),
    (reply_frame(b"\x03", link.TYPE_BRIDGE_ERROR),
     "unknown frame type at the bridge (to HELLO: is this a packscan projector bridge"),
    (b"", "no reply within 20 ms (to HELLO"),
    (reply_frame(b"\x01\x02", link.TYPE_INFO), "bridge INFO of 2 bytes, expected 12"),
    (reply_frame(b"", link.TYPE_FORWARDED), "answered HELLO with frame type 0x80, not INFO"),
])
def test_incompatible_bridge_is_refused_in_one_line(answer, message):
    with pytest.raises(link.LinkError) as err:
        checked_link(answer).check_bridge()
    text = str(err.value)
    assert text.startswith("projector fake: ") and "\n" not in text
    assert message in text


def test_open_refuses_a_port_that_is_no_bridge(tmp_path):
    """A pty nobody answers on: the HELLO times out, and open says so in one line."""
    import os
    import tty

    master, slave = os.openpty()
    tty.setraw(slave)
    try:
        with pytest.raises(ProjectorError) as err:
            DLPC350Projector.open(os.ttyname(slave), reply_timeout_ms=50)
        assert "no reply within 50 ms (to HELLO" in str(err.value)
    finally:
        os.close(master)
        os.close(slave)


def test_twin_refuses_what_the_bridge_firmware_cannot_forward(rig):
    _, _, projector = rig
    with pytest.raises(ProjectorError, match="command not supported by the bridge$"):
        projector.read(d.CMD_MAILBOX_DATA)
    with pytest.raises(ProjectorError, match="command not supported by the bridge$"):
        projector.command(0x1A99, b"\x00")
