"""Simulated captures follow the contract: written, read back by the product's reader,
every key equal."""
import json

import numpy as np
import pytest

from packscan import sim
from packscan.capture import FORMAT, read_capture, write_capture
from packscan.capture.patterns import pattern_to_dict


@pytest.fixture(scope="module")
def capture():
    rig = sim.default_rig(2).scaled_cameras(0.2)
    return sim.render_capture(sim.scene_by_name("handle_box"), rig, seed=4)


def _same_device(a, b):
    assert tuple(a.size) == tuple(b.size)
    for key in ("K", "dist", "R", "t"):
        np.testing.assert_allclose(getattr(a, key), getattr(b, key), rtol=0, atol=1e-12)


def test_round_trip_every_key(tmp_path, capture):
    folder = write_capture(tmp_path / "cap", capture)
    doc = json.loads((folder / "capture.json").read_text())
    assert set(doc) == {"format", "belt", "projector", "cameras", "patterns", "truth", "simulator"}
    assert doc["format"] == FORMAT and doc["belt"] is True
    assert set(doc["projector"]) == {"size", "K", "dist", "R", "t", "gamma"}
    for cam in doc["cameras"]:
        assert set(cam) == {"name", "size", "K", "dist", "R", "t", "images"}

    back = read_capture(folder)
    assert back.belt and back.calibrated
    _same_device(back.projector, capture.projector)
    assert back.projector.gamma == capture.projector.gamma
    assert [c.name for c in back.cameras] == ["cam0", "cam1"]
    for a, b in zip(back.cameras, capture.cameras):
        _same_device(a, b)
        assert a.image_paths == b.image_paths
        assert len(a.image_paths) == len(capture.patterns)
    assert [pattern_to_dict(p) for p in back.patterns] == [pattern_to_dict(p) for p in capture.patterns]
    assert back.truth == json.loads(json.dumps(capture.truth))
    assert back.extra["simulator"]["seed"] == 4
    for name, stack in capture.images.items():
        assert back.images[name].dtype == stack.dtype == np.uint8
        np.testing.assert_array_equal(back.images[name], stack)


def test_truth_shape(capture):
    (obj,) = capture.truth["objects"]
    assert capture.truth["scene"] == "handle_box"
    for key in ("type", "length", "width", "height", "volume", "box"):
        assert key in obj
    assert set(obj["box"]) == {"length", "width", "height", "volume", "yaw_deg", "center"}
    assert obj["box"]["height"] == obj["height"] == 120 + 60  # the handle counts
    assert obj["volume"] < obj["box"]["volume"]


def test_images_are_the_rig_size(capture):
    for cam in capture.cameras:
        assert capture.images[cam.name].shape == (len(capture.patterns), cam.size[1], cam.size[0])


def test_default_sequence_is_14_images(capture):
    assert len(capture.patterns) == 14
