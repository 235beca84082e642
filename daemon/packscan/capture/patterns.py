"""The projected patterns: one definition for the simulator, the projector and the decoder.

Every formula of ``contracts/capture-format.md`` ("Pattern kinds") lives here and only
here: the value a pattern projects at a projector coordinate, the sequences the product
projects, and the inverse formulas the decoder needs (wrapped phase, Gray code).

Coordinates: ``s`` is the projector coordinate a pattern encodes, in projector pixels;
pixel centres are at integer ``s`` (column index for axis ``u``, row index for ``v``).
Values are in [0, 1] before the projector's gamma (projected = value ** gamma).
"""
from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import asdict, dataclass
from typing import Iterable, Sequence, Union

import cv2
import numpy as np

from ..errors import PackscanError

AXES = ("u", "v")


@dataclass(frozen=True)
class PhasePattern:
    """``0.5 + 0.5·cos(2π·s/period − 2π·shift/steps)``."""

    axis: str
    period: float
    steps: int
    shift: int
    kind: str = "phase"


@dataclass(frozen=True)
class GrayPattern:
    """Bit ``bit`` (0 = most significant of ``bits``) of the reflected Gray code of
    ``floor(s / width)``; bright where the bit is 1 (0 when ``inverted``)."""

    axis: str
    bits: int
    bit: int
    width: float
    inverted: bool = False
    kind: str = "gray"


@dataclass(frozen=True)
class FlatPattern:
    """``white`` (projector fully on) or ``black`` (fully off)."""

    kind: str  # "white" | "black"


Pattern = Union[PhasePattern, GrayPattern, FlatPattern]


# ----------------------------------------------------------------------------- values
def pattern_values(pattern: Pattern, s: np.ndarray) -> np.ndarray:
    """Pattern value in [0, 1] at projector coordinates ``s`` (any shape, projector px).

    Returns float32 of the same shape as ``s``.
    """
    s = np.asarray(s, dtype=np.float64)
    if isinstance(pattern, PhasePattern):
        arg = 2.0 * np.pi * s / pattern.period - 2.0 * np.pi * pattern.shift / pattern.steps
        return (0.5 + 0.5 * np.cos(arg)).astype(np.float32)
    if isinstance(pattern, GrayPattern):
        stripe = np.floor(s / pattern.width).astype(np.int64)
        stripe = np.clip(stripe, 0, (1 << pattern.bits) - 1)
        bit = (gray_encode(stripe) >> (pattern.bits - 1 - pattern.bit)) & 1
        on = bit == 0 if pattern.inverted else bit == 1
        return on.astype(np.float32)
    value = 1.0 if pattern.kind == "white" else 0.0
    return np.full(s.shape, value, dtype=np.float32)


def pattern_image(pattern: Pattern, size: tuple[int, int], gamma: float = 1.0) -> np.ndarray:
    """The projector frame of ``pattern``: float32 (height, width) of projected values.

    ``size`` is ``(width, height)`` in projector pixels; values are ``value ** gamma``.
    """
    width, height = size
    if isinstance(pattern, FlatPattern):
        s = np.zeros((height, width))
    elif pattern.axis == "u":
        s = np.broadcast_to(np.arange(width, dtype=np.float64)[None, :], (height, width))
    else:
        s = np.broadcast_to(np.arange(height, dtype=np.float64)[:, None], (height, width))
    values = pattern_values(pattern, s)
    return values if gamma == 1.0 else np.power(values, gamma, dtype=np.float32)


def gray_encode(index: np.ndarray) -> np.ndarray:
    """Binary reflected Gray code of non-negative integers (array in, array out)."""
    index = np.asarray(index)
    return index ^ (index >> 1)


def gray_decode(bits: np.ndarray) -> np.ndarray:
    """Stripe index from Gray-code bit planes.

    ``bits``: bool/int array (n_bits, ...) with bit 0 the most significant.
    Returns int32 (...) — the binary value, by the running XOR of the bits.
    """
    bits = np.asarray(bits)
    binary = np.zeros(bits.shape[1:], dtype=np.int32)  # the running XOR: this bit's binary digit
    stripe = np.zeros(bits.shape[1:], dtype=np.int32)
    for plane in bits:  # a few planes: two whole-array operations each
        np.bitwise_xor(binary, np.bitwise_and(plane, 1, dtype=np.int32), out=binary)
        np.left_shift(stripe, 1, out=stripe)
        stripe |= binary
    return stripe


# ----------------------------------------------------------------- inverse: wrapped phase
def wrapped_phase(images: np.ndarray, shifts: Sequence[int], steps: int
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """N-step phase shifting (the contract's formula; the seed's four-step is N = 4).

    ``images``: (n, H, W) stack of one phase set, any numeric dtype, in image units.
    ``shifts``: the ``shift`` of each image; ``steps``: N.
    Returns ``(phase, modulation, offset)`` as float32 (H, W): ``phase`` in [0, 2π)
    equal to ``2π·s/period`` mod 2π; ``modulation`` the fringe amplitude
    ``B = 2/N·|Σ I_n·e^{iδ_n}|`` and ``offset`` the mean ``A``, both in image units.
    """
    delta = 2.0 * np.pi * np.asarray(shifts, dtype=np.float64) / steps
    stack = np.asarray(images, dtype=np.float32)
    n = stack.shape[0]
    # Σ I_n·sin δ_n and Σ I_n·cos δ_n accumulated image by image (not a BLAS product:
    # its worker threads spin and cost more than they save on a busy 2-core machine)
    sin_w = np.sin(delta).astype(np.float32)
    cos_w = np.cos(delta).astype(np.float32)
    sin_sum = np.zeros(stack.shape[1:], dtype=np.float32)
    cos_sum = np.zeros(stack.shape[1:], dtype=np.float32)
    term = np.empty(stack.shape[1:], dtype=np.float32)
    for image, sw, cw in zip(stack, sin_w, cos_w):
        sin_sum += np.multiply(image, sw, out=term)
        cos_sum += np.multiply(image, cw, out=term)
    phase = _angle(cos_sum, sin_sum)
    modulation = np.sqrt(sin_sum * sin_sum + cos_sum * cos_sum)
    modulation *= np.float32(2.0 / n)
    offset = np.add.reduce(stack, axis=0)
    offset *= np.float32(1.0 / n)
    return phase.astype(np.float32, copy=False), modulation, offset


def _angle(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``atan2(y, x)`` in [0, 2π), float32 of the shape of ``x``. OpenCV's ``phase``
    (error under 2e-4 rad, far below fringe noise): numpy's arctan2 is scalar libm
    code on CPUs without AVX-512 — 35 ms against 0.7 ms for a 1280x800 image here."""
    shape = x.shape
    x2 = np.ascontiguousarray(x, dtype=np.float32).reshape(-1, shape[-1] if shape else 1)
    y2 = np.ascontiguousarray(y, dtype=np.float32).reshape(x2.shape)
    angle = cv2.phase(x2, y2).reshape(shape)
    angle[angle >= np.float32(2 * np.pi)] = 0.0
    return angle


# ------------------------------------------------------------------------ grouping
@dataclass(frozen=True)
class PhaseSet:
    axis: str
    period: float
    steps: int
    indices: tuple[int, ...]  # image indices, in the order of ``shifts``
    shifts: tuple[int, ...]


@dataclass(frozen=True)
class GraySet:
    axis: str
    width: float
    bits: int
    indices: tuple[int, ...]  # image index of bit 0 (MSB) .. bits-1
    inverted_indices: tuple[int, ...] | None  # the inverted images, when projected too


def group_patterns(patterns: Sequence[Pattern]) -> tuple[list[PhaseSet], list[GraySet], dict]:
    """Group a sequence into complete phase sets and Gray sets.

    Returns ``(phase_sets, gray_sets, flats)`` where ``flats`` maps "white"/"black" to
    an image index. Raises :class:`PackscanError` naming ``patterns[i]`` when a set is
    incomplete (a shift missing or repeated, a Gray bit missing).
    """
    phase_groups: dict[tuple, list[tuple[int, int]]] = defaultdict(list)
    gray_groups: dict[tuple, dict[tuple[int, bool], int]] = defaultdict(dict)
    flats: dict[str, int] = {}
    for i, p in enumerate(patterns):
        if isinstance(p, PhasePattern):
            phase_groups[(p.axis, float(p.period), int(p.steps))].append((i, p.shift))
        elif isinstance(p, GrayPattern):
            key = (p.axis, float(p.width), int(p.bits))
            if (p.bit, p.inverted) in gray_groups[key]:
                raise PackscanError(f"patterns[{i}]: gray bit {p.bit} (inverted={p.inverted}) "
                                    f"appears twice for axis {p.axis} width {p.width}")
            gray_groups[key][(p.bit, p.inverted)] = i
        else:
            flats.setdefault(p.kind, i)
    phase_sets = []
    for (axis, period, steps), members in phase_groups.items():
        shifts = sorted(s for _, s in members)
        if shifts != list(range(steps)):
            first = members[0][0]
            raise PackscanError(f"patterns[{first}]: phase set axis {axis} period {period:g} "
                                f"needs shifts 0..{steps - 1} once each, has {shifts}")
        members.sort(key=lambda m: m[1])
        phase_sets.append(PhaseSet(axis, period, steps, tuple(m[0] for m in members),
                                   tuple(m[1] for m in members)))
    gray_sets = []
    for (axis, width, bits), members in gray_groups.items():
        direct = [members.get((b, False)) for b in range(bits)]
        inverse = [members.get((b, True)) for b in range(bits)]
        if None in direct and None in inverse:
            first = min(members.values())
            raise PackscanError(f"patterns[{first}]: gray set axis {axis} width {width:g} "
                                f"misses bits (needs 0..{bits - 1})")
        if None in direct:  # only inverted images were projected
            gray_sets.append(GraySet(axis, width, bits, tuple(inverse), None))
            continue
        inv = None if None in inverse else tuple(inverse)
        gray_sets.append(GraySet(axis, width, bits, tuple(direct), inv))
    phase_sets.sort(key=lambda p: (p.axis, -p.period))
    return phase_sets, gray_sets, flats


# ------------------------------------------------------------------------ sequences
def phase_set(axis: str, period: float, steps: int) -> list[PhasePattern]:
    """One N-step phase set, shifts 0..steps-1."""
    return [PhasePattern(axis, float(period), steps, n) for n in range(steps)]


def hierarchical_sequence(axis: str, extent: int, periods: Sequence[float], steps: int = 4
                          ) -> list[Pattern]:
    """Multi-period phase sets, coarsest first; the coarsest must cover ``extent`` px."""
    periods = sorted((float(p) for p in periods), reverse=True)
    if periods[0] < extent:
        raise PackscanError(f"hierarchical sequence: coarsest period {periods[0]:g} px "
                            f"does not cover the projector extent {extent} px")
    return [p for period in periods for p in phase_set(axis, period, steps)]


def gray_phase_sequence(axis: str, extent: int, period: float, steps: int = 4,
                        complementary: bool = True, inverted_too: bool = False,
                        finer: Sequence[float] = ()) -> list[Pattern]:
    """A phase set plus a Gray code of its fringe order.

    ``complementary``: the Gray stripe is half the period (one extra bit) — the
    complementary scheme that resolves stripe-edge errors. ``inverted_too`` adds each
    Gray image's inverse (per-pixel thresholds instead of the phase mean). ``finer``:
    further phase sets (periods below ``period``), each unwrapped with the one before
    it — e.g. 100 and 66.7 px under a Gray code of 100 px cells, as OpenCV-style
    captures are.
    """
    if any(not 0 < p < period for p in finer):
        raise PackscanError(f"gray sequence: finer periods {list(finer)} must lie in (0, {period:g}) px")
    width = period / 2.0 if complementary else float(period)
    bits = max(1, math.ceil(math.log2(extent / width)))
    seq: list[Pattern] = list(phase_set(axis, period, steps))
    for fine in sorted(finer, reverse=True):
        seq.extend(phase_set(axis, fine, steps))
    for b in range(bits):
        seq.append(GrayPattern(axis, bits, b, width, False))
        if inverted_too:
            seq.append(GrayPattern(axis, bits, b, width, True))
    return seq


def heterodyne_sequence(axis: str, periods: Sequence[float], steps: int = 4) -> list[Pattern]:
    """Several close periods (none covering the extent), unwrapped by their beats."""
    return [p for period in periods for p in phase_set(axis, period, steps)]


def beat_period(p1: float, p2: float) -> float:
    """The beat (synthetic) period of two phase periods: ``p1·p2 / |p1 − p2|``."""
    return p1 * p2 / abs(p1 - p2)


def with_flats(sequence: Iterable[Pattern]) -> list[Pattern]:
    """The sequence followed by a white and a black frame (shadow/albedo masks)."""
    return list(sequence) + [FlatPattern("white"), FlatPattern("black")]


# ------------------------------------------------------------------------ (de)serialise
def pattern_to_dict(pattern: Pattern) -> dict:
    """The contract's JSON object of a pattern."""
    if isinstance(pattern, FlatPattern):
        return {"kind": pattern.kind}
    d = asdict(pattern)
    kind = d.pop("kind")
    return {"kind": kind, **d}


def pattern_from_dict(d: object, where: str) -> Pattern:
    """Parse one contract pattern object; errors name ``where`` (e.g. ``patterns[3]``)."""
    if not isinstance(d, dict):
        raise PackscanError(f"{where}: must be an object, got {type(d).__name__}")
    kind = d.get("kind")
    if kind in ("white", "black"):
        return FlatPattern(kind)
    if kind not in ("phase", "gray"):
        raise PackscanError(f"{where}.kind: {kind!r} is not one of phase, gray, white, black")
    axis = d.get("axis")
    if axis not in AXES:
        raise PackscanError(f"{where}.axis: {axis!r} is not one of u, v")

    def number(key: str, integer: bool = False):
        value = d.get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise PackscanError(f"{where}.{key}: must be a number, got {value!r}")
        if integer and int(value) != value:
            raise PackscanError(f"{where}.{key}: must be a whole number, got {value!r}")
        return int(value) if integer else float(value)

    if kind == "phase":
        period, steps, shift = number("period"), number("steps", True), number("shift", True)
        if period <= 0:
            raise PackscanError(f"{where}.period: must be > 0, got {period:g}")
        if steps < 3:
            raise PackscanError(f"{where}.steps: must be >= 3, got {steps}")
        if not 0 <= shift < steps:
            raise PackscanError(f"{where}.shift: must be in 0..{steps - 1}, got {shift}")
        return PhasePattern(axis, period, steps, shift)
    bits, bit, width = number("bits", True), number("bit", True), number("width")
    inverted = d.get("inverted", False)
    if not 1 <= bits <= 16:
        raise PackscanError(f"{where}.bits: must be in 1..16, got {bits}")
    if not 0 <= bit < bits:
        raise PackscanError(f"{where}.bit: must be in 0..{bits - 1}, got {bit}")
    if width <= 0:
        raise PackscanError(f"{where}.width: must be > 0, got {width:g}")
    if not isinstance(inverted, bool):
        raise PackscanError(f"{where}.inverted: must be true or false, got {inverted!r}")
    return GrayPattern(axis, bits, bit, width, inverted)


# ------------------------------------------------------------------ named sequences
def default_sequence(projector_size: tuple[int, int]) -> list[Pattern]:
    """The product's default 14 images: 4-step phase along ``u`` at three periods
    (coarsest 10 % wider than the projector, finest 12 px, the middle their geometric
    mean: hierarchical unwrapping with ratios near 11) + white + black."""
    width = int(projector_size[0])
    coarse = float(math.ceil(1.1 * width))
    fine = 12.0
    middle = float(round(math.sqrt(coarse * fine)))
    return with_flats(hierarchical_sequence("u", width, [coarse, middle, fine], 4))


def gray_code_sequence(projector_size: tuple[int, int]) -> list[Pattern]:
    """4-step phase along ``u`` at a 16 px period + complementary Gray code (8 px
    stripes) + white + black: 14 images for 1280 px (one more per doubling)."""
    return with_flats(gray_phase_sequence("u", int(projector_size[0]), 16.0, 4, complementary=True))


def heterodyne_default_sequence(projector_size: tuple[int, int]) -> list[Pattern]:
    """Three-frequency heterodyne along ``u`` (14, 15, 16 px; beat of beats 1680 px)
    + white + black: 14 images for projectors up to 1680 px wide."""
    return with_flats(heterodyne_sequence("u", [14.0, 15.0, 16.0], 4))


SEQUENCES = {"hierarchical": default_sequence, "gray": gray_code_sequence,
             "heterodyne": heterodyne_default_sequence}


def named_sequence(name: str, projector_size: tuple[int, int]) -> list[Pattern]:
    """A sequence by name (:data:`SEQUENCES`); unknown names give a one-line error."""
    if name not in SEQUENCES:
        raise PackscanError(f"pattern sequence {name!r}: unknown (known: {', '.join(SEQUENCES)})")
    return SEQUENCES[name](projector_size)
