"""Measurement benchmarks (figures printed, never asserted).

1. decode: ours against a plain numpy N-step decoder, same 14 images (1280x800);
2. pipeline: ``timings_ms`` of ``measure_capture`` and of the ``packscan measure`` CLI, and
   the same runs interleaved with the decode of a base revision (``PACKSCAN_BENCH_BASE``,
   default ``main``) loaded from git as a module: both times from one run;
2b. decode of Gray + two 3-step periods under projector responses off the declared gamma
   (simulated; against the ideal decode of the same images), ours and the base's;
2c. the real set kamino_object2 (when ``../shared`` is there): ours and the base's
   against an independent decoder, fringe-order jumps, roughness;
3. volume: ours (seed's Delaunay with peripheral removal, quadric normals, joggled
   qhull) against Open3D Poisson reconstruction and plain scipy Delaunay on the same
   closed clouds — the seed's Table 3 comparison;
4. accuracy against the seed's Table 2 (1.93-5.07 % volume error);
5. time against point count, 10k to 1M points.
"""
from __future__ import annotations

import functools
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


BASE_REVISION = os.environ.get("PACKSCAN_BENCH_BASE", "main")
RUNS = 21  # of the side-by-side pipeline timing
REPO = Path(__file__).resolve().parents[2]
KAMINO = REPO.parent / "shared" / "data" / "real" / "kamino_object2"


@functools.lru_cache(maxsize=1)
def base_decode_camera():
    """``decode_camera`` of :data:`BASE_REVISION`'s ``measure/decode.py``, loaded from git
    beside ours and called as ours is (None where git or the revision is missing)."""
    import importlib.util

    try:
        source = subprocess.run(["git", "-C", str(REPO), "show",
                                 f"{BASE_REVISION}:daemon/packscan/measure/decode.py"],
                                capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    name = "packscan.measure._bench_base_decode"
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "decode.py").write_text(source)
        spec = importlib.util.spec_from_file_location(name, Path(tmp) / "decode.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # its relative imports resolve in packscan.measure
        spec.loader.exec_module(module)

    def decode_camera(images, patterns, projector_size, options=None, gamma=1.0, responses=None):
        try:
            out = module.decode_camera(images, patterns, projector_size, options, gamma, responses)
        except TypeError:  # a revision before the declared gamma and fitted responses
            out = module.decode_camera(images, patterns, projector_size, options)
        for axis in out.values():
            if not hasattr(axis, "response"):
                axis.response = None
        return out

    return decode_camera


def bench_pipeline(capture) -> None:
    from packscan.capture import write_capture
    from packscan.measure import measure_capture
    from packscan.measure import points as points_module

    base = base_decode_camera()
    if base is None:
        print(f"base revision {BASE_REVISION!r} not found in git: no side-by-side pipeline time")
    else:
        ours = points_module.decode_camera
        runs: dict[str, list] = {"ours": [], "base": []}
        cpu: dict[str, list] = {"ours": [], "base": []}
        try:
            for _ in range(RUNS):  # interleaved, so that the machine's load hits both alike
                for name, fn in (("ours", ours), ("base", base)):
                    points_module.decode_camera = fn
                    start = time.process_time()
                    runs[name].append(measure_capture(capture).timings_ms)
                    cpu[name].append((time.process_time() - start) * 1000.0)
        finally:
            points_module.decode_camera = ours
        def line(stat, what: str) -> str:
            total = {n: stat([r["total"] for r in rs]) for n, rs in runs.items()}
            decode = {n: stat([r["decode"] for r in rs]) for n, rs in runs.items()}
            cpu_time = {n: stat(c) for n, c in cpu.items()}
            return (f"{what}: total {total['ours']:.1f} vs {total['base']:.1f} ms "
                    f"({100 * (total['ours'] / total['base'] - 1):+.1f} %), decode {decode['ours']:.1f} vs "
                    f"{decode['base']:.1f} ms, CPU time {cpu_time['ours']:.1f} vs {cpu_time['base']:.1f} ms "
                    f"({100 * (cpu_time['ours'] / cpu_time['base'] - 1):+.1f} %)")

        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        print(f"measure_capture, ours against {BASE_REVISION}'s decode, {RUNS} interleaved runs each, machine "
              f"load {load:.1f}; " + line(statistics.median, "median") + "; " + line(min, "best")
              + "; target within 10 %")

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


def bench_gray_response() -> None:
    from packscan.capture.patterns import gray_phase_sequence, with_flats
    from packscan.measure.decode import decode_camera
    from tests.daemon.measure.measure_synthetic import (
        coordinate_field,
        ideal_decode,
        power_response,
        render,
        srgb_response,
    )

    patterns = with_flats(gray_phase_sequence("u", 1920, 100, 3, complementary=False, inverted_too=True,
                                              finer=[200 / 3]))
    cases = [("0.93 v^2.5 + 0.02, declared 1.0", power_response(2.5, 0.93, 0.02), 1.0),
             ("same, albedo 0.4 and noise 2 grey", power_response(2.5, 0.93, 0.02), 1.0),
             ("v^2.0, declared 2.2", power_response(2.0), 2.2),
             ("v^1.2, declared 1.0", power_response(1.2), 1.0),
             ("sRGB curve, declared 2.2", srgb_response, 2.2),
             ("0.9 v^2.5 + 0.05 sin^2(pi v), declared 1.0",
              lambda v: 0.9 * v ** 2.5 + 0.05 * np.sin(np.pi * v) ** 2, 1.0),
             ("linear, declared 1.0", None, 1.0)]
    base = base_decode_camera()
    s_u = coordinate_field(300, 400, 1920, np.random.default_rng(0))
    edges = np.abs(np.mod(s_u + 50.0, 100.0) - 50.0) < 2.0
    print("Gray (100 px cells, with inverses) + 3-step at 100 and 66.7 px + white/black, 300x400 px, "
          "1.5 projector px per pixel, noise 0.8 grey; against the ideal decode (finest set, true response, "
          "true order) on pixels with B >= 20; targets: 98 % within 0.5 px, order errors < 0.1 % at Gray edges")
    for label, response, declared in cases:
        dark = label.startswith("same, albedo")
        images = render(patterns, s_u, response=response, footprint=1.5, albedo=0.4 if dark else 0.8,
                        noise=2.0 if dark else 0.8, rng=np.random.default_rng(1))
        ideal, modulation = ideal_decode(images, patterns, s_u, "u", response)
        good = modulation >= 20.0
        for name, fn in (("ours", decode_camera), (BASE_REVISION, base)):
            if fn is None:
                continue
            dec = fn(images, patterns, (1920, 1080), None, declared)["u"]
            err = np.abs(dec.s - ideal)[good]
            order = good & (np.abs(dec.s - s_u) > 0.25 * dec.finest_period)
            fit = getattr(dec, "response", None)
            extra = (f", fitted gamma {fit.gamma:.3f} ({'used' if fit.used else 'not used'}), "
                     f"harmonic refinement {dec.refinement_px:.2f} px" if fit is not None else "")
            print(f"  {label:44s} {name:5s} finest {dec.finest_period:5.1f} px: within 0.5 px "
                  f"{100 * np.mean(err < 0.5):6.2f} %, p99 {np.nanpercentile(err, 99):6.3f} px; order errors "
                  f"{100 * order.mean():.3f} % ({100 * order[edges].mean():.2f} % of edge pixels){extra}")


def bench_gray_sim() -> None:
    """The same sequence through the simulator's renderer (blur, defocus, shot noise)
    and the whole measurement: box sides, ours and the base's decode."""
    from dataclasses import replace

    from packscan.capture.patterns import gray_phase_sequence, with_flats
    from packscan.measure import measure_capture
    from packscan.measure import points as points_module
    from packscan.sim import default_rig, render_capture, scene_by_name

    rig = default_rig()
    patterns = with_flats(gray_phase_sequence("u", rig.projector.size[0], 100, 3, complementary=False,
                                              inverted_too=True, finer=[200 / 3]))
    ours, base = points_module.decode_camera, base_decode_camera()
    print("the simulator's renderer, Gray + 3-step 100 / 66.7 px, one camera: box side errors (mm)")
    for scene in ("box", "box_flat"):
        for true, declared in ((1.0, 1.0), (2.2, 2.2), (2.2, 1.0)):
            optics = replace(rig.optics, projector_gamma=true)
            capture = render_capture(scene_by_name(scene), replace(rig, optics=optics), patterns, seed=0)
            capture = replace(capture, projector=replace(capture.projector, gamma=declared))
            truth = capture.truth["objects"][0]["box"]
            row = []
            for name, fn in (("ours", ours), (BASE_REVISION, base)):
                if fn is None:
                    continue
                points_module.decode_camera = fn
                try:
                    box = measure_capture(capture).to_json()["box"]
                    row.append(f"{name} L {box['length'] - truth['length']:+.2f} W {box['width'] - truth['width']:+.2f}")
                except Exception as err:  # noqa: BLE001 - a benchmark reports, it does not fail
                    row.append(f"{name} not measured ({str(err)[:60]})")
                finally:
                    points_module.decode_camera = ours
            print(f"  {scene:9s} gamma {true} declared {declared}: " + "; ".join(row))


def bench_real_decode() -> None:
    if not KAMINO.is_dir():
        print(f"real set kamino_object2 absent ({KAMINO.name}): skipped")
        return
    from packscan.capture import read_capture
    from packscan.measure.decode import decode_camera
    from tests.daemon.measure.decode_reference import order_jumps, reference_decode, tile_roughness

    capture = read_capture(KAMINO)
    images = capture.images["cam0"]
    base = base_decode_camera()
    decodes = {}
    for name, fn in (("ours", decode_camera), (BASE_REVISION, base)):
        if fn is not None:
            decodes[name] = fn(images, capture.patterns, capture.projector.size, None, capture.projector.gamma)
            ms = _median_ms(lambda: fn(images, capture.patterns, capture.projector.size, None,
                                       capture.projector.gamma), 3)
            print(f"kamino_object2 ({images.shape[2]}x{images.shape[1]}, 32 images), {name} decode {ms:.0f} ms")
    for axis in ("u", "v"):
        reference = reference_decode(images, capture.patterns, axis)
        common = reference.good.copy()
        for dec in decodes.values():
            common &= np.isfinite(dec[axis].s)
        print(f"  axis {axis}: independent decoder (float64, harmonic fit of the two sets' disagreement, "
              f"beat order) valid on {100 * reference.good.mean():.1f} %; roughness of the reference on the "
              f"pixels all decode: {tile_roughness(np.where(common, reference.s, np.nan)):.3f} px")
        for name, dec in decodes.items():
            d = dec[axis]
            both = np.isfinite(d.s) & reference.good
            diff = np.abs(d.s - reference.s)[both]
            fit = getattr(d, "response", None)
            extra = (f"; fitted gamma {fit.gamma:.3f} gain {fit.gain:.3f} floor {fit.floor:.3f} "
                     f"({'used' if fit.used else 'not used'}), harmonic refinement {d.refinement_px:.2f} px"
                     if fit is not None else "")
            print(f"    {name:5s} finest {d.finest_period:5.1f} px, valid {100 * d.valid.mean():.1f} %: vs reference "
                  f"within 0.5 px {100 * np.mean(diff < 0.5):.2f} %, within 1 px {100 * np.mean(diff < 1):.2f} %, "
                  f"median {np.median(diff):.3f} px, p99 {np.percentile(diff, 99):.2f} px; order jumps "
                  f"{100 * order_jumps(d.s, 200 / 3):.4f} %; roughness (48 px tiles, cubic) "
                  f"{tile_roughness(np.where(common, d.s, np.nan)):.3f} px{extra}")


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
    bench_gray_response()
    bench_gray_sim()
    bench_real_decode()
    bench_volume()
    bench_accuracy()
    bench_scaling()


if __name__ == "__main__":
    main()
