"""Read-only queries on the results database for the web interface: a filtered, paged
history, one result, a CSV-ready range and the figures statistics are made from.

Opens ``results.sqlite3`` read-only (``mode=ro``; WAL lets it read beside the daemon,
which stays the only writer) and never changes it. Filters are SQL parameters, never
text pasted into the query. Figures are pulled out of the stored JSON by SQLite's
``json_extract``, so a range of 100,000 results is read without parsing them in Python.
"""
from __future__ import annotations

import json
import sqlite3
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import PackscanError
from . import chain
from .results import _JSON_COLUMNS, DB_NAME

#: the figures statistics and exports use, in their column order
FIGURES = ("length_mm", "width_mm", "height_mm", "box_volume_mm3", "object_volume_mm3",
           "void_ratio", "void_limit", "void_uncertainty")


@dataclass(frozen=True)
class Filter:
    """Which results: ``since <= time < until`` (unix s), recipe (SKU), VERDICT,
    PART_ID, RESULT_SEQ (the stored ``sequence``); None means any."""

    since: float | None = None
    until: float | None = None
    sku: str | None = None
    verdict: int | None = None
    part_id: int | None = None
    sequence: int | None = None

    def where(self) -> tuple[str, list]:
        terms, params = [], []
        for column, op, value in (("time_unix", ">=", self.since), ("time_unix", "<", self.until),
                                  ("recipe", "=", self.sku), ("verdict", "=", self.verdict),
                                  ("part_id", "=", self.part_id), ("sequence", "=", self.sequence)):
            if value is not None:
                terms.append(f"{column} {op} ?")
                params.append(value)
        return (" WHERE " + " AND ".join(terms)) if terms else "", params


@dataclass(frozen=True)
class FigureTable:
    """Columns of a range of results for statistics: ``id`` int64 (n,) row ids, ``time`` float64 (n,) unix s,
    ``sku`` (n,) str, ``verdict`` int64 (n,), ``figures`` {name: float64 (n,), NaN where
    a result has none} for every name of :data:`FIGURES`."""

    id: np.ndarray
    time: np.ndarray
    sku: np.ndarray
    verdict: np.ndarray
    figures: dict[str, np.ndarray]

    def __len__(self) -> int:
        return len(self.time)

    def where(self, mask: np.ndarray) -> "FigureTable":
        return FigureTable(self.id[mask], self.time[mask], self.sku[mask], self.verdict[mask],
                           {k: v[mask] for k, v in self.figures.items()})

    @staticmethod
    def join(parts: list["FigureTable"]) -> "FigureTable":
        return FigureTable(*(np.concatenate([getattr(p, k) for p in parts]) for k in ("id", "time", "sku", "verdict")),
                           {k: np.concatenate([p.figures[k] for p in parts]) for k in FIGURES})


class History:
    """Read-only view of a data folder's results (``data_dir`` as in ``storage.data_dir``)."""

    def __init__(self, data_dir: str | Path):
        self.path = Path(data_dir) / DB_NAME
        self._conn: sqlite3.Connection | None = None

    def _db(self) -> sqlite3.Connection | None:
        """The connection, opened once the daemon has made the database (None before)."""
        if self._conn is None and self.path.is_file():
            try:
                self._conn = sqlite3.connect(f"file:{self.path}?mode=ro", uri=True,
                                             check_same_thread=False)
            except sqlite3.Error as err:
                raise PackscanError(f"{self.path}: cannot read the results: {err}") from None
        return self._conn

    def _rows(self, sql: str, params=()) -> list:
        db = self._db()
        if db is None:
            return []
        try:
            return db.execute(sql, params).fetchall()
        except sqlite3.Error as err:
            raise PackscanError(f"{self.path}: query failed: {err}") from None

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    # ------------------------------------------------------------------ history
    def count(self, flt: Filter = Filter()) -> int:
        where, params = flt.where()
        rows = self._rows(f"SELECT COUNT(*) FROM results{where}", params)
        return rows[0][0] if rows else 0

    def page(self, flt: Filter = Filter(), offset: int = 0, limit: int = 50) -> list[dict]:
        """Results matching ``flt``, newest first."""
        where, params = flt.where()
        return [self._as_dict(r) for r in self._rows(
            f"SELECT {', '.join(chain.COLUMNS)}, hash FROM results{where} ORDER BY id DESC "
            f"LIMIT ? OFFSET ?", params + [int(limit), int(offset)])]

    def get(self, row_id: int) -> dict | None:
        rows = self._rows(f"SELECT {', '.join(chain.COLUMNS)}, hash FROM results WHERE id = ?",
                          (int(row_id),))
        return self._as_dict(rows[0]) if rows else None

    def skus(self) -> list[str]:
        return [r[0] for r in self._rows("SELECT DISTINCT recipe FROM results WHERE recipe != '' "
                                         "ORDER BY recipe")]

    def capture_folder(self, row_id: int) -> Path | None:
        rows = self._rows("SELECT folder FROM captures WHERE result_id = ?", (int(row_id),))
        if not rows:
            return None
        folder = Path(rows[0][0])
        return folder if folder.is_absolute() else self.path.parent / "captures" / folder

    def export_rows(self, flt: Filter, batch: int = 2000):
        """Yields results matching ``flt`` oldest first, in batches (for a streamed CSV)."""
        where, params = flt.where()
        last = 0
        while True:
            extra = (" AND " if where else " WHERE ") + "id > ?"
            rows = self._rows(f"SELECT {', '.join(chain.COLUMNS)}, hash FROM results{where}{extra} "
                              f"ORDER BY id LIMIT ?", params + [last, batch])
            if not rows:
                return
            yield [self._as_dict(r) for r in rows]
            last = rows[-1][0]

    def figure_table(self, flt: Filter = Filter(), after_id: int = 0, limit: int | None = None) -> FigureTable:
        """The statistics' columns of the results matching ``flt`` with id > ``after_id``
        (the newest ``limit`` of them when given), oldest first."""
        where, params = flt.where()
        where += (" AND " if where else " WHERE ") + "id > ?"
        picks = ", ".join(f"json_extract(figures, '$.{name}')" for name in FIGURES)
        order = "ORDER BY id DESC LIMIT ?" if limit else "ORDER BY id"
        rows = self._rows(f"SELECT id, time_unix, recipe, verdict, {picks} FROM results{where} {order}",
                          params + [after_id] + ([int(limit)] if limit else []))
        if limit:
            rows.reverse()
        if not rows:
            empty = np.zeros(0)
            return FigureTable(empty.astype(np.int64), empty, np.zeros(0, dtype=object), empty.astype(np.int64),
                               {name: empty for name in FIGURES})
        cols = list(zip(*rows))
        figures = {name: np.array(cols[4 + i], dtype=np.float64) for i, name in enumerate(FIGURES)}
        return FigureTable(np.array(cols[0], dtype=np.int64), np.array(cols[1], dtype=np.float64),
                           np.array([r or "" for r in cols[2]], dtype=object),
                           np.array([-1 if v is None else v for v in cols[3]], dtype=np.int64), figures)

    @staticmethod
    def _as_dict(row) -> dict:
        out = dict(zip(chain.COLUMNS + ("hash",), row))
        for name in _JSON_COLUMNS:
            out[name] = None if out[name] is None else json.loads(out[name])
        return out
