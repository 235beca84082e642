"""The web application over HTTP (aiohttp's test client, no browser, no daemon):
CSRF, cross-site origins, bad parameters as one-line 400s, secrets never shown."""
from __future__ import annotations

import asyncio
import re

from aiohttp.test_utils import TestClient, TestServer

from packscan.web.app import Context
from packscan.web.process import make_app
from packscan.web.settings import WEB_SCHEMA, WebSettings
from packscan.web.view import redacted


def settings(tmp_path) -> WebSettings:
    table = {k: key.default for k, key in WEB_SCHEMA.keys.items()}
    return WebSettings.from_config({"web": table, "storage": {"data_dir": str(tmp_path)}})


async def exercise(tmp_path) -> dict:
    ctx = Context(settings(tmp_path), {"station": "test", "config_text": "{}"})
    ctx.accounts.add("maint", "maintenance", "password-1")
    out = {}
    async with TestClient(TestServer(make_app(ctx))) as client:
        page = await client.get("/login")
        token = re.search(r'name="csrf" value="([^"]+)"', await page.text()).group(1)
        out["login_without_token"] = (await client.post("/login", data={"user": "maint", "password": "password-1"})).status
        login = await client.post("/login", data={"user": "maint", "password": "password-1", "csrf": token},
                                  allow_redirects=False)
        out["login"] = login.status
        station = await (await client.get("/station")).text()
        csrf = re.search(r'data-csrf="([^"]+)"', station).group(1)
        out["reload_without_token"] = (await client.post("/reload")).status
        out["reload_wrong_token"] = (await client.post("/reload", data={"csrf": "x" + csrf})).status
        out["reload_cross_site"] = (await client.post("/reload", data={"csrf": csrf},
                                                      headers={"Origin": "http://evil.example"})).status
        reload = await client.post("/reload", data={"csrf": csrf}, allow_redirects=False)
        out["reload"] = (reload.status, reload.headers.get("Location", ""))
        bad = await client.get("/results?verdict=7")
        out["bad_verdict"] = (bad.status, await bad.text())
        bad = await client.get("/results?since=yesterday")
        out["bad_since"] = (bad.status, await bad.text())
        out["headers"] = dict((await client.get("/")).headers)
        out["missing"] = (await client.get("/results/999")).status
    ctx.close()
    return out


def test_csrf_origin_and_bad_parameters(tmp_path):
    out = asyncio.run(exercise(tmp_path))
    assert out["login_without_token"] == 403 and out["login"] == 303
    assert out["reload_without_token"] == 403 and out["reload_wrong_token"] == 403
    assert out["reload_cross_site"] == 403
    assert out["reload"][0] == 303 and "not%20running" in out["reload"][1].replace("+", "%20")
    assert out["bad_verdict"] == (400, "bad request: verdict: 7 (allowed: 1 pass, 2 fail, 3 indeterminate, "
                                       "4 no measurement)\n")
    assert out["bad_since"][0] == 400 and out["bad_since"][1].count("\n") == 1
    assert "script-src 'self'" in out["headers"]["Content-Security-Policy"]
    assert out["headers"]["X-Frame-Options"] == "DENY" and out["missing"] == 404


def test_secrets_are_never_shown():
    shown = redacted({"web": {"tls_key": "/etc/key.pem", "tls_cert": "/etc/cert.pem", "port": 8080},
                      "plc": {"api_token": "s3cret", "host": "1.2.3.4"}, "_recipes": object()})
    assert shown == {"web": {"tls_key": "(hidden)", "tls_cert": "/etc/cert.pem", "port": 8080},
                     "plc": {"api_token": "(hidden)", "host": "1.2.3.4"}}


async def teach_over_http(tmp_path, recipes) -> dict:
    from packscan.web.live import LivePart

    view = {"station": "test", "recipes_file": str(recipes),
            "teachable": [{"sku": "PASTRY-6-2009", "index": 0, "products": 1}]}
    ctx = Context(settings(tmp_path), view)
    ctx.accounts.add("maint", "maintenance", "password-1")
    ctx.hub.parts.append(LivePart(7, {"part_id": 31, "measurement": {
        "box": {"length": 100.0, "width": 80.0, "height": 30.0, "volume": 240000.0},
        "uncertainty": {"length": 0.5, "width": 0.5, "height": 0.5, "volume": 3000.0}}}, {}))
    async with TestClient(TestServer(make_app(ctx))) as client:
        token = re.search(r'name="csrf" value="([^"]+)"', await (await client.get("/login")).text()).group(1)
        await client.post("/login", data={"user": "maint", "password": "password-1", "csrf": token})
        csrf = re.search(r'data-csrf="([^"]+)"', await (await client.get("/")).text()).group(1)
        taught = await client.post("/teach", data={"csrf": csrf, "sku": "PASTRY-6-2009", "seq": "7"},
                                   allow_redirects=False)
        unknown = await client.post("/teach", data={"csrf": csrf, "sku": "PASTRY-6-2009", "seq": "8"},
                                    allow_redirects=False)
        out = {"taught": taught.headers["Location"], "unknown": unknown.headers["Location"],
               "audit": [(r["action"], r["ok"]) for r in ctx.audit.rows()]}
    ctx.close()
    return out


def test_maintenance_teaches_v0_from_a_recent_part(tmp_path):
    from pathlib import Path
    from urllib.parse import unquote_plus

    shipped = Path(__file__).resolve().parents[3] / "config" / "recipes.toml"
    recipes = tmp_path / "recipes.toml"
    recipes.write_text(shipped.read_text(encoding="utf-8"), encoding="utf-8")
    out = asyncio.run(teach_over_http(tmp_path, recipes))
    assert "taught PASTRY-6-2009: V0 240.0 cm3" in unquote_plus(out["taught"])
    assert "no longer held" in unquote_plus(out["unknown"])
    assert "taught" in recipes.read_text(encoding="utf-8") and "part 31 (seq 7) by web user maint" in \
        recipes.read_text(encoding="utf-8")
    assert out["audit"][:2] == [("teach", False), ("teach", True)]
