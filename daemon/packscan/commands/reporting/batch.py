"""What a batch report says, gathered from the results store: :func:`gather` reads, the
rest are pure summaries of the stored rows (plain dicts as :meth:`ResultStore.query`
returns them).

A row belongs to the report's SKU when it was judged with that recipe (``recipe``), or
when it got no verdict (VERDICT 4, no recipe recorded) while that recipe was selected
(``recipe_index``). Times are unix seconds; ratios percent; uncertainties percentage
points (k = 2).
"""
from __future__ import annotations

import datetime as dt
import hashlib
import statistics
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...calibrate import read_record
from ...compliance import Recipe, Requirement
from ...compliance.codes import VerdictCode
from ...compliance.verdict import recipe_rules
from ...config.recipes import RecipeBook
from ...store import ResultStore
from .pictures import capture_picture

VERDICT_NAMES = {int(VerdictCode.PASS): "pass", int(VerdictCode.FAIL): "fail",
                 int(VerdictCode.INDETERMINATE): "indeterminate",
                 int(VerdictCode.NO_MEASUREMENT): "no measurement"}
#: self-check states in which a part is not known to be measured right
BAD_SELF_CHECK = ("failed", "stale")


@dataclass(frozen=True)
class Covered:
    """One stored result the report covers."""

    id: int
    time_utc: str
    part_id: int | None
    verdict: str
    reasons: tuple[str, ...]
    void_ratio: float | None
    limit: float | None
    uncertainty: float | None
    hash: str
    self_check: str | None
    capture: Path | None

    @property
    def excess(self) -> float:
        """How far the void ratio is over its limit, pp (-inf where there is none)."""
        if self.void_ratio is None or self.limit is None:
            return -np.inf
        return self.void_ratio - self.limit


@dataclass(frozen=True)
class Distribution:
    """Histogram of the void ratio, percent: ``edges`` (n + 1) and ``counts`` (n)."""

    edges: tuple[float, ...]
    counts: tuple[int, ...]
    limits: tuple[float, ...]
    n: int
    minimum: float | None = None
    median: float | None = None
    mean: float | None = None
    maximum: float | None = None
    over_limit: int = 0


@dataclass(frozen=True)
class Chain:
    """The store's hash chain (all of it) and the covered rows each on its own."""

    ok: bool
    message: str
    first_bad: int | None
    covered_bad: tuple[int, ...]
    digest: str  # SHA-256 over the covered rows' hashes, one per line, in id order


@dataclass(frozen=True)
class SelfCheck:
    """The reference-box self-check over the period, as each result recorded it, and the
    last check's record in the data folder."""

    by_state: dict[str, int]
    checks: tuple[tuple[str, bool | None], ...]  # (time, passed) of the checks results name
    calibrations: tuple[str, ...]
    last_record: dict | None


@dataclass
class BatchReport:
    sku: str
    recipe: Recipe | None
    recipes_file: str
    since: float
    until: float
    generated: str
    data_dir: str
    stations: tuple[str, ...]
    results: list[Covered]
    counts: dict[str, int]
    reasons: dict[str, int]
    requirements: dict[str, dict[str, int]]
    distribution: Distribution
    worst: list[tuple[Covered, bytes | None]]
    uncertainty: dict
    rules: list[Requirement]
    guard_band: bool
    chain: Chain
    self_check: SelfCheck
    warnings: list[str] = field(default_factory=list)


def _utc(t: float) -> str:
    return dt.datetime.fromtimestamp(t, dt.timezone.utc).isoformat(timespec="seconds")


def belongs(row: dict, sku: str, recipe: Recipe | None) -> bool:
    if row.get("recipe"):
        return row["recipe"] == sku
    return recipe is not None and row.get("recipe_index") == recipe.index


def covered(row: dict, captures: dict[int, Path]) -> Covered:
    figures = row.get("figures") or {}
    extra = row.get("extra") or {}
    station = extra.get("station") or {}
    return Covered(row["id"], row["time_utc"], row.get("part_id"),
                   VERDICT_NAMES.get(row.get("verdict"), f"code {row.get('verdict')}"),
                   tuple(row.get("reasons") or ()), figures.get("void_ratio"),
                   figures.get("void_limit"), figures.get("void_uncertainty"), row["hash"],
                   station.get("self_check"), captures.get(row["id"]))


def distribution(results: list[Covered], bins: int = 24) -> Distribution:
    """The void ratios' histogram over their range, widened to show the limits."""
    x = np.array([r.void_ratio for r in results if r.void_ratio is not None], dtype=float)
    limits = tuple(sorted({r.limit for r in results if r.limit is not None}))
    if x.size == 0:
        return Distribution((), (), limits, 0)
    lo, hi = float(min(x.min(), *limits)), float(max(x.max(), *limits))
    pad = max(0.5, 0.05 * (hi - lo))
    counts, edges = np.histogram(x, bins=bins, range=(lo - pad, hi + pad))
    over = sum(1 for r in results if r.void_ratio is not None and r.limit is not None
               and r.void_ratio > r.limit)
    return Distribution(tuple(float(e) for e in edges), tuple(int(c) for c in counts), limits,
                        int(x.size), float(x.min()), float(np.median(x)), float(x.mean()),
                        float(x.max()), over)


def uncertainty_summary(results: list[Covered]) -> dict:
    u = sorted(r.uncertainty for r in results if r.uncertainty is not None)
    if not u:
        return {"n": 0}
    return {"n": len(u), "median": statistics.median(u), "p95": u[min(len(u) - 1, int(0.95 * len(u)))],
            "max": u[-1]}


def self_check_summary(rows: list[dict], last_record: dict | None) -> SelfCheck:
    states: dict[str, int] = {}
    checks: dict[str, bool | None] = {}
    calibrations: dict[str, None] = {}
    for row in rows:
        station = (row.get("extra") or {}).get("station")
        if not station:
            states["not recorded"] = states.get("not recorded", 0) + 1
            continue
        state = station.get("self_check") or "not recorded"
        states[state] = states.get(state, 0) + 1
        if station.get("self_check_time"):
            checks[station["self_check_time"]] = station.get("self_check_passed")
        if station.get("calibration"):
            calibrations[station["calibration"]] = None
    return SelfCheck(states, tuple(sorted(checks.items())), tuple(calibrations), last_record)


def counts_of(rows: list[dict], results: list[Covered]) -> tuple[dict, dict, dict]:
    """(results by verdict, by reason, by requirement and status)."""
    verdicts = {name: 0 for name in VERDICT_NAMES.values()}
    reasons: dict[str, int] = {}
    requirements: dict[str, dict[str, int]] = {}
    for r in results:
        verdicts[r.verdict] = verdicts.get(r.verdict, 0) + 1
        for reason in r.reasons:
            reasons[reason] = reasons.get(reason, 0) + 1
    for row in rows:
        for req in (row.get("extra") or {}).get("requirements") or ():
            by_status = requirements.setdefault(req.get("name", "?"), {})
            by_status[req.get("status", "?")] = by_status.get(req.get("status", "?"), 0) + 1
    return verdicts, reasons, requirements


def page_one_warnings(report: BatchReport) -> list[str]:
    """What page one must say before anything else: a broken chain, a result that does
    not match its hash, a self-check failed or stale in the period."""
    out = []
    chain = report.chain
    if not chain.ok:
        out.append(f"HASH CHAIN BROKEN: {chain.message} (first bad row {chain.first_bad}): the "
                   f"store is not as it was written; do not rely on this report without an inquiry")
    if chain.covered_bad:
        shown = ", ".join(str(i) for i in chain.covered_bad[:10])
        more = "" if len(chain.covered_bad) <= 10 else f" and {len(chain.covered_bad) - 10} more"
        out.append(f"{len(chain.covered_bad)} result(s) of this period do not match their stored "
                   f"hash or chain: row(s) {shown}{more}")
    bad = {s: n for s, n in report.self_check.by_state.items() if s in BAD_SELF_CHECK}
    failed_checks = [t for t, passed in report.self_check.checks if passed is False]
    if bad or failed_checks:
        parts = [f"{n} result(s) under a {s} self-check (not judged: VERDICT 4)" for s, n in bad.items()]
        if failed_checks:
            parts.append(f"failed check(s) at {', '.join(failed_checks)}")
        out.append("REFERENCE-BOX SELF-CHECK FAILED OR STALE IN THE PERIOD: " + "; ".join(parts))
    if report.self_check.by_state.get("not required"):
        out.append(f"{report.self_check.by_state['not required']} result(s) were judged with the "
                   f"self-check not required by the station's configuration")
    if report.recipe is None:
        out.append(f"recipe {report.sku} is not in {report.recipes_file}: its rules are not shown")
    if not report.results:
        out.append("no results of this SKU in the period")
    return out


def gather(store: ResultStore, book: RecipeBook, sku: str, since: float, until: float, *,
           verification: Path | None, worst: int = 6, now: float) -> BatchReport:
    """Everything the report says, read from ``store`` (opened read-only)."""
    recipe = book.recipes.get(sku)
    rows = [r for r in store.query(since=since, until=until) if belongs(r, sku, recipe)]
    captures = {rid: store.captures.folder / name for rid, name, _ in store.captures.kept()}
    results = [covered(r, captures) for r in rows]
    ok, first_bad, message, _ = store.verify_detail()
    hashes = "\n".join(r.hash for r in results)
    chain = Chain(ok, message, first_bad, tuple(store.unverified([r.id for r in results])),
                  hashlib.sha256(hashes.encode("ascii")).hexdigest())
    verdicts, reasons, requirements = counts_of(rows, results)
    ranked = sorted((r for r in results if r.void_ratio is not None), key=lambda r: -r.excess)[:worst]
    report = BatchReport(
        sku=sku, recipe=recipe, recipes_file=book.path, since=since, until=until,
        generated=_utc(now), data_dir=str(store.data_dir),
        stations=tuple(dict.fromkeys(name for r in rows
                                     if (name := ((r.get("extra") or {}).get("station") or {}).get("name")))),
        results=results, counts=verdicts, reasons=reasons, requirements=requirements,
        distribution=distribution(results), worst=[(r, capture_picture(r.capture)) for r in ranked],
        uncertainty=uncertainty_summary(results),
        rules=recipe_rules(recipe, book.options) if recipe is not None else [],
        guard_band=book.options.guard_band, chain=chain,
        self_check=self_check_summary(rows, read_record(verification) if verification else None))
    report.warnings = page_one_warnings(report)
    return report


def period_text(report: BatchReport) -> str:
    return f"{_utc(report.since)} to {_utc(report.until)} (UTC)"
