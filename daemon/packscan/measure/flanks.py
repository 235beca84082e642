"""Rounded flanks beside an upright box: what a top view loses where a flank turns too
steep to be lit or seen, and how far it reaches (pure functions, mm)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .box import Box


@dataclass(frozen=True)
class FlankCircle:
    """A rounded flank's profile beside one side of an upright box: in the side's
    frame (``t`` mm out of the side, z mm up) the circle of centre ``(tc, zc)`` and
    radius ``r``; it holds for ``along`` (lo, hi) mm along the side (box frame);
    ``t_last`` is the outermost sample. ``side``: 0 +length, 1 −length, 2 +width,
    3 −width."""

    side: int
    along: tuple[float, float]
    tc: float
    zc: float
    r: float
    t_last: float

    @property
    def reach(self) -> float:
        return self.tc + self.r

    @property
    def resting(self) -> bool:
        """Whether the circle touches the belt: its lowest point within
        ``RESTING_MM``, or ``RESTING_FRACTION`` of the height the samples end at (a
        circle through a short arc seen far up extrapolates that far down), of it: a
        lying bottle's profile."""
        seen_down_to = self.zc + np.sqrt(max(self.r ** 2 - (self.t_last - self.tc) ** 2, 0.0))
        return abs(self.zc - self.r) <= max(RESTING_MM, RESTING_FRACTION * seen_down_to)

    @property
    def runs_below(self) -> bool:
        """Whether the circle runs on below the belt (by more than ``RESTING_MM`` or
        ``RESTING_FRACTION`` of its radius): a flank that meets the belt steeply."""
        return self.zc - self.r < -max(RESTING_MM, RESTING_FRACTION * self.r)


RESTING_MM, RESTING_FRACTION = 3.0, 0.1


def side_frame(local: np.ndarray, box: Box, side: int) -> tuple[np.ndarray, np.ndarray]:
    """``(t, along)`` (n,) mm of points ``local`` (n, ≥2) in ``box``'s frame, for one
    ``side`` (0 +length, 1 −length, 2 +width, 3 −width): ``t`` out of that side (≤ 0
    inside, 0 on it), ``along`` it."""
    axis, odd = divmod(side, 2)
    half = np.float64((box.length, box.width)[axis] / 2.0)   # in float64, as the box is
    return (-1.0 if odd else 1.0) * local[:, axis] - half, local[:, 1 - axis]


def _segment_of(along: np.ndarray, box: Box, side: int, segments: int) -> np.ndarray:
    """Index (n,) of the ``segments`` equal parts of ``side`` that ``along`` falls in."""
    half = (box.width, box.length)[side // 2] / 2.0
    edges = np.linspace(-half, half, segments + 1)
    return np.clip(np.searchsorted(edges, along) - 1, 0, segments - 1)


def resting_sides(circles: list[FlankCircle], box: Box, agree: float = 0.15) -> np.ndarray:
    """Sides (4,) bool of an upright ``box`` whose flanks are one lying cylinder's.

    Most circles of the side rest on the belt (a pouch's flank has a resting circle
    here and there by chance), and so do the opposite side's, and the two sides'
    median circles are one: radii and centres within ``agree`` of the radius (a pouch's
    two ends may each look like a resting circle, but not like the same one).
    """
    count, rest = np.zeros(4), np.zeros(4)
    radius, centre = [[] for _ in range(4)], [[] for _ in range(4)]
    for c in circles:
        count[c.side] += 1
        rest[c.side] += c.resting
        radius[c.side].append(c.r)
        centre[c.side].append(c.tc)
    mostly = rest * 2 > count
    across = np.array([box.length, box.length, box.width, box.width])
    one = np.zeros(4, bool)
    for side in range(0, 4, 2):
        if mostly[side] and mostly[side + 1]:
            ra, rb = np.median(radius[side]), np.median(radius[side + 1])
            # the centres, −tc in from either side, meet where the box is that wide
            gap = abs(float(np.median(centre[side]) + np.median(centre[side + 1])) + across[side])
            one[side] = one[side + 1] = (abs(ra - rb) <= agree * max(ra, rb)
                                         and gap <= agree * max(ra, rb))
    return one


def flank_circles(points: np.ndarray, box: Box, band: float = 15.0, segments: int = 8) -> list[FlankCircle]:
    """The rounded flanks of an object beside the sides of an upright ``box``.

    A top view loses a rounded flank (a lying bottle, a pouch) where it turns too steep
    to be lit: the outermost samples stop short of the vertical tangent. Per side and
    per ``segments`` along it, the outer ``band`` mm of the profile (distance out of
    the box against height) is fitted with a circle (algebraic least squares); it
    counts where the profile clearly falls away (≥ 3 mm over the band, steepening
    outwards) and the fit is good. Flat tops with sharp edges (boxes, tins) never
    qualify. ``points`` (n, 3) mm.
    """
    local = box.local(points)
    half = np.array([box.length, box.width]) / 2
    near = ((np.abs(local[:, 0]) > half[0] - band) | (np.abs(local[:, 1]) > half[1] - band))
    points, local = points[near], local[near]
    found = []
    for side in range(4):
        t, along = side_frame(local, box, side)
        sel = t > -band
        if np.count_nonzero(sel) < 50:
            continue
        t, along, z = t[sel], along[sel], points[sel, 2]
        seg = _segment_of(along, box, side, segments)
        for k in range(segments):
            m = seg == k
            if np.count_nonzero(m) < 30:
                continue
            tk, zk = t[m].astype(np.float64), z[m].astype(np.float64)
            outer = tk > tk.max() - 2.0
            inner = tk < -band + 3.0
            if not inner.any() or tk.max() < -band + 6.0:
                continue
            if zk[inner].mean() - zk[outer].mean() < 3.0:
                continue                                # no fall-off: a sharp edge
            A = np.stack([tk, zk, np.ones_like(tk)], axis=1)
            coef, *_ = np.linalg.lstsq(A, -(tk * tk + zk * zk), rcond=None)
            tc, zc = -coef[0] / 2, -coef[1] / 2
            r2 = tc * tc + zc * zc - coef[2]
            if r2 <= 0:
                continue
            r = np.sqrt(r2)
            rms = np.sqrt(np.mean((np.hypot(tk - tc, zk - zc) - r) ** 2))
            if rms > 0.5 or zc > zk.max() or tc > 0:
                continue                                # not a convex flank
            ak = along[m]
            found.append(FlankCircle(side, (float(ak.min()), float(ak.max())), float(tc), float(zc),
                                     float(r), float(tk.max())))
    return found


def curved_side_extents(circles: list[FlankCircle], max_reach: float = 12.0) -> np.ndarray:
    """How far each side of an upright box must move out to reach a rounded object's
    unseen flank, mm (4,): +length, −length, +width, −width sides: the outermost point
    of its :func:`flank_circles` (their vertical tangent), within 0..``max_reach``."""
    reach = np.zeros(4)
    for c in circles:
        reach[c.side] = max(reach[c.side], float(np.clip(c.reach, 0.0, max_reach)))
    return reach


def belt_bounded_reach(reach: np.ndarray, circles: list[FlankCircle], box: Box, belt_xy: np.ndarray,
                       resting: np.ndarray, max_gap: float = 4.0, margin: float = 0.25
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``reach`` (4,) mm of :func:`curved_side_extents`, moved out to where the belt is
    first seen beside a rounded flank when that is close; the standard uncertainty
    (4,) mm that the extrapolation leaves on each side's position; and which sides
    (4,) bool are settled (bounded by the belt, or circles resting on it).

    A flank that runs down to the belt (a pouch's seam) turns too steep to be lit well
    before it ends: the circle through what is seen falls short of it. The belt the
    camera sees beside it bounds the object: where the first belt sample lies within
    ``max_gap`` mm of the flank's outermost sample, the flank ends there (less
    ``margin``). Only flanks whose circle runs on below the belt count (the flank meets
    the belt steeply); a circle resting on it is a lying bottle, whose bulge hides the
    belt under it and lets the camera see the belt beyond its widest line. Farther
    than ``max_gap``, the belt is seen past a part the camera cannot see (its far
    side): the circle stands, but never reaches beyond that belt. ``box`` is the box
    the circles were fitted against; ``belt_xy`` (k, 2) mm; ``resting`` (4,) bool the
    sides whose circles rest on the belt (:func:`resting_sides`), settled as they are.

    Uncertainty: a side bounded by the belt lies between the outermost sample and the
    belt, ``gap/√12``; a steep flank's circle is a guess over the whole band it
    bridges, ``band/√3``; a circle resting on the belt is the shape itself (0 here).
    """
    reach = np.asarray(reach, dtype=float).copy()
    doubt = np.zeros(4)
    settled = np.array(resting, bool)
    if not circles:
        return reach, doubt, settled
    local = box.local(belt_xy.astype(np.float64).reshape(-1, 2))
    for side in range(4):
        mine = [c for c in circles if c.side == side and c.runs_below]
        if not mine:
            continue
        t, along = side_frame(local, box, side)
        near, far = [], []
        for c in mine:
            beside = (along >= c.along[0]) & (along < c.along[1]) & (t > c.t_last)
            if beside.any():
                first = float(t[beside].min())
                (near if first - c.t_last <= max_gap else far).append(first)
        last = max(c.t_last for c in mine)
        if len(near) * 2 > len(mine):     # most of the side's segments agree
            reach[side] = float(np.median(near)) - margin   # the belt bounds the circle both ways
            doubt[side] = (float(np.median(near)) - last) / np.sqrt(12.0)
            settled[side] = True
            continue
        if near or far:                   # never beyond the belt seen beside it
            reach[side] = min(reach[side], float(np.median(near + far)) - margin)
        doubt[side] = max(0.0, reach[side] - last) / np.sqrt(3.0)
    return reach, doubt, settled


def extend_box(box: Box, reach: np.ndarray) -> Box:
    """``box`` with its four sides moved out by ``reach`` (+L, −L, +W, −W), mm."""
    if not np.any(reach):
        return box
    shift = np.array([(reach[0] - reach[1]) / 2, (reach[2] - reach[3]) / 2, 0.0])
    length = box.length + reach[0] + reach[1]
    width = box.width + reach[2] + reach[3]
    center = box.center + shift @ box.axes
    if width > length:
        axes = np.array([box.axes[1], -box.axes[0], box.axes[2]])
        return Box(width, length, box.height, center, axes)
    return Box(length, width, box.height, center, box.axes)


def silhouette_reach(points: np.ndarray, box: Box, settled: np.ndarray, belt_xy: np.ndarray,
                     band: float = 15.0, segments: int = 8, outer: float = 3.0,
                     min_slope: float = 0.5, max_reach: float = 12.0, margin: float = 0.25
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """How far each side of an upright ``box`` must move out (4,) mm, the standard
    uncertainty that leaves (4,) mm, and the volume of the hidden flank beyond the
    samples (4,) mm³, where the samples end on a falling slope that no flank circle
    explains: a flank seen down to the camera's silhouette of it (far side) or to the
    projector's (near side).

    At the silhouette the view ray grazes the surface, so the slope there is the ray's;
    below it the flank is hidden. Continued as a flank that turns vertical at the
    belt, ``z² ∝ (t₀ − t)`` (a seam on the belt, the steepest convex end), it reaches
    ``z_s / (2·|slope|)`` beyond the outermost sample at height ``z_s`` — at most
    ``max_reach`` and never beyond the belt seen beside it; the truth may lie anywhere
    in that band (``band/√3``). Per side, ``segments`` along it, the outer ``outer`` mm
    of the profile (height against distance out of the side) is fitted with a line;
    a side counts when most segments fall off steeper than ``min_slope`` there and
    already at half that slope over the ``2·outer`` mm further in (a flat top whose
    edge pixels are mixed falls off in its last pixels only). Walls (the
    outermost samples one above the other) and flat tops never qualify. ``settled``
    (4,) bool sides are left as they are (see :func:`belt_bounded_reach`): any other
    circle is a guess this one may outreach — one running on below the belt, or one
    turning vertical high above it (through a pouch's upper flank, whose steepest
    part is hidden). A side with next to no samples within ``band`` (a tenth of the
    top view's density) is left where it is with the doubt of the longest
    continuation. ``points`` (n, 3) mm; ``belt_xy`` (k, 2) mm.
    """
    reach, doubt, hidden = np.zeros(4), np.zeros(4), np.zeros(4)
    local = box.local(points)
    belt = box.local(belt_xy.astype(np.float64).reshape(-1, 2))
    density = len(points) / max(box.length * box.width, 1e-9)     # samples per mm² of the top view
    for side in np.flatnonzero(~np.asarray(settled, bool)):
        t, along = side_frame(local, box, side)
        near = t > -band
        if np.count_nonzero(near) < 0.1 * density * band * (box.width, box.length)[side // 2]:
            # next to no samples near this side (a pouch's steep far flank, seen only
            # in a few stray pixels): where its seam lies is not known within a
            # continuation's reach (a side 2.5 mm short carried no doubt)
            doubt[side] = max_reach / np.sqrt(3.0)
            continue
        if np.count_nonzero(near) < 50:
            continue
        t, z, along = t[near].astype(np.float64), points[near, 2].astype(np.float64), along[near]
        seg = _segment_of(along, box, side, segments)
        tb, along_b = side_frame(belt, box, side)
        out = (tb > -band) & (tb < max_reach + band)      # the belt beside this side only
        tb, bseg = tb[out], _segment_of(along_b[out], box, side, segments)
        order = np.argsort(seg, kind="stable")
        bounds = np.searchsorted(seg[order], np.arange(segments + 1))
        found = []
        for k in range(segments):
            idx = order[bounds[k]:bounds[k + 1]]
            if len(idx) < 30:
                continue
            tk, zk = t[idx], z[idx]
            last = tk.max()
            rim = tk > last - outer
            edge = tk > last - 0.5
            if np.count_nonzero(rim) < 10 or np.ptp(tk[rim]) < 0.5 * outer:
                continue
            slope, z_s = _line_at(tk[rim], zk[rim], last)
            # the outermost 0.5 mm one above the other: a wall seen down, not a flank (a
            # steep flank's own fall over that width allowed, up to 3 mm)
            if np.ptp(zk[edge]) > 3.0 + min(0.5 * abs(slope), 3.0):
                continue
            inside = (tk > last - 3 * outer) & ~rim
            if np.count_nonzero(inside) < 10 or slope >= -min_slope or z_s <= 0:
                continue                                   # flat, or rising: an edge
            if _line_at(tk[inside], zk[inside], last)[0] >= -0.5 * min_slope:
                continue       # flat just inside: a sharp edge's mixed pixels, not a flank
            # z² is linear in t along such a flank: fitted so, its root (the seam) is not
            # biased by the flank steepening across the rim, as the slope of z is
            slope2, z2_s = _line_at(tk[rim], zk[rim] ** 2, last)
            extent = min(z2_s / -slope2, max_reach) if slope2 < 0 and z2_s > 0 else 0.0
            beside = (bseg == k) & (tb > last)
            if beside.any():
                extent = min(extent, max(0.0, float(tb[beside].min()) - margin - last))
            # the hidden flank's cross-section, ∫ z_s·√((t₀ − t)/extent) dt = ⅔·z_s·extent
            found.append((last, extent, 2.0 / 3.0 * z_s * extent * np.ptp(along[idx])))
        if len(found) * 2 > segments:
            found = np.array(found)
            last, extent = np.median(found[:, :2], axis=0)
            reach[side] = max(0.0, float(last + extent))
            doubt[side] = float(extent) / np.sqrt(3.0)
            hidden[side] = float(found[:, 2].sum())
    return reach, doubt, hidden


def _line_at(t: np.ndarray, z: np.ndarray, at: float) -> tuple[float, float]:
    """Slope and value at ``at`` of the least-squares line z(t)."""
    dt = t - t.mean()
    slope = float((dt * (z - z.mean())).sum() / max(float((dt * dt).sum()), 1e-12))
    return slope, float(z.mean() + slope * (at - t.mean()))
