"""From a part result to the results store: the stored record, and the captures kept.

Runs in a worker thread (SQLite and PNG writing never block the event loop). The
store's own guarantee (ids and hashes assigned at append, rows that cannot be written
wait in memory) keeps every result; :class:`Recorder` only decides what goes in and
which captures are kept under the quota (rejects by default: fail, indeterminate and
no measurement, so a QA officer can look at what the line rejected).
"""
from __future__ import annotations

import logging
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np

from ..capture import write_capture
from .cycle import PartResult

log = logging.getLogger("packscan.station.recording")

REJECT_VERDICTS = (2, 3, 4)
PREVIEW_NAME = "preview.npz"  # beside a kept capture's capture.json


def result_record(result: PartResult) -> dict:
    """The store record of a result (see :mod:`packscan.store.results` for the keys)."""
    t, v, m = result.trigger, result.verdict or {}, result.measurement or {}
    box = m.get("box") or {}
    figures = {
        "length_mm": box.get("length"), "width_mm": box.get("width"),
        "height_mm": box.get("height"), "box_volume_mm3": box.get("volume"),
        "object_volume_mm3": m.get("volume"), "void_ratio": v.get("void_ratio"),
        "void_limit": v.get("limit"), "void_uncertainty": v.get("uncertainty"),
        "plot_ratio": v.get("plot_ratio"), "acquire_ms": result.acquire_ms,
        "measure_ms": result.measure_ms, "gross_mass_g": t.gross_mass_g,
    }
    record = {
        "part_id": t.part_id, "sequence": t.index, "recipe": v.get("sku") or "",
        "recipe_index": t.recipe_index, "verdict": result.verdict_code,
        "reasons": v.get("reasons", []),
        "figures": {k: float(x) for k, x in figures.items()
                    if isinstance(x, (int, float)) and math.isfinite(x)},
        "cycle_ms": result.cycle_ms, "device_state": result.device_state,
        "fault_code": result.fault_code, "source": t.source,
    }
    if result.verdict:  # the whole verdict object, for the part's page
        record["verdict_json"] = result.verdict
    if box:
        record["box"] = box
    if result.message:
        record["message"] = result.message
    if v.get("requirements"):  # each requirement's outcome; why, where it is not a pass
        record["requirements"] = [_stored_requirement(r) for r in v["requirements"]]
    if v.get("station"):
        record["station"] = v["station"]
    if result.truth:
        record["truth"] = result.truth
    return record


def _stored_requirement(requirement: dict) -> dict:
    kept = {k: requirement.get(k) for k in ("name", "status", "figure", "limit")}
    if requirement.get("status") != "pass":
        kept["why"] = requirement.get("why")
    return kept


class Recorder:
    """``add(result)`` stores one result (thread-safe, call in order)."""

    def __init__(self, store, keep: str = "rejects"):
        self.store, self.keep = store, keep
        self.kept = 0

    def add(self, result: PartResult) -> int:
        row_id = self.store.append(result_record(result))
        if self._should_keep(result):
            self._keep_capture(result, row_id)
        return row_id

    def _should_keep(self, result: PartResult) -> bool:
        if result.capture is None or self.keep == "none":
            return False
        return self.keep == "all" or result.verdict_code in REJECT_VERDICTS

    def _keep_capture(self, result: PartResult, row_id: int) -> None:
        incoming = Path(self.store.data_dir) / "incoming"
        folder = None
        try:
            incoming.mkdir(parents=True, exist_ok=True)
            folder = Path(tempfile.mkdtemp(prefix=f"part-{result.part_id}-", dir=incoming))
            capture = result.capture
            if result.truth is not None and capture.truth is None:
                capture.truth = result.truth
            write_capture(folder / "capture", capture)
            preview = (result.measurement or {}).get("preview")
            if preview is not None:  # the part page's height map and 3D view
                np.savez_compressed(folder / "capture" / PREVIEW_NAME, height=preview["height"],
                                    origin=np.asarray(preview["origin"]), cell=preview["cell"],
                                    cloud=preview["cloud"])
            if self.store.keep_capture(folder / "capture", row_id, move=True) is not None:
                self.kept += 1
        except Exception as err:  # a full disk must not cost the result, only the capture
            log.warning("capture of part %d not kept: %s", result.part_id, err)
        finally:
            if folder is not None:
                shutil.rmtree(folder, ignore_errors=True)

    @property
    def fault_code(self) -> int:
        return self.store.fault_code

    def close(self) -> None:
        self.store.close()
