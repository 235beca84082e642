"""Synthetic fringe stacks for the measurement tests (pattern values from the shared
formulas, a known projector-coordinate field, noise)."""
from __future__ import annotations

from typing import Callable

import numpy as np

from packscan.capture.patterns import FlatPattern, Pattern, PhasePattern, pattern_values


def coordinate_field(height: int, width: int, extent: float, rng: np.random.Generator) -> np.ndarray:
    """A smooth, monotone-ish projector coordinate over an image, projector px (H, W)."""
    x = np.arange(width)[None, :] / (width - 1)
    y = np.arange(height)[:, None] / (height - 1)
    s = extent * (0.03 + 0.9 * x + 0.02 * np.sin(2 * np.pi * y) + 0.01 * rng.standard_normal() * x * y)
    return np.broadcast_to(s, (height, width)).astype(np.float64)


def render(patterns: list[Pattern], s_u: np.ndarray, s_v: np.ndarray | None = None, *,
           albedo: np.ndarray | float = 0.8, ambient: float = 20.0, noise: float = 1.0,
           rng: np.random.Generator | None = None, dtype=np.uint8,
           response: Callable[[np.ndarray], np.ndarray] | None = None,
           footprint: float = 0.0) -> np.ndarray:
    """(n, H, W) images of ``patterns`` seen where the projector coordinate is ``s_u``
    (and ``s_v``): ``ambient + 200·albedo·response(value) + noise``, rounded and clipped.

    ``response``: the projector's true response to a pattern value in [0, 1] (default
    linear); ``footprint``: projector px each camera pixel integrates over along the
    coded axis (soft Gray edges and slightly damped fringes, as a real pixel sees them).
    """
    rng = rng or np.random.default_rng(0)
    full = 255.0 if dtype == np.uint8 else 65535.0
    scale = full / 255.0
    respond = response or (lambda v: v)
    offsets = (np.arange(8) + 0.5) / 8.0 - 0.5 if footprint > 0 else np.zeros(1)
    out = np.empty((len(patterns),) + s_u.shape, dtype=dtype)
    for i, p in enumerate(patterns):
        s = s_u if isinstance(p, FlatPattern) or p.axis == "u" else s_v
        value = np.mean([respond(pattern_values(p, s + d * footprint).astype(np.float64)) for d in offsets], axis=0)
        image = (ambient + 200.0 * albedo * value) * scale + noise * scale * rng.standard_normal(s_u.shape)
        out[i] = np.clip(np.rint(image), 0, full).astype(dtype)
    return out


def power_response(gamma: float, gain: float = 1.0, floor: float = 0.0) -> Callable[[np.ndarray], np.ndarray]:
    """A projector response ``gain·v**gamma + floor`` (the real set kamino_object2 is
    close to gain 0.93, gamma 2.5, floor 0.02)."""
    return lambda v: gain * np.power(v, gamma) + floor


def srgb_response(v: np.ndarray) -> np.ndarray:
    """The sRGB display curve: linear toe, then a 2.4 power (about gamma 2.2 overall;
    not a power law)."""
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def ideal_decode(images: np.ndarray, patterns: list[Pattern], s_true: np.ndarray, axis: str = "u",
                 response: Callable[[np.ndarray], np.ndarray] | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The best decode of ``images`` the finest phase set of ``axis`` allows: its
    wrapped phase, corrected for the true ``response`` (an oracle look-up of the phase
    an N-step decode measures under it, written here apart from the product's), with
    the fringe order taken from the truth ``s_true``. Returns ``(s, modulation)``
    float64 (H, W), projector px and grey levels."""
    sets: dict[float, list] = {}
    for i, p in enumerate(patterns):
        if isinstance(p, PhasePattern) and p.axis == axis:
            sets.setdefault(p.period, []).append((i, p.shift, p.steps))
    period = min(sets)
    members = sets[period]
    steps = members[0][2]
    num = sum(images[i].astype(np.float64) * np.sin(2 * np.pi * n / steps) for i, n, _ in members)
    den = sum(images[i].astype(np.float64) * np.cos(2 * np.pi * n / steps) for i, n, _ in members)
    psi = np.mod(np.arctan2(num, den), 2 * np.pi)
    if response is not None:
        true = np.linspace(0.0, 2 * np.pi, 8192, endpoint=False)
        delta = 2 * np.pi * np.arange(steps) / steps
        values = response(0.5 + 0.5 * np.cos(true[:, None] - delta[None, :]))
        seen = np.arctan2((values * np.sin(delta)).sum(1), (values * np.cos(delta)).sum(1))
        seen = true + np.angle(np.exp(1j * (seen - true)))  # continuous
        psi = np.mod(np.interp(psi, np.concatenate([seen - 2 * np.pi, seen, seen + 2 * np.pi]),
                               np.concatenate([true - 2 * np.pi, true, true + 2 * np.pi])), 2 * np.pi)
    frac = psi / (2 * np.pi)
    order = np.rint(s_true / period - frac)
    return (order + frac) * period, 2.0 / steps * np.hypot(num, den)
