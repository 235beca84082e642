"""The results store: chain verification catches edits, a full disk loses nothing,
captures stay under the quota, and `packscan results` exports and verifies."""
from __future__ import annotations

import csv
import io
import json
import sqlite3

import pytest

from packscan.cli import main as cli
from packscan.commands.results import parse_time
from packscan.errors import PackscanError
from packscan.plc.faults import FaultCode
from packscan.store import DB_NAME, ResultStore, chain
from packscan.store.spill import SPILL_NAME


def record(i: int, **kw) -> dict:
    out = {"time": 1_700_000_000.0 + i, "part_id": i, "sequence": i, "recipe": "tea-100g",
           "recipe_index": 0, "verdict": 1 + i % 4, "reasons": ["void_ratio"] if i % 2 else [],
           "figures": {"void_ratio": 40.0 + i / 8, "void_limit": 45.0, "length_mm": 120.5},
           "cycle_ms": 150.0 + i, "device_state": {"camera": "ok"}, "source": "plc"}
    out.update(kw)
    return out


@pytest.fixture
def store(tmp_path):
    s = ResultStore(tmp_path / "data", capture_quota_mb=1)
    yield s
    s.close()


def test_append_query_round_trip_and_chain(store):
    ids = [store.append(record(i)) for i in range(10)]
    assert ids == list(range(1, 11))
    rows = store.query()
    assert [r["part_id"] for r in rows] == list(range(10))
    assert rows[3]["figures"]["void_ratio"] == 40.375 and rows[3]["reasons"] == ["void_ratio"]
    assert rows[0]["prev_hash"] == "0" * 64 and rows[1]["prev_hash"] == rows[0]["hash"]
    assert store.verify() == (True, None)
    assert [r["id"] for r in store.query(since=1_700_000_005.0)] == [6, 7, 8, 9, 10]


def test_odd_values_are_stored_not_refused(store):
    row_id = store.append({"part_id": 1, "verdict": 4, "figures": {"void_ratio": float("nan")},
                           "cycle_ms": float("inf"), "note": ("a", 1)})
    row = store.query()[0]
    assert row["id"] == row_id and row["figures"] == {"void_ratio": None}
    assert row["cycle_ms"] is None and row["extra"] == {"note": ["a", 1]}
    assert store.verify() == (True, None)


@pytest.mark.parametrize("tamper, bad_row", [
    ("UPDATE results SET verdict = 1 WHERE id = 4", 4),
    ("UPDATE results SET figures = '{\"void_ratio\":10.0}' WHERE id = 2", 2),
    ("UPDATE results SET time_unix = time_unix + 1 WHERE id = 6", 6),
    ("DELETE FROM results WHERE id = 3", 3),
    ("DELETE FROM results WHERE id >= 5", 5),
    ("UPDATE results SET prev_hash = '" + "0" * 64 + "' WHERE id = 2", 2),
])
def test_verify_finds_the_first_tampered_row(tmp_path, tamper, bad_row):
    data = tmp_path / "data"
    with ResultStore(data) as s:
        for i in range(6):
            s.append(record(i))
    conn = sqlite3.connect(data / DB_NAME)
    with conn:
        conn.execute(tamper)
    conn.close()
    with ResultStore(data, readonly=True) as s:
        assert s.verify() == (False, bad_row)


def test_a_recomputed_chain_still_fails_with_a_key(tmp_path):
    data = tmp_path / "data"
    with ResultStore(data, chain_key=b"appliance secret") as s:
        s.append(record(1))
    with ResultStore(data, readonly=True) as s:
        assert not s.verify()[0]                     # without the key: not ours
    with ResultStore(data, readonly=True, chain_key=b"appliance secret") as s:
        assert s.verify() == (True, None)


def test_reopen_continues_the_chain(tmp_path):
    data = tmp_path / "data"
    with ResultStore(data) as s:
        s.append(record(1))
    with ResultStore(data) as s:
        assert s.append(record(2)) == 2
        assert s.verify() == (True, None)


def test_second_writer_is_refused(tmp_path, store):
    with pytest.raises(PackscanError, match="in use by another process"):
        ResultStore(store.data_dir)


def test_full_disk_keeps_results_in_memory_raises_the_fault_and_loses_nothing(store):
    conn = store._conn
    for i in range(3):
        store.append(record(i))
    pages = conn.execute("PRAGMA page_count").fetchone()[0]
    conn.execute(f"PRAGMA max_page_count = {pages}")   # the database cannot grow: SQLITE_FULL
    big = {"blob": "x" * 20000}
    for i in range(3, 8):
        store.append(record(i, device_state=big))
    assert store.pending > 0
    assert store.fault_code == FaultCode.STORE_WRITE_FAILED
    assert [r["part_id"] for r in store.query()] == list(range(8))   # waiting ones included
    conn.execute("PRAGMA max_page_count = 1073741823")                # disk space is back
    store.append(record(8))
    assert store.pending == 0 and store.fault_code == 0
    rows = store.query()
    assert [r["id"] for r in rows] == list(range(1, 10)) and all(r["stored"] for r in rows)
    assert store.verify() == (True, None)


def _fill_disk(store):
    conn = store._conn
    pages = conn.execute("PRAGMA page_count").fetchone()[0]
    conn.execute(f"PRAGMA max_page_count = {pages}")   # the database cannot grow: SQLITE_FULL


def _one_stored_one_waiting(data):
    store = ResultStore(data)
    store.append(record(0))
    _fill_disk(store)
    store.append(record(1, device_state={"blob": "x" * 20000}))
    assert store.pending == 1
    return store


def test_results_waiting_at_shutdown_are_kept_and_stored_at_the_next_start(tmp_path, caplog):
    data = tmp_path / "data"
    store = ResultStore(data)
    for i in range(3):
        store.append(record(i))
    _fill_disk(store)
    for i in range(3, 8):
        store.append(record(i, device_state={"blob": "x" * 20000}))
    waiting = store.pending
    assert waiting > 0
    store.close()                                  # the disk is still full
    assert (data / SPILL_NAME).is_file()
    assert "kept in" in caplog.text
    with ResultStore(data) as again:               # the disk has room again
        assert not (data / SPILL_NAME).exists() and again.pending == 0
        assert again.append(record(8)) == 9
        rows = again.query()
        assert [r["part_id"] for r in rows] == list(range(9)) and all(r["stored"] for r in rows)
        assert again.verify() == (True, None)


def test_results_that_cannot_even_be_spilled_go_to_the_log(tmp_path, caplog, monkeypatch):
    data = tmp_path / "data"
    store = _one_stored_one_waiting(data)

    def no_space(*args, **kwargs):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr("packscan.store.spill.open", no_space, raising=False)
    store.close()
    assert not (data / SPILL_NAME).exists()
    lines = [r.getMessage() for r in caplog.records if r.levelname == "CRITICAL"]
    assert any("unstored result 2:" in line and '"plc"' in line for line in lines)


def test_a_spill_partly_written_in_before_a_crash_is_taken_in_for_the_rest(tmp_path):
    data = tmp_path / "data"
    store = _one_stored_one_waiting(data)
    first = store._conn.execute(
        f"SELECT {', '.join(chain.COLUMNS)}, hash FROM results WHERE id = 1").fetchone()
    store.close()
    spill = data / SPILL_NAME
    # the last start wrote row 1 in and stopped before it removed the file
    spill.write_text(json.dumps(list(first)) + "\n" + spill.read_text())
    with ResultStore(data) as again:
        assert again.count() == 2 and again.pending == 0 and not spill.exists()
        assert [r["part_id"] for r in again.query()] == [0, 1]
        assert again.verify() == (True, None)


@pytest.mark.parametrize("damage", ["not json", "wrong id", "edited"])
def test_a_damaged_spill_file_is_left_for_a_technician_and_the_store_opens(tmp_path, caplog, damage):
    data = tmp_path / "data"
    store = _one_stored_one_waiting(data)
    store.close()
    spill = data / SPILL_NAME
    row = json.loads(spill.read_text().splitlines()[0])
    if damage == "not json":
        spill.write_text("{oops\n")
    elif damage == "wrong id":
        spill.write_text(json.dumps([7] + row[1:]) + "\n")
    else:
        row[3] = 99                                # the part id changed: the hash no longer fits
        spill.write_text(json.dumps(row) + "\n")
    with ResultStore(data) as again:
        assert again.count() == 1 and again.append(record(2)) == 2
    assert not spill.exists()
    kept = list(data.glob("results-unstored.rejected-*.jsonl"))
    assert len(kept) == 1 and "not taken in" in caplog.text
    assert f"{SPILL_NAME}: line 1" in caplog.text


def make_capture(folder, size: int):
    folder.mkdir(parents=True)
    (folder / "frame.bin").write_bytes(b"\0" * size)
    (folder / "capture.json").write_text("{}")
    return folder


def test_captures_are_pruned_oldest_first_under_the_quota(tmp_path, store):
    for i in range(1, 6):
        row = store.append(record(i, verdict=2))
        kept = store.keep_capture(make_capture(tmp_path / f"c{i}", 300_000), row)
        assert kept is not None and (kept / "frame.bin").is_file()
    kept_ids = [k[0] for k in store.captures.kept()]
    assert kept_ids == [3, 4, 5]                       # 1 MB quota holds three 0.3 MB ones
    assert store.captures.used_bytes() <= 1024 * 1024
    assert not (store.data_dir / "captures" / "00000001").exists()
    assert store.keep_capture(make_capture(tmp_path / "huge", 2_000_000), 5) is None
    assert store.keep_capture(tmp_path / "missing", 5) is None
    assert store.verify() == (True, None)              # pruning never touches results


def test_results_command_exports_and_verifies(tmp_path, capsys):
    data = tmp_path / "data"
    with ResultStore(data) as s:
        for i in range(4):
            s.append(record(i))
    assert cli(["results", "--data", str(data), "--csv"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert [int(r["part_id"]) for r in rows] == [0, 1, 2, 3]
    assert rows[1]["void_ratio"] == "40.125" and rows[1]["reasons"] == "void_ratio"
    assert cli(["results", "--data", str(data), "--json", "--since",
                "2023-11-14T22:13:22+00:00"]) == 0
    assert [r["id"] for r in json.loads(capsys.readouterr().out)] == [3, 4]
    assert cli(["results", "--data", str(data)]) == 0
    assert "4 results" in capsys.readouterr().out
    assert cli(["results", "--data", str(data), "--verify"]) == 0
    assert "chain ok: 4 results" in capsys.readouterr().out
    conn = sqlite3.connect(data / DB_NAME)
    with conn:
        conn.execute("UPDATE results SET verdict = 1 WHERE id = 2")
    conn.close()
    assert cli(["results", "--data", str(data), "--verify"]) == 1
    assert "BROKEN at row 2" in capsys.readouterr().out
    assert cli(["results", "--data", str(tmp_path / "nothing")]) == 2
    assert "no results store" in capsys.readouterr().err
    assert cli(["results", "--data", str(data), "--since", "last tuesday"]) == 2
    assert "--since: 'last tuesday' is not a time" in capsys.readouterr().err


def test_parse_time_forms():
    assert parse_time("30m", now=10_000.0) == 10_000.0 - 1800
    assert parse_time("2d", now=200_000.0) == 200_000.0 - 172_800
    assert parse_time("1700000000") == 1_700_000_000.0
    assert parse_time("2023-11-14T22:13:20Z") == 1_700_000_000.0


def test_a_reader_sees_results_while_the_writer_is_open(store):
    store.append(record(1))
    with ResultStore(store.data_dir, readonly=True) as reader:
        assert [r["part_id"] for r in reader.query()] == [1]
        store.append(record(2))
        assert [r["part_id"] for r in reader.query()] == [1, 2]
        assert reader.verify() == (True, None)
        with pytest.raises(PackscanError, match="read-only"):
            reader.append(record(3))
