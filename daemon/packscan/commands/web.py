"""``packscan web --config FILE``: the web interface alone, without the daemon.

Serves the config's results, statistics, fault log and audit trail (read-only on the
results) where the station is not running — on an office PC with a copy of the data
folder, say; the live view shows the station as not running and requests to it are
refused. ``packscan run`` starts the same server itself when ``web.enabled``.
"""
from __future__ import annotations

from dataclasses import replace

from ..config.appliance import load_appliance
from ..config.recipes import load_recipes
from ..config.schema import ConfigError


def handler(args) -> int:
    from ..web.process import serve
    from ..web.settings import WebSettings
    from ..web.view import station_view

    cfg = load_appliance(args.config)
    try:
        cfg["_recipes"] = load_recipes(cfg["recipes"]["file"])
    except ConfigError:
        cfg["_recipes"] = None  # teach needs it; the pages do not
    settings = WebSettings.from_config(cfg)
    if args.port is not None:
        settings = replace(settings, port=args.port)
    serve(settings, station_view(cfg), log_level=cfg["logging"]["level"])
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("web", help="serve the web interface without the daemon",
                              description=__doc__.splitlines()[0])
    p.add_argument("--config", required=True, help="appliance or sim config (TOML)")
    p.add_argument("--port", type=int, help="override web.port (0: a free port, see web.url in the data folder)")
    p.set_defaults(func=handler)
