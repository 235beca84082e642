"""One part's acquisition: trigger board sequence → N frames per camera → a capture.

:class:`Acquisition` runs the board's sequence
for one trigger, collects the board's FRAME events until SEQUENCE_DONE and every
camera's frames, each stage with its own timeout, matches frames to events and hands
back an in-memory :class:`~packscan.capture.Capture`. Every failure is a
:class:`~packscan.station.cycle.CycleFault` with the PLC fault code of the device that failed,
so the part gets VERDICT 4 and the line keeps running.
"""
from __future__ import annotations

import asyncio
import logging
import time
from dataclasses import replace

import numpy as np

from ..capture import Capture
from ..devices import trigger_protocol as tp
from ..devices.camera import CameraError, FrameEvent, match_frames
from ..plc.faults import FaultCode
from .cycle import Acquired, CycleFault, Trigger

log = logging.getLogger("packscan.station.acquisition")


#: what the board's FAULT codes mean for the PLC
_BOARD_FAULTS = {tp.FaultCode.FEEDBACK_MISSING: FaultCode.PROJECTOR_ERROR}


class BoardLost(Exception):
    """The trigger board link is down (raised by a board port)."""


class BoardRefused(Exception):
    """The trigger board refused a command (NAK), e.g. after it restarted."""


class Acquisition:
    """Acquires one part at a time. Collaborators:

    - ``board``: the trigger board port — ``async configure(TriggerConfig)``,
      ``async arm(source)``, ``async fire()``, ``async sim_photo_eye()``, an
      ``events`` asyncio queue of :mod:`~packscan.devices.trigger_protocol` events;
      raises :class:`BoardLost` when the link is down;
    - ``projector``: the DLPC350 driver (``restart()``, ``load_sequence(...)``) —
      blocking calls, run in a thread;
    - ``cameras``: :class:`~packscan.devices.camera.Camera` drivers (blocking ``grab``);
    - ``calibration``: (projector, cameras) :mod:`packscan.capture` devices that
      describe the station for the measurement;
    - ``on_frame_event(event, host_us)``: on the simulated line, the pulse the board
      fired reaches the simulated projector and cameras through it;
    - ``prepare(trigger)``: on the simulated line, hands the part to the cameras.
    """

    def __init__(self, board, projector, cameras, patterns, calibration, *, cfg: dict,
                 on_frame_event=None, prepare=None, after_frames=None, resources=None):
        self.board, self.projector, self.cameras = board, projector, list(cameras)
        self.patterns = list(patterns)
        self.calibration = calibration
        self.cfg = cfg
        self.on_frame_event, self.prepare = on_frame_event, prepare
        self.after_frames = after_frames  # simulated line: the world prepares the next part
        self.resources = resources  # what else to start and close (the simulated world)
        self.on_part_detected = None  # set by the line in photo-eye mode
        proj, seq = cfg["projector"], cfg["sequence"]
        outputs = tp.OUT_PROJECTOR | tp.OUT_CAMERA_A | (tp.OUT_CAMERA_B if len(self.cameras) > 1 else 0)
        self.trigger_config = tp.TriggerConfig(
            pattern_count=len(self.patterns), period_us=proj["period_us"],
            exposure_us=proj["exposure_us"], pre_delay_us=seq["pre_delay_us"],
            post_delay_us=seq["post_delay_us"], strobe_us=seq["strobe_us"], outputs=outputs,
            flags=tp.FLAG_REQUIRE_FEEDBACK if cfg["trigger_board"]["require_feedback"] else 0,
            debounce_us=cfg["trigger_board"]["debounce_us"])
        self.sequence_s = len(self.patterns) * proj["period_us"] / 1e6
        self.sequence_timeout_s = cfg["cycle"]["sequence_timeout_ms"] / 1000.0
        self.frame_timeout_s = [c["frame_timeout_ms"] / 1000.0 for c in cfg["cameras"]]
        self.tolerance_us = [c["match_tolerance_us"] for c in cfg["cameras"]]
        self.needs_configure = True
        self.acquired = 0
        self.on_link: object = None  # the line's callback(up: bool)
        board.on_connection = self._link_changed
        self._sequence_queue: asyncio.Queue = asyncio.Queue()
        self._pump: asyncio.Task | None = None
        self._in_sequence = False
        self._last_sequence: int | None = None  # newest board sequence seen

    def _link_changed(self, up: bool) -> None:
        self.needs_configure = True  # a board that comes back may have restarted
        if self.on_link is not None:
            self.on_link(up)

    async def _pump_events(self) -> None:
        """Route the board's events: PART_DETECTED (a part at the photo-eye) starts an
        inspection at once, BOOT marks the board for reconfiguration; the sequence's
        events go to the acquisition in progress."""
        while True:
            event = await self.board.events.get()
            if isinstance(event, tp.PartDetected):
                if self.on_part_detected is not None:
                    self.on_part_detected(event)
                continue
            if isinstance(event, tp.Boot):
                self.needs_configure = True
                self._last_sequence = None  # a restarted board counts its sequences anew
                first = self.acquired == 0 and not self._in_sequence
                log.log(logging.INFO if first else logging.WARNING,
                        "trigger board %s (BOOT, reset cause %d)",
                        "booted" if first else "restarted", event.reset_cause)
                if not self._in_sequence:
                    continue  # between parts a restart only means: configure again
            self._sequence_queue.put_nowait(event)

    # ------------------------------------------------------------------ set-up
    async def start(self) -> None:
        problems = self.trigger_config.problems()
        if problems:
            raise CycleFault(f"trigger board: {'; '.join(problems)}", fault_code=FaultCode.TRIGGER_BOARD_PROTOCOL)
        if self.resources is not None:
            await asyncio.to_thread(self.resources.start)
        await self.board.open()
        self._pump = asyncio.create_task(self._pump_events(), name="board events")
        await asyncio.to_thread(self._program_projector)
        for cam, entry in zip(self.cameras, self.cfg["cameras"]):
            await asyncio.to_thread(cam.configure, len(self.patterns), entry["exposure_us"])
        await self._configure_board()

    def _program_projector(self) -> None:
        proj = self.cfg["projector"]
        self.projector.load_sequence(self.patterns, proj["exposure_us"], proj["period_us"],
                                     trigger=proj["trigger"], led=proj["led"],
                                     repeat=proj["repeat"], first_image=proj["first_image"])

    async def _configure_board(self) -> None:
        await self.board.abort()  # disarm: a board refuses CONFIGURE while armed
        await self.board.configure(self.trigger_config)
        source = (tp.ArmSource.PHOTO_EYE if self.cfg["cycle"]["trigger_source"] == "photo_eye"
                  else tp.ArmSource.HOST)
        await self.board.arm(source)
        self.needs_configure = False

    async def stop(self) -> None:
        if self._pump is not None:
            self._pump.cancel()
            self._pump = None
        for cam in self.cameras:
            try:
                await asyncio.to_thread(cam.close)
            except Exception as err:  # noqa: BLE001 - stopping anyway
                log.warning("camera %s: close: %s", cam.name, err)
        await self.board.close()
        if self.resources is not None:
            await asyncio.to_thread(self.resources.close)
        else:
            await asyncio.to_thread(self.projector.close)

    # ------------------------------------------------------------------ one part
    async def capture(self, index: int, context=None, source: str = "calibrate") -> Capture:
        """One acquisition outside the inspection cycle (a calibration pose): its capture.
        ``context`` as a trigger's (the simulated line's staged scene)."""
        acquired = await self.acquire(Trigger(index, 0, 0, source, time.monotonic(), context))
        return acquired.capture

    async def acquire(self, trigger: Trigger) -> Acquired:
        start = time.monotonic()
        try:
            if self.needs_configure:
                await self._configure_board()
            if self.prepare is not None:
                self.prepare(trigger)
            for cam in self.cameras:
                cam.flush()
            await asyncio.to_thread(self.projector.restart)
            self._drain_stale_events()
            expected = None
            if trigger.source != "photo_eye":
                expected = await self.board.fire()  # the number of the sequence it starts
            events, done = await self._sequence_events(expected, trigger.board_time_us)
            grabbed = await asyncio.gather(*(self._grab(cam, t, events, tol) for cam, t, tol in
                                             zip(self.cameras, self.frame_timeout_s, self.tolerance_us)))
        except BoardLost as err:
            self.needs_configure = True
            raise CycleFault(f"trigger board: {err}", fault_code=FaultCode.TRIGGER_BOARD_LOST) from None
        except BoardRefused as err:
            self.needs_configure = True
            raise CycleFault(f"trigger board: {err}",
                             fault_code=FaultCode.TRIGGER_BOARD_PROTOCOL) from None
        except CameraError as err:
            raise CycleFault(str(err), fault_code=FaultCode.CAMERA_LOST) from None
        except CycleFault:
            raise
        except Exception as err:  # projector link and the like: one line, the part is VERDICT 4
            raise CycleFault(f"acquisition: {err}", fault_code=_fault_of(err)) from None
        finally:
            if self.after_frames is not None:
                self.after_frames(trigger)
        images = {}
        for cam, (match, n_frames) in zip(self.calibration[1], grabbed):
            if not match.complete:
                code = (FaultCode.CAMERA_FRAME_TIMEOUT if n_frames < len(events)
                        else FaultCode.CAMERA_FRAME_MISMATCH)
                raise CycleFault(f"camera {cam.name}: {n_frames} frames for {len(events)} "
                                 f"pulses; patterns without a frame: {match.missing[:8]}",
                                 fault_code=code)
            stack = [None] * len(self.patterns)
            for event, frame in zip(match.events, match.frames):
                stack[event.index] = frame.image
            images[cam.name] = np.stack(stack)
        self.acquired += 1
        projector, cameras = self.calibration
        capture = Capture(projector=projector, cameras=[replace(c, image_paths=[]) for c in cameras],
                          patterns=list(self.patterns), belt=True, calibrated=True,
                          images=images)
        state = {"board_sequence": done.sequence, "frames": [n for _, n in grabbed],
                 "acquire_ms": round((time.monotonic() - start) * 1000.0, 1)}
        return Acquired(capture, state, exposure_ms=self.sequence_s * 1000.0)

    async def _grab(self, cam, timeout_s: float, events: list[FrameEvent], tolerance_us: int):
        """The camera's frames of this sequence: grabbed until every pulse has its frame
        or ``timeout_s`` passed; frames of an earlier, failed cycle that arrive late are
        told apart by their time stamps (:func:`match_frames`). Returns (match, frames
        grabbed)."""
        deadline = time.monotonic() + timeout_s
        frames, match = [], None
        while True:
            want = len(events) if match is None else len(match.missing)
            left = deadline - time.monotonic()
            frames += await asyncio.to_thread(cam.grab, max(want, 1), max(left, 0.0))
            match = match_frames(frames, events, tolerance_us)
            if match.complete or time.monotonic() >= deadline:
                return match, len(frames)

    def _drain_stale_events(self) -> None:
        """Events left over from an earlier cycle (a failed one) are not this part's.
        In photo-eye mode the board has already started this part's sequence: keep it."""
        if self.cfg["cycle"]["trigger_source"] == "photo_eye":
            return
        while not self._sequence_queue.empty():
            self._sequence_queue.get_nowait()

    async def _sequence_events(self, expected: int | None, after_us: int | None
                               ) -> tuple[list[FrameEvent], tp.SequenceDone]:
        """FRAME events of this part's sequence until its SEQUENCE_DONE (timeouts: the
        sequence's own duration plus ``cycle.sequence_timeout_ms``). The sequence is
        the one FIRE started (``expected``), or for a photo-eye part the first one newer
        than any seen before that starts after the detection (``after_us``, board
        clock): late events of an earlier, failed part are never taken for this one."""
        deadline = time.monotonic() + self.sequence_s + self.sequence_timeout_s
        self._in_sequence = True
        try:
            return await self._collect_sequence(deadline, expected, after_us)
        finally:
            self._in_sequence = False

    def _stale(self, event, expected: int | None, after_us: int | None) -> bool:
        if expected is not None:
            return event.sequence != expected
        if self._last_sequence is not None and event.sequence <= self._last_sequence:
            return True
        return after_us is not None and isinstance(event, tp.Frame) and event.start_us < after_us

    async def _collect_sequence(self, deadline: float, expected: int | None,
                                after_us: int | None) -> tuple[list[FrameEvent], tp.SequenceDone]:
        events: list[FrameEvent] = []
        sequence = expected
        offset_us = None
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise CycleFault(f"trigger board: no SEQUENCE_DONE within "
                                 f"{self.sequence_s + self.sequence_timeout_s:.2f} s "
                                 f"({len(events)} of {len(self.patterns)} FRAME events)",
                                 fault_code=FaultCode.TRIGGER_BOARD_PROTOCOL
                                 if self.board.connected else FaultCode.TRIGGER_BOARD_LOST)
            try:
                event = await asyncio.wait_for(self._sequence_queue.get(), left)
            except asyncio.TimeoutError:
                continue
            if isinstance(event, (tp.Frame, tp.SequenceDone)) and sequence is None:
                if self._stale(event, expected, after_us) or isinstance(event, tp.SequenceDone):
                    continue
                sequence = event.sequence
            if isinstance(event, tp.Frame):
                if event.sequence != sequence:
                    continue
                self._last_sequence = max(self._last_sequence or 0, event.sequence)
                if offset_us is None:  # the board's clock on the host clock, this sequence
                    offset_us = time.monotonic_ns() // 1000 - event.start_us
                events.append(FrameEvent(event.sequence, event.index, event.start_us))
                if self.on_frame_event is not None:
                    self.on_frame_event(event, event.start_us + offset_us)
            elif isinstance(event, tp.SequenceDone):
                if event.sequence != sequence:
                    continue
                self._last_sequence = max(self._last_sequence or 0, event.sequence)
                if event.status != tp.DoneStatus.COMPLETE or event.frames != len(self.patterns):
                    raise CycleFault(f"trigger board: sequence {event.sequence} ended "
                                     f"{tp.DoneStatus(event.status).name} after {event.frames} "
                                     f"of {len(self.patterns)} frames",
                                     fault_code=FaultCode.TRIGGER_BOARD_PROTOCOL)
                if len(events) != len(self.patterns):
                    raise CycleFault(f"trigger board: {len(events)} FRAME events for "
                                     f"{len(self.patterns)} patterns",
                                     fault_code=FaultCode.TRIGGER_BOARD_PROTOCOL)
                return events, event
            elif isinstance(event, tp.Boot):
                raise CycleFault(f"trigger board restarted during the sequence (BOOT, "
                                 f"{len(events)} of {len(self.patterns)} frames)",
                                 fault_code=FaultCode.TRIGGER_BOARD_RESET)
            elif isinstance(event, tp.Fault):
                code = _BOARD_FAULTS.get(event.code, FaultCode.TRIGGER_BOARD_PROTOCOL)
                raise CycleFault(f"trigger board fault {_name(tp.FaultCode, event.code)} "
                                 f"(detail {event.detail})", fault_code=code)


def _name(enum_cls, value: int) -> str:
    try:
        return enum_cls(value).name
    except ValueError:
        return str(value)


def _fault_of(err: Exception) -> int:
    from ..devices.projector import ProjectorError

    return FaultCode.PROJECTOR_ERROR if isinstance(err, ProjectorError) else FaultCode.INTERNAL_ERROR
