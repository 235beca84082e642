"""The object among the points: above the belt, the largest connected part."""
from __future__ import annotations

import cv2
import numpy as np

from .geometry import column_min, small_matmul


def grid_cells(xy: np.ndarray, origin: np.ndarray, cell: float) -> np.ndarray:
    """Column and row (n, 2) int64 of the ``cell``-mm square of a grid with corner
    ``origin`` (2,) mm that holds each point ``xy`` (n, ≥2) mm, in one OpenCV pass
    (numpy 2.4 broadcasts the offset over a narrow array some 30 times slower)."""
    scaled = small_matmul(np.ascontiguousarray(xy[:, :2]), np.eye(2) / cell, subtract=origin)
    return np.floor(scaled).astype(np.int64)


def flat_cells(xy: np.ndarray, origin: np.ndarray, cell: float, shape: tuple[int, int]) -> np.ndarray:
    """Flat index (n,) int64 into a grid of ``shape`` (ny, nx) (see :func:`grid_cells`)
    of each point's cell; −1 for points off the grid."""
    ij = grid_cells(xy, origin, cell)
    ny, nx = shape
    on = (ij[:, 0] >= 0) & (ij[:, 0] < nx) & (ij[:, 1] >= 0) & (ij[:, 1] < ny)
    return np.where(on, ij[:, 1] * nx + ij[:, 0], -1)


def interior(mask: np.ndarray, size: int = 3) -> np.ndarray:
    """Cells (h, w) bool of ``mask`` whose ``size`` x ``size`` neighbourhood lies in it
    (beyond the grid counts as outside): ``mask`` less its outline."""
    return cv2.erode(mask.astype(np.uint8), np.ones((size, size), np.uint8),
                     borderType=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)


def footprint_indices(xy: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray, tuple[int, int], np.ndarray]:
    """Grid cells of belt-plane points.

    ``xy`` (n, 2) mm; ``cell`` mm. Returns ``(ix, iy, (nx, ny), origin)``: int32 column
    and row of every point, the grid size, and the grid origin (2,) mm (the corner of
    cell (0, 0)).
    """
    origin = column_min(xy) - cell
    idx = grid_cells(xy, origin, cell)
    nx, ny = int(idx[:, 0].max()) + 2, int(idx[:, 1].max()) + 2
    return idx[:, 0], idx[:, 1], (nx, ny), origin


def largest_object(points: np.ndarray, cell: float = 2.0) -> np.ndarray:
    """Mask (n,) bool of the points of the largest object standing on the belt.

    ``points`` (n, 3) mm, all above the belt. Objects are the 8-connected regions of
    the occupied ``cell``-mm footprint grid, closed by one cell so that a handle or a
    sparse edge stays attached; the largest holds the most points.
    """
    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    ix, iy, (nx, ny), _ = footprint_indices(points[:, :2], cell)
    occupied = np.zeros((ny, nx), dtype=np.uint8)
    occupied[iy, ix] = 1
    occupied = cv2.dilate(occupied, np.ones((3, 3), np.uint8))
    n, labels = cv2.connectedComponents(occupied, connectivity=8)
    if n <= 2:
        return np.ones(len(points), dtype=bool)
    label_of_point = labels[iy, ix]
    counts = np.bincount(label_of_point.ravel(), minlength=n)
    counts[0] = 0
    return label_of_point == int(np.argmax(counts))


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """``mask`` (H, W) with every region it encloses filled (bool)."""
    padded = np.pad(mask, 1).astype(np.uint8)
    cv2.floodFill(padded, None, (0, 0), 2)
    return (padded != 2)[1:-1, 1:-1]


def occupied_cells(xy: np.ndarray, origin: np.ndarray, cell: float, shape: tuple[int, int]) -> np.ndarray:
    """Cells (ny, nx) bool of a grid (corner ``origin`` (2,) mm, ``cell`` mm, ``shape``
    (ny, nx)) that hold any of the points ``xy`` (n, 2) mm; points off the grid ignored."""
    flat = flat_cells(xy, origin, cell, shape)
    out = np.zeros(shape[0] * shape[1], bool)
    out[flat[flat >= 0]] = True
    return out.reshape(shape)


def nearest_set_cell(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row and column (each int (h, w)) of the nearest set cell of ``mask`` (bool
    (h, w), at least one set) to every cell, Euclidean (OpenCV's 5x5 distance
    transform with one label per set cell; ties are broken either way). A tenth of
    the time scipy's exact ``distance_transform_edt(..., return_indices=True)`` takes.
    """
    _, labels = cv2.distanceTransformWithLabels((~mask).astype(np.uint8), cv2.DIST_L2, 5,
                                                labelType=cv2.DIST_LABEL_PIXEL)
    ys, xs = np.nonzero(mask)           # labels number the set cells in raster order
    return ys[labels - 1], xs[labels - 1]
