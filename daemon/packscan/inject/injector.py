"""Faults injected into a running simulated line, each through the real code path.

:class:`FaultInjector` attaches to a built :class:`~packscan.station.line.Line` (before it
starts) and, at the start of each part's acquisition, may start one fault of its
:class:`~.plan.FaultPlan`. How each kind is applied — always below the daemon, so the
daemon's own detection and recovery are what is tested:

- camera_drop / camera_late: the simulated camera swallows one exposure pulse, or
  delivers its frame after the frame timeout (time-stamped at its real exposure);
- camera_lost: the camera's device calls raise ``DeviceLost`` (the driver's reconnect
  logic runs and fails) until the fault ends;
- board_reset: at a FRAME mid-sequence the board port receives BOOT instead, and
  nothing more of that sequence (the daemon must reconfigure the board);
- serial_cut: the board thread's serial link is closed mid-sequence (a read failure)
  and reopening the port fails until the fault ends;
- projector_error: the simulated DLPC350 sets its sequencer-error status bit, NACKs
  START and fails validation for that part;
- modbus_gone: the PLC server drops its TCP connections and refuses new ones;
- plc_no_ack: the PLC client stops raising RESULT_ACK;
- disk_full: the results database may not grow (``max_page_count``: SQLITE_FULL);
- bad_config: an invalid config replaces the config file and SIGHUP is sent (the good
  file and a second SIGHUP when the fault ends);
- clock_jump: the wall clock of the store and the supervisor jumps by an hour.

Every injection is recorded as an :class:`Injection` (which parts it hit, when its
cause ended, when FAULT_CODE went back to 0 and the next part was judged again).
"""
from __future__ import annotations

import asyncio
import logging
import os
import random
import re
import signal
import threading
import time
from dataclasses import dataclass, field

from ..devices import trigger_protocol as tp
from ..devices.camera import DeviceLost
from ..devices.trigger_board import TriggerBoardError
from ..errors import PackscanError
from ..station.supervision import WallClock
from .plan import KINDS, FaultPlan

log = logging.getLogger("packscan.inject")



def bad_config_text(good: str, n: int) -> str:
    """A broken version of config text ``good``: alternately one the schema refuses
    (cycle.max_in_flight = 0, out of range) and a file cut off mid-line (invalid TOML,
    as an editor that crashed while saving leaves it)."""
    if n % 2:
        return good[: max(1, len(good) // 2)].rstrip("\n") + ' = "'
    lines = good.splitlines()
    header = next((i for i, line in enumerate(lines) if line.split("#")[0].strip() == "[cycle]"),
                  None)
    if header is None:
        return good + "\n[cycle]\nmax_in_flight = 0\n"
    for i in range(header + 1, len(lines)):
        if lines[i].lstrip().startswith("["):
            break
        if re.match(r"\s*max_in_flight\s*=", lines[i]):
            lines[i] = "max_in_flight = 0   # injected: out of range"
            return "\n".join(lines) + "\n"
    lines.insert(header + 1, "max_in_flight = 0   # injected: out of range")
    return "\n".join(lines) + "\n"


@dataclass
class Injection:
    kind: str
    index: int              # trigger index of the part it started at
    started: float          # monotonic seconds
    cleared: float | None = None     # the cause ended
    fault_seen: bool = False         # the expected FAULT_CODE was shown
    fault_cleared: float | None = None  # FAULT_CODE back to 0 after the cause ended
    recovered: float | None = None   # first judged part (trigger after `cleared`) presented
    parts: set[int] = field(default_factory=set)  # trigger indices it hit
    beats: list[int] = field(default_factory=list)  # HEARTBEAT: start, cause ended, fault cleared

    @property
    def code(self) -> int:
        return int(KINDS[self.kind].code)

    def recovery_s(self) -> float | None:
        """Cause ended -> FAULT_CODE 0 and (for faults that hit parts) a part judged again."""
        if self.cleared is None or self.fault_cleared is None:
            return None
        ends = [self.fault_cleared] + ([self.recovered] if KINDS[self.kind].hits_parts else [])
        if any(t is None for t in ends):
            return None
        return max(0.0, max(ends) - self.cleared)


class FaultInjector:
    def __init__(self, line, plan: FaultPlan, *, daemon=None, config_path: str | None = None):
        if not line.simulated:
            raise PackscanError("faults: injection needs appliance.simulated = true")
        self.line, self.plan = line, plan
        self.daemon = daemon
        self.config_path = config_path or line.cfg.get("_file")
        self.rng = random.Random(plan.seed)
        self.injections: list[Injection] = []
        self.faulted: dict[int, str] = {}  # trigger index -> kind
        self.active: Injection | None = None
        self.wall_clock = WallClock()
        self._part = None  # the trigger being acquired
        self._armed: dict = {}  # what the part's pulses do: {"drop"|"late"|...: pattern index}
        self._lock = threading.Lock()
        self._timer: asyncio.TimerHandle | None = None
        self._jump_sign = 1.0
        self._good_config = None
        self._installed = False
        self._done: set[int] = set()  # schedule entries started
        self._dead_sequence: int | None = None  # the board sequence a reset ended

    # ------------------------------------------------------------------ wiring
    def install(self) -> "FaultInjector":
        line, acq = self.line, self.line.acquisition
        self._prepare, acq.prepare = acq.prepare, self._on_prepare
        self._frame_event, acq.on_frame_event = acq.on_frame_event, self._on_frame_event
        for cam in acq.cameras:
            self._wrap_camera(cam)
        board = acq.board
        self._open_link, board._open_link = board._open_link, self._open_board_link
        self._board_put, board._put_event = board._put_event, self._board_event
        plc = line.plc
        self._admit, plc._admit = plc._admit, self._admit_client
        if line.store is not None:
            line.store.store._clock = self.wall_clock
        line.supervisor.wall_clock = self.wall_clock
        self._set_fault, line.cycle.set_fault = line.cycle.set_fault, self._fault_raised
        line.cycle.on_state.append(self._on_state)
        line.cycle.on_result.append(self._on_result)
        self._installed = True
        return self

    def _wrap_camera(self, cam) -> None:
        trigger, grab, open_, flush = cam.trigger, cam._grab, cam._open, cam._flush
        pulses = {"n": 0}

        def faulty_trigger(pattern, host_us=None):
            if self._camera_lost():
                self._hit(self.active)
                return None  # an unplugged camera sees no exposure pulse
            with self._lock:
                armed, n = dict(self._armed), pulses["n"]
                pulses["n"] += 1
            if armed.get("drop") == n:
                return None
            if armed.get("late") == n:
                delay = max(self.line.acquisition.frame_timeout_s) + 0.5
                threading.Timer(delay, trigger, (pattern, host_us)).start()
                return None
            return trigger(pattern, host_us)

        def lost_guard(fn):
            def guarded(*args):
                if self._camera_lost():
                    self._hit(self.active)
                    raise DeviceLost(f"camera {cam.name}: device unplugged (injected)")
                return fn(*args)
            return guarded

        def reset_pulses():
            pulses["n"] = 0
        cam.trigger = faulty_trigger
        cam._grab, cam._open, cam._flush = lost_guard(grab), lost_guard(open_), lost_guard(flush)
        cam._inject_reset = reset_pulses

    def _camera_lost(self) -> bool:
        active = self.active
        return active is not None and active.kind == "camera_lost" and active.cleared is None

    # ------------------------------------------------------------------ per part
    def _on_prepare(self, trigger) -> None:
        self._part = trigger
        with self._lock:
            self._armed = {}
        for cam in self.line.acquisition.cameras:
            cam._inject_reset()
        active = self.active
        if active is None or active.cleared is not None:
            kind = self._choose(trigger.index)
            if kind is not None:
                self._start(kind, trigger)
        if self._prepare is not None:
            self._prepare(trigger)

    def _choose(self, index: int) -> str | None:
        if self.plan.until_index is not None and index >= self.plan.until_index:
            return None
        if not self._settled():
            return None  # one fault at a time: wait until the last one has recovered
        due = [i for i in self.plan.schedule if i <= index and i not in self._done]
        if due:  # the first scheduled fault due at this part or before
            self._done.add(min(due))
            return self.plan.schedule[min(due)]
        for name, rate in self.plan.rates.items():
            if rate > 0 and self.rng.random() < rate:
                if name == "plc_no_ack" and self._client_or_none() is None:
                    continue  # no simulated PLC here (--no-plc-sim): nothing to stop
                return name
        return None

    def _settled(self) -> bool:
        """The last fault's cause has ended, FAULT_CODE is 0 and (when it hit parts) a
        part has been judged since."""
        inj = self.active
        if inj is None:
            return True
        return (inj.cleared is not None and not self.line.cycle.fault_code
                and (inj.recovered is not None or not KINDS[inj.kind].hits_parts))

    def _start(self, kind: str, trigger) -> None:
        injection = Injection(kind, trigger.index, time.monotonic(), beats=[self._heartbeat()])
        self.injections.append(injection)
        self.active = injection
        n = len(self.line.acquisition.patterns)
        log.warning("injecting %s at part %d (trigger %d)", kind, trigger.part_id, trigger.index)
        if kind in ("camera_drop", "camera_late", "board_reset", "serial_cut"):
            with self._lock:
                self._armed = {kind.split("_")[-1]: self.rng.randrange(1, n - 1)}
        elif kind == "projector_error":
            self._hit(injection)
            self._projector_fault(True)
        elif kind == "camera_lost":
            self._end_later(injection)
        elif kind == "modbus_gone":
            for _, transport in list(self.line.plc._connections):
                transport.abort()
            self._end_later(injection)
        elif kind == "plc_no_ack":
            self._plc_client().acknowledging = False
            self._end_later(injection)
        elif kind == "disk_full":
            store = self.line.store.store
            with store._lock:
                pages = store._conn.execute("PRAGMA page_count").fetchone()[0]
                store._conn.execute(f"PRAGMA max_page_count = {pages}")
            self._end_later(injection)
        elif kind == "bad_config":
            path = self.config_path
            with open(path, encoding="utf-8") as f:
                self._good_config = f.read()
            with open(path, "w", encoding="utf-8") as f:
                f.write(bad_config_text(self._good_config, len(self.injections)))
            self._reload()
            self._end_later(injection)
        elif kind == "clock_jump":
            self.wall_clock.jump(3600.0 * self._jump_sign)
            self._jump_sign = -self._jump_sign
            self._cleared(injection)

    def _on_frame_event(self, event, host_us: int) -> None:
        with self._lock:
            armed = dict(self._armed)
        if armed.get("cut") == event.index:
            self._fire_once("cut")
            self._cut_serial_link()
        if armed.get("drop") == event.index or armed.get("late") == event.index:
            self._hit(self.active)
            self._cleared(self.active)
        if self._frame_event is not None:
            self._frame_event(event, host_us)

    def _board_event(self, event) -> None:
        """The board port's events as they arrive from the link: a board reset at the
        armed FRAME sends BOOT in its place and nothing more of that sequence."""
        with self._lock:
            at = self._armed.get("reset")
        if at is not None and isinstance(event, tp.Frame) and event.index == at:
            self._dead_sequence = event.sequence
            self._fire_once("reset")
            event = tp.Boot(1, 0x04, 0, 0, 0)  # reset cause: watchdog
        elif isinstance(event, (tp.Frame, tp.SequenceDone)) and event.sequence == self._dead_sequence:
            return  # a board that restarted sends no more of the sequence it was in
        self._board_put(event)

    def _fire_once(self, what: str) -> None:
        with self._lock:
            self._armed.pop(what, None)
        self._hit(self.active)
        if self.active.kind == "board_reset":
            self._cleared(self.active)
        else:
            self._end_later(self.active)

    def _heartbeat(self) -> int:
        return self.line.plc.status_registers()[0]

    def _cleared(self, injection: Injection) -> None:
        if injection.cleared is None:
            injection.cleared = time.monotonic()
            injection.beats.append(self._heartbeat())

    def _hit(self, injection: Injection | None) -> None:
        if injection is not None and self._part is not None:
            injection.parts.add(self._part.index)
            self.faulted.setdefault(self._part.index, injection.kind)

    # ------------------------------------------------------------------ lasting faults
    def _end_later(self, injection: Injection) -> None:
        loop = asyncio.get_running_loop()
        self._timer = loop.call_later(self.plan.duration_s, self._end, injection)

    def _end(self, injection: Injection) -> None:
        kind = injection.kind
        if kind == "plc_no_ack":
            self._plc_client().acknowledging = True
        elif kind == "disk_full":
            store = self.line.store.store
            with store._lock:
                store._conn.execute("PRAGMA max_page_count = 1073741823")
        elif kind == "bad_config" and self._good_config is not None:
            with open(self.config_path, "w", encoding="utf-8") as f:
                f.write(self._good_config)
            self._good_config = None
            self._reload()
        self._cleared(injection)
        log.warning("injected %s ended", kind)

    def _projector_fault(self, on: bool) -> None:
        ctl = self.line.acquisition.resources.controller
        with ctl.lock:
            if on:
                self._validate = ctl._validate
                ctl._validate = lambda: 0x02  # "pattern LUT / images invalid"
                ctl.hardware_status |= 0x80   # sequencer error
                ctl.validated_ok = False
            else:
                ctl._validate = self._validate
                ctl.hardware_status &= ~0x80

    def _cut_serial_link(self) -> None:
        board = self.line.acquisition.board

        def cut(link_owner):
            link_owner.close()
            raise TriggerBoardError(f"{board.name}: read failed: serial link cut (injected)")
        board._commands.put((cut, _Discard()))

    def _open_board_link(self):
        active = self.active
        if active is not None and active.kind == "serial_cut" and active.cleared is None:
            raise TriggerBoardError("cannot open the serial port: cable cut (injected)")
        return self._open_link()

    def _admit_client(self, peer, handler, transport) -> bool:
        active = self.active
        if active is not None and active.kind == "modbus_gone" and active.cleared is None:
            return False
        return self._admit(peer, handler, transport)

    def _client_or_none(self):
        return self.line.plc_client or getattr(self, "plc_client", None)

    def _plc_client(self):
        client = self._client_or_none()
        if client is None:
            raise PackscanError("faults: plc_no_ack needs the simulated PLC client")
        return client

    def _reload(self) -> None:
        if self.daemon is not None and self.daemon.line is self.line:
            os.kill(os.getpid(), signal.SIGHUP)

    # ------------------------------------------------------------------ observation
    def _fault_raised(self, code: int, message: str = "") -> None:
        for inj in self.injections[-3:]:
            if int(code) == inj.code and inj.fault_cleared is None:
                inj.fault_seen = True
        active = self.active
        if active is not None and active.kind == "projector_error" and active.cleared is None \
                and int(code) == active.code:
            self._projector_fault(False)  # the part has failed: the controller recovers
            self._cleared(active)
        self._set_fault(code, message)

    def _on_state(self, ready: bool, fault_code: int) -> None:
        now = time.monotonic()
        for inj in self.injections[-3:]:
            if (not fault_code and inj.cleared is not None and inj.fault_cleared is None
                    and (inj.fault_seen or not KINDS[inj.kind].hits_parts)):
                inj.fault_cleared = now
                inj.beats.append(self._heartbeat())

    def _on_result(self, result) -> None:
        now = time.monotonic()
        inj = self.active
        if (inj is not None and result.verdict_code == 4 and result.fault_code == inj.code
                and result.trigger.index >= inj.index and KINDS[inj.kind].hits_parts
                and (inj.cleared is None or inj.recovered is None)):
            # failed with this fault's code while it lasted, before the hook saw it
            # (e.g. a trigger accepted just before the board link's loss was reported)
            inj.parts.add(result.trigger.index)
            self.faulted.setdefault(result.trigger.index, inj.kind)
        for inj in self.injections[-3:]:
            if (inj.cleared is not None and inj.recovered is None and result.verdict_code in (1, 2, 3)
                    and result.trigger.accepted >= inj.cleared
                    and result.trigger.index not in self.faulted):
                inj.recovered = now
            if inj.cleared is not None and inj.fault_cleared is None and not self.line.cycle.fault_code \
                    and inj.fault_seen:
                inj.fault_cleared = now


class _Discard:
    """A future-like sink for the injected serial cut (nobody waits for it)."""

    def set_running_or_notify_cancel(self) -> bool:
        return True

    def set_result(self, value) -> None:
        pass

    def set_exception(self, err) -> None:
        pass
