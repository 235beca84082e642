"""The pattern sequence of a calibration pose: both projector axes, so every target
feature gets both projector coordinates (built from :mod:`packscan.capture.patterns` only)."""
from __future__ import annotations

import math

from ..capture.patterns import Pattern, hierarchical_sequence, with_flats

FINE_PERIOD_PX = 12.0


def calibration_sequence(projector_size: tuple[int, int], steps: int = 4) -> list[Pattern]:
    """Hierarchical phase sets along ``u`` and along ``v`` (coarsest 10 % wider than
    the projector, finest 12 px, the middle their geometric mean) + white + black:
    26 images for 4 steps."""
    seq: list[Pattern] = []
    for axis, extent in (("u", int(projector_size[0])), ("v", int(projector_size[1]))):
        coarse = float(math.ceil(1.1 * extent))
        middle = float(round(math.sqrt(coarse * FINE_PERIOD_PX)))
        seq += hierarchical_sequence(axis, extent, [coarse, middle, FINE_PERIOD_PX], steps)
    return with_flats(seq)
