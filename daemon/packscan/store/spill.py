"""Results that could not be stored before shutdown (disk full, I/O error): their rows,
ids and hashes as assigned, kept in a file beside the database until the next start
writes them in, in order.

The file holds one JSON array per line (the row's columns and its hash). It is written
whole to a temporary name, synced and renamed, so a crash leaves either the old file
or the new one. Where even that write fails (the disk is full), every row goes to the
log (the journal keeps its own space) as one line: nothing is lost without a trace.
"""
from __future__ import annotations

import json
import logging
import os
from pathlib import Path
from typing import Callable, Sequence

from . import chain

log = logging.getLogger("packscan.store")
SPILL_NAME = "results-unstored.jsonl"


def write_spill(path: Path, rows: Sequence[tuple]) -> bool:
    """Write ``rows`` to ``path`` (replacing it); True when they are on disk. On failure
    each row is logged instead (critical, one line each) and False returned."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as out:
            for row in rows:
                out.write(json.dumps(list(row), separators=(",", ":"), ensure_ascii=False) + "\n")
            out.flush()
            os.fsync(out.fileno())
        os.replace(tmp, path)
        return True
    except OSError as err:
        log.critical("store: cannot keep %d unstored result(s) in %s (%s); they follow, one "
                     "per line", len(rows), path, err)
        for row in rows:
            log.critical("store: unstored result %s: %s", row[0],
                         json.dumps(list(row), separators=(",", ":"), ensure_ascii=False))
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
        return False


def read_spill(path: Path, next_id: int, head: str, key: bytes | None,
               stored: Callable[[tuple], bool] = lambda row: False) -> list[tuple]:
    """The rows of the spill file ``path`` that continue the stored chain (ids from
    ``next_id``, the first one's previous hash ``head``, each hash its own). Rows before
    ``next_id`` for which ``stored(row)`` holds (the same id and hash in the database:
    a start that stopped while writing them in) are passed over.

    Raises ValueError naming the file, line and what is wrong where a line is malformed
    or does not continue the chain (the file is then left for a technician)."""
    rows: list[tuple] = []
    width = len(chain.COLUMNS) + 1
    with open(path, encoding="utf-8") as src:
        for number, line in enumerate(src, 1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError as err:
                raise ValueError(f"{path}: line {number}: not JSON ({err.msg})") from None
            if not isinstance(row, list) or len(row) != width:
                raise ValueError(f"{path}: line {number}: not a result row of {width} values")
            row = tuple(row)
            if isinstance(row[0], int) and row[0] < next_id and stored(row):
                continue
            if row[0] != next_id:
                raise ValueError(f"{path}: line {number}: row id {row[0]!r}, expected {next_id}")
            if row[-2] != head:
                raise ValueError(f"{path}: line {number}: row {next_id} does not continue the "
                                 f"stored chain (its previous hash differs)")
            if chain.row_hash(row[:-1], key) != row[-1]:
                raise ValueError(f"{path}: line {number}: row {next_id}: hash does not match "
                                 f"its values")
            rows.append(row)
            next_id, head = next_id + 1, row[-1]
    return rows
