"""Simulator figures: render time of a 14-image 1280x800 capture (target: under 1 s
median), its split into per-pose geometry and per-image lookups, and how well the
product's decoder recovers the simulated belt and a box top."""
from __future__ import annotations

import statistics
import time

import numpy as np

from packscan import sim
from packscan.capture.patterns import default_sequence


def _median_time(fn, repeats: int, cpu: list | None = None) -> float:
    """Median wall time (s); ``cpu`` collects the median process CPU time (all threads),
    which a busy machine inflates less."""
    times, cpu_times = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        fn()
        times.append(time.perf_counter() - start)
        cpu_times.append(time.process_time() - start_cpu)
    if cpu is not None:
        cpu.append(statistics.median(cpu_times))
    return statistics.median(times)


def main() -> None:
    rig = sim.default_rig()
    scene = sim.scene_by_name("box")
    patterns = default_sequence(rig.projector.size)
    sim.render_capture(scene, rig, patterns, seed=0)  # warm: camera rays, profile tables
    cpu: list[float] = []
    total = _median_time(lambda: sim.render_capture(scene, rig, patterns, seed=1), 7, cpu)
    print(f"render_capture, 14 images 1280x800, 1 camera: median {total * 1000:.0f} ms wall, "
          f"{cpu[0] * 1000:.0f} ms CPU (target < 1000 ms)")

    def geometry():
        sim.SceneRenderer(scene, rig, 0).geometry(0)

    cast = _median_time(geometry, 5)
    renderer = sim.SceneRenderer(scene, rig, 0)
    renderer.geometry(0)
    per_image = _median_time(lambda: renderer.image(0, patterns[8]), 14)
    print(f"  geometry per pose (incl. building the ray-cast scene): {cast * 1000:.0f} ms; "
          f"one image: {per_image * 1000:.1f} ms")

    rig2 = sim.default_rig(2)
    sim.render_capture(scene, rig2, patterns, seed=0)
    total2 = _median_time(lambda: sim.render_capture(scene, rig2, patterns, seed=1), 5)
    print(f"render_capture, 14 images 1280x800, 2 cameras: median {total2 * 1000:.0f} ms wall")

    try:
        from tests.daemon.sim.sim_heights import world_points
    except ImportError as err:  # the decoder is another part's; report, do not fail
        print(f"consistency figures skipped: {err}")
        return
    belt = sim.render_capture(sim.scene_by_name("belt"), rig, patterns, seed=11)
    z = world_points(belt)[..., 2]
    err = np.abs(z[np.isfinite(z)])
    print(f"flat belt through the decoder: valid {np.isfinite(z).mean() * 100:.0f} % of pixels, "
          f"|z| median {np.median(err):.4f} mm, p99 {np.percentile(err, 99):.3f} mm "
          f"(targets < 0.05, < 0.3)")
    capture = sim.render_capture(scene, rig, patterns, seed=12)
    height = capture.truth["objects"][0]["height"]
    geo = sim.SceneRenderer(scene, rig, 12).geometry(0)
    top = (geo.object_index == 0) & (np.abs(geo.points[..., 2] - height) < 1e-3)
    zt = world_points(capture)[..., 2][top]
    zt = zt[np.isfinite(zt)]
    print(f"box top ({height:g} mm): median {np.median(zt):.4f} mm, median |error| "
          f"{np.median(np.abs(zt - height)):.4f} mm, p99 |error| {np.percentile(np.abs(zt - height), 99):.3f} mm "
          f"(target median within 0.3)")
    motion_figures(rig, patterns)


def motion_figures(rig, patterns) -> None:
    """What belt motion during the sequence (120 Hz patterns) does to a 200 x 120 x 80
    carton's measured box: the station must stop the belt or project much faster."""
    from packscan.errors import PackscanError
    from packscan.measure import measure_capture

    for speed in (0, 25, 100, 250):
        line = sim.conveyor_from_config({
            "speed_mm_s": max(speed, 1), "yaw_jitter_deg": 0, "lateral_jitter_mm": 0,
            "skus": {"A": {"type": "box", "length": 200, "width": 120, "height": 80}}})
        t = line.station_time(0) - (len(patterns) - 1) / 2 / 120
        if speed == 0:
            capture = sim.render_capture(line.scene_at(line.station_time(0)), rig, patterns, seed=1)
        else:
            capture = sim.render_moving_capture(line.scenes_during(t, 1 / 120, len(patterns)), rig,
                                                patterns, seed=1)
        try:
            box = measure_capture(capture).to_json()["box"]
            print(f"belt {speed:3d} mm/s during {len(patterns)} frames at 120 Hz: box "
                  f"{box['length']:.1f} x {box['width']:.1f} x {box['height']:.1f} mm (truth 200 x 120 x 80)")
        except PackscanError as err:
            print(f"belt {speed:3d} mm/s: measurement refused: {err}")


if __name__ == "__main__":
    main()
