"""The simulated line under injected faults, in-process, for the fault tests and the soak.

The line runs inside the real service shell (:class:`packscan.station.service.Daemon`: config
load, SIGHUP reload, stop) with the firmware's posix build as the trigger board and a
:class:`~packscan.plc.SimulatedPlc` as the line PLC, which triggers one part at a time
as soon as READY allows (the conveyor only supplies the parts). A lightweight but
real measurement path: the simulated camera renders at 320 x 200 and the projector
at 640 x 400 (everything else — sequence, board, matching, decoding, measurement,
verdict, PLC, store — is the product's own); captures are not kept.

:func:`check_run` returns every broken guarantee (empty: all held).
"""
from __future__ import annotations

import asyncio
import multiprocessing
import time
from dataclasses import dataclass, field
from pathlib import Path

from packscan.inject import KINDS, FaultInjector, FaultPlan
from packscan.plc import SimulatedPlc
from packscan.station.build import build_line, load_config
from packscan.station.service import Daemon
from packscan.store import ResultStore

from .simline import sim_config

LIGHT = {"sim.rig.camera_size": "[320, 200]", "cameras.size": "[320, 200]",
         "sim.rig.projector_size": "[640, 400]", "sim.conveyor.rate_per_min": "1.0",
         "logging.per_part": "false", "logging.level": '"error"',
         "cameras.frame_timeout_ms": "2000", "storage.keep_captures": '"none"',
         "cycle.sequence_timeout_ms": "1000"}
DEVICE_FAULT_BIT = 1 << 5  # VERDICT_REASONS bit 5: device fault during acquisition


@dataclass
class Part:
    index: int
    part_id: int
    verdict: int
    reasons: int
    fault_code: int
    message: str


@dataclass
class Run:
    parts: list[Part] = field(default_factory=list)      # in presentation order
    readings: list[tuple[int, int, int]] = field(default_factory=list)  # PLC: seq, part id, verdict
    stored: list[dict] = field(default_factory=list)
    chain_ok: bool = False
    injector: FaultInjector | None = None
    plc_refused: int = 0
    rss_kb: list[tuple[int, int]] = field(default_factory=list)  # (parts, kB) samples
    seconds: float = 0.0


def rss_kb() -> int:
    """Resident memory of this process and its children (measurement pool, world)."""
    total = 0
    for pid in ["self"] + [str(p.pid) for p in multiprocessing.active_children()]:
        try:
            for line in Path(f"/proc/{pid}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1])
        except OSError:
            pass
    return total


async def run_with_faults(tmp_path: Path, parts: int, plan: FaultPlan, *, ack_timeout_s=1.0,
                          changes: dict | None = None, progress=None, rss_every: int = 0) -> Run:
    path = sim_config(tmp_path, **{**LIGHT, **(changes or {})})
    out = Run()
    holder: dict = {}

    def on_part(result, _truth):
        out.parts.append(Part(result.trigger.index, result.part_id, result.verdict_code,
                              result.reasons, result.fault_code, result.message[:120]))

    def build(cfg):
        line = build_line(cfg, plc_sim=False, on_part=on_part)
        line.supervisor.ack_timeout_s = ack_timeout_s
        holder["injector"] = FaultInjector(line, plan, daemon=daemon, config_path=str(path)).install()
        return line

    daemon = Daemon(str(path), load_config, build)
    service = asyncio.create_task(daemon.run())
    start = time.monotonic()
    try:
        while daemon.line is None or not daemon.line.cycle.healthy:
            if service.done():
                service.result()
                raise AssertionError("the daemon stopped before it was ready")
            await asyncio.sleep(0.05)
        line, injector = daemon.line, holder["injector"]
        out.injector = injector
        plc = SimulatedPlc("127.0.0.1", line.plc.port, poll_s=0.005, ack_timeout_s=5.0)
        injector.plc_client = plc
        await plc.start()
        try:
            i = 0
            deadline = None
            while i < parts or not injector._settled():  # recovery needs a part after it
                if i >= parts:
                    deadline = deadline or time.monotonic() + 60.0 + plan.duration_s
                    if time.monotonic() > deadline:
                        break
                part = line.conveyor.part(i)
                line.conveyor.ensure_prepared(part)
                recipe = line.recipes.recipes.get(part.sku)
                if not await plc.trigger(part.part_id, recipe.index if recipe else 0,
                                         ready_timeout_s=120.0):
                    out.plc_refused += 1
                _collect(plc, out)
                if plc._task is not None and plc._task.done():
                    raise AssertionError(f"the simulated PLC stopped: {plc._task.exception()!r}")
                if rss_every and i % rss_every == 0:
                    out.rss_kb.append((i, rss_kb()))
                if progress is not None:
                    progress(i + 1, out)
                i += 1
            deadline = time.monotonic() + 60.0 + plan.duration_s
            while time.monotonic() < deadline and not (
                    line.cycle.presented == line.cycle._next_index
                    and len(out.readings) >= line.cycle.presented and injector._settled()):
                await asyncio.sleep(0.05)
                _collect(plc, out)
        finally:
            await plc.stop()
            _collect(plc, out)
        if rss_every:
            out.rss_kb.append((parts, rss_kb()))
    finally:
        daemon.stop("test done")
        await asyncio.wait_for(service, 120)
    out.seconds = time.monotonic() - start
    store = ResultStore(Path(tmp_path) / "data", readonly=True)
    try:
        out.stored = store.query()
        out.chain_ok = store.verify() == (True, None)
    finally:
        store.close()
    return out


def _collect(plc: SimulatedPlc, out: Run) -> None:
    """Keep what the PLC read in compact form (the soak must not grow by its readings)."""
    for r in plc.readings:
        out.readings.append((r.seq, r.part_id, r.verdict))
    plc.readings.clear()


def check_run(run: Run) -> list[str]:
    """Every broken guarantee of the run, one line each."""
    problems = []
    parts = run.parts
    n = len(parts)
    if [p.index for p in parts] != list(range(n)):
        problems.append("results are not one per accepted trigger in trigger order")
    if len(run.readings) != n:
        problems.append(f"the PLC read {len(run.readings)} results for {n} parts")
    seqs = [s for s, _, _ in run.readings]
    gaps = [(a, b) for a, b in zip(seqs, seqs[1:]) if (b - a) % 65536 != 1]
    if gaps:
        problems.append(f"RESULT_SEQ not consecutive (missing or duplicated) at {gaps[:5]}")
    plc_view = [(pid, v) for _, pid, v in run.readings]
    daemon_view = [(p.part_id, p.verdict) for p in parts]
    if plc_view != daemon_view:
        at = next((i for i, (a, b) in enumerate(zip(plc_view, daemon_view)) if a != b),
                  min(len(plc_view), len(daemon_view)))
        problems.append(f"the PLC's PART_ID/VERDICT sequence differs from the daemon's results "
                        f"from result {at}: PLC {plc_view[at:at + 3]}, daemon {daemon_view[at:at + 3]}")
    stored = run.stored
    if len(stored) != n:
        problems.append(f"{len(stored)} results stored for {n} parts")
    if [r["id"] for r in stored] != list(range(1, len(stored) + 1)):
        problems.append("stored result ids are not consecutive")
    if [(r["sequence"], r["part_id"], r["verdict"]) for r in stored] != \
            [(p.index, p.part_id, p.verdict) for p in parts]:
        problems.append("stored results differ from the presented ones (lost, duplicated "
                        "or misattributed)")
    if not run.chain_ok:
        problems.append("the stored hash chain does not verify")
    faulted = run.injector.faulted if run.injector else {}
    for p in parts:
        if p.index in faulted:
            if p.verdict != 4 or not p.reasons & DEVICE_FAULT_BIT:
                problems.append(f"part {p.index} hit by {faulted[p.index]} got VERDICT "
                                f"{p.verdict}, reasons {p.reasons:#x}")
        elif p.verdict not in (1, 2, 3):
            problems.append(f"part {p.index} (no fault injected) not judged: VERDICT "
                            f"{p.verdict}: {p.message}")
    for inj in (run.injector.injections if run.injector else []):
        if not inj.fault_seen:
            problems.append(f"{inj.kind} at part {inj.index}: FAULT_CODE {inj.code} never shown")
        if inj.recovery_s() is None:
            problems.append(f"{inj.kind} at part {inj.index}: no recovery seen")
        lasted = (inj.fault_cleared or inj.cleared or inj.started) - inj.started
        if len(inj.beats) >= 2 and lasted > 0.5 and inj.beats[0] == inj.beats[-1]:
            problems.append(f"{inj.kind} at part {inj.index}: HEARTBEAT did not count "
                            f"during {lasted:.1f} s")
        if KINDS[inj.kind].hits_parts and not inj.parts:
            problems.append(f"{inj.kind} at part {inj.index}: hit no part")
    return problems


def recovery_table(run: Run) -> list[str]:
    """Markdown rows: kind, injected, parts hit, FAULT_CODE shown, recovery median/max."""
    rows = ["| fault | code | injected | parts hit | code shown | recovery median s | max s |",
            "|---|---|---|---|---|---|---|"]
    injections = run.injector.injections if run.injector else []
    for name, kind in KINDS.items():
        mine = [i for i in injections if i.kind == name]
        times = sorted(t for t in (i.recovery_s() for i in mine) if t is not None)
        med = f"{times[len(times) // 2]:.2f}" if times else "-"
        top = f"{times[-1]:.2f}" if times else "-"
        rows.append(f"| {name} | {int(kind.code)} | {len(mine)} | {sum(len(i.parts) for i in mine)} "
                    f"| {sum(i.fault_seen for i in mine)}/{len(mine)} | {med} | {top} |")
    return rows


def one_fault(tmp_path: Path, kind: str, *, parts: int = 8, at: int = 2,
              duration_s: float = 1.5, **kw) -> Run:
    """Run ``parts`` parts (more if the fault has not recovered by then) with ``kind`` injected at part ``at`` (or the first part after
    it); assert every common guarantee (:func:`check_run`) and that the fault was
    injected once; returns the run for the fault's own assertions."""
    from .simline import need_posix_board, run

    need_posix_board()
    result = run(run_with_faults(tmp_path, parts, FaultPlan(schedule={at: kind},
                                                            duration_s=duration_s), **kw), 400)
    problems = check_run(result)
    assert not problems, "\n".join(problems)
    injections = result.injector.injections
    assert [i.kind for i in injections] == [kind]
    assert injections[0].fault_seen and injections[0].recovery_s() is not None
    return result


def faulted_parts(run: Run) -> list[Part]:
    return [p for p in run.parts if p.index in run.injector.faulted]
