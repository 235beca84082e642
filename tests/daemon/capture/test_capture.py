"""The capture contract reader and writer (contracts/capture-format.md)."""
import json
from pathlib import Path

import numpy as np
import pytest

from packscan.capture import Camera, Capture, CaptureError, Projector, read_capture, write_capture
from packscan.capture.patterns import phase_set, with_flats

SHARED = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "real"


def small_capture(dtype=np.uint8) -> Capture:
    K = np.array([[500.0, 0, 31.5], [0, 500.0, 23.5], [0, 0, 1]])
    patterns = with_flats(phase_set("u", 16, 4))
    cam = Camera(size=(64, 48), K=K, dist=np.array([0.01, 0, 0, 0, 0]), R=np.eye(3),
                 t=np.array([0, 0, 700.0]), name="cam0")
    proj = Projector(size=(128, 80), K=K, R=np.eye(3), t=np.array([-100.0, 0, 700]), gamma=1.0)
    rng = np.random.default_rng(0)
    images = rng.integers(0, 255, size=(len(patterns), 48, 64)).astype(dtype)
    return Capture(projector=proj, cameras=[cam], patterns=patterns,
                   truth={"objects": [{"type": "box", "length": 1.0}]}, images={"cam0": images})


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_roundtrip(tmp_path, dtype):
    cap = small_capture(dtype)
    write_capture(tmp_path / "c", cap)
    back = read_capture(tmp_path / "c")
    assert back.patterns == cap.patterns and back.belt and back.calibrated
    assert back.truth == cap.truth
    np.testing.assert_array_equal(back.images["cam0"], cap.images["cam0"])
    assert back.images["cam0"].dtype == dtype
    np.testing.assert_allclose(back.cameras[0].K, cap.cameras[0].K)
    np.testing.assert_allclose(back.projector.t, cap.projector.t)
    assert not list(tmp_path.glob(".c.*")), "temporary folder left behind"


def test_refuses_overwrite_and_leaves_nothing_half_written(tmp_path):
    cap = small_capture()
    write_capture(tmp_path / "c", cap)
    with pytest.raises(Exception, match="already exists"):
        write_capture(tmp_path / "c", cap)
    cap.images["cam0"] = cap.images["cam0"][:2]
    with pytest.raises(Exception, match="needs"):
        write_capture(tmp_path / "d", cap)
    assert not (tmp_path / "d").exists() and not list(tmp_path.glob(".d.*"))


def _corrupt(tmp_path, edit):
    write_capture(tmp_path / "c", small_capture())
    path = tmp_path / "c" / "capture.json"
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))
    return tmp_path / "c"


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.update(format="other/1"), r"capture\.json: format"),
    (lambda d: d["cameras"][0]["images"].pop(), r"cameras\[0\]\.images: has 5 entries, patterns has 6"),
    (lambda d: d["cameras"][0].pop("K"), r"cameras\[0\]\.K: missing"),
    (lambda d: d["projector"].update(R=[[1, 0, 0], [0, 1, 0], [0, 0, 2]]), r"projector\.R"),
    (lambda d: d["patterns"][0].update(steps=2), r"patterns\[0\]\.steps"),
    (lambda d: d["patterns"].pop(0) and d["cameras"][0]["images"].pop(0), r"shifts"),
    (lambda d: d["cameras"][0].update(size=[64]), r"cameras\[0\]\.size"),
    (lambda d: d["cameras"][0]["images"].__setitem__(0, "../x.png"), r"images\[0\]"),
    (lambda d: d["cameras"][0].update(size=[65, 48]), r"000\.png: is 64x48"),
])
def test_contract_violations_name_file_and_key(tmp_path, edit, message):
    root = _corrupt(tmp_path, edit)
    with pytest.raises(CaptureError, match=message) as info:
        read_capture(root)
    assert "\n" not in str(info.value)


def test_missing_image_and_bad_json(tmp_path):
    write_capture(tmp_path / "c", small_capture())
    (tmp_path / "c" / "cam0" / "003.png").unlink()
    with pytest.raises(CaptureError, match=r"003\.png: missing"):
        read_capture(tmp_path / "c")
    (tmp_path / "c" / "capture.json").write_text("{nope")
    with pytest.raises(CaptureError, match="invalid JSON"):
        read_capture(tmp_path / "c")
    with pytest.raises(CaptureError, match="not a capture folder"):
        read_capture(tmp_path / "nothing")


def test_extra_keys_are_kept_and_ignored(tmp_path):
    root = _corrupt(tmp_path, lambda d: d.update(source={"repo": "x"}))
    assert read_capture(root).extra == {"source": {"repo": "x"}}


@pytest.mark.skipif(not SHARED.is_dir(), reason="shared real data (../shared/data/real) is absent")
@pytest.mark.parametrize("name", ["cpsd_plane", "cpsd_object", "slmaster_plaque"])
def test_reads_real_captures(name):
    cap = read_capture(SHARED / name)
    assert cap.images["cam0"].shape[0] == len(cap.patterns)
    assert cap.calibrated == (name == "slmaster_plaque")
