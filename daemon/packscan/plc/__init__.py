"""The appliance's PLC interface ``packscan-plc/1`` (Modbus TCP server) and its tools.

What the rest of the daemon uses (each explained in its module):

* :class:`PlcConfig`, :data:`PLC_SCHEMA` (:mod:`.config`) — the ``[plc]`` config table;
* :class:`PlcServer` (:mod:`.server`) — ``await start()``, ``await stop()``,
  ``set_ready``, ``set_busy``, ``set_fault``, ``set_recipe_ok``, ``set_simulated``,
  ``loop_alive``, ``publish(PlcResult) -> bool``, ``counters``, ``result_waiting_s``,
  ``refused_connections``, ``port``;
* :class:`PlcResult` (:mod:`.handshake`) — one result's register values;
  ``PlcResult.no_measurement(...)`` is the fail-safe VERDICT 4 result;
* :class:`SimulatedPlc` (:mod:`.simclient`) — a PLC doing the contract's handshake;
* :mod:`.registers` — the register map (single source of truth); :mod:`.faults` —
  FAULT_CODE values, causes and what the PLC should do.
"""
from .config import PLC_SCHEMA, PlcConfig
from .faults import ActiveFaults, FaultCode
from .handshake import Counters, Handshake, PlcResult
from .registers import Control, Reason, Status, VerdictCode
from .server import PlcServer
from .simclient import PlcReading, SimulatedPlc

__all__ = ["PLC_SCHEMA", "PlcConfig", "PlcServer", "PlcResult", "SimulatedPlc",
           "PlcReading", "Handshake", "Counters", "FaultCode", "ActiveFaults",
           "Status", "Control", "Reason", "VerdictCode"]
