"""The station built from one config: its devices, its acquisition and its :class:`Line`.

:func:`load_config` validates an appliance or sim config with the recipes and the
calibration it names; :func:`build_line` turns it into a :class:`~.line.Line`, with
simulated devices (:mod:`packscan.sim.line`) when ``appliance.simulated`` and real ones
otherwise. :func:`open_acquisition` opens the trigger board, projector and cameras the
same way for anything else that drives them (live calibration).
"""
from __future__ import annotations

from typing import Callable

from ..calibrate import read_calibration, station_devices
from ..capture.patterns import Pattern, named_sequence
from ..config.appliance import load_appliance
from ..config.recipes import load_recipes
from ..config.schema import ConfigError
from ..devices.factory import open_camera as device_camera
from ..devices.projector import DLPC350Projector
from ..errors import PackscanError
from ..store import ResultStore
from .acquisition import Acquisition
from .board import board_port
from .cycle import PartResult
from .line import Line
from .recording import Recorder


def load_config(path: str) -> dict:
    """The appliance/sim config, validated (:func:`load_appliance`), with the recipes
    file it names validated too, so that a bad recipe also refuses a start or a reload."""
    cfg = load_appliance(path)
    cfg["_recipes"] = load_recipes(cfg["recipes"]["file"])
    if not cfg["appliance"]["simulated"] or cfg["calibration"]["file"]:
        station_calibration(cfg, path)  # a bad calibration refuses a start or a reload
    return cfg


def station_calibration(cfg: dict, where: str = "config"):
    """(projector, cameras) of the ``[calibration]`` file (``packscan-calibration/1`` or a
    calibrated capture.json), cameras in the config's order; :class:`ConfigError` naming
    ``calibration.file`` when it cannot be used."""
    file = cfg["calibration"]["file"]
    try:
        projector, cameras = station_devices(read_calibration(file), cfg["cameras"], file)
    except PackscanError as err:
        raise ConfigError([f"{where}: calibration.file: {err}"]) from None
    if cfg["appliance"]["simulated"] and list(projector.size) != list(cfg["sim"]["rig"]["projector_size"]):
        raise ConfigError([f"{where}: calibration.file: {file}: projector size {list(projector.size)} "
                           f"differs from sim.rig.projector_size {cfg['sim']['rig']['projector_size']}"])
    return projector, cameras


def projector_size(cfg: dict) -> tuple[int, int]:
    """The projector's image size, px: the simulated rig's, or the real DMD's."""
    size = cfg["sim"]["rig"]["projector_size"] if cfg["appliance"]["simulated"] else cfg["projector"]["dmd_size"]
    return int(size[0]), int(size[1])


def simulated_devices(cfg: dict, patterns: list[Pattern]):
    """The simulated line's projector, cameras and world (:class:`~packscan.sim.line.SimDevices`)."""
    from ..sim.line import SimDevices  # the renderer: loaded only where the line is simulated

    return SimDevices(cfg, patterns)


def open_acquisition(cfg: dict, patterns: list[Pattern], calibration, *, sim=None,
                     after_frames=None) -> Acquisition:
    """The acquisition of the config's trigger board, projector and cameras programmed
    with ``patterns``: ``sim`` (:func:`simulated_devices`) on the simulated line, the
    real drivers otherwise. ``calibration``: ``(projector, cameras)`` the captures carry."""
    board = board_port(cfg)
    if sim is not None:
        return Acquisition(board, sim.projector, sim.cameras, patterns, calibration, cfg=cfg,
                           on_frame_event=sim.on_frame_event, prepare=sim.prepare,
                           after_frames=after_frames, resources=sim)
    projector = DLPC350Projector.from_config(cfg["projector"])
    cameras = [open_camera(entry) for entry in cfg["cameras"]]
    return Acquisition(board, projector, cameras, patterns, calibration, cfg=cfg)


def build_line(cfg: dict, *, plc_sim: bool = True, parts: int | None = None,
               on_part: Callable[[PartResult, str | None], None] | None = None) -> Line:
    """The line of a loaded config (:func:`load_config`): simulated devices when
    ``appliance.simulated``, real ones otherwise."""
    storage = cfg["storage"]
    store = Recorder(ResultStore(storage["data_dir"], storage["capture_quota_mb"]),
                     storage["keep_captures"])
    if cfg["appliance"]["simulated"]:
        from ..sim.line import SimConveyor

        patterns = named_sequence(cfg["sequence"]["name"], projector_size(cfg))
        sim = simulated_devices(cfg, patterns)
        conveyor = SimConveyor(cfg, sim.world)
        calibration = (station_calibration(cfg) if cfg["calibration"]["file"]
                       else sim.calibration())  # the file, else the rig's true calibration
        acquisition = open_acquisition(cfg, patterns, calibration, sim=sim,
                                       after_frames=conveyor.prepare_after)
        return Line(cfg, acquisition, plc_sim=plc_sim, parts=parts, on_part=on_part,
                    conveyor=conveyor, store=store)
    calibration = station_calibration(cfg)
    patterns = named_sequence(cfg["sequence"]["name"], calibration[0].size)
    acquisition = open_acquisition(cfg, patterns, calibration)
    return Line(cfg, acquisition, plc_sim=False, parts=parts, on_part=on_part, store=store)


def open_camera(entry: dict):
    """A real camera driver from one ``[[cameras]]`` table (:func:`packscan.devices.factory.open_camera`)."""
    if entry["kind"] == "sim":
        raise PackscanError(f"cameras: {entry['name']}: kind 'sim' needs appliance.simulated = true")
    return device_camera(entry)
