"""The audit trail: who did what, when, hash-chained like the results.

Every row's hash is the results' chain hash (:mod:`packscan.store.chain`) over the
previous row's hash and the row's columns (:data:`COLUMNS`); editing, deleting or
reordering a row breaks the chain from there on and :meth:`AuditTrail.verify` names
the first bad row. Actions: :data:`ACTIONS`.
"""
from __future__ import annotations

import datetime as dt
import json
import sqlite3
import time

from ..errors import PackscanError
from ..store import chain

COLUMNS = ("id", "time_unix", "time_utc", "user", "action", "detail", "ok", "prev_hash")
ACTIONS = ("login", "login_failed", "logout", "teach", "verify_request", "config_reload",
           "export", "signoff", "user_add", "user_passwd", "user_disable", "user_enable")


class AuditTrail:
    """``record(user, action, detail, ok)`` appends one row; ``rows()``, ``verify()``."""

    def __init__(self, conn: sqlite3.Connection, clock=time.time):
        self.conn, self.clock = conn, clock

    def record(self, user: str, action: str, detail: dict | None = None, ok: bool = True) -> int:
        """Append one entry (its own transaction, chained to the last); returns its id."""
        if action not in ACTIONS:
            raise PackscanError(f"audit: {action!r} is not an action (allowed: {', '.join(ACTIONS)})")
        now = float(self.clock())
        text = json.dumps(detail or {}, separators=(",", ":"), sort_keys=True, ensure_ascii=False,
                          default=str)
        try:
            self.conn.execute("BEGIN IMMEDIATE")
            last = self.conn.execute("SELECT id, hash FROM audit ORDER BY id DESC LIMIT 1").fetchone()
            row_id, prev = (last[0] + 1, last[1]) if last else (1, chain.GENESIS)
            values = (row_id, now, _utc(now), user, action, text, int(bool(ok)), prev)
            self.conn.execute(f"INSERT INTO audit ({', '.join(COLUMNS)}, hash) VALUES "
                              f"({', '.join('?' * (len(COLUMNS) + 1))})",
                              values + (chain.row_hash(values),))
            self.conn.execute("COMMIT")
        except sqlite3.Error as err:
            if self.conn.in_transaction:
                self.conn.execute("ROLLBACK")
            raise PackscanError(f"audit: cannot record {action} by {user}: {err}") from None
        return row_id

    def rows(self, limit: int = 200, offset: int = 0) -> list[dict]:
        """Newest first."""
        cur = self.conn.execute(f"SELECT {', '.join(COLUMNS)}, hash FROM audit ORDER BY id DESC "
                                f"LIMIT ? OFFSET ?", (limit, offset))
        out = []
        for row in cur:
            entry = dict(zip(COLUMNS + ("hash",), row))
            entry["detail"] = json.loads(entry["detail"])
            entry["ok"] = bool(entry["ok"])
            out.append(entry)
        return out

    def count(self) -> int:
        return self.conn.execute("SELECT COUNT(*) FROM audit").fetchone()[0]

    def verify(self) -> tuple[bool, int | None, str]:
        """(ok, first bad row id or None, one-line message) over the whole trail."""
        cur = self.conn.execute(f"SELECT {', '.join(COLUMNS)}, hash FROM audit ORDER BY id")
        ok, bad, message, _ = chain.check_rows(cur)
        return ok, bad, message.replace("results", "audit entries")


def _utc(t: float) -> str:
    return dt.datetime.fromtimestamp(t, dt.timezone.utc).isoformat(timespec="milliseconds")
