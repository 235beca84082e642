"""The results store: SQLite (WAL) in the data folder, every result hash-chained.

Use::

    store = ResultStore(data_dir, capture_quota_mb=2000)
    row_id = store.append({"part_id": 17, "sequence": 5, "recipe": "tea-100g",
                           "recipe_index": 0, "verdict": 2, "reasons": ["void_ratio"],
                           "figures": {"void_ratio": 61.2, ...}, "cycle_ms": 180.0,
                           "device_state": {...}})
    store.keep_capture(capture_folder, row_id)    # the daemon decides which to keep
    store.query(since=time.time() - 3600); store.verify() -> (ok, first_bad_row)
    store.fault_code   # 500 STORE_WRITE_FAILED while results wait in memory, else 0

Record keys: ``time`` (unix seconds, default now), ``part_id``, ``sequence``, ``recipe``,
``recipe_index``, ``verdict``, ``reasons`` (any JSON value), ``figures`` (dict of name ->
number), ``cycle_ms``, ``device_state`` (JSON), ``fault_code``, ``source``; any other key
goes into ``extra``. Non-finite numbers are stored as null.

Never loses a result: ids and hashes are assigned in memory at :meth:`append`, in order;
when a write fails (disk full, I/O error, locked) the row waits in memory, ``fault_code``
says so, and every later append (or :meth:`flush`) writes the waiting rows first, in
order; call :meth:`flush` now and then (e.g. once a second) so they are written even
while the line is idle. Waiting rows use memory (about 1 kB each) until the disk
recovers; at :meth:`close` those still waiting go to a spill file beside the database
(:mod:`.spill`; to the log where even that fails) and the next start writes them in
first. They are lost only if the process dies meanwhile. Each row is its own
transaction with ``synchronous=FULL``: a committed result survives a power cut. One
writer per data folder (a lock file; a second one fails at start with a one-line error);
readers (``readonly=True``, e.g. ``packscan results``) may run beside it. All methods
are thread-safe.

Captures (:mod:`.captures`) live in ``captures/`` under a disk quota, oldest pruned first.
"""
from __future__ import annotations

import datetime as dt
import fcntl
import json
import logging
import math
import sqlite3
import threading
import time
from collections import deque
from pathlib import Path

from ..errors import PackscanError
from ..plc.faults import FaultCode
from . import chain
from .captures import CaptureKeeper
from .spill import SPILL_NAME, read_spill, write_spill

log = logging.getLogger("packscan.store")
DB_NAME = "results.sqlite3"
_KNOWN = {"time", "part_id", "sequence", "recipe", "recipe_index", "verdict", "reasons",
          "figures", "cycle_ms", "device_state", "fault_code", "source"}
_JSON_COLUMNS = ("reasons", "figures", "device_state", "extra")
_SCHEMA = """
CREATE TABLE IF NOT EXISTS results (
  id INTEGER PRIMARY KEY, time_unix REAL NOT NULL, time_utc TEXT NOT NULL,
  part_id INTEGER, sequence INTEGER, recipe TEXT, recipe_index INTEGER, verdict INTEGER,
  reasons TEXT, figures TEXT, cycle_ms REAL, device_state TEXT, fault_code INTEGER,
  source TEXT, extra TEXT, prev_hash TEXT NOT NULL, hash TEXT NOT NULL);
CREATE INDEX IF NOT EXISTS results_time ON results(time_unix);
CREATE INDEX IF NOT EXISTS results_recipe ON results(recipe, verdict);
CREATE TABLE IF NOT EXISTS captures (
  result_id INTEGER PRIMARY KEY, folder TEXT NOT NULL, bytes INTEGER NOT NULL,
  kept_unix REAL NOT NULL);
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
INSERT OR IGNORE INTO meta VALUES ('schema', '1');
"""
_INSERT = (f"INSERT INTO results ({', '.join(chain.COLUMNS)}, hash) VALUES "
           f"({', '.join('?' * (len(chain.COLUMNS) + 1))})")


def _clean(value):
    """JSON-safe: non-finite floats -> None, tuples -> lists, numpy scalars -> Python."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (bool, int, str)) or value is None:
        return value
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, "item"):  # numpy scalar
        return _clean(value.item())
    if hasattr(value, "tolist"):
        return _clean(value.tolist())
    return str(value)


def _text(value) -> str | None:
    value = _clean(value)
    return None if value is None else json.dumps(value, separators=(",", ":"),
                                                 sort_keys=True, ensure_ascii=False)


def _int(value) -> int | None:
    value = _clean(value)
    return None if value is None else int(value)


def _utc(t: float) -> str:
    return dt.datetime.fromtimestamp(t, dt.timezone.utc).isoformat(timespec="milliseconds")


class ResultStore:
    def __init__(self, data_dir: str | Path, capture_quota_mb: float = 1000.0, *,
                 chain_key: bytes | None = None, readonly: bool = False,
                 clock=time.time):
        self.data_dir = Path(data_dir)
        self.path = self.data_dir / DB_NAME
        self.readonly = readonly
        self._key = chain_key
        self._clock = clock
        self._lock = threading.RLock()
        self._pending: deque[tuple] = deque()
        self._lock_file = None
        self.write_errors = 0
        self.last_error = ""
        try:
            if readonly:
                if not self.path.is_file():
                    raise PackscanError(f"{self.data_dir}: no results store ({DB_NAME}) here")
                self._conn = sqlite3.connect(f"file:{self.path}?mode=ro", uri=True,
                                             check_same_thread=False)
            else:
                self.data_dir.mkdir(parents=True, exist_ok=True)
                self._lock_file = _lock_writer(self.data_dir)
                self._conn = sqlite3.connect(self.path, check_same_thread=False,
                                             isolation_level=None, timeout=5.0)
                self._conn.execute("PRAGMA journal_mode=WAL")
                self._conn.execute("PRAGMA synchronous=FULL")
                self._conn.executescript(_SCHEMA)
            last = self._conn.execute(
                "SELECT id, hash FROM results ORDER BY id DESC LIMIT 1").fetchone()
        except sqlite3.Error as err:
            raise PackscanError(f"{self.path}: cannot open the results store: {err}") from None
        self._next_id, self._head = (last[0] + 1, last[1]) if last else (1, chain.GENESIS)
        self.captures = CaptureKeeper(self.data_dir / "captures", capture_quota_mb,
                                      self._conn, self._lock, readonly=readonly)
        self.spill_path = self.data_dir / SPILL_NAME
        if not readonly:
            self._take_spill()

    def _take_spill(self) -> None:
        """Results the last run could not store before it stopped: written in first,
        in order; the file goes once they are stored."""
        if not self.spill_path.is_file():
            return
        try:
            rows = read_spill(self.spill_path, self._next_id, self._head, self._key,
                              stored=self._already_stored)
        except (OSError, ValueError) as err:
            kept = self.spill_path.with_name(f"{self.spill_path.stem}.rejected-{int(self._clock())}.jsonl")
            try:
                self.spill_path.rename(kept)
            except OSError:
                kept = self.spill_path
            log.error("store: unstored results of the last run not taken in: %s; left in %s",
                      str(err).splitlines()[0], kept)
            return
        if rows:
            self._pending.extend(rows)
            self._next_id, self._head = rows[-1][0] + 1, rows[-1][-1]
            log.warning("store: %d result(s) the last run could not store are written now",
                        len(rows))
        if self.flush():
            self.spill_path.unlink(missing_ok=True)

    def close(self) -> None:
        """Store what waits; what still cannot be stored goes to :data:`SPILL_NAME`
        beside the database (or, failing that, to the log), for the next start."""
        with self._lock:
            if not self.readonly and not self.flush():
                if write_spill(self.spill_path, list(self._pending)):
                    log.error("store: %d result(s) could not be stored; kept in %s for the "
                              "next start", len(self._pending), self.spill_path)
            self._conn.close()
            if self._lock_file is not None:
                self._lock_file.close()
                self._lock_file = None

    def __enter__(self) -> "ResultStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- writing ------------------------------------------------------------------
    @property
    def fault_code(self) -> int:
        """FaultCode.STORE_WRITE_FAILED while results wait in memory, else 0."""
        return int(FaultCode.STORE_WRITE_FAILED) if self._pending else 0

    @property
    def pending(self) -> int:
        return len(self._pending)

    def append(self, record: dict) -> int:
        """Store one result; returns its row id (assigned even if it waits in memory)."""
        if self.readonly:
            raise PackscanError(f"{self.path}: opened read-only")
        with self._lock:
            row = self._make_row(record)
            self._pending.append(row)
            self._head, self._next_id = row[-1], self._next_id + 1
            self.flush()
            return row[0]

    def flush(self) -> bool:
        """Write the results waiting in memory, in order; True when none wait."""
        with self._lock:
            while self._pending:
                row = self._pending[0]
                try:
                    with self._conn:
                        self._conn.execute("BEGIN IMMEDIATE")
                        self._conn.execute(_INSERT, row)
                        self._conn.execute("INSERT OR REPLACE INTO meta VALUES ('head', ?)",
                                           (f"{row[0]} {row[-1]}",))
                except sqlite3.IntegrityError as err:
                    if not self._already_stored(row):  # only a second writer could do this
                        self.write_errors += 1
                        self.last_error = f"row {row[0]} clashes with a stored row: {err}"
                        log.error("store: %s", self.last_error)
                        return False
                except (sqlite3.Error, OSError) as err:
                    self.write_errors += 1
                    if str(err) != self.last_error:
                        log.error("store: cannot write result %d (%d waiting in memory): %s",
                                  row[0], len(self._pending), err)
                    self.last_error = str(err)
                    return False
                self._pending.popleft()
                if self.last_error and not self._pending:
                    log.warning("store: writing again; every waiting result is stored")
                    self.last_error = ""
            return True

    def _already_stored(self, row: tuple) -> bool:
        """A commit that reported failure may have landed: same id and hash = written."""
        found = self._conn.execute("SELECT hash FROM results WHERE id = ?", (row[0],)).fetchone()
        return found is not None and found[0] == row[-1]

    def _make_row(self, record: dict) -> tuple:
        t = _clean(record.get("time"))
        t = float(self._clock() if t is None else t)
        figures = record.get("figures") or {}
        extra = {k: v for k, v in record.items() if k not in _KNOWN}
        cycle = _clean(record.get("cycle_ms"))
        values = (self._next_id, t, _utc(t), _int(record.get("part_id")),
                  _int(record.get("sequence")), _clean(record.get("recipe")),
                  _int(record.get("recipe_index")), _int(record.get("verdict")),
                  _text(record.get("reasons")), _text(figures),
                  None if cycle is None else float(cycle), _text(record.get("device_state")),
                  _int(record.get("fault_code")), _clean(record.get("source")),
                  _text(extra) if extra else None, self._head)
        if values[5] is not None and not isinstance(values[5], str):
            values = values[:5] + (str(values[5]),) + values[6:]
        return values + (chain.row_hash(values, self._key),)

    # -- captures -------------------------------------------------------------------
    def keep_capture(self, src_folder: str | Path, result_id: int, *,
                     move: bool = False) -> Path | None:
        """Keep a capture folder for ``result_id`` under the quota (oldest pruned first).
        Returns the kept folder, or None when it was not kept (logged)."""
        return self.captures.keep(Path(src_folder), result_id, move=move, clock=self._clock)

    # -- reading --------------------------------------------------------------------
    def query(self, since: float | dt.datetime | None = None,
              until: float | dt.datetime | None = None) -> list[dict]:
        """Results (stored and waiting) with ``since <= time < until``, oldest first."""
        lo = _unix(since, -math.inf)
        hi = _unix(until, math.inf)
        with self._lock:
            cur = self._conn.execute(
                f"SELECT {', '.join(chain.COLUMNS)}, hash FROM results "
                f"WHERE time_unix >= ? AND time_unix < ? ORDER BY id",
                (max(lo, -1e300), min(hi, 1e300)))
            rows = [self._as_dict(r, stored=True) for r in cur]
            rows += [self._as_dict(r, stored=False) for r in self._pending if lo <= r[1] < hi]
        return rows

    def count(self) -> int:
        with self._lock:
            return self._conn.execute("SELECT COUNT(*) FROM results").fetchone()[0] + \
                len(self._pending)

    @staticmethod
    def _as_dict(row, stored: bool) -> dict:
        out = dict(zip(chain.COLUMNS + ("hash",), row))
        for name in _JSON_COLUMNS:
            out[name] = None if out[name] is None else json.loads(out[name])
        out["stored"] = stored
        return out

    def unverified(self, ids: list[int]) -> list[int]:
        """Those of ``ids`` that are not stored as they were written: missing, content not
        matching their hash, or not chained to the stored row before them (read side,
        for reports: each row is checked on its own, beyond a break elsewhere)."""
        if not ids:
            return []
        with self._lock:
            cur = self._conn.execute(
                f"SELECT {', '.join(chain.COLUMNS)}, hash FROM results WHERE id >= ? AND id <= ? "
                f"ORDER BY id", (min(ids) - 1, max(ids)))
            rows = {r[0]: r for r in cur}
        bad = []
        for row_id in ids:
            row = rows.get(row_id)
            before = chain.GENESIS if row_id == 1 else (rows[row_id - 1][-1] if row_id - 1 in rows else None)
            if row is None or row[-2] != before or chain.row_hash(row[:-1], self._key) != row[-1]:
                bad.append(row_id)
        return bad

    def verify(self) -> tuple[bool, int | None]:
        """Check the hash chain of every stored row: (ok, first bad row id or None)."""
        ok, bad, _, _ = self.verify_detail()
        return ok, bad

    def verify_detail(self) -> tuple[bool, int | None, str, int]:
        """(ok, first bad row id, one-line message, rows checked); also checks that the
        recorded head (last id and hash) matches the last row, so cutting rows off the
        end is caught too."""
        with self._lock:
            cur = self._conn.execute(
                f"SELECT {', '.join(chain.COLUMNS)}, hash FROM results ORDER BY id")
            ok, bad, message, checked = chain.check_rows(cur, self._key)
            if not ok:
                return ok, bad, message, checked
            head = self._conn.execute("SELECT value FROM meta WHERE key = 'head'").fetchone()
            last = self._conn.execute(
                "SELECT id, hash FROM results ORDER BY id DESC LIMIT 1").fetchone()
        if head is not None and (last is None or head[0] != f"{last[0]} {last[1]}"):
            head_id = int(head[0].split()[0])
            return False, min(head_id, checked + 1), (f"rows after {checked} are missing (the "
                                                      f"recorded head is row {head_id})"), checked
        return ok, bad, message, checked


def _lock_writer(data_dir: Path):
    """One writer per data folder: a second daemon on it fails at start, clearly."""
    handle = open(data_dir / ".writer.lock", "a+")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        raise PackscanError(f"{data_dir}: the results store is in use by another "
                            f"process") from None
    return handle


def _unix(value, default: float) -> float:
    if value is None:
        return default
    if isinstance(value, dt.datetime):
        if value.tzinfo is None:
            value = value.astimezone()
        return value.timestamp()
    return float(value)
