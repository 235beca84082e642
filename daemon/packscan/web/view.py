"""What the web process is told about the station at its start (plain, picklable data):
the active configuration with its secrets hidden, where the self-check record and the
calibration report pictures are, and which recipes may be taught."""
from __future__ import annotations

import json
import re
from pathlib import Path

from ..station.selfcheck import record_path

#: keys whose values are never shown (the TLS key's path is shown only as "set")
SECRET = re.compile(r"(key|secret|password|passwd|token|credential)", re.IGNORECASE)
HIDDEN = "(hidden)"


def redacted(value, key: str = ""):
    """``value`` (a config tree) with every secret-looking key's value hidden."""
    if key and SECRET.search(key) and not isinstance(value, (dict, list)):
        return HIDDEN if value not in ("", None) else value
    if isinstance(value, dict):
        return {k: redacted(v, k) for k, v in value.items() if not str(k).startswith("_")}
    if isinstance(value, list):
        return [redacted(v) for v in value]
    return value


def station_view(cfg: dict) -> dict:
    """The view of a loaded appliance config (``load_config``'s, with ``_recipes``)."""
    recipes = cfg.get("_recipes")
    teachable = []
    if recipes is not None:
        teachable = [{"sku": r.sku, "index": r.index, "products": len(r.products)}
                     for r in recipes.recipes.values() if r.edition == "2009"]
    calibration = cfg["calibration"]["file"]
    record = record_path(cfg)
    return {"station": cfg["appliance"]["name"], "simulated": cfg["appliance"]["simulated"],
            "config_file": cfg.get("_file", ""), "recipes_file": cfg["recipes"]["file"],
            "verify_record": str(record), "verify_png": str(record.with_suffix(".png")),
            "calibration_file": calibration, "data_dir": cfg["storage"]["data_dir"],
            "teachable": teachable,
            "config_text": json.dumps(redacted(cfg), indent=2, ensure_ascii=False, default=str)}


def calibration_pictures(view: dict) -> list[Path]:
    """The self-check's ``verification.png`` and the calibration report pictures: PNGs
    named after the calibration file (``calibration.json`` → ``calibration*.png``) in its
    folder or in the data folder (``packscan calibrate --report``)."""
    out = []
    png = view.get("verify_png")
    if png and Path(png).is_file():
        out.append(Path(png))
    calibration = view.get("calibration_file")
    if calibration:
        stem = Path(calibration).stem
        for folder in {Path(calibration).parent, Path(view.get("data_dir", "."))}:
            out += sorted(p for p in folder.glob(f"{stem}*.png") if p.is_file() and p not in out)
    return out
