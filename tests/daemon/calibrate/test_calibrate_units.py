"""Calibration building blocks on synthetic data (no rendering): target layout, OpenCV
solve on exact projections, belt frame, file format, limits, verification state."""
import json
from datetime import datetime, timedelta, timezone

import numpy as np
import pytest

from packscan.calibrate import (
    CALIBRATION_SCHEMA,
    VERIFY_SCHEMA,
    Calibration,
    CalibrationError,
    CalibrationLimits,
    CircleGridTarget,
    apply_calibration,
    check_reference_box,
    read_calibration,
    read_record,
    verification_state,
    write_calibration,
    write_record,
)
from packscan.calibrate.solve import PoseObservation, belt_frame, calibrate_devices, fit_belt_plane
from packscan.calibrate.target import perspective_bias
from packscan.config.schema import validate
from packscan.errors import PackscanError
from packscan.sim import default_rig
from packscan.sim.lens import project
from packscan.sim.target import default_target_placements

NOW = datetime(2026, 12, 12, 12, 0, tzinfo=timezone.utc)


def test_target_layout_is_opencv_asymmetric_grid():
    target = CircleGridTarget(cols=4, rows=3, spacing_mm=10.0, diameter_mm=5.0)
    pts = target.object_points()
    assert pts.shape == (12, 3)
    np.testing.assert_allclose(pts[:4, 0], [0, 20, 40, 60])
    np.testing.assert_allclose(pts[4:8, 0], [10, 30, 50, 70])  # odd rows shifted by one step
    np.testing.assert_allclose(pts[8:, 1], 20.0)


def test_target_rejects_overlapping_dots():
    with pytest.raises(PackscanError, match="diameter_mm"):
        CircleGridTarget(spacing_mm=10.0, diameter_mm=20.0)


def test_perspective_bias_vanishes_for_a_board_facing_the_camera():
    target = CircleGridTarget()
    K = np.array([[1000.0, 0, 640], [0, 1000.0, 400], [0, 0, 1]])
    centre = target.object_points().mean(axis=0)
    bias = perspective_bias(target, np.zeros(3), -centre + [0, 0, 800.0], K, np.zeros(5))
    # fronto-parallel: every dot images as a circle around its centre's image
    assert np.abs(bias).max() < 1e-6
    tilted = perspective_bias(target, np.array([0.0, 0.5, 0.0]), -centre + [0, 0, 800.0], K, np.zeros(5))
    assert 0.005 < np.abs(tilted).max() < 0.5


def _synthetic_observations(noise_px=0.0, seed=0):
    rig = default_rig(1)
    target = CircleGridTarget()
    cam, proj = rig.cameras[0], rig.projector
    rng = np.random.default_rng(seed)
    obs = []
    for i, p in enumerate(default_target_placements(target)):
        world = target.object_points().astype(float) @ p.rotation_matrix.T + p.translation
        c, _ = project(world, cam.K, cam.dist, cam.R, cam.t)
        q, _ = project(world, proj.K, proj.dist, proj.R, proj.t)
        obs.append(PoseObservation(f"p{i}", target.object_points(),
                                   {"cam0": c + rng.normal(0, noise_px, c.shape)},
                                   q + rng.normal(0, noise_px, q.shape), np.ones(len(q), bool)))
    return rig, obs


def test_solve_recovers_exact_projections():
    rig, obs = _synthetic_observations()
    sol = calibrate_devices(obs, {"cam0": (1280, 800)}, (1280, 800))
    np.testing.assert_allclose(sol.cameras[0].intrinsics.K, rig.cameras[0].K, atol=1e-3)
    np.testing.assert_allclose(sol.projector.intrinsics.K, rig.projector.K, atol=1e-3)
    np.testing.assert_allclose(sol.cameras[0].intrinsics.dist, rig.cameras[0].dist, atol=1e-6)
    # camera pose in the projector frame
    R_true = rig.cameras[0].R @ rig.projector.R.T
    t_true = rig.cameras[0].t - R_true @ rig.projector.t
    np.testing.assert_allclose(sol.cameras[0].R, R_true, atol=1e-7)
    np.testing.assert_allclose(sol.cameras[0].t, t_true, atol=1e-4)
    assert sol.cameras[0].rms_px < 1e-3 and sol.projector.rms_px < 1e-3
    assert set(sol.projector.pose_rms_px) == {o.name for o in obs}


def test_solve_refuses_too_few_poses():
    _, obs = _synthetic_observations()
    with pytest.raises(PackscanError, match="found in 3 poses, at least 6"):
        calibrate_devices(obs[:3], {"cam0": (1280, 800)}, (1280, 800), min_poses=6)


def test_belt_plane_and_frame():
    rng = np.random.default_rng(1)
    rig = default_rig(1)
    proj = rig.projector
    # belt points (world z = 0 plus noise and a few outliers) in the projector frame
    world = np.column_stack([rng.uniform(-300, 300, 5000), rng.uniform(-200, 200, 5000),
                             rng.normal(0, 0.05, 5000)])
    world[:50, 2] += 30.0  # something on the belt
    pts = world @ proj.R.T + proj.t
    plane = fit_belt_plane(pts)
    assert plane.rms_mm == pytest.approx(0.05, rel=0.1)
    assert not plane.inliers[:50].any() and plane.inliers[50:].mean() > 0.99
    R_p, t_p = belt_frame(plane, "projector_u")
    np.testing.assert_allclose(R_p, proj.R, atol=1e-3)
    np.testing.assert_allclose(t_p, proj.t, atol=0.05)
    R_rev, _ = belt_frame(plane, "-projector_u")
    np.testing.assert_allclose(R_rev[:, 0], -R_p[:, 0], atol=1e-9)
    np.testing.assert_allclose(R_rev[:, 2], R_p[:, 2], atol=1e-9)
    with pytest.raises(PackscanError, match="travel_axis"):
        belt_frame(plane, "sideways")


def test_belt_plane_needs_points():
    with pytest.raises(PackscanError, match="belt points"):
        fit_belt_plane(np.full((100, 3), np.nan))


def _calibration(rms=0.05):
    rig = default_rig(1)
    return Calibration(rig.projector, rig.cameras, created=NOW.isoformat(),
                       rms_px={"cam0": rms, "projector": rms}, stereo_rms_px={"cam0": rms},
                       belt={"rms_mm": 0.05}, poses=[{"name": "p0", "rms_px": {"cam0": rms}}])


def test_calibration_file_round_trip(tmp_path):
    path = write_calibration(tmp_path / "calib.json", _calibration(), CalibrationLimits())
    back = read_calibration(path)
    rig = default_rig(1)
    np.testing.assert_allclose(back.cameras[0].K, rig.cameras[0].K)
    np.testing.assert_allclose(back.projector.t, rig.projector.t)
    assert back.created == NOW.isoformat() and back.rms_px["cam0"] == 0.05
    assert back.limits["max_camera_rms_px"] == CalibrationLimits().max_camera_rms_px
    assert json.loads(path.read_text())["format"] == "packscan-calibration/1"
    assert [p.name for p in tmp_path.iterdir()] == ["calib.json"]  # no temporary left


def test_calibration_beyond_limits_is_refused_and_nothing_written(tmp_path):
    with pytest.raises(CalibrationError, match=r"not written: cam0 RMS reprojection error 0.800 px > limit 0.5"):
        write_calibration(tmp_path / "calib.json", _calibration(rms=0.8), CalibrationLimits())
    assert list(tmp_path.iterdir()) == []


def test_refused_calibration_keeps_the_previous_file(tmp_path):
    path = write_calibration(tmp_path / "calib.json", _calibration(), CalibrationLimits())
    before = path.read_bytes()
    with pytest.raises(CalibrationError):
        write_calibration(path, _calibration(rms=0.9), CalibrationLimits())
    assert path.read_bytes() == before


@pytest.mark.parametrize("doc, message", [
    ("{", "invalid JSON"),
    ('{"format": "nope"}', "format: must be"),
    ('{"format": "packscan-calibration/1"}', "projector: missing"),
    ('{"format": "packscan-calibration/1", "projector": {"size": [10, 10], "K": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], '
     '"R": [[2, 0, 0], [0, 1, 0], [0, 0, 1]], "t": [0, 0, 0]}, "cameras": []}', "projector.R: must be a rotation"),
])
def test_bad_calibration_files_give_one_line_errors(tmp_path, doc, message):
    path = tmp_path / "calib.json"
    path.write_text(doc)
    with pytest.raises(CalibrationError, match=message) as err:
        read_calibration(path)
    assert "\n" not in str(err.value) and str(path) in str(err.value)


def test_apply_calibration_checks_names_and_sizes():
    from packscan.capture import Camera, Capture
    from packscan.capture.patterns import FlatPattern

    rig = default_rig(1)
    cal = _calibration()
    small = rig.scaled_cameras(0.5)
    capture = Capture(rig.projector, [Camera(size=small.cameras[0].size, name="cam0")], [FlatPattern("white")])
    with pytest.raises(CalibrationError, match="camera cam0: size 1280x800 does not match the capture's 640x400"):
        apply_calibration(capture, cal)
    capture = Capture(rig.projector, [Camera(size=(1280, 800), name="left")], [FlatPattern("white")])
    with pytest.raises(CalibrationError, match="no camera named 'left'"):
        apply_calibration(capture, cal)
    capture = Capture(rig.projector, [Camera(size=(1280, 800), name="cam0")], [FlatPattern("white")],
                      calibrated=False)
    out = apply_calibration(capture, cal)
    assert out.calibrated and out.belt
    np.testing.assert_allclose(out.cameras[0].K, rig.cameras[0].K)


def test_reference_box_check():
    box = {"length": 200.4, "width": 119.3, "height": 80.2}
    ok = check_reference_box(box, (120.0, 200.0, 80.0), 1.0, NOW)  # L/W given in any order
    assert ok.passed and ok.error == {"length": pytest.approx(0.4), "width": pytest.approx(-0.7),
                                      "height": pytest.approx(0.2)}
    bad = check_reference_box(box, (200.0, 120.0, 80.0), 0.5, NOW)
    assert not bad.passed and bad.to_json()["failed_dimensions"] == ["width"]
    with pytest.raises(PackscanError, match="reference"):
        check_reference_box(box, (200.0, 0.0, 80.0), 1.0, NOW)


def test_verification_state(tmp_path):
    box = {"length": 200.0, "width": 120.0, "height": 80.0}
    passed = check_reference_box(box, (200, 120, 80), 1.0, NOW)
    failed = check_reference_box({**box, "height": 83.0}, (200, 120, 80), 1.0, NOW)
    path = tmp_path / "verification.json"
    write_record(path, passed)
    record = read_record(path)
    day = timedelta(hours=24)
    assert verification_state(record, NOW + timedelta(hours=1), day) == "ok"
    assert verification_state(record, NOW + timedelta(hours=25), day) == "stale"
    assert verification_state(record, NOW + timedelta(hours=1), 3600.0 * 0.5) == "stale"  # seconds
    assert verification_state(record, NOW - timedelta(hours=1), day) == "stale"  # from the future
    write_record(path, failed)
    assert verification_state(read_record(path), NOW, day) == "failed"
    assert verification_state(None, NOW, day) == "stale"
    path.write_text("{ half")
    assert read_record(path) is None
    assert read_record(tmp_path / "missing.json") is None


def test_config_schemas_defaults_and_errors():
    value, errors = validate({}, CALIBRATION_SCHEMA, "f.toml")
    assert not errors and value["target"]["cols"] == CircleGridTarget().cols
    assert value["travel_axis"] == "projector_u"
    _, errors = validate({"travel_axis": "up", "target": {"rows": 1}}, CALIBRATION_SCHEMA, "f.toml")
    assert len(errors) == 2 and all(e.startswith("f.toml: ") for e in errors)
    value, errors = validate({"reference_mm": [200.0, 120.0, 80.0]}, VERIFY_SCHEMA, "f.toml")
    assert not errors and value["tolerance_mm"] == 1.0 and value["max_age_h"] == 24.0
    _, errors = validate({"reference_mm": [200.0, 120.0, 80.0, 1.0]}, VERIFY_SCHEMA, "f.toml")
    assert errors and "reference_mm" in errors[0]


def test_opencv_noise_study_stays_within_the_issue_targets():
    """With 0.03 px feature noise the joint solve meets the targets (a sanity check of
    the default pose set's geometry, independent of the renderer)."""
    rig, obs = _synthetic_observations(noise_px=0.03, seed=3)
    sol = calibrate_devices(obs, {"cam0": (1280, 800)}, (1280, 800))
    for est, true in ((sol.cameras[0].intrinsics.K, rig.cameras[0].K),
                      (sol.projector.intrinsics.K, rig.projector.K)):
        assert abs(est[0, 0] / true[0, 0] - 1) < 0.005
        assert abs(est[0, 2] - true[0, 2]) < 1.0 and abs(est[1, 2] - true[1, 2]) < 1.0


def test_limits_from_a_config_file_refuse_a_calibration(tmp_path):
    from packscan.calibrate.config import limits_from_config
    from packscan.commands.calibrate import load_calibration_config

    config = tmp_path / "cal.toml"
    config.write_text("[calibration]\nmax_camera_rms_px = 0.01\n")
    limits = limits_from_config(load_calibration_config(str(config)))
    with pytest.raises(CalibrationError, match="> limit 0.01 px"):
        write_calibration(tmp_path / "calib.json", _calibration(rms=0.05), limits)
    assert not (tmp_path / "calib.json").exists()


@pytest.mark.parametrize("axes", ["u", "uv"])
def test_belt_points_from_u_only_and_both_axes(axes):
    from packscan.calibrate import calibration_sequence
    from packscan.calibrate.pipeline import belt_points
    from packscan.capture.patterns import default_sequence
    from packscan.sim import render_capture, scene_by_name

    rig = default_rig(1).scaled_cameras(0.25)
    seq = default_sequence(rig.projector.size) if axes == "u" else calibration_sequence(rig.projector.size)
    belt = render_capture(scene_by_name("belt"), rig, seq, seed=2)
    pts = belt_points(belt, rig.projector, rig.cameras, step=2)
    assert len(pts) > 1000
    assert abs(np.median(pts[:, 2])) < 0.05 and np.percentile(np.abs(pts[:, 2]), 95) < 0.5
