"""Batch report of 1,000 results: time to render the PDF and the HTML, pages, size, and
whether every listed hash verifies against the store.

    python -m tests.bench report                      # a synthetic 1,000-result store
    python -m tests.bench.bench_report DATA SKU [RECIPES]  # a station's (e.g. simulated) store

The PDF is also turned into PNG pages with pdftoppm (Debian poppler-utils) when it is
installed, to look at them (their folder is printed).
"""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from packscan.cli import main as cli
from packscan.commands.reporting.batch import belongs
from packscan.config.recipes import load_recipes
from packscan.store import ResultStore
from tests.bench.batch_store import build_store

ROOT = Path(__file__).resolve().parents[2]
HASH = re.compile(r"\b[0-9a-f]{64}\b")


def timed_report(data: Path, sku: str, out: Path, recipes: str) -> float:
    """Seconds of one ``packscan report`` run in this process (parse, gather, render, write)."""
    start = time.perf_counter()
    code = cli(["report", "--sku", sku, "--from", "0", "--out", str(out), "--data", str(data),
                "--recipes", recipes])
    if code:
        raise RuntimeError(f"packscan report exited {code}")
    return time.perf_counter() - start


def check_hashes(data: Path, sku: str, recipes: str, text: str) -> tuple[int, bool]:
    """(results listed, every one equal to the store's hash of that result and the chain ok)."""
    recipe = load_recipes(recipes).recipes.get(sku)
    store = ResultStore(data, readonly=True)
    try:
        ok = store.verify()[0]
        stored = [r["hash"] for r in store.query() if belongs(r, sku, recipe)]
    finally:
        store.close()
    listed = HASH.findall(text.split("Every covered result")[-1])[1:]  # [0]: the digest
    return len(listed), ok and listed == stored


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    recipes = argv[2] if len(argv) > 2 else str(ROOT / "config" / "recipes.toml")
    with tempfile.TemporaryDirectory(prefix="bench-report-") as tmp:
        tmp = Path(tmp)
        if len(argv) >= 2:
            data, sku = Path(argv[0]), argv[1]
        else:
            data, sku = tmp / "data", "TEA-GIFT-250"
            start = time.perf_counter()
            build_store(data, 1000)
            print(f"synthetic store: 1000 results in {time.perf_counter() - start:.1f} s")
        cli(["report", "--sku", sku, "--from", "0", "--out", str(tmp / "warm.html"), "--data", str(data),
             "--recipes", recipes])  # imports and page cache warm
        html_s = timed_report(data, sku, tmp / "report.html", recipes)
        pdf_s = timed_report(data, sku, tmp / "report.pdf", recipes)
        n, ok = check_hashes(data, sku, recipes, (tmp / "report.html").read_text(encoding="utf-8"))
        print(f"HTML: {html_s:.2f} s, {(tmp / 'report.html').stat().st_size / 1e6:.2f} MB; "
              f"{n} result hashes listed, {'all verify against the store' if ok else 'NOT VERIFIED'}")
        pages = "?"
        if shutil.which("pdftotext"):
            text = subprocess.run(["pdftotext", str(tmp / "report.pdf"), "-"], capture_output=True,
                                  text=True).stdout
            n_pdf, ok_pdf = check_hashes(data, sku, recipes, text)
            info = subprocess.run(["pdfinfo", str(tmp / "report.pdf")], capture_output=True, text=True).stdout
            pages = re.search(r"Pages:\s+(\d+)", info).group(1)
            print(f"PDF text: {n_pdf} result hashes, {'all verify' if ok_pdf else 'NOT VERIFIED'}")
        print(f"PDF: {pdf_s:.2f} s (target < 10 s), {pages} pages, "
              f"{(tmp / 'report.pdf').stat().st_size / 1e6:.2f} MB")
        if shutil.which("pdftoppm"):
            pages_dir = Path(tempfile.mkdtemp(prefix="bench-report-pages-"))
            shutil.copy(tmp / "report.pdf", pages_dir / "report.pdf")
            subprocess.run(["pdftoppm", "-r", "70", "-png", str(tmp / "report.pdf"), str(pages_dir / "page")],
                           check=True)
            print(f"pages as PNG (to look at): {pages_dir}")


if __name__ == "__main__":
    main()
