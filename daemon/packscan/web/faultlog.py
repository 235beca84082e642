"""The fault log: every FAULT_CODE the station raised, with start, end and duration.

Written by the web process from the daemon's raise/clear events (:mod:`.bridge`); a
fault still open when the web process starts again was left by a run that stopped, and
is closed at that start with a note saying so.
"""
from __future__ import annotations

import sqlite3
import time


class FaultLog:
    def __init__(self, conn: sqlite3.Connection, clock=time.time):
        self.conn, self.clock = conn, clock

    def close_left_open(self, note: str = "the station or its web interface stopped") -> int:
        cur = self.conn.execute("UPDATE faults SET ended = ?, end_note = ? WHERE ended IS NULL",
                                (self.clock(), note))
        return cur.rowcount

    def event(self, code: int, raised: bool, when: float, message: str = "") -> None:
        if raised:
            open_ = self.conn.execute("SELECT id FROM faults WHERE code = ? AND ended IS NULL",
                                      (code,)).fetchone()
            if open_ is None:
                self.conn.execute("INSERT INTO faults (code, started, message) VALUES (?, ?, ?)",
                                  (code, when, message))
        else:
            self.conn.execute("UPDATE faults SET ended = ?, end_note = ? WHERE code = ? AND ended IS NULL",
                              (when, message, code))

    def rows(self, limit: int = 200, offset: int = 0, since: float | None = None) -> list[dict]:
        """Newest first; ``duration_s`` runs to now for a fault still open."""
        now = self.clock()
        cur = self.conn.execute("SELECT id, code, started, ended, message, end_note FROM faults "
                                "WHERE started >= ? ORDER BY started DESC LIMIT ? OFFSET ?",
                                (since if since is not None else -1e300, limit, offset))
        return [{"id": r[0], "code": r[1], "started": r[2], "ended": r[3], "message": r[4],
                 "end_note": r[5], "open": r[3] is None,
                 "duration_s": (r[3] if r[3] is not None else now) - r[2]} for r in cur]

    def count(self) -> int:
        return self.conn.execute("SELECT COUNT(*) FROM faults").fetchone()[0]
