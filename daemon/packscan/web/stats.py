"""Statistics of stored results per SKU and per shift (pure functions on arrays).

For each group: counts by verdict; mean, standard deviation (n − 1) and range of the
void ratio and of each box dimension over the parts that have the figure; and the
void ratio's capability against its limit. The limit is an upper one, so the
capability is one-sided, Cpk = (limit − mean) / (3 s) (ISO 22514-2's CPU), with the
group's limit (the recipe's, as stored with each result; the smallest where it
changed within the group). Fewer than :data:`MIN_CPK_PARTS` parts give no Cpk.
"""
from __future__ import annotations

import datetime as dt
from dataclasses import dataclass, field

import numpy as np

from ..store.history import FigureTable

MIN_CPK_PARTS = 10
VERDICT_NAMES = {1: "pass", 2: "fail", 3: "indeterminate", 4: "no measurement"}
DIMENSIONS = (("void_ratio", "void ratio", "%"), ("length_mm", "length", "mm"),
              ("width_mm", "width", "mm"), ("height_mm", "height", "mm"))


@dataclass(frozen=True)
class Spread:
    n: int
    mean: float
    std: float
    low: float
    high: float

    @property
    def range(self) -> float:
        return self.high - self.low


@dataclass(frozen=True)
class GroupStats:
    """One SKU in one shift (``shift`` None: the whole range)."""

    sku: str
    day: str | None
    shift: int | None
    counts: dict[str, int]
    spreads: dict[str, Spread]
    limit: float | None
    cpk: float | None
    total: int = 0
    notes: list[str] = field(default_factory=list)


def spread(values: np.ndarray) -> Spread | None:
    values = values[np.isfinite(values)]
    if not len(values):
        return None
    std = float(values.std(ddof=1)) if len(values) > 1 else 0.0
    return Spread(len(values), float(values.mean()), std, float(values.min()), float(values.max()))


def cpk_upper(mean: float, std: float, limit: float) -> float | None:
    """One-sided capability against an upper limit; None when ``std`` is 0."""
    return None if std <= 0 else (limit - mean) / (3.0 * std)


def shift_of(times: np.ndarray, starts_min: list[int], tz=None) -> tuple[np.ndarray, np.ndarray]:
    """(day, shift) of each unix time: ``shift`` the index into ``starts_min`` (local
    minutes after midnight, ascending) of the shift it falls in; ``day`` int64 days since
    1970-01-01 of the date the shift started on (a night shift running past midnight
    keeps the evening's date). The local offset is looked up once per hour of time."""
    hours, where = np.unique(np.floor_divide(times, 3600.0), return_inverse=True)
    offsets = np.array([_utc_offset_s(h * 3600.0, tz) for h in hours])[where] if len(times) else 0.0
    local = times + offsets
    minutes = (local // 60) % 1440
    idx = np.searchsorted(np.asarray(starts_min), minutes, side="right") - 1
    before_first = idx < 0  # before the first start: the last shift of the day before
    idx = np.where(before_first, len(starts_min) - 1, idx)
    day = (local // 86400).astype(np.int64) - before_first.astype(np.int64)
    return day, idx.astype(np.int64)


def iso_day(day: int) -> str:
    return dt.date.fromordinal(int(day) + 719163).isoformat()


def _utc_offset_s(t: float, tz) -> float:
    moment = dt.datetime.fromtimestamp(float(t), tz or dt.timezone.utc)
    if tz is None:
        moment = moment.astimezone()
    return moment.utcoffset().total_seconds()


def factorize(values: np.ndarray) -> tuple[np.ndarray, list]:
    """(int64 codes (n,), the distinct values in order of first appearance) — a dict
    pass, many times faster than sorting strings with ``np.unique``."""
    items = values.tolist()
    index = {v: i for i, v in enumerate(dict.fromkeys(items))}
    return np.fromiter(map(index.__getitem__, items), np.int64, len(items)), list(index)


def group_stats(table: FigureTable, starts_min: list[int], by_shift: bool = True, tz=None) -> list[GroupStats]:
    """Statistics per SKU (and per day and shift with ``by_shift``), in time order of
    each group's first part."""
    if not len(table):
        return []
    keys, _ = factorize(table.sku)
    if by_shift:
        days, shifts = shift_of(table.time, starts_min, tz)
        keys = (keys * 1_000_000 + (days - days.min())) * 16 + shifts
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    order = np.argsort(inverse, kind="stable")  # each group's rows together, in time order
    ends = np.cumsum(np.bincount(inverse))
    starts = ends - np.bincount(inverse)
    out = []
    for group in np.argsort(first):
        rows = order[starts[group]:ends[group]]
        i = first[group]
        out.append(_one_group(table, rows, str(table.sku[i]), iso_day(days[i]) if by_shift else None,
                              int(shifts[i]) if by_shift else None))
    return out


def _one_group(table: FigureTable, rows: np.ndarray, sku: str, day, shift) -> GroupStats:
    """``rows``: the group's row indices."""
    verdicts = table.verdict[rows]
    counts = {name: int((verdicts == code).sum()) for code, name in VERDICT_NAMES.items()}
    spreads = {name: s for name, _, _ in DIMENSIONS if (s := spread(table.figures[name][rows])) is not None}
    limits = table.figures["void_limit"][rows]
    limits = limits[np.isfinite(limits)]
    limit = float(limits.min()) if len(limits) else None
    notes = []
    if len(limits) and limits.max() != limits.min():
        notes.append(f"the limit changed within the group ({limits.min():g}..{limits.max():g} %): "
                     f"Cpk against the smallest")
    cpk = None
    ratio = spreads.get("void_ratio")
    if limit is not None and ratio is not None and ratio.n >= MIN_CPK_PARTS:
        cpk = cpk_upper(ratio.mean, ratio.std, limit)
    return GroupStats(sku, day, shift, counts, spreads, limit, cpk, len(rows), notes)


def trend(times: np.ndarray, values: np.ndarray, buckets: int = 240) -> dict:
    """The series of a trend chart: every part when there are few, else per time bucket
    the mean, lowest and highest (so 100,000 parts draw as fast as 200)."""
    ok = np.isfinite(values)
    times, values = times[ok], values[ok]
    if len(times) <= buckets:
        return {"t": times.tolist(), "mean": values.tolist(), "low": values.tolist(),
                "high": values.tolist()}
    edges = np.linspace(times.min(), times.max(), buckets + 1)
    idx = np.clip(np.searchsorted(edges, times, side="right") - 1, 0, buckets - 1)
    count = np.bincount(idx, minlength=buckets)
    total = np.bincount(idx, weights=values, minlength=buckets)
    low = np.full(buckets, np.inf)
    high = np.full(buckets, -np.inf)
    np.minimum.at(low, idx, values)
    np.maximum.at(high, idx, values)
    used = count > 0
    centres = 0.5 * (edges[:-1] + edges[1:])
    return {"t": centres[used].tolist(), "mean": (total[used] / count[used]).tolist(),
            "low": low[used].tolist(), "high": high[used].tolist()}


def histogram(values: np.ndarray, limit: float | None, bins: int = 30) -> dict:
    """Counts per bin of ``values`` (finite ones), the range widened to show ``limit``."""
    values = values[np.isfinite(values)]
    if not len(values):
        return {"edges": [], "counts": [], "limit": limit}
    lo, hi = float(values.min()), float(values.max())
    if limit is not None:
        lo, hi = min(lo, limit), max(hi, limit)
    if hi <= lo:
        hi = lo + 1.0
    pad = 0.03 * (hi - lo)
    counts, edges = np.histogram(values, bins=bins, range=(lo - pad, hi + pad))
    return {"edges": edges.tolist(), "counts": counts.tolist(), "limit": limit}
