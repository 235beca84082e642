"""The depthai 3 driver as far as it runs without a device: control objects, pipeline
construction on a recording stand-in, frame conversion, and the no-device error."""
import datetime

import numpy as np
import pytest

dai = pytest.importorskip("depthai")

from packscan.devices.camera import CameraError  # noqa: E402
from packscan.devices.oak import OakCamera, build_pipeline, frame_from_message, one_line, trigger_control  # noqa: E402


def test_trigger_control_is_snapshot_external_trigger():
    control = trigger_control(1500, 200)
    assert isinstance(control, dai.CameraControl)
    assert control.getCommand(dai.CameraControl.Command.EXTERNAL_TRIGGER)
    assert (control.lowPowerNumFramesBurst, control.lowPowerNumFramesDiscard) == (1, 0)
    assert control.getCommand(dai.CameraControl.Command.FRAME_SYNC)
    assert control.frameSyncMode == dai.CameraControl.FrameSyncMode.INPUT
    assert control.getCommand(dai.CameraControl.Command.AE_MANUAL)
    assert control.getExposureTime() == datetime.timedelta(microseconds=1500)
    assert control.getSensitivity() == 200


class Recorder:
    """Stands in for dai.Pipeline / node.Camera / Output / Input and records the calls;
    the initial control is a real dai.CameraControl."""

    def __init__(self):
        self.calls = []
        self.initialControl = dai.CameraControl()
        self.inputControl = self

    def create(self, node_type):
        self.calls.append(("create", node_type))
        return self

    def build(self, socket):
        self.calls.append(("build", socket))
        return self

    def requestOutput(self, size, frame_type):
        self.calls.append(("requestOutput", size, frame_type))
        return self

    def createOutputQueue(self, maxSize, blocking):
        self.calls.append(("createOutputQueue", maxSize, blocking))
        return "frames"

    def createInputQueue(self):
        self.calls.append(("createInputQueue",))
        return "controls"


def test_pipeline_construction():
    pipeline = Recorder()
    frames, controls = build_pipeline(pipeline, "CAM_C", (1280, 800), 3000, 400, 32)
    assert (frames, controls) == ("frames", "controls")
    assert pipeline.calls == [
        ("create", dai.node.Camera), ("build", dai.CameraBoardSocket.CAM_C),
        ("requestOutput", (1280, 800), dai.ImgFrame.Type.GRAY8),
        ("createOutputQueue", 32, False), ("createInputQueue",)]
    control = pipeline.initialControl
    assert control.getCommand(dai.CameraControl.Command.EXTERNAL_TRIGGER)
    assert control.getExposureTime() == datetime.timedelta(microseconds=3000)
    with pytest.raises(CameraError, match="socket 'CAM_X' is not one of"):
        build_pipeline(Recorder(), "CAM_X", (1280, 800), 3000, 400, 32)


def test_frame_conversion_keeps_sequence_and_timestamps():
    message = dai.ImgFrame()
    message.setSequenceNum(41)
    message.setTimestampDevice(datetime.timedelta(microseconds=1_234_567))
    message.setTimestamp(datetime.timedelta(seconds=5, microseconds=12))
    message.setType(dai.ImgFrame.Type.GRAY8)
    message.setWidth(6)
    message.setHeight(4)
    message.setFrame(np.arange(24, dtype=np.uint8).reshape(4, 6))
    frame = frame_from_message(message, "cam0")
    assert (frame.camera, frame.sequence, frame.device_time_us, frame.host_time_us) == \
        ("cam0", 41, 1_234_567, 5_000_012)
    assert frame.image.shape == (4, 6) and frame.image[3, 5] == 23


def test_no_device_is_a_one_line_error(monkeypatch):
    monkeypatch.setenv("DEPTHAI_SEARCH_TIMEOUT", "300")  # ms: do not wait for a device here
    cam = OakCamera("cam0", reconnect_attempts=0)
    with pytest.raises(CameraError) as err:
        cam.configure(16, 8000)
    text = str(err.value)
    assert "\n" not in text
    assert text.startswith("camera cam0: cannot open OAK (first available): ")
    assert "No available devices" in text
    cam = OakCamera("cam1", device_id="14442C10D13EABCE00")
    with pytest.raises(CameraError, match="cannot open OAK \\(14442C10D13EABCE00\\): Cannot find"):
        cam.open()


def test_one_line_flattens_messages():
    assert one_line(RuntimeError("X_LINK_ERROR\n  at device\n")) == "X_LINK_ERROR at device"
    assert one_line(RuntimeError()) == "RuntimeError"


def test_from_config_entry():
    from packscan.config.schema import validate
    from packscan.devices.camera import CAMERA_ENTRY_SCHEMA
    entry, errors = validate({"name": "left", "socket": "CAM_B", "exposure_us": 4000},
                             CAMERA_ENTRY_SCHEMA, "appliance.toml")
    assert errors == []
    cam = OakCamera.from_config(entry)
    assert (cam.name, cam.socket, cam.size, cam.exposure_us, cam.reconnect_backoff_s) == \
        ("left", "CAM_B", (1280, 800), 4000, 0.5)


# ------------------------------------------------- shared device and reconnect (fakes)
from packscan.devices.oak import OakSession, open_oak_cameras  # noqa: E402


def gray_message(seq, t_us):
    message = dai.ImgFrame()
    message.setSequenceNum(seq)
    message.setTimestampDevice(datetime.timedelta(microseconds=t_us))
    message.setTimestamp(datetime.timedelta(microseconds=t_us + 7))
    message.setType(dai.ImgFrame.Type.GRAY8)
    message.setWidth(4)
    message.setHeight(2)
    message.setFrame(np.zeros((2, 4), np.uint8))
    return message


class FakeQueue:
    def __init__(self, messages=()):
        self.messages, self.lost, self.sent = list(messages), False, []

    def get(self, timeout):
        if self.lost:
            raise RuntimeError("Communication exception - possible device error/misconfiguration.\n"
                               "Original message 'Couldn't read data from stream'")
        return self.messages.pop(0) if self.messages else None

    def tryGetAll(self):
        out, self.messages = self.messages, []
        return out

    def send(self, control):
        self.sent.append(control)


class FakePipeline(Recorder):
    def __init__(self):
        super().__init__()
        self.queues, self.running, self.sockets = {}, False, []

    def build(self, socket):
        self.sockets.append(socket)
        return super().build(socket)

    def createOutputQueue(self, maxSize, blocking):
        queue = FakeQueue([gray_message(i, 1000 * i) for i in range(3)])
        self.queues[self.sockets[-1]] = queue
        return queue

    def createInputQueue(self):
        return FakeQueue()

    def start(self):
        self.running = True

    def stop(self):
        self.running = False

    def isRunning(self):
        return self.running


class FakeDevice:
    closed = 0

    def close(self):
        FakeDevice.closed += 1


def entry(name, socket, device_id="OAK1"):
    from packscan.config.schema import validate
    from packscan.devices.camera import CAMERA_ENTRY_SCHEMA
    value, errors = validate({"name": name, "socket": socket, "device_id": device_id,
                              "reconnect_backoff_ms": 0}, CAMERA_ENTRY_SCHEMA, "appliance.toml")
    assert errors == []
    return value


def test_two_sockets_share_one_device_and_survive_a_loss():
    left, right = open_oak_cameras([entry("left", "CAM_B"), entry("right", "CAM_C")])
    assert left.session is right.session
    pipelines = []

    def connect(device_id):
        assert device_id == "OAK1"
        pipelines.append(FakePipeline())
        return FakeDevice(), pipelines[-1]
    left.session.connect = connect
    left.configure(3, 8000)
    right.configure(3, 6000)                      # exposure change goes to the control queue
    assert len(pipelines) == 1 and pipelines[0].sockets == [dai.CameraBoardSocket.CAM_B,
                                                            dai.CameraBoardSocket.CAM_C]
    assert len(pipelines[0].queues[dai.CameraBoardSocket.CAM_C].messages) == 3
    frames = left.grab(3, timeout_s=1.0)
    assert [f.sequence for f in frames] == [0, 1, 2] and frames[2].device_time_us == 2000

    pipelines[0].queues[dai.CameraBoardSocket.CAM_C].lost = True   # USB cable pulled
    with pytest.raises(CameraError) as err:
        right.grab(3, timeout_s=1.0)
    assert str(err.value).startswith("camera right: device lost during the cycle and reconnected")
    assert "\n" not in str(err.value)
    assert len(pipelines) == 2 and not pipelines[0].running and pipelines[1].running
    assert pipelines[1].calls.count(("create", dai.node.Camera)) == 2
    assert right.session.sensors["CAM_C"].exposure_us == 6000     # rebuilt with the new exposure
    assert len(left.grab(3, timeout_s=1.0)) == 3                    # left uses the new pipeline
    assert len(right.grab(3, timeout_s=1.0)) == 3
    closed = FakeDevice.closed
    left.close()
    assert pipelines[1].running                                     # right still uses it
    right.close()
    assert not pipelines[1].running and FakeDevice.closed == closed + 1


def test_same_socket_twice_is_refused_while_open():
    a, = open_oak_cameras([entry("a", "CAM_B", "OAK5")])
    a.session.connect = lambda device_id: (FakeDevice(), FakePipeline())
    a.configure(3, 8000)
    with pytest.raises(CameraError, match="socket CAM_B is used by two cameras"):
        OakCamera_for(entry("b", "CAM_B", "OAK5"), a.session)
    a.close()
    assert OakCamera_for(entry("b", "CAM_B", "OAK5"), a.session).session is a.session  # reload


def OakCamera_for(e, session):
    from packscan.devices.oak import OakCamera
    return OakCamera.from_config(e, session)


def test_session_reports_a_failed_connect_in_one_line():
    session = OakSession("OAK9", connect=lambda device_id: (_ for _ in ()).throw(
        RuntimeError("Cannot find any device\nwith given deviceInfo")))
    with pytest.raises(CameraError) as err:
        session.open(object(), "cam0")
    assert str(err.value) == ("camera cam0: cannot open OAK (OAK9): Cannot find any device "
                              "with given deviceInfo")


def test_cameras_of_one_device_share_its_session_by_default():
    from packscan.devices.oak import OakCamera
    a = OakCamera.from_config(entry("a", "CAM_B", "OAK7"))
    b = OakCamera.from_config(entry("b", "CAM_C", "OAK7"))
    c = OakCamera.from_config(entry("c", "CAM_B", "OAK8"))
    assert a.session is b.session and a.session is not c.session
