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
from tests.system.simline import POSIX_BINARY, sim_config

SUSTAINED_RATE = 120.0
SUSTAINED_PARTS = 80
CAPACITY_PARTS = 60


def percentile(values, q):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, max(0, round(q / 100 * (len(ordered) - 1))))]


async def run_line(path: Path, parts: int, timeout_s: float) -> dict:
    cfg = load_config(str(path))
    results = []
    line = build_line(cfg, plc_sim=True, parts=parts, on_part=lambda r, _: results.append(r))
    await line.start()
    try:
        await asyncio.wait_for(line.finished(), timeout_s)
    except asyncio.TimeoutError:
        pass
    readings = list(line.plc_client.readings) if line.plc_client else []
    refused = line.plc.counters.refused_triggers
    await line.stop()
    return {"results": results, "readings": readings, "refused": refused}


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
    with tempfile.TemporaryDirectory(prefix="bench-line-") as tmp:
        tmp = Path(tmp)
        common = {"sim.plc_client.enabled": "true", "sim.plc_client.poll_ms": "5",
                  "logging.level": '"warning"'}
        # 600 mm pitch keeps the neighbours out of the camera's 640 mm field
        for sub in ("a", "b"):
            (tmp / sub).mkdir()
        sustained = sim_config(tmp / "a", **common,
                               **{"sim.conveyor.rate_per_min": str(SUSTAINED_RATE),
                                  "sim.conveyor.speed_mm_s": str(SUSTAINED_RATE * 10.0)})
        start = time.perf_counter()
        run = asyncio.run(run_line(sustained, SUSTAINED_PARTS, 60.0 * SUSTAINED_PARTS / SUSTAINED_RATE + 60))
        report(f"sustained (conveyor at {SUSTAINED_RATE:.0f}/min)", figures(run))
        print(f"  ({time.perf_counter() - start:.0f} s)")
        capacity = sim_config(tmp / "b", **common,
                              **{"sim.conveyor.rate_per_min": "300",
                                 "sim.conveyor.speed_mm_s": "3000"})
        run = asyncio.run(run_line(capacity, CAPACITY_PARTS, 120.0))
        report("capacity (parts triggered as soon as READY)", figures(run))
    print("targets: >= 120 parts/min sustained; p99 <= 300 ms without the simulated exposure")
