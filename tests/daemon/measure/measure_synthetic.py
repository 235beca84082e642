"""Synthetic fringe stacks for the measurement tests (pattern values from the shared
formulas, a known projector-coordinate field, noise)."""
from __future__ import annotations

import numpy as np

from packscan.capture.patterns import FlatPattern, Pattern, pattern_values


def coordinate_field(height: int, width: int, extent: float, rng: np.random.Generator) -> np.ndarray:
    """A smooth, monotone-ish projector coordinate over an image, projector px (H, W)."""
    x = np.arange(width)[None, :] / (width - 1)
    y = np.arange(height)[:, None] / (height - 1)
    s = extent * (0.03 + 0.9 * x + 0.02 * np.sin(2 * np.pi * y) + 0.01 * rng.standard_normal() * x * y)
    return np.broadcast_to(s, (height, width)).astype(np.float64)


def render(patterns: list[Pattern], s_u: np.ndarray, s_v: np.ndarray | None = None, *,
           albedo: np.ndarray | float = 0.8, ambient: float = 20.0, noise: float = 1.0,
           rng: np.random.Generator | None = None, dtype=np.uint8) -> np.ndarray:
    """(n, H, W) images of ``patterns`` seen where the projector coordinate is ``s_u``
    (and ``s_v``): ``ambient + 200·albedo·value + noise``, rounded and clipped."""
    rng = rng or np.random.default_rng(0)
    full = 255.0 if dtype == np.uint8 else 65535.0
    scale = full / 255.0
    out = np.empty((len(patterns),) + s_u.shape, dtype=dtype)
    for i, p in enumerate(patterns):
        s = s_u if isinstance(p, FlatPattern) or p.axis == "u" else s_v
        value = pattern_values(p, s)
        image = (ambient + 200.0 * albedo * value) * scale + noise * scale * rng.standard_normal(s_u.shape)
        out[i] = np.clip(np.rint(image), 0, full).astype(dtype)
    return out
