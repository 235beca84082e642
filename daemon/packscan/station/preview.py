"""What a part's pictures are drawn from, made beside its measurement: a top-view height
raster of the object's points and a thinned cloud for a 3D view.

Computed in the measurement worker (numpy on whole arrays, about a millisecond), so
only these few kilobytes travel back, never the full cloud; the pictures themselves are
drawn by the web interface in its own process. Off unless the web interface is on.
"""
from __future__ import annotations

import numpy as np

#: the raster's largest side, cells; and the thinned cloud's largest point count
MAX_CELLS = 256
MAX_CLOUD = 8000
MARGIN_MM = 10.0


def part_preview(points: np.ndarray, box: dict, cell_mm: float = 2.0) -> dict:
    """``points`` (n, 3) float world mm of the object; ``box`` the measurement's box
    (``center``, ``length``, ``width``, ``yaw_deg``). Returns

    - ``height`` float16 (ny, nx) mm: the highest point per cell, NaN where none;
    - ``origin`` (x0, y0) mm of cell (0, 0)'s corner, ``cell`` mm (grown so that the
      raster keeps to :data:`MAX_CELLS` a side);
    - ``cloud`` float16 (m, 3) mm: at most :data:`MAX_CLOUD` of the points, evenly thinned,
      relative to ``box['center']``.
    """
    points = np.asarray(points, dtype=np.float32)
    if points.ndim != 2 or points.shape[1] != 3 or not len(points):
        return {"height": np.full((1, 1), np.nan, np.float16), "origin": (0.0, 0.0), "cell": cell_mm,
                "cloud": np.zeros((0, 3), np.float16)}
    half = 0.5 * float(np.hypot(box.get("length", 0.0), box.get("width", 0.0))) + MARGIN_MM
    centre = np.asarray(box.get("center", points.mean(axis=0))[:3], dtype=np.float32)
    lo = np.minimum(points[:, :2].min(axis=0), centre[:2] - half)
    hi = np.maximum(points[:, :2].max(axis=0), centre[:2] + half)
    cell = max(cell_mm, float((hi - lo).max()) / MAX_CELLS)
    shape = np.minimum(np.ceil((hi - lo) / cell).astype(int) + 1, MAX_CELLS + 1)
    ix = np.clip(((points[:, 0] - lo[0]) / cell).astype(np.int64), 0, shape[0] - 1)
    iy = np.clip(((points[:, 1] - lo[1]) / cell).astype(np.int64), 0, shape[1] - 1)
    flat = np.full(int(shape[0] * shape[1]), np.nan, np.float32)
    key = iy * shape[0] + ix
    order = np.lexsort((points[:, 2], key))  # by cell, then height: each cell's last is its top
    key, top = key[order], points[order, 2]
    last = np.r_[key[1:] != key[:-1], True]
    flat[key[last]] = top[last]
    height = flat.reshape(shape[1], shape[0])
    step = max(1, len(points) // MAX_CLOUD)
    cloud = (points[::step] - centre).astype(np.float16)
    return {"height": height.astype(np.float16), "origin": (float(lo[0]), float(lo[1])),
            "cell": cell, "cloud": cloud}
