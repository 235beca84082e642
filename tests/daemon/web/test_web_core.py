"""The web interface's parts without a browser: users and sessions, the audit chain,
statistics, settings, verdicts in words, the read-only history, the preview raster."""
from __future__ import annotations

import datetime as dt
import sqlite3

import numpy as np
import pytest

from packscan.config.schema import ConfigError
from packscan.errors import PackscanError
from packscan.station.preview import part_preview
from packscan.store import ResultStore
from packscan.store.history import FIGURES, FigureTable, Filter, History
from packscan.web import stats as st
from packscan.web.audit import AuditTrail
from packscan.web.db import connect
from packscan.web.explain import why
from packscan.web.settings import WEB_SCHEMA, WebSettings
from packscan.web.users import Accounts, csrf_ok


class Clock:
    def __init__(self, t: float = 1_800_000_000.0):
        self.t = t

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def accounts(tmp_path):
    clock = Clock()
    conn = connect(tmp_path / "web.sqlite3")
    return Accounts(conn, idle_s=600, max_s=3600, lockout_failures=5, lockout_s=900, clock=clock), clock, conn


def test_passwords_are_argon2_hashes_never_clear_text(accounts):
    acc, _, conn = accounts
    acc.add("anna", "qa", "correct horse")
    stored = conn.execute("SELECT hash FROM users WHERE name = 'anna'").fetchone()[0]
    assert stored.startswith("$argon2id$") and "correct horse" not in stored
    assert acc.login("anna", "correct horse").session_token
    assert acc.login("anna", "wrong").session_token is None


def test_five_failures_lock_even_the_right_password_until_the_lock_ends(accounts):
    acc, clock, _ = accounts
    acc.add("bob", "operator", "password-1")
    results = [acc.login("bob", "nope") for _ in range(5)]
    assert [r.locked_now for r in results] == [False] * 4 + [True]
    refused = acc.login("bob", "password-1")
    assert refused.session_token is None and "locked" in refused.why
    clock.t += 901
    assert acc.login("bob", "password-1").session_token


def test_a_new_password_unlocks(accounts):
    acc, _, _ = accounts
    acc.add("cara", "maintenance", "password-1")
    for _ in range(5):
        acc.login("cara", "x")
    acc.set_password("cara", "password-2")
    assert acc.login("cara", "password-2").session_token


def test_sessions_expire_when_idle_and_at_their_maximum_age(accounts):
    acc, clock, _ = accounts
    acc.add("dan", "admin", "password-1")
    token = acc.login("dan", "password-1").session_token
    for _ in range(6):  # kept alive by requests every 9 minutes, up to the hour
        clock.t += 540
        assert acc.session(token) is not None
    clock.t += 540
    assert acc.session(token) is None  # 54 + 9 = 63 min > 60 min after the login
    token = acc.login("dan", "password-1").session_token
    clock.t += 601
    assert acc.session(token) is None  # 10 min idle


def test_disabling_a_user_ends_their_sessions_and_refuses_logins(accounts):
    acc, _, _ = accounts
    acc.add("eve", "qa", "password-1")
    token = acc.login("eve", "password-1").session_token
    acc.set_disabled("eve")
    assert acc.session(token) is None
    assert acc.login("eve", "password-1").why == "account disabled"


def test_roles_and_bad_names():
    from packscan.web.users import User

    op, maint, qa, admin = (User("u", r) for r in ("operator", "maintenance", "qa", "admin"))
    assert not op.can("verify") and not op.can("export") and op.can("view")
    assert maint.can("verify") and maint.can("teach") and not maint.can("export")
    assert qa.can("export") and qa.can("signoff") and not qa.can("verify") and not qa.can("users")
    assert all(admin.can(p) for p in ("verify", "teach", "export", "signoff", "users"))
    with pytest.raises(PackscanError, match="not a user name"):
        Accounts(sqlite3.connect(":memory:")).add("a b", "qa", "password-1")
    assert not csrf_ok("abc", None) and not csrf_ok("", "") and csrf_ok("abc", "abc")


def test_the_audit_trail_is_hash_chained_and_edits_are_found(tmp_path):
    conn = connect(tmp_path / "web.sqlite3")
    trail = AuditTrail(conn, Clock())
    for i, action in enumerate(("login", "verify_request", "export", "signoff")):
        trail.record(f"user{i}", action, {"i": i})
    assert trail.verify() == (True, None, "chain ok: 4 audit entries")
    conn.execute("UPDATE audit SET user = 'someone else' WHERE id = 2")
    ok, bad, message = trail.verify()
    assert (ok, bad) == (False, 2) and "edited" in message
    with pytest.raises(PackscanError, match="not an action"):
        trail.record("x", "format_disk")


def test_cpk_is_one_sided_against_the_upper_limit():
    assert st.cpk_upper(40.0, 2.0, 46.0) == pytest.approx(1.0)
    assert st.cpk_upper(40.0, 0.0, 46.0) is None
    rng = np.random.default_rng(3)
    ratio = rng.normal(25.0, 1.5, 200)
    table = FigureTable(id=np.arange(1, 201), time=np.full(200, 1_800_000_000.0), sku=np.array(["A"] * 200, dtype=object),
                        verdict=np.where(ratio > 30, 2, 1),
                        figures={n: (ratio if n == "void_ratio" else np.full(200, 30.0) if n == "void_limit"
                                     else rng.normal(100, 0.2, 200)) for n in FIGURES})
    (group,) = st.group_stats(table, [360], by_shift=False)
    s = group.spreads["void_ratio"]
    assert group.cpk == pytest.approx((30.0 - s.mean) / (3 * s.std))
    assert group.counts["pass"] + group.counts["fail"] == 200 and group.limit == 30.0


def test_a_night_shift_past_midnight_keeps_the_evening_date():
    utc = dt.timezone.utc
    times = np.array([dt.datetime(2026, 3, 1, h, m, tzinfo=utc).timestamp()
                      for h, m in ((5, 59), (6, 0), (13, 59), (14, 0), (22, 0), (23, 59))])
    days, shifts = st.shift_of(times, [360, 840, 1320], tz=utc)
    assert shifts.tolist() == [2, 0, 0, 1, 2, 2]
    assert [st.iso_day(d) for d in days] == ["2026-02-28", "2026-03-01", "2026-03-01", "2026-03-01",
                                             "2026-03-01", "2026-03-01"]


def test_the_trend_of_many_parts_is_bucketed_and_keeps_the_extremes():
    t = np.arange(100_000, dtype=float)
    v = np.sin(t / 5000.0)
    v[12345] = 9.0
    series = st.trend(t, v, buckets=240)
    assert len(series["t"]) == 240 and max(series["high"]) == 9.0
    hist = st.histogram(v, 30.0, bins=30)
    assert sum(hist["counts"]) == 100_000 and hist["edges"][-1] > 30.0


def _settings(tmp_path, **web):
    table = {k: key.default for k, key in WEB_SCHEMA.keys.items()} | web
    return WebSettings.from_config({"web": table, "storage": {"data_dir": str(tmp_path)}, "_file": "x.toml"})


def test_settings_name_the_key_and_what_is_allowed(tmp_path):
    assert _settings(tmp_path).shift_minutes() == [360, 840, 1320]
    with pytest.raises(ConfigError) as err:
        _settings(tmp_path, shifts=["6:00", "25:00"], tls_cert="cert.pem")
    assert err.value.errors == [
        "x.toml: web.shifts[0]: '6:00' is not a time of day (allowed: HH:MM, 00:00..23:59)",
        "x.toml: web.shifts[1]: '25:00' is not a time of day (allowed: HH:MM, 00:00..23:59)",
        "x.toml: web.tls_key: missing (required with web.tls_cert)"]


def test_an_indeterminate_part_and_a_part_not_measured_are_explained_in_words():
    words = why({"void_ratio": 30.4, "limit": 30.0, "uncertainty": 0.9, "reasons": ["void_ratio_within_uncertainty"],
                 "guard_band": True, "void_check": "indeterminate", "notes": []}, 3)
    assert words[0].startswith("indeterminate: the void ratio 30.4 % is within its measurement uncertainty ± 0.9")
    words = why({"reasons": ["device_fault"], "notes": ["camera cam0: 38 frames for 40 pulses"]}, 4, 101,
                "camera cam0: 38 frames for 40 pulses")
    assert words[:2] == ["device fault during acquisition",
                         "FAULT_CODE 101 CAMERA_FRAME_TIMEOUT: a frame was dropped or arrived late"]


def test_the_history_filters_pages_and_exports_read_only(tmp_path):
    with ResultStore(tmp_path, clock=Clock()) as store:
        for i in range(30):
            store.append({"time": 1_800_000_000.0 + i, "part_id": 100 + i, "sequence": i,
                          "recipe": "A" if i % 3 else "B", "verdict": 1 + i % 2,
                          "figures": {"void_ratio": 20.0 + i, "void_limit": 30.0}})
    history = History(tmp_path)
    assert history.count() == 30 and history.count(Filter(sku="B")) == 10
    page = history.page(Filter(verdict=2), offset=5, limit=5)
    assert [r["sequence"] for r in page] == [19, 17, 15, 13, 11]
    assert history.count(Filter(since=1_800_000_010.0, until=1_800_000_020.0)) == 10
    exported = [r["id"] for batch in history.export_rows(Filter(), batch=7) for r in batch]
    assert exported == list(range(1, 31))
    table = history.figure_table(Filter(sku="A"))
    assert len(table) == 20 and np.isnan(table.figures["length_mm"]).all()
    with pytest.raises(sqlite3.OperationalError):  # read-only: never writes the results
        history._db().execute("DELETE FROM results")
    assert History(tmp_path / "none").page() == []


def test_the_preview_raster_holds_the_highest_point_per_cell():
    points = np.array([[0, 0, 10], [0.5, 0.5, 30], [0.2, 0.1, 20], [9, 9, 5]], dtype=np.float32)
    preview = part_preview(points, {"center": [4.5, 4.5, 10], "length": 10, "width": 10})
    h = preview["height"].astype(np.float32)
    x0, y0 = preview["origin"]
    cell = preview["cell"]
    assert h[int((0.0 - y0) // cell), int((0.0 - x0) // cell)] == 30.0
    assert np.nanmax(h) == 30.0 and np.isfinite(h).sum() == 2 and len(preview["cloud"]) == 4


def test_the_statistics_cache_reads_each_result_once_and_tops_up(tmp_path):
    from packscan.web.figcache import FigureCache

    def add(store, first, n):
        for i in range(first, first + n):
            store.append({"time": 1_800_000_000.0 + i, "recipe": "A", "verdict": 1,
                          "figures": {"void_ratio": float(i)}})

    store = ResultStore(tmp_path, clock=Clock())
    add(store, 0, 10)
    cache = FigureCache(History(tmp_path), max_rows=15)
    assert len(cache.table()) == 10
    add(store, 10, 10)  # 20 stored, 15 held: a range older than the cache is read directly
    assert cache.table(since=1_800_000_012.0).figures["void_ratio"].tolist() == [12.0 + i for i in range(8)]
    assert len(cache.table(since=1_800_000_000.0)) == 20 and cache.skus() == ["A"]
    store.close()
