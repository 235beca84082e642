"""``packscan results``: export stored results, or check their hash chain.

    packscan results [--data DIR] [--since T] [--until T] [--csv | --json] [--verify]

T is an ISO date or time (``2026-12-12``, ``2026-12-12T08:00``, local time unless it
names a zone), a span back from now (``90s``, ``30m``, ``8h``, ``7d``) or unix seconds.
``--verify`` checks every stored row's hash chain and exits 1 when it is broken, naming
the first bad row. The store is opened read-only, so this is safe while the daemon runs.
"""
from __future__ import annotations

import csv
import datetime as dt
import json
import os
import re
import sys
import time

from ..errors import PackscanError
from ..plc.registers import VerdictCode
from ..store import ResultStore

DEFAULT_DATA = os.environ.get("PACKSCAN_DATA", "/var/lib/packscan")
_SPAN = re.compile(r"^(\d+(?:\.\d+)?)\s*([smhd])$")
_SPAN_SECONDS = {"s": 1, "m": 60, "h": 3600, "d": 86400}
_CSV_FIELDS = ("id", "time_utc", "part_id", "sequence", "recipe", "recipe_index", "verdict",
               "reasons", "fault_code", "cycle_ms", "source")


def parse_time(text: str, option: str = "--since", now: float | None = None) -> float:
    """Unix seconds for ``text`` (see the module docstring); one-line error otherwise."""
    text = text.strip()
    now = time.time() if now is None else now
    match = _SPAN.match(text)
    if match:
        return now - float(match.group(1)) * _SPAN_SECONDS[match.group(2)]
    try:
        return float(text)
    except ValueError:
        pass
    try:
        when = dt.datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise PackscanError(f"{option}: {text!r} is not a time (allowed: ISO date/time such "
                            f"as 2026-12-12T08:00, a span such as 30m, 8h, 7d, or unix "
                            f"seconds)") from None
    return when.timestamp()  # naive = local time


def _verdict_name(code) -> str:
    try:
        return VerdictCode(code).name.lower()
    except (ValueError, TypeError):
        return str(code)


def _reasons_text(reasons) -> str:
    if isinstance(reasons, list):
        return ";".join(str(r) for r in reasons)
    return "" if reasons is None else str(reasons)


def _write_csv(rows: list[dict], out) -> None:
    figure_names = sorted({k for r in rows for k in (r["figures"] or {})})
    writer = csv.writer(out)
    writer.writerow(list(_CSV_FIELDS) + figure_names + ["hash"])
    for r in rows:
        base = [_reasons_text(r[f]) if f == "reasons" else r[f] for f in _CSV_FIELDS]
        figures = r["figures"] or {}
        writer.writerow(base + [figures.get(k) for k in figure_names] + [r["hash"]])


def _fmt(value, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def _write_table(rows: list[dict], out) -> None:
    out.write(f"{'id':>7} {'time (UTC)':<23} {'part':>6} {'seq':>6} {'recipe':<14} "
              f"{'verdict':<14} {'void %':>7} {'limit %':>7} {'cycle ms':>8}\n")
    for r in rows:
        f = r["figures"] or {}
        out.write(f"{r['id']:>7} {r['time_utc'][:23]:<23} {_fmt(r['part_id'], 'd'):>6} "
                  f"{_fmt(r['sequence'], 'd'):>6} {str(r['recipe'] or '-')[:14]:<14} "
                  f"{_verdict_name(r['verdict']):<14} {_fmt(f.get('void_ratio'), '.1f'):>7} "
                  f"{_fmt(f.get('void_limit'), '.1f'):>7} {_fmt(r['cycle_ms'], '.0f'):>8}\n")
    out.write(f"{len(rows)} results\n")


def _handler(args) -> int:
    since = parse_time(args.since, "--since") if args.since else None
    until = parse_time(args.until, "--until") if args.until else None
    store = ResultStore(args.data, readonly=True)
    try:
        if args.verify:
            ok, bad, message, _ = store.verify_detail()
            print(message if ok else f"chain BROKEN at row {bad}: {message}")
            return 0 if ok else 1
        rows = store.query(since=since, until=until)
    finally:
        store.close()
    if args.json:
        json.dump(rows, sys.stdout, indent=1)
        sys.stdout.write("\n")
    elif args.csv:
        _write_csv(rows, sys.stdout)
    else:
        _write_table(rows, sys.stdout)
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser("results", help="export stored results or verify them",
                                   description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", default=DEFAULT_DATA,
                        help=f"data folder (default: $PACKSCAN_DATA or {DEFAULT_DATA})")
    parser.add_argument("--since", help="only results at or after T")
    parser.add_argument("--until", help="only results before T")
    fmt = parser.add_mutually_exclusive_group()
    fmt.add_argument("--csv", action="store_true", help="CSV, one row per result")
    fmt.add_argument("--json", action="store_true", help="a JSON array of results")
    fmt.add_argument("--verify", action="store_true",
                     help="check the hash chain (exit 1 when broken)")
    parser.set_defaults(func=_handler)
