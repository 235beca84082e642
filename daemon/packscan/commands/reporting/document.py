"""The batch report as a document: sections of plain blocks that the PDF and HTML
renderers (:mod:`.pdf`, :mod:`.html`) draw the same way. Page one (the first section)
carries the warnings, the identity of the batch and its counts."""
from __future__ import annotations

from dataclasses import dataclass, field

from ...compliance import REASONS, rules
from .batch import BatchReport, Distribution, period_text


@dataclass(frozen=True)
class Text:
    text: str
    style: str = ""  # "" | "warning" | "small" | "ok"


@dataclass(frozen=True)
class Table:
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    widths: tuple[float, ...]  # relative column widths
    mono: bool = False


@dataclass(frozen=True)
class Histogram:
    distribution: Distribution


@dataclass(frozen=True)
class Pictures:
    items: tuple[tuple[str, bytes | None], ...]  # (caption, PNG or None: not kept)


@dataclass(frozen=True)
class Signatures:
    roles: tuple[str, ...]


@dataclass
class Section:
    title: str
    blocks: list = field(default_factory=list)
    new_page: bool = False
    keep_mm: float = 30.0  # the PDF starts a new page unless this much room is left


TITLE = "Batch report: GB 23350 excessive-packaging inspection"


def _num(x, spec=".2f", unit="") -> str:
    return "-" if x is None else f"{format(x, spec)}{unit}"


def _page_one(r: BatchReport) -> Section:
    s = Section(TITLE)
    if r.warnings:
        s.blocks += [Text(w, "warning") for w in r.warnings]
    else:
        s.blocks.append(Text("Hash chain verified; every covered result matches its stored hash; "
                             "no self-check failed or was stale in the period.", "ok"))
    recipe = r.recipe
    rows = [("SKU", r.sku), ("product", recipe.name if recipe else "-"),
            ("period", period_text(r)), ("results", str(len(r.results))),
            ("station", ", ".join(r.stations) or "not recorded"), ("results store", r.data_dir),
            ("standard", rules.RULES_NAME.get(recipe.edition, "-") if recipe else "-"),
            ("report made", r.generated)]
    s.blocks.append(Table(("", ""), tuple(rows), (1, 4)))
    counts = tuple((name, str(n), _share(n, len(r.results))) for name, n in r.counts.items())
    s.blocks.append(Table(("verdict", "results", "share"), counts, (2, 1, 1)))
    d = r.distribution
    if d.n:
        s.blocks.append(Text(f"Void ratio of {d.n} measured parts: min {d.minimum:.2f} %, median "
                             f"{d.median:.2f} %, mean {d.mean:.2f} %, max {d.maximum:.2f} %; "
                             f"{d.over_limit} over the limit ({', '.join(f'{x:g} %' for x in d.limits)})."))
    return s


def _box(reference) -> str:
    if isinstance(reference, dict):
        reference = [reference.get(k) for k in ("length", "width", "height")]
    try:
        return " x ".join(f"{float(x):g}" for x in reference) + " mm"
    except (TypeError, ValueError):
        return str(reference)


def _share(n: int, total: int) -> str:
    return "-" if not total else f"{100.0 * n / total:.1f} %"


def _station(r: BatchReport) -> Section:
    s = Section("Station, calibration and self-check")
    sc = r.self_check
    states = tuple((state, str(n)) for state, n in sorted(sc.by_state.items()))
    s.blocks.append(Text("Self-check state under which each result was judged (as the station "
                         "recorded it):"))
    s.blocks.append(Table(("self-check state", "results"), states, (3, 1)))
    checks = tuple((t, {True: "passed", False: "FAILED", None: "-"}[p]) for t, p in sc.checks)
    if checks:
        s.blocks.append(Table(("reference-box check named by the results (UTC)", "outcome"), checks, (3, 1)))
    s.blocks.append(Text("Calibration: " + (", ".join(sc.calibrations) or "not recorded")))
    last = sc.last_record
    if last:
        err = last.get("error") or {}
        errors = ", ".join(f"{k[0].upper()} {v:+.2f} mm" for k, v in err.items()) or last.get("message", "-")
        s.blocks.append(Text(f"Last reference-box check in the data folder: {last.get('time')}, "
                             f"{'passed' if last.get('passed') else 'FAILED'}; errors {errors} "
                             f"(tolerance {_num(last.get('tolerance_mm'), 'g', ' mm')}; reference box "
                             f"{_box(last.get('reference'))})"))
    else:
        s.blocks.append(Text("No reference-box check record in the data folder."))
    return s


def _recipe(r: BatchReport) -> Section:
    s = Section("Recipe, edition, rules and sources")
    recipe = r.recipe
    if recipe is None:
        s.blocks.append(Text(f"Recipe {r.sku} is not in {r.recipes_file}.", "warning"))
        return s
    s.blocks.append(Text(f"{recipe.sku} (index {recipe.index}): {recipe.name}; edition {recipe.edition}, "
                         f"category {recipe.category}, {recipe.layers} layers declared; recipe as in "
                         f"{r.recipes_file} when this report was made."))
    products = tuple((p.name or "-", f"{p.pieces} x {p.net_content:g} {p.unit}", p.tea_kind or p.kind or "-")
                     for p in recipe.products)
    s.blocks.append(Table(("product", "net content", "kind"), products, (3, 2, 1)))
    rows = tuple((x.title, "-" if x.limit is None else f"{x.limit:g} {x.unit}".strip()
                  if isinstance(x.limit, float) else str(x.limit), x.source + (f". {x.why}" if x.why else ""))
                 for x in r.rules)
    s.blocks.append(Table(("requirement", "limit", "source"), rows, (3, 1, 5)))
    s.blocks.append(Text("Figures from press reports of the amendments are cited as such, not as the "
                         "standard's text; a recipe may state its own figure, and the source then "
                         "says 'stated in the recipe'.", "small"))
    return s


def _outcomes(r: BatchReport) -> Section:
    s = Section("Outcomes: reasons and requirements")
    reasons = tuple((REASONS.get(code, (None, code))[1], str(n)) for code, n in
                    sorted(r.reasons.items(), key=lambda kv: -kv[1]))
    s.blocks.append(Table(("reason a part was not a pass", "results"), reasons or (("none", "0"),), (5, 1)))
    statuses = ("pass", "fail", "indeterminate", "not_checked", "not_applicable")
    rows = tuple((name, *(str(by.get(st, 0)) for st in statuses)) for name, by in r.requirements.items())
    if rows:
        s.blocks.append(Table(("requirement",) + tuple(x.replace("_", " ") for x in statuses), rows,
                              (3, 1, 1, 1.4, 1.4, 1.4)))
    return s


def _distribution(r: BatchReport) -> Section:
    s = Section("Void ratio: distribution and the limit")
    if not r.distribution.n:
        s.blocks.append(Text("No void ratio was measured in the period."))
        return s
    s.blocks.append(Histogram(r.distribution))
    u = r.uncertainty
    if u.get("n"):
        s.blocks.append(Text(f"Measurement uncertainty of the void ratio (expanded, k = 2), over "
                             f"{u['n']} parts: median {u['median']:.2f} pp, 95th percentile "
                             f"{u['p95']:.2f} pp, max {u['max']:.2f} pp. Decision rule: "
                             + ("ISO 14253-1 guard band (pass when X + U <= limit, fail when "
                                "X - U > limit, otherwise indeterminate: check by hand)." if r.guard_band
                                else "plain comparison X <= limit (guard band off).")))
    return s


def _worst(r: BatchReport) -> Section:
    s = Section("The worst parts", new_page=True)
    if not r.worst:
        s.blocks.append(Text("No measured part in the period."))
        return s
    rows = tuple((str(c.id), c.time_utc[:19], str(c.part_id), c.verdict, _num(c.void_ratio),
                  _num(c.limit, "g"), _num(c.uncertainty)) for c, _ in r.worst)
    s.blocks.append(Table(("result", "time (UTC)", "part", "verdict", "X %", "limit %", "U pp"), rows,
                          (1, 2.4, 1, 1.6, 1, 1, 1)))
    s.blocks.append(Pictures(tuple((f"result {c.id}: X = {_num(c.void_ratio)} %, {c.verdict}"
                                    + ("" if png else " (capture not kept)"), png) for c, png in r.worst)))
    return s


def _signatures() -> Section:
    s = Section("Signatures", keep_mm=75.0)
    s.blocks.append(Text("The undersigned have checked this report against the results store "
                         "(packscan results --verify, and the hashes listed below)."))
    s.blocks.append(Signatures(("Prepared by (quality)", "Checked by", "Inspector")))
    return s


def _hashes(r: BatchReport) -> Section:
    s = Section("Every covered result and its hash", new_page=True)
    s.blocks.append(Text(f"{len(r.results)} results. SHA-256 over these hashes (one per line, in this "
                         f"order, no final newline): {r.chain.digest}. Check with: packscan results "
                         f"--data {r.data_dir} --verify; packscan results --since ... --until ... --csv "
                         f"lists each result's hash.", "small"))
    bad = set(r.chain.covered_bad)
    rows = tuple((str(c.id), c.time_utc[:19], c.verdict, c.hash + ("  BAD" if c.id in bad else ""))
                 for c in r.results)
    s.blocks.append(Table(("id", "time (UTC)", "verdict", "hash (SHA-256)"), rows, (0.6, 2.1, 1.6, 7.2), mono=True))
    return s


def build(report: BatchReport) -> list[Section]:
    """The report's sections, page one first."""
    return [_page_one(report), _station(report), _recipe(report), _outcomes(report),
            _distribution(report), _worst(report), _signatures(), _hashes(report)]
