"""The daemon's self-check gate (packscan.station.selfcheck) with a stand-in line: which
record gives which VERIFY_STATE, FAULT_CODE and verdict; no devices involved."""
import json
from datetime import datetime, timedelta, timezone

import pytest

from packscan.calibrate import check_reference_box, write_record
from packscan.plc.faults import FaultCode
from packscan.plc.registers import VerifyState
from packscan.station.selfcheck import StationVerifier, record_path

NOW = datetime(2026, 12, 12, 12, 0, tzinfo=timezone.utc)


class FakePlc:
    def __init__(self):
        self.on_verify = None
        self.shown = None

    def set_verification(self, state, age_min=None):
        self.shown = (int(state), age_min)


class FakeCycle:
    def __init__(self):
        self.faults = set()

    def set_fault(self, code, message=""):
        self.faults.add(int(code))

    def clear_fault(self, code=None, why=""):
        self.faults.discard(int(code))


class FakeLine:
    def __init__(self, tmp_path, **verify):
        self.cfg = {"verify": {"reference_mm": [200.0, 120.0, 80.0], "tolerance_mm": 1.0,
                               "max_age_h": 24.0, "record_file": "", "required": True,
                               "at_start": False, "interval_h": 0.0, **verify},
                    "storage": {"data_dir": str(tmp_path)}, "calibration": {"file": ""}}
        self.plc, self.cycle = FakePlc(), FakeCycle()


def _record(line, error_mm: float, when: datetime):
    box = {"length": 200.0 + error_mm, "width": 120.0, "height": 80.0}
    write_record(record_path(line.cfg), check_reference_box(box, (200, 120, 80), 1.0, when))


@pytest.mark.parametrize("error_mm, age_h, state, fault", [
    (None, None, "stale", FaultCode.VERIFICATION_STALE),          # no check yet
    (0.3, 1.0, "ok", None),
    (0.3, 30.0, "stale", FaultCode.VERIFICATION_STALE),           # older than max_age_h
    (2.5, 1.0, "failed", FaultCode.VERIFICATION_FAILED),
])
def test_state_fault_and_verdict_from_the_record(tmp_path, error_mm, age_h, state, fault):
    line = FakeLine(tmp_path)
    if error_mm is not None:
        _record(line, error_mm, NOW - timedelta(hours=age_h))
    verifier = StationVerifier(line)
    assert line.plc.on_verify == verifier.request  # the PLC's VERIFY_REQUEST reaches it
    assert verifier.refresh(NOW) == state
    assert line.plc.shown[0] == VerifyState[state.upper()]
    assert line.plc.shown[1] == (None if age_h is None else int(age_h * 60))
    assert line.cycle.faults == ({int(fault)} if fault else set())
    verifier._show(NOW)  # noqa: SLF001 - gate() looks at "now"; pin it for the test
    verdict = verifier.gate() if state != "ok" else None
    if fault:
        assert verdict["result"] == "invalid" and verdict["reasons"] == ["device_fault"]
        assert str(int(fault)) in verdict["notes"][0]


def test_not_required_shows_the_state_but_judges(tmp_path):
    line = FakeLine(tmp_path, required=False)
    verifier = StationVerifier(line)
    assert verifier.refresh(NOW) == "stale" and line.plc.shown[0] == VerifyState.STALE
    assert verifier.gate() is None and not line.cycle.faults


def test_a_passing_check_clears_the_fault_and_a_corrupt_record_is_stale(tmp_path):
    line = FakeLine(tmp_path)
    verifier = StationVerifier(line)
    verifier.refresh()
    assert line.cycle.faults == {801} and verifier.gate() is not None
    _record(line, 0.2, datetime.now(timezone.utc))  # e.g. `packscan verify --config` offline
    verifier.refresh()
    assert verifier.gate() is None and not line.cycle.faults
    record_path(line.cfg).write_text("{not json")
    assert verifier.refresh() == "stale" and line.cycle.faults == {801}


def test_record_file_default_is_in_the_data_folder(tmp_path):
    line = FakeLine(tmp_path)
    assert record_path(line.cfg) == tmp_path / "verification.json"
    line.cfg["verify"]["record_file"] = str(tmp_path / "elsewhere.json")
    assert record_path(line.cfg) == tmp_path / "elsewhere.json"
    assert json.dumps(line.cfg)  # plain data


@pytest.mark.parametrize("interval_h, age_h, due", [(0.0, 100.0, False), (1.0, 2.0, True),
                                                    (1.0, 0.5, False), (1.0, None, True)])
def test_scheduled_check_is_due_by_the_record_age(tmp_path, interval_h, age_h, due):
    line = FakeLine(tmp_path, interval_h=interval_h)
    if age_h is not None:
        _record(line, 0.1, datetime.now(timezone.utc) - timedelta(hours=age_h))
    verifier = StationVerifier(line)
    verifier.refresh()
    assert verifier._due() is due  # noqa: SLF001


def test_offline_verify_writes_the_daemons_record(tmp_path):
    from pathlib import Path

    from packscan.commands.verify import default_record

    line = FakeLine(tmp_path)
    assert default_record(line.cfg["verify"], tmp_path, "data") == str(tmp_path / "data" / "verification.json")
    assert default_record(line.cfg["verify"], tmp_path, "") is None
    line.cfg["verify"]["record_file"] = "last.json"
    assert Path(default_record(line.cfg["verify"], tmp_path, "data")) == tmp_path / "last.json"
