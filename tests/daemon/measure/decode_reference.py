"""An independent decoder for Gray code + two phase sets (the real set kamino_object2),
and the figures that compare decodes of real images where no truth exists.

It shares no code with ``packscan.measure`` and takes other routes on purpose: float64
numpy throughout; the projector's response removed by fitting the phase error's
harmonics to the disagreement of the two sets (no white/black frames, no power law);
the fringe order from the Gray cell through the two sets' beat period (twice the cell)
rather than by testing neighbour orders.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from packscan.capture.patterns import GrayPattern, PhasePattern

HARMONICS = 5  # of the phase error: multiples N, 2N, .. 5N of the fringe frequency
OWN_HARMONICS = 2  # fitted for each set apart; the higher ones common to both
GOOD_MODULATION = 20.0  # grey levels, in every set (the data README's "good modulation")


@dataclass(frozen=True)
class ReferenceDecode:
    """``s``: float64 (H, W) projector coordinate of the finer set, NaN where not
    ``good``; ``coefficients``: the fitted phase-error harmonics per period (rad)."""

    s: np.ndarray
    good: np.ndarray
    coefficients: dict


def _phase(images: np.ndarray, members: list[tuple[int, int, int]]) -> tuple[np.ndarray, np.ndarray]:
    num = np.zeros(images.shape[1:])
    den = np.zeros(images.shape[1:])
    for index, shift, steps in members:
        delta = 2.0 * np.pi * shift / steps
        image = images[index].astype(np.float64)
        num += image * np.sin(delta)
        den += image * np.cos(delta)
    steps = members[0][2]
    return np.mod(np.arctan2(num, den), 2.0 * np.pi), 2.0 / steps * np.hypot(num, den)


def _least_squares(design: np.ndarray, values: np.ndarray) -> np.ndarray:
    """By the normal equations in einsum: no BLAS threads, which crawl on a busy machine."""
    return np.linalg.solve(np.einsum("ij,ik->jk", design, design), np.einsum("ij,i->j", design, values))


def _unwrap(estimate: np.ndarray, phase: np.ndarray, period: float) -> np.ndarray:
    order = np.round(estimate / period - phase / (2.0 * np.pi))
    return (order + phase / (2.0 * np.pi)) * period


def _harmonic_columns(phase: np.ndarray, period: float, steps: int, orders) -> list[np.ndarray]:
    scale = period / (2.0 * np.pi)
    cols = []
    for j in orders:
        cols += [scale * np.sin(j * steps * phase), scale * np.cos(j * steps * phase)]
    return cols


def reference_decode(images: np.ndarray, patterns: list, axis: str) -> ReferenceDecode:
    """Decode ``axis`` of a Gray code (cells as wide as the coarser period, with its
    inverse images) + two phase sets of non-integer period ratio."""
    sets: dict[float, list] = {}
    direct, inverse = {}, {}
    for i, p in enumerate(patterns):
        if isinstance(p, PhasePattern) and p.axis == axis:
            sets.setdefault(p.period, []).append((i, p.shift, p.steps))
        elif isinstance(p, GrayPattern) and p.axis == axis:
            (inverse if p.inverted else direct)[p.bit] = i
            width = p.width
    coarse, fine = sorted(sets, reverse=True)
    steps = sets[fine][0][2]
    (psi_c, mod_c), (psi_f, mod_f) = _phase(images, sets[coarse]), _phase(images, sets[fine])
    good = (mod_c >= GOOD_MODULATION) & (mod_f >= GOOD_MODULATION)
    bits = np.stack([images[direct[b]] > images[inverse[b]] for b in sorted(direct)]).astype(np.int64)
    binary = np.bitwise_xor.accumulate(bits, axis=0)
    cell = np.tensordot(1 << np.arange(len(bits) - 1, -1, -1), binary, axes=(0, 0))
    centre = (cell + 0.5) * width
    beat = coarse * fine / (coarse - fine)

    def chain(pc: np.ndarray, pf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s_beat = _unwrap(centre, np.mod(pf - pc, 2.0 * np.pi), beat)
        s_c = _unwrap(s_beat, pc, coarse)
        return s_c, _unwrap(s_c, pf, fine)

    # the two sets' disagreement is their phase errors' difference: fit both (robustly).
    # Each set has its own low harmonics; the higher ones are taken as common to both
    # (same response, same N), since one set's 3rd is the other's 2nd at a ratio of 1.5
    s_c, s_f = chain(psi_c, psi_f)
    diff = (s_c - s_f)[good]
    own, common = range(1, OWN_HARMONICS + 1), range(OWN_HARMONICS + 1, HARMONICS + 1)
    shared = [a - b for a, b in zip(_harmonic_columns(psi_c[good], coarse, steps, common),
                                    _harmonic_columns(psi_f[good], fine, steps, common))]
    cols = np.stack([np.ones(diff.size)] + _harmonic_columns(psi_c[good], coarse, steps, own)
                    + [-c for c in _harmonic_columns(psi_f[good], fine, steps, own)] + shared, axis=1)
    keep = np.abs(diff - np.median(diff)) < 0.25 * fine
    for _ in range(2):
        coef = _least_squares(cols[keep], diff[keep])
        resid = diff - np.einsum("ij,j->i", cols, coef)
        keep = np.abs(resid) < 4.0 * np.std(resid[keep])
    n = 2 * OWN_HARMONICS
    e_c = np.concatenate([coef[1:1 + n], coef[1 + 2 * n:]])
    e_f = np.concatenate([coef[1 + n:1 + 2 * n], coef[1 + 2 * n:]])

    def corrected(phase: np.ndarray, e: np.ndarray, period: float) -> np.ndarray:
        cols = _harmonic_columns(phase, period, steps, range(1, HARMONICS + 1))
        error = sum(e[k] * c for k, c in enumerate(cols))
        return np.mod(phase - error * (2.0 * np.pi / period), 2.0 * np.pi)

    s_f = chain(corrected(psi_c, e_c, coarse), corrected(psi_f, e_f, fine))[1]
    return ReferenceDecode(np.where(good, s_f, np.nan), good, {coarse: e_c, fine: e_f})


# ------------------------------------------------------------------ figures on real decodes
def order_jumps(s: np.ndarray, period: float) -> float:
    """Share of the pixels with a fully decoded 5x5 neighbourhood whose coordinate is
    more than 0.4 ``period`` from the neighbourhood's median: fringe-order errors."""
    ok = np.isfinite(s)
    full = cv2.blur(ok.astype(np.float32), (5, 5), borderType=cv2.BORDER_CONSTANT) > 0.999
    median = cv2.medianBlur(np.where(ok, s, 0.0).astype(np.float32), 5)
    inside = ok & full
    return float(np.mean(np.abs(s - median)[inside] > 0.4 * period)) if inside.any() else 0.0


def tile_roughness(s: np.ndarray, tile: int = 48) -> float:
    """Median over ``tile``-px squares (95 % decoded, no jump) of the RMS residual of a
    cubic surface fitted to the coordinate, projector px: noise plus phase ripple (a
    ripple at a third of the fringe spans a few tens of camera px, which a tile's cubic
    cannot follow)."""
    yy, xx = np.mgrid[0:tile, 0:tile] / tile
    basis = np.stack([(xx ** i * yy ** j).ravel() for i in range(4) for j in range(4 - i)], axis=1)
    rms = []
    for y in range(0, s.shape[0] - tile + 1, tile):
        for x in range(0, s.shape[1] - tile + 1, tile):
            t = s[y:y + tile, x:x + tile].ravel().astype(np.float64)
            ok = np.isfinite(t)
            if ok.mean() < 0.95:
                continue
            resid = t[ok] - np.einsum("ij,j->i", basis[ok], _least_squares(basis[ok], t[ok]))
            if np.abs(resid).max() < 20.0:
                rms.append(np.sqrt(np.mean(resid ** 2)))
    return float(np.median(rms)) if rms else float("nan")
