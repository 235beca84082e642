"""The simulated line from config: conveyor, simulated projector and cameras, the world.

What is simulated here is only what a real station gets from physics: parts moving on
a belt (:class:`~packscan.sim.Conveyor`), the projector's controller behind its serial
bridge (:class:`~packscan.devices.sim_projector.SimDLPC350` on a pty, driven by the
same DLPC350 driver as a real one), cameras that expose when the trigger board pulses
(:class:`~packscan.devices.sim_camera.SimCamera`), and the light that reaches them
(:class:`~packscan.sim.world.SimWorld`, in its own process). The trigger board is the
firmware's posix build or the ELF in QEMU; the PLC is the real Modbus server.

Simplification, stated: a part is rendered where it is when it is centred under the
station (the belt's motion during the ~0.15 s sequence is not simulated), and its
truth is taken at that same place.
"""
from __future__ import annotations

import asyncio
import logging
import time
from dataclasses import dataclass

from ..devices import dlpc350
from ..devices.projector import DLPC350Projector
from ..devices.sim_camera import SimCamera, fan_out
from ..devices.sim_projector import SimDLPC350, SimProjectorBridge, flash_from_plan
from . import conveyor_from_config, rig_from_config
from .world import WORLD_KEEPS, SimWorld

log = logging.getLogger("packscan.sim.line")

#: parts remembered behind the newest one, so that a PLC triggering late (its requests
#: queued while the line is saturated) still finds the part it meant
KEEP_PARTS = 256


@dataclass
class SimPart:
    """What the simulated line knows of the part a trigger caught."""

    conveyor_id: int
    part_id: int       # the PART_ID the simulated PLC writes: conveyor id + 1
    sku: str
    truth: dict
    key: int           # the world's key of the prepared rendering


class SimConveyor:
    """The conveyor on the wall clock: parts reach the station at the times the model
    says, counted from :meth:`start`."""

    def __init__(self, cfg: dict, world: SimWorld):
        self.model = conveyor_from_config(cfg["sim"]["conveyor"])
        self.world = world
        self.seed = cfg["sim"]["seed"]
        self.t0: float | None = None
        self._parts: dict[int, SimPart] = {}
        self._prepared: dict[int, None] = {}  # insertion-ordered, as the world's cache

    def start(self) -> None:
        self.t0 = time.monotonic() + 1.0  # the first part reaches the station after 1 s
        self.ensure_prepared(self.part(0))

    def now(self) -> float:
        return time.monotonic() - self.t0

    def part(self, conveyor_id: int) -> SimPart:
        """The simulated part ``conveyor_id`` (its truth where it is rendered)."""
        part = self._parts.get(conveyor_id)
        if part is None:
            t = self.model.station_time(conveyor_id)
            p = self.model.part(conveyor_id)
            truth = self.model.truth(conveyor_id, t)
            part = SimPart(conveyor_id, (conveyor_id + 1) & 0xFFFF, p.sku,
                           {"objects": [truth], "sku": p.sku, "part_id": conveyor_id}, conveyor_id)
            self._parts[conveyor_id] = part
            for old in [k for k in self._parts if k < conveyor_id - KEEP_PARTS]:
                del self._parts[old]
        return part

    def ensure_prepared(self, part: SimPart) -> None:
        """Have the world cast the part's geometry (once)."""
        if part.key not in self._prepared:
            scene = self.model.scene_at(self.model.station_time(part.conveyor_id))
            self.world.prepare(part.key, scene, self.seed * 100003 + part.conveyor_id)
            self._prepared[part.key] = None
            while len(self._prepared) > WORLD_KEEPS:  # the world forgets the oldest too
                self._prepared.pop(next(iter(self._prepared)))

    def prepare_after(self, trigger) -> None:
        """After a part's frames are in, the world casts the next part meanwhile."""
        if trigger.context is not None:
            self.ensure_prepared(self.part(trigger.context.conveyor_id + 1))

    async def arrivals(self):
        """Each part when it is centred under the station (an async iterator)."""
        cid = 0
        while True:
            delay = self.model.station_time(cid) - self.model.station_time(0) - self.now()
            if delay > 0:
                await asyncio.sleep(delay)
            yield self.part(cid)
            cid += 1

    def at_station(self, part_id: int) -> SimPart:
        """The part a trigger with ``part_id`` caught: the simulated PLC's PART_ID is
        the conveyor id + 1; otherwise (a real PLC) the part nearest the station now."""
        part = next((p for p in self._parts.values() if p.part_id == part_id), None)
        if part is None:
            t = self.now() + self.model.station_time(0)
            part = self.part(self.model.nearest_part(t))
        self.ensure_prepared(part)
        return part


class SimDevices:
    """The simulated projector (controller on a pty) and cameras, plus the world."""

    def __init__(self, cfg: dict, patterns):
        proj = cfg["projector"]
        self.rig = rig_from_config(cfg["sim"]["rig"])
        plan = dlpc350.plan_sequence(patterns, proj["exposure_us"], proj["period_us"],
                                     trigger=proj["trigger"], led=proj["led"],
                                     repeat=proj["repeat"], first_image=proj["first_image"])
        self.controller = SimDLPC350(flash_from_plan(plan))
        self.bridge = SimProjectorBridge(self.controller).start()
        self.projector = DLPC350Projector.open(self.bridge.path, proj["baudrate"],
                                               proj["reply_timeout_ms"], proj["validate_timeout_ms"])
        names = [c["name"] for c in cfg["cameras"]] or [c.name for c in self.rig.cameras]
        self.cameras = [SimCamera(names[i] if i < len(names) else cam.name, i, seed=cfg["sim"]["seed"] + i)
                        for i, cam in enumerate(self.rig.cameras)]
        self.world = SimWorld(cfg["sim"]["rig"])
        self.pulse = fan_out(self.controller.trigger, self.cameras)

    def calibration(self):
        """The rig's true calibration, with the camera names of the config."""
        from dataclasses import replace

        cams = [replace(c, name=sim.name) for c, sim in zip(self.rig.cameras, self.cameras)]
        return replace(self.rig.projector, gamma=self.rig.optics.projector_gamma), cams

    def on_frame_event(self, event, host_us: int) -> None:
        self.pulse(host_us)

    def prepare(self, trigger) -> None:
        part = trigger.context
        if part is not None:
            renderer = self.world.renderer(part.key)
            for cam in self.cameras:
                cam.set_renderer(renderer)

    def start(self) -> None:
        self.world.start()

    def close(self) -> None:
        self.projector.close()
        self.bridge.close()
        self.world.close()
