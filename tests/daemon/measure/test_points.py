"""Per-pixel and per-cell helpers of the point and volume stages."""
from __future__ import annotations

import numpy as np
import pytest

from packscan.measure.points import consistent_neighbours
from packscan.measure.segment import nearest_set_cell


def _plain_count(depth: np.ndarray, jump: float) -> np.ndarray:
    h, w = depth.shape
    pad = np.full((h + 2, w + 2), np.nan, np.float32)
    pad[1:-1, 1:-1] = depth
    count = np.zeros((h, w), np.uint8)
    for dy in range(3):
        for dx in range(3):
            if (dy, dx) != (1, 1):
                count += np.abs(pad[dy:dy + h, dx:dx + w] - depth) <= jump
    return count


@pytest.mark.parametrize("shape", [(40, 31), (1, 9), (9, 1), (1, 1), (2, 2)])
def test_consistent_neighbours_counts_each_of_the_8_neighbours_within_the_jump(shape):
    rng = np.random.default_rng(3)
    depth = rng.normal(500.0, 2.0, shape).astype(np.float32)
    depth[rng.random(shape) < 0.2] = np.nan     # invalid pixels are nobody's neighbour
    assert np.array_equal(consistent_neighbours(depth, 3.0), _plain_count(depth, 3.0))


def test_an_isolated_pixel_has_no_consistent_neighbour():
    depth = np.full((5, 5), 500.0, np.float32)
    depth[2, 2] = 540.0
    count = consistent_neighbours(depth, 3.0)
    assert count[2, 2] == 0 and count[0, 0] == 3 and count[1, 1] == 7


def test_nearest_set_cell_is_as_near_as_the_exact_transform():
    from scipy.ndimage import distance_transform_edt

    rng = np.random.default_rng(5)
    mask = rng.random((60, 80)) < 0.6
    mask[20:45, 10:40] = False                  # a hole several cells across
    ry, rx = nearest_set_cell(mask)
    assert mask[ry, rx].all()
    rows, cols = np.indices(mask.shape)
    exact = distance_transform_edt(~mask)
    assert np.allclose(np.hypot(ry - rows, rx - cols), exact, atol=1e-9)
