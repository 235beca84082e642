"""Open the configured devices: one call per device kind for the line's wiring.

``open_projector(section, patterns)`` programs the pattern sequence and returns the
driver plus, for ``kind = "sim"``, the simulated controller (whose :meth:`trigger` the
simulated line calls per pulse). ``open_camera(entry, ...)`` builds a camera from one
``[[cameras]]`` entry.
"""
from __future__ import annotations

from typing import Sequence

from ..capture.patterns import Pattern
from . import dlpc350 as d
from .camera import Camera, CameraError
from .projector import DLPC350Projector, ProjectorError
from .sim_projector import SimDLPC350, SimProjectorBridge, flash_from_plan


def plan_from_config(section: dict, patterns: Sequence[Pattern]) -> d.SequencePlan:
    """The projector plan of a validated PROJECTOR_SCHEMA section."""
    return d.plan_sequence(patterns, section["exposure_us"], section["period_us"],
                           trigger=section["trigger"], led=section["led"],
                           repeat=section["repeat"], first_image=section["first_image"])


def open_projector(section: dict, patterns: Sequence[Pattern]
                   ) -> tuple[DLPC350Projector, SimProjectorBridge | None]:
    """Open, program (stop → mode → configure → validate → start) and return
    ``(driver, bridge)``; ``bridge`` is the simulated projector for kind = "sim"
    (``bridge.controller.trigger()`` per pulse; close it after the driver)."""
    try:
        plan = plan_from_config(section, patterns)
    except d.PackscanError as err:
        raise ProjectorError(str(err)) from None
    bridge = None
    if section["kind"] == "sim":
        bridge = SimProjectorBridge(SimDLPC350(flash_from_plan(plan))).start()
        section = {**section, "port": bridge.path}
    projector = DLPC350Projector.from_config(section)
    try:
        projector.program(plan)
    except ProjectorError:
        projector.close()
        if bridge is not None:
            bridge.close()
        raise
    return projector, bridge


def open_camera(entry: dict, camera_index: int = 0, renderer=None, seed: int = 0) -> Camera:
    """A camera from one validated ``[[cameras]]`` entry (not yet opened: the first
    ``configure`` opens it). ``renderer``/``seed`` are for kind = "sim"."""
    kind = entry["kind"]
    if kind == "oak":
        from .oak import OakCamera
        return OakCamera.from_config(entry)
    if kind == "sim":
        from .sim_camera import SimCamera
        return SimCamera(entry["name"], camera_index, renderer, seed=seed,
                         queue_size=max(entry["queue_size"], 4))
    if kind == "replay":
        from .replay_camera import ReplayCamera
        return ReplayCamera.from_config(entry)
    raise CameraError(f"camera {entry['name']}: unknown kind {kind!r}")
