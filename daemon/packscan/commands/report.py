"""``packscan report``: the batch report an inspector can check, from the results store.

    packscan report --sku S --from T1 [--to T2] --out report.pdf|report.html
                    [--data DIR] [--recipes FILE] [--verification FILE] [--worst N]

T1, T2 as for ``packscan results`` (ISO date or time, a span back from now such as 8h,
or unix seconds); T2 defaults to now. The report covers the SKU's results with
T1 <= time < T2: station identity, calibration and self-check status over the period,
the recipe with its edition, rules and sources, counts by verdict, the distribution of
the void ratio with its limit, the worst parts with their pictures (kept captures), the
measurement uncertainty, a signature block, and the hash of every covered result. Page
one says so when the store's hash chain is broken, a covered result does not match its
hash, or a self-check failed or was stale in the period. The store is opened read-only.
"""
from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

from ..config.recipes import load_recipes
from ..errors import PackscanError
from ..store import ResultStore
from .judge import DEFAULT_RECIPES
from .reporting import document, html
from .reporting.batch import gather, period_text
from .results import DEFAULT_DATA, parse_time

FORMATS = (".pdf", ".html")


def write_report(out: Path, data: bytes) -> None:
    """Atomically: a reader never sees half a report."""
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def render(report, suffix: str) -> bytes:
    sections = document.build(report)
    footer = f"packscan batch report · {report.sku} · {period_text(report)}"
    if suffix == ".pdf":
        from .reporting import pdf  # fpdf2, Pillow and fontTools: imported only to write a PDF

        return pdf.render(sections, footer)
    return html.render(sections, footer)


def _handler(args) -> int:
    out = Path(args.out)
    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        raise PackscanError(f"report: --out: {args.out}: unknown format (allowed: .pdf, .html)")
    if not out.parent.is_dir():
        raise PackscanError(f"report: --out: {out.parent} is not a folder")
    if args.worst < 0:
        raise PackscanError(f"report: --worst: {args.worst} must be >= 0")
    now = time.time()
    since = parse_time(args.since, "--from", now)
    until = parse_time(args.until, "--to", now) if args.until else now
    if until <= since:
        raise PackscanError(f"report: --to must be after --from ({args.until} <= {args.since})")
    book = load_recipes(args.recipes)
    verification = Path(args.verification) if args.verification else Path(args.data) / "verification.json"
    store = ResultStore(args.data, readonly=True)
    try:
        report = gather(store, book, args.sku, since, until, verification=verification,
                        worst=args.worst, now=now)
    finally:
        store.close()
    write_report(out, render(report, suffix))
    state = "; ".join(report.warnings) if report.warnings else "chain verified, self-checks ok"
    print(f"{out}: {len(report.results)} results of {args.sku}, {period_text(report)}: {state}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("report", help="batch report (PDF or HTML) of a SKU over a period",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--sku", required=True, help="the recipe whose results are reported")
    p.add_argument("--from", dest="since", required=True, metavar="T1", help="first time covered")
    p.add_argument("--to", dest="until", metavar="T2", help="end of the period, not included (default now)")
    p.add_argument("--out", required=True, metavar="FILE", help="report.pdf or report.html")
    p.add_argument("--data", default=DEFAULT_DATA,
                   help=f"data folder (default: $PACKSCAN_DATA or {DEFAULT_DATA})")
    p.add_argument("--recipes", default=DEFAULT_RECIPES, metavar="FILE",
                   help=f"recipes file (default {DEFAULT_RECIPES})")
    p.add_argument("--verification", metavar="FILE",
                   help="the last self-check's record (default: verification.json in the data folder)")
    p.add_argument("--worst", type=int, default=6, metavar="N", help="worst parts shown (default 6)")
    p.set_defaults(func=_handler)
