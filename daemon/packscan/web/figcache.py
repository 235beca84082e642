"""The statistics' columns of the newest results, held in memory and topped up.

Stored results are never changed (the hash chain would show it) and ids only grow, so
the cache reads each result once: at the first request (or the warm-up at start) the
newest :data:`MAX_ROWS`, then only rows with a higher id. A range the cache does not
reach back to is read from the database directly.
"""
from __future__ import annotations

import threading

import numpy as np

from ..store.history import FigureTable, Filter, History

MAX_ROWS = 1_000_000   # about 100 MB of columns


class FigureCache:
    def __init__(self, history: History, max_rows: int = MAX_ROWS):
        self.history, self.max_rows = history, max_rows
        self._table: FigureTable | None = None
        self._complete = False  # the cache holds every stored result
        self._lock = threading.Lock()

    def refresh(self) -> FigureTable:
        with self._lock:
            if self._table is None:
                self._table = self.history.figure_table(limit=self.max_rows)
                self._complete = len(self._table) < self.max_rows
            else:
                last = int(self._table.id[-1]) if len(self._table) else 0
                new = self.history.figure_table(after_id=last)
                if len(new):
                    table = FigureTable.join([self._table, new])
                    if len(table) > self.max_rows:
                        table, self._complete = table.where(np.arange(len(table)) >= len(table) - self.max_rows), False
                    self._table = table
            return self._table

    def table(self, since: float | None = None, until: float | None = None) -> FigureTable:
        """The results with ``since <= time < until``."""
        table = self.refresh()
        oldest = float(table.time[0]) if len(table) else None
        if not self._complete and (since is None or oldest is None or since < oldest):
            return self.history.figure_table(Filter(since=since, until=until))
        mask = np.ones(len(table), dtype=bool)
        if since is not None:
            mask &= table.time >= since
        if until is not None:
            mask &= table.time < until
        return table.where(mask)

    def skus(self) -> list[str]:
        table = self.refresh()
        return sorted(s for s in set(table.sku.tolist()) if s) if self._complete else self.history.skus()
