"""Byte-exact DLPC350 packets, LUT words and bridge frames against the documented layout."""
import random

import pytest

from packscan.capture.patterns import FlatPattern, GrayPattern, PhasePattern, gray_phase_sequence, with_flats
from packscan.devices import dlpc350 as d
from packscan.devices import projector_link as link
from packscan.errors import PackscanError


def test_write_packet_layout():
    # [flags=reply wanted][seq][len=2 cmd bytes + 1 data][cmd lo][cmd hi][data]
    assert d.encode_command(0x1A1B, b"\x01", seq=5) == bytes.fromhex("40 05 03 00 1b 1a 01")


def test_read_packet_layout():
    assert d.encode_command(0x1A0A, seq=1, read=True) == bytes.fromhex("c0 01 02 00 0a 1a")


def test_write_without_reply_clears_bit6():
    assert d.encode_command(0x1A24, b"\x02", seq=0, reply=False) == bytes.fromhex("00 00 03 00 24 1a 02")


def test_exposure_period_packet():
    packet = d.encode_command(0x1A29, d.encode_exposure_period(8333, 10000), seq=0x0A)
    assert packet == bytes.fromhex("40 0a 0a 00 29 1a 8d 20 00 00 10 27 00 00")


def test_lut_config_is_zero_based():
    assert d.encode_lut_config(16, True, 16, 3) == bytes([15, 1, 15, 2])
    with pytest.raises(d.ProtocolError, match="entries 129 out of 1..128"):
        d.encode_lut_config(129, True, 1, 1)


def test_lut_entry_word_bits():
    entry = d.LutEntry(trigger=1, number=2, bit_depth=8, led=7, invert=False,
                       insert_black=True, buffer_swap=True)
    assert entry.word() == 0x067809
    assert entry.to_bytes() == bytes.fromhex("09 78 06")
    assert d.LutEntry.from_word(0x067809) == entry
    inverted = d.LutEntry(1, 23, 1, 4, invert=True, insert_black=True)
    assert inverted.word() == 1 | 23 << 2 | 1 << 8 | 4 << 12 | 1 << 16 | 1 << 17
    with pytest.raises(d.ProtocolError):
        d.LutEntry(1, 64, 1).word()


def test_decode_command_round_trip_and_bad_length():
    cmd = d.decode_command(d.encode_command(0x1A34, b"\x01\x02\x03", seq=9))
    assert (cmd.cmd, cmd.seq, cmd.data, cmd.read, cmd.reply_wanted) == (0x1A34, 9, b"\x01\x02\x03", False, True)
    with pytest.raises(d.ProtocolError, match="length field 5 but 3"):
        d.decode_command(bytes.fromhex("40 00 05 00 1b 1a 01"))


def test_reply_checks():
    req = d.decode_command(d.encode_command(0x1A0C, seq=7, read=True))
    ok = d.encode_reply(req, b"\x02")
    assert ok == bytes.fromhex("c0 07 01 00 02")
    assert d.decode_reply(ok, 0x1A0C, 7, read=True, expected_len=1).data == b"\x02"
    cases = [
        (d.encode_reply(req, b"\x02", nack=True), "refused 0x1A0C \\(main status\\) \\(NACK\\)"),
        (ok, "sequence byte 7 answers another command"),
        (ok[:3], "3 bytes, needs at least 4"),
        (ok + b"\x00", "length field 1 but 2 data bytes"),
    ]
    for packet, message in cases:
        with pytest.raises(d.ProtocolError, match=message):
            d.decode_reply(packet, 0x1A0C, 8 if "another" in message else 7, read=True, expected_len=1)
    with pytest.raises(d.ProtocolError, match="2 data bytes, expected 1"):
        d.decode_reply(d.encode_reply(req, b"\x02\x03"), 0x1A0C, 7, True, 1)


def test_validation_and_status_bits():
    v = d.Validation(0x15)
    assert v.errors == ["exposure or frame period settings are invalid",
                        "frame period and exposure differ by less than 230 µs"]
    assert v.warnings == ["continuous TRIG_OUT_1 request or overlapping black sectors"]
    assert d.Validation(0x80).busy
    assert d.Status(0x01, 0x01, 0x02).errors == [] and d.Status(0x01, 0x01, 0x02).sequencer_running
    assert d.Status(0xC0, 0x00, 0x01).errors == [
        "controller initialisation failed", "sequencer abort", "sequencer error",
        "internal memory test failed", "DMD parked"]


# ------------------------------------------------------------------ bridge framing
def test_crc16_check_value():
    assert link.crc16(b"123456789") == 0x29B1  # CRC-16/CCITT-FALSE check value


def test_frame_bytes():
    packet = d.encode_command(0x1A1B, b"\x01", seq=5)
    assert link.encode_frame(link.TYPE_COMMAND, packet) == bytes.fromhex(
        "a5 5a 01 07 00 40 05 03 00 1b 1a 01 e3 00")
    assert link.encode_frame(link.TYPE_BRIDGE_ERROR, b"\x04") == bytes.fromhex("a5 5a 8f 01 00 04 a2 fa")
    with pytest.raises(link.LinkError, match="exceeds 512"):
        link.encode_frame(1, bytes(513))


def test_decoder_resyncs_after_garbage_and_bad_crc():
    good = link.encode_frame(link.TYPE_REPLY, b"\x40\x01\x00\x00")
    corrupt = bytearray(good)
    corrupt[6] ^= 0xFF
    dec = link.FrameDecoder(link.BRIDGE_TYPES)
    out = dec.feed(b"\x00\x13\xa5" + bytes(corrupt) + good)
    assert isinstance(out[0], link.FrameFault) and "CRC" in out[0].text
    assert out[-1] == link.Frame(link.TYPE_REPLY, b"\x40\x01\x00\x00")


def test_decoder_byte_by_byte_and_oversized_length():
    good = link.encode_frame(link.TYPE_FORWARDED)
    dec = link.FrameDecoder(link.BRIDGE_TYPES)
    items = [item for b in good for item in dec.feed(bytes([b]))]
    assert items == [link.Frame(link.TYPE_FORWARDED, b"")]
    out = dec.feed(b"\xa5\x5a\x81\xff\xff" + good)
    assert isinstance(out[0], link.FrameFault) and "65535 exceeds 512" in out[0].text
    assert out[-1] == link.Frame(link.TYPE_FORWARDED, b"")


def test_decoder_memory_is_bounded_under_noise():
    rng = random.Random(1)
    dec = link.FrameDecoder(link.BRIDGE_TYPES)
    for _ in range(200):
        dec.feed(bytes(rng.randrange(256) for _ in range(97)))
        assert len(dec.buffer) <= link.HEADER + link.MAX_PAYLOAD + 2


# ------------------------------------------------------------- pattern -> flash map
def test_plan_maps_phase_to_8bit_and_gray_to_1bit_planes():
    seq = with_flats(gray_phase_sequence("u", 912, 76, 4, inverted_too=True))
    plan = d.plan_sequence(seq, 8333, 10000)
    assert [img.bit_depth for img in plan.images] == [8, 8, 1]
    assert plan.image_lut == (0, 1, 2)
    phase = plan.entries[:4]
    assert [(e.number, e.bit_depth, e.buffer_swap) for e in phase] == [
        (0, 8, True), (1, 8, False), (2, 8, False), (0, 8, True)]
    gray = plan.entries[4:14]
    # each inverted Gray image reuses its positive plane with the invert bit
    assert [(e.number, e.invert) for e in gray] == [(b, inv) for b in range(5) for inv in (False, True)]
    white, black = plan.entries[14:]
    assert (white.number, white.invert, black.number, black.invert) == (5, False, 5, True)
    assert all(e.trigger == d.TRIGGER_EXTERNAL_POSITIVE and e.insert_black for e in plan.entries)


def test_plan_first_image_offset_and_refusals():
    seq = [PhasePattern("u", 32.0, 4, s) for s in range(4)]
    plan = d.plan_sequence(seq, 8333, 9000, first_image=10)
    assert plan.image_lut == (10, 11)
    with pytest.raises(PackscanError, match="below the 8333 µs minimum for 8-bit"):
        d.plan_sequence(seq, 5000, 9000)
    with pytest.raises(PackscanError, match="must exceed the exposure 8333 µs by at least 230"):
        d.plan_sequence(seq, 8333, 8400)
    with pytest.raises(PackscanError, match="exceed the DLPC350 LUT"):
        d.plan_sequence(seq * 33, 8333, 9000)
    with pytest.raises(PackscanError, match="empty"):
        d.plan_sequence([], 8333, 9000)


def test_rendered_flash_images_hold_the_patterns():
    seq = [PhasePattern("u", 16.0, 4, 0), GrayPattern("u", 2, 0, 8.0), GrayPattern("u", 2, 1, 8.0),
           FlatPattern("white")]
    plan = d.plan_sequence(seq, 8333, 9000)
    phase_img = d.render_flash_image(plan.images[0], (32, 4))
    assert phase_img[0, 0, 1] == 255 and phase_img[0, 8, 1] == 0  # green channel, cos peak/trough
    bits = d.render_flash_image(plan.images[1], (32, 4))
    green = bits[0, :, 1]
    assert list((green >> 0) & 1) == [0] * 16 + [1] * 16           # Gray MSB: stripes 2,3
    assert list((green >> 1) & 1) == [0] * 8 + [1] * 16 + [0] * 8  # Gray bit 1
    assert all((green >> 2) & 1)                                   # white plane
