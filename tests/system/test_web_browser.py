"""The web interface in a real headless browser (Debian's Chromium, driven by Selenium)
on the simulated line: ``packscan run`` with ``web.enabled``, its users made with
``packscan user add``. One line serves every test (module fixture)."""
from __future__ import annotations

import csv
import io
import sqlite3
import time

import pytest

from packscan.store import ResultStore
from tests.system.webdriver import PASSWORD, Station, chromium, keep_screenshot, need_browser

pytestmark = pytest.mark.timeout(600)
WAIT_S = 180.0


@pytest.fixture(scope="module")
def station(tmp_path_factory):
    need_browser()
    line = Station(tmp_path_factory.mktemp("web"))
    line.add_users()
    line.start()
    yield line
    line.stop()


@pytest.fixture(scope="module")
def driver(station):
    browser = chromium()
    yield browser
    browser.quit()


@pytest.fixture
def browser(driver, station):
    driver.delete_all_cookies()
    driver.get(station.url + "login")
    driver.delete_all_cookies()
    return driver


def wait(driver, condition, timeout: float = WAIT_S, what: str = ""):
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(driver, timeout, poll_frequency=0.25).until(lambda d: condition(d), what)


def log_in(driver, url: str, user: str, password: str = PASSWORD) -> None:
    from selenium.webdriver.common.by import By

    driver.get(url + "login")
    driver.find_element(By.ID, "user").send_keys(user)
    driver.find_element(By.ID, "password").send_keys(password)
    button = driver.find_element(By.ID, "login")
    button.click()
    from selenium.webdriver.support import expected_conditions

    wait(driver, expected_conditions.staleness_of(button), 60.0, "the answer to the login")  # a new page


def post(driver, path: str, fields: dict, with_token: bool = True) -> dict:
    """A POST from the page's own script (same origin, the session cookie), with or
    without the page's CSRF token; returns status and text."""
    return driver.execute_async_script("""
        const [path, fields, withToken, done] = arguments;
        const body = new URLSearchParams(fields);
        if (withToken) { body.set("csrf", document.body.dataset.csrf); }
        fetch(path, {method: "POST", body, redirect: "manual"})
          .then(async (r) => done({status: r.status, text: await r.text()}))
          .catch((e) => done({status: -1, text: String(e)}));
    """, path, fields, with_token)


def audit_rows(station, action: str) -> list[tuple]:
    with sqlite3.connect(station.data / "web.sqlite3") as conn:
        return conn.execute("SELECT user, ok, detail FROM audit WHERE action = ? ORDER BY id", (action,)).fetchall()


def test_live_page_updates_as_parts_pass(browser, station, tmp_path):
    from selenium.webdriver.common.by import By

    browser.get(station.url)
    seen = set()

    def new_part(d):
        seq = d.find_element(By.ID, "part").get_attribute("data-seq")
        if seq:
            seen.add(seq)
        return len(seen) >= 3

    wait(browser, new_part, what="three parts shown on the live page without a reload")
    assert browser.find_element(By.ID, "mode").text in ("READY", "BUSY", "NOT READY", "FAULT")
    assert browser.find_element(By.ID, "rate").text != "–"
    wait(browser, lambda d: d.execute_script(
        "const i = document.getElementById('height-img'); return i.complete && i.naturalWidth > 0;"),
        what="the height map loaded")
    keep_screenshot(browser, tmp_path / "web-live.png")


def test_rejected_part_shows_picture_and_reasons(browser, station, tmp_path):
    browser.get(station.url)
    state = wait(browser, lambda d: d.execute_script("""
        const v = document.getElementById('verdict').textContent;
        const why = [...document.querySelectorAll('#why li')].map((li) => li.textContent);
        const img = document.getElementById('height-img');
        const white = document.getElementById('white-img');
        const loaded = (i) => i.complete && i.naturalWidth > 0;
        if (v !== 'FAIL' || !why.length || !loaded(img) || !loaded(white)) { return null; }
        document.getElementById('hold').click();  // hold it on the screen for the screenshot
        return {why};
    """), what="a rejected part with its pictures and reasons")
    assert any("over the limit" in w for w in state["why"]), state["why"]
    time.sleep(2.0)  # parts go on passing: the held part stays
    assert browser.execute_script("return document.getElementById('verdict').textContent") == "FAIL"
    keep_screenshot(browser, tmp_path / "web-reject.png")


def test_csv_export_matches_the_store(browser, station, tmp_path):
    from selenium.webdriver.common.by import By

    log_in(browser, station.url, "qa")
    browser.get(station.url + "results")
    assert browser.find_element(By.ID, "export")  # QA sees the export form
    keep_screenshot(browser, tmp_path / "web-results.png")
    answer = post(browser, "/export.csv", {"since": "2000-01-01T00:00"})
    assert answer["status"] == 200, answer
    rows = list(csv.DictReader(io.StringIO(answer["text"])))
    assert rows, "no results exported"
    with ResultStore(station.data, readonly=True) as store:
        stored = {r["id"]: r for r in store.query()}
    assert [int(r["id"]) for r in rows] == list(range(1, len(rows) + 1))  # every result, in order
    for row in rows:
        s = stored[int(row["id"])]
        assert (row["hash"], int(row["verdict"]), int(row["part_id"]), row["recipe"]) == \
            (s["hash"], s["verdict"], s["part_id"], s["recipe"])
        void = s["figures"].get("void_ratio")
        assert (float(row["void_ratio"]) if row["void_ratio"] else None) == void
    assert audit_rows(station, "export")[-1][:2] == ("qa", 1)


def test_operator_cannot_reach_maintenance_actions(browser, station, tmp_path):
    from selenium.webdriver.common.by import By

    log_in(browser, station.url, "op")
    browser.get(station.url + "station")
    assert browser.find_element(By.ID, "who").text == "op (operator)"
    assert not browser.find_elements(By.ID, "verify-button")
    assert not browser.find_elements(By.ID, "reload-button")
    keep_screenshot(browser, tmp_path / "web-operator-station.png")
    for path in ("/verify", "/reload", "/teach"):
        answer = post(browser, path, {"sku": "X", "seq": "0"})  # with the operator's valid token
        assert answer["status"] == 403 and "may not" in answer["text"], (path, answer)
    browser.get(station.url + "users")
    assert "may not users" in browser.page_source
    assert ("op", 0) in [r[:2] for r in audit_rows(station, "verify_request")]


def test_forged_request_without_the_csrf_token_is_refused(browser, station):
    log_in(browser, station.url, "maint")
    browser.get(station.url + "station")
    forged = post(browser, "/reload", {}, with_token=False)
    assert forged["status"] == 403 and "CSRF" in forged["text"], forged
    reloads = len(audit_rows(station, "config_reload"))
    answer = post(browser, "/reload", {})  # the same request with the page's token is carried out
    assert answer["status"] in (0, 303), answer  # redirect (opaque to a manual-redirect fetch)
    rows = audit_rows(station, "config_reload")
    assert len(rows) == reloads + 1 and rows[-1][:2] == ("maint", 1), rows


def test_five_failed_logins_lock_the_account(browser, station, tmp_path):
    from selenium.webdriver.common.by import By

    for _ in range(5):
        log_in(browser, station.url, "lockme", "wrong password")
        assert browser.find_element(By.ID, "login-message").text
    log_in(browser, station.url, "lockme")  # the right password, now refused
    message = browser.find_element(By.ID, "login-message").text
    assert "locked" in message, message
    assert browser.find_elements(By.ID, "login")  # still on the login page
    keep_screenshot(browser, tmp_path / "web-locked.png")
    failed = [r for r in audit_rows(station, "login_failed") if r[0] == "lockme"]
    assert len(failed) == 6 and '"locked":true' in failed[4][2]
    with sqlite3.connect(station.data / "web.sqlite3") as conn:
        assert conn.execute("SELECT locked_until FROM users WHERE name = 'lockme'").fetchone()[0] > time.time()


def test_maintenance_requests_the_self_check_and_its_picture_appears(browser, station, tmp_path):
    from selenium.webdriver.common.by import By

    log_in(browser, station.url, "maint")
    browser.get(station.url + "station")
    browser.find_element(By.ID, "verify-button").click()  # the form posts with the page's token
    assert "self-check started" in browser.find_element(By.ID, "flash").text
    wait(browser, lambda d: (d.refresh() or True) and d.find_elements(By.CSS_SELECTOR, "img[src='/station/verification.png']")
         and d.execute_script("const i = document.querySelector(\"img[src='/station/verification.png']\");"
                              "return i.complete && i.naturalWidth > 0;"), what="verification.png on the station page")
    assert "passed" in browser.find_element(By.ID, "verify-record").text
    keep_screenshot(browser, tmp_path / "web-station-verified.png")
    assert [r[:2] for r in audit_rows(station, "verify_request")][-1] == ("maint", 1)
