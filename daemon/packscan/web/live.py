"""The live view inside the web process: the station's last state and last part, the
fault log and audit entries the daemon reports, and the browsers listening (SSE).

:class:`LiveHub` takes the bridge's messages (:mod:`.bridge`) one at a time in the web
process's event loop; a part's pictures are drawn in a worker thread, then every
listener is told. Each listener has a small queue of its own: a browser that does not
keep up loses the oldest updates (it only ever needs the newest), never slows another.
"""
from __future__ import annotations

import asyncio
import collections
import json
import logging
import time
from dataclasses import dataclass, field

from .audit import AuditTrail
from .explain import VERDICT_WORDS, fault_name, fault_text, why
from .faultlog import FaultLog
from .render import gray_png, height_map_png

log = logging.getLogger("packscan.web.live")

LISTENER_QUEUE = 8
KEEP_PARTS = 20     # recent parts held (teach picks one of them)
RATE_WINDOW_S = 60.0
STALE_S = 3.0       # no state for this long: the station is shown as not running


@dataclass
class LivePart:
    """A presented part as the web shows it (pictures as PNG bytes)."""

    seq: int
    message: dict
    summary: dict
    height_png: bytes | None = None
    white_png: bytes | None = None


@dataclass
class LiveHub:
    audit: AuditTrail | None = None
    faults: FaultLog | None = None
    view: dict = field(default_factory=dict)  # the station as the daemon last described it
    state: dict = field(default_factory=dict)
    state_at: float = 0.0
    parts: collections.deque = field(default_factory=lambda: collections.deque(maxlen=KEEP_PARTS))
    answers: dict = field(default_factory=dict)
    _listeners: set = field(default_factory=set)
    _times: collections.deque = field(default_factory=lambda: collections.deque(maxlen=2000))

    @property
    def last(self) -> LivePart | None:
        return self.parts[-1] if self.parts else None

    def part(self, seq: int) -> LivePart | None:
        return next((p for p in self.parts if p.seq == seq), None)

    def running(self) -> bool:
        return bool(self.state) and time.monotonic() - self.state_at < STALE_S

    def parts_per_min(self) -> float | None:
        now = time.time()
        recent = [t for t in self._times if now - t <= RATE_WINDOW_S]
        if len(recent) < 2:
            return None
        return (len(recent) - 1) / max(recent[-1] - recent[0], 1e-6) * 60.0

    # ------------------------------------------------------------------ messages
    async def handle(self, message: dict) -> None:
        kind = message.get("kind")
        if kind == "state":
            self.state, self.state_at = message, time.monotonic()
            self.broadcast("state", self.state_view())
        elif kind == "part":
            part = await asyncio.to_thread(draw_part, message)
            self.parts.append(part)
            self._times.append(message["time"])
            self.broadcast("part", part.summary)
        elif kind == "fault" and self.faults is not None:
            await asyncio.to_thread(self.faults.event, message["code"], message["raised"],
                                    message["time"], message.get("message", ""))
        elif kind == "reload" and self.audit is not None:
            await asyncio.to_thread(self.audit.record, message.get("by", "?"), "config_reload",
                                    {"source": "signal"}, bool(message.get("ok")))
        elif kind == "view":
            self.view = message["view"]
        elif kind == "answer":
            future = self.answers.pop(message.get("id"), None)
            if future is not None and not future.done():
                future.set_result(message)

    def state_view(self) -> dict:
        """The state as the live page shows it."""
        s = self.state
        if not self.running():
            return {"running": False, "mode": "STOPPED", "text": "the station is not running"}
        code = s.get("fault_code", 0)
        mode = "FAULT" if code else ("BUSY" if s.get("busy") else ("READY" if s.get("ready") else "NOT READY"))
        rate = self.parts_per_min()
        verify = dict(s.get("verify") or {})
        verify["age_min"] = _age_min(verify.get("time"))
        return {"running": True, "mode": mode, "fault_code": code, "fault": fault_text(code),
                "faults": [{"code": c, "name": fault_name(c), "text": fault_text(c)} for c in s.get("faults", [])],
                "verify": verify, "presented": s.get("presented"), "station": s.get("station"),
                "simulated": s.get("simulated"), "parts_per_min": None if rate is None else round(rate, 1),
                "recipe": self.last.summary.get("sku") if self.last else None,
                "recipe_index": self.last.message.get("recipe_index") if self.last else None,
                "devices": s.get("devices"), "dropped": s.get("dropped", 0)}

    # ------------------------------------------------------------------ listeners
    def listen(self) -> asyncio.Queue:
        q: asyncio.Queue = asyncio.Queue(LISTENER_QUEUE)
        self._listeners.add(q)
        return q

    def forget(self, q: asyncio.Queue) -> None:
        self._listeners.discard(q)

    def broadcast(self, event: str, data: dict) -> None:
        text = f"event: {event}\ndata: {json.dumps(data, separators=(',', ':'), default=str)}\n\n"
        for q in list(self._listeners):
            if q.full():
                q.get_nowait()  # a slow browser loses its oldest update
            q.put_nowait(text)

    @property
    def listeners(self) -> int:
        return len(self._listeners)


def _age_min(iso: str | None) -> int | None:
    if not iso:
        return None
    from datetime import datetime, timezone

    try:
        when = datetime.fromisoformat(iso)
    except ValueError:
        return None
    if when.tzinfo is None:
        when = when.replace(tzinfo=timezone.utc)
    return max(0, int((datetime.now(timezone.utc) - when).total_seconds() // 60))


def summary_of(message: dict) -> dict:
    """The figures and words of a part message."""
    v = message.get("verdict") or {}
    m = message.get("measurement") or {}
    box = m.get("box") or {}
    code = message.get("verdict_code", 0)
    return {"seq": message["seq"], "part_id": message["part_id"], "time": message["time"],
            "sku": v.get("sku") or "", "verdict_code": code, "verdict": VERDICT_WORDS.get(code, "?"),
            "length": box.get("length"), "width": box.get("width"), "height": box.get("height"),
            "vn_cm3": None if box.get("volume") is None else box["volume"] / 1000.0,
            "void_ratio": v.get("void_ratio"), "limit": v.get("limit"), "uncertainty": v.get("uncertainty"),
            "why": why(v, code, message.get("fault_code", 0), message.get("message", "")),
            "cycle_ms": round(message.get("cycle_ms", 0.0), 1), "fault_code": message.get("fault_code", 0)}


def draw_part(message: dict) -> LivePart:
    """The part's pictures (in a worker thread) and its summary."""
    summary = summary_of(message)
    part = LivePart(message["seq"], message, summary)
    preview = message.get("preview")
    box = (message.get("measurement") or {}).get("box")
    try:
        if preview is not None:
            part.height_png = height_map_png(preview["height"], preview["origin"], preview["cell"], box)
        if message.get("white") is not None:
            part.white_png = gray_png(message["white"])
    except Exception as err:  # noqa: BLE001 - a picture must never cost the part's figures
        log.warning("part %d: picture not drawn: %s", message["part_id"], err)
    summary["pictures"] = {"height": part.height_png is not None, "white": part.white_png is not None}
    message.pop("white", None)  # drawn: only the PNG is kept
    return part
