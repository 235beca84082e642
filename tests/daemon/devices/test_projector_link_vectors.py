"""The projector link's framing in Python against the byte-exact vectors the bridge
firmware's tests read too (tests/vectors/projector_frames.json)."""
import json
from pathlib import Path

import pytest

from packscan.devices import projector_link as link

VECTORS = json.loads((Path(__file__).resolve().parents[2] / "vectors" /
                      "projector_frames.json").read_text())


def test_the_vectors_speak_this_link_version():
    assert VECTORS["link_version"] == link.LINK_VERSION


@pytest.mark.parametrize("vector", VECTORS["vectors"], ids=lambda v: v["name"])
def test_frames_encode_and_decode_byte_exact(vector):
    payload, wire = bytes.fromhex(vector["payload_hex"]), bytes.fromhex(vector["wire_hex"])
    assert link.encode_frame(vector["type"], payload) == wire
    side = link.HOST_TYPES if vector["type"] in link.HOST_TYPES else link.BRIDGE_TYPES
    decoder = link.FrameDecoder(side)
    frames = [item for b in wire for item in decoder.feed(bytes([b]))]
    assert frames == [link.Frame(vector["type"], payload)]


@pytest.mark.parametrize("vector", VECTORS["malformed"], ids=lambda v: v["name"])
def test_malformed_frames_are_faults_of_the_bridge_error_kind(vector):
    decoder = link.FrameDecoder(link.HOST_TYPES)
    items = decoder.feed(bytes.fromhex(vector["wire_hex"]))
    kind = {1: "CRC", 2: "length", 3: "type"}[vector["error"]]
    assert isinstance(items[0], link.FrameFault) and kind in items[0].text
    hello = link.encode_frame(link.TYPE_HELLO)
    assert decoder.feed(hello)[-1] == link.Frame(link.TYPE_HELLO, b"")


def test_info_vector_decodes():
    info = next(v for v in VECTORS["vectors"] if v["name"] == "info")
    assert link.BridgeInfo.decode(bytes.fromhex(info["payload_hex"])) == link.BridgeInfo(
        1, "1.0.0", "posix", 0x1A, 100, 0xDEADBEEF)
