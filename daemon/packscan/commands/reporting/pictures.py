"""A picture of a part for the report: the fully lit frame of its kept capture.

A capture folder (``packscan-capture/1``) holds every camera's frames; the frame taken
under the projector's ``white`` pattern shows the part as a person sees it (the first
frame where there is none). It is scaled down and returned as PNG bytes; a capture that
was not kept, was pruned, or cannot be read gives None (the report says so).
"""
from __future__ import annotations

import json
import logging
from pathlib import Path

import cv2
import numpy as np

log = logging.getLogger("packscan.report")

#: widest picture put in a report, px
PICTURE_WIDTH = 480


def lit_frame(folder: Path) -> Path:
    """The first camera's frame under the white pattern (else its first frame)."""
    doc = json.loads((folder / "capture.json").read_text(encoding="utf-8"))
    kinds = [p.get("kind") for p in doc["patterns"]]
    images = doc["cameras"][0]["images"]
    return folder / images[kinds.index("white") if "white" in kinds else 0]


def capture_picture(folder: Path | None, width: int = PICTURE_WIDTH) -> bytes | None:
    """PNG bytes (8-bit grey, at most ``width`` px wide) of a kept capture, or None."""
    if folder is None:
        return None
    try:
        image = cv2.imread(str(lit_frame(folder)), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise ValueError("unreadable frame")
        if image.dtype != np.uint8:  # 16-bit frames: scale the full range to 8 bits
            image = cv2.convertScaleAbs(image, alpha=255.0 / max(1, int(image.max())))
        if image.shape[1] > width:
            height = round(image.shape[0] * width / image.shape[1])
            image = cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)
        ok, png = cv2.imencode(".png", image)
        if not ok:
            raise ValueError("PNG encoding failed")
        return png.tobytes()
    except (OSError, ValueError, KeyError, IndexError, TypeError, json.JSONDecodeError) as err:
        log.warning("report: picture of %s not shown: %s", folder.name, err)
        return None
