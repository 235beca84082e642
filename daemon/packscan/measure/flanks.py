"""Rounded flanks beside an upright box: what a top view loses where a flank turns too
steep to be lit or seen, and how far it reaches (pure functions, mm)."""
from __future__ import annotations

from dataclasses import dataclass, replace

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
# a flank's outermost 0.5 mm spanning more height than this (plus its own fall) is a wall
WALL_SPREAD_MM = 3.0


@dataclass(frozen=True)
class SilhouetteFlank:
    """A flank seen down to a silhouette, continued to its seam on the belt, for
    ``along`` (lo, hi) mm of one ``side`` (box frame, as :class:`FlankCircle`): its
    outermost sample lies ``last`` mm out of the side, and beyond it z² follows the
    quadratic ``z2`` (coefficients highest first, of t − ``last``) down to the seam
    ``extent`` mm further out."""

    side: int
    along: tuple[float, float]
    last: float
    z2: tuple[float, float, float]
    extent: float

    def section(self, start: float, samples: int = 33) -> float:
        """The profile's cross-section from ``start`` mm (of t − ``last``; negative
        inside the last sample) out to the seam, ∫ √z² dt, mm²."""
        if self.extent <= start:
            return 0.0
        d = np.linspace(start, self.extent, samples)
        return float(np.trapezoid(np.sqrt(np.maximum(np.polyval(self.z2, d), 0.0)), d))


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


def lying_cylinder_circles(points: np.ndarray, box: Box, circles: list[FlankCircle],
                           resting: np.ndarray, end_band: float = 15.0, max_rms: float = 0.5,
                           max_inside: float = 2.0, iterations: int = 8, max_samples: int = 4000
                           ) -> tuple[list[FlankCircle], np.ndarray]:
    """``circles`` with those of each pair of opposite ``resting`` sides (one lying
    cylinder, :func:`resting_sides`) replaced by one circle resting on the belt,
    fitted to the whole cross-section, and how far (4,) mm each side must move out to
    its tangent (NaN for sides without one). The tangent stands inwards too (the
    outline a straddle band grew lies outside it), and beyond :func:`curved_side_extents`'
    limit (a far flank hid 12.4 mm of a 94 mm cylinder).

    Each side's circle sees only its own flank's band, out to where it turns too steep
    to be seen: a far flank's short arc came out 0.45 mm large in radius, and a 60 mm
    cylinder 0.8 mm wide. Fitted to every sample across the part (``end_band`` mm
    clear of its flat ends), centre ``uc`` across and radius ``r`` with its centre
    ``r`` above the belt, by Gauss-Newton on the geometric distance (residuals beyond
    three times their rms dropped after the first passes), the width came out within
    0.01 mm. The fit stands only where its rms is within ``max_rms`` mm and its
    diameter within 3 % (1 mm at least) of the part's height ``box.height``, and
    neither tangent lies more than ``max_inside`` mm inside the outline (the outline's
    own error is a pixel or two): a shape that is not one cylinder keeps its sides' own
    circles. ``points`` (n, 3) mm.
    """
    resting = np.asarray(resting, bool)
    tangent = np.full(4, np.nan)
    if not circles:
        return circles, tangent
    local = box.local(points.astype(np.float64))
    halves = np.array([box.length, box.width]) / 2.0
    out = list(circles)
    for side in (0, 2):
        mine = [c for c in circles if c.side in (side, side + 1)]
        if not (resting[side] and resting[side + 1]) or not mine:
            continue
        axis = side // 2
        keep = np.abs(local[:, 1 - axis]) < halves[1 - axis] - end_band
        if np.count_nonzero(keep) < 200:
            continue
        # 4000 samples fix two unknowns far below the noise, in an eighth of the time (15 ms)
        step = max(1, np.count_nonzero(keep) // max_samples)
        u, z = local[keep, axis][::step], points[keep, 2][::step].astype(np.float64)
        # from the sides' own circles: centres −tc in from either side
        r = float(np.median([c.r for c in mine]))
        uc = float(np.median([(halves[axis] + c.tc) * (1.0 if c.side == side else -1.0) for c in mine]))
        fit = _resting_circle(u, z, uc, r, iterations)
        if fit is None:
            continue
        uc, r, rms = fit
        inside = halves[axis] - min(uc + r, r - uc)      # how far a tangent lies inside the outline
        if not (rms <= max_rms and abs(2.0 * r - box.height) <= max(1.0, 0.03 * box.height)
                and inside <= max_inside):
            continue
        for k, c in enumerate(out):
            if c.side in (side, side + 1):
                tc = (uc if c.side == side else -uc) - halves[axis]
                out[k] = replace(c, tc=tc, zc=r, r=r)
        tangent[side], tangent[side + 1] = uc + r - halves[axis], r - uc - halves[axis]
    return out, tangent


def _resting_circle(u: np.ndarray, z: np.ndarray, uc: float, r: float, iterations: int
                    ) -> tuple[float, float, float] | None:
    """Centre ``uc`` and radius ``r`` (mm) of the circle resting on the belt (its centre
    ``r`` up) nearest to the samples (u, z) (n,) mm, by Gauss-Newton on the geometric
    distance from the start given; with the rms of the residuals kept (those beyond
    three times their rms drop out after the first two passes). None where it fails."""
    ok = np.ones(len(u), bool)
    for it in range(iterations):
        du, dz = u - uc, z - r
        d = np.maximum(np.hypot(du, dz), 1e-9)
        e = d - r
        if it >= 2:                 # the first passes bring it near; then outliers go
            ok = np.abs(e) < 3.0 * max(float(np.sqrt(np.mean(e[ok] ** 2))), 0.05)
        ju, jr = (-du / d)[ok], (-dz / d - 1.0)[ok]       # the Jacobian's two columns
        normal = np.array([[ju @ ju, ju @ jr], [ju @ jr, jr @ jr]])
        try:
            delta = np.linalg.solve(normal, -np.array([ju @ e[ok], jr @ e[ok]]))
        except np.linalg.LinAlgError:
            return None
        uc, r = uc + float(delta[0]), r + float(delta[1])
    rms = float(np.sqrt(np.mean((np.hypot(u - uc, z - r) - r)[ok] ** 2)))
    return (uc, r, rms) if np.isfinite(rms) else None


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
                     ) -> tuple[np.ndarray, np.ndarray, list[SilhouetteFlank]]:
    """How far each side of an upright ``box`` must move out (4,) mm, the standard
    uncertainty that leaves (4,) mm, and the hidden flanks beyond the samples (a
    :class:`SilhouetteFlank` per segment of the sides that have one), where the
    samples end on a falling slope that no flank circle explains: a flank seen down to
    the camera's silhouette of it (far side) or to the projector's (near side).

    At the silhouette the view ray grazes the surface, so the slope there is the ray's;
    below it the flank is hidden. It is continued to a seam on the belt where it turns
    vertical: near such a seam z² is linear in t, further in it falls off faster, so
    z² over the outer ``3·outer`` mm is fitted with a quadratic (a parabola standing
    on the belt where the samples show no curvature, an ellipse where they do) whose
    root is the seam — at most ``max_reach`` out and never beyond the belt seen beside
    it; the truth may lie anywhere in that band (``band/√3``). Per side, ``segments``
    along it, the outer ``outer`` mm of the profile (height against distance out of
    the side) is fitted with a line; a side counts when most segments fall off
    steeper than ``min_slope`` there and already at half that slope over the
    ``2·outer`` mm further in (a flat top whose edge pixels are mixed falls off in its
    last pixels only). Walls (the outermost samples one above the other) and flat tops
    never qualify. ``settled``
    (4,) bool sides are left as they are (see :func:`belt_bounded_reach`): any other
    circle is a guess this one may outreach — one running on below the belt, or one
    turning vertical high above it (through a pouch's upper flank, whose steepest
    part is hidden). A side with next to no samples within ``band`` (a tenth of the
    top view's density) is left where it is with the doubt of the longest
    continuation. ``points`` (n, 3) mm; ``belt_xy`` (k, 2) mm.
    """
    reach, doubt, flanks = np.zeros(4), np.zeros(4), []
    local = box.local(points)
    belt = box.local(belt_xy.astype(np.float64).reshape(-1, 2))
    density = len(points) / max(box.length * box.width, 1e-9)     # samples per mm² of the top view
    for side in np.flatnonzero(~np.asarray(settled, bool)):
        t, along = side_frame(local, box, side)
        sparse = np.count_nonzero(t > -band) < 0.1 * density * band * (box.width, box.length)[side // 2]
        # a segment's samples may end deeper in than the side (a stray pixel or a
        # corner set it): its flank is continued from where its own samples end
        near = t > -band - max_reach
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
            # the outermost 0.5 mm one above the other: a wall seen down, not a flank (a
            # steep flank's own fall over that width allowed, up to 3 mm; the 5-95 %
            # range, as the extremes of every sample spread further the more there are)
            spread = _spread(zk[edge], 0.05)
            if spread > 2 * WALL_SPREAD_MM:
                continue                                   # a wall at any slope: no fit needed
            slope, z_s = _line_at(tk[rim], zk[rim], last)
            if spread > WALL_SPREAD_MM + min(0.5 * abs(slope), WALL_SPREAD_MM):
                continue
            inside = (tk > last - 3 * outer) & ~rim
            if np.count_nonzero(inside) < 10 or slope >= -min_slope or z_s <= 0:
                continue                                   # flat, or rising: an edge
            if _line_at(tk[inside], zk[inside], last)[0] >= -0.5 * min_slope:
                continue       # flat just inside: a sharp edge's mixed pixels, not a flank
            # z² as a quadratic over rim and inside: a line through z² over the rim alone
            # reached 25-60 % too far on a pouch's flank, which falls off faster further in
            window = rim | inside
            z2 = _quadratic_at(tk[window] - last, zk[window] ** 2)
            extent = min(_first_root(z2), max_reach)
            beside = (bseg == k) & (tb > last)
            if beside.any():
                extent = min(extent, max(0.0, float(tb[beside].min()) - margin - last))
            # along the samples' own span (a rounded corner ends within its segment)
            span = (float(along[idx].min()), float(along[idx].max()))
            found.append(SilhouetteFlank(int(side), span, float(last),
                                         tuple(float(q) for q in z2), float(extent)))
        if len(found) * 2 > segments:
            last, extent = np.median([(f.last, f.extent) for f in found], axis=0)
            reach[side] = max(0.0, float(last + extent))
            doubt[side] = float(extent) / np.sqrt(3.0)
            flanks.extend(found)
        if sparse:
            # next to no samples near this side (a pouch's steep far flank, seen only
            # in a few stray pixels): where its seam lies is not known within a
            # continuation's reach (a side 2.5 mm short carried no doubt)
            doubt[side] = max(doubt[side], max_reach / np.sqrt(3.0))
    return reach, doubt, flanks


def _spread(z: np.ndarray, tail: float) -> float:
    """Range of ``z`` between its ``tail`` and 1 − ``tail`` quantiles (nearest rank):
    ``np.percentile``'s, one sort, in a tenth of its time (it runs on every segment)."""
    q = np.sort(z)
    return float(q[int(round((1.0 - tail) * (len(q) - 1)))] - q[int(round(tail * (len(q) - 1)))])


def _quadratic_at(d: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Least-squares quadratic y(d), coefficients highest first: ``np.polyfit(d, y, 2)``
    by its 3 x 3 normal equations, in 40 % of its time (it runs on every segment)."""
    scale = max(float(np.abs(d).max()), 1e-9)       # conditioned on d / scale
    u = d / scale
    powers = np.stack([u * u, u, np.ones_like(u)])   # the normal equations: 3 x 3
    coef = np.linalg.solve(powers @ powers.T, powers @ y)
    return coef / np.array([scale ** 2, scale, 1.0])


def _first_root(q: np.ndarray) -> float:
    """The first root d > 0 of q₂d² + q₁d + q₀ (``q`` highest first) with q₀ > 0 and the
    curve falling there; 0 where it does not fall, inf where it never reaches 0."""
    q2, q1, q0 = (float(x) for x in q)
    if q0 <= 0.0 or q1 >= 0.0:
        return 0.0
    disc = q1 * q1 - 4.0 * q2 * q0
    if disc < 0.0:
        return float("inf")
    return 2.0 * q0 / (-q1 + np.sqrt(disc))     # the nearer root, without cancellation


def _line_at(t: np.ndarray, z: np.ndarray, at: float) -> tuple[float, float]:
    """Slope and value at ``at`` of the least-squares line z(t)."""
    t_mean, z_mean = float(t.mean()), float(z.mean())
    dt = t - t_mean
    slope = float(np.dot(dt, z - z_mean) / max(float(np.dot(dt, dt)), 1e-12))
    return slope, z_mean + slope * (at - t_mean)
