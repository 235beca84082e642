"""Cuboids and volumes of point clouds (no belt: closed clouds, the seed's methods)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from packscan.measure.box import Box, min_area_rectangle, min_volume_box, outline_disc, pca_box
from packscan.measure.flanks import (
    FlankCircle,
    SilhouetteFlank,
    belt_bounded_reach,
    curved_side_extents,
    flank_circles,
    lying_cylinder_circles,
    resting_sides,
    silhouette_reach,
)
from packscan.measure.volume import (
    HeightField,
    delaunay_volume,
    gap_correction,
    glare_volume,
    height_field,
    heightfield_volume,
    quadric_normals,
    silhouette_correction,
    thin_points,
)

RNG = np.random.default_rng(7)


def box_surface(n, size, rng=RNG):
    L, W, H = size
    areas = np.array([L * W, L * W, L * H, L * H, W * H, W * H])
    face = rng.choice(6, n, p=areas / areas.sum())
    p = rng.random((n, 3)) * size
    for f, (axis, value) in enumerate([(2, 0), (2, H), (1, 0), (1, W), (0, 0), (0, L)]):
        p[face == f, axis] = value
    return p - np.asarray(size) / 2


def cylinder_surface(n, radius, height, rng=RNG):
    side = 2 * np.pi * radius * height
    cap = np.pi * radius ** 2
    kind = rng.choice(3, n, p=np.array([side, cap, cap]) / (side + 2 * cap))
    theta = rng.random(n) * 2 * np.pi
    r = np.where(kind == 0, radius, radius * np.sqrt(rng.random(n)))
    z = np.where(kind == 0, rng.random(n) * height, np.where(kind == 1, 0.0, height))
    return np.stack([r * np.cos(theta), r * np.sin(theta), z - height / 2], axis=1)


def l_shape_surface(n, rng=RNG):
    """Surface of an L-shaped prism (two 100x40x50 bars): concave, volume 360000 mm³."""
    a = box_surface(n // 2, (100.0, 40.0, 50.0), rng) + [0, 0, 0]
    b = box_surface(n // 2, (40.0, 100.0, 50.0), rng) + [-30, 30, 0]
    inside_b = (np.abs(a[:, 0] + 30) < 20 - 1e-9) & (np.abs(a[:, 1] - 30) < 50 - 1e-9)
    inside_a = (np.abs(b[:, 0]) < 50 - 1e-9) & (np.abs(b[:, 1]) < 20 - 1e-9)
    return np.concatenate([a[~inside_b], b[~inside_a]])


def test_min_area_rectangle_of_a_rotated_rectangle():
    pts = RNG.random((5000, 2)) * [200, 120]
    yaw = np.radians(33)
    R = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    centre, length, width, d = min_area_rectangle(pts @ R.T)
    assert length == pytest.approx(200, abs=0.5) and width == pytest.approx(120, abs=0.5)
    assert abs(abs(d @ R[:, 0]) - 1) < 1e-3


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_min_volume_box_of_a_rotated_box(seed):
    size = np.array([180.0, 90.0, 40.0])
    pts = box_surface(20000, size) @ Rotation.random(random_state=seed).as_matrix().T + [5, -7, 300]
    box = min_volume_box(pts)
    assert [box.length, box.width, box.height] == pytest.approx(size, abs=0.5)
    assert box.contains(pts, 1e-6).all()
    assert np.allclose(box.center, [5, -7, 300], atol=0.5)


def test_pca_box_follows_the_seed_and_is_not_minimal_for_a_cube_like_cloud():
    pts = box_surface(20000, np.array([100.0, 99.0, 98.0]))
    pts = pts @ Rotation.from_euler("z", 30, degrees=True).as_matrix().T
    pca, minimal = pca_box(pts), min_volume_box(pts)
    assert pca.contains(pts, 1e-3).all()  # float32 extents
    assert pca.volume >= minimal.volume * 0.999


def test_delaunay_volume_of_coplanar_box_faces_is_exact():
    """Exactly coplanar samples (qhull took 18 s on 20k of them before they were
    joggled; its time against point count is in ``make bench measure``)."""
    pts = np.round(box_surface(20000, np.array([200.0, 120.0, 80.0])), 1)
    normals = quadric_normals(pts, 12)
    result = delaunay_volume(pts, normals)
    assert result.volume == pytest.approx(200 * 120 * 80, rel=0.01)
    assert result.tetrahedra < 10 * len(pts)   # no flat slivers piling up on the faces


def test_delaunay_removes_peripheral_tetrahedra_of_a_concave_object():
    pts = l_shape_surface(30000)
    normals = quadric_normals(pts, 12)
    result = delaunay_volume(pts, normals)
    truth = 2 * 100 * 40 * 50 - 40 * 40 * 50
    assert result.hull_volume > truth * 1.2            # plain Delaunay fills the notch
    assert result.volume == pytest.approx(truth, rel=0.05)


def test_delaunay_volume_of_a_cylinder():
    pts = cylinder_surface(20000, 50.0, 120.0)
    result = delaunay_volume(pts, quadric_normals(pts, 12))
    assert result.volume == pytest.approx(np.pi * 50 ** 2 * 120, rel=0.02)


def test_quadric_normals_of_a_sphere_point_outward():
    v = RNG.standard_normal((4000, 3))
    pts = 80 * v / np.linalg.norm(v, axis=1, keepdims=True)
    n = quadric_normals(pts, 12)
    assert np.percentile(np.einsum("ij,ij->i", n, pts / 80), 1) > 0.99


def test_thinning_keeps_the_extent():
    pts = box_surface(50000, np.array([100.0, 50.0, 20.0]))
    idx = thin_points(pts, 5000)
    assert len(idx) <= 5000
    assert np.ptp(pts[idx], axis=0) == pytest.approx(np.ptp(pts, axis=0), abs=2.0)


def test_height_field_volume_of_a_sampled_box_top():
    xy = np.stack(np.meshgrid(np.arange(-100, 100, 0.5) + 0.25, np.arange(-60, 60, 0.5) + 0.25), -1).reshape(-1, 2)
    pts = np.c_[xy, np.full(len(xy), 80.0)].astype(np.float32)
    field = height_field(pts, 1.0, areas=np.full(len(pts), 0.25, np.float32))
    assert field.area() == pytest.approx(200 * 120, rel=0.002)
    assert heightfield_volume(field) == pytest.approx(200 * 120 * 80, rel=0.002)


def _ring(radius, start_deg, stop_deg, centre=(30.0, -20.0), n=400, noise=0.05, seed=0):
    a = np.radians(np.linspace(start_deg, stop_deg, n))
    r = radius + np.random.default_rng(seed).normal(0, noise, n)
    return np.stack([centre[0] + r * np.cos(a), centre[1] + r * np.sin(a)], axis=1)


def test_outline_disc_restores_a_rim_seen_in_part():
    # the far 70 degrees of the rim (behind a bottle's neck) hidden from a camera at -x
    seen = _ring(35.0, 35.0, 325.0)
    disc = outline_disc(seen, views=np.array([[-400.0, 0.0]]))
    assert disc is not None
    assert disc.radius == pytest.approx(35.0, abs=0.15)
    assert np.allclose(disc.center, [30.0, -20.0], atol=0.2)
    assert disc.arc_deg < 360.0                 # the far rim was not seen: no whole rim
    whole = outline_disc(_ring(35.0, 0.0, 360.0), views=np.array([[-400.0, 0.0]]))
    assert whole.arc_deg == 360.0               # its unbiased area may set the radius


@pytest.mark.parametrize("outline", [
    np.array([[0, 0], [200, 0], [200, 120], [0, 120]], float),        # a box
    np.concatenate([_ring(35.0, -90.0, 90.0, (50.0, 0.0)), _ring(35.0, 90.0, 270.0, (-50.0, 0.0))]),  # a stadium
    np.array([[np.cos(a) * 110, np.sin(a) * 75] for a in np.linspace(0, 2 * np.pi, 200)]),  # an oval pouch
])
def test_outline_disc_is_none_for_an_outline_that_is_not_round(outline):
    assert outline_disc(outline) is None


def _grid(x0, x1, y0, y1, pitch=0.5):
    xs, ys = np.meshgrid(np.arange(x0, x1, pitch), np.arange(y0, y1, pitch))
    return np.stack([xs.ravel(), ys.ravel()], axis=1)


def test_a_region_seen_as_neither_object_nor_belt_inside_the_hull_joins_the_footprint():
    # a 100 x 60 top at 50 mm; a 10 mm band across it unseen (a handle's shadow)
    top = _grid(0, 100, 0, 60)
    top = top[(top[:, 0] < 40) | (top[:, 0] >= 50)]
    points = np.column_stack([top, np.full(len(top), 50.0)]).astype(np.float32)
    around = _grid(-20, 120, -20, 80)
    belt = around[(around[:, 0] < -1) | (around[:, 0] > 101) | (around[:, 1] < -1) | (around[:, 1] > 61)]
    plain = height_field(points, 1.0)
    hidden = height_field(points, 1.0, belt_xy=belt.astype(np.float32))
    assert plain.area() == pytest.approx(90 * 60, rel=0.03)
    assert hidden.area() == pytest.approx(100 * 60, rel=0.03)
    assert heightfield_volume(hidden) == pytest.approx(100 * 60 * 50, rel=0.03)
    # the same gap with the belt seen in it: a notch of the object, not hidden
    seen = height_field(points, 1.0, belt_xy=np.concatenate([belt, _grid(40.5, 49.5, -20, 80)]).astype(np.float32))
    assert seen.area() == pytest.approx(90 * 60, rel=0.03)


def test_the_surface_under_glare_on_the_rim_of_a_top_joins_its_volume():
    """A bright top near the projector saturates along its rim: the strip decodes to
    nothing (a tall narrow box lost 18 % of its volume so); where the surface would go
    on under it, the glare counts — where the belt is seen, it does not."""
    top = _grid(0, 94, 0, 60)                       # a 100 x 60 top at 50 mm, its last 6 mm saturated
    points = np.column_stack([top, np.full(len(top), 50.0)]).astype(np.float32)
    around = _grid(-20, 120, -20, 80)
    belt = around[(around[:, 0] < -1) | (around[:, 0] > 101) | (around[:, 1] < -1) | (around[:, 1] > 61)]
    belt = belt.astype(np.float32)
    glare = _grid(94, 100, 0, 60)                   # beyond the samples' grid too
    glare = np.column_stack([glare, np.full(len(glare), 50.0)]).astype(np.float32)
    field = height_field(points, 1.0, areas=np.full(len(points), 0.25, np.float32), belt_xy=belt)
    assert heightfield_volume(field) == pytest.approx(94 * 60 * 50, rel=0.02)
    total = heightfield_volume(field) + glare_volume(field, glare, belt)
    assert total == pytest.approx(100 * 60 * 50, rel=0.01)
    # glare where a camera saw the belt: not the object's
    seen = np.concatenate([belt, glare[:, :2]])
    assert glare_volume(field, glare, seen) == pytest.approx(0.0, abs=0.005 * 100 * 60 * 50)


def test_glare_inside_a_closed_footprint_sets_the_height_of_its_unsampled_cells():
    """A bottle's neck top saturates: the footprint closes over it, but from the
    shoulder around it the fill came out 67 mm low (4 % of the bottle)."""
    height = np.full((60, 100), 50.0, np.float32)
    coverage = np.ones((60, 100), np.float32)
    height[20:40, 40:60], coverage[20:40, 40:60] = 30.0, 0.0   # unsampled, filled low
    field = HeightField(height, np.ones((60, 100), bool), 1.0, np.array([0.0, 0.0]), coverage)
    neck = _grid(40, 60, 20, 40)
    glare = np.column_stack([neck, np.full(len(neck), 80.0)]).astype(np.float32)
    assert glare_volume(field, glare, np.zeros((0, 2), np.float32)) == pytest.approx(20 * 20 * 50, rel=0.01)


def test_glare_takes_the_height_of_the_highest_surface_it_borders():
    from packscan.measure.glare import glare_continuation

    normalised = _overhead_view()
    obj = np.zeros((60, 80), bool)
    obj[10:50, 10:60] = True
    height = np.where(obj, np.float32(60.0), np.float32(np.nan))   # a shoulder at 60 mm
    height[20:28, 50:60] = 100.0                    # the neck's rim at 100 mm, along part of the glare
    glare = np.zeros_like(obj)
    glare[20:40, 60:66] = True
    xyz = glare_continuation(obj, glare, height, normalised, _Overhead())
    assert np.all(xyz[:, 2] == 100.0)


def test_a_handle_clear_of_the_lid_counts_its_own_thickness_not_the_gap_under_it():
    """The lid seen under a handle's bar (by an oblique camera): the columns there are
    the lid's and a round bar as thick as it is wide, not solid up to the bar."""
    lid = _grid(0, 100, 0, 60)
    bar = _grid(20, 80, 27, 33)                     # a bar 6 mm wide, 40 mm above the lid
    points = np.concatenate([np.column_stack([lid, np.full(len(lid), 50.0)]),
                             np.column_stack([bar, np.full(len(bar), 90.0)])]).astype(np.float32)
    field = height_field(points, 1.0, areas=np.full(len(points), 0.25, np.float32))
    assert heightfield_volume(field) == pytest.approx(100 * 60 * 50 + 60 * 6 * 40, rel=0.01)
    total = heightfield_volume(field) + gap_correction(field)
    assert total == pytest.approx(100 * 60 * 50 + 60 * np.pi / 4 * 6 ** 2, rel=0.005)
    # the same bar with nothing seen under it: solid, as far as anyone can tell
    solid = points[~((points[:, 2] == 50.0) & (np.abs(points[:, 1] - 30.0) < 3.0) & (points[:, 0] >= 20)
                     & (points[:, 0] < 80))]
    assert gap_correction(height_field(solid, 1.0, areas=np.full(len(solid), 0.25, np.float32))) == 0.0


class _Overhead:
    """A camera 1000 mm above the belt origin looking down (normalised = mm / 1000)."""
    R = np.diag([1.0, -1.0, -1.0])
    t = np.array([0.0, 0.0, 1000.0])

    def centre_world(self):
        return -self.R.T @ self.t


def _overhead_view(shape=(60, 80)):
    ys, xs = np.mgrid[0:shape[0], 0:shape[1]]
    # pixel (x, y) sees the belt point (x, -y) mm at z = 0; the 100 mm high top (x, -y)·0.9
    return np.stack([xs / 1000.0, ys / 1000.0], axis=-1).astype(np.float32)


def test_glare_inside_the_object_is_harmless_glare_at_its_edge_continues_its_surface():
    from packscan.measure.box import Box
    from packscan.measure.glare import glare_continuation, glare_reach_per_axis

    normalised = _overhead_view()
    obj = np.zeros((60, 80), bool)
    obj[10:50, 10:60] = True                        # a top 100 mm above the belt
    height = np.where(obj, np.float32(100.0), np.float32(np.nan))
    glint = np.zeros_like(obj)
    glint[25:30, 30:35] = True
    assert len(glare_continuation(obj & ~glint, glint, height, normalised, _Overhead())) == 0
    glare = np.zeros_like(obj)
    glare[10:50, 60:70] = True                      # the top runs on into the glare
    xyz = glare_continuation(obj, glare, height, normalised, _Overhead())
    assert len(xyz) == 400 and np.all(xyz[:, 2] == 100.0)
    xy = xyz[:, :2]
    # seen from 1000 mm, a pixel at the 100 mm top covers 0.9 mm: the glare reaches 0.9·69
    assert xy[:, 0].max() == pytest.approx(0.9 * 69, abs=0.01)
    box = Box(0.9 * 50, 0.9 * 40, 100.0, np.array([0.9 * 34.5, -0.9 * 29.5, 50.0]), np.eye(3))
    reach = glare_reach_per_axis(xy, box, np.zeros((0, 2), np.float32))
    assert reach.max() == pytest.approx(0.9 * 10, abs=0.5)
    # where a camera saw the belt, the object does not go on
    assert glare_reach_per_axis(xy, box, xy.copy()).max() == 0.0


@pytest.mark.parametrize("zc, r, belt_at, moved", [
    (7.0, 35.0, 1.0, True),     # a pouch's flank, its circle running on below the belt
    (7.0, 35.0, 5.0, False),    # the belt seen too far out: the far side, unseen
    (40.0, 40.0, 1.0, False),   # a lying bottle resting on the belt: its circle stands
])
def test_a_steep_flank_ends_where_the_belt_is_first_seen_beside_it(zc, r, belt_at, moved):
    box = Box(200.0, 100.0, 45.0, np.array([0.0, 0.0, 22.5]), np.eye(3))
    circle = FlankCircle(0, (-50.0, 50.0), tc=-r, zc=zc, r=r, t_last=-2.0)
    ys = np.linspace(-45, 45, 50)
    belt = np.stack([np.full(50, 100.0 + belt_at), ys], axis=1).astype(np.float32)
    reach, _, _ = belt_bounded_reach(np.array([-1.0, 0.0, 0.0, 0.0]), [circle], box, belt,
                                         resting_sides([circle], box))
    assert reach[0] == pytest.approx(belt_at - 0.25 if moved else -1.0)
    assert np.all(reach[1:] == 0.0)


def _lying_section(radius, width, height, near_deg, far_deg, rng, length=200.0, n=20_000):
    """Points of a lying elliptic cylinder along x (``width`` across y, ``height`` up,
    resting on the belt), seen from above down to ``near_deg`` past the top on −y and
    ``far_deg`` on +y (angles from the top, about the section's centre), 0.05 mm noise."""
    angle = np.radians(rng.uniform(-near_deg, far_deg, n))
    x = rng.uniform(-length / 2, length / 2, n)
    y = width / 2 * np.sin(angle)
    z = height / 2 * (1 + np.cos(angle))
    return np.stack([x, y, z], axis=1) + rng.normal(0.0, 0.05, (n, 3))


@pytest.mark.parametrize("shape", ["cylinder", "oval"])
def test_a_lying_cylinder_is_one_circle_across_both_its_flanks(shape):
    # the far flank seen 60° past the top only, the near one 100°: the far side's own
    # circle, through a short arc, reached 0.8 mm too far on a random 60 mm cylinder
    rng = np.random.default_rng(3)
    width, height = (60.0, 60.0) if shape == "cylinder" else (60.0, 52.0)
    points = _lying_section(30.0, width, height, 100.0, 60.0, rng)
    seen = np.ptp(points[:, 1])
    box = Box(200.0, seen, height, np.array([0.0, points[:, 1].min() + seen / 2, height / 2]), np.eye(3))
    circles = flank_circles(points, box)
    resting = np.array([False, False, True, True])
    fitted_circles, tangent = lying_cylinder_circles(points, box, circles, resting)
    fitted = np.isfinite(tangent)
    reach = np.where(fitted, tangent, curved_side_extents(fitted_circles))
    if shape == "cylinder":
        assert list(fitted) == [False, False, True, True]
        assert box.width + reach[2] + reach[3] == pytest.approx(60.0, abs=0.05)
        # one circle, on the belt, on both sides
        assert {round(c.r, 6) for c in fitted_circles} == {round(fitted_circles[0].r, 6)}
        assert fitted_circles[0].zc == fitted_circles[0].r == pytest.approx(30.0, abs=0.05)
    else:   # an oval section is no one circle: each side keeps its own
        assert not fitted.any() and fitted_circles == circles


def test_degenerate_samples_keep_the_sides_own_circles():
    # every sample in one place: no circle can be fitted, and nothing raises
    box = Box(200.0, 60.0, 60.0, np.array([0.0, 0.0, 30.0]), np.eye(3))
    circles = [FlankCircle(2, (-50.0, 50.0), -20.0, 30.0, 30.0, 0.0),
               FlankCircle(3, (-50.0, 50.0), -20.0, 30.0, 30.0, 0.0)]
    points = np.tile([[0.0, 0.0, 60.0]], (500, 1))
    out, tangent = lying_cylinder_circles(points, box, circles, np.array([False, False, True, True]))
    fitted = np.isfinite(tangent)
    assert not fitted.any() and out == circles


def test_a_flank_circle_overshooting_the_belt_seen_just_beside_it_stops_there():
    # a flat pouch: the circle through its flank's last 15 mm turns vertical 4 mm out,
    # but the camera sees the belt 1 mm past the samples (a random pouch came out 7.8 mm long)
    box = Box(200.0, 100.0, 16.0, np.array([0.0, 0.0, 8.0]), np.eye(3))
    circle = FlankCircle(0, (-50.0, 50.0), tc=-17.0, zc=-9.0, r=21.0, t_last=0.0)
    belt = np.stack([np.full(50, 101.0), np.linspace(-45, 45, 50)], axis=1).astype(np.float32)
    reach, doubt, settled = belt_bounded_reach(np.array([4.0, 0.0, 0.0, 0.0]), [circle], box, belt,
                                         resting_sides([circle], box))
    assert reach[0] == pytest.approx(1.0 - 0.25) and settled[0]
    assert doubt[0] == pytest.approx(1.0 / np.sqrt(12.0))


def test_a_steep_flank_never_reaches_beyond_the_belt_seen_beside_it():
    box = Box(200.0, 100.0, 20.0, np.array([0.0, 0.0, 10.0]), np.eye(3))
    circle = FlankCircle(0, (-50.0, 50.0), tc=-40.0, zc=5.0, r=52.0, t_last=-3.0)
    belt = np.stack([np.full(50, 105.0), np.linspace(-45, 45, 50)], axis=1).astype(np.float32)
    # the circle's tangent 12 mm out; the belt is seen from 5 mm on (8 mm past the samples)
    reach, doubt, _ = belt_bounded_reach(np.array([12.0, 0.0, 0.0, 0.0]), [circle], box, belt,
                                         resting_sides([circle], box))
    assert reach[0] == pytest.approx(5.0 - 0.25)
    # a guess over the 7.75 mm it bridges: the truth may be anywhere there
    assert doubt[0] == pytest.approx(7.75 / np.sqrt(3.0)) and np.all(doubt[1:] == 0.0)


def _side_profile(t, z, length=200.0):
    """Points of a profile (t mm out of the +length side of a box 200 x 100 centred on
    the origin, height z mm) repeated along the side."""
    along = np.linspace(-45, 45, 60)
    T, A = np.meshgrid(t, along)
    Z = np.broadcast_to(z, T.shape)
    return np.stack([length / 2 + T.ravel(), A.ravel(), Z.ravel()], axis=1).astype(np.float32)


@pytest.mark.parametrize("shape", ["seam", "edge", "wall", "mixed"])
def test_a_far_flank_seen_to_its_silhouette_is_continued_to_the_belt(shape):
    box = Box(200.0, 100.0, 40.0, np.array([0.0, 0.0, 20.0]), np.eye(3))
    top_t = np.linspace(-40, -12, 60)
    if shape == "seam":      # z² = 50·(0 − t), seen down to z = 20 (t = −8): the seam at t = 0
        flank_t = np.linspace(-12, -8, 40)
        t, z = np.concatenate([top_t, flank_t]), np.sqrt(50.0 * -np.concatenate([top_t, flank_t]))
    elif shape == "edge":    # a flat top ending sharp at t = 0
        t = np.linspace(-40, 0, 100)
        z = np.full_like(t, 40.0)
    elif shape == "mixed":   # a flat top whose coarse edge pixels mix it with the belt
        t = np.concatenate([np.linspace(-40, -2, 60), np.linspace(-2, 0, 8)])
        z = np.concatenate([np.full(60, 40.0), np.linspace(40, 12, 8)])
    else:                    # the wall below that edge, seen face on
        t = np.concatenate([np.linspace(-40, 0, 100), np.zeros(40)])
        z = np.concatenate([np.full(100, 40.0), np.linspace(1, 39, 40)])
    points = _side_profile(t, z)
    reach, doubt, flanks = silhouette_reach(points, box, np.array([False, True, True, True]),
                                            np.zeros((0, 2), np.float32))
    hidden = np.zeros(4)
    for f in flanks:
        hidden[f.side] += f.section(0.0) * (f.along[1] - f.along[0])
    if shape == "seam":
        assert reach[0] == pytest.approx(0.0, abs=1.0)      # 8 mm beyond the last sample
        assert doubt[0] == pytest.approx(8.0 / np.sqrt(3.0), rel=0.15)
        # the hidden flank: ∫ √(50·(0 − t)) dt from −8 to 0 = ⅔·20·8 mm² over the 90 mm side
        assert hidden[0] == pytest.approx(2.0 / 3.0 * 20.0 * 8.0 * 90.0, rel=0.15)
    else:
        assert reach[0] == 0.0 and doubt[0] == 0.0 and hidden[0] == 0.0
    assert np.all(reach[1:] == 0.0) and np.all(hidden[1:] == 0.0)


def test_a_side_seen_in_a_few_stray_samples_only_carries_the_longest_continuations_doubt():
    """A pouch's steep far flank may show in a handful of pixels only: the side stays
    where they put it, but where its seam lies is not known (a side 2.5 mm short of a
    random pouch carried no doubt at all)."""
    box = Box(200.0, 100.0, 40.0, np.array([0.0, 0.0, 20.0]), np.eye(3))
    rng = np.random.default_rng(5)
    top = np.column_stack([rng.uniform(-100, 80, 20000), rng.uniform(-50, 50, 20000),
                           np.full(20000, 40.0)])
    stray = np.column_stack([np.linspace(86, 100, 8), np.linspace(-40, 40, 8), np.full(8, 20.0)])
    points = np.concatenate([top, stray]).astype(np.float32)
    reach, doubt, flanks = silhouette_reach(points, box, np.array([False, True, True, True]),
                                            np.zeros((0, 2), np.float32))
    assert reach[0] == 0.0 and flanks == []
    assert doubt[0] == pytest.approx(12.0 / np.sqrt(3.0))
    # the same side sampled like the rest of the top is no such side
    dense = np.column_stack([rng.uniform(80, 100, 2000), rng.uniform(-50, 50, 2000), np.full(2000, 40.0)])
    _, doubt, _ = silhouette_reach(np.concatenate([top, dense]).astype(np.float32), box,
                                   np.array([False, True, True, True]), np.zeros((0, 2), np.float32))
    assert doubt[0] == 0.0


def test_a_flank_falling_off_faster_further_in_is_continued_to_its_seam_not_beyond():
    """A filled pouch's flank, z = H·√(1 − (x/a)⁶), seen down to z = 20 mm: a line
    through z² over the last 3 mm put its seam 25 % too far out; the quadratic
    through z² over the last 9 mm finds it."""
    a, height = 100.0, 38.0
    x_seen = a * (1.0 - (20.0 / height) ** 2) ** (1.0 / 6.0)     # 94.7 mm: 5.3 mm short of the seam
    x = np.concatenate([np.linspace(60.0, x_seen - 12.0, 60), np.linspace(x_seen - 12.0, x_seen, 60)])
    z = height * np.sqrt(1.0 - (x / a) ** 6)
    box = Box(2 * x_seen, 100.0, height, np.array([0.0, 0.0, height / 2]), np.eye(3))
    points = _side_profile(x - x_seen, z, length=2 * x_seen)
    reach, doubt, flanks = silhouette_reach(points, box, np.array([False, True, True, True]),
                                            np.zeros((0, 2), np.float32))
    assert reach[0] == pytest.approx(a - x_seen, abs=0.3)
    # the hidden flank's cross-section, ∫ z dx from the last sample to the seam
    xs = np.linspace(x_seen, a, 4001)
    section = np.trapezoid(height * np.sqrt(np.maximum(1.0 - (xs / a) ** 6, 0.0)), xs)
    assert all(f.section(0.0) == pytest.approx(section, rel=0.05) for f in flanks)


def test_the_silhouettes_flank_replaces_what_the_footprint_holds_beyond_its_samples():
    """Beyond a far flank's last sample the footprint may hold hidden cells it joined
    (up to its convex hull, at a height from around them): the flank's profile
    replaces them, it is not added on top."""
    # side 0 of a box 200 x 100 (x = 100): z² = 50·(100 − x), seen down to x = 92
    flank = SilhouetteFlank(0, (-50.0, 50.0), -8.0, (0.0, -50.0, 400.0), 8.0)
    box = Box(200.0, 100.0, 40.0, np.array([0.0, 0.0, 20.0]), np.eye(3))
    xc = np.arange(0.5, 100.0)             # cells 1 mm, x 0..100, y −50..50
    profile = np.sqrt(np.maximum(50.0 * (100.0 - xc), 0.0))
    seen = np.where(xc < 92.0, profile, 0.0)
    truth = float(seen.sum() * 100 + 100 * np.trapezoid(np.sqrt(50.0 * (100.0 - np.linspace(92, 100, 801))),
                                                        np.linspace(92, 100, 801)))
    for joined in (0, 4):                  # hidden cells joined beyond the last sample, at 20 mm
        height = np.where(xc < 92.0, profile, np.where(xc < 92.0 + joined, 20.0, 0.0))
        field = HeightField(np.tile(height, (100, 1)).astype(np.float32), np.tile(height > 0, (100, 1)),
                            1.0, np.array([0.0, -50.0]), np.ones((100, 100), np.float32))
        total = heightfield_volume(field) + silhouette_correction(field, box, [flank])
        assert total == pytest.approx(truth, rel=0.01)
