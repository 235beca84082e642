"""The line: the running station's parts wired together.

A :class:`Line` holds the recipes, the measurement pool, the acquisition (trigger
board, projector, cameras: simulated ones on the simulated line), the PLC server, the
results store, the inspection cycle, the self-check and, on the simulated line, the
conveyor and the built-in simulated PLC client (:func:`~.build.build_line` makes one
from a config). :class:`Line` is what :class:`~.service.Daemon` runs.
"""
from __future__ import annotations

import asyncio
import logging
import math
from typing import Callable

from ..capture import truth_box
from ..compliance import JudgeOptions, judge_measurement, missing_recipe_verdict
from ..measure.options import MeasureOptions
from ..plc import FaultCode, PlcConfig, PlcResult, PlcServer, SimulatedPlc
from .cycle import InspectionCycle, PartResult, Trigger
from .selfcheck import StationVerifier
from .supervision import Supervisor
from .workers import MeasurementPool

log = logging.getLogger("packscan.station.line")

#: config sections a SIGHUP applies at once; everything else needs a restart
LIVE_SECTIONS = ("recipes", "cycle", "logging", "storage", "measure", "verify")


def plc_result(result: PartResult) -> PlcResult:
    """The PLC's view of a part result (figures NaN where unknown)."""
    v, m = result.verdict or {}, result.measurement or {}
    box = m.get("box") or {}

    def num(value, scale=1.0):
        return float(value) * scale if isinstance(value, (int, float)) else math.nan

    t = result.trigger
    return PlcResult(
        verdict=result.verdict_code, reasons=result.reasons, part_id=t.part_id,
        recipe_index=t.recipe_index, void_ratio=num(v.get("void_ratio")),
        void_limit=num(v.get("limit")), length_mm=num(box.get("length")),
        width_mm=num(box.get("width")), height_mm=num(box.get("height")),
        box_volume_cm3=num(box.get("volume"), 1e-3), object_volume_cm3=num(m.get("volume"), 1e-3),
        void_uncertainty=num(v.get("uncertainty")), cycle_ms=result.cycle_ms,
        trigger_time=t.accepted, plc_triggered=t.source == "plc")


class Line:
    """The running station. ``on_part(result, truth_verdict)`` sees every presented
    result (``truth_verdict``: the verdict of the simulated part's true box, or None)."""

    def __init__(self, cfg: dict, acquisition, *, plc_sim: bool = True, parts: int | None = None,
                 on_part: Callable[[PartResult, str | None], None] | None = None,
                 conveyor=None, store=None):
        self.cfg = cfg
        self.recipes = cfg["_recipes"]
        self.acquisition = acquisition
        self.conveyor = conveyor
        self.store = store
        self.parts = parts
        self.on_part = on_part
        self.simulated = cfg["appliance"]["simulated"]
        cyc = cfg["cycle"]
        self.pool = MeasurementPool(cyc["measure_pool"], cyc["measure_workers"],
                                    MeasureOptions.from_table(cfg["measure"]["options"]),
                                    cyc["measure_timeout_ms"] / 1000.0,
                                    preview=cfg.get("web", {}).get("enabled", False))
        self.cycle = InspectionCycle(
            acquire=acquisition.acquire, measure=self.pool.measure, judge=self.judge,
            present=self.present, max_in_flight=cyc["max_in_flight"],
            measure_timeout=cyc["measure_timeout_ms"] / 1000.0 + 5.0,
            fault_clear_parts=cyc["fault_clear_parts"])
        self.plc = PlcServer(PlcConfig.from_table(cfg["plc"], cfg.get("_file", "config")),
                             self._plc_trigger, on_clear_fault=self._plc_clear_fault)
        self.cycle.on_state.append(self._state_to_plc)
        self.cycle.on_result.append(self._result_seen)
        self.supervisor = Supervisor(self.cycle, self.plc)  # 601, 602, 700
        self.verifier = StationVerifier(self)  # reference-box self-check: 800, 801
        self.plc_client: SimulatedPlc | None = None
        self._plc_sim = plc_sim and self.simulated and cfg["sim"]["plc_client"]["enabled"]
        self._tasks: list[asyncio.Task] = []
        #: what runs beside the line (the web interface's bridge): ``async start(line)``
        #: after the line is up, ``async stop()`` before it stops
        self.companions: list = []
        self._done = asyncio.Event()
        self._photo_eye_parts: list = []
        self.results_seen = 0

    # ------------------------------------------------------------------ life cycle
    async def start(self) -> None:
        """Start everything; on failure, stop what was started (no process left behind)
        and raise."""
        try:
            await self._start()
        except BaseException:
            await self._stop_devices()
            raise

    async def _stop_devices(self) -> None:
        for step in (self.plc.stop, self.acquisition.stop):
            try:
                await step()
            except Exception as err:  # noqa: BLE001 - best effort while failing
                log.debug("cleanup after a failed start: %s", err)
        self.pool.close()
        if self.store is not None:
            self.store.close()

    async def _start(self) -> None:
        await self.pool.start()
        await self.acquisition.start()
        await self.plc.start()
        self.plc.set_simulated(self.simulated)
        self.plc.set_recipe_ok(bool(self.recipes.recipes))
        await self.cycle.start()
        self._tasks.append(asyncio.create_task(self._alive_loop(), name="loop alive"))
        await self.verifier.start()  # the start-up check runs before the conveyor
        self._tasks.append(asyncio.create_task(self.supervisor.run(), name="supervision"))
        self.acquisition.on_link = self._board_link
        if self.cfg["cycle"]["trigger_source"] == "photo_eye":
            self.acquisition.on_part_detected = self._photo_eye_trigger
        if self.conveyor is not None:
            self.conveyor.start()
            self._tasks.append(asyncio.create_task(self._feed(), name="conveyor"))
        for task in self._tasks:
            task.add_done_callback(_report_crash)
        for companion in self.companions:
            await companion.start(self)

    async def stop(self) -> None:
        for companion in self.companions:
            try:
                await companion.stop()
            except Exception as err:  # noqa: BLE001 - a companion must not keep the line up
                log.error("stopping %s: %s", type(companion).__name__, err)
        await self.verifier.stop()
        for task in self._tasks:
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        self._tasks = []
        await self.cycle.stop(drain=True, timeout=30.0)
        if self.plc_client is not None:
            await self.plc_client.stop()
        await self._stop_devices()

    async def finished(self) -> None:
        await self._done.wait()

    def apply(self, cfg: dict) -> list[str]:
        """Apply a reloaded config: recipes, cycle limits and logging at once; returns
        the changed sections that need a restart."""
        self.recipes = cfg["_recipes"]
        cyc = cfg["cycle"]
        self.cycle.max_in_flight = cyc["max_in_flight"]
        self.cycle.fault_clear_parts = cyc["fault_clear_parts"]
        self.cycle.measure_timeout = cyc["measure_timeout_ms"] / 1000.0 + 5.0
        self.pool.timeout = cyc["measure_timeout_ms"] / 1000.0
        logging.getLogger("packscan").setLevel(cfg["logging"]["level"].upper())
        changed = [name for name in cfg if not name.startswith("_") and name not in LIVE_SECTIONS
                   and cfg[name] != self.cfg.get(name)]
        self.cfg = cfg
        return changed

    # ------------------------------------------------------------------ triggers
    def _plc_trigger(self, part_id: int, recipe_index: int) -> bool:
        if self.cfg["cycle"]["trigger_source"] != "plc":
            return False
        context = self.conveyor.at_station(part_id) if self.conveyor is not None else None
        return self.cycle.submit(part_id, recipe_index, "plc", context,
                                 gross_mass_g=self.plc.gross_mass_g) is not None

    def _photo_eye_trigger(self, event=None) -> None:
        """PART_DETECTED: the board starts the sequence itself; the result carries
        PART_ID 0 (the PLC tracks it by RESULT_SEQ). On the simulated line the part is
        the last one sent past the simulated photo-eye (earlier ones the board did not
        detect are dropped, so one miss cannot shift the truth of every later part)."""
        context = self._photo_eye_parts[-1] if self._photo_eye_parts else None
        self._photo_eye_parts.clear()
        self.cycle.submit(0, self._photo_eye_recipe(context), "photo_eye", context, force=True,
                          board_time_us=getattr(event, "time_us", None))

    def _board_link(self, up: bool) -> None:
        if up:
            self.cycle.release("trigger board link down")
            self.cycle.clear_fault(FaultCode.TRIGGER_BOARD_LOST, "cleared: trigger board link back")
        else:
            self.cycle.hold("trigger board link down")
            self.cycle.set_fault(FaultCode.TRIGGER_BOARD_LOST, "trigger board link down")

    def _photo_eye_recipe(self, context) -> int:
        sku = getattr(context, "sku", None)
        recipe = self.recipes.recipes.get(sku) if sku else None
        return recipe.index if recipe else 0

    def _plc_clear_fault(self) -> None:
        self.cycle.clear_fault(None, "cleared by the PLC (CLEAR_FAULT)")

    def _state_to_plc(self, ready: bool, fault_code: int) -> None:
        self.plc.set_ready(ready)
        self.plc.set_fault(fault_code)

    async def _alive_loop(self) -> None:
        """HEARTBEAT counts while the cycle is healthy (the PLC server freezes it
        a second after the last call)."""
        while True:
            if self.cycle.healthy:
                self.plc.loop_alive()
            await asyncio.sleep(0.1)

    # ------------------------------------------------------------------ results
    def judge(self, measurement: dict | None, trigger: Trigger) -> dict:
        verdict = self._judge(measurement, trigger)
        verdict["station"] = self.station_state()  # kept with the result (the batch report)
        return verdict

    def _judge(self, measurement: dict | None, trigger: Trigger) -> dict:
        not_verified = self.verifier.gate()
        if not_verified is not None:
            return not_verified
        recipe = self.recipes.by_index(trigger.recipe_index)
        if recipe is None:
            self.plc.set_recipe_ok(False)
            return missing_recipe_verdict(f"RECIPE_SELECT {trigger.recipe_index}: no such recipe "
                                          f"in {self.recipes.path}",
                                          self.recipes.options.guard_band).to_json()
        self.plc.set_recipe_ok(True)
        return judge_measurement(measurement, recipe, self.recipes.options,
                                 gross_mass_g=trigger.gross_mass_g).to_json()

    def station_state(self) -> dict:
        """Who judged and in what state: the station's name, its calibration, and the
        reference-box self-check (its state and the time of the last check)."""
        record = self.verifier.record or {}
        return {"name": self.cfg["appliance"]["name"], "simulated": self.simulated,
                "calibration": self.cfg["calibration"]["file"] or "simulated rig (true calibration)",
                "self_check": self.verifier.state if self.verifier.cfg["required"] else "not required",
                "self_check_time": record.get("time"), "self_check_passed": record.get("passed")}

    async def present(self, result: PartResult) -> None:
        """In trigger order: to the PLC first (the line waits for it), then the store."""
        self.plc.publish(plc_result(result))
        if self.store is not None:
            await asyncio.to_thread(self.store.add, result)
            code = self.store.fault_code
            if code:
                self.cycle.set_fault(code, "results store: writes failing, results held in memory")
            else:
                self.cycle.clear_fault(FaultCode.STORE_WRITE_FAILED, "cleared: results store writes again")

    def truth_judgement(self, result: PartResult) -> dict | None:
        """The verdict object of the simulated part's true box (no uncertainty, plain
        comparison); None off the simulated line."""
        box = truth_box(result.truth)
        recipe = self.recipes.by_index(result.trigger.recipe_index)
        if box is None or recipe is None:
            return None
        exact = JudgeOptions(guard_band=False, mm3_per_g=self.recipes.options.mm3_per_g,
                             mm3_per_ml=self.recipes.options.mm3_per_ml)
        return judge_measurement({"box": dict(box)}, recipe, exact).to_json()

    def truth_verdict(self, result: PartResult) -> str | None:
        """"pass"/"fail"/... of the true box, for the accuracy summary."""
        judgement = self.truth_judgement(result)
        return judgement.get("result") if judgement else None

    def _result_seen(self, result: PartResult) -> None:
        self.results_seen += 1
        if self.on_part is not None:
            self.on_part(result, self.truth_verdict(result))
        if self.parts is not None and self.results_seen >= self.parts:
            self._done.set()

    # ------------------------------------------------------------------ simulated line
    async def _feed(self) -> None:
        """Parts arrive on the simulated conveyor; the simulated PLC triggers each."""
        if self._plc_sim:
            client = self.cfg["sim"]["plc_client"]
            self.plc_client = SimulatedPlc("127.0.0.1" if self.plc.config.host == "0.0.0.0"
                                           else self.plc.config.host, self.plc.port,
                                           unit_id=self.plc.config.unit_id or 1,
                                           word_order=self.plc.config.word_order,
                                           poll_s=client["poll_ms"] / 1000.0)
            await self.plc_client.start()
        sent = 0
        async for part in self.conveyor.arrivals():
            if self.parts is not None and sent >= self.parts:
                break
            if self.cfg["cycle"]["trigger_source"] == "photo_eye":
                self.conveyor.ensure_prepared(part)
                self._photo_eye_parts.append(part)
                blocked = max(4 * self.cfg["trigger_board"]["debounce_us"] / 1e6, 0.02)
                try:
                    await self.acquisition.board.sim_photo_eye(blocked)
                except Exception as err:  # noqa: BLE001 - the part then gets no trigger
                    self._photo_eye_parts.remove(part)
                    log.error("simulated photo-eye: %s", err)
            elif self.plc_client is not None:
                recipe = self.recipes.recipes.get(part.sku)
                self.plc_client.request_trigger(part.part_id, recipe.index if recipe else 0)
            sent += 1


def _report_crash(task: asyncio.Task) -> None:
    if not task.cancelled() and task.exception() is not None:
        err = task.exception()
        log.error("%s stopped: %s: %s", task.get_name(), type(err).__name__, err)
