"""Measurement benchmarks (figures printed, never asserted).

1. decode: ours against a plain numpy N-step decoder, same 14 images (1280x800);
2. pipeline: ``timings_ms`` of ``measure_capture`` and of the ``packscan measure`` CLI;
3. volume: ours (seed's Delaunay with peripheral removal, quadric normals, joggled
   qhull) against Open3D Poisson reconstruction and plain scipy Delaunay on the same
   closed clouds — the seed's Table 3 comparison;
4. accuracy against the seed's Table 2 (1.93-5.07 % volume error);
5. time against point count, 10k to 1M points.
"""
from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SEED_TABLE2_ERRORS = [5.07, 4.41, 1.93]  # % (seed, Table 2)
SEED_TABLE3 = [(3.259, 0.691), (4.403, 1.933), (80.402, 30.553)]  # s (Poisson, seed's)


def _median_ms(fn, repeats=5):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1000.0)
    return statistics.median(times)


def plain_numpy_decode(images: np.ndarray, patterns) -> np.ndarray:
    """A textbook N-step decoder with hierarchical unwrapping, float64, no masks."""
    from packscan.capture.patterns import PhasePattern

    sets: dict[float, list] = {}
    for i, p in enumerate(patterns):
        if isinstance(p, PhasePattern):
            sets.setdefault(p.period, []).append((i, p.shift, p.steps))
    s = None
    for period in sorted(sets, reverse=True):
        num = np.zeros(images.shape[1:])
        den = np.zeros(images.shape[1:])
        for i, shift, steps in sets[period]:
            delta = 2 * np.pi * shift / steps
            num += images[i] * np.sin(delta)
            den += images[i] * np.cos(delta)
        phase = np.mod(np.arctan2(num, den), 2 * np.pi)
        if s is None:
            s = phase * period / (2 * np.pi)
        else:
            k = np.round((s * 2 * np.pi / period - phase) / (2 * np.pi))
            s = (phase + 2 * np.pi * k) * period / (2 * np.pi)
    return s


def bench_decode(capture) -> None:
    from packscan.measure import decode_capture

    images = capture.images["cam0"]
    ours = _median_ms(lambda: decode_capture(capture))
    from packscan.measure.geometry import undistort_lut
    from packscan.measure.options import MeasureOptions
    from packscan.measure.points import camera_points

    lut = undistort_lut(capture.projector)
    roi = _median_ms(lambda: camera_points(images, capture.patterns, capture.cameras[0],
                                           capture.projector, True, lut, MeasureOptions()))
    plain = _median_ms(lambda: plain_numpy_decode(images, capture.patterns))
    a = decode_capture(capture)["cam0_u"]
    b = plain_numpy_decode(images, capture.patterns)
    ok = np.isfinite(a)
    print(f"decode, {images.shape[0]} images {images.shape[2]}x{images.shape[1]}, full frame: "
          f"ours {ours:.1f} ms, plain numpy N-step {plain:.1f} ms (x{plain / ours:.1f}); as measure runs it "
          f"(preview + object region, with triangulation) {roi:.1f} ms; "
          f"agreement on valid pixels: max |Δs| {np.abs(a[ok] - b[ok]).max():.4f} px; "
          f"target <= 30 ms")


def bench_pipeline(capture) -> None:
    from packscan.capture import write_capture
    from packscan.measure import measure_capture

    runs, cpu = [], []
    for _ in range(9):
        start = time.process_time()
        runs.append(measure_capture(capture).timings_ms)
        cpu.append((time.process_time() - start) * 1000.0)
    med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    best = {k: min(r[k] for r in runs) for k in runs[0]}
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"measure_capture (in memory), 9 runs, machine load {load:.1f}: median " +
          ", ".join(f"{k} {v:.1f}" for k, v in med.items()) + " ms; best " +
          ", ".join(f"{k} {v:.1f}" for k, v in best.items()) +
          f" ms; CPU time median {statistics.median(cpu):.1f} ms; target total <= 100 ms, decode <= 30 ms")
    with tempfile.TemporaryDirectory() as tmp:
        folder = write_capture(Path(tmp) / "cap", capture)
        totals, reads = [], []
        for _ in range(5):
            out = subprocess.run([sys.executable, "-m", "packscan", "measure", str(folder)],
                                 capture_output=True, text=True, check=True)
            doc = json.loads(out.stdout)
            totals.append(doc["timings_ms"]["total"])
            reads.append(doc["timings_ms"]["read"])
        print(f"packscan measure CLI, median of 5: timings_ms.total {statistics.median(totals):.1f} ms, "
              f"read {statistics.median(reads):.1f} ms (reported apart)")


def _closed_clouds(rng):
    from tests.daemon.measure.test_box_volume import box_surface, cylinder_surface, l_shape_surface

    return [("box 200x120x80", box_surface(20000, np.array([200.0, 120.0, 80.0]), rng), 200 * 120 * 80),
            ("cylinder d100 h120", cylinder_surface(20000, 50.0, 120.0, rng), np.pi * 50 ** 2 * 120),
            ("L-prism (concave)", l_shape_surface(20000, rng), 2 * 100 * 40 * 50 - 40 * 40 * 50)]


def _poisson_volume(points, normals):
    import open3d as o3d

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    pcd.normals = o3d.utility.Vector3dVector(normals)
    mesh, _ = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(pcd, depth=8)
    v = np.asarray(mesh.vertices)
    t = np.asarray(mesh.triangles)
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    return abs(float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0))


def bench_volume() -> None:
    from scipy.spatial import Delaunay

    from packscan.measure.volume import delaunay_volume, quadric_normals, tetra_volumes

    rng = np.random.default_rng(0)
    print("closed-cloud volume (20k points each): ours = quadric normals + joggled Delaunay + peripheral removal")
    for name, pts, truth in _closed_clouds(rng):
        start = time.perf_counter()
        normals = quadric_normals(pts, 12)
        ours = delaunay_volume(pts, normals)
        t_ours = time.perf_counter() - start
        start = time.perf_counter()
        try:
            tri = Delaunay(pts)
            plain = float(tetra_volumes(pts[tri.simplices]).sum())
        except Exception:  # noqa: BLE001 - a benchmark reports, it does not fail
            plain = float("nan")
        t_plain = time.perf_counter() - start
        start = time.perf_counter()
        poisson = _poisson_volume(pts, normals)
        t_poisson = time.perf_counter() - start
        print(f"  {name:20s} truth {truth / 1e3:9.1f} cm3 | ours {100 * (ours.volume / truth - 1):+6.2f} % "
              f"{t_ours:6.2f} s | plain scipy Delaunay {100 * (plain / truth - 1):+6.2f} % {t_plain:6.2f} s | "
              f"Open3D Poisson {100 * (poisson / truth - 1):+6.2f} % {t_poisson:6.2f} s | "
              f"ours/Poisson time {100 * t_ours / t_poisson:5.1f} %")
    ratios = ", ".join(f"{100 * b / a:.1f} %" for a, b in SEED_TABLE3)
    print(f"  seed's Table 3: its method took {ratios} of Poisson's time (0.69-30.6 s per cloud)")


def bench_accuracy() -> None:
    from packscan.measure import measure_capture
    from packscan.sim import default_rig, render_capture, scene_by_name

    print(f"accuracy on simulated scenes, one and two cameras (seed's Table 2 volume errors: "
          f"{', '.join(f'{e:.2f} %' for e in SEED_TABLE2_ERRORS)}; targets: box sides <= 1 mm, "
          f"box volume 1 %, object volume 1 % boxes / 2 % cylinders and rounded shapes)")
    for cameras in (1, 2):
        rig = default_rig(cameras)
        for name in ("box", "box_flat", "box_small", "tin", "bottle", "handle_box", "gift_box", "pouch",
                     "lying_bottle"):
            capture = render_capture(scene_by_name(name), rig, seed=0)
            truth = capture.truth["objects"][0]
            try:
                m = measure_capture(capture)
            except Exception as err:  # noqa: BLE001
                print(f"  {cameras} cam {name:12s} not measured: {err}")
                continue
            b = m.to_json()["box"]
            tb = truth["box"]
            print(f"  {cameras} cam {name:12s} box error L {b['length'] - tb['length']:+.2f} "
                  f"W {b['width'] - tb['width']:+.2f} H {b['height'] - tb['height']:+.2f} mm, "
                  f"box volume {100 * (b['volume'] / tb['volume'] - 1):+.2f} %, "
                  f"object volume {100 * (m.volume / truth['volume'] - 1):+.2f} % "
                  f"(U95: L {m.uncertainty.length:.2f} H {m.uncertainty.height:.2f} mm)")


def bench_scaling() -> None:
    from packscan.measure.box import min_volume_box, pca_box, upright_box
    from packscan.measure.volume import delaunay_volume, height_field, heightfield_volume, quadric_normals, thin_points
    from tests.daemon.measure.test_box_volume import box_surface

    rng = np.random.default_rng(1)
    print("time against point count (box 200x120x80 surface points):")
    print(f"  {'points':>8s} {'heightfield':>12s} {'upright box':>12s} {'PCA box':>9s} {'min-vol box':>12s} "
          f"{'Delaunay (thinned 20k)':>23s} {'Delaunay (all)':>15s}")
    for n in (10_000, 30_000, 100_000, 300_000, 1_000_000):
        pts = box_surface(n, np.array([200.0, 120.0, 80.0]), rng)
        top = pts[pts[:, 2] > 39.9].astype(np.float32) + [0, 0, 40]
        t_field = _median_ms(lambda: heightfield_volume(height_field(top, 1.0)), 3)
        t_up = _median_ms(lambda: upright_box(top, 80.0), 3)
        t_pca = _median_ms(lambda: pca_box(pts), 3)
        t_min = _median_ms(lambda: min_volume_box(pts), 1)

        def thinned():
            idx = thin_points(pts, 20000)
            delaunay_volume(pts[idx], quadric_normals(pts[idx], 12))

        t_thin = _median_ms(thinned, 1)
        if n <= 100_000:
            t_all = f"{_median_ms(lambda: delaunay_volume(pts, quadric_normals(pts, 12)), 1):13.0f} ms"
        else:
            t_all = f"{'(skipped)':>16s}"
        print(f"  {n:8d} {t_field:9.1f} ms {t_up:9.1f} ms {t_pca:6.1f} ms {t_min:9.1f} ms "
              f"{t_thin:20.0f} ms {t_all}")


def main() -> None:
    os.environ.setdefault("PACKSCAN_BENCH", "1")
    from packscan.sim import default_rig, render_capture, scene_by_name

    capture = render_capture(scene_by_name("box"), default_rig(), seed=0)
    bench_decode(capture)
    bench_pipeline(capture)
    bench_volume()
    bench_accuracy()
    bench_scaling()


if __name__ == "__main__":
    main()
