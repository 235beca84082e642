"""The conveyor: parts in order, photo-eye edges, poses at the station, truth per part."""
import numpy as np
import pytest

from packscan import sim
from packscan.config.schema import ConfigError

SKUS = {"TEA": {"type": "box", "length": 200, "width": 120, "height": 80},
        "TIN": {"type": "cylinder", "diameter": 90, "height": 120, "weight": 0.5}}


def line(**kw):
    return sim.conveyor_from_config({"skus": SKUS, **kw})


def test_photo_eye_edges_and_spacing():
    c = line(speed_mm_s=300, gap_mm=250, gap_jitter_mm=0)
    events = c.photo_eye_events(0.0, 20.0)
    assert [e.blocked for e in events[:6]] == [True, False] * 3
    leads = [e for e in events if e.blocked]
    for a, b in zip(leads, leads[1:]):
        gap = (b.time - a.time) * 300 - c.part(a.part_id).length_x
        assert gap == pytest.approx(250.0)
    # blocked exactly between an edge pair
    e0, e1 = events[0], events[1]
    assert c.photo_eye_blocked((e0.time + e1.time) / 2)
    assert not c.photo_eye_blocked(e1.time + 1e-6)


def test_part_is_at_the_station_at_its_station_time():
    c = line()
    part = c.parts_until(5.0)[2]
    t = c.station_time(part.id)
    assert c.centre_x(part.id, t) == pytest.approx(0.0, abs=1e-9)
    lead_at_eye = c.centre_x(part.id, part.lead_time) + part.lead_offset
    assert lead_at_eye == pytest.approx(c.photo_eye_x_mm)
    scene = c.scene_at(t)
    assert any(abs(p.x) < 1e-6 for p in scene.placements)
    truth = c.truth(part.id)
    assert truth["part_id"] == part.id and truth["sku"] in SKUS
    assert truth["box"]["center"][0] == pytest.approx(0.0, abs=1e-9)


def test_rate_sets_the_pitch_and_skus_follow_weights():
    c = line(rate_per_min=60, speed_mm_s=400)
    parts = c.parts_until(400.0)
    pitches = np.diff([p.lead_time for p in parts])
    assert np.allclose(pitches, 1.0)
    share = np.mean([p.sku == "TEA" for p in parts])
    assert share == pytest.approx(2 / 3, abs=0.08)


def test_deterministic_for_a_seed():
    a, b, c = line(seed=3), line(seed=3), line(seed=4)
    ta = [a.truth(i) for i in range(5)]
    assert ta == [b.truth(i) for i in range(5)]
    assert ta != [c.truth(i) for i in range(5)]


def test_truth_is_kept_per_part_whatever_the_query_order():
    c = line(seed=8)
    late = c.truth(7)
    early = c.truth(1)
    fresh = line(seed=8)
    assert fresh.truth(1) == early and fresh.truth(7) == late


def test_config_errors():
    with pytest.raises(ConfigError) as err:
        sim.conveyor_from_config({"speed_mm_s": -1, "skus": {}})
    assert "speed_mm_s" in str(err.value) and "skus" in str(err.value)
    with pytest.raises(ConfigError) as err:
        sim.conveyor_from_config({"skus": {"A": {"type": "box", "length": 100, "width": 50}}})
    assert str(err.value) == "config: conveyor.skus.A.height: missing (a box needs length, width, height)"


def test_a_frame_of_the_station_renders():
    c = line(seed=2)
    t = c.station_time(0)
    rig = sim.default_rig().scaled_cameras(0.1)
    renderer = sim.SceneRenderer(c.scene_at(t), rig, seed=0)
    assert (renderer.geometry(0).object_index >= 0).any()


def test_a_moving_belt_smears_the_capture_and_a_stopped_one_does_not():
    """Frames exposed while the belt moves see the part in different places; at 1 mm/s
    (a belt that is as good as stopped) the part stays put."""
    rig = sim.default_rig().scaled_cameras(0.1)
    patterns = sim.default_sequence(rig.projector.size)
    fast, slow = line(speed_mm_s=300, seed=1), line(speed_mm_s=1, seed=1)
    for conveyor, expect_moved in ((fast, 300 * 13 / 120), (slow, 1 * 13 / 120)):
        t = conveyor.station_time(0)
        scenes = conveyor.scenes_during(t, 1 / 120, len(patterns))
        capture = sim.render_moving_capture(scenes, rig, patterns, seed=2)
        assert capture.images["cam0"].shape[0] == len(patterns)
        assert capture.extra["simulator"]["moved_mm"][0] == pytest.approx(expect_moved)
        first = sim.SceneRenderer(scenes[0], rig).geometry(0).object_index
        last = sim.SceneRenderer(scenes[-1], rig).geometry(0).object_index
        # 300 mm/s carries the part ~33 mm (several pixels); 1 mm/s not even one pixel
        assert (first != last).sum() > 20 if expect_moved > 1 else (first != last).sum() < 5


def test_a_long_run_keeps_memory_and_lookups_bounded():
    """Months on a line: only the newest parts are kept; lookups stay local in time."""
    c = sim.Conveyor(skus={"A": sim.product("box", length=100, width=80, height=50)},
                     speed_mm_s=500, gap_mm=50, gap_jitter_mm=0, retain_parts=200)
    c.part(5000)
    assert len(c._parts) <= 220
    assert all(not p.placement._cache for p in c._parts)
    from packscan.errors import PackscanError

    with pytest.raises(PackscanError, match="part 10 is no longer kept"):
        c.part(10)
    t = c.station_time(4990)
    assert c.nearest_part(t + 0.01) == 4990
    events = c.photo_eye_events(c.part(4980).lead_time, c.part(4985).lead_time)
    assert [e.part_id for e in events if e.blocked] == [4980, 4981, 4982, 4983, 4984]
    assert c.scene_at(t).part_ids[0] <= 4990 <= c.scene_at(t).part_ids[-1]


def _across_belt(c, part_id):
    part = c.part(part_id)
    ys = part.placement.world_mesh().vertices[:, 1]
    return float(ys.min()), float(ys.max()), part.placement.yaw_deg


def test_guide_rails_keep_every_footprint_between_them():
    # wide jitter: without rails many parts would reach past +-110 mm
    free = line(lateral_jitter_mm=60, yaw_jitter_deg=30)
    guided = line(lateral_jitter_mm=60, yaw_jitter_deg=30, guide_width_mm=220)
    reach = [_across_belt(free, i) for i in range(300)]
    assert sum(lo < -110 or hi > 110 for lo, hi, _ in reach) > 50
    for i in range(300):
        lo, hi, yaw = _across_belt(guided, i)
        assert lo >= -110 - 1e-6 and hi <= 110 + 1e-6, (i, lo, hi)
    # a part too skewed to pass is squared up by the rails; the others keep their yaw
    yaws = [_across_belt(guided, i)[2] for i in range(300)]
    assert 0.0 in yaws and any(abs(y) > 5 for y in yaws)


def test_guide_rails_narrower_than_an_sku_are_a_config_error():
    with pytest.raises(ConfigError, match=r"conveyor.skus.TEA: 120.0 mm across the belt, wider "
                                          r"than conveyor.guide_width_mm = 100"):
        line(guide_width_mm=100)
