"""Helpers for the web tests and bench: the simulated line with its web interface as a
``packscan run`` process, its users, and headless Chromium driven by Selenium.

Selenium (PyPI) drives Debian's ``chromium`` through Debian's ``chromium-driver``, both
given by path, so no driver or browser is ever downloaded; the flags keep Chromium off
the network (no background requests, no component updates) and run it as root.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from tests.system.simline import ROOT, need_posix_board, sim_config

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
CHROMIUM_FLAGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--disable-dev-shm-usage", "--window-size=1300,1000")
PASSWORD = "line-password-1"
USERS = {"op": "operator", "maint": "maintenance", "qa": "qa", "admin": "admin", "lockme": "operator"}


def need_browser() -> None:
    for path in (CHROMIUM, CHROMEDRIVER):
        if not Path(path).is_file():
            pytest.skip(f"{path} missing (Debian chromium and chromium-driver: make setup installs them)")
    try:
        import selenium  # noqa: F401
    except ImportError:
        pytest.skip("selenium is not installed (daemon[test])")


def _idle() -> None:
    os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))


def chromium(idle: bool = False):
    """A headless Chromium (Selenium WebDriver) with its own empty profile. ``idle``: the
    driver and every browser process and thread under it run in Linux's SCHED_IDLE
    class (only on a core nothing else wants; Chromium, run as root, raises some of its
    threads' priority above the line's otherwise)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in CHROMIUM_FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={tempfile.mkdtemp(prefix='packscan-chromium-')}")
    os.environ.setdefault("SE_OFFLINE", "true")  # Selenium Manager must not look for drivers online
    service = Service(CHROMEDRIVER, popen_kw={"preexec_fn": _idle} if idle else {})
    return webdriver.Chrome(service=service, options=options)


def packscan(*args: str, stdin: str | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "packscan", *args], input=stdin, text=True,
                          capture_output=True, cwd=ROOT, timeout=120)


class Station:
    """``packscan run --forever`` of a sim config with the web interface on a free port."""

    def __init__(self, tmp: Path, **changes: str):
        need_posix_board()
        self.tmp = tmp
        self.config = sim_config(tmp, **{"web.enabled": "true", "sim.plc_client.enabled": "true",
                                         "logging.per_part": "false", **changes})
        self.data = tmp / "data"
        self.log = tmp / "run.log"
        self.process: subprocess.Popen | None = None
        self.url = ""

    def add_users(self, users: dict[str, str] = USERS) -> None:
        for name, role in users.items():
            done = packscan("user", "add", name, "--role", role, "--config", str(self.config),
                            "--password-stdin", stdin=PASSWORD + "\n")
            assert done.returncode == 0, done.stderr

    def start(self, timeout_s: float = 300.0) -> str:
        self.process = subprocess.Popen([sys.executable, "-m", "packscan", "run", "--config", str(self.config),
                                         "--forever"], cwd=ROOT, stdout=self.log.open("w"),
                                        stderr=subprocess.STDOUT, start_new_session=True)
        deadline = time.monotonic() + timeout_s
        url_file = self.data / "web.url"
        while time.monotonic() < deadline:
            if url_file.is_file():
                self.url = url_file.read_text().strip()
                return self.url
            if self.process.poll() is not None:
                raise AssertionError(f"packscan run ended: {self.log.read_text()[-2000:]}")
            time.sleep(0.5)
        raise AssertionError(f"no web interface within {timeout_s:g} s: {self.log.read_text()[-2000:]}")

    def stop(self) -> None:
        if self.process is None:
            return
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGINT)
            try:
                self.process.wait(60)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait(10)
        self.process = None


def keep_screenshot(driver, path: Path) -> Path:
    """Save a screenshot (``PACKSCAN_SCREENSHOTS``, if set, gets a copy to look at)."""
    driver.save_screenshot(str(path))
    folder = os.environ.get("PACKSCAN_SCREENSHOTS")
    if folder:
        Path(folder).mkdir(parents=True, exist_ok=True)
        shutil.copy(path, Path(folder) / path.name)
    return path
