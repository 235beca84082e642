"""The web process: the aiohttp server, fed by the daemon's bridge.

:func:`serve` is the entry the bridge spawns (``inbox``: the bridge's messages;
``outbox``: requests to the daemon), and ``packscan web`` runs it alone (no daemon: the
history, statistics, faults and audit trail are served, the live view says the station
is not running). The process lowers its own priority (:data:`NICE`) so that on a
station with few cores the inspection always comes first.
"""
from __future__ import annotations

import asyncio
import logging
import os
import queue
import signal
import ssl
import threading

from aiohttp import web

from . import actions, pages
from .app import (
    KEY_CTX,
    KEY_SETTINGS,
    STATIC,
    Context,
    health,
    login,
    login_page,
    logout,
    one_line_errors,
    security,
    vendor,
)
from .settings import WebSettings

log = logging.getLogger("packscan.web")

NICE = 10


def serve(settings: WebSettings, view: dict, inbox=None, outbox=None, log_level: str = "info") -> None:
    """Run the web server until ``{"kind": "stop"}`` arrives in ``inbox`` (or SIGTERM/SIGINT)."""
    try:
        os.nice(NICE)
    except OSError:
        pass
    from ..station.service import setup_logging

    setup_logging(log_level)
    try:
        asyncio.run(_main(settings, view, inbox, outbox))
    except KeyboardInterrupt:
        pass


def make_app(ctx: Context) -> web.Application:
    app = web.Application(middlewares=[one_line_errors, security], client_max_size=64 * 1024)
    app[KEY_CTX] = ctx
    app[KEY_SETTINGS] = ctx.settings
    app.router.add_get("/login", login_page)
    app.router.add_post("/login", login)
    app.router.add_post("/logout", logout)
    app.router.add_get("/health", health)
    app.router.add_get("/vendor/{name}", vendor)
    app.router.add_static("/static/", STATIC, append_version=True)
    pages.add_routes(app)
    actions.add_routes(app)
    return app


def ssl_context(settings: WebSettings) -> ssl.SSLContext | None:
    if not settings.tls_cert:
        return None
    context = ssl.create_default_context(ssl.Purpose.CLIENT_AUTH)
    context.minimum_version = ssl.TLSVersion.TLSv1_2
    context.load_cert_chain(settings.tls_cert, settings.tls_key)
    return context


async def _main(settings: WebSettings, view: dict, inbox, outbox) -> None:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    ctx = Context(settings, view, outbox)
    closed = await ctx.db(ctx.faults.close_left_open)
    if closed:
        log.info("web: %d fault(s) left open by the last run closed", closed)
    warm = loop.run_in_executor(ctx.results_thread, ctx.figures.refresh)  # the statistics' columns, once
    warm.add_done_callback(lambda f: f.cancelled() or f.exception() is None or
                           log.warning("web: statistics cache: %s", f.exception()))
    runner = web.AppRunner(make_app(ctx), access_log=None, handle_signals=False)
    await runner.setup()
    try:
        site = web.TCPSite(runner, settings.host, settings.port, ssl_context=ssl_context(settings),
                           reuse_address=True, shutdown_timeout=2.0)  # event streams never end by themselves
        await site.start()
    except (OSError, ssl.SSLError) as err:
        log.error("web: cannot serve on %s:%d: %s", settings.host, settings.port, err)
        await runner.cleanup()
        ctx.close()
        raise SystemExit(3) from None
    port = runner.addresses[0][1] if runner.addresses else settings.port
    log.info("web: serving %s://%s:%d/", settings.scheme, settings.host, port)
    (settings.data_dir / "web.url").write_text(f"{settings.scheme}://{settings.host}:{port}/\n")
    reader = None
    if inbox is not None:
        reader = threading.Thread(target=_read_inbox, args=(inbox, loop, ctx, stop), name="web inbox",
                                  daemon=True)
        reader.start()
    await stop.wait()
    log.info("web: stopping")
    await runner.cleanup()
    ctx.close()


def _read_inbox(inbox, loop: asyncio.AbstractEventLoop, ctx: Context, stop: asyncio.Event) -> None:
    """Blocking reads of the bridge's queue in a thread; each message is handled in the
    event loop, one after the other (a part's pictures before the next part)."""
    while True:
        try:
            message = inbox.get(timeout=1.0)
        except queue.Empty:
            if stop.is_set():
                return
            continue
        except (EOFError, OSError, ValueError):  # the daemon went away
            loop.call_soon_threadsafe(stop.set)
            return
        if message.get("kind") == "stop":
            loop.call_soon_threadsafe(stop.set)
            return
        future = asyncio.run_coroutine_threadsafe(ctx.hub.handle(message), loop)
        try:
            future.result(timeout=30.0)
        except Exception as err:  # noqa: BLE001 - one bad message must not stop the view
            log.error("web: message %r: %s: %s", message.get("kind"), type(err).__name__, err)
