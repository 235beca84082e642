"""`packscan calibrate --live` on the simulated line: the trigger board (posix firmware),
the simulated DLPC350 and camera acquire the calibration pose sequence while the
simulator places the target at each pose and then clears the belt; the result is
written, is near the rig's truth, and the daemon's start-up self-check passes with it.

Slow-ish (a few poses of 26 patterns at 640 x 400, the fewest the config accepts, plus
one line start): marked slow."""
import json

import pytest

from packscan.calibrate import read_calibration
from packscan.cli import main
from packscan.commands.calibrate import errors_vs_truth
from packscan.sim import rig_from_config
from packscan.station.build import build_line, load_config

from .simline import need_posix_board, run, sim_config

POSES = 4  # calibration.min_poses for this test: few poses keep the CPU cost bounded


@pytest.mark.slow
def test_live_calibration_on_the_simulated_line_passes_the_self_check(tmp_path, capsys):
    need_posix_board()
    cfg_path = sim_config(tmp_path, **{"calibration.min_poses": str(POSES)})
    out, report = tmp_path / "calibration-live.json", tmp_path / "calibration-live.png"
    assert main(["calibrate", "--live", "--config", str(cfg_path), "--out", str(out),
                 "--report", str(report)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["poses"] == POSES and summary["rms_px"]["cam0"] < 0.5
    assert report.read_bytes()[:4] == b"\x89PNG"

    cfg = load_config(str(cfg_path))
    errors = errors_vs_truth(read_calibration(out), rig_from_config(cfg["sim"]["rig"]))
    print(json.dumps(errors))
    for device in ("cam0", "projector"):  # few poses at 640 x 400: looser than the offline test
        assert abs(errors[device]["fx_pct"]) < 0.5 and abs(errors[device]["fy_pct"]) < 0.5, errors
        assert errors[device]["centre_mm"] < 5.0, errors

    checked = sim_config(tmp_path, **{"calibration.file": f'"{out}"', "verify.required": "true",
                                      "verify.at_start": "true"})

    async def start_and_stop():
        line = build_line(load_config(str(checked)), plc_sim=False)
        await line.start()
        try:
            return line.verifier.record, line.verifier.state
        finally:
            await line.stop()

    record, state = run(start_and_stop())
    assert state == "ok" and record["passed"], record


def test_live_calibration_needs_an_appliance_config(capsys, tmp_path):
    assert main(["calibrate", "--live", "--out", str(tmp_path / "c.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("packscan: calibrate --live: ") and "\n" not in err
    assert not (tmp_path / "c.json").exists()


def test_live_pose_count_below_the_minimum_is_refused(capsys, tmp_path):
    cfg_path = sim_config(tmp_path)
    assert main(["calibrate", "--live", "--config", str(cfg_path), "--pose-count", "2",
                 "--out", str(tmp_path / "c.json")]) == 2
    assert "--pose-count: 2 is out of range" in capsys.readouterr().err
