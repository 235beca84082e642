"""Fringe images to absolute projector coordinates (pure, vectorised).

Wrapped phases come from :func:`packscan.capture.patterns.wrapped_phase` and Gray codes from
:func:`packscan.capture.patterns.gray_decode` — the contract's formulas live there only. This
module adds the masks (modulation, saturation, shadow), the projector's response
(:mod:`.response`: the declared gamma, or an estimate where that is wrong) and the fringe
order by the contract's three schemes: hierarchical multi-period, Gray code + phase
(plain or complementary) and heterodyne (beat periods). Every phase set of an axis below
the coarse order (the Gray code, or the coarsest or beat period) is unwrapped in turn,
coarse to fine, so the coordinate is the finest set's.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from ..capture.patterns import GraySet, Pattern, PhaseSet, beat_period, gray_decode, group_patterns, wrapped_phase
from ..errors import PackscanError
from .options import MeasureOptions
from .response import (
    MAX_FIT_SAMPLES,
    MAX_REFINE_SAMPLES,
    TABLE_SIZE,
    PhaseCorrection,
    ResponseEstimate,
    chosen_gamma,
    estimate_response,
    phase_correction,
    refine_by_harmonics,
)

TWO_PI = np.float32(2.0 * np.pi)
MAX_REFINE_RATIO = 4.0
"""The two finest sets of an axis show each other's phase-error harmonics only while the
coarser one's noise (which grows with its period) is comparable to the finer one's."""
MIXED_REFERENCE_RATIO = 4.0
"""A coarse set serves as the mixed-pixel reference when its period is at least this
many times the finest (else the flat frames do, where projected)."""


@dataclass
class AxisDecode:
    """One projector axis of one camera. Arrays are (H, W) over the decoded region.

    ``s``: float32 absolute projector coordinate (projector px), NaN where invalid;
    ``modulation``: float32 fringe amplitude B of the finest set (image units);
    ``valid``: bool; ``scheme``: how the fringe order was found; ``gamma``: the
    projector response the phases were corrected for; ``response``: the response fitted
    to the images (a diagnostic; None without white and black frames);
    ``refinement_px``: the largest correction (projector px) the two finest sets' phase
    error harmonics added to the finest set beyond that response (0: none).
    """

    axis: str
    s: np.ndarray
    modulation: np.ndarray
    valid: np.ndarray
    scheme: str
    finest_period: float
    saturated: np.ndarray | None = None  # bool (H, W): a phase image of this axis at full scale
    gamma: float = 1.0
    response: ResponseEstimate | None = None
    refinement_px: float = 0.0  # largest correction the sets' harmonics added to the finest set


@dataclass(frozen=True)
class AxisPlan:
    """Which sets decode one axis, and by which scheme."""

    axis: str
    scheme: str  # "single" | "hierarchical" | "gray" | "heterodyne"
    phase_sets: tuple[PhaseSet, ...]  # coarsest first (gray: the set its stripes order, then every finer one)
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
            ordered = match[-1].period
            plans.append(AxisPlan(axis, "gray", tuple(p for p in sets if p.period <= ordered), gray))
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
                options: MeasureOptions, extent: int, gamma: float = 1.0,
                response: ResponseEstimate | None = None) -> AxisDecode:
    """Decode one axis from a camera's (n_patterns, H, W) stack (any region of it).

    ``gamma``: the projector's declared response (projected = value ** gamma);
    ``response``: a response already fitted to these images (e.g. by a preview decode
    of the whole frame), else one is fitted here.
    Validity: B ≥ ``min_modulation`` in every set used (times the noise gain of the
    set's response correction at the pixel's phase: a corrected phase is noisier where
    the response is flat), no saturated phase image,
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
    if response is None:
        response = _fit_response(images, plan, flats, decoded, valid, gamma, options)
    used_gamma = response.gamma if response is not None and response.used else gamma
    # the phases as a linear projector would have shown them
    corrections = {p.period: phase_correction(used_gamma, p.steps) for p in plan.phase_sets}
    for pset in plan.phase_sets:  # where a correction amplifies noise, B must be larger
        if corrections[pset.period] is not None:
            psi, mod, _ = decoded[pset.period]
            valid &= mod >= min_mod * corrections[pset.period].noise_gain(psi)
    stripes = None
    if plan.scheme == "gray":  # the Gray stripe's centre, which no correction changes
        stripes = _gray_coarse(images, plan.gray_set, flats, decoded[plan.phase_sets[0].period][2])
    refinement_px = 0.0
    pair = _refinable_pair(plan)
    if pair is not None:  # what the power law left: the phase error's harmonics, on a sub-grid
        coarse, fine = pair
        step = max(1, int(np.sqrt(valid.size / (4.0 * MAX_REFINE_SAMPLES))))
        grid = (slice(None, None, step), slice(None, None, step))
        sub = {period: (psi[grid], mod[grid], offset[grid]) for period, (psi, mod, offset) in decoded.items()}
        coords, ordered = _coordinates(plan, _corrected_phases(sub, corrections),
                                       None if stripes is None else stripes[grid], extent, options)
        refined = refine_by_harmonics({q.period: (coords[q.period], q.steps, corrections[q.period])
                                       for q in (coarse, fine)}, valid[grid] & ordered)
        if refined is not None:
            before = _table_of(corrections[fine.period])
            corrections.update(refined)
            refinement_px = float(np.abs(refined[fine.period].table - before).max() * fine.period / (2 * np.pi))
    coords, ordered = _coordinates(plan, _corrected_phases(decoded, corrections), stripes, extent, options)
    valid &= ordered
    s = coords[finest]
    mod_f, offset_f = decoded[finest][1], decoded[finest][2]
    valid &= (s >= -0.5) & (s < extent - 0.5)
    if options.mixed_pixel_ratio > 0:
        ripple = phase_correction(used_gamma, min(plan.phase_sets, key=lambda p: p.period).steps)
        level = mod_f if ripple is None else mod_f / ripple.relative_modulation(decoded[finest][0])
        valid &= ~_mixed_pixels(level, _reference_modulation(decoded, images, flats, offset_f),
                                valid, options.mixed_pixel_ratio)
    s = np.where(valid, s, np.float32(np.nan)).astype(np.float32, copy=False)
    return AxisDecode(plan.axis, s, mod_f, valid, plan.scheme, float(finest), saturated,
                      used_gamma, response, refinement_px)


def _corrected_phases(decoded: dict, corrections: dict) -> dict:
    """Each set's wrapped phase (rad, float32 (H, W)) after its response correction."""
    return {period: (psi if corrections.get(period) is None else corrections[period].apply(psi))
            for period, (psi, _, _) in decoded.items()}


def _table_of(correction: PhaseCorrection | None) -> np.ndarray:
    return np.zeros(TABLE_SIZE + 1, np.float32) if correction is None else correction.table


def _refinable_pair(plan: AxisPlan) -> tuple[PhaseSet, PhaseSet] | None:
    """The two finest sets of an axis, where their disagreement can show each one's
    phase-error harmonics: periods close enough that the coarser one's noise does not
    drown them, and whose ratio is not 1 or 2 (a harmonic of one would be one of the
    other's)."""
    if plan.scheme not in ("hierarchical", "gray") or len(plan.phase_sets) < 2:
        return None
    coarse, fine = sorted(plan.phase_sets, key=lambda p: p.period)[1::-1]
    ratio = coarse.period / fine.period
    if not 1.1 <= ratio <= MAX_REFINE_RATIO or abs(ratio - 2.0) < 0.1:
        return None
    return coarse, fine


def _coordinates(plan: AxisPlan, phases: dict, stripes: np.ndarray | None, extent: int,
                 options: MeasureOptions) -> tuple[dict, np.ndarray]:
    """The absolute coordinate (projector px, float32 (H, W)) each set of the chain
    gives, by period, and where every unwrapping step agreed (bool (H, W)).

    ``phases``: corrected wrapped phase by period; ``stripes``: the Gray stripe centres
    (projector px) of a "gray" plan."""
    max_res = np.float32(options.max_unwrap_residual)
    agreed = np.ones(next(iter(phases.values())).shape, dtype=bool)
    coords = {}
    if plan.scheme in ("single", "hierarchical"):
        periods = sorted(phases, reverse=True)
        s = phases[periods[0]] * np.float32(periods[0] / (2 * np.pi))
        coords[periods[0]] = s
    elif plan.scheme == "gray":
        periods = sorted(phases, reverse=True)  # the one the stripes order, then finer
        ordered = periods[0]
        if np.isclose(plan.gray_set.width, ordered):  # stripe = fringe: order directly
            s = _gray_fringe_order(stripes, phases[ordered], ordered, [(p, phases[p]) for p in periods[1:]])
        else:  # complementary: the half-period code corrects stripe-edge errors
            s, _ = _unwrap(stripes, phases[ordered], ordered)
        coords[ordered] = s
    else:  # heterodyne: through the beat periods down to the finest real set
        periods = sorted(phases)
        psis = [phases[p] for p in periods]
        s = None
        for period, weights in heterodyne_chain(periods, extent):
            psi = np.zeros_like(psis[0])
            for w, ph in zip(weights, psis):
                if w:
                    psi += np.float32(w) * ph
            psi = np.mod(psi, TWO_PI)
            if s is None:
                s = psi * np.float32(period / (2 * np.pi))
            else:
                s, residual = _unwrap(s, psi, period)
                agreed &= residual <= max_res
        coords[periods[0]] = s
        return coords, agreed
    for period in periods[1:]:
        s, residual = _unwrap(s, phases[period], period)
        agreed &= residual <= max_res
        coords[period] = s
    return coords, agreed


def _fit_response(images: np.ndarray, plan: AxisPlan, flats: dict[str, int], decoded: dict,
                  valid: np.ndarray, declared: float, options: MeasureOptions
                  ) -> ResponseEstimate | None:
    """The projector response fitted to the finest set, ``used`` where the phases should
    be corrected for it rather than for the declared gamma (needs white and black
    frames; sampled on well-lit, unsaturated pixels)."""
    if "white" not in flats or "black" not in flats:
        return None
    finest = min(plan.phase_sets, key=lambda p: p.period)
    # an even sub-grid of a few times the samples the fit takes: the whole frame costs
    # more to scan than the fit itself
    step = max(1, int(np.sqrt(valid.size / (4.0 * MAX_FIT_SAMPLES))))
    grid = (slice(None, None, step), slice(None, None, step))
    white, black = images[flats["white"]][grid], images[flats["black"]][grid]
    scale = 257.0 if images.dtype == np.uint16 else 1.0
    usable = (valid[grid] & ~saturated_mask(white[None], options.saturation_margin)
              & ((white.astype(np.float32) - black) >= np.float32(3.0 * options.min_contrast * scale)))
    estimate = estimate_response(images[(list(finest.indices),) + grid], finest.shifts,
                                 finest.steps, decoded[finest.period][0][grid], white, black, usable,
                                 declared)
    if estimate is not None and chosen_gamma(estimate, declared, finest.steps, finest.period) != declared:
        estimate = replace(estimate, used=True)
    return estimate


def _gray_fringe_order(stripe_centre: np.ndarray, psi: np.ndarray, period: float,
                       finer: list[tuple[float, np.ndarray]]) -> np.ndarray:
    """Absolute coordinate (projector px) from a Gray stripe as wide as the fringe and
    the fringe's phase ``psi``, with the stripe-edge errors corrected.

    Where a stripe edge is blurred, or the phase and the code disagree on exactly where
    it lies, the code names the neighbour stripe: the coordinate is one period off, and
    only where the phase is close to its wrap (first or last quarter of the fringe; the
    neighbour is the next stripe in the first quarter, the previous one in the last). A
    finer set whose period does not divide this one tells the two apart (its phase
    disagrees by a sizeable fraction of a fringe with the wrong one); without one, the
    pixel's 5x5 neighbourhood median does.
    """
    frac = psi * np.float32(1.0 / (2.0 * np.pi))
    s = (np.floor(stripe_centre * np.float32(1.0 / period)) + frac) * np.float32(period)
    step = np.where(frac < 0.5, np.float32(period), np.float32(-period))
    edge = np.abs(frac - np.float32(0.5)) > np.float32(0.25)
    checks = [(q, psi_q) for q, psi_q in finer if abs(period / q - round(period / q)) >= 0.2]
    if checks:
        kept = np.zeros_like(s)
        moved = np.zeros_like(s)
        for q, psi_q in checks:
            kept += _unwrap(s, psi_q, q)[1]
            moved += _unwrap(s + step, psi_q, q)[1]
        flip = edge & (moved < kept)
    else:
        median = cv2.medianBlur(np.ascontiguousarray(s, dtype=np.float32), 5)
        flip = (edge & (np.abs(s - median) > np.float32(0.5 * period))
                & (np.abs(s + step - median) < np.float32(0.25 * period)))
    return np.where(flip, s + step, s).astype(np.float32, copy=False)


def _reference_modulation(decoded: dict, images: np.ndarray, flats: dict[str, int],
                          offset: np.ndarray) -> np.ndarray:
    """What the finest set's modulation is compared with to find mixed pixels: the
    coarsest set's modulation where it is much coarser (a mixed pixel's two phases
    barely cancel there), else half of white − black, else the coarsest set's, else
    the mean level."""
    coarse_enough = len(decoded) > 1 and max(decoded) >= MIXED_REFERENCE_RATIO * min(decoded)
    if coarse_enough:
        return decoded[max(decoded)][1]
    if "white" in flats and "black" in flats:
        return (images[flats["white"]].astype(np.float32) - images[flats["black"]]) * np.float32(0.5)
    if len(decoded) > 1:
        return decoded[max(decoded)][1]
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
                  options: MeasureOptions | None = None, gamma: float = 1.0,
                  responses: dict[str, ResponseEstimate | None] | None = None) -> dict[str, AxisDecode]:
    """All coded axes of one camera: ``{"u": AxisDecode, "v": ...}``.

    ``images``: (n_patterns, H, W) uint8/uint16 (or a region of every image);
    ``projector_size``: (width, height) projector px; ``gamma``: the projector's
    declared response (the capture's ``projector.gamma``); ``responses``: per axis, the
    response an earlier decode of the same images fitted (its ``AxisDecode.response``),
    which spares fitting it again.
    """
    options = options or MeasureOptions()
    _, _, flats = group_patterns(patterns)
    out = {}
    for plan in plan_decoding(patterns, projector_size):
        extent = projector_size[0] if plan.axis == "u" else projector_size[1]
        known = (responses or {}).get(plan.axis)
        out[plan.axis] = decode_axis(images, plan, flats, options, extent, gamma, known)
    return out
