"""End to end on the simulator: render the target at the default poses (full camera
resolution — half resolution doubles the feature noise and defeats the principal-point
check), write the captures, run ``packscan calibrate`` offline on the folders, compare
with the rig's truth, measure a box with the result, and ``packscan verify`` it.

Rendering and calibration run once per module (about a minute of CPU)."""
import json
from dataclasses import replace

import numpy as np
import pytest

from packscan.calibrate import CircleGridTarget, apply_calibration, check_reference_box, read_calibration
from packscan.capture import read_capture, write_capture
from packscan.cli import main
from packscan.commands.calibrate import errors_vs_truth, simulated_captures
from packscan.measure import measure_capture
from packscan.sim import render_capture, scene_by_name

NOW = "2026-12-12T12:00:00+00:00"


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    root = tmp_path_factory.mktemp("calibration")
    rig, poses, belt = simulated_captures(CircleGridTarget(), cameras=1, scale=1.0, seed=0)
    pose_dirs = [str(write_capture(root / f"pose{i:02d}", cap)) for i, cap in enumerate(poses)]
    belt_dir = str(write_capture(root / "belt", belt))
    out = root / "calib.json"
    report = root / "calib.png"
    status = main(["calibrate", *pose_dirs, "--belt", belt_dir, "--out", str(out),
                   "--report", str(report)])
    assert status == 0
    box = render_capture(scene_by_name("box"), rig, seed=5)
    box_dir = write_capture(root / "box", box)
    return {"rig": rig, "root": root, "file": out, "report": report, "poses": pose_dirs,
            "belt": belt_dir, "box": box_dir, "box_capture": box}


def test_intrinsics_and_pose_within_the_issue_targets(calibrated):
    calibration = read_calibration(calibrated["file"])
    errors = errors_vs_truth(calibration, calibrated["rig"])
    print(json.dumps(errors))
    for device in ("cam0", "projector"):
        e = errors[device]
        assert abs(e["fx_pct"]) <= 0.5 and abs(e["fy_pct"]) <= 0.5, (device, e)
        assert abs(e["cx_px"]) <= 1.0 and abs(e["cy_px"]) <= 1.0, (device, e)
        # poses in the belt frame (the belt plane fit included)
        assert e["centre_mm"] <= 0.5 and e["rotation_deg"] <= 0.05, (device, e)
    assert errors["cam0"]["pose_to_projector_mm"] <= 0.5
    assert errors["cam0"]["pose_to_projector_deg"] <= 0.05


def test_file_carries_date_errors_and_report(calibrated):
    doc = json.loads(calibrated["file"].read_text())
    assert doc["format"] == "packscan-calibration/1" and doc["created"]
    assert 0 < doc["rms_px"]["cam0"] < 0.2 and 0 < doc["rms_px"]["projector"] < 0.2
    assert 0 < doc["belt"]["rms_mm"] < 0.2 and len(doc["poses"]) == 20
    assert calibrated["report"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_box_measured_with_the_recovered_calibration(calibrated):
    calibration = read_calibration(calibrated["file"])
    capture = apply_calibration(calibrated["box_capture"], calibration)
    box = measure_capture(capture).box.to_json()
    truth = calibrated["box_capture"].truth["objects"][0]
    for dim in ("length", "width", "height"):
        assert abs(box[dim] - truth[dim]) <= 1.0, (dim, box[dim], truth[dim])


def _perturbed(calibration, baseline_mm):
    """The calibration with the camera moved ``baseline_mm`` further along the baseline."""
    cam = calibration.cameras[0]
    centre = cam.centre_world()
    direction = centre - calibration.projector.centre_world()
    direction[2] = 0.0
    moved = centre + baseline_mm * direction / np.linalg.norm(direction)
    return replace(calibration, cameras=[replace(cam, t=-cam.R @ moved)])


def test_verify_passes_the_right_calibration_and_fails_a_mis_set_one(calibrated, tmp_path, capsys):
    calibration = read_calibration(calibrated["file"])
    bad = _perturbed(calibration, 5.0)
    from datetime import datetime

    for cal, expect in ((calibration, True), (bad, False)):
        box = measure_capture(apply_calibration(calibrated["box_capture"], cal)).box.to_json()
        result = check_reference_box(box, (200.0, 120.0, 80.0), 1.0, datetime.fromisoformat(NOW))
        assert result.passed is expect, result.to_json()
    # the command, on files
    from packscan.calibrate.calibration import calibration_to_dict

    bad_file = tmp_path / "bad.json"
    bad_file.write_text(json.dumps(calibration_to_dict(bad), default=float))
    args = ["verify", str(calibrated["box"]), "--reference", "200", "120", "80", "--tolerance", "1"]
    record = tmp_path / "verification.json"
    assert main(args + ["--calibration", str(calibrated["file"]), "--record", str(record),
                        "--report", str(tmp_path / "v.png")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["passed"] and json.loads(record.read_text())["passed"]
    assert (tmp_path / "v.png").read_bytes()[:4] == b"\x89PNG"
    assert main(args + ["--calibration", str(bad_file), "--record", str(record)]) == 1
    out = json.loads(capsys.readouterr().out)
    assert not out["passed"] and out["failed_dimensions"]
    assert json.loads(record.read_text())["passed"] is False


def test_verify_from_config(calibrated, tmp_path, capsys):
    config = tmp_path / "appliance.toml"
    config.write_text(f'[calibration]\nfile = "{calibrated["file"]}"\n\n'
                      '[verify]\nreference_mm = [200.0, 120.0, 80.0]\ntolerance_mm = 1.0\n'
                      'record_file = "last-check.json"\n')
    assert main(["verify", str(calibrated["box"]), "--config", str(config)]) == 0
    assert json.loads((tmp_path / "last-check.json").read_text())["passed"]


def _error_line(capsys):
    err = capsys.readouterr().err.strip()
    assert err.startswith("packscan: ") and "\n" not in err
    return err


def test_too_few_poses(calibrated, tmp_path, capsys):
    out = tmp_path / "calib.json"
    assert main(["calibrate", *calibrated["poses"][:4], "--belt", calibrated["belt"],
                 "--out", str(out)]) == 2
    assert "4 target poses given, at least 6" in _error_line(capsys)
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_target_not_found(calibrated, tmp_path, capsys):
    out = tmp_path / "calib.json"
    poses = [calibrated["belt"]] + calibrated["poses"][:6]  # the empty belt shows no target
    assert main(["calibrate", *poses, "--belt", calibrated["belt"], "--out", str(out)]) == 2
    assert "target not found" in _error_line(capsys)
    assert not out.exists()


def test_inconsistent_sizes(calibrated, tmp_path, capsys):
    small = read_capture(calibrated["poses"][0])
    half = {name: stack[:, ::2, ::2].copy() for name, stack in small.images.items()}
    cams = [replace(c, size=(c.size[0] // 2, c.size[1] // 2)) for c in small.cameras]
    odd = write_capture(tmp_path / "odd", replace(small, cameras=cams, images=half))
    out = tmp_path / "calib.json"
    assert main(["calibrate", *calibrated["poses"][:6], str(odd), "--belt", calibrated["belt"],
                 "--out", str(out)]) == 2
    assert "camera cam0: size [640, 400] differs" in _error_line(capsys)
    assert not out.exists()


def test_bad_target_config_is_one_line_per_problem(tmp_path, capsys):
    config = tmp_path / "cal.toml"
    config.write_text("[calibration.target]\ncols = 1\n")
    assert main(["calibrate", "--target-config", str(config), "--simulate",
                 "--out", str(tmp_path / "c.json")]) == 2
    assert "calibration.target.cols" in _error_line(capsys)
