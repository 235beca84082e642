"""The device factory: a simulated projector programmed from the config section, and
cameras of every kind from [[cameras]] entries."""
import pytest

from packscan.capture.patterns import gray_phase_sequence, with_flats
from packscan.config.schema import validate
from packscan.devices import dlpc350 as d
from packscan.devices.camera import CAMERA_ENTRY_SCHEMA
from packscan.devices.factory import open_camera, open_projector
from packscan.devices.projector import PROJECTOR_SCHEMA, ProjectorError
from packscan.devices.replay_camera import ReplayCamera
from packscan.devices.sim_camera import SimCamera

SEQ = with_flats(gray_phase_sequence("v", 1140, 64, 4))


def section(**keys):
    value, errors = validate({"kind": "sim", **keys}, PROJECTOR_SCHEMA, "appliance.toml")
    assert errors == []
    return value


def test_simulated_projector_from_config():
    projector, bridge = open_projector(section(), SEQ)
    try:
        assert bridge.controller.running
        assert [bridge.controller.trigger().pattern for _ in SEQ] == SEQ
        assert projector.status().sequencer_running
    finally:
        projector.close()
        bridge.close()


def test_bad_timing_is_refused_before_anything_opens():
    with pytest.raises(ProjectorError, match="period 8400 µs must exceed the exposure"):
        open_projector(section(exposure_us=8333, period_us=8400), SEQ)


def test_cameras_from_entries(tmp_path):
    def entry(**keys):
        value, errors = validate(keys, CAMERA_ENTRY_SCHEMA, "appliance.toml")
        assert errors == []
        return value
    assert isinstance(open_camera(entry(kind="sim"), 1, renderer=lambda i, p: None), SimCamera)
    with pytest.raises(Exception, match="holds no capture folders"):
        open_camera(entry(kind="replay", replay_path=str(tmp_path)))
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "capture.json").write_text("{}")
    assert isinstance(open_camera(entry(kind="replay", replay_path=str(tmp_path))), ReplayCamera)
    assert d.MIN_EXPOSURE_US[8] == 8333
