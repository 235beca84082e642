"""The daemon's reference-box self-check: run it, keep its record, gate the verdicts.

:class:`StationVerifier` belongs to a :class:`~packscan.station.line.Line`. It

* **runs** the check (:meth:`StationVerifier.run`) at start-up (``verify.at_start``), every
  ``verify.interval_h`` hours counted from the last check, and on the PLC's CONTROL bit 4
  VERIFY_REQUEST: READY is held and the parts in flight are finished first, then one
  acquisition of the reference box goes through the line's own devices (on the simulated
  line the box is placed at the station for it), it is measured with the station's
  calibration, the figures are compared with ``verify.reference_mm`` /
  ``verify.tolerance_mm`` (:func:`~packscan.calibrate.check_reference_box`), and the record
  (``verify.record_file``, default ``verification.json`` in ``storage.data_dir``) and the
  report picture (``verification.png`` beside it) are written;
* **shows** the state in VERIFY_STATE / VERIFY_AGE_MIN and, with ``verify.required``,
  as FAULT_CODE 800 (last check failed) or 801 (no check, or older than
  ``verify.max_age_h``);
* **gates** judging: with ``verify.required`` and a state other than ``ok``,
  :meth:`StationVerifier.gate` gives the part a VERDICT 4 verdict (reason 5, device fault:
  the station is not known to measure right). The part is still measured and stored.

The record is re-read every ``REFRESH_S`` seconds, so a check run offline with
``packscan verify --config ...`` counts too, and ``max_age_h`` expiring is seen within
that time.
"""
from __future__ import annotations

import asyncio
import logging
import time
from datetime import datetime, timedelta, timezone
from pathlib import Path

from ..calibrate import check_reference_box, read_record, verification_state, write_record
from ..calibrate.config import max_age_from_config
from ..calibrate.report import verification_report, write_png
from ..calibrate.verify import FORMAT
from ..errors import PackscanError
from ..measure import MeasureOptions, measure_capture
from ..plc.faults import FaultCode
from ..plc.registers import VerifyState
from .cycle import CycleFault, Trigger, invalid_verdict

log = logging.getLogger("packscan.station.selfcheck")

REFRESH_S = 10.0
_STATE_FAULT = {"failed": "VERIFICATION_FAILED", "stale": "VERIFICATION_STALE"}


def record_path(cfg: dict) -> Path:
    """Where the record of the last check is kept."""
    file = cfg["verify"]["record_file"]
    return Path(file) if file else Path(cfg["storage"]["data_dir"]) / "verification.json"


def no_measurement_record(reference, message: str, now: datetime, calibration: dict) -> dict:
    """The record of a check that could not measure the box: it counts as failed."""
    return {"format": FORMAT, "time": now.astimezone(timezone.utc).isoformat(timespec="seconds"),
            "passed": False, "tolerance_mm": None, "reference": list(reference),
            "measured": None, "error": None, "failed_dimensions": ["length", "width", "height"],
            "message": message, "calibration": calibration}


class StationVerifier:
    """See the module docstring. ``line``: the :class:`~packscan.station.line.Line` (its cfg,
    cycle, plc, acquisition and, on the simulated line, conveyor)."""

    def __init__(self, line):
        self.line = line
        self.record: dict | None = None
        self.state = "stale"
        self.running = False
        self.runs = 0
        self.last_result: dict | None = None
        self._task: asyncio.Task | None = None
        self._run_task: asyncio.Task | None = None
        self._lock = asyncio.Lock()
        line.plc.on_verify = self.request

    @property
    def cfg(self) -> dict:
        return self.line.cfg["verify"]

    # ------------------------------------------------------------------ life cycle
    async def start(self) -> None:
        """Read the record, show the state; run the start-up check if configured (before
        the conveyor runs); then keep the state fresh and run the scheduled checks."""
        self.refresh()
        if self.cfg["at_start"]:
            await self.run("start-up")
        self._task = asyncio.create_task(self._keep_fresh(), name="self-check")

    async def stop(self) -> None:
        for task in (self._task, self._run_task):
            if task is not None:
                task.cancel()
                await asyncio.gather(task, return_exceptions=True)
        self._task = self._run_task = None

    def request(self, by: str = "the PLC (VERIFY_REQUEST)") -> bool:
        """The PLC raised VERIFY_REQUEST (called inside the Modbus request: never blocks),
        or ``by`` someone else (the web interface's user). A request while a check runs is
        ignored (that check's outcome answers it): False then."""
        if self.running or (self._run_task is not None and not self._run_task.done()):
            log.info("self-check requested by %s while one is running: ignored", by)
            return False
        log.info("self-check requested by %s", by)
        why = "PLC request" if by.startswith("the PLC") else f"request by {by}"
        self._run_task = asyncio.get_running_loop().create_task(self.run(why), name="self-check run")
        return True

    async def _keep_fresh(self) -> None:
        while True:
            await asyncio.sleep(REFRESH_S)
            self.refresh()
            if self._due():
                await self.run("schedule")

    def _due(self) -> bool:
        hours = self.cfg["interval_h"]
        if not hours or self.running:
            return False
        when = _record_time(self.record)
        return when is None or datetime.now(timezone.utc) - when >= timedelta(hours=hours)

    # ------------------------------------------------------------------ state
    def refresh(self, now: datetime | None = None) -> str:
        """Re-read the record; update VERIFY_STATE, VERIFY_AGE_MIN and the 8xx fault."""
        self.record = read_record(record_path(self.line.cfg))
        return self._show(now)

    def _show(self, now: datetime | None = None) -> str:
        now = now or datetime.now(timezone.utc)
        self.state = verification_state(self.record, now, max_age_from_config(self.cfg))
        when = _record_time(self.record)
        age = None if when is None else max(0, int((now - when).total_seconds() // 60))
        shown = VerifyState.RUNNING if self.running else VerifyState[self.state.upper()]
        self.line.plc.set_verification(shown, age)
        cycle = self.line.cycle
        wanted = _STATE_FAULT.get(self.state) if self.cfg["required"] else None
        for name in _STATE_FAULT.values():
            code = FaultCode[name]
            if name == wanted:
                cycle.set_fault(code, f"self-check {self.state}: parts are not judged "
                                      f"(VERDICT 4) until a check passes")
            else:  # (logged only when it was raised)
                cycle.clear_fault(code, "cleared: the self-check passed" if self.state == "ok"
                                  else "cleared: the self-check is not required")
        return self.state

    def gate(self) -> dict | None:
        """None when parts may be judged; else the VERDICT 4 verdict object to give."""
        if not self.cfg["required"]:
            return None
        state = self._show()  # catches max_age expiring, re-raises after a CLEAR_FAULT
        if state == "ok":
            return None
        why = ("the last self-check failed" if state == "failed" else
               f"no passing self-check within verify.max_age_h = {self.cfg['max_age_h']:g} h")
        return invalid_verdict(("device_fault",), f"not judged: {why} (reference box; "
                               f"FAULT_CODE {800 if state == 'failed' else 801})")

    # ------------------------------------------------------------------ one check
    async def run(self, why: str = "request") -> dict:
        """Run one check now (see the module docstring); returns its record."""
        async with self._lock:
            line = self.line
            cycle = line.cycle
            hold = "self-check running"
            self.running = True
            self._show()
            cycle.hold(hold)
            try:
                await cycle.drained()
                record = await self._check(why)
            finally:
                self.running = False
                cycle.release(hold)
            self.runs += 1
            self.last_result = record
            self.record = record
            self._show()
            return record

    async def _check(self, why: str) -> dict:
        line, cfg = self.line, self.cfg
        reference = tuple(cfg["reference_mm"])
        calibration = {"file": line.cfg["calibration"]["file"] or "simulated rig (true calibration)"}
        path = record_path(line.cfg)
        now = datetime.now(timezone.utc)
        if len(reference) != 3:
            record = no_measurement_record(reference, "verify.reference_mm is not configured",
                                           now, calibration)
            return self._write(path, record)
        context = self._place_reference(reference)
        start = time.monotonic()
        try:
            acquired = await self._acquire(Trigger(-1, 0, 0, "verify", start, context))
            measurement = await asyncio.to_thread(measure_capture, acquired.capture,
                                                  MeasureOptions.from_table(line.cfg["measure"]["options"]))
        except CycleFault as err:
            log.error("self-check (%s): no measurement: %s", why, err)
            return self._write(path, no_measurement_record(reference, str(err), now, calibration))
        except Exception as err:  # noqa: BLE001 - a failed check, never a crash
            log.error("self-check (%s): no measurement: %s: %s", why, type(err).__name__, err)
            return self._write(path, no_measurement_record(
                reference, f"{type(err).__name__}: {err}", now, calibration))
        box = measurement.box.to_json()
        result = check_reference_box(box, reference, cfg["tolerance_mm"], now, calibration)
        record = {**result.to_json(), "reason": why,
                  "seconds": round(time.monotonic() - start, 2)}
        self._write(path, record)
        try:
            write_png(path.with_suffix(".png"), verification_report(result, measurement.points, box))
        except Exception as err:  # noqa: BLE001 - the picture is a help, the record counts
            log.warning("self-check: report picture not written: %s", err)
        log.log(logging.INFO if result.passed else logging.ERROR,
                "self-check (%s): %s: error L %+.2f W %+.2f H %+.2f mm (tolerance %g mm)", why,
                "passed" if result.passed else "FAILED", result.error["length"],
                result.error["width"], result.error["height"], result.tolerance_mm)
        return record

    async def _acquire(self, trigger):
        """One acquisition of the reference box; a device hiccup (a dropped frame) gets one
        more try before the check counts as failed."""
        try:
            return await self.line.acquisition.acquire(trigger)
        except CycleFault as err:
            log.warning("self-check: acquisition failed (%s); trying once more", err)
            return await self.line.acquisition.acquire(trigger)

    def _write(self, path: Path, record: dict) -> dict:
        try:
            write_record(path, record)
        except PackscanError as err:  # the state is kept in memory all the same
            log.error("self-check: %s", err)
        return record

    def _place_reference(self, reference):
        """On the simulated line: the reference box at the station (cast by the world;
        its :class:`~packscan.sim.staging.StagedScene`); on a real station the staff put
        it there: nothing to do."""
        world = getattr(self.line.acquisition.resources, "world", None)
        if world is None:
            return None
        from ..sim.staging import stage_reference_box  # the renderer: simulated line only

        return stage_reference_box(world, reference)


def _record_time(record: dict | None) -> datetime | None:
    try:
        when = datetime.fromisoformat(str(record["time"]))  # type: ignore[index]
    except (TypeError, KeyError, ValueError):
        return None
    return when if when.tzinfo else when.replace(tzinfo=timezone.utc)


__all__ = ["StationVerifier", "record_path"]
