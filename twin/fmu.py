"""One FMU instance driven through fmpy's ``FMU2Slave``.

Thin: extract, instantiate with a logger that keeps the FMU's messages, set
and get values through value-reference plans built once (ctypes arrays reused
every step), and turn a failed FMI call into :class:`twin.errors.FMUError`
carrying what the FMU logged.
"""
from __future__ import annotations

import shutil
import tempfile
import time
from ctypes import c_double, c_int, c_uint
from typing import Sequence

from .errors import FMUError
from .system import FmuInfo, Variable

__all__ = ["FmuInstance", "ReadPlan", "WritePlan", "STATUS"]

STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
#: Log categories pythonfmu forwards; OK-level chatter is not asked for.
_CATEGORIES = ["logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal"]


_CTYPES = {"Real": c_double, "Integer": c_int, "Boolean": c_int}


def _parts(variables: Sequence[Variable]):
    """Group variables by FMI type: (type, vr array, value buffer, n, positions in the input order)."""
    parts = []
    for typ, ctype in _CTYPES.items():
        idx = [i for i, v in enumerate(variables) if v.type == typ]
        if idx:
            vrs = (c_uint * len(idx))(*[variables[i].vr for i in idx])
            parts.append((typ, vrs, (ctype * len(idx))(), len(idx), idx))
    unsupported = [v.name for v in variables if v.type not in _CTYPES]
    if unsupported:
        raise ValueError(f"cannot exchange String variables every step: {unsupported}")
    return parts


class ReadPlan:
    """Variables of one FMU read in one call per type into ``{key: value}``.

    Parameters
    ----------
    variables : sequence of Variable
        What to read.
    prefix : str
        Prepended to each name to form the key (``"RingPack."``).
    """

    def __init__(self, variables: Sequence[Variable], prefix: str):
        self._parts = [(typ, vrs, buf, n, [prefix + variables[i].name for i in idx])
                       for typ, vrs, buf, n, idx in _parts(variables)]
        self.keys = [key for *_, keys in self._parts for key in keys]

    def __len__(self) -> int:
        return len(self.keys)


class WritePlan:
    """Inputs of one FMU set in one call per type; values come in the order given."""

    def __init__(self, variables: Sequence[Variable]):
        self._parts = _parts(variables)
        self.n = len(variables)


class FmuInstance:
    """An instantiated co-simulation FMU.

    Parameters
    ----------
    info : FmuInfo
        The FMU's resolved description.
    logging : bool
        Forward the FMU's warning and error messages to :attr:`messages`.
    """

    def __init__(self, info: FmuInfo, logging: bool = True):
        import fmpy
        from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

        self.info = info
        self.name = info.instance
        self.messages: list[tuple[float, str, str]] = []   # (wall time, status, text)
        self._cursor = 0
        self.time = 0.0
        self.dostep_s = 0.0
        self._dir = tempfile.mkdtemp(prefix=f"twin-{self.name}-")
        unzip = fmpy.extract(str(info.path), unzipdir=self._dir)

        def logger(_env, _instance, status, _category, message):
            text = message.decode("utf-8", "replace") if message else ""
            self.messages.append((time.time(), STATUS[status] if 0 <= status < len(STATUS) else str(status), text))

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        # No fmpy.logging.addLoggerProxy: it keeps one logger per process (the last FMU's),
        # so messages would be booked to the wrong instance. pythonfmu passes formatted text.
        self._callbacks = callbacks
        self.slave = FMU2Slave(guid=info.guid, unzipDirectory=unzip,
                               modelIdentifier=info.model_identifier, instanceName=self.name)
        # the hot path (doStep, get/set) calls the C functions directly, without fmpy's wrapper
        self._c = {name: self.slave._functions[name] for name in (
            "fmi2DoStep", "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean",
            "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean")}
        self._instantiated = False
        self._call("fmi2Instantiate", self.slave.instantiate, callbacks=callbacks, loggingOn=logging)
        self._instantiated = True
        if logging:
            self._call("fmi2SetDebugLogging", self.slave.setDebugLogging, True, _CATEGORIES)

    # -- errors ---------------------------------------------------------------
    def new_messages(self) -> list[tuple[float, str, str]]:
        """Messages logged since the last call of this method."""
        out = self.messages[self._cursor:]
        self._cursor = len(self.messages)
        return out

    def _fast(self, function: str, *args) -> None:
        """Call the C function ``function``; a status above fmi2Warning raises :class:`FMUError`."""
        status = self._c[function](*args)
        if status > 1:
            label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
            told = tuple(text for _, level, text in self.messages[self._cursor:] if level != "ok")
            raise FMUError(self.name, function, label, self.time, told)

    def log_note(self, level: str, text: str) -> None:
        """Add a message of the master's own about this instance (it reaches /log with the FMU's)."""
        self.messages.append((time.time(), level, text))

    def has_new_messages(self) -> bool:
        return len(self.messages) > self._cursor

    def _call(self, function: str, fn, *args, **kwargs):
        from fmpy.fmi1 import FMICallException

        try:
            return fn(*args, **kwargs)
        except FMICallException as exc:
            status = STATUS[exc.status] if 0 <= exc.status < len(STATUS) else str(exc.status)
            told = tuple(text for _, level, text in self.messages[self._cursor:] if level != "ok")
            raise FMUError(self.name, function, status, self.time, told) from None
        except Exception as exc:  # fmpy raises plain Exception("Failed to instantiate model")
            told = tuple(text for _, _, text in self.messages[self._cursor:])
            raise FMUError(self.name, function, "error", self.time, told or (str(exc),)) from None

    # -- lifecycle ------------------------------------------------------------
    def setup(self, start: float) -> None:
        self.time = start
        self._call("fmi2SetupExperiment", self.slave.setupExperiment, startTime=start)

    def enter_initialization(self) -> None:
        self._call("fmi2EnterInitializationMode", self.slave.enterInitializationMode)

    def exit_initialization(self) -> None:
        """``fmi2ExitInitializationMode``; an error the FMU logs there fails it, whatever status it returns.

        (An FMU whose initialisation failed may return fmi2OK and refuse every
        step after; the run must stop here, before anything is recorded.)
        """
        seen = len(self.messages)
        self._call("fmi2ExitInitializationMode", self.slave.exitInitializationMode)
        errors = tuple(text for _, level, text in self.messages[seen:] if level in ("error", "fatal"))
        if errors:
            raise FMUError(self.name, "fmi2ExitInitializationMode", "error", self.time, errors)

    def do_step(self, t: float, h: float) -> None:
        self.time = t
        start = time.perf_counter()
        try:
            self._fast("fmi2DoStep", self.slave.component, t, h, 1)
        finally:
            self.dostep_s += time.perf_counter() - start

    def close(self) -> None:
        """Terminate and free the instance, remove the extracted files. Never raises."""
        if self._instantiated:
            try:
                self.slave.terminate()
            except Exception:
                pass
            try:
                self.slave.freeInstance()
            except Exception:
                pass
            self._instantiated = False
        shutil.rmtree(self._dir, ignore_errors=True)

    # -- values ---------------------------------------------------------------
    def set_values(self, values: dict[str, object]) -> None:
        """Set parameters/start values by name (any type)."""
        s = self.slave
        for name, value in values.items():
            v = self.info.variables[name]
            if v.type == "Real":
                self._call("fmi2SetReal", s.setReal, [v.vr], [float(value)])
            elif v.type == "Integer":
                self._call("fmi2SetInteger", s.setInteger, [v.vr], [int(value)])
            elif v.type == "Boolean":
                self._call("fmi2SetBoolean", s.setBoolean, [v.vr], [bool(value)])
            else:
                self._call("fmi2SetString", s.setString, [v.vr], [str(value)])

    def get_values(self, names: Sequence[str]) -> dict[str, object]:
        """Read any variables by name (slow path, for parameters and metadata)."""
        out: dict[str, object] = {}
        s = self.slave
        for name in names:
            v = self.info.variables[name]
            getter = {"Real": s.getReal, "Integer": s.getInteger, "Boolean": s.getBoolean,
                      "String": s.getString}.get(v.type)
            if getter is None:
                continue
            value = self._call(f"fmi2Get{v.type}", getter, [v.vr])[0]
            if v.type == "String":
                value = value.decode("utf-8") if isinstance(value, bytes) else value
            elif v.type == "Boolean":
                value = bool(value)
            out[name] = value
        return out

    def read(self, plan: ReadPlan, into: dict[str, float]) -> None:
        """Read ``plan`` and store its values in ``into`` under the plan's keys."""
        comp = self.slave.component
        for typ, vrs, buf, n, keys in plan._parts:
            self._fast(f"fmi2Get{typ}", comp, vrs, n, buf)
            if typ == "Boolean":
                into.update(zip(keys, map(bool, buf)))
            else:   # buf[:] (one C call) rather than iterating the ctypes array: 3x faster
                into.update(zip(keys, buf[:]))

    def write(self, plan: WritePlan, values: Sequence[float]) -> None:
        """Set the inputs of ``plan`` to ``values`` (in the plan's variable order)."""
        comp = self.slave.component
        for typ, vrs, buf, n, idx in plan._parts:
            if typ != "Real":
                buf[:] = [int(values[i]) for i in idx]
            elif plan.n == n:         # all Real: the values are in buffer order (ctypes converts)
                buf[:] = values
            else:
                buf[:] = [float(values[i]) for i in idx]
            self._fast(f"fmi2Set{typ}", comp, vrs, n, buf)
