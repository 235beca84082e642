"""Simulator and decoder agree: a flat belt decodes to z = 0, a box top to its height.

Full-size (1280x800) renders of the default rig and sequence, decoded by the product's
decoder; errors are against the exact ray-cast surface of every pixel.
"""
import numpy as np
import pytest
from sim_heights import world_points

from packscan import sim
from packscan.capture.patterns import named_sequence


@pytest.fixture(scope="module")
def rig():
    return sim.default_rig()


def test_flat_belt_decodes_to_zero(rig):
    capture = sim.render_capture(sim.scene_by_name("belt"), rig, seed=11)
    z = world_points(capture)[..., 2]
    valid = np.isfinite(z)
    # the decoder keeps most of the lit belt (the projector lights ~80 % of the image)
    assert valid.mean() > 0.7
    err = np.abs(z[valid])
    assert np.median(err) < 0.05
    assert np.percentile(err, 99) < 0.3


def test_box_top_face_height(rig):
    scene = sim.scene_by_name("box")
    capture = sim.render_capture(scene, rig, seed=12)
    height = capture.truth["objects"][0]["height"]
    geometry = sim.SceneRenderer(scene, rig, 12).geometry(0)
    top = (geometry.object_index == 0) & (np.abs(geometry.points[..., 2] - height) < 1e-3)
    z = world_points(capture)[..., 2]
    measured = z[top & np.isfinite(z)]
    assert measured.size > 0.8 * top.sum() > 10000
    assert abs(np.median(measured) - height) < 0.3
    assert np.median(np.abs(measured - height)) < 0.3


@pytest.mark.parametrize("sequence", ["gray", "heterodyne"])
def test_other_sequences_decode_too(sequence):
    """The complementary Gray + phase and the heterodyne sequences on a half-size
    two-camera rig: both cameras recover a box top within 0.3 mm median."""
    rig2 = sim.default_rig(2).scaled_cameras(0.5)
    scene = sim.scene_by_name("inner_carton")
    patterns = named_sequence(sequence, rig2.projector.size)
    capture = sim.render_capture(scene, rig2, patterns, seed=13)
    renderer = sim.SceneRenderer(scene, rig2, 13)
    for ci in (0, 1):
        geometry = renderer.geometry(ci)
        top = (geometry.object_index == 0) & (np.abs(geometry.points[..., 2] - 40.0) < 1e-3)
        z = world_points(capture, ci)[..., 2]
        assert np.isfinite(z[top]).mean() > 0.8
        assert abs(np.nanmedian(z[top]) - 40.0) < 0.3
        belt = (geometry.object_index == -1) & np.isfinite(z)
        assert np.median(np.abs(z[belt])) < 0.1
