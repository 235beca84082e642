"""Thresholds and switches of the measurement pipeline (one frozen dataclass)."""
from __future__ import annotations

from dataclasses import dataclass

from ..errors import PackscanError


@dataclass(frozen=True)
class MeasureOptions:
    """Every tunable of :func:`packscan.measure.measure_capture`.

    Grey levels are for 8-bit images; 16-bit images scale them by 257.
    Lengths in mm, angles in radians.
    """

    # --- decode
    min_modulation: float = 8.0
    """Fringe amplitude B of every phase set used, grey levels, below which a pixel is
    invalid (dark surfaces, cast shadows)."""
    min_contrast: float = 16.0
    """white − black, grey levels, below which a pixel is a shadow (when both flats
    were projected)."""
    saturation_margin: float = 0.0
    """A pixel is saturated when any image of a phase set reaches ``max − margin``."""
    max_glare_reach: float = 1.0
    """mm: saturated pixels bordering the object (a bright top close to the projector)
    may hide more of it; where that surface, continued under the glare, would reach
    this far beyond the box (and no camera saw belt there) the capture is refused
    rather than measured short (a large value disables the check)."""
    mixed_pixel_ratio: float = 0.6
    """A pixel whose finest-set modulation, relative to a coarse reference (coarsest set,
    else white − black), is below this fraction of the image's median straddles a depth
    edge and is invalid (0 disables)."""
    max_unwrap_residual: float = 0.25
    """Largest allowed disagreement, in fringes, between a phase and the coarser
    estimate it is unwrapped with; beyond it the pixel is invalid."""

    # --- points
    height_model: str = "triangulation"
    """``triangulation`` (calibrated camera ray × projector plane) or
    ``reference_plane`` (the seed's eq. (3), needs a belt)."""
    projector_iterations: int = 2
    """Fixed-point iterations that honour the projector's lens distortion."""
    roi_step: int = 8
    """Sub-sampling of the preview decode that finds the object's image region
    (1 disables the preview and decodes every pixel)."""
    roi_margin_px: int = 12
    """Margin added around the object's image region, camera px."""
    largest_region_only: bool = True
    """Without a belt, keep only the largest connected image region (drops a lit
    background seen through a gap); False keeps every valid point."""

    # --- object
    belt_threshold: float = 3.0
    """Points at least this far above the belt (z, mm) belong to objects."""
    belt_seen: float = 1.0
    """Points within this of the belt (|z|, mm) are belt seen, which bounds an object
    beside it; those between it and ``belt_threshold`` are neither (a pouch's seam
    rises that high in its last 0.6 mm, which the belt must not claim)."""
    footprint_cell: float = 2.0
    """Cell of the footprint grid used to find the largest connected object, mm."""
    outlier_jump: float = 3.0
    """Two neighbouring pixels whose depths differ by more than this (mm) are not
    neighbours on the surface."""
    outlier_min_neighbours: int = 3
    """Points with fewer surface neighbours among their 8 pixel neighbours are removed
    (isolated points; a thin handle keeps its neighbours along it)."""
    icp: bool = False
    """Refine the pose of every further camera's cloud against the first (Open3D ICP)."""
    icp_max_distance: float = 3.0

    # --- box and volume
    outline_growth_px: float = 0.5
    """The outermost valid pixels lie inside the true outline: by half a pixel on
    average (pixel centres sample it), and pixels straddling a depth edge are rejected
    as mixed. The footprint is grown by this many pixel footprints per side."""
    volume_method: str = "auto"
    """``heightfield`` (top views over a belt), ``delaunay`` (closed clouds, the seed's
    method) or ``auto`` (height field with a belt, Delaunay without)."""
    flank_volume: bool = True
    """Height-field volumes take out the hollow under a rounded flank whose widest point
    stands above the belt and add its unseen outer band (circle fits of the profile)."""
    heightfield_cell: float = 1.0
    """Cell of the height-field volume grid, mm (enlarged for big objects so the grid
    stays under about a million cells)."""
    delaunay_max_points: int = 20000
    """Closed clouds are thinned to about this many points before tetrahedralisation."""
    normal_neighbours: int = 12
    """k of the local quadric fit, eq. (10)-(12)."""

    # --- uncertainty (k = 2 expanded)
    coverage_factor: float = 2.0
    calibration_relative: float = 2.0e-4
    """Relative standard uncertainty of lengths from the calibration (scale)."""
    calibration_mm: float = 0.05
    """Standard uncertainty of a point from the calibration, mm (offset part)."""

    @classmethod
    def from_table(cls, table: dict) -> "MeasureOptions":
        """The options of a config's ``[measure.options]`` table (validated by the
        config schema: its keys are this class's fields)."""
        return cls(**table)


CHOICES = {"height_model": ("triangulation", "reference_plane"),
           "volume_method": ("auto", "heightfield", "delaunay")}


def check_options(options: MeasureOptions) -> None:
    """Raise a one-line :class:`~packscan.errors.PackscanError` for an option value
    outside its choices or a non-positive size."""
    for key, allowed in CHOICES.items():
        value = getattr(options, key)
        if value not in allowed:
            raise PackscanError(f"measure options: {key}: {value!r} is not one of {', '.join(allowed)}")
    for key in ("footprint_cell", "heightfield_cell", "outlier_jump", "belt_threshold", "belt_seen"):
        if not getattr(options, key) > 0:
            raise PackscanError(f"measure options: {key}: must be > 0, got {getattr(options, key)!r}")
