"""Today's accuracy targets on fixed scenes, as checks shared by the accuracy tests
(one imaging model in ``test_measure_sim``, several in ``test_measure_imaging``)."""
from __future__ import annotations

import pytest


def assert_sides_within(box: dict, truth_box: dict, limit_mm: float) -> None:
    for key in ("length", "width", "height"):
        assert abs(box[key] - truth_box[key]) <= limit_mm, (key, box[key], truth_box[key])


def check_box(m, truth: dict, box: dict) -> None:
    """A box: sides within 1 mm and within U95 (+ 0.1), box and object volume within
    1 %, yaw within 0.5°, every point within 1 mm of the box (99.9 % within 0.5)."""
    assert_sides_within(box, truth["box"], 1.0)
    for key in ("length", "width", "height"):   # the expanded uncertainty covers the error
        assert abs(box[key] - truth["box"][key]) <= m.uncertainty.to_json()[key] + 0.1, key
    assert box["volume"] == pytest.approx(truth["box"]["volume"], rel=0.01)
    assert m.volume == pytest.approx(truth["volume"], rel=0.01)
    yaw_error = (box["yaw_deg"] - truth["box"]["yaw_deg"] + 45.0) % 90.0 - 45.0
    assert abs(yaw_error) < 0.5
    assert m.box.contains(m.points, tolerance=0.5).mean() > 0.999
    assert m.box.contains(m.points, tolerance=1.0).all()


def check_upright_cylinder(m, truth: dict, box: dict) -> None:
    """An upright cylinder: volume within 1 %, sides within 0.3 mm, box volume 1 %."""
    assert m.volume == pytest.approx(truth["volume"], rel=0.01)
    assert_sides_within(box, truth["box"], 0.3)
    assert box["volume"] == pytest.approx(truth["box"]["volume"], rel=0.01)


def check_handle_box(m, truth: dict, box: dict) -> None:
    """A handle box: height (the handle's top) within 1 mm, the handle inside the
    cuboid, object volume within 1 %."""
    assert abs(box["height"] - truth["box"]["height"]) <= 1.0  # the handle's top, not the lid
    assert m.box.contains(m.points, tolerance=0.5).mean() > 0.999
    assert m.box.contains(m.points, tolerance=1.0).all()
    handle = m.points[m.points[:, 2] > truth["dims"]["height"] + 5]
    assert len(handle) > 500 and m.box.contains(handle, tolerance=0.5).all()
    assert m.volume == pytest.approx(truth["volume"], rel=0.01)
