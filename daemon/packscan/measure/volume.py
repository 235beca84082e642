"""Object volume: height-field integration (top views over a belt) and the seed's
Delaunay tetrahedralisation with peripheral tetrahedra removed, eq. (10)-(13)."""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import Delaunay, QhullError, cKDTree

from .flanks import side_frame
from .geometry import column_max, column_mean, column_min
from .segment import fill_holes, flat_cells, footprint_indices, interior, nearest_set_cell, occupied_cells


@dataclass(frozen=True)
class HeightField:
    """Heights above the belt on a regular grid. ``height`` float32 (ny, nx) mm (0
    outside the footprint); ``footprint`` bool (ny, nx); ``cell`` mm; ``origin`` (2,) mm."""

    height: np.ndarray
    footprint: np.ndarray
    cell: float
    origin: np.ndarray
    coverage: np.ndarray | None = None  # float32 (ny, nx) sampled area per cell, mm²
    under: np.ndarray | None = None     # float32 (ny, nx) mm: a surface seen below a gap, else NaN

    def cell_weights(self) -> np.ndarray:
        """Fraction (ny, nx) of each cell inside the object: 1 inside the footprint,
        the sampled area on its outline (cells the outline crosses), 0 outside."""
        cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
        inner = cv2.erode(self.footprint.astype(np.uint8), cross,
                          borderType=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
        if self.coverage is None:
            edge = np.float32(0.5)
        else:
            edge = np.minimum(self.coverage / np.float32(self.cell ** 2), np.float32(1.0))
        return np.where(inner, np.float32(1.0), edge) * self.footprint

    def footprint_centres(self) -> np.ndarray:
        """Centres (n, 2) mm of the footprint's cells, in raster order (``np.nonzero``'s)."""
        ys, xs = np.nonzero(self.footprint)
        return np.stack([self.origin[0] + (xs + 0.5) * self.cell,
                         self.origin[1] + (ys + 0.5) * self.cell], axis=1)

    def area(self) -> float:
        """Footprint area, mm²."""
        return float(self.cell_weights().sum() * self.cell ** 2)

    @property
    def top(self) -> float:
        return float(self.height.max()) if self.footprint.any() else 0.0


def height_field(points: np.ndarray, cell: float, max_cells: int = 1_000_000,
                 areas: np.ndarray | None = None, groups: np.ndarray | None = None,
                 layer_mm: float | None = 5.0, belt_xy: np.ndarray | None = None) -> HeightField:
    """Grid the top view of ``points`` (n, 3) mm, above a belt at z = 0.

    A cell's height is the mean z of its upper layer (the points within ``layer_mm``
    of its highest; every point with ``None``): where a camera sees one surface under
    another (a lid through a handle's arch) the top view is the upper one. Cells of the footprint without points
    (occluded, or between samples) take the height of the nearest measured cell. The
    footprint is the occupied cells with gaps of a cell closed and holes filled. The
    cell grows when the grid would exceed ``max_cells``. ``areas`` (n,) mm², the
    belt-plane area of each point's pixel, give the outline cells' coverage; with
    ``groups`` (n,) int (the camera of each point) it is the largest coverage of any
    one camera, so overlapping views are not counted twice. ``belt_xy`` (m, 2) mm, the
    belt samples: within the footprint's convex hull, a region at least 3 cells wide
    where neither the object nor the belt was seen is hidden (a handle's shadow on the
    lid reaching its edge) and joins the footprint — where the belt is seen, it does not.
    """
    xy = points[:, :2]
    span = column_max(xy) - column_min(xy) + 4 * cell
    while (span[0] / cell) * (span[1] / cell) > max_cells:
        cell *= 1.5
    ix, iy, (nx, ny), origin = footprint_indices(points[:, :2], cell)
    flat = iy.astype(np.int64) * nx + ix
    z = points[:, 2]
    if layer_mm is not None:
        # the top view: only the upper surface of a cell counts (a handle's arch, not
        # the lid seen under it through the arch)
        highest = np.full(nx * ny, -np.inf, dtype=z.dtype)
        np.maximum.at(highest, flat, z)
        upper = z >= highest[flat] - np.asarray(layer_mm, dtype=z.dtype)
        # the top of what is seen under the upper surface (the lid under a handle)
        lower_top = np.full(nx * ny, -np.inf, dtype=z.dtype)
        np.maximum.at(lower_top, flat[~upper], z[~upper])
        lower_count = np.bincount(flat[~upper], minlength=nx * ny)
        flat, z = flat[upper], z[upper]
        areas = None if areas is None else areas[upper]
        groups = None if groups is None else groups[upper]
    count = np.bincount(flat, minlength=nx * ny).reshape(ny, nx)
    total = np.bincount(flat, weights=z, minlength=nx * ny).reshape(ny, nx)
    measured = count > 0
    footprint = cv2.morphologyEx(measured.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    footprint = fill_holes(footprint)
    hidden = None
    if belt_xy is not None and footprint.any():
        hidden = _hidden_in_hull(footprint, belt_xy, origin, cell)
        footprint |= hidden
    height = np.zeros((ny, nx), dtype=np.float32)
    height[measured] = total[measured] / count[measured]
    missing = footprint & ~measured
    if missing.any():
        ry, rx = nearest_set_cell(measured)
        height[missing] = height[ry[missing], rx[missing]]
    if hidden is not None and hidden.any():
        _fill_hidden(height, hidden, measured)
    height[~footprint] = 0.0
    under = None
    if layer_mm is not None:
        # a gap: several samples well below the upper surface, away from the outline
        # (where a wall is seen below its edge)
        lower_top, lower_count = lower_top.reshape(ny, nx), lower_count.reshape(ny, nx)
        gap = (interior(footprint, 5) & (lower_count >= MIN_GAP_SAMPLES)
               & (height - lower_top >= MIN_GAP_MM))
        if gap.any():
            under = np.where(gap, lower_top, np.float32(np.nan)).astype(np.float32)
    coverage = None
    if areas is not None:
        groups = np.zeros(len(flat), np.int32) if groups is None else groups
        coverage = np.zeros(nx * ny, np.float32)
        for g in np.unique(groups):
            sel = groups == g
            coverage = np.maximum(coverage, np.bincount(flat[sel], weights=areas[sel], minlength=nx * ny))
        coverage = coverage.reshape(ny, nx).astype(np.float32)
    return HeightField(height, footprint, float(cell), origin, coverage, under)


def border_quantile(height: np.ndarray, region: np.ndarray, known: np.ndarray,
                    quantile: float) -> float | None:
    """The ``quantile`` (%) of the ``known`` cells' heights (ny, nx) bordering
    ``region`` (ny, nx) bool, mm; ``None`` when none border it."""
    ring = cv2.dilate(region.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & known & ~region
    return float(np.percentile(height[ring], quantile)) if ring.any() else None


def _fill_hidden(height: np.ndarray, hidden: np.ndarray, measured: np.ndarray,
                 quantile: float = 25.0) -> None:
    """Heights of each hidden region (in place): a low quantile of the measured cells
    around it. It lies in the shadow of what stands higher (a handle, a bottle's neck),
    so the surface it continues is the lower one beside it, not the nearest cell."""
    count, labels = cv2.connectedComponents(hidden.astype(np.uint8), connectivity=8)
    for k in range(1, count):   # one per hidden region: a few
        region = labels == k
        level = border_quantile(height, region, measured, quantile)
        if level:
            height[region] = level


def _hidden_in_hull(footprint: np.ndarray, belt_xy: np.ndarray, origin: np.ndarray,
                    cell: float) -> np.ndarray:
    """Cells (ny, nx) of the footprint's convex hull seen as neither object nor belt,
    in regions at least 3 cells wide (the mixed pixels along an outline are narrower)."""
    ny, nx = footprint.shape
    contours, _ = cv2.findContours(footprint.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    hull = cv2.convexHull(np.concatenate(contours))
    inside = np.zeros((ny, nx), np.uint8)
    cv2.fillConvexPoly(inside, hull, 1)
    belt = cv2.dilate(occupied_cells(belt_xy, origin, cell, (ny, nx)).astype(np.uint8),
                      np.ones((3, 3), np.uint8))
    hidden = (inside.astype(bool) & ~footprint & ~belt.astype(bool)).astype(np.uint8)
    return cv2.morphologyEx(hidden, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)).astype(bool)


MIN_GAP_SAMPLES, MIN_GAP_MM = 3, 10.0


def gap_correction(field: HeightField) -> float:
    """Volume a height field overcounts under thin parts standing clear of the surface
    below them, mm³ (≤ 0).

    A height field fills every column down to the belt; under a handle's arch the
    camera sees the lid through the gap (:attr:`HeightField.under`), so the column
    there is the lid's and the handle's own thickness only. Each connected region of
    such cells is taken as a round bar as thick as it is wide (``w``, twice its
    largest distance to its edge): its columns are the surface under it plus π/4·w,
    the bar's mean thickness across its width (a handle box came out 1.5 % large
    without this).
    """
    if field.under is None:
        return 0.0
    gap = np.isfinite(field.under)
    count, labels = cv2.connectedComponents(gap.astype(np.uint8), connectivity=8)
    depth = cv2.distanceTransform(np.pad(gap, 1).astype(np.uint8), cv2.DIST_L2, 5)[1:-1, 1:-1]
    widest = np.zeros(count)
    np.maximum.at(widest, labels[gap], depth[gap])
    width = np.maximum(2.0 * widest - 1.0, 1.0) * field.cell          # (count,) mm
    column = field.under[gap] + np.pi / 4.0 * width[labels[gap]]
    lost = np.maximum(field.height[gap] - column, 0.0) * field.cell_weights()[gap]
    return -float(lost.sum() * field.cell ** 2)


def heightfield_volume(field: HeightField) -> float:
    """Volume under the height field, mm³: Σ height × cell area × the cell's fraction
    inside the object (:meth:`HeightField.cell_weights`)."""
    return float((field.height * field.cell_weights()).sum() * field.cell ** 2)


# ----------------------------------------------------------------------- Delaunay
def thin_points(points: np.ndarray, max_points: int) -> np.ndarray:
    """Indices of at most about ``max_points`` points, one per occupied voxel (the one
    nearest the voxel centre is not needed: the first is kept), voxel grown as needed."""
    n = len(points)
    if n <= max_points:
        return np.arange(n)
    lo = column_min(points)
    extent = (column_max(points) - lo).max()
    voxel = extent / 400.0
    while True:
        key = np.floor((points - lo) / voxel).astype(np.int64)
        flat = (key[:, 0] * 1_000_003 + key[:, 1]) * 1_000_033 + key[:, 2]
        _, first = np.unique(flat, return_index=True)
        if len(first) <= max_points:
            return np.sort(first)
        voxel *= np.sqrt(len(first) / max_points) * 1.05


def quadric_normals(points: np.ndarray, k: int, view_points: np.ndarray | None = None) -> np.ndarray:
    """Unit normals (n, 3) from a local quadric fit on the k nearest neighbours, eq. (10)-(12).

    In each point's local frame (PCA of its neighbourhood, z along the least variance),
    ``z = a x² + b y² + c xy + d x + e y + f`` is fitted by least squares, eq. (11)-(12);
    the normal at the point is ``(−∂z/∂x, −∂z/∂y, 1)`` there. Normals are oriented
    towards ``view_points`` (n, 3) (the camera that saw each point) when given, else
    away from the centroid.
    """
    pts = np.asarray(points, dtype=np.float64)
    k = min(k, len(pts))
    _, nbr = cKDTree(pts).query(pts, k=k, workers=-1)
    local = pts[nbr] - pts[:, None, :]                     # (n, k, 3)
    cov = np.einsum("nki,nkj->nij", local, local)
    _, vecs = np.linalg.eigh(cov)                          # ascending eigenvalues
    frame = np.swapaxes(vecs[:, :, ::-1], 1, 2)            # rows: e1, e2, e3 (normal-ish)
    q = np.einsum("nij,nkj->nki", frame, local)            # neighbours in local frames
    x, y, z = q[..., 0], q[..., 1], q[..., 2]
    design = np.stack([x * x, y * y, x * y, x, y, np.ones_like(x)], axis=-1)   # (n, k, 6)
    ata = np.einsum("nki,nkj->nij", design, design) + np.eye(6) * 1e-9
    atb = np.einsum("nki,nk->ni", design, z)
    coef = np.linalg.solve(ata, atb[..., None])[..., 0]
    local_normal = np.stack([-coef[:, 3], -coef[:, 4], np.ones(len(pts))], axis=1)
    normal = np.einsum("nji,nj->ni", frame, local_normal)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    towards = (view_points - pts) if view_points is not None else (pts - pts.mean(axis=0))
    flip = np.einsum("ni,ni->n", normal, towards) < 0
    normal[flip] = -normal[flip]
    return normal


def tetra_volumes(vertices: np.ndarray) -> np.ndarray:
    """Unsigned volumes (m,) of tetrahedra ``vertices`` (m, 4, 3), eq. (13)."""
    a = vertices[:, 1] - vertices[:, 0]
    b = vertices[:, 2] - vertices[:, 0]
    c = vertices[:, 3] - vertices[:, 0]
    return np.abs(np.einsum("ni,ni->n", a, np.cross(b, c))) / 6.0


def circumcentres(vertices: np.ndarray) -> np.ndarray:
    """Circumsphere centres (m, 3) of tetrahedra (m, 4, 3) (closed form; NaN where flat):
    ``p0 + (|a|²·b×c + |b|²·c×a + |c|²·a×b) / (2·a·(b×c))`` with a, b, c the edges
    from p0."""
    a = vertices[:, 1] - vertices[:, 0]
    b = vertices[:, 2] - vertices[:, 0]
    c = vertices[:, 3] - vertices[:, 0]
    bxc, cxa, axb = np.cross(b, c), np.cross(c, a), np.cross(a, b)
    det = 2.0 * np.einsum("ij,ij->i", a, bxc)
    num = (np.einsum("ij,ij->i", a, a)[:, None] * bxc + np.einsum("ij,ij->i", b, b)[:, None] * cxa
           + np.einsum("ij,ij->i", c, c)[:, None] * axb)
    with np.errstate(divide="ignore", invalid="ignore"):
        centre = vertices[:, 0] + num / det[:, None]
    centre[np.abs(det) < 1e-12] = np.nan
    return centre


@dataclass(frozen=True)
class DelaunayVolume:
    volume: float          # mm³ after removing peripheral tetrahedra
    hull_volume: float     # mm³ of every tetrahedron (plain Delaunay = convex hull)
    tetrahedra: int
    removed: int


def delaunay_volume(points: np.ndarray, normals: np.ndarray, seed: int = 0) -> DelaunayVolume:
    """The seed's volume: Delaunay tetrahedra of a closed cloud, peripheral ones removed.

    A tetrahedron is peripheral when the outward normals of its vertices point into
    its circumsphere (``n_i · (c − p_i) > 0``, the normal ray meets the sphere beyond
    the vertex) for at least two of its four vertices: it spans a concavity outside
    the surface. Volume = Σ eq. (13). ``points``/``normals`` (n, 3).

    Speed: qhull on exactly coplanar samples (the faces of a box) spends seconds
    resolving degeneracies; points are centred and joggled by 1e-6 of the extent
    (``QJ``-like, far below the measurement noise) so it runs in O(n log n).
    """
    pts = np.asarray(points, dtype=np.float64)
    centre = column_mean(pts)
    scale = float((column_max(pts) - column_min(pts)).max()) or 1.0
    rng = np.random.default_rng(seed)
    work = (pts - centre) + rng.uniform(-1e-6, 1e-6, pts.shape) * scale
    try:
        tri = Delaunay(work, qhull_options="Qbb Qc Qz Q12")
    except QhullError:
        return DelaunayVolume(0.0, 0.0, 0, 0)
    simplices = tri.simplices
    verts = work[simplices]
    vols = tetra_volumes(verts)
    centres = circumcentres(verts)
    towards = centres[:, None, :] - verts                  # (m, 4, 3)
    votes = (np.einsum("mki,mki->mk", normals[simplices], towards) > 0).sum(axis=1)
    peripheral = (votes >= 2) | ~np.isfinite(centres[:, 0])
    return DelaunayVolume(float(vols[~peripheral].sum()), float(vols.sum()), len(simplices),
                          int(peripheral.sum()))


def flank_correction(field: HeightField, box, circles, resting: np.ndarray,
                     max_reach: float = 12.0, samples: int = 64,
                     side_reach: np.ndarray | None = None) -> float:
    """Volume a top view misses or overcounts beside rounded flanks, mm³ (signed).

    A height field fills every column down to the belt, but under a rounded flank
    whose widest point stands above the belt (a lying bottle) the column is hollow
    below the flank's lower arc, and beyond the footprint the flank is not seen at
    all. Per :class:`~packscan.measure.flanks.FlankCircle` (side frame: t mm out of the
    box side, z up):

    - along a side where the circles rest on the belt (``resting`` (4,) bool, from
      :func:`~packscan.measure.flanks.resting_sides`) the circle is taken through its
      fitted top and tangent to the belt (the top is measured, the lower arc is not),
      and the cells beyond its centre lose the part below its lower arc,
      ``max(0, zc − √(r² − (t − tc)²))``;
    - the band from the footprint's own edge (its cells' area over the flank's length)
      to the vertical tangent gains the circle's chord above the belt (down to the belt
      for a circle that does not rest on it), times the flank's length; at most
      ``max_reach`` mm out of the side, and at most ``side_reach`` (4,) mm where the
      flanks were found to end (the belt seen beside them).

    ``box`` is the upright box the circles were fitted against.
    """
    if not circles:
        return 0.0
    local, height, weight = _footprint_cells(field, box)
    if len(height) == 0:
        return 0.0
    cell_area = field.cell ** 2
    total = 0.0
    for c in circles:
        t, along = side_frame(local, box, c.side)
        # hollow below only if the flank rests on the belt (a lying bottle); a circle
        # high above it is a shoulder over a wall the top view cannot see, and one
        # running on below it a pouch's flank meeting the belt: their columns stay solid
        on_belt = bool(resting[c.side])   # every segment of a resting side (its odd fits too)
        zc, r = c.zc, c.r
        if on_belt:   # on the belt, through the fitted top: the top is measured, the lower arc is not
            zc = r = (c.zc + c.r) / 2.0
        span = c.along[1] - c.along[0]
        sel = (along >= c.along[0]) & (along < c.along[1]) & (t >= c.tc)
        start = c.t_last
        if sel.any() and span > 0:
            # the footprint's own edge (outline cells by their coverage): the band beyond it is the circle's
            start = c.tc + float(weight[sel].sum()) * cell_area / span
            if on_belt:
                low = zc - np.sqrt(np.maximum(r ** 2 - (t[sel] - c.tc) ** 2, 0.0))
                total -= float((np.clip(low, 0.0, height[sel]) * weight[sel]).sum() * cell_area)
        far = min(c.tc + r, max_reach, np.inf if side_reach is None else float(side_reach[c.side]))
        if far > start:
            ts = np.linspace(start, far, samples)
            root = np.sqrt(np.maximum(r ** 2 - (ts - c.tc) ** 2, 0.0))
            chord = np.maximum(zc + root, 0.0) - (np.maximum(zc - root, 0.0) if on_belt else 0.0)
            total += float(np.trapezoid(chord, ts)) * span
    return total


def silhouette_correction(field: HeightField, box, flanks, inset_cells: float = 2.0) -> float:
    """Volume a top view misses beyond flanks seen down to a silhouette, mm³ (signed).

    Per :class:`~packscan.measure.flanks.SilhouetteFlank` of ``box`` (the upright box
    they were found against), the footprint from ``inset_cells`` cells inside its
    outermost sample outwards (there every cell is whole and measured) is replaced by
    the flank's profile out to its seam. Beyond the samples the footprint holds only
    the mixed outline cells and the hidden cells it joined (those between a far
    flank's silhouette and its convex hull, at a height from around them): counted
    again on top, the profile's volume counted that band twice.
    """
    if not flanks:
        return 0.0
    local, height, weight = _footprint_cells(field, box)
    volume = height * weight * np.float32(field.cell ** 2)
    inset = inset_cells * field.cell
    total = 0.0
    for side in {f.side for f in flanks}:
        of_side = [f for f in flanks if f.side == side]
        t, along = side_frame(local, box, side)
        near = t > min(f.last for f in of_side) - inset       # the cells by this side only
        t, along, v = t[near], along[near], volume[near]
        for f in of_side:
            sel = (along >= f.along[0]) & (along < f.along[1]) & (t > f.last - inset)
            total += f.section(-inset) * (f.along[1] - f.along[0]) - float(v[sel].sum())
    return total


def _footprint_cells(field: HeightField, box) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The footprint's cells: centres in ``box``'s frame (n, 2) mm, heights (n,) mm and
    coverage weights (n,)."""
    inside = field.footprint
    return box.local(field.footprint_centres()), field.height[inside], field.cell_weights()[inside]


def glare_volume(field: HeightField, glare: np.ndarray, belt_xy: np.ndarray) -> float:
    """Volume under saturated pixels beside the footprint, mm³ (signed).

    A bright surface close to the projector saturates the camera: there it decodes
    to nothing. On a top's rim the footprint stops short (a tall narrow box's volume
    came out 18 % short); on a bottle's neck top the footprint closes over it but fills
    it from the shoulder around (4 % short). ``glare`` (g, 3) mm, where the surface
    would go on under the glare (:func:`~packscan.measure.glare.glare_continuation`),
    except where the belt was seen (``belt_xy`` (k, 2) mm): its cells outside the
    footprint join it, the footprint's cells without samples take its height, and the
    footprint's outline cells it closes in count whole; joined cells on the new
    outline count half (covered half, on average): the volume is that of the joined
    field less the field's. The footprint itself, and the box, stay as the samples have
    them (joined into the footprint, the glare moved the outline's growth: a narrow
    box came out 1.2 and 1.5 mm large).
    """
    if len(glare) == 0 or not field.footprint.any():
        return 0.0
    xy = glare[:, :2].astype(np.float64)
    # a grid that holds the glare too: the footprint's, padded where the glare runs beyond
    lo = np.floor((column_min(xy) - field.origin) / field.cell).astype(int) - 1
    hi = np.floor((column_max(xy) - field.origin) / field.cell).astype(int) + 2
    ny, nx = field.footprint.shape
    before = np.maximum(0, -lo)                              # (x, y) cells added before
    after = np.maximum(0, hi - np.array([nx, ny]))
    pad = ((before[1], after[1]), (before[0], after[0]))
    footprint = np.pad(field.footprint, pad)
    height = np.pad(field.height, pad)
    coverage = None if field.coverage is None else np.pad(field.coverage, pad)
    measured = footprint if coverage is None else coverage > 0
    origin = field.origin - before * field.cell
    shape = footprint.shape
    flat = flat_cells(xy, origin, field.cell, shape)
    level = np.full(shape[0] * shape[1], -np.inf)
    np.maximum.at(level, flat[flat >= 0], glare[flat >= 0, 2].astype(np.float64))
    level = level.reshape(shape)
    under = np.isfinite(level) & ~occupied_cells(belt_xy, origin, field.cell, shape) & ~measured
    union = cv2.morphologyEx((footprint | under).astype(np.uint8), cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    joined = fill_holes(union) & ~footprint
    refill = under & footprint               # filled from around, seen under the glare
    if not joined.any() and not refill.any():
        return 0.0
    # the glare's own height where it has one, else the nearest such cell or sample's
    surface = np.where(under, level, height).astype(np.float32)
    ry, rx = nearest_set_cell(measured | under)
    surface[joined] = surface[ry[joined], rx[joined]]
    if coverage is not None:
        coverage = np.where(joined, np.float32(0.5 * field.cell ** 2), coverage)
    grown = HeightField(surface, footprint | joined, field.cell, origin, coverage)
    return heightfield_volume(grown) - heightfield_volume(field)
