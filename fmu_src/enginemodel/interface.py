"""The interface of the Engine and Lubricator models, listed once.

The FMU slaves (``engine_fmu.py``, ``lubricator_fmu.py``) and their
modelDescription are built from these tuples; nothing else lists the variables.

- ``*_OUTPUTS``: ``(name, unit, description)``, in the order of the outputs
  dataclass (``EngineOutputs.as_dict()`` / ``LubricatorOutputs.as_dict()``).
- ``*_INPUTS``: ``(name, unit, description, start, min, max)``.
- ``*_PARAMETERS``: ``(name, unit, description, start, min, max)``; the Python
  type of ``start`` gives the FMI type (bool -> Boolean, int -> Integer,
  float -> Real, str -> String); ``min``/``max`` None = unbounded.  Names are
  the SI fields of the parameter dataclasses; list parameters appear as
  ``name[k]`` (k 1-based).  ``EngineParams().replace({name: value})`` and
  ``LubricatorParams().replace(...)`` take exactly these names and values.

- ``*_OUTPUT_TYPES``: the FMI type of the outputs that are not Real (counters:
  Integer); the values stay floats in the outputs dataclasses, whole numbers.

Units are ASCII ("m/s2", "m3/s"); "-" is dimensionless. Each description ends
with its unit in brackets.  The FMUs write "-" as "1", "g/kWh" as "g/(kW.h)"
and "%" as a fraction "1" shown in % (:data:`fmi_support.units.MODEL_UNITS`).
"""
from __future__ import annotations

from enginemodel._fields import Field, flat_items
from enginemodel.lubricator_parameters import LUBRICATOR_FIELDS
from enginemodel.parameters import ENGINE_FIELDS, LOAD_MAX

__all__ = ["ENGINE_OUTPUTS", "ENGINE_INPUTS", "ENGINE_PARAMETERS", "ENGINE_OUTPUT_TYPES",
           "LUBRICATOR_OUTPUTS", "LUBRICATOR_INPUTS", "LUBRICATOR_PARAMETERS", "LUBRICATOR_OUTPUT_TYPES"]

ENGINE_OUTPUTS: tuple[tuple[str, str, str], ...] = (
    ("crank_angle", "rad", "Crank angle, continuous (not wrapped), 0 = TDC, decreasing astern [rad]"),
    ("crank_speed", "rad/s", "Crank speed d(theta)/dt, negative astern [rad/s]"),
    ("piston_position", "m", "Piston position below TDC [m]"),
    ("piston_velocity", "m/s", "Piston velocity, positive toward BDC [m/s]"),
    ("piston_acceleration", "m/s2", "Piston acceleration, positive toward BDC [m/s2]"),
    ("p_cyl", "Pa", "Cylinder gas pressure above the top ring, absolute [Pa]"),
    ("p_scav", "Pa", "Scavenge-air pressure below the ring pack, absolute [Pa]"),
    ("T_liner_top", "K", "Liner temperature at the top of the stroke [K]"),
    ("T_liner_bottom", "K", "Liner temperature at the bottom of the stroke [K]"),
    ("shaft_power", "W", "Shaft power of one cylinder [W]"),
    ("cycle", "-", "Completed revolutions (TDC passages in the running direction) [-]"),
    ("load_actual", "-", "Operating load (|N|/N_MCR)^3 of the lagged speed [-]"),
)

ENGINE_OUTPUT_TYPES: dict[str, str] = {"cycle": "Integer"}

ENGINE_INPUTS: tuple[tuple, ...] = (
    ("load", "-", "Engine load, fraction of MCR power; speed follows N = N_MCR load^(1/3) [-]",
     {f.name: f for f in ENGINE_FIELDS}["initial_load"].default, 0.0, LOAD_MAX),
)

LUBRICATOR_OUTPUTS: tuple[tuple[str, str, str], ...] = (
    ("q_inj", "m3/s", "Injected oil flow, mean over the step (volume delivered / step) [m3/s]"),
    ("V_injected", "m3", "Cumulative injected oil volume [m3]"),
    ("injections", "-", "Injections started so far [-]"),
    ("feed_rate", "g/kWh", "Feed rate in force [g/kWh]"),
    ("cycles_per_injection", "-", "Cycles between injections at the current load [-]"),
    ("V_pending", "m3", "Oil owed by the feed rate but not yet injected [m3]"),
    ("E_shaft", "J", "Cumulative shaft energy of the cylinder [J]"),
)

LUBRICATOR_OUTPUT_TYPES: dict[str, str] = {"injections": "Integer", "cycles_per_injection": "Integer"}

LUBRICATOR_INPUTS: tuple[tuple, ...] = (
    ("crank_angle", "rad", "Crank angle, continuous, 0 = TDC [rad]", 0.0, None, None),
    ("shaft_power", "W", "Shaft power of the cylinder [W]", 0.0, 0.0, None),
    ("load", "-", "Engine load, fraction of MCR (selects cycles per injection) [-]", 0.0, 0.0, LOAD_MAX),
)


def _parameters(fields: tuple[Field, ...]) -> tuple[tuple, ...]:
    rows = []
    values = {f.name: f.default for f in fields}
    for flat, f, start in flat_items(fields, values):
        description = f.description
        if flat != f.name:  # list element name[k]
            text, _, unit = description.rpartition(" [")
            description = f"{text}, row {flat[len(f.name) + 1:-1]} [{unit}"
        bounded = f.kind not in ("bool", "str")
        rows.append((flat, f.unit, description, start,
                     f.minimum if bounded else None, f.maximum if bounded else None))
    return tuple(rows)


ENGINE_PARAMETERS: tuple[tuple, ...] = _parameters(ENGINE_FIELDS)
LUBRICATOR_PARAMETERS: tuple[tuple, ...] = _parameters(LUBRICATOR_FIELDS)
