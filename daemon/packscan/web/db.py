"""The web interface's own database (``web.sqlite3`` beside the results): users,
sessions, the audit trail, the fault log and shift sign-offs.

SQLite in WAL mode, so the web process and ``packscan user`` may use it at once; each
change is one ``BEGIN IMMEDIATE`` transaction, which also serialises the audit trail's
hash chain across processes. The results database is never written from here.
"""
from __future__ import annotations

import sqlite3
from pathlib import Path

from ..errors import PackscanError

SCHEMA = """
CREATE TABLE IF NOT EXISTS users (
  name TEXT PRIMARY KEY, role TEXT NOT NULL, hash TEXT NOT NULL,
  disabled INTEGER NOT NULL DEFAULT 0, failures INTEGER NOT NULL DEFAULT 0,
  locked_until REAL NOT NULL DEFAULT 0, created REAL NOT NULL, changed REAL NOT NULL);
CREATE TABLE IF NOT EXISTS sessions (
  token_hash TEXT PRIMARY KEY, user TEXT NOT NULL, csrf TEXT NOT NULL,
  created REAL NOT NULL, seen REAL NOT NULL);
CREATE TABLE IF NOT EXISTS audit (
  id INTEGER PRIMARY KEY, time_unix REAL NOT NULL, time_utc TEXT NOT NULL,
  user TEXT NOT NULL, action TEXT NOT NULL, detail TEXT NOT NULL, ok INTEGER NOT NULL,
  prev_hash TEXT NOT NULL, hash TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS faults (
  id INTEGER PRIMARY KEY, code INTEGER NOT NULL, started REAL NOT NULL, ended REAL,
  message TEXT NOT NULL DEFAULT '', end_note TEXT NOT NULL DEFAULT '');
CREATE INDEX IF NOT EXISTS faults_started ON faults(started);
CREATE TABLE IF NOT EXISTS signoffs (
  id INTEGER PRIMARY KEY, day TEXT NOT NULL, shift INTEGER NOT NULL, sku TEXT NOT NULL,
  user TEXT NOT NULL, time_unix REAL NOT NULL, note TEXT NOT NULL, audit_id INTEGER NOT NULL);
"""


def connect(path: str | Path, *, create: bool = True) -> sqlite3.Connection:
    """An autocommit connection to the web database (created with its tables)."""
    path = Path(path)
    try:
        if create:
            path.parent.mkdir(parents=True, exist_ok=True)
        elif not path.is_file():
            raise PackscanError(f"{path}: no web database here (packscan user add creates it)")
        conn = sqlite3.connect(path, isolation_level=None, timeout=5.0, check_same_thread=False)
        conn.execute("PRAGMA journal_mode=WAL")
        conn.execute("PRAGMA synchronous=FULL")
        conn.executescript(SCHEMA)
    except sqlite3.Error as err:
        raise PackscanError(f"{path}: cannot open the web database: {err}") from None
    return conn
