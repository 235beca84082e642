"""Calibration and verification: from a bare rig to calibrated, and a daily self-check.

Public API:

- :func:`calibrate_captures` (pose captures + an empty-belt capture → a
  :class:`CalibrationRun` with its :class:`Calibration`), :class:`CalibrationSettings`
- :func:`write_calibration` (atomic; refuses beyond :class:`CalibrationLimits`),
  :func:`read_calibration`, :func:`apply_calibration`,
  :func:`station_devices` (the daemon's devices from a calibration)
- :class:`CircleGridTarget`, :func:`detect_target`, :func:`calibration_sequence`
- :func:`check_reference_box`, :func:`write_record`, :func:`read_record`,
  :func:`verification_state` (``ok`` | ``failed`` | ``stale``)
- :data:`CALIBRATION_SCHEMA`, :data:`VERIFY_SCHEMA` (appliance config tables)
"""
from .calibration import (
                          FORMAT,
                          Calibration,
                          CalibrationError,
                          CalibrationLimits,
                          apply_calibration,
                          limit_violations,
                          read_calibration,
                          station_devices,
                          write_calibration,
)
from .config import CALIBRATION_SCHEMA, VERIFY_SCHEMA
from .pipeline import CalibrationRun, CalibrationSettings, calibrate_captures
from .sequence import calibration_sequence
from .target import TARGET_SCHEMA, CircleGridTarget, detect_target, target_from_config
from .verify import VerificationResult, check_reference_box, read_record, verification_state, write_record

__all__ = [
    "CALIBRATION_SCHEMA", "FORMAT", "TARGET_SCHEMA", "VERIFY_SCHEMA", "Calibration",
    "CalibrationError", "CalibrationLimits", "CalibrationRun", "CalibrationSettings",
    "CircleGridTarget", "VerificationResult", "apply_calibration", "calibrate_captures",
    "calibration_sequence", "check_reference_box", "detect_target", "limit_violations",
    "read_calibration", "read_record", "station_devices", "target_from_config", "verification_state",
    "write_calibration", "write_record",
]
