"""The web interface with 100,000 stored results: how long each page takes to load in
headless Chromium (navigation start to the load event, the server's work included),
and a CSV export of all of them.

The results are written straight into a results store (realistic records: figures,
the verdict object, reasons; four SKUs over seven days), then ``packscan web`` serves
that data folder alone (no daemon). Each page is loaded 3 times; median and max are
printed. Target: every page under 1 s. Prints figures; asserts nothing.
"""
from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from packscan.store import ResultStore
from tests.system.simline import ROOT, sim_config
from tests.system.webdriver import CHROMEDRIVER, CHROMIUM, PASSWORD, chromium, packscan

RESULTS = 100_000
SKUS = ("TEA-GIFT-250", "MOONCAKE-4x100", "CANDY-20x5", "GIFT-TEA-CANDY")
PAGES = ("/", "/results", "/results?page=1000", "/results?sku=CANDY-20x5&verdict=2", "/results/50000",
         "/stats", "/stats?by=sku", "/faults", "/station", "/audit")


def fill(data: Path, n: int) -> float:
    """``n`` results over the last seven days; returns seconds taken."""
    start = time.perf_counter()
    rng = np.random.default_rng(7)
    now = time.time()
    times = np.sort(now - rng.uniform(0, 7 * 86400, n))
    with ResultStore(data) as store:
        store._conn.execute("PRAGMA synchronous=OFF")  # bench set-up only: a real store syncs every row
        for i, t in enumerate(times):
            sku = SKUS[i % 4]
            limit = 70.0 if sku == "CANDY-20x5" else 30.0
            ratio = float(rng.normal(limit - 4.0, 2.0))
            verdict = 1 if ratio < limit - 0.8 else (2 if ratio > limit + 0.8 else 3)
            figures = {"length_mm": float(rng.normal(240, 0.3)), "width_mm": float(rng.normal(160, 0.3)),
                       "height_mm": float(rng.normal(130, 0.1)), "box_volume_mm3": 4.99e6, "void_ratio": ratio,
                       "void_limit": limit, "void_uncertainty": 0.8, "acquire_ms": 300.0, "measure_ms": 500.0}
            reasons = [] if verdict == 1 else ["void_ratio_over_limit" if verdict == 2 else "void_ratio_within_uncertainty"]
            store.append({"time": float(t), "part_id": i + 1, "sequence": i, "recipe": sku, "recipe_index": i % 4,
                          "verdict": verdict, "reasons": reasons, "figures": figures, "cycle_ms": 1000.0,
                          "fault_code": 0, "source": "plc",
                          "verdict_json": {"sku": sku, "result": ["pass", "fail", "indeterminate"][verdict - 1],
                                           "void_ratio": ratio, "limit": limit, "uncertainty": 0.8,
                                           "reasons": reasons, "notes": [], "guard_band": True,
                                           "edition": "2021", "formula": "X = (Vn - k V0) / Vn"},
                          "box": {"length": figures["length_mm"], "width": figures["width_mm"],
                                  "height": figures["height_mm"], "center": [0, 0, 65], "yaw_deg": 3.0}})
    return time.perf_counter() - start


def load_ms(driver, url: str) -> float:
    driver.get(url)
    return float(driver.execute_script(
        "const n = performance.getEntriesByType('navigation')[0]; return n.loadEventEnd - n.startTime;"))


def main() -> None:
    if not (Path(CHROMIUM).is_file() and Path(CHROMEDRIVER).is_file()):
        print("bench_web: skipped: Debian chromium and chromium-driver are not installed (make setup)")
        return
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start")
    with tempfile.TemporaryDirectory(prefix="bench-web-") as tmp:
        tmp = Path(tmp)
        config = sim_config(tmp, **{"web.enabled": "true", "web.port": "0"})
        print(f"writing {RESULTS:,} results: {fill(tmp / 'data', RESULTS):.0f} s, "
              f"{(tmp / 'data' / 'results.sqlite3').stat().st_size / 1e6:.0f} MB")
        packscan("user", "add", "admin", "--role", "admin", "--config", str(config), "--password-stdin",
                 stdin=PASSWORD + "\n")
        server = subprocess.Popen([sys.executable, "-m", "packscan", "web", "--config", str(config)], cwd=ROOT,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        driver = None
        try:
            url_file = tmp / "data" / "web.url"
            for _ in range(600):
                if url_file.is_file():
                    break
                time.sleep(0.2)
            url = url_file.read_text().strip().rstrip("/")
            driver = chromium()
            driver.get(url + "/login")
            driver.find_element("id", "user").send_keys("admin")
            driver.find_element("id", "password").send_keys(PASSWORD)
            driver.find_element("id", "login").click()
            worst = 0.0
            for page in PAGES:
                times = [load_ms(driver, url + page) for _ in range(3)]
                worst = max(worst, max(times))
                print(f"  {page:<40s} median {statistics.median(times):6.0f} ms, max {max(times):6.0f} ms")
            start = time.perf_counter()
            text = driver.execute_async_script("""
                const done = arguments[0];
                const body = new URLSearchParams({csrf: document.body.dataset.csrf});
                fetch('/export.csv', {method: 'POST', body}).then((r) => r.text()).then(done);""")
            print(f"  CSV export of every result: {text.count(chr(10)) - 1:,} rows, {len(text) / 1e6:.1f} MB in "
                  f"{time.perf_counter() - start:.1f} s")
            print(f"slowest page load {worst:.0f} ms with {RESULTS:,} stored results (target: under 1000 ms)")
        finally:
            if driver is not None:
                driver.quit()
            server.terminate()
            server.wait(30)
