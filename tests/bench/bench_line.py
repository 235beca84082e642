"""The simulated line with the simulated PLC: sustained parts/min and trigger-to-
RESULT_VALID latency.

Two runs of config/sim.toml (the posix trigger board, the simulated projector and
camera, the Modbus server and the built-in simulated PLC doing the handshake):

1. **sustained**: the conveyor delivers 120 parts/min; every part must be inspected.
2. **capacity**: the conveyor delivers faster than the line can take; the simulated PLC
   triggers each part as soon as READY allows, so the result rate is the line's limit.

Latency is measured per part from the trigger's acceptance (inside the Modbus write
that raised TRIGGER) to the simulated PLC reading RESULT_VALID with that part's
RESULT_SEQ (its poll period, 5 ms, included). The simulated exposure (the projected
sequence: patterns x period) is physics, the same on a real station; it is stated and
the latency is also given without it. The simulated rendering (ray casting, in its own
process) is part of the acquisition time here and absent on a real station.
Prints figures; asserts nothing.
"""
from __future__ import annotations

import asyncio
import collections
import os
import statistics
import tempfile
import time
from pathlib import Path

from packscan.station.build import build_line, load_config
from packscan.web.bridge import WebBridge
from packscan.web.settings import WebSettings
from packscan.web.view import station_view
from tests.system.simline import POSIX_BINARY, sim_config
from tests.system.webdriver import CHROMIUM, chromium

SUSTAINED_RATE = 120.0
SUSTAINED_PARTS = 80
CAPACITY_PARTS = 60
BROWSERS = 5


def percentile(values, q):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, max(0, round(q / 100 * (len(ordered) - 1))))]


async def run_line(path: Path, parts: int, timeout_s: float, browsers: int = 0, idle: bool = False) -> dict:
    cfg = load_config(str(path))
    results = []
    line = build_line(cfg, plc_sim=True, parts=parts, on_part=lambda r, _: results.append(r))
    drivers = []
    if cfg["web"]["enabled"]:
        bridge = WebBridge(WebSettings.from_config(cfg), station_view(cfg))
        bridge.launch()  # the web process and its browsers are up before the first part
        line.companions.append(bridge)
        drivers = await asyncio.to_thread(open_live_pages, cfg, browsers, idle)
    await line.start()
    try:
        await asyncio.wait_for(line.finished(), timeout_s)
    except asyncio.TimeoutError:
        pass
    readings = list(line.plc_client.readings) if line.plc_client else []
    refused = line.plc.counters.refused_triggers
    listening = sum(bool(d.execute_script("return document.getElementById('part').dataset.seq"))
                    for d in drivers)
    for d in drivers:
        d.quit()
    await line.stop()
    return {"results": results, "readings": readings, "refused": refused, "browsers": listening}


def open_live_pages(cfg: dict, count: int, idle: bool = False) -> list:
    """``count`` headless Chromium browsers on the live page (each its own process),
    in the SCHED_IDLE class with ``idle``."""
    url_file = Path(cfg["storage"]["data_dir"]) / "web.url"
    for _ in range(1200):
        if url_file.is_file():
            break
        time.sleep(0.1)
    drivers = [chromium(idle) for _ in range(count)]
    for d in drivers:
        d.get(url_file.read_text().strip())
    return drivers


def figures(run: dict) -> dict:
    results, readings = run["results"], run["readings"]
    read_at = {r.part_id: r.read_at for r in readings}
    # the first parts warm caches (the world's ray-cast tables, the workers' first
    # calls): rate and latency are steady-state figures, the warm-up is reported apart
    warm = len(results) // 10
    steady = results[warm:]
    latency = [(read_at[r.trigger.part_id] - r.trigger.accepted) * 1000.0
               for r in steady if r.trigger.part_id in read_at]
    warm_latency = [(read_at[r.trigger.part_id] - r.trigger.accepted) * 1000.0
                    for r in results[:warm] if r.trigger.part_id in read_at]
    exposure = results[0].exposure_ms if results else 0.0
    # parts/min trigger to trigger (each part's result follows its trigger by the latency)
    span = steady[-1].trigger.accepted - steady[0].trigger.accepted if len(steady) > 1 else 0.0
    return {
        "parts": len(results),
        "invalid": sum(r.verdict_code == 4 for r in results),
        "rate": (len(steady) - 1) / span * 60.0 if span > 0 else float("nan"),
        "latency": latency, "warm_latency": warm_latency, "exposure": exposure,
        "acquire": statistics.median(r.acquire_ms for r in results) if results else 0.0,
        "measure": statistics.median(r.measure_ms for r in results if r.measurement) if results else 0.0,
        "refused": run["refused"],
        "why": collections.Counter(r.message.split(":")[0] + ": " + r.message.split(":")[-1].strip()
                                   for r in results if r.verdict_code == 4),
    }


def report(name: str, f: dict) -> None:
    lat = f["latency"]
    print(f"{name}: {f['parts']} parts ({f['invalid']} VERDICT 4, {f['refused']} triggers "
          f"refused): {f['rate']:.1f} parts/min")
    if lat:
        med, p99 = statistics.median(lat), percentile(lat, 99)
        print(f"  trigger -> RESULT_VALID: median {med:.0f} ms, p99 {p99:.0f} ms, max {max(lat):.0f} ms"
              f" (n = {len(lat)})")
        print(f"  without the simulated exposure ({f['exposure']:.0f} ms = patterns x period): "
              f"median {med - f['exposure']:.0f} ms, p99 {p99 - f['exposure']:.0f} ms")
    if f["warm_latency"]:
        print(f"  warm-up (first {len(f['warm_latency'])} parts, left out above): trigger -> "
              f"RESULT_VALID " + ", ".join(f"{v:.0f}" for v in f["warm_latency"]) + " ms")
    for why, count in f["why"].most_common(3):
        print(f"  VERDICT 4 x{count}: {why}")
    print(f"  acquisition median {f['acquire']:.0f} ms (sequence, frames rendered by the "
          f"simulated world, matching), measurement median {f['measure']:.0f} ms")


def main() -> None:
    if not POSIX_BINARY.is_file():
        print("bench_line: skipped: firmware posix build missing (make firmware-posix)")
        return
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the "
          f"start (other work on the machine slows every figure); config/sim.toml with its SKUs; simulated PLC "
          f"polling every 5 ms")
    with_browsers = Path(CHROMIUM).is_file()
    with tempfile.TemporaryDirectory(prefix="bench-line-") as tmp:
        tmp = Path(tmp)
        common = {"sim.plc_client.enabled": "true", "sim.plc_client.poll_ms": "5",
                  "logging.level": '"warning"'}
        # each pair of runs: without the web interface, then with it and BROWSERS browsers on
        # the live page (the web process, its pictures and the browsers all share the cores)
        # The browsers stand for panel PCs elsewhere on the network; here they share the
        # line's 2 cores, so they run once in the SCHED_IDLE class (as the web process runs
        # at nice 10) and once as Chromium sets itself (as root it raises some threads to
        # nice -8, above the line).
        web = {"web.enabled": "true"}
        variants = [("", {}, 0, False)] + ([
            (f" + web, {BROWSERS} browsers (idle class) on the live page", web, BROWSERS, True),
            (f" + web, {BROWSERS} browsers (Chromium's own priorities) on the live page", web, BROWSERS, False)]
            if with_browsers else [])
        for label, web, browsers, idle in variants:
            # 600 mm pitch keeps the neighbours out of the camera's 640 mm field
            folder = tmp / f"sustained{browsers}-{idle}"
            folder.mkdir()
            sustained = sim_config(folder, **common, **web,
                                   **{"sim.conveyor.rate_per_min": str(SUSTAINED_RATE),
                                      "sim.conveyor.speed_mm_s": str(SUSTAINED_RATE * 10.0)})
            start = time.perf_counter()
            run = asyncio.run(run_line(sustained, SUSTAINED_PARTS, 60.0 * SUSTAINED_PARTS / SUSTAINED_RATE + 90,
                                       browsers, idle))
            report(f"sustained (conveyor at {SUSTAINED_RATE:.0f}/min){label}", figures(run))
            shown = f"; {run['browsers']} of {browsers} browsers showed parts" if browsers else ""
            print(f"  ({time.perf_counter() - start:.0f} s{shown})")
            folder = tmp / f"capacity{browsers}-{idle}"
            folder.mkdir()
            capacity = sim_config(folder, **common, **web,
                                  **{"sim.conveyor.rate_per_min": "300",
                                     "sim.conveyor.speed_mm_s": "3000"})
            run = asyncio.run(run_line(capacity, CAPACITY_PARTS, 150.0, browsers, idle))
            report(f"capacity (parts triggered as soon as READY){label}", figures(run))
        if not with_browsers:
            print("  (the runs with browsers need Debian chromium and chromium-driver: make setup)")
    print("targets: >= 120 parts/min sustained; p99 <= 300 ms without the simulated exposure; with "
          f"{BROWSERS} browsers on the live page p99 and parts/min within noise of the runs without them")
