"""THE schema of the appliance config (config/appliance.toml) and of the simulated line
(config/sim.toml): one tree, composed from the sections each part of the daemon exports
(rig and conveyor from the simulator, projector and cameras from the device drivers,
PLC from the Modbus server, calibration and self-check from the calibration module,
fault injection from :mod:`packscan.inject`) plus the daemon's own: appliance identity
and simulation switch, trigger board link, pattern sequence, cycle timeouts,
measurement pool, storage and logging. :func:`cross_check` adds what no single key
can show (timing that does not fit, simulated and real devices mixed, camera names).

:func:`load_appliance` reads and validates a file and raises
:class:`~packscan.config.schema.ConfigError` listing every problem, one line each,
``FILE: dotted.key: what (allowed: ...)``. Unknown keys are errors; every number has
an allowed range. Relative paths in the file are taken relative to the file's folder
and returned absolute.
"""
from __future__ import annotations

import math
from pathlib import Path

from ..capture.patterns import SEQUENCES
from .schema import ConfigError, Key, Section, parse_toml, validate

# ------------------------------------------------------------------ the daemon's own
APPLIANCE_SCHEMA = Section({
    "name": Key("str", "packscan", "name of this station in logs and results"),
    "simulated": Key("bool", False, "true: the whole line is simulated (STATUS bit 6 "
                     "SIMULATED is set); false: real devices"),
}, doc="station identity and the simulation switch", optional=True)

TRIGGER_BOARD_SCHEMA = Section({
    "kind": Key("str", "serial", "serial: a real board on port; posix: the firmware's "
                "host build started on a pty; qemu: the firmware ELF in qemu-system-arm",
                choices=("serial", "posix", "qemu")),
    "port": Key("str", "/dev/packscan-trigger", "serial device (kind = serial)"),
    "baud": Key("int", 115200, "serial speed, bit/s", lo=9600, hi=4000000),
    "program": Key("str", "", "posix build to start (kind = posix); relative to this file"),
    "elf": Key("str", "", "firmware ELF to boot (kind = qemu); relative to this file"),
    "reply_timeout_ms": Key("int", 500, "wait for a reply to a command", lo=10, hi=10000),
    "start_timeout_ms": Key("int", 5000, "wait for the board to answer HELLO after start",
                            lo=100, hi=60000),
    "debounce_us": Key("int", 2000, "photo-eye debounce, microseconds", lo=0, hi=1000000),
    "require_feedback": Key("bool", False, "fault a frame whose projector trigger-out "
                            "feedback is missing (wire it on a real station)"),
}, doc="the trigger board (firmware) link", optional=True)

SEQUENCE_SCHEMA = Section({
    "name": Key("str", "hierarchical", "the projected pattern sequence (packscan.capture.patterns): "
                "hierarchical (4-step phase at three periods + white + black), gray (phase + "
                "complementary Gray code + flats) or heterodyne (three close periods + flats)",
                choices=tuple(SEQUENCES)),
    "strobe_us": Key("int", 100, "projector advance pulse width, microseconds",
                     lo=10, hi=100000),
    "pre_delay_us": Key("int", 500, "projector advance to exposure start, microseconds",
                        lo=0, hi=100000),
    "post_delay_us": Key("int", 200, "exposure end to next advance, microseconds",
                         lo=0, hi=100000),
}, doc="the projected pattern sequence and the trigger board's timing around each "
   "exposure (exposure and period are the projector's)", optional=True)

CYCLE_SCHEMA = Section({
    "trigger_source": Key("str", "plc", "what starts an inspection: plc (TRIGGER bit of "
                          "the control block), photo_eye (the board's photo-eye input; "
                          "results carry PART_ID 0)", choices=("plc", "photo_eye")),
    "sequence_timeout_ms": Key("int", 2000, "trigger to SEQUENCE_DONE of the board, "
                               "beyond the sequence's own duration", lo=10, hi=60000),
    "measure_timeout_ms": Key("int", 10000, "frames complete to measurement done",
                              lo=100, hi=600000),
    "measure_workers": Key("int", 2, "measurement processes/threads", lo=1, hi=16),
    "measure_pool": Key("str", "process", "process (parallel, own GIL each) or thread",
                        choices=("process", "thread")),
    "max_in_flight": Key("int", 3, "parts acquired but not yet presented; READY stays "
                         "clear while this many are in flight", lo=1, hi=16),
    "fault_clear_parts": Key("int", 1, "good acquisitions in a row that clear a device "
                             "FAULT by themselves", lo=1, hi=100),
}, doc="the inspection cycle", optional=True)

MEASURE_OPTIONS_SCHEMA = Section({
    "options": Key("any", {}, "measurement options by name (packscan.measure.MeasureOptions: "
                   "each one's meaning and default are documented there); names and types "
                   "are checked, numbers must be finite and >= 0"),
}, doc="measurement options", optional=True)

RECIPES_REF_SCHEMA = Section({
    "file": Key("str", "recipes.toml", "recipes file (one entry per SKU); relative to this file"),
}, doc="the recipes", optional=True)

STORAGE_SCHEMA = Section({
    "data_dir": Key("str", "/var/lib/packscan", "results database and kept captures; "
                    "relative to this file"),
    "keep_captures": Key("str", "rejects", "captures kept: none, rejects (fail, "
                         "indeterminate, no measurement) or all",
                         choices=("none", "rejects", "all")),
    "capture_quota_mb": Key("int", 2048, "disk budget for kept captures (oldest pruned "
                            "first), MB", lo=0, hi=10_000_000),
}, doc="results store", optional=True)

LOGGING_SCHEMA = Section({
    "level": Key("str", "info", "least severe level logged",
                 choices=("debug", "info", "warning", "error")),
    "format": Key("str", "auto", "journal (<priority> prefixes for journald), plain "
                  "(time stamps, for a terminal) or auto (journal under systemd)",
                  choices=("auto", "journal", "plain")),
    "per_part": Key("bool", True, "one log line per inspected part"),
}, doc="logging to stdout", optional=True)

PLC_CLIENT_SCHEMA = Section({
    "enabled": Key("bool", True, "run the built-in simulated PLC client (the contract's "
                   "handshake over Modbus TCP); `packscan run --no-plc-sim` turns it off"),
    "poll_ms": Key("int", 10, "client poll interval, ms", lo=1, hi=1000),
}, doc="the built-in simulated PLC client", optional=True)

#: the sections of [sim] that are ours; the rig and conveyor come from the simulator.
SIM_OWN_KEYS = {"plc_client": PLC_CLIENT_SCHEMA,
                "seed": Key("int", 0, "random seed of the simulated line", lo=0, hi=2**31 - 1)}


def appliance_schema() -> Section:
    """The whole schema, composed with the sections the device, PLC and simulator
    modules export (imported here so each keeps its own keys and ranges)."""
    from ..calibrate import CALIBRATION_SCHEMA, VERIFY_SCHEMA
    from ..devices import CAMERA_SCHEMA, PROJECTOR_SCHEMA
    from ..inject.plan import FAULTS_SCHEMA
    from ..plc import PLC_SCHEMA
    from ..sim import CONVEYOR_SCHEMA, RIG_SCHEMA
    from ..web.settings import WEB_SCHEMA

    sim = Section({"rig": RIG_SCHEMA, "conveyor": CONVEYOR_SCHEMA, **SIM_OWN_KEYS},
                  doc="the simulated line (with appliance.simulated = true)", optional=True)
    return Section({
        "appliance": APPLIANCE_SCHEMA,
        "trigger_board": TRIGGER_BOARD_SCHEMA,
        "projector": PROJECTOR_SCHEMA,
        "cameras": CAMERA_SCHEMA,
        "sequence": SEQUENCE_SCHEMA,
        "cycle": CYCLE_SCHEMA,
        "measure": MEASURE_OPTIONS_SCHEMA,
        "recipes": RECIPES_REF_SCHEMA,
        "calibration": CALIBRATION_SCHEMA,
        "verify": VERIFY_SCHEMA,
        "plc": PLC_SCHEMA,
        "storage": STORAGE_SCHEMA,
        "logging": LOGGING_SCHEMA,
        "sim": sim,
        "faults": FAULTS_SCHEMA,
        "web": WEB_SCHEMA,
    })


#: (section, key) of every path, resolved against the config file's folder
PATH_KEYS = (("trigger_board", "program"), ("trigger_board", "elf"), ("recipes", "file"),
             ("calibration", "file"), ("storage", "data_dir"), ("verify", "record_file"),
             ("web", "tls_cert"), ("web", "tls_key"))


def cross_check(cfg: dict) -> list[str]:
    """Problems no single key can show (each ``dotted.key: what``)."""
    err: list[str] = []
    seq, board, projector = cfg["sequence"], cfg["trigger_board"], cfg["projector"]
    busy = seq["pre_delay_us"] + projector["exposure_us"] + seq["post_delay_us"]
    if projector["period_us"] < busy:
        err.append(f"projector.period_us: {projector['period_us']} is shorter than "
                   f"sequence.pre_delay_us + projector.exposure_us + sequence.post_delay_us "
                   f"= {busy} (allowed: >= {busy})")
    if board["kind"] == "posix" and not board["program"]:
        err.append("trigger_board.program: missing (required with kind = 'posix')")
    if board["kind"] == "qemu" and not board["elf"]:
        err.append("trigger_board.elf: missing (required with kind = 'qemu')")
    simulated = cfg["appliance"]["simulated"]
    cameras = cfg["cameras"]
    if simulated:
        if not {"rig", "conveyor"} <= set(cfg["sim"]):  # [sim] absent: no SKUs, no defaults
            return err + ["sim: missing section (required with appliance.simulated = true: "
                          "[sim.rig] and [sim.conveyor] with its skus)"]
        if projector["kind"] != "sim":
            err.append(f"projector.kind: {projector['kind']!r} with appliance.simulated = true "
                       f"(allowed: 'sim')")
        rig = cfg["sim"]["rig"]
        if len(cameras) != rig["cameras"]:
            err.append(f"cameras: {len(cameras)} [[cameras]] tables for sim.rig.cameras = "
                       f"{rig['cameras']} (allowed: {rig['cameras']})")
        for i, cam in enumerate(cameras):
            if cam["kind"] != "sim":
                err.append(f"cameras[{i}].kind: {cam['kind']!r} with appliance.simulated = true "
                           f"(allowed: 'sim')")
            if list(cam["size"]) != list(rig["camera_size"]):
                err.append(f"cameras[{i}].size: {cam['size']} differs from sim.rig.camera_size "
                           f"(allowed: {rig['camera_size']})")
    else:
        if not cfg["calibration"]["file"]:
            err.append("calibration.file: missing (required when appliance.simulated = false)")
        if projector["kind"] == "sim":
            err.append("projector.kind: 'sim' needs appliance.simulated = true (allowed: 'dlpc350')")
        if not cameras:
            err.append("cameras: no [[cameras]] table (allowed: 1..2 cameras)")
        for i, cam in enumerate(cameras):
            if cam["kind"] == "sim":
                err.append(f"cameras[{i}].kind: 'sim' needs appliance.simulated = true "
                           f"(allowed: 'oak', 'replay')")
    names = [cam["name"] for cam in cameras]
    for i, name in enumerate(names):
        if name in names[:i]:
            err.append(f"cameras[{i}].name: {name!r} is used twice (allowed: unique names)")
    for i, cam in enumerate(cameras):
        if cam["exposure_us"] > projector["exposure_us"]:
            err.append(f"cameras[{i}].exposure_us: {cam['exposure_us']} is longer than "
                       f"projector.exposure_us (allowed: 20..{projector['exposure_us']})")
    if cfg["verify"]["required"] and len(cfg["verify"]["reference_mm"]) != 3:
        err.append("verify.reference_mm: missing (required with verify.required = true: "
                   "[length, width, height] mm of the reference box)")
    err += _plc_problems(cfg["plc"])
    err += _web_problems(cfg)
    err += _measure_option_problems(cfg["measure"]["options"])
    return err


def _plc_problems(table: dict) -> list[str]:
    from ..plc.config import PlcConfig

    try:
        PlcConfig.from_table(table, "")
    except ConfigError as problems:
        return [e.removeprefix(": ") for e in problems.errors]
    return []


def _web_problems(cfg: dict) -> list[str]:
    from ..web.settings import WebSettings

    try:
        WebSettings.from_config({**cfg, "_file": ""})
    except ConfigError as problems:
        return [e.removeprefix(": ") for e in problems.errors]
    return []


def _measure_option_problems(options: object) -> list[str]:
    """Names and types of ``measure.options`` against the measurement's own options
    (their meanings and sensible values are documented there)."""
    from dataclasses import fields

    from ..measure.options import MeasureOptions

    if not isinstance(options, dict):
        return [f"measure.options: must be a table of option = value (allowed: "
                f"{', '.join(f.name for f in fields(MeasureOptions))})"]
    known = {f.name: f.default for f in fields(MeasureOptions)}
    err = []
    for name, value in options.items():
        if name not in known:
            err.append(f"measure.options.{name}: unknown option (allowed: {', '.join(known)})")
        elif type(value) is not type(known[name]) and not (
                isinstance(known[name], float) and type(value) is int):
            err.append(f"measure.options.{name}: {value!r} is not a {type(known[name]).__name__} "
                       f"(default {known[name]!r})")
        elif isinstance(value, (int, float)) and not isinstance(value, bool) and (
                not math.isfinite(value) or value < 0):
            err.append(f"measure.options.{name}: {value!r} is out of range (allowed: finite, "
                       f">= 0; default {known[name]!r})")
    return err


def _resolve_paths(cfg: dict, base: Path) -> None:
    for section, key in PATH_KEYS:
        value = cfg[section][key]
        if value:
            cfg[section][key] = str((base / value).resolve()) if not Path(value).is_absolute() \
                else value


def validate_appliance(doc: dict, file: str, base: Path | None = None) -> tuple[dict, list[str]]:
    """Validate a parsed document; returns (config with defaults, every problem)."""
    cfg, errors = validate(doc, appliance_schema(), file)
    if not errors:
        errors = [f"{file}: {e}" for e in cross_check(cfg)]
    if not errors and base is not None:
        _resolve_paths(cfg, base)
    return cfg, errors


def load_appliance(path: str | Path) -> dict:
    """Read, validate and complete an appliance or sim config file.

    Raises :class:`ConfigError` with every problem (one line each). The returned dict
    has every default filled in, paths made absolute, and ``_file`` set to the file."""
    path = Path(path)
    doc = parse_toml(path)
    cfg, errors = validate_appliance(doc, str(path), path.resolve().parent)
    if errors:
        raise ConfigError(errors)
    cfg["_file"] = str(path.resolve())
    return cfg
