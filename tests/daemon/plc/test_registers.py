"""The register map against the contract page, the float encoding, plc-map output."""
from __future__ import annotations

import json
import math

import pytest

from packscan.cli import main as cli
from packscan.plc import registers as r
from packscan.plc.faults import FAULTS, ActiveFaults, FaultCode, describe

# plc-interface.md, copied by hand: these addresses never move
CONTRACT_STATUS = {"HEARTBEAT": 0, "STATUS": 1, "FAULT_CODE": 2, "RESULT_SEQ": 3,
                   "RESULT_PART_ID": 4, "VERDICT": 5, "VERDICT_REASONS": 6, "RECIPE_ACTIVE": 7,
                   "VOID_RATIO": 8, "VOID_LIMIT": 10, "LENGTH_MM": 12, "WIDTH_MM": 14,
                   "HEIGHT_MM": 16, "BOX_VOLUME_CM3": 18, "OBJECT_VOLUME_CM3": 20,
                   "VOID_UNCERTAINTY": 22, "CYCLE_MS": 24, "FLOAT_TEST": 26}
CONTRACT_CONTROL = {"CONTROL": 100, "PART_ID": 101, "RECIPE_SELECT": 102, "GROSS_MASS_G": 103}
CONTRACT_STATUS_BITS = ["READY", "BUSY", "RESULT_VALID", "FAULT", "TRIGGER_ACK", "RECIPE_OK",
                        "SIMULATED", "RESULT_OVERRUN"]
CONTRACT_CONTROL_BITS = ["TRIGGER_ENABLE", "TRIGGER", "RESULT_ACK", "CLEAR_FAULT"]
# VERDICT_REASONS bits this map carries (6 and 7 are the acquisition's)
CONTRACT_REASON_BITS = {0: "VOID_RATIO_OVER_LIMIT", 1: "LAYERS_OVER_LIMIT", 2: "RECIPE_INVALID",
                        3: "OBJECT_NOT_FOUND", 4: "OUT_OF_VOLUME", 5: "DEVICE_FAULT",
                        8: "OTHER_REQUIREMENT"}


def test_addresses_match_the_contract_and_appended_ones_come_after():
    for name, addr in {**CONTRACT_STATUS, **CONTRACT_CONTROL}.items():
        assert r.address(name) == addr, name
        assert not r.REGISTERS[name].appended
    appended = [reg for reg in r.STATUS_REGISTERS if reg.appended]
    assert appended and min(reg.address for reg in appended) >= 28
    assert r.RESULT_SPAN == 28
    # no two registers overlap, blocks are contiguous
    spans = sorted((reg.address, reg.address + reg.size) for reg in r.STATUS_REGISTERS)
    assert all(a[1] == b[0] for a, b in zip(spans, spans[1:]))


def test_bits_match_the_contract():
    assert [b.name for b in r.REGISTERS["STATUS"].bits] == CONTRACT_STATUS_BITS
    assert [b.index for b in r.REGISTERS["STATUS"].bits] == list(range(8))
    control = [b.name for b in r.REGISTERS["CONTROL"].bits]
    # the contract's bits keep their numbers; bits added after them are appended
    assert control[:len(CONTRACT_CONTROL_BITS)] == CONTRACT_CONTROL_BITS
    assert [b.index for b in r.REGISTERS["CONTROL"].bits] == list(range(len(control)))
    assert control[len(CONTRACT_CONTROL_BITS):] == ["VERIFY_REQUEST"]
    reasons = {b.index: b.name for b in r.REGISTERS["VERDICT_REASONS"].bits}
    assert {i: reasons.get(i) for i in CONTRACT_REASON_BITS} == CONTRACT_REASON_BITS


@pytest.mark.parametrize("order, expected", [("big", [0x449A, 0x5000]),
                                             ("little", [0x5000, 0x449A])])
def test_float_test_raw_words_in_both_orders(order, expected):
    regs = r.encode_status({}, order)
    assert regs[26:28] == expected  # 1234.5 = 0x449A5000
    assert r.decode_status(regs, order)["FLOAT_TEST"] == 1234.5


def test_encode_decode_round_trip_and_edges():
    values = {"HEARTBEAT": 70000, "STATUS": 5, "VOID_RATIO": 12.25, "LENGTH_MM": 3e39}
    out = r.decode_status(r.encode_status(values, "little"), "little")
    assert out["HEARTBEAT"] == 70000 % 65536
    assert out["STATUS"] == 5 and out["VOID_RATIO"] == 12.25
    assert out["LENGTH_MM"] == math.inf  # beyond float32 range: inf, not an exception
    assert math.isnan(out["WIDTH_MM"])   # not given: NaN
    with pytest.raises(ValueError):
        r.encode_status({}, "middle")


def test_fault_table_is_complete_and_active_faults_keep_the_first():
    assert set(FAULTS) == set(FaultCode) - {FaultCode.NONE}
    assert describe(0).startswith("0 NONE") and "UNKNOWN" in describe(12345)
    active = ActiveFaults()
    active.raise_fault(FaultCode.CAMERA_LOST)
    active.raise_fault(FaultCode.STORE_WRITE_FAILED)
    active.raise_fault(FaultCode.CAMERA_LOST)
    assert active.current() == FaultCode.CAMERA_LOST
    active.clear(FaultCode.CAMERA_LOST)
    assert active.current() == FaultCode.STORE_WRITE_FAILED


def test_plc_map_markdown_and_json(capsys):
    assert cli(["plc-map"]) == 0
    text = capsys.readouterr().out
    for name in list(CONTRACT_STATUS) + list(CONTRACT_CONTROL) + ["REFUSED_TRIGGERS"]:
        assert f"| {name} |" in text
    assert "| 600 | RESULT_OVERRUN |" in text
    assert cli(["plc-map", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["protocol"] == "packscan-plc/1"
    assert {e["name"]: e["address"] for e in doc["status_block"]}["FLOAT_TEST"] == 26
    assert {e["name"] for e in doc["faults"]} >= {"CAMERA_LOST", "RESULT_OVERRUN"}
