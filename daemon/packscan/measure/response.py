"""The projector's response as the fringes see it (pure, vectorised).

N-step phase shifting recovers the phase exactly only when the projected intensity is an
affine function of the pattern value. A projector whose response is ``a·v**gamma + b``
(``gamma`` ≠ 1: a declared gamma, or an undeclared pre-correction) adds harmonics to
each fringe, which alias into a phase error that is a periodic function of the phase
alone (harmonics N, 2N, … of it for an N-step set: ±3.6 px at a 66.7 px period for a
3-step set and gamma 2.5, about 0.3 px for 4 steps). It does not depend on the albedo,
the ambient light or the black level, so one look-up table per (gamma, N) takes the
measured phase back to the true one: :func:`phase_correction`.

Where the declared gamma is wrong, :func:`estimate_response` fits ``gamma`` (with a
global gain and floor) to the white/black-normalised phase images, each gamma judged at
the phase it would itself correct to. The decoder uses the estimate where it fits
clearly better than the declared response and changes the phase noticeably.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
from scipy.optimize import minimize_scalar

TABLE_SIZE = 1024
"""Entries of a phase-correction table over [0, 2π): its interpolation error is far
below fringe noise (the correction's slope is at most a few rad/rad)."""
FIT_TABLE_SIZE = 256
"""Entries of the tables used while fitting gamma (coarser: only the fit's residual
depends on it)."""
GAMMA_RANGE = (0.3, 5.0)
"""Gammas the fit searches (the contract allows 0.1..10; real projectors and the
pre-corrections in use lie well inside this)."""
MAX_FIT_SAMPLES = 1000
"""Pixels (each giving N samples) a fit uses at most: enough for a gamma to ±0.02."""
PROBE = 0.15
"""The fit first compares the declared gamma with gammas this much either side."""
MIN_FIT_SAMPLES = 200
"""Fewer usable pixels than this and no estimate is made."""
BETTER_FIT = 0.8
"""The estimate replaces the declared gamma only where its residual is below this
fraction of the declared gamma's residual (a clearly better model of the images) ..."""
MIN_RIPPLE_PX = 0.05
"""... and where the two responses' phase corrections differ by more than this, in
projector px of the finest set (else the declared one is as good)."""


@dataclass(frozen=True)
class PhaseCorrection:
    """Measured wrapped phase → true phase for an N-step set under response ``v**gamma``.

    ``table``: float32 (TABLE_SIZE + 1,) the true phase minus the measured one (rad) at
    measured phases ``2π·i/TABLE_SIZE`` (the last entry repeats the first).
    """

    gamma: float
    steps: int
    table: np.ndarray

    def apply(self, psi: np.ndarray) -> np.ndarray:
        """Corrected phase, float32 in [0, 2π), of measured ``psi`` (float32 (H, W) rad)."""
        return _corrected(psi, self.table)

    def relative_modulation(self, psi: np.ndarray) -> np.ndarray:
        """float32 (H, W): the modulation B this response shows at measured phase ``psi``
        relative to its mean over the fringe (N-step B ripples with the phase too: by
        ±40 % for 3 steps at gamma 2.5, which must not pass for a mixed pixel)."""
        table = _modulation_table(round(self.gamma, 4), self.steps, TABLE_SIZE)
        return _lookup(psi, table)

    def noise_gain(self, psi: np.ndarray) -> np.ndarray:
        """float32 (H, W): how much the correction amplifies phase noise at measured
        phase ``psi`` (its slope, 1 + d table / dψ: up to about 3 for 3 steps at gamma
        2.2, where the response is flat near black)."""
        n = self.table.size - 1
        slope = 1.0 + np.gradient(np.concatenate([self.table[-2:-1], self.table, self.table[1:2]]),
                                  2.0 * np.pi / n)[1:-1]
        return _lookup(psi, np.maximum(slope, 1e-3).astype(np.float32))


def _lookup(psi: np.ndarray, table: np.ndarray) -> np.ndarray:
    """float32 of ``psi``'s shape: the periodic ``table`` (sampled at 2π·i/(size − 1))
    linearly interpolated at ``psi`` (rad in [0, 2π)) by OpenCV's remap: one pass."""
    n = table.size - 1
    shape = psi.shape
    flat = np.ascontiguousarray(psi, dtype=np.float32).reshape(-1, shape[-1] if shape else 1)
    index = flat * np.float32(n / (2.0 * np.pi))
    out = cv2.remap(table.reshape(1, -1), index, np.zeros_like(index), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(shape)


def _corrected(psi: np.ndarray, table: np.ndarray) -> np.ndarray:
    """``psi + table(psi)`` wrapped to [0, 2π)."""
    two_pi = np.float32(2.0 * np.pi)
    out = _lookup(psi, table)
    out += psi
    np.add(out, two_pi, out=out, where=out < 0)
    np.subtract(out, two_pi, out=out, where=out >= two_pi)
    return out


def _measured_phase(gamma: float, steps: int, phi: np.ndarray) -> np.ndarray:
    """The phase an N-step decode measures where the true phase is ``phi`` (rad) and the
    projector's response is ``v**gamma``: the contract's formula on the responded values."""
    delta = 2.0 * np.pi * np.arange(steps) / steps
    values = (0.5 + 0.5 * np.cos(phi[:, None] - delta[None, :])) ** gamma
    # sums, not matrix products: BLAS worker threads spin on a busy 2-core machine
    measured = np.arctan2((values * np.sin(delta)).sum(axis=1), (values * np.cos(delta)).sum(axis=1))
    return phi + np.angle(np.exp(1j * (measured - phi)))  # continuous: phi + error


@lru_cache(maxsize=64)
def _correction_table(gamma: float, steps: int, size: int) -> np.ndarray:
    """float32 (size + 1,) true − measured phase at measured phases 2π·i/size."""
    phi = np.arange(4 * size) * (2.0 * np.pi / (4 * size))
    measured = _measured_phase(gamma, steps, phi)
    # measured(phi) is monotone for gamma up to 5 at N >= 3; invert it over one period
    grid = np.arange(size + 1) * (2.0 * np.pi / size)
    m_ext = np.concatenate([measured - 2 * np.pi, measured, measured + 2 * np.pi])
    p_ext = np.concatenate([phi - 2 * np.pi, phi, phi + 2 * np.pi])
    table = (np.interp(grid, m_ext, p_ext) - grid).astype(np.float32)
    table[-1] = table[0]
    table.flags.writeable = False  # shared by every caller of the cache
    return table


@lru_cache(maxsize=64)
def _modulation_table(gamma: float, steps: int, size: int) -> np.ndarray:
    """float32 (size + 1,) the N-step modulation under ``v**gamma`` at measured phases
    2π·i/size, relative to its mean."""
    phi = np.arange(4 * size) * (2.0 * np.pi / (4 * size))
    delta = 2.0 * np.pi * np.arange(steps) / steps
    values = (0.5 + 0.5 * np.cos(phi[:, None] - delta[None, :])) ** gamma
    modulation = np.hypot((values * np.sin(delta)).sum(axis=1), (values * np.cos(delta)).sum(axis=1))
    measured = _measured_phase(gamma, steps, phi)
    grid = np.arange(size + 1) * (2.0 * np.pi / size)
    m_ext = np.concatenate([measured - 2 * np.pi, measured, measured + 2 * np.pi])
    table = (np.interp(grid, m_ext, np.tile(modulation, 3)) / modulation.mean()).astype(np.float32)
    table[-1] = table[0]
    table.flags.writeable = False
    return table


def phase_correction(gamma: float, steps: int) -> PhaseCorrection | None:
    """The correction for response ``v**gamma`` of an N-step set; None for gamma 1."""
    if abs(gamma - 1.0) < 1e-6:
        return None
    return PhaseCorrection(float(gamma), int(steps), _correction_table(round(float(gamma), 4), int(steps),
                                                                       TABLE_SIZE))


@dataclass(frozen=True)
class ResponseEstimate:
    """A power-law fit of the projector's response, ``(I − black)/(white − black) ≈
    gain·v**gamma + floor``, from one phase set. ``rms`` and ``rms_declared``: residuals
    (fractions of white − black) with the fitted and the declared gamma; ``samples``:
    pixels used; ``used``: whether the decoder corrected with it."""

    gamma: float
    gain: float
    floor: float
    rms: float
    declared: float
    rms_declared: float
    samples: int
    used: bool = False


def _fit_residual(gamma: float, normalised: np.ndarray, psi: np.ndarray, delta: np.ndarray,
                  steps: int) -> tuple[float, float, float]:
    """RMS residual, gain and floor of ``normalised ≈ gain·v**gamma + floor`` with ``v``
    from ``psi`` corrected as ``gamma`` itself would correct it."""
    phi = _corrected(psi, _correction_table(round(float(gamma), 4), steps, FIT_TABLE_SIZE))
    model = (0.5 + 0.5 * np.cos(phi[None, :] - delta[:, None])) ** np.float32(gamma)
    x, y = model.ravel(), normalised.ravel()
    n = x.size
    sx, sy = float(x.sum(dtype=np.float64)), float(y.sum(dtype=np.float64))
    sxx = float(np.square(x).sum(dtype=np.float64))
    sxy = float((x * y).sum(dtype=np.float64))
    det = n * sxx - sx * sx
    if det <= 1e-12:
        return float("inf"), 0.0, 0.0
    gain = (n * sxy - sx * sy) / det
    floor = (sy - gain * sx) / n
    resid = y - np.float32(gain) * x - np.float32(floor)
    return float(np.sqrt(np.square(resid).sum(dtype=np.float64) / n)), gain, floor


def estimate_response(stack: np.ndarray, shifts: tuple[int, ...], steps: int, psi: np.ndarray,
                      white: np.ndarray, black: np.ndarray, usable: np.ndarray,
                      declared: float) -> ResponseEstimate | None:
    """Fit the projector's gamma to one phase set.

    ``stack``: (N, H, W) the set's images; ``psi``: float32 (H, W) its measured wrapped
    phase; ``white``, ``black``: (H, W) the flat frames; ``usable``: bool (H, W) pixels
    fit to sample (well modulated, unsaturated, lit). Samples an even sub-grid of at most
    :data:`MAX_FIT_SAMPLES` usable pixels. Returns None with fewer than
    :data:`MIN_FIT_SAMPLES`.
    """
    count = int(np.count_nonzero(usable))
    if count < MIN_FIT_SAMPLES:
        return None
    rows, cols = np.nonzero(usable)
    pick = np.linspace(0, count - 1, min(count, MAX_FIT_SAMPLES)).astype(np.int64)
    rows, cols = rows[pick], cols[pick]
    dark = black[rows, cols].astype(np.float32)
    span = white[rows, cols].astype(np.float32) - dark
    normalised = (stack[:, rows, cols].astype(np.float32) - dark) / span
    phase = psi[rows, cols].reshape(1, -1)
    delta = (2.0 * np.pi * np.asarray(shifts, dtype=np.float32) / steps).astype(np.float32)

    def residual(g: float) -> float:
        return _fit_residual(g, normalised, phase, delta, steps)[0]

    # the declared gamma is usually right: where it is the best of it and its two
    # neighbours, the minimum is the parabola's through the three (no search)
    rms_declared = residual(declared)
    inside = GAMMA_RANGE[0] <= declared - PROBE and declared + PROBE <= GAMMA_RANGE[1]
    r_low, r_high = (residual(declared - PROBE), residual(declared + PROBE)) if inside else (0.0, 0.0)
    if inside and rms_declared <= min(r_low, r_high):
        curvature = r_low - 2.0 * rms_declared + r_high
        gamma = declared + (PROBE * 0.5 * (r_low - r_high) / curvature if curvature > 0 else 0.0)
    else:
        gamma = float(minimize_scalar(residual, bounds=GAMMA_RANGE, method="bounded",
                                      options={"xatol": 0.005}).x)
    rms, gain, floor = _fit_residual(gamma, normalised, phase, delta, steps)
    return ResponseEstimate(round(gamma, 3), gain, floor, rms, float(declared), rms_declared, len(rows))


def chosen_gamma(estimate: ResponseEstimate | None, declared: float, steps: int,
                 finest_period: float) -> float:
    """The gamma to correct with: the estimate where it models the images clearly better
    (:data:`BETTER_FIT`) and changes the finest set's phase by more than
    :data:`MIN_RIPPLE_PX`; else the declared one."""
    if estimate is None or not estimate.rms < BETTER_FIT * estimate.rms_declared:
        return declared
    table_est = _correction_table(round(estimate.gamma, 4), steps, TABLE_SIZE)
    table_decl = _correction_table(round(float(declared), 4), steps, TABLE_SIZE)
    change_px = float(np.abs(table_est - table_decl).max()) * finest_period / (2.0 * np.pi)
    return estimate.gamma if change_px > MIN_RIPPLE_PX else declared


# ------------------------------------------------------------ what the power law leaves
REFINE_HARMONICS = 2
"""Harmonics (N and 2N times the fringe frequency) fitted per set beyond the power law;
with two sets whose period ratio is not 1 or 2, none of one's is one of the other's."""
MAX_REFINE_SAMPLES = 4000
"""Pixels the harmonic fit samples at most."""
MIN_REFINE_GAIN = 0.03
"""The fit must lower the two sets' RMS disagreement by this fraction to be used (noise
alone lowers it by about 2·harmonics/samples)."""
MIN_REFINE_PX = 0.05
"""... and move the finer set's phase by more than this (projector px)."""


def _harmonics(phase: np.ndarray, steps: int) -> list[np.ndarray]:
    """sin and cos of j·N·phase, j = 1 .. REFINE_HARMONICS (float64 columns)."""
    out = []
    for j in range(1, REFINE_HARMONICS + 1):
        out += [np.sin(j * steps * phase), np.cos(j * steps * phase)]
    return out


def refine_by_harmonics(sets: dict[float, tuple[np.ndarray, int, PhaseCorrection | None]],
                        sample: np.ndarray) -> dict[float, PhaseCorrection] | None:
    """Correct two phase sets of one axis for what their response correction left.

    Where the response is not exactly the corrected one, each set's coordinate carries
    a ripple ``period/2π · e(φ)`` periodic in its own phase; the two sets' coordinates
    differ by the difference of the two ripples, whose harmonics (N·j/period cycles per
    projector px) are distinct, so a linear fit of that difference to them recovers
    both ``e`` at once, free of albedo, ambient light and of any assumed response law.

    ``sets``: period → (the coordinate the set gave after its correction and
    unwrapping, float32 (H, W) projector px; its steps; that correction), for exactly
    two periods; ``sample``: bool (H, W) pixels where both are valid.
    Returns the two refined corrections by period, or None where the fit does not help
    (:data:`MIN_REFINE_GAIN`, :data:`MIN_REFINE_PX`) or has too few pixels.
    """
    (coarse, (s_c, n_c, corr_c)), (fine, (s_f, n_f, corr_f)) = sorted(sets.items(), reverse=True)
    count = int(np.count_nonzero(sample))
    if count < MIN_FIT_SAMPLES:
        return None
    flat = np.flatnonzero(sample)[np.linspace(0, count - 1, min(count, MAX_REFINE_SAMPLES)).astype(np.int64)]
    sc, sf = s_c.reshape(-1)[flat].astype(np.float64), s_f.reshape(-1)[flat].astype(np.float64)
    diff = sc - sf
    keep = np.abs(diff - np.median(diff)) < 0.1 * fine  # fringe-order slips are no ripple
    diff = diff[keep]
    phi_c = 2.0 * np.pi * np.mod(sc[keep] / coarse, 1.0)  # the phases as corrected so far
    phi_f = 2.0 * np.pi * np.mod(sf[keep] / fine, 1.0)
    columns = ([np.ones_like(diff)] + [coarse / (2 * np.pi) * c for c in _harmonics(phi_c, n_c)]
               + [-fine / (2 * np.pi) * c for c in _harmonics(phi_f, n_f)])
    design = np.stack(columns, axis=1)
    normal = np.einsum("ij,ik->jk", design, design)  # no BLAS threads (see _measured_phase)
    try:
        coef = np.linalg.solve(normal, np.einsum("ij,i->j", design, diff))
    except np.linalg.LinAlgError:
        return None
    before = float(np.std(diff))
    after = float(np.std(diff - np.einsum("ij,j->i", design, coef)))
    k = 2 * REFINE_HARMONICS
    e_c, e_f = coef[1:1 + k], coef[1 + k:]
    grid = np.arange(TABLE_SIZE + 1) * (2.0 * np.pi / TABLE_SIZE)

    def refined(correction: PhaseCorrection | None, e: np.ndarray, steps: int) -> PhaseCorrection:
        base = (np.zeros(TABLE_SIZE + 1, np.float32) if correction is None else correction.table).astype(np.float64)
        error = sum(c * h for c, h in zip(e, _harmonics(grid + base, steps)))
        table = (base - error).astype(np.float32)
        table[-1] = table[0]
        gamma = 1.0 if correction is None else correction.gamma
        return PhaseCorrection(gamma, steps, table)

    fine_px = float(np.abs(sum(c * h for c, h in zip(e_f, _harmonics(grid, n_f)))).max()) * fine / (2 * np.pi)
    if after > (1.0 - MIN_REFINE_GAIN) * before or fine_px < MIN_REFINE_PX:
        return None
    return {coarse: refined(corr_c, e_c, n_c), fine: refined(corr_f, e_f, n_f)}
