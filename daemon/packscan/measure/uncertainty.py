"""Expanded uncertainty (coverage factor k, default 2) of the cuboid's dimensions and volume."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Uncertainty:
    """Expanded uncertainties: ``length``/``width``/``height`` mm, ``volume`` mm³."""

    length: float
    width: float
    height: float
    volume: float

    def to_json(self) -> dict:
        return {"length": round(self.length, 3), "width": round(self.width, 3),
                "height": round(self.height, 3), "volume": round(self.volume, 1)}


def box_uncertainty(length: float, width: float, height: float, *, noise_mm: float,
                    pixel_mm: float, top_points: int, calibration_relative: float,
                    top_spread: float = 0.0,
                    calibration_mm: float, coverage: float = 2.0,
                    extrapolated: tuple[float, float] = (0.0, 0.0)) -> Uncertainty:
    """Expanded uncertainty of a cuboid measured from sampled surface points.

    Standard uncertainties combined in quadrature, then multiplied by ``coverage``:
    - each side of the footprint: the sampling pitch ``pixel_mm`` and where the
      outline falls in the band of mixed pixels between the object's samples and the
      belt's (each a uniform distribution over one pixel, ``p/√12``), the point noise
      ``noise_mm`` and the calibration offset ``calibration_mm``; a length has two
      sides (with the pitch alone, U95 covered 15 of 18 random boxes' sides);
    - the height: the noise of the top's estimate (``noise_mm`` over √(points/100),
      i.e. a local average of ~100 points, never below ``noise_mm``/10), the belt
      plane (same), ``top_spread`` (how far the top stands above the surface just
      below it: artefacts it may come from) and the calibration offset;
    - every dimension: the calibration scale ``calibration_relative`` × dimension;
    - the length and the width: ``extrapolated`` (mm), the standard uncertainty their
      sides carry from being placed beyond the outermost samples (a rounded flank the
      cameras do not see to its end, a rim hidden behind a bottle's neck).
    The volume combines the relative uncertainties of the three dimensions.
    """
    side = np.sqrt(2.0 * (pixel_mm / np.sqrt(12.0)) ** 2 + noise_mm ** 2 + calibration_mm ** 2)
    top = max(noise_mm / np.sqrt(max(top_points, 1) / 100.0), noise_mm / 10.0) if top_points else noise_mm
    u = {}
    for name, size, base in (("length", length, np.hypot(np.sqrt(2.0) * side, extrapolated[0])),
                             ("width", width, np.hypot(np.sqrt(2.0) * side, extrapolated[1])),
                             ("height", height, np.sqrt(2 * top ** 2 + top_spread ** 2
                                                        + calibration_mm ** 2))):
        u[name] = float(np.hypot(base, calibration_relative * size))
    rel = np.sqrt(sum((u[n] / max(s, 1e-9)) ** 2 for n, s in
                      (("length", length), ("width", width), ("height", height))))
    volume = float(rel * length * width * height)
    return Uncertainty(coverage * u["length"], coverage * u["width"], coverage * u["height"],
                       coverage * volume)
