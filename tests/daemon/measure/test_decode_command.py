"""``packscan decode``: the contract's NPZ, and one-line errors for bad captures."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from measure_synthetic import coordinate_field, render

from packscan.capture import Camera, Capture, Projector, write_capture
from packscan.capture.patterns import gray_phase_sequence, hierarchical_sequence
from packscan.cli import main


def _capture(tmp_path: Path) -> Path:
    rng = np.random.default_rng(0)
    s_u = coordinate_field(40, 50, 1920, rng)
    s_v = coordinate_field(50, 40, 1080, rng).T.copy()
    patterns = gray_phase_sequence("u", 1920, 60, 4) + hierarchical_sequence("v", 1080, [1080, 90], 4)
    capture = Capture(projector=Projector(size=(1920, 1080)),
                      cameras=[Camera(size=(50, 40), name="top")], patterns=patterns,
                      belt=False, calibrated=False)
    capture.images = {"top": render(patterns, s_u, s_v, noise=0.5)}
    return write_capture(tmp_path / "cap", capture)


def test_decode_writes_coordinates_and_modulation(tmp_path, capsys):
    folder = _capture(tmp_path)
    out = tmp_path / "out" / "decoded.npz"
    assert main(["decode", str(folder), str(out)]) == 0
    with np.load(out) as npz:
        assert set(npz.files) == {"top_u", "top_v", "top_modulation"}
        for key in npz.files:
            assert npz[key].shape == (40, 50) and npz[key].dtype == np.float32
        assert np.isfinite(npz["top_u"]).mean() > 0.98
        assert np.nanmax(npz["top_u"]) < 1920 and np.nanmin(npz["top_v"]) >= 0
    assert capsys.readouterr().out == ""


def test_bad_captures_fail_with_one_line_naming_file_and_key(tmp_path, capsys):
    folder = _capture(tmp_path)
    doc = json.loads((folder / "capture.json").read_text())
    doc["cameras"][0]["images"] = doc["cameras"][0]["images"][:-1]
    (folder / "capture.json").write_text(json.dumps(doc))
    assert main(["decode", str(folder), str(tmp_path / "x.npz")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "capture.json" in err and "cameras[0].images" in err
    assert not (tmp_path / "x.npz").exists()

    assert main(["decode", str(tmp_path / "nowhere"), str(tmp_path / "x.npz")]) == 2
    assert "capture.json: missing" in capsys.readouterr().err
