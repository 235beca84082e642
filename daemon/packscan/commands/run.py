"""``packscan run --config FILE [--parts N | --forever] [--no-plc-sim] [--inject ...]``: run the daemon.

On ``config/sim.toml`` this is the whole simulated line (``make run``). One line per
part — id, SKU, L x W x H, Vn, void ratio, limit, verdict, cycle time and, on the
simulated line, the error against the truth — and, after a bounded run, a summary
with accuracy and throughput. Ctrl-C stops cleanly (parts in flight still get their
results); a second Ctrl-C stops at once. A bad config is refused before anything
starts: every problem on stderr, exit status 2.
"""
from __future__ import annotations

import asyncio
import statistics
import sys
import time

from ..capture import truth_box
from ..config.schema import ConfigError

DEFAULT_PARTS = 20
VERDICT_NAMES = {0: "none", 1: "PASS", 2: "FAIL", 3: "CHECK", 4: "NO-MEAS"}


def _box(measurement: dict | None) -> dict | None:
    return (measurement or {}).get("box") if measurement else None


def box_errors(result) -> tuple[float, float, float] | None:
    """Measured minus true (length, width, height) in mm, or None."""
    measured, true = _box(result.measurement), truth_box(result.truth)
    if not measured or not true:
        return None
    return tuple(float(measured[k]) - float(true[k]) for k in ("length", "width", "height"))


def format_part(result, truth_verdict: str | None = None) -> str:
    """The live line of one part."""
    t = result.trigger
    v = result.verdict or {}
    sku = v.get("sku") or "-"
    box = _box(result.measurement)
    dims = (f"{box['length']:6.1f} x {box['width']:5.1f} x {box['height']:5.1f} mm"
            f"  Vn {box['volume'] / 1000.0:7.1f} cm3" if box else f"{'(no measurement)':>42}")
    ratio = v.get("void_ratio")
    limit = v.get("limit")
    unc = v.get("uncertainty")
    figures = (f"void {ratio:5.1f} %" if ratio is not None else "void    - ") + \
        (f" limit {limit:4.1f} %" if limit is not None else " limit   - ") + \
        (f" ±{unc:3.1f}" if unc is not None else "     ")
    line = (f"#{t.index + 1:<4d} part {t.part_id:5d} {sku:<16.16s} {dims}  {figures}  "
            f"{VERDICT_NAMES.get(result.verdict_code, '?'):<7s} {result.cycle_ms:6.0f} ms")
    err = box_errors(result)
    if err is not None:
        line += f"  err L{err[0]:+.2f} W{err[1]:+.2f} H{err[2]:+.2f} mm"
    if truth_verdict:
        line += f"  truth {truth_verdict}"
    if result.verdict_code == 4:
        line += f"  ({result.message or ', '.join(v.get('reasons', []))})"
    return line


class Summary:
    """Accuracy and throughput of a run, from the presented results."""

    def __init__(self):
        self.results = []
        self.truth_verdicts: list[str | None] = []
        self.started = time.monotonic()

    def add(self, result, truth_verdict: str | None) -> None:
        self.results.append(result)
        self.truth_verdicts.append(truth_verdict)

    def lines(self) -> list[str]:
        n = len(self.results)
        if not n:
            return ["no parts inspected"]
        first = min(r.trigger.accepted for r in self.results)
        last = max(r.presented for r in self.results)
        counts = {name: sum(r.verdict_code == code for r in self.results)
                  for code, name in VERDICT_NAMES.items() if code}
        span = max(r.trigger.accepted for r in self.results) - first
        out = [f"parts {n}: " + ", ".join(f"{k} {v}" for k, v in counts.items()),
               f"throughput {(n - 1) / span * 60.0:.1f} parts/min (trigger to trigger over "
               f"{span:.1f} s; all results in {last - first:.1f} s)" if n > 1 and span > 0
               else "throughput: one part only"]
        cycle = sorted(r.cycle_ms for r in self.results)
        out.append(f"cycle (trigger accepted -> result) median {statistics.median(cycle):.0f} ms, "
                   f"max {cycle[-1]:.0f} ms")
        measured = [r for r in self.results if r.measurement is not None]
        if measured:
            out.append(f"  of which acquisition median "
                       f"{statistics.median(r.acquire_ms for r in measured):.0f} ms (the projected "
                       f"sequence itself {measured[0].exposure_ms:.0f} ms), measurement median "
                       f"{statistics.median(r.measure_ms for r in measured):.0f} ms")
        errors = [e for e in (box_errors(r) for r in self.results) if e is not None]
        if errors:
            for i, axis in enumerate(("length", "width", "height")):
                values = [abs(e[i]) for e in errors]
                out.append(f"error {axis:<6s} mean |e| {statistics.fmean(values):.2f} mm, "
                           f"max {max(values):.2f} mm ({len(values)} parts)")
        judged = [(r, tv) for r, tv in zip(self.results, self.truth_verdicts)
                  if tv in ("pass", "fail") and r.verdict_code in (1, 2)]
        if judged:
            agree = sum((r.verdict_code == 1) == (tv == "pass") for r, tv in judged)
            out.append(f"verdicts agreeing with the truth's {agree}/{len(judged)} "
                       f"(parts with a pass/fail verdict)")
        return out


def _handler(args) -> int:
    from ..inject import FaultInjector, FaultPlan, injection_config
    from ..station.build import build_line, load_config
    from ..station.service import Daemon, setup_logging

    try:
        cfg = load_config(args.config)
        faults = FaultPlan.from_config(cfg, args.inject)  # [faults] and --inject
    except ConfigError as err:
        for line in err.errors:
            print(line, file=sys.stderr)
        print(f"packscan: {args.config}: refusing to start ({len(err.errors)} problem(s))",
              file=sys.stderr)
        return 2
    setup_logging(cfg["logging"]["level"], cfg["logging"]["format"])
    parts = None if args.forever else (args.parts or DEFAULT_PARTS)
    summary = Summary()

    per_part = cfg["logging"]["per_part"]

    def show(result, truth_verdict):
        summary.add(result, truth_verdict)
        if per_part:
            print(format_part(result, truth_verdict), flush=True)

    config_path, cleanup = injection_config(args.config, faults)

    def build(config):
        line = build_line(config, plc_sim=not args.no_plc_sim, parts=parts, on_part=show)
        if config["web"]["enabled"]:
            from ..web.bridge import WebBridge
            from ..web.settings import WebSettings
            from ..web.view import station_view

            line.companions.append(WebBridge(WebSettings.from_config(config), station_view(config),
                                             reload=daemon.reload,
                                             counters=lambda: (daemon.reloads_ok, daemon.reloads_refused)))
        if faults.active:
            FaultInjector(line, faults, daemon=daemon, config_path=config_path).install()
        return line

    daemon = Daemon(config_path, load_config, build)
    try:
        asyncio.run(daemon.run())
    except ConfigError as err:
        for line in err.errors:
            print(line, file=sys.stderr)
        return 2
    except (KeyboardInterrupt, asyncio.CancelledError):
        pass
    finally:
        cleanup()
    print("--- summary ---")
    for line in summary.lines():
        print(line)
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser("run", help="run the inspection daemon (the simulated "
                                   "line on config/sim.toml)", description=__doc__.splitlines()[0])
    parser.add_argument("--config", required=True, help="appliance or sim config (TOML)")
    count = parser.add_mutually_exclusive_group()
    count.add_argument("--parts", type=int, metavar="N",
                       help=f"stop after N parts (default {DEFAULT_PARTS})")
    count.add_argument("--forever", action="store_true", help="run until stopped (service)")
    parser.add_argument("--no-plc-sim", action="store_true",
                        help="no built-in simulated PLC client: a real PLC or mbpoll drives it")
    parser.add_argument("--inject", metavar="KIND:RATE,...",
                        help="simulated line only: inject faults, each KIND with probability "
                        "RATE per part (overrides [faults]); kinds: `packscan faults --kinds`")
    parser.set_defaults(func=_handler)
