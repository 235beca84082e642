"""The web application (aiohttp): sessions, roles, CSRF, and the page and action routes.

Every state-changing request is a POST that must carry the session's CSRF token (a
hidden form field ``csrf``, or the ``X-CSRF-Token`` header), and a cross-site Origin is
refused; the login form, which has no session yet, carries a token bound to a cookie
of its own (double submit). Pages are rendered server-side from Jinja2 templates with
autoescape; scripts are files of ours or the installed front-end packages only
(Content-Security-Policy ``script-src 'self'``). A bad request gets a one-line 400.
Database work runs in one worker thread (the web database) and one more (the
results), Argon2 hashing in the first, so the event loop only routes and streams.
"""
from __future__ import annotations

import asyncio
import logging
import secrets
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from urllib.parse import urlsplit

import jinja2
from aiohttp import web

from ..store.history import History
from .audit import AuditTrail
from .db import connect
from .faultlog import FaultLog
from .figcache import FigureCache
from .live import LiveHub
from .settings import WebSettings
from .users import ANONYMOUS, Accounts, csrf_ok

log = logging.getLogger("packscan.web")

HERE = Path(__file__).resolve().parent
STATIC = HERE / "static"
VENDOR = HERE / "assets" / "node_modules"
#: installed front-end files served under /vendor/ (``make`` installs them with npm)
VENDOR_FILES = {"uPlot.iife.min.js": "uplot/dist/uPlot.iife.min.js",
                "uPlot.min.css": "uplot/dist/uPlot.min.css"}
SESSION_COOKIE = "packscan_session"
LOGIN_COOKIE = "packscan_login"
CSP = ("default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data: blob:; "
       "connect-src 'self'; frame-ancestors 'none'; form-action 'self'; base-uri 'none'")

KEY_SETTINGS = web.AppKey("settings", WebSettings)
KEY_CTX = web.AppKey("ctx", object)
KEY_USER = web.RequestKey("user", object)
KEY_SESSION = web.RequestKey("session", object)


class Context:
    """What the handlers share: settings, the station view, databases, the live hub,
    the requests to the daemon."""

    def __init__(self, settings: WebSettings, view: dict, to_daemon=None, clock=time.time):
        self.settings, self.to_daemon, self.clock = settings, to_daemon, clock
        self.db_thread = ThreadPoolExecutor(1, thread_name_prefix="web-db")
        self.results_thread = ThreadPoolExecutor(1, thread_name_prefix="web-results")
        self.conn = connect(settings.db_path)
        self.accounts = Accounts.from_settings(self.conn, settings, clock)
        self.audit = AuditTrail(self.conn, clock)
        self.faults = FaultLog(self.conn, clock)
        self.history = History(settings.data_dir)
        self.figures = FigureCache(self.history)
        self.hub = LiveHub(audit=self.audit, faults=self.faults, view=view)
        self.templates = jinja2.Environment(loader=jinja2.FileSystemLoader(HERE / "templates"),
                                            autoescape=True, undefined=jinja2.StrictUndefined)
        self._next_request = 0

    @property
    def view(self) -> dict:
        return self.hub.view

    async def db(self, fn, *args):
        return await asyncio.get_running_loop().run_in_executor(self.db_thread, fn, *args)

    async def results(self, fn, *args):
        return await asyncio.get_running_loop().run_in_executor(self.results_thread, fn, *args)

    async def ask_daemon(self, kind: str, user: str, timeout: float = 10.0) -> dict:
        """Send a request to the daemon and wait for its answer."""
        if self.to_daemon is None or not self.hub.running():
            return {"ok": False, "text": "the station is not running"}
        self._next_request += 1
        rid = f"{time.monotonic_ns()}-{self._next_request}"
        future = asyncio.get_running_loop().create_future()
        self.hub.answers[rid] = future
        try:
            self.to_daemon.put_nowait({"kind": kind, "user": user, "id": rid})
            return await asyncio.wait_for(future, timeout)
        except asyncio.TimeoutError:
            return {"ok": False, "text": f"the station did not answer within {timeout:g} s"}
        except Exception as err:  # noqa: BLE001 - a full queue: say so
            return {"ok": False, "text": f"request not sent: {type(err).__name__}"}
        finally:
            self.hub.answers.pop(rid, None)

    def render(self, request: web.Request, name: str, status: int = 200, **values) -> web.Response:
        user = request.get(KEY_USER, ANONYMOUS)
        session = request.get(KEY_SESSION)
        page = self.templates.get_template(name).render(
            user=user, csrf=session.csrf if session else "", station=self.view.get("station", "packscan"),
            path=request.path, flash=request.query.get("m", ""), fmt=_fmt, when=_when, duration=_duration, **values)
        return web.Response(text=page, content_type="text/html", status=status)

    def close(self) -> None:
        self.history.close()
        self.db_thread.shutdown(wait=True)
        self.results_thread.shutdown(wait=True)
        self.conn.close()


def ctx_of(request: web.Request) -> Context:
    return request.app[KEY_CTX]


def _fmt(value, digits: int = 1, unit: str = "") -> str:
    if value is None or (isinstance(value, float) and value != value):
        return "–"
    return f"{value:.{digits}f}{(' ' + unit) if unit else ''}"


def _when(t: float | None) -> str:
    if t is None:
        return "–"
    return time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(t))


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return "–"
    seconds = max(0.0, float(seconds))
    if seconds < 60:
        return f"{seconds:.1f} s"
    if seconds < 3600:
        return f"{seconds // 60:.0f} min {seconds % 60:.0f} s"
    return f"{seconds // 3600:.0f} h {seconds % 3600 // 60:.0f} min"


class BadRequest(web.HTTPBadRequest):
    def __init__(self, text: str):
        super().__init__(text=f"bad request: {text}\n", content_type="text/plain")


def forbidden(text: str) -> web.HTTPForbidden:
    return web.HTTPForbidden(text=f"forbidden: {text}\n", content_type="text/plain")


# ---------------------------------------------------------------------- middleware
@web.middleware
async def security(request: web.Request, handler):
    ctx = ctx_of(request)
    session = await ctx.db(ctx.accounts.session, request.cookies.get(SESSION_COOKIE))
    request[KEY_SESSION] = session
    request[KEY_USER] = session.user if session else ANONYMOUS
    public = request.path in ("/login", "/health") or request.path.startswith(("/static/", "/vendor/"))
    if session is None and not ctx.settings.open_view and not public:
        raise web.HTTPSeeOther("/login")
    if request.method not in ("GET", "HEAD"):
        _check_origin(request)
        if request.path != "/login":
            given = request.headers.get("X-CSRF-Token")
            if given is None and request.content_type in ("application/x-www-form-urlencoded",
                                                          "multipart/form-data"):
                given = (await request.post()).get("csrf")
            if session is None or not csrf_ok(session.csrf, given):
                log.warning("web: %s %s refused: no valid CSRF token (user %s, %s)", request.method,
                            request.path, request[KEY_USER].name or "-", request.remote)
                raise forbidden("missing or wrong CSRF token (reload the page and try again)")
    response = await handler(request)
    _headers(response, ctx.settings)
    return response


def _check_origin(request: web.Request) -> None:
    origin = request.headers.get("Origin")
    if origin and origin != "null" and urlsplit(origin).netloc != request.host:
        raise forbidden(f"cross-site request from {origin}")


def _headers(response: web.StreamResponse, settings: WebSettings) -> None:
    response.headers.setdefault("Content-Security-Policy", CSP)
    response.headers.setdefault("X-Content-Type-Options", "nosniff")
    response.headers.setdefault("X-Frame-Options", "DENY")
    response.headers.setdefault("Referrer-Policy", "same-origin")
    if settings.tls_cert:
        response.headers.setdefault("Strict-Transport-Security", "max-age=31536000")


@web.middleware
async def one_line_errors(request: web.Request, handler):
    """Anything unexpected: logged as one line, a 500 with one line; never a traceback."""
    try:
        return await handler(request)
    except web.HTTPException:
        raise
    except asyncio.CancelledError:
        raise
    except Exception as err:  # noqa: BLE001
        log.error("web: %s %s: %s: %s", request.method, request.path, type(err).__name__, err)
        return web.Response(status=500, text=f"error: {type(err).__name__}: {err}\n")


def require(request: web.Request, permission: str) -> None:
    user = request[KEY_USER]
    if not user.can(permission):
        who = f"{user.name} ({user.role})" if user.name else "not logged in (operator)"
        raise forbidden(f"{who} may not {permission}")


# ---------------------------------------------------------------------- login
async def login_page(request: web.Request) -> web.Response:
    ctx = ctx_of(request)
    token = request.cookies.get(LOGIN_COOKIE) or secrets.token_urlsafe(24)
    response = ctx.render(request, "login.html", login_token=token, message="",
                          next=request.query.get("next", "/"))
    response.set_cookie(LOGIN_COOKIE, token, httponly=True, samesite="Strict", secure=bool(ctx.settings.tls_cert),
                        path="/login")
    return response


async def login(request: web.Request) -> web.Response:
    ctx = ctx_of(request)
    form = await request.post()
    if not csrf_ok(request.cookies.get(LOGIN_COOKIE, ""), form.get("csrf")):
        raise forbidden("missing or wrong login form token (reload the login page)")
    name, password = str(form.get("user", "")).strip(), str(form.get("password", ""))
    result = await ctx.db(ctx.accounts.login, name, password)
    where = {"address": request.remote}
    if result.session_token is None:
        await ctx.db(ctx.audit.record, name or "-", "login_failed",
                     {**where, "why": result.why, "locked": result.locked_now}, False)
        return ctx.render(request, "login.html", status=401, login_token=form.get("csrf"), message=result.why,
                          next=str(form.get("next") or "/"))
    await ctx.db(ctx.audit.record, name, "login", where)
    target = str(form.get("next") or "/")
    response = web.HTTPSeeOther(target if target.startswith("/") and not target.startswith("//") else "/")
    response.set_cookie(SESSION_COOKIE, result.session_token, httponly=True, samesite="Strict",
                        secure=bool(ctx.settings.tls_cert), max_age=ctx.settings.session_max_h * 3600)
    raise response


async def logout(request: web.Request) -> web.Response:
    ctx = ctx_of(request)
    session = request[KEY_SESSION]
    if session is not None:
        await ctx.db(ctx.accounts.logout, session)
        await ctx.db(ctx.audit.record, session.user.name, "logout", {})
    response = web.HTTPSeeOther("/")
    response.del_cookie(SESSION_COOKIE)
    raise response


async def health(request: web.Request) -> web.Response:
    hub = ctx_of(request).hub
    return web.json_response({"ok": True, "station_running": hub.running(), "listeners": hub.listeners})


async def vendor(request: web.Request) -> web.StreamResponse:
    rel = VENDOR_FILES.get(request.match_info["name"])
    if rel is None or not (VENDOR / rel).is_file():
        raise web.HTTPNotFound(text="not installed: run `make` (front-end packages come from npm)\n")
    return web.FileResponse(VENDOR / rel, headers={"Cache-Control": "max-age=86400"})
