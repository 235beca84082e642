"""A part result as the PLC and the store see it: units, NaN for unknown figures,
VERDICT 4 results carry their reasons."""
import math

from packscan.station.cycle import PartResult, Trigger
from packscan.station.line import plc_result
from packscan.station.recording import result_record

MEASUREMENT = {"box": {"length": 240.0, "width": 160.0, "height": 130.0, "volume": 4992000.0},
               "volume": 4990000.0}
VERDICT = {"result": "fail", "reasons": ["void_ratio_over_limit"], "sku": "TEA-GIFT-250",
           "void_ratio": 34.9, "limit": 30.0, "uncertainty": 0.6}


def test_judged_result_registers_and_record():
    t = Trigger(4, 1234, 1, "plc", 10.0)
    r = PartResult(t, 2, 1, VERDICT, MEASUREMENT, cycle_ms=210.0, acquire_ms=150.0,
                   measure_ms=60.0)
    p = plc_result(r)
    assert (p.verdict, p.reasons, p.part_id, p.recipe_index) == (2, 1, 1234, 1)
    assert (p.length_mm, p.width_mm, p.height_mm) == (240.0, 160.0, 130.0)
    assert p.box_volume_cm3 == 4992.0 and p.object_volume_cm3 == 4990.0
    assert (p.void_ratio, p.void_limit, p.void_uncertainty) == (34.9, 30.0, 0.6)
    assert p.trigger_time == 10.0 and p.plc_triggered
    rec = result_record(r)
    assert rec["part_id"] == 1234 and rec["sequence"] == 4 and rec["verdict"] == 2
    assert rec["recipe"] == "TEA-GIFT-250" and rec["reasons"] == ["void_ratio_over_limit"]
    assert rec["figures"]["box_volume_mm3"] == 4992000.0 and rec["cycle_ms"] == 210.0


def test_no_measurement_result_is_nan_with_reasons():
    t = Trigger(5, 0, 3, "photo_eye", 11.0)
    r = PartResult(t, 4, 1 << 5, {"result": "invalid", "reasons": ["device_fault"]},
                   None, fault_code=101, message="camera cam0: 10 frames for 14 pulses")
    p = plc_result(r)
    assert p.verdict == 4 and p.reasons == 32 and p.part_id == 0 and not p.plc_triggered
    assert all(math.isnan(x) for x in (p.void_ratio, p.length_mm, p.box_volume_cm3))
    rec = result_record(r)
    assert rec["verdict"] == 4 and rec["fault_code"] == 101 and rec["figures"].keys() <= {
        "acquire_ms", "measure_ms"}
    assert rec["message"].startswith("camera cam0")
