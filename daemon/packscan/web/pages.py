"""The pages (GET): live view and its event stream, results and a part, statistics,
faults and the station, users and the audit trail."""
from __future__ import annotations

import asyncio
import datetime as dt
import json
import time
from pathlib import Path
from urllib.parse import urlencode

import cv2
import numpy as np
from aiohttp import web

from ..capture import read_capture
from ..errors import PackscanError
from ..station.recording import PREVIEW_NAME
from ..store.history import Filter
from . import stats as st
from .app import KEY_USER, BadRequest, ctx_of, require
from .explain import VERDICT_WORDS, fault_row, why
from .render import gray_png, height_map_png
from .view import calibration_pictures

HEARTBEAT_S = 15.0


# ---------------------------------------------------------------------- live
async def live(request: web.Request) -> web.Response:
    ctx = ctx_of(request)
    hub = ctx.hub
    return ctx.render(request, "live.html", state=hub.state_view(), part=hub.last.summary if hub.last else None,
                      teachable=ctx.view.get("teachable", []))


async def events(request: web.Request) -> web.StreamResponse:
    """Server-sent events: ``state`` and ``part``, a comment every
    :data:`HEARTBEAT_S` so proxies keep the stream open."""
    hub = ctx_of(request).hub
    response = web.StreamResponse(headers={"Content-Type": "text/event-stream", "Cache-Control": "no-cache",
                                           "X-Accel-Buffering": "no"})
    await response.prepare(request)
    q = hub.listen()
    try:
        await response.write(f"event: state\ndata: {json.dumps(hub.state_view(), default=str)}\n\n".encode())
        if hub.last is not None:
            await response.write(f"event: part\ndata: {json.dumps(hub.last.summary, default=str)}\n\n".encode())
        while True:
            try:
                text = await asyncio.wait_for(q.get(), HEARTBEAT_S)
            except asyncio.TimeoutError:
                text = ": keep-alive\n\n"
            await response.write(text.encode())
    except (ConnectionResetError, asyncio.CancelledError):
        pass
    finally:
        hub.forget(q)
    return response


async def live_picture(request: web.Request) -> web.Response:
    hub = ctx_of(request).hub
    seq = _int(request.match_info["seq"], "seq")
    part = hub.part(seq)
    data = None if part is None else (part.height_png if request.match_info["what"] == "height" else part.white_png)
    if data is None:
        raise web.HTTPNotFound(text=f"no picture of part seq {seq} (only the last {hub.parts.maxlen} are held)\n")
    return web.Response(body=data, content_type="image/png", headers={"Cache-Control": "max-age=3600"})


# ---------------------------------------------------------------------- results
def _int(text: str | None, name: str, lo: int | None = None) -> int | None:
    if text in (None, ""):
        return None
    try:
        value = int(text)
    except ValueError:
        raise BadRequest(f"{name}: {text!r} is not a whole number") from None
    if lo is not None and value < lo:
        raise BadRequest(f"{name}: {value} is below {lo}")
    return value


def _time(text: str | None, name: str) -> float | None:
    """A local date or date-and-time (``2026-11-01``, ``2026-11-01T06:00``) as unix s."""
    if not text:
        return None
    try:
        return dt.datetime.fromisoformat(text).astimezone().timestamp()
    except ValueError:
        raise BadRequest(f"{name}: {text!r} is not a date or time (allowed: YYYY-MM-DD or "
                         f"YYYY-MM-DDTHH:MM)") from None


def result_filter(query) -> Filter:
    verdict = _int(query.get("verdict"), "verdict")
    if verdict is not None and verdict not in VERDICT_WORDS:
        raise BadRequest(f"verdict: {verdict} (allowed: 1 pass, 2 fail, 3 indeterminate, 4 no measurement)")
    return Filter(since=_time(query.get("since"), "since"), until=_time(query.get("until"), "until"),
                  sku=query.get("sku") or None, verdict=verdict, part_id=_int(query.get("part"), "part"),
                  sequence=_int(query.get("seq"), "seq"))


async def results(request: web.Request) -> web.Response:
    ctx = ctx_of(request)
    flt = result_filter(request.query)
    page = _int(request.query.get("page"), "page", 1) or 1
    size = ctx.settings.page_size
    total, rows, skus = await ctx.results(_page, ctx, flt, (page - 1) * size, size)
    args = {k: v for k, v in request.query.items() if k != "page" and v}
    return ctx.render(request, "results.html", rows=rows, total=total, page=page,
                      pages=max(1, -(-total // size)), query=args, qs=urlencode(args), skus=skus,
                      verdicts=VERDICT_WORDS)


def _page(ctx, flt, offset, size):
    return ctx.history.count(flt), ctx.history.page(flt, offset, size), ctx.figures.skus()


async def part_page(request: web.Request) -> web.Response:
    ctx = ctx_of(request)
    row_id = _int(request.match_info["id"], "id", 1)
    row = await ctx.results(ctx.history.get, row_id)
    if row is None:
        raise web.HTTPNotFound(text=f"no result {row_id}\n")
    extra = row.get("extra") or {}
    folder = await ctx.results(ctx.history.capture_folder, row_id)
    has_preview = folder is not None and (folder / PREVIEW_NAME).is_file()
    verdict = extra.get("verdict_json")
    words = why(verdict or {"reasons": row.get("reasons") or [], "void_ratio": row["figures"].get("void_ratio"),
                            "limit": row["figures"].get("void_limit"),
                            "uncertainty": row["figures"].get("void_uncertainty")},
                row["verdict"] or 0, row["fault_code"] or 0, extra.get("message", ""))
    return ctx.render(request, "part.html", row=row, extra=extra, words=words, verdicts=VERDICT_WORDS,
                      verdict_json=json.dumps(verdict, indent=2, ensure_ascii=False) if verdict else None,
                      kept=folder is not None and folder.is_dir(), has_preview=has_preview)


async def part_picture(request: web.Request) -> web.Response:
    ctx = ctx_of(request)
    row_id = _int(request.match_info["id"], "id", 1)
    what = request.match_info["what"]
    folder = await ctx.results(ctx.history.capture_folder, row_id)
    if folder is None or not folder.is_dir():
        raise web.HTTPNotFound(text=f"result {row_id}: no capture kept\n")
    row = await ctx.results(ctx.history.get, row_id)
    box = ((row or {}).get("extra") or {}).get("box")
    try:
        data = await asyncio.to_thread(_kept_picture, folder, what, box)
    except (OSError, ValueError, KeyError, PackscanError) as err:
        raise web.HTTPNotFound(text=f"result {row_id}: {what}: {str(err).splitlines()[0]}\n") from None
    content = "application/octet-stream" if what == "cloud" else "image/png"
    return web.Response(body=data, content_type=content, headers={"Cache-Control": "max-age=86400"})


def _kept_picture(folder: Path, what: str, box: dict | None) -> bytes:
    if what == "white":
        capture = read_capture(folder, load_images=False)
        index = next(i for i, p in enumerate(capture.patterns) if p.kind == "white")
        image = cv2.imread(str(folder / capture.cameras[0].image_paths[index]), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise ValueError("white image unreadable")
        return gray_png(image)
    with np.load(folder / PREVIEW_NAME) as data:
        if what == "height":
            return height_map_png(data["height"], data["origin"], float(data["cell"]), box)
        if what == "cloud":  # little-endian float32 x, y, z triples, mm from the box centre
            return np.ascontiguousarray(data["cloud"], dtype="<f4").tobytes()
    raise KeyError("no such picture (allowed: white, height, cloud)")


# ---------------------------------------------------------------------- statistics
async def statistics(request: web.Request) -> web.Response:
    ctx = ctx_of(request)
    q = request.query
    now = time.time()
    since = _time(q.get("since"), "since") or now - 7 * 86400
    until = _time(q.get("until"), "until")
    table, skus = await ctx.results(lambda: (ctx.figures.table(since, until), ctx.figures.skus()))
    by_shift = q.get("by", "shift") != "sku"
    starts = ctx.settings.shift_minutes()
    groups = await asyncio.to_thread(st.group_stats, table, starts, by_shift)
    codes, names = st.factorize(table.sku)
    counts = dict(zip(names, np.bincount(codes, minlength=len(names)).tolist())) if len(table) else {}
    sku = q.get("sku") or (max(counts, key=counts.get) if counts else None)
    chart = None
    if sku is not None:
        mask = table.sku == sku
        ratio = table.figures["void_ratio"][mask]
        limits = table.figures["void_limit"][mask]
        limit = float(np.nanmin(limits)) if np.isfinite(limits).any() else None
        chart = {"sku": sku, "limit": limit, "trend": st.trend(table.time[mask], ratio),
                 "histogram": st.histogram(ratio, limit)}
    shift_names = [f"{s[:2]}:{s[3:]}" for s in sorted(ctx.settings.shifts)]
    return ctx.render(request, "stats.html", groups=groups, chart_json=json.dumps(chart).replace("<", "\\u003c"), sku=sku, skus=skus,
                      since=dt.datetime.fromtimestamp(since).strftime("%Y-%m-%dT%H:%M"),
                      until="" if until is None else dt.datetime.fromtimestamp(until).strftime("%Y-%m-%dT%H:%M"),
                      by_shift=by_shift, shifts=shift_names, dimensions=st.DIMENSIONS, parts=len(table),
                      signoffs=await ctx.db(_signoffs, ctx.conn), min_cpk=st.MIN_CPK_PARTS)


def _signoffs(conn) -> dict:
    rows = conn.execute("SELECT day, shift, sku, user, time_unix, note FROM signoffs ORDER BY id").fetchall()
    return {(r[0], r[1], r[2]): {"user": r[3], "time": r[4], "note": r[5]} for r in rows}


# ---------------------------------------------------------------------- faults, station
async def faults(request: web.Request) -> web.Response:
    ctx = ctx_of(request)
    page = _int(request.query.get("page"), "page", 1) or 1
    rows, total = await ctx.db(lambda: (ctx.faults.rows(100, (page - 1) * 100), ctx.faults.count()))
    for row in rows:
        row.update(fault_row(row["code"]))
    return ctx.render(request, "faults.html", rows=rows, total=total, page=page, pages=max(1, -(-total // 100)),
                      state=ctx.hub.state_view())


async def station(request: web.Request) -> web.Response:
    ctx = ctx_of(request)
    view = ctx.view
    record = await asyncio.to_thread(_read_json, view.get("verify_record"))
    return ctx.render(request, "station.html", state=ctx.hub.state_view(), view=view, record=record,
                      pictures=calibration_pictures(view), config_text=view.get("config_text", ""))


def _read_json(path: str | None) -> dict | None:
    try:
        return json.loads(Path(path).read_text()) if path else None
    except (OSError, ValueError):
        return None


async def station_picture(request: web.Request) -> web.Response:
    ctx = ctx_of(request)
    name = request.match_info["name"]
    pictures = {p.name: p for p in calibration_pictures(ctx.view)}
    if name not in pictures:
        raise web.HTTPNotFound(text=f"no picture {name!r}\n")
    return web.FileResponse(pictures[name], headers={"Cache-Control": "no-cache"})


# ---------------------------------------------------------------------- users, audit
async def users(request: web.Request) -> web.Response:
    require(request, "users")
    ctx = ctx_of(request)
    return ctx.render(request, "users.html", users=await ctx.db(ctx.accounts.list), now=time.time())


async def audit(request: web.Request) -> web.Response:
    ctx = ctx_of(request)
    user = request[KEY_USER]
    if not (user.can("users") or user.can("signoff")):
        require(request, "users")
    page = _int(request.query.get("page"), "page", 1) or 1
    rows, total, check = await ctx.db(lambda: (ctx.audit.rows(100, (page - 1) * 100), ctx.audit.count(),
                                               ctx.audit.verify()))
    return ctx.render(request, "audit.html", rows=rows, total=total, page=page, pages=max(1, -(-total // 100)),
                      check=check)


def add_routes(app: web.Application) -> None:
    r = app.router
    r.add_get("/", live)
    r.add_get("/events", events)
    r.add_get("/live/{seq}/{what:height|white}.png", live_picture)
    r.add_get("/results", results)
    r.add_get("/results/{id}", part_page)
    r.add_get("/results/{id}/{what:height|white}.png", part_picture)
    r.add_get("/results/{id}/{what:cloud}.bin", part_picture)
    r.add_get("/stats", statistics)
    r.add_get("/faults", faults)
    r.add_get("/station", station)
    r.add_get("/station/{name}", station_picture)
    r.add_get("/users", users)
    r.add_get("/audit", audit)
