"""packscan projector-images: flash images and layout for the configured sequence."""
import json

import cv2
import numpy as np

from packscan.capture.patterns import named_sequence, pattern_values
from packscan.commands.projector_images import write_projector_images
from packscan.config.schema import validate
from packscan.devices.projector import PROJECTOR_SCHEMA


def test_images_and_layout(tmp_path):
    projector, errors = validate({"dmd_size": [96, 64], "first_image": 4}, PROJECTOR_SCHEMA, "a.toml")
    assert errors == []
    cfg = {"projector": projector, "sequence": {"name": "hierarchical"}}
    files = write_projector_images(cfg, tmp_path)
    layout = json.loads((tmp_path / "layout.json").read_text())
    patterns = named_sequence("hierarchical", (96, 64))
    assert len(layout["entries"]) == len(patterns)
    assert layout["image_lut"][0] == 4 and files[0].name == "image_004.png"
    first = layout["entries"][0]
    bgr = cv2.imread(str(files[0]), cv2.IMREAD_UNCHANGED)
    assert bgr.shape == (64, 96, 3)
    expected = np.round(pattern_values(patterns[0], np.arange(96)) * 255)
    channel = {0: 1, 1: 2, 2: 0}[first["number"]]           # G, R, B slots in BGR order
    np.testing.assert_array_equal(bgr[10, :, channel], expected.astype(np.uint8))
