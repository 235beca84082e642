"""Fringe images to absolute projector coordinates (pure, vectorised).

Wrapped phases come from :func:`packscan.capture.patterns.wrapped_phase` and Gray codes from
:func:`packscan.capture.patterns.gray_decode` — the contract's formulas live there only. This
module adds the masks (modulation, saturation, shadow) and the fringe order by the
contract's three schemes: hierarchical multi-period, Gray code + phase (plain or
complementary) and heterodyne (beat periods).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..capture.patterns import GraySet, Pattern, PhaseSet, beat_period, gray_decode, group_patterns, wrapped_phase
from ..errors import PackscanError
from .options import MeasureOptions

TWO_PI = np.float32(2.0 * np.pi)


@dataclass
class AxisDecode:
    """One projector axis of one camera. Arrays are (H, W) over the decoded region.

    ``s``: float32 absolute projector coordinate (projector px), NaN where invalid;
    ``modulation``: float32 fringe amplitude B of the finest set (image units);
    ``valid``: bool; ``scheme``: how the fringe order was found.
    """

    axis: str
    s: np.ndarray
    modulation: np.ndarray
    valid: np.ndarray
    scheme: str
    finest_period: float
    saturated: np.ndarray | None = None  # bool (H, W): a phase image of this axis at full scale


@dataclass(frozen=True)
class AxisPlan:
    """Which sets decode one axis, and by which scheme."""

    axis: str
    scheme: str  # "single" | "hierarchical" | "gray" | "heterodyne"
    phase_sets: tuple[PhaseSet, ...]  # coarsest first (gray: the one set)
    gray_set: GraySet | None = None


def plan_decoding(patterns: list[Pattern], projector_size: tuple[int, int]) -> list[AxisPlan]:
    """Choose the fringe-order scheme of every coded axis.

    Raises :class:`PackscanError` ("patterns: ...") when an axis cannot be unwrapped.
    """
    phase_sets, gray_sets, _ = group_patterns(patterns)
    plans = []
    for axis in ("u", "v"):
        sets = [p for p in phase_sets if p.axis == axis]  # coarsest first
        grays = [g for g in gray_sets if g.axis == axis]
        if not sets:
            if grays:
                raise PackscanError(f"patterns: axis {axis}: a Gray code needs a phase set to refine")
            continue
        extent = projector_size[0] if axis == "u" else projector_size[1]
        if grays:
            gray = grays[0]
            match = [p for p in sets if np.isclose(gray.width, p.period)
                     or np.isclose(2 * gray.width, p.period)]
            if not match:
                raise PackscanError(f"patterns: axis {axis}: gray width {gray.width:g} is neither "
                                    f"the period nor half the period of any phase set")
            if (gray.width * (1 << gray.bits)) < extent - 0.5:
                raise PackscanError(f"patterns: axis {axis}: {gray.bits} gray bits of width "
                                    f"{gray.width:g} do not cover the projector extent {extent} px")
            plans.append(AxisPlan(axis, "gray", (match[-1],), gray))
        elif sets[0].period >= extent - 0.5:
            plans.append(AxisPlan(axis, "single" if len(sets) == 1 else "hierarchical", tuple(sets)))
        else:
            periods = sorted(p.period for p in sets)
            if len(periods) < 2 or heterodyne_chain(periods, extent) is None:
                raise PackscanError(f"patterns: axis {axis}: periods {', '.join(f'{p:g}' for p in periods)} "
                                    f"can be unwrapped neither hierarchically nor by their beats "
                                    f"over the projector extent {extent} px")
            plans.append(AxisPlan(axis, "heterodyne", tuple(sets)))
    if not plans:
        raise PackscanError("patterns: no phase set: nothing to decode")
    return plans


def heterodyne_chain(periods: list[float], extent: float) -> list[tuple[float, tuple[int, ...]]] | None:
    """The synthetic periods of a heterodyne set, coarsest first, down to the finest real one.

    Each entry is ``(period, weights)``: the phase of that period is
    ``Σ weights[i] · ψ_i`` (mod 2π) over the real sets sorted by ascending period.
    Returns None when no beat covers ``extent``.
    """
    n = len(periods)
    level = [(float(p), tuple(int(i == j) for j in range(n))) for i, p in enumerate(sorted(periods))]
    found = list(level)
    while len(level) > 1 and max(p for p, _ in level) < extent - 0.5:
        level.sort(key=lambda e: e[0])
        nxt = []
        for (pa, wa), (pb, wb) in zip(level[:-1], level[1:]):
            if np.isclose(pa, pb):
                continue
            nxt.append((beat_period(pa, pb), tuple(a - b for a, b in zip(wa, wb))))
        if not nxt:
            return None
        level = nxt
        found.extend(level)
    top = max(p for p, _ in level)
    if top < extent - 0.5:
        return None
    chain = sorted({p: w for p, w in found if p <= top}.items(), key=lambda e: -e[0])
    return chain


def _unwrap(s_coarse: np.ndarray, psi: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """Absolute coordinate of wrapped phase ``psi`` (rad) of ``period`` from the estimate
    ``s_coarse`` (projector px). Returns ``(s, residual)``, residual in fringes."""
    frac = psi * np.float32(1.0 / (2.0 * np.pi))
    x = s_coarse * np.float32(1.0 / period) - frac
    order = np.rint(x)
    residual = np.abs(x - order)
    return ((order + frac) * np.float32(period)).astype(np.float32, copy=False), residual


def saturated_mask(stack: np.ndarray, margin: float) -> np.ndarray:
    """Pixels (H, W) where any image of ``stack`` (n, H, W) reaches full scale less
    ``margin`` (in 8-bit units; 16-bit images scale it)."""
    top = np.iinfo(stack.dtype).max if np.issubdtype(stack.dtype, np.integer) else 1.0
    return np.max(stack, axis=0) >= top - margin * (257 if stack.dtype == np.uint16 else 1)


def decode_axis(images: np.ndarray, plan: AxisPlan, flats: dict[str, int],
                options: MeasureOptions, extent: int) -> AxisDecode:
    """Decode one axis from a camera's (n_patterns, H, W) stack (any region of it).

    Validity: B ≥ ``min_modulation`` in every set used, no saturated phase image,
    white − black ≥ ``min_contrast`` where both flats exist, an unwrapping residual
    ≤ ``max_unwrap_residual`` fringes, and 0 ≤ s < extent.
    """
    scale = 257.0 if images.dtype == np.uint16 else 1.0
    min_mod = np.float32(options.min_modulation * scale)
    valid = np.ones(images.shape[1:], dtype=bool)
    saturated = np.zeros(images.shape[1:], dtype=bool)
    decoded = {}
    for pset in plan.phase_sets:
        stack = images[list(pset.indices)]
        psi, mod, offset = wrapped_phase(stack, pset.shifts, pset.steps)
        valid &= mod >= min_mod
        saturated |= saturated_mask(stack, options.saturation_margin)
        decoded[pset.period] = (psi, mod, offset)
    valid &= ~saturated
    if "white" in flats and "black" in flats:
        white = images[flats["white"]].astype(np.float32)
        valid &= (white - images[flats["black"]]) >= np.float32(options.min_contrast * scale)
    finest = min(decoded)
    psi_f, mod_f, offset_f = decoded[finest]
    max_res = np.float32(options.max_unwrap_residual)

    if plan.scheme in ("single", "hierarchical"):
        periods = sorted(decoded, reverse=True)
        s = decoded[periods[0]][0] * np.float32(periods[0] / (2 * np.pi))
        for period in periods[1:]:
            s, residual = _unwrap(s, decoded[period][0], period)
            valid &= residual <= max_res
    elif plan.scheme == "gray":
        s = _gray_coarse(images, plan.gray_set, flats, offset_f)
        if np.isclose(plan.gray_set.width, finest):  # stripe = fringe: order directly
            s = (np.floor(s / np.float32(finest)) + psi_f / TWO_PI) * np.float32(finest)
        else:  # complementary: the half-period code corrects stripe-edge errors
            s, _ = _unwrap(s, psi_f, finest)
    else:  # heterodyne
        periods = sorted(decoded)
        psis = [decoded[p][0] for p in periods]
        chain = heterodyne_chain(periods, extent)
        s = None
        for period, weights in chain:
            psi = np.zeros_like(psi_f)
            for w, ph in zip(weights, psis):
                if w:
                    psi += np.float32(w) * ph
            psi = np.mod(psi, TWO_PI)
            if s is None:
                s = psi * np.float32(period / (2 * np.pi))
            else:
                s, residual = _unwrap(s, psi, period)
                valid &= residual <= max_res
    valid &= (s >= -0.5) & (s < extent - 0.5)
    if options.mixed_pixel_ratio > 0:
        valid &= ~_mixed_pixels(mod_f, _reference_modulation(decoded, images, flats, offset_f),
                                valid, options.mixed_pixel_ratio)
    s = np.where(valid, s, np.float32(np.nan)).astype(np.float32, copy=False)
    return AxisDecode(plan.axis, s, mod_f, valid, plan.scheme, float(finest), saturated)


def _reference_modulation(decoded: dict, images: np.ndarray, flats: dict[str, int],
                          offset: np.ndarray) -> np.ndarray:
    """What the finest set's modulation is compared with to find mixed pixels: the
    coarsest set's modulation, else half of white − black, else the mean level."""
    if len(decoded) > 1:
        return decoded[max(decoded)][1]
    if "white" in flats and "black" in flats:
        return (images[flats["white"]].astype(np.float32) - images[flats["black"]]) * np.float32(0.5)
    return offset


def _mixed_pixels(mod_fine: np.ndarray, reference: np.ndarray, valid: np.ndarray,
                  ratio: float) -> np.ndarray:
    """Pixels that straddle a depth edge: their light mixes two fringe phases, which
    cancel in the finest set far more than in a coarse one (or than in the flat
    frames), so ``mod_fine / reference`` drops well below its typical value."""
    contrast = mod_fine / np.maximum(reference, np.float32(1e-3))
    sample = contrast[::7, ::7][valid[::7, ::7]]
    if sample.size < 20:
        return np.zeros(valid.shape, dtype=bool)
    return contrast < np.float32(ratio * np.median(sample))


def _gray_coarse(images: np.ndarray, gray: GraySet, flats: dict[str, int],
                 offset: np.ndarray) -> np.ndarray:
    """Centre of the decoded Gray stripe, projector px (float32 (H, W)).

    Bits are thresholded against the inverted images when projected, else against the
    mid-level of white and black, else against the phase images' mean ``offset``.
    """
    direct = images[list(gray.indices)]
    if gray.inverted_indices is not None:
        bits = direct > images[list(gray.inverted_indices)]
    else:
        if "white" in flats and "black" in flats:
            threshold = (images[flats["white"]].astype(np.float32) + images[flats["black"]]) * 0.5
        else:
            threshold = offset
        bits = direct > threshold[None]
    stripe = gray_decode(bits)
    return (stripe.astype(np.float32) + np.float32(0.5)) * np.float32(gray.width)


def decode_camera(images: np.ndarray, patterns: list[Pattern], projector_size: tuple[int, int],
                  options: MeasureOptions | None = None) -> dict[str, AxisDecode]:
    """All coded axes of one camera: ``{"u": AxisDecode, "v": ...}``.

    ``images``: (n_patterns, H, W) uint8/uint16 (or a region of every image);
    ``projector_size``: (width, height) projector px.
    """
    options = options or MeasureOptions()
    _, _, flats = group_patterns(patterns)
    out = {}
    for plan in plan_decoding(patterns, projector_size):
        extent = projector_size[0] if plan.axis == "u" else projector_size[1]
        out[plan.axis] = decode_axis(images, plan, flats, options, extent)
    return out
