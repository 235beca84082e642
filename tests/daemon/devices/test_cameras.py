"""Simulated and replay cameras, the reconnect logic, and the camera config section."""
import numpy as np
import pytest

from packscan.capture import Camera as CaptureCamera
from packscan.capture import Capture, Projector, write_capture
from packscan.capture.patterns import FlatPattern, PhasePattern, pattern_image, phase_set, with_flats
from packscan.config.schema import validate
from packscan.devices import dlpc350 as d
from packscan.devices.camera import CAMERA_SCHEMA, Camera, CameraError, DeviceLost, FrameEvent, match_frames
from packscan.devices.replay_camera import ReplayCamera, capture_folders
from packscan.devices.sim_camera import SimCamera, fan_out
from packscan.devices.sim_projector import SimDLPC350, flash_from_plan

SEQ = with_flats(phase_set("u", 16.0, 4))


def render(camera_index, pattern):
    """A stand-in for SceneRenderer.image: the pattern itself on a 8x4 'sensor'."""
    return (pattern_image(pattern, (8, 4)) * 200 + camera_index).astype(np.uint8)


def started_projector():
    plan = d.plan_sequence(SEQ, 8333, 10000)
    sim = SimDLPC350(flash_from_plan(plan))
    for cmd, data in [(d.CMD_DISPLAY_MODE, b"\x01"), (d.CMD_PATTERN_SOURCE, b"\x03"),
                      (d.CMD_TRIGGER_MODE, b"\x01"),
                      (d.CMD_EXPOSURE_PERIOD, d.encode_exposure_period(8333, 10000)),
                      (d.CMD_MAILBOX_CONTROL, b"\x01"), (d.CMD_MAILBOX_DATA, bytes(plan.image_lut)),
                      (d.CMD_MAILBOX_CONTROL, b"\x02"),
                      (d.CMD_MAILBOX_DATA, b"".join(e.to_bytes() for e in plan.entries)),
                      (d.CMD_MAILBOX_CONTROL, b"\x00"),
                      (d.CMD_LUT_CONFIG, d.encode_lut_config(len(SEQ), True, 1, len(plan.image_lut))),
                      (d.CMD_VALIDATE, b"\x00"), (d.CMD_START_STOP, b"\x02")]:
        sim.handle(d.encode_command(cmd, data))
    assert sim.running, sim.refusals
    return sim


def test_sim_camera_renders_what_the_projector_shows():
    sim = started_projector()
    cams = [SimCamera("cam0", 0, render, seed=1), SimCamera("cam1", 1, render, seed=2)]
    for cam in cams:
        cam.configure(len(SEQ), 8000)
    pulse = fan_out(sim.trigger, cams)
    board = [FrameEvent(1, i, 40_000 + i * 10_000) for i in range(len(SEQ))]
    host0 = 10**9
    for event in board:
        pulse(host0 + event.start_us)
    for index, cam in enumerate(cams):
        frames = cam.grab(len(SEQ), timeout_s=10.0)
        assert len(frames) == len(SEQ)
        seqs = [f.sequence for f in frames]
        assert seqs == list(range(seqs[0], seqs[0] + len(SEQ)))
        match = match_frames(frames, board, tolerance_us=1000)
        assert match.complete
        for pattern, frame in zip(SEQ, match.frames):
            np.testing.assert_array_equal(frame.image, render(index, pattern))
        cam.close()


def test_sim_camera_drops_and_renderer_faults():
    cam = SimCamera("cam0", 0, render, seed=3, drop_rate=1.0)
    cam.configure(2, 8000)
    cam.trigger(FlatPattern("white"))
    assert cam.grab(1, timeout_s=0.05) == []
    cam.close()

    def broken(index, pattern):
        raise ValueError("scene has no\nobjects")
    cam = SimCamera("cam1", 0, broken)
    cam.configure(1, 8000)
    cam.trigger(FlatPattern("white"))
    with pytest.raises(CameraError, match="camera cam1: renderer failed: scene has no objects"):
        for _ in range(100):
            cam.grab(1, timeout_s=0.05)
    cam.close()


def test_sim_camera_renderer_per_part_and_flush():
    cam = SimCamera("cam0", 0, render)
    cam.configure(1, 8000)
    cam.trigger(PhasePattern("u", 16.0, 4, 0))
    cam.set_renderer(lambda i, p: np.full((4, 8), 7, np.uint8))
    cam.trigger(PhasePattern("u", 16.0, 4, 0))
    first, second = cam.grab(2, timeout_s=10.0)
    assert first.image.max() == 200 and (second.image == 7).all()
    cam.trigger(FlatPattern("white"))
    assert len(cam.grab(1, timeout_s=10.0)) == 1 and cam.flush() == 0
    cam.close()


def make_capture(tmp_path, name, value):
    images = np.full((len(SEQ), 4, 8), value, np.uint8)
    capture = Capture(projector=Projector(size=(16, 8)),
                      cameras=[CaptureCamera(size=(8, 4), name="cam0")], patterns=list(SEQ),
                      calibrated=False, images={"cam0": images})
    return write_capture(tmp_path / name, capture)


def test_replay_camera_feeds_captures_in_order(tmp_path):
    make_capture(tmp_path, "part-001", 10)
    make_capture(tmp_path, "part-002", 20)
    folders = capture_folders(tmp_path)
    cam = ReplayCamera("cam0", folders)
    cam.configure(len(SEQ), 8000)
    frames = cam.grab(len(SEQ), timeout_s=1.0)
    assert len(frames) == len(SEQ) and all((f.image == 10).all() for f in frames)
    assert np.all(np.diff([f.device_time_us for f in frames]) == 10000)
    cam.configure(len(SEQ), 8000)                      # next part, triggered frame by frame
    for i in range(len(SEQ)):
        cam.trigger(1000 + i * 777)
    frames = cam.grab(len(SEQ), timeout_s=1.0)
    assert [f.device_time_us for f in frames] == [1000 + i * 777 for i in range(len(SEQ))]
    assert all((f.image == 20).all() for f in frames)
    cam.configure(len(SEQ), 8000)                      # loops
    assert (cam.grab(1, 1.0)[0].image == 10).all()
    with pytest.raises(CameraError, match="has 6 images, the sequence needs 5"):
        cam.configure(5, 8000)


def test_replay_camera_errors(tmp_path):
    with pytest.raises(CameraError, match="holds no capture folders"):
        capture_folders(tmp_path)
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "capture.json").write_text("{")
    cam = ReplayCamera("cam0", [tmp_path / "bad"])
    with pytest.raises(CameraError) as err:
        cam.configure(6, 8000)
    assert "invalid JSON" in str(err.value) and "\n" not in str(err.value)


class FlakyCamera(Camera):
    def __init__(self, losses, open_failures=0, attempts=3):
        super().__init__("flaky", reconnect_attempts=attempts, reconnect_backoff_s=0.0)
        self.losses, self.open_failures, self.opens, self.configured = losses, open_failures, 0, []

    def _open(self):
        self.opens += 1
        if self.opens > 1 and self.open_failures:
            self.open_failures -= 1
            raise CameraError("camera flaky: no device (USB)")

    def _close(self):
        raise RuntimeError("closing a dead device fails")

    def _configure(self, n, exposure):
        self.configured.append((n, exposure))

    def _grab(self, n, timeout_s):
        if self.losses:
            self.losses -= 1
            raise DeviceLost("XLink read error")
        return ["frame"] * n


def test_reconnect_after_device_loss():
    cam = FlakyCamera(losses=1, open_failures=1)
    cam.configure(4, 900)
    with pytest.raises(CameraError, match="device lost during the cycle and reconnected"):
        cam.grab(4, 0.1)
    assert cam.reconnects == 1 and cam.opens == 3 and cam.configured == [(4, 900), (4, 900)]
    assert cam.grab(2, 0.1) == ["frame", "frame"]


def test_reconnect_gives_up_in_one_line():
    cam = FlakyCamera(losses=1, open_failures=5, attempts=2)
    cam.configure(1, 900)
    with pytest.raises(CameraError) as err:
        cam.grab(1, 0.1)
    assert str(err.value) == ("camera flaky: device lost and 2 reconnect attempts failed: "
                              "camera flaky: no device (USB)")
    assert not cam.is_open


def test_camera_schema():
    value, errors = validate({"cameras": [{}]}, _wrap(), "appliance.toml")
    assert errors == [] and value["cameras"][0]["socket"] == "CAM_B"
    _, errors = validate({"cameras": [{"kind": "usb", "size": [1280]}, {}, {}]}, _wrap(), "a.toml")
    assert any("cameras: has 3 entries" in e for e in errors)
    assert any("cameras[0].kind: 'usb' is not allowed" in e for e in errors)
    assert any("cameras[0].size: has 1 items" in e for e in errors)


def _wrap():
    from packscan.config.schema import Section
    return Section({"cameras": CAMERA_SCHEMA})


def test_flush_reconnects_a_lost_device():
    class LostOnFlush(FlakyCamera):
        def _flush(self):
            raise DeviceLost("XLink closed")
    cam = LostOnFlush(losses=0)
    cam.configure(1, 900)
    assert cam.flush() == 0 and cam.reconnects == 1 and cam.is_open
