"""The actions (POST, each with the session's CSRF token, checked by :mod:`.app`):
self-check request, teach, config reload, CSV export, shift sign-off, user management.
Every one is written to the audit trail, refused ones too."""
from __future__ import annotations

import csv
import io
from datetime import datetime, timezone
from urllib.parse import urlencode

from aiohttp import web

from ..config.teach import teach_from_measurement
from ..errors import PackscanError
from ..store.history import FIGURES
from .app import KEY_USER, BadRequest, ctx_of, forbidden
from .explain import VERDICT_WORDS
from .pages import _int, result_filter

CSV_COLUMNS = ("id", "time_utc", "part_id", "sequence", "recipe", "verdict", "verdict_name", "reasons",
               *FIGURES, "cycle_ms", "fault_code", "source", "hash")


async def _audited_permission(request: web.Request, permission: str, action: str, detail: dict) -> str:
    """The user's name when allowed; else the refusal is audited and 403 raised."""
    ctx = ctx_of(request)
    user = request[KEY_USER]
    if not user.can(permission):
        await ctx.db(ctx.audit.record, user.name or "-", action, {**detail, "refused": f"role {user.role}"}, False)
        who = f"{user.name} ({user.role})" if user.name else "not logged in (operator)"
        raise forbidden(f"{who} may not {permission}")
    return user.name


def _back(request: web.Request, text: str, ok: bool, to: str = "/") -> web.HTTPSeeOther:
    return web.HTTPSeeOther(f"{to}?{urlencode({'m': ('' if ok else 'refused: ') + text})}")


async def verify(request: web.Request):
    ctx = ctx_of(request)
    name = await _audited_permission(request, "verify", "verify_request", {})
    answer = await ctx.ask_daemon("verify", name)
    await ctx.db(ctx.audit.record, name, "verify_request", {"answer": answer.get("text")}, bool(answer.get("ok")))
    raise _back(request, answer.get("text", ""), bool(answer.get("ok")), "/station")


async def reload(request: web.Request):
    ctx = ctx_of(request)
    name = await _audited_permission(request, "reload", "config_reload", {})
    answer = await ctx.ask_daemon("reload", name)
    await ctx.db(ctx.audit.record, name, "config_reload", {"source": "web", "answer": answer.get("text")},
                 bool(answer.get("ok")))
    raise _back(request, answer.get("text", ""), bool(answer.get("ok")), "/station")


async def teach(request: web.Request):
    """V0 of a 2009-edition recipe from a recent part's measurement (the initial package
    put through the station), written into the recipes file; then a config reload."""
    ctx = ctx_of(request)
    form = await request.post()
    sku = str(form.get("sku", ""))
    seq = _int(form.get("seq"), "seq", 0)
    detail = {"sku": sku, "seq": seq}
    name = await _audited_permission(request, "teach", "teach", detail)
    teachable = {t["sku"]: t for t in ctx.view.get("teachable", [])}
    part = ctx.hub.part(seq) if seq is not None else None
    problem = (f"{sku!r} is not a 2009-edition recipe" if sku not in teachable else
               f"part seq {seq} is no longer held (teach from one of the last {ctx.hub.parts.maxlen})"
               if part is None else "that part has no measurement" if not part.message.get("measurement") else "")
    if problem:
        await ctx.db(ctx.audit.record, name, "teach", {**detail, "refused": problem}, False)
        raise _back(request, problem, False)
    product = _int(form.get("product"), "product", 1)
    measurement = part.message["measurement"]
    try:
        written = await ctx.db(teach_from_measurement, ctx.view["recipes_file"], sku, measurement,
                               f"part {part.message['part_id']} (seq {seq}) by web user {name}",
                               None if product is None else product - 1)
    except PackscanError as err:
        await ctx.db(ctx.audit.record, name, "teach", {**detail, "refused": str(err)}, False)
        raise _back(request, str(err).splitlines()[0], False) from None
    answer = await ctx.ask_daemon("reload", name)
    await ctx.db(ctx.audit.record, name, "teach", {**detail, **written, "reload": answer.get("text")})
    raise _back(request, f"taught {sku}: V0 {written['v0_mm3'] / 1000.0:.1f} cm3; {answer.get('text')}", True)


async def export(request: web.Request) -> web.StreamResponse:
    """CSV of the results in a time range (and the history's other filters), streamed."""
    ctx = ctx_of(request)
    form = await request.post()
    flt = result_filter(form)
    detail = {"since": form.get("since", ""), "until": form.get("until", ""), "sku": form.get("sku", "")}
    name = await _audited_permission(request, "export", "export", detail)
    count = await ctx.results(ctx.history.count, flt)
    await ctx.db(ctx.audit.record, name, "export", {**detail, "results": count})
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    response = web.StreamResponse(headers={
        "Content-Type": "text/csv; charset=utf-8",
        "Content-Disposition": f'attachment; filename="packscan-results-{stamp}.csv"'})
    await response.prepare(request)
    await response.write(_csv([CSV_COLUMNS]).encode())
    batches = ctx.history.export_rows(flt)
    while True:
        batch = await ctx.results(next, batches, None)
        if batch is None:
            break
        await response.write(_csv(csv_row(r) for r in batch).encode())
    await response.write_eof()
    return response


def csv_row(row: dict) -> list:
    figures = row.get("figures") or {}
    reasons = row.get("reasons") or []
    return [row["id"], row["time_utc"], row["part_id"], row["sequence"], row["recipe"], row["verdict"],
            VERDICT_WORDS.get(row["verdict"], ""), " ".join(map(str, reasons)) if isinstance(reasons, list) else reasons,
            *[figures.get(f, "") for f in FIGURES], row["cycle_ms"], row["fault_code"], row["source"], row["hash"]]


def _csv(rows) -> str:
    out = io.StringIO()
    csv.writer(out, lineterminator="\r\n").writerows(rows)
    return out.getvalue()


async def signoff(request: web.Request):
    """QA signs off one SKU's shift (its statistics seen): stored, and in the audit trail."""
    ctx = ctx_of(request)
    form = await request.post()
    day, sku, note = str(form.get("day", "")), str(form.get("sku", "")), str(form.get("note", ""))[:500]
    shift = _int(form.get("shift"), "shift", 0)
    try:
        datetime.strptime(day, "%Y-%m-%d")
    except ValueError:
        raise BadRequest(f"day: {day!r} is not a date (allowed: YYYY-MM-DD)") from None
    if shift is None or shift >= len(ctx.settings.shifts):
        raise BadRequest(f"shift: {shift} (allowed: 0..{len(ctx.settings.shifts) - 1})")
    detail = {"day": day, "shift": shift, "sku": sku, "note": note}
    name = await _audited_permission(request, "signoff", "signoff", detail)
    audit_id = await ctx.db(ctx.audit.record, name, "signoff", detail)
    await ctx.db(lambda: ctx.conn.execute(
        "INSERT INTO signoffs (day, shift, sku, user, time_unix, note, audit_id) VALUES (?, ?, ?, ?, ?, ?, ?)",
        (day, shift, sku, name, ctx.clock(), note, audit_id)))
    raise web.HTTPSeeOther("/stats?" + urlencode({k: v for k, v in request.query.items()}))


async def users(request: web.Request):
    """Admin: add a user, set a password (also unlocks), disable or enable."""
    ctx = ctx_of(request)
    form = await request.post()
    op, target = str(form.get("op", "")), str(form.get("name", "")).strip()
    action = {"add": "user_add", "passwd": "user_passwd", "disable": "user_disable",
              "enable": "user_enable"}.get(op)
    if action is None:
        raise BadRequest(f"op: {op!r} (allowed: add, passwd, disable, enable)")
    detail = {"user": target, **({"role": form.get("role")} if op == "add" else {})}
    name = await _audited_permission(request, "users", action, detail)
    accounts = ctx.accounts
    try:
        if op == "add":
            await ctx.db(accounts.add, target, str(form.get("role", "")), str(form.get("password", "")))
        elif op == "passwd":
            await ctx.db(accounts.set_password, target, str(form.get("password", "")))
        else:
            if target == name and op == "disable":
                raise PackscanError("user: an admin cannot disable their own account")
            await ctx.db(accounts.set_disabled, target, op == "disable")
    except PackscanError as err:
        await ctx.db(ctx.audit.record, name, action, {**detail, "refused": str(err)}, False)
        raise _back(request, str(err), False, "/users") from None
    await ctx.db(ctx.audit.record, name, action, detail)
    raise _back(request, f"{op} {target}: done", True, "/users")


def add_routes(app: web.Application) -> None:
    r = app.router
    r.add_post("/verify", verify)
    r.add_post("/reload", reload)
    r.add_post("/teach", teach)
    r.add_post("/export.csv", export)
    r.add_post("/signoff", signoff)
    r.add_post("/users", users)
