"""Per-pixel and per-cell helpers of the point and volume stages."""
from __future__ import annotations

import numpy as np
import pytest

from packscan.measure.geometry import small_matmul, translate
from packscan.measure.points import consistent_neighbours
from packscan.measure.segment import flat_cells, grid_cells, interior, nearest_set_cell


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


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("k, m", [(2, 2), (2, 3), (3, 3), (3, 1), (5, 3)])
def test_small_matmul_folds_the_offsets_into_one_pass(dtype, k, m):
    rng = np.random.default_rng(k * 10 + m)
    a = rng.normal(100.0, 50.0, (1000, k)).astype(dtype)
    b, c, d = rng.normal(size=(k, m)), rng.normal(size=k) * 100, rng.normal(size=m) * 10
    tol = 1e-3 if dtype == np.float32 else 1e-9
    out = small_matmul(a, b, subtract=c, add=d)
    assert out.dtype == dtype and out.shape == (1000, m)
    assert np.allclose(out, (a.astype(np.float64) - c) @ b + d, rtol=tol, atol=tol * 100)
    assert np.allclose(small_matmul(a, b), a.astype(np.float64) @ b, rtol=tol, atol=tol * 100)
    assert np.allclose(small_matmul(a, b[:, 0], add=d[:1]), a.astype(np.float64) @ b[:, 0] + d[0],
                       rtol=tol, atol=tol * 100)


@pytest.mark.parametrize("k", [1, 2, 3, 4, 5])
def test_translate_adds_the_row_to_every_point(k):
    a = np.random.default_rng(k).normal(size=(500, k)).astype(np.float32)
    v = np.arange(1.0, k + 1.0)
    out = translate(a, v)
    assert out.shape == a.shape and out.dtype == a.dtype
    assert np.allclose(out, a + v.astype(np.float32))


def test_grid_cells_floor_from_the_corner_and_flat_cells_mark_points_off_the_grid():
    xy = np.array([[10.0, 20.0], [10.99, 21.5], [9.99, 20.0], [14.5, 23.9], [16.2, 20.0]], np.float32)
    origin = np.array([10.0, 20.0])
    assert grid_cells(xy, origin, 1.0).tolist() == [[0, 0], [0, 1], [-1, 0], [4, 3], [6, 0]]
    # a grid of 4 rows by 5 columns: the third point is left of it, the last beyond it
    assert flat_cells(xy, origin, 1.0, (4, 5)).tolist() == [0, 5, -1, 19, -1]


def test_interior_is_the_mask_less_its_outline():
    mask = np.zeros((6, 7), bool)
    mask[1:5, 1:6] = True
    inner = interior(mask)
    assert inner.sum() == 2 * 3 and inner[2:4, 2:5].all()
    assert not interior(np.ones((3, 3), bool), 3)[0].any()   # beyond the grid is outside
