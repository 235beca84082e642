"""Live calibration through the station's own devices (``packscan calibrate --live``).

The trigger board, projector and cameras of an appliance or sim config are opened as
the daemon opens them (:func:`packscan.station.build.open_acquisition`), but programmed
with the calibration pose sequence (:func:`~packscan.calibrate.calibration_sequence`:
both projector axes + white + black) instead of the part sequence. Each target pose is
one acquisition, then one of the empty belt; :func:`~packscan.calibrate.calibrate_captures`
turns them into the calibration. The daemon must not be running (it holds the same
devices).

Who puts the target where is the caller's ``place(i, count)``: on the simulated line
the simulator (:func:`packscan.sim.staging.target_placer`), on a real station the
technician, prompted on the terminal (:func:`prompt_technician`).
"""
from __future__ import annotations

import asyncio
import logging
import time
from dataclasses import replace
from typing import Awaitable, Callable

from ..capture import Camera, Capture, Projector
from .config import settings_from_config
from .pipeline import CalibrationRun, calibrate_captures
from .target import target_from_config

log = logging.getLogger("packscan.calibrate.live")

#: ``place(index, count)``: pose ``index`` of ``count`` is in place (``index == count``:
#: the belt is empty); returns the trigger context of that acquisition (or None)
Place = Callable[[int, int], Awaitable[object]]
#: ``place_for(target, pose_count)``: the :data:`Place` of a run
PlaceFor = Callable[[object, int], Place]


async def prompt_technician(index: int, count: int) -> None:
    """Ask on the terminal for pose ``index`` of ``count`` (``index == count``: the
    empty belt) and wait for Enter."""
    what = (f"place the calibration target at pose {index + 1} of {count} (vary height, "
            f"tilt and place; all of it in view)" if index < count else
            "take the target away: the belt must be empty")
    await asyncio.to_thread(input, f"packscan calibrate: {what}, then press Enter ")


def uncalibrated_devices(projector_size, camera_entries: list[dict]) -> tuple[Projector, list[Camera]]:
    """The devices as an uncalibrated capture describes them: sizes and names only
    (``camera_entries``: the config's ``[[cameras]]`` tables)."""
    cams = [Camera(size=tuple(c["size"]), name=c["name"]) for c in camera_entries]
    return Projector(size=tuple(projector_size)), cams


async def live_captures(acquisition, place: Place, pose_count: int
                        ) -> tuple[list[Capture], Capture]:
    """``(pose captures, belt capture)``: ``pose_count`` target poses, then the empty
    belt, through ``acquisition`` (a :class:`~packscan.station.acquisition.Acquisition`
    programmed with the calibration sequence: ``start()``, ``capture(index, context)``,
    ``stop()``)."""
    captures = []
    await acquisition.start()
    try:
        for i in range(pose_count + 1):
            context = await place(i, pose_count)
            start = time.monotonic()
            captures.append(replace(await acquisition.capture(i, context), calibrated=False))
            log.info("calibrate: %s acquired (%.1f s)", f"pose {i + 1}" if i < pose_count
                     else "empty belt", time.monotonic() - start)
    finally:
        await acquisition.stop()
    return captures[:-1], captures[-1]


def calibrate_live(section: dict, acquisition, place_for: PlaceFor, pose_count: int | None = None,
                   now=None) -> CalibrationRun:
    """The whole live calibration: captures through ``acquisition`` (see
    :func:`live_captures`; ``place_for(target, count)`` gives who places the target),
    then :func:`~packscan.calibrate.calibrate_captures` with the ``[calibration]`` table
    ``section``'s target and settings (``pose_count`` default: ``min_poses``). Returns
    the :class:`~packscan.calibrate.CalibrationRun` (write it with
    :func:`~packscan.calibrate.write_calibration`)."""
    target = target_from_config(section["target"])
    settings = settings_from_config(section)
    count = pose_count or settings.min_poses
    poses, belt = asyncio.run(live_captures(acquisition, place_for(target, count), count))
    names = [f"pose{i:02d}" for i in range(len(poses))]
    return calibrate_captures(poses, belt, target, settings, names, "belt", now=now)
