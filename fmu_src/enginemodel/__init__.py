"""Engine and cylinder-lubricator models of the twin (pure Python, no FMI).

The FMU slaves ``engine_fmu.Engine`` and ``lubricator_fmu.Lubricator`` wrap
:class:`EngineSimulator` and :class:`LubricatorSimulator`; their variables are
listed once in :mod:`enginemodel.interface`.

Modules: ``parameters`` / ``lubricator_parameters`` (frozen dataclasses from
TOML), ``speed`` (propeller law, exact lag), ``cylinder_pressure`` (single-zone
polytropic + Wiebe cycle), ``operating_point`` (scavenge pressure, liner
temperatures, shaft power), ``engine`` and ``lubricator`` (the simulators),
``interface`` (the variable lists).
"""
from enginemodel.cylinder_pressure import CylinderPressureModel
from enginemodel.engine import EngineOutputs, EngineSimulator
from enginemodel.interface import (ENGINE_INPUTS, ENGINE_OUTPUTS, ENGINE_PARAMETERS, LUBRICATOR_INPUTS,
                                   LUBRICATOR_OUTPUTS, LUBRICATOR_PARAMETERS)
from enginemodel.lubricator import LubricatorOutputs, LubricatorSimulator, cycles_per_injection, feed_rate
from enginemodel.lubricator_parameters import LubricatorParams, load_lubricator_params
from enginemodel.parameters import EngineParams, load_engine_params

__all__ = [
    "CylinderPressureModel", "EngineOutputs", "EngineSimulator", "EngineParams", "load_engine_params",
    "LubricatorOutputs", "LubricatorSimulator", "LubricatorParams", "load_lubricator_params",
    "cycles_per_injection", "feed_rate",
    "ENGINE_INPUTS", "ENGINE_OUTPUTS", "ENGINE_PARAMETERS",
    "LUBRICATOR_INPUTS", "LUBRICATOR_OUTPUTS", "LUBRICATOR_PARAMETERS",
]
