"""Helpers of the FMU tests: drive an FMU through fmpy's FMU2Slave, and the same inputs directly.

Inputs are a pure function of the integer step index, so every importer and
the direct solver calls see bit-identical values.
"""
from __future__ import annotations

import math
import shutil
import tempfile
from ctypes import byref

from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.logging import addLoggerProxy

OMEGA = 123.0 * 2.0 * math.pi / 60.0   # 4T50ME-X MCR speed [rad/s]
P_SCAV = 2.5e5                          # [Pa]
P_PEAK = 6.0e6                          # combustion pressure rise over p_scav [Pa]
RING_INPUTS = ("crank_angle", "crank_speed", "p_cyl", "p_scav", "T_liner_top", "T_liner_bottom", "q_inj")


def pressure(theta: float) -> float:
    """Smooth cylinder pressure peaked at TDC: p_scav + P_PEAK ((1 + cos θ)/2)^8. [Pa]"""
    return P_SCAV + P_PEAK * (0.5 * (1.0 + math.cos(theta))) ** 8


def ring_inputs(k: int, h: float, omega: float = OMEGA, constant_pressure: bool = False) -> dict:
    """Inputs of communication step k (step size h [s]): crank angle k ω h at the start of the step."""
    theta = k * omega * h
    return {"crank_angle": theta, "crank_speed": omega,
            "p_cyl": 1.0e6 if constant_pressure else pressure(theta), "p_scav": P_SCAV,
            "T_liner_top": 470.0, "T_liner_bottom": 390.0, "q_inj": 0.0}


def _route(env, name, status, category, message):
    """The one logger of this process: fmpy's logger proxy keeps a single Python logger."""
    slave = _ROUTES.get(name.decode("utf-8", "replace"))
    if slave is not None:
        slave.messages.append((int(status), message.decode("utf-8", "replace")))


_ROUTES: dict = {}
_LOGGER = fmi2CallbackLoggerTYPE(_route)
_COUNT = [0]


class Slave:
    """One FMU instance in this process, with the FMU's log messages kept in :attr:`messages`.

    Messages are routed by instance name, so names of live instances must differ.
    """

    def __init__(self, path, instance_name: str | None = None, unzip_dir: str | None = None,
                 logging_on: bool = True):
        _COUNT[0] += 1
        instance_name = instance_name or f"instance{_COUNT[0]}"
        if instance_name in _ROUTES:
            raise ValueError(f"an instance named {instance_name!r} is alive")
        self.md = read_model_description(str(path))
        self._own_dir = unzip_dir is None
        self.dir = unzip_dir or extract(str(path), tempfile.mkdtemp(prefix="fmutest_"))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = _LOGGER
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(self._callbacks))
        self.name = instance_name
        _ROUTES[instance_name] = self
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=instance_name)
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=logging_on)

    def vr(self, name: str) -> int:
        return self.vars[name].valueReference

    def set(self, values: dict) -> None:
        for name, value in values.items():
            kind = self.vars[name].type
            setter = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger,
                      "Boolean": self.fmu.setBoolean, "String": self.fmu.setString}[kind]
            setter([self.vr(name)], [value])

    def initialize(self, parameters: dict | None = None, start_time: float = 0.0) -> int:
        """setupExperiment, parameters, enter/exit initialisation; return the exit status."""
        self.fmu.setupExperiment(startTime=start_time)
        self.set(parameters or {})
        self.fmu.enterInitializationMode()
        return self.call(self.fmu.exitInitializationMode)

    @staticmethod
    def call(function, *args) -> int:
        try:
            function(*args)
            return 0
        except FMICallException as exc:
            return exc.status

    def step(self, t: float, h: float, inputs: dict | None = None) -> int:
        """Set inputs, doStep; return the FMI status (0 ok, 2 discard, ...)."""
        self.set(inputs or {})
        return self.call(self.fmu.doStep, t, h)

    def get(self, names) -> list[float]:
        """Values of any Real, Integer or Boolean variables, as floats (flags 0.0/1.0)."""
        getters = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger, "Boolean": self.fmu.getBoolean}
        out = [0.0] * len(names)
        for kind, getter in getters.items():
            index = [i for i, n in enumerate(names) if self.vars[n].type == kind]
            if index:
                for i, value in zip(index, getter([self.vr(names[i]) for i in index])):
                    out[i] = float(value)
        return out

    def outputs(self) -> dict[str, float]:
        """Outputs and calculated parameters (liner.y[j]) by name."""
        names = [n for n, v in self.vars.items() if v.causality in ("output", "calculatedParameter")]
        return dict(zip(names, self.get(names)))

    def free(self) -> None:
        self.call(self.fmu.terminate)
        self.fmu.freeInstance()
        _ROUTES.pop(self.name, None)
        if self._own_dir:
            shutil.rmtree(self.dir, ignore_errors=True)


def run_ringpack(slave: Slave, n_steps: int, h: float, parameters=None, constant_pressure=False,
                 omega: float = OMEGA) -> list[dict]:
    """Initialise and run n_steps communication steps of h [s]; outputs after each step."""
    assert slave.initialize(parameters) == 0, slave.messages
    rows = []
    for k in range(n_steps):
        status = slave.step(k * h, h, ring_inputs(k, h, omega, constant_pressure))
        assert status == 0, slave.messages[-3:]
        rows.append(slave.outputs())
    return rows

