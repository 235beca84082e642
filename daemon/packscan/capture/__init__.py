"""The capture contract (``contracts/capture-format.md``): what the projector showed
(:mod:`.patterns`: phase, Gray code, flat fields, and the named sequences) and the
folder that holds one object's images with every device's calibration (:mod:`.folder`).

Everything above reads and writes captures through this package: the measurement,
the calibration, the simulator, the replay camera and the station's recorder.
"""
from .folder import (
                     FORMAT,
                     Camera,
                     Capture,
                     CaptureError,
                     Device,
                     JsonChecker,
                     Projector,
                     capture_to_dict,
                     load_capture_images,
                     read_capture,
                     truth_box,
                     write_capture,
)

__all__ = ["FORMAT", "Camera", "Capture", "CaptureError", "Device", "JsonChecker", "Projector",
           "capture_to_dict", "load_capture_images", "read_capture", "truth_box", "write_capture"]
