"""A results store like a station's after a run, for the batch-report tests and bench.

Records are what ``station.recording.result_record`` stores for a judged part (figures,
reasons, the station's state and the verdict's requirements); kept captures are small
``packscan-capture/1`` folders whose lit frame is a drawn box (enough for the report's
pictures; the measurement never reads them).
"""
from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from packscan.compliance import guard_band_decision
from packscan.compliance.codes import VerdictCode
from packscan.store import ResultStore

START = 1_797_600_000.0  # 2026-12-18T...Z: the first result's time
VERDICT = {"pass": int(VerdictCode.PASS), "fail": int(VerdictCode.FAIL),
           "indeterminate": int(VerdictCode.INDETERMINATE)}
REASON = {"fail": ["void_ratio_over_limit"], "indeterminate": ["void_ratio_within_uncertainty"],
          "pass": []}


def capture_folder(folder: Path, seed: int) -> Path:
    """A tiny capture: one camera, a phase frame and the white frame (a lit box)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "cam0").mkdir(exist_ok=True)
    rng = np.random.default_rng(seed)
    lit = np.full((200, 320), 40, np.uint8)
    x, y = int(rng.integers(60, 100)), int(rng.integers(40, 70))
    cv2.rectangle(lit, (x, y), (x + 150, y + 90), 210, -1)
    cv2.imwrite(str(folder / "cam0" / "000.png"), lit // 2)
    cv2.imwrite(str(folder / "cam0" / "001.png"), lit)
    doc = {"format": "packscan-capture/1", "belt": True,
           "patterns": [{"kind": "phase", "axis": "u", "period": 64.0, "steps": 4, "shift": 0},
                        {"kind": "white"}],
           "cameras": [{"name": "cam0", "size": [320, 200], "images": ["cam0/000.png", "cam0/001.png"]}]}
    (folder / "capture.json").write_text(json.dumps(doc), encoding="utf-8")
    return folder


def station(self_check: str = "ok", passed: bool | None = True) -> dict:
    return {"name": "line 3 station", "simulated": True, "calibration": "calibration.json",
            "self_check": self_check, "self_check_time": "2026-12-18T08:00:00+00:00",
            "self_check_passed": passed}


def record(i: int, x: float, u: float, sku: str, index: int, state: dict, t: float) -> dict:
    result = guard_band_decision(x, u, 30.0)
    mass = 410.0
    return {"time": t, "part_id": i % 65536, "sequence": i, "recipe": sku, "recipe_index": index,
            "verdict": VERDICT[result], "reasons": REASON[result],
            "figures": {"length_mm": 240.0, "width_mm": 160.0, "height_mm": 119.0,
                        "void_ratio": x, "void_limit": 30.0, "void_uncertainty": u,
                        "plot_ratio": 5.5},
            "cycle_ms": 210.0, "device_state": {}, "fault_code": 0, "source": "plc",
            "station": state,
            "requirements": [
                {"name": "void_ratio", "status": result, "figure": x, "limit": 30.0}
                | ({} if result == "pass" else {"why": f"X = {x:.2f} %"}),
                {"name": "layers", "status": "pass", "figure": 3, "limit": 3},
                {"name": "packaging_mass", "status": "pass", "figure": mass, "limit": 2000.0}]}


def build_store(data: Path, n: int, *, sku: str = "TEA-GIFT-250", index: int = 1, seed: int = 1,
                other_every: int = 0, keep_rejects: bool = True, self_check=lambda i: station(),
                start: float = START) -> list[int]:
    """Write ``n`` results of ``sku`` one second apart (and, every ``other_every``, one of
    another SKU between them); returns the ids of the ``sku`` rows."""
    rng = np.random.default_rng(seed)
    ids = []
    captures = data.parent / "capture-sources"
    with ResultStore(data, capture_quota_mb=1000) as store:
        for i in range(n):
            t = start + i
            if other_every and i % other_every == 0:
                store.append(record(i, 20.0, 1.0, "CANDY-20x5", 2, self_check(i), t - 0.5))
            x, u = float(rng.normal(28.9, 0.35)), float(rng.uniform(0.8, 1.1))
            row = store.append(record(i, x, u, sku, index, self_check(i), t))
            ids.append(row)
            if keep_rejects and guard_band_decision(x, u, 30.0) != "pass":
                store.keep_capture(capture_folder(captures / str(row), row), row)
    return ids
