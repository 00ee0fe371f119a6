"""Base class of the project's pythonfmu slaves: interface, guards, state.

Contract for subclasses (``RingPack``, ``Engine``, ``Lubricator``):

* :meth:`SupportSlave.build_interface` returns the interface listing (a tuple of
  :class:`~fmi_support.interface.Variable`); value reference = position.  The
  build manifest (``resources/fmu_build.json``) is in :attr:`manifest` by then.
* :attr:`SupportSlave.experiment` is the ``<DefaultExperiment>`` the FMU advertises.
* :meth:`SupportSlave.initialize` builds the solver from the parameter values;
  it raises on bad parameters (the message names the parameter and its range).
* :meth:`SupportSlave.step` advances the solver over one communication step,
  reading inputs from and writing outputs to :attr:`values` (a list indexed by
  value reference).
* :meth:`SupportSlave.solver_state` / :meth:`SupportSlave.restore_solver_state`
  copy the solver's full state out and in.

Every FMI callback is guarded (:mod:`fmi_support.guard`): no exception ever
reaches pythonfmu, because pythonfmu turns it into ``fmi2Fatal`` and frees the
Python instance while the importer still holds it (a later call, or even
``fmi2FreeInstance``, can then crash the host).  Failures are logged through
the FMU logger with a message naming the quantity, its value and where it
happened.  pythonfmu 0.7.0 can only report ``fmi2OK`` or ``fmi2Discard``
(``do_step`` returning False) without going fatal, so:

* bad inputs, solver failures: ``fmi2Discard`` from ``fmi2DoStep``, state rolled
  back to the start of the step, message with status ``fmi2Discard``;
* an instance that cannot be built (unreadable manifest, bad interface, code of
  another build already running in the process: :mod:`fmi_support.provenance`):
  message with status ``fmi2Error``; the launcher then frees it and
  ``fmi2Instantiate`` returns NULL;
* bad parameters at initialisation: message with status ``fmi2Error`` from
  ``fmi2ExitInitializationMode``, and every later ``fmi2DoStep`` returns
  ``fmi2Discard`` with the same message; the instance can still be freed.
"""
from __future__ import annotations

import json
import math
import os
import sys
from abc import abstractmethod

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real, String

from .embed import MANIFEST
from .guard import describe_exception
from .interface import CASTS, Variable, validate_interface
from .provenance import foreign_code
from .statecalls import FmuStateCalls
from .xmldesc import Experiment, build_identity, complete, interface_guid

__all__ = ["SupportSlave", "read_manifest"]

_PY_TYPES = CASTS
_PF_CLASSES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
_BIG = sys.float_info.max
_ZERO = {"Real": 0.0, "Integer": 0, "Boolean": False, "String": ""}


def read_manifest(resources: str) -> dict:
    """The build manifest ``resources/fmu_build.json`` of an FMU."""
    with open(os.path.join(resources, MANIFEST), encoding="utf-8") as fh:
        return json.load(fh)


class SupportSlave(FmuStateCalls, Fmi2Slave):
    """pythonfmu slave driven by an interface listing, never raising into the host."""

    #: Roll the solver back to the start of a step that fails (needs solver_state()).
    rollback_failed_steps = True
    #: The run a tool starts with: 1 s in steps of 2^-9 s (exact in binary and in integer ns).
    experiment = Experiment(0.0, 1.0, 2.0 ** -9)

    def __init__(self, **kwargs):
        self.log_queue = []
        self.variables: tuple[Variable, ...] = ()
        self.values: list = []
        self.broken: str | None = None
        self.init_error: str | None = None
        self.mode = "instantiated"
        self.initialized = False
        self.set_by_host: set[int] = set()
        self.step_count = 0
        self._dirty = True
        self._input_bounds = ()
        self._inputs_by_type = {}
        self.manifest: dict = {}
        try:
            super().__init__(**kwargs)
            self.modelName = type(self).__name__
            self.manifest = read_manifest(self.resources)
            conflict = foreign_code(self.resources, type(self).__module__)
            if conflict:
                raise RuntimeError(conflict)
            self.variables = validate_interface(self.build_interface())
            self.values = [_ZERO[v.type] if v.start is None else v.start for v in self.variables]
            self._by_type = {t: frozenset(i for i, v in enumerate(self.variables) if v.type == t)
                             for t in _PY_TYPES}
            inputs = [(vr, v) for vr, v in enumerate(self.variables) if v.causality == "input"]
            # the per-step check in two comparisons (NaN and +-inf fail them); out_of_range words a failure
            self._input_bounds = tuple(
                (vr, -_BIG if v.min is None else v.min, _BIG if v.max is None else v.max)
                for vr, v in inputs if v.type in ("Real", "Integer"))
            self._inputs_by_type = {t: frozenset(vr for vr, v in inputs if v.type == t)
                                    for t in ("Real", "Integer", "Boolean")}
            self.guid = interface_guid(self.modelName, self.variables, build_identity(self.manifest))
            for vr, v in enumerate(self.variables):
                self._register(vr, v)
        except BaseException as exc:  # noqa: BLE001 -- an escaping exception is fmi2Fatal
            self.broken = f"{type(self).__name__} could not be instantiated: {describe_exception(exc)}"
            self.log(self.broken, Fmi2Status.error)

    # ------------------------------------------------------------ subclass API
    @abstractmethod
    def build_interface(self) -> tuple[Variable, ...]:
        """The interface listing of this FMU (called once, at instantiation)."""

    @abstractmethod
    def initialize(self, parameters: dict, set_by_host: frozenset) -> None:
        """Build the solver from ``parameters`` (name -> value); raise on bad values."""

    @abstractmethod
    def step(self, current_time: float, step_size: float) -> None:
        """Advance over one communication step; write outputs into :attr:`values`."""

    def solver_state(self):
        """Deep copy of the solver's full state (None before initialisation).

        Subclasses keep their simulator in ``self.sim`` (``get_state``/``set_state``).
        """
        sim = getattr(self, "sim", None)
        return None if sim is None else sim.get_state()

    def restore_solver_state(self, state) -> None:
        """Restore a copy taken by :meth:`solver_state`."""
        sim = getattr(self, "sim", None)
        if sim is None:
            raise RuntimeError("the FMU state holds a solver state but this instance is not initialised")
        sim.set_state(state)

    def failure_context(self) -> str:
        """Where a failure happened (e.g. the crank angle), appended to messages."""
        return ""

    # ------------------------------------------------------------ registration
    def _register(self, vr: int, v: Variable) -> None:
        values = self.values
        cls = _PF_CLASSES[v.type]
        var = cls(v.name, causality=Fmi2Causality[v.causality], description=v.text,
                  variability=Fmi2Variability[v.fmi_variability],
                  getter=lambda: values[vr], setter=lambda x: values.__setitem__(vr, x))
        self.register_variable(var, nested=False)
        if var.value_reference != vr:
            raise RuntimeError(f"value reference of {v.name} is {var.value_reference}, expected {vr}")

    def to_xml(self, model_options=None):
        """pythonfmu's modelDescription completed from the interface listing."""
        if self.broken:
            raise RuntimeError(self.broken)
        root = super().to_xml(model_options or {})
        return complete(root, self.variables, self.guid, self.experiment)

    # ------------------------------------------------------------ logging
    def log(self, msg, status=Fmi2Status.ok, category=None, debug=None):
        """Queue a message for the FMU logger; never raises.

        pythonfmu passes the text to the host's logger as its printf format, so
        ``%`` is doubled (a bare ``%s`` in a message would crash a C host).
        """
        try:
            super().log(str(msg).replace("%", "%%"), status, category)
        except BaseException:  # noqa: BLE001
            pass

    def _fail(self, what: str, exc: BaseException, status=Fmi2Status.discard) -> bool:
        context = ""
        try:
            context = self.failure_context()
        except BaseException:  # noqa: BLE001
            pass
        self.log(f"{what}: {describe_exception(exc)}{context}", status)
        return False

    # ------------------------------------------------------------ getters
    def _get(self, kind: str, vrs):
        if not vrs:
            return []   # (the launcher's call that passes on the messages of the instantiation)
        try:
            if self.mode == "initialization" and self._dirty and not self.broken:
                self._try_initialize()
            if not self._by_type[kind].issuperset(vrs):
                bad = [vr for vr in vrs if vr not in self._by_type[kind]]
                raise ValueError(f"value references {bad} are not {kind} variables of {self.modelName}")
            return list(map(self.values.__getitem__, vrs))
        except BaseException as exc:  # noqa: BLE001
            self._fail(f"fmi2Get{kind}", exc, Fmi2Status.error)
            return [_ZERO[kind]] * len(vrs)

    def get_real(self, vrs):
        return self._get("Real", vrs)

    def get_integer(self, vrs):
        return self._get("Integer", vrs)

    def get_boolean(self, vrs):
        return self._get("Boolean", vrs)

    def get_string(self, vrs):
        return self._get("String", vrs)

    # ------------------------------------------------------------ setters
    def _set(self, kind: str, vrs, values) -> None:
        inputs = self._inputs_by_type.get(kind)
        if inputs is not None and inputs.issuperset(vrs):   # the every-step case: inputs only
            store, conv = self.values, _PY_TYPES[kind]
            for vr, value in zip(vrs, values):
                store[vr] = conv(value)
            return
        for vr, value in zip(vrs, values):
            try:
                v = self.variables[vr]
                if v.type != kind:
                    raise ValueError(f"{v.name} is a {v.type} variable, not {kind}")
                if v.causality == "input":
                    self.values[vr] = _PY_TYPES[kind]("" if value is None else value)
                elif v.causality == "parameter":
                    if self.initialized:
                        raise ValueError(f"parameter {v.name} is fixed after initialisation; "
                                         f"the new value {value!r} is ignored")
                    self.values[vr] = _PY_TYPES[kind]("" if value is None else value)
                    self.set_by_host.add(vr)
                    self._dirty = True
                else:
                    raise ValueError(f"{v.name} is an {v.causality} and cannot be set")
            except BaseException as exc:  # noqa: BLE001
                self._fail(f"fmi2Set{kind}", exc, Fmi2Status.error)

    def set_real(self, vrs, values):
        self._set("Real", vrs, values)

    def set_integer(self, vrs, values):
        self._set("Integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._set("Boolean", vrs, values)

    def set_string(self, vrs, values):
        self._set("String", vrs, values)

    # ------------------------------------------------------------ life cycle
    def setup_experiment(self, start_time=0.0, stop_time=None, tolerance=None):
        self.start_time = start_time

    def enter_initialization_mode(self):
        self.mode = "initialization"

    def exit_initialization_mode(self):
        if self._dirty or not self.initialized:
            self._try_initialize()
        self.mode = "step"
        self.initialized = True
        if self.init_error:
            self.log(self.init_error, Fmi2Status.error)

    def _try_initialize(self) -> None:
        self._dirty = False
        self.init_error = None
        try:
            if self.broken:
                raise RuntimeError(self.broken)
            params = {v.name: self.values[vr] for vr, v in enumerate(self.variables)
                      if v.causality == "parameter"}
            names = frozenset(self.variables[vr].name for vr in self.set_by_host)
            self.initialize(params, names)
        except BaseException as exc:  # noqa: BLE001
            self.init_error = f"initialisation failed: {describe_exception(exc)}"

    def terminate(self):
        self.mode = "terminated"

    def do_step(self, current_time, step_size):
        try:
            if self.broken or self.init_error or self.mode != "step":
                reason = self.broken or self.init_error or f"doStep called in mode {self.mode!r}"
                self.log(f"doStep at t = {current_time:.9g} s refused: {reason}", Fmi2Status.error)
                return False
            if not (math.isfinite(step_size) and step_size > 0.0):
                raise ValueError(f"communication step size must be finite and > 0, got {step_size!r} s")
            values = self.values
            for vr, lo, hi in self._input_bounds:
                if not lo <= values[vr] <= hi:
                    raise ValueError(self.variables[vr].out_of_range(values[vr]))
        except BaseException as exc:  # noqa: BLE001
            return self._fail(f"doStep at t = {current_time:.9g} s rejected", exc)
        snapshot = None
        try:
            if self.rollback_failed_steps:
                snapshot = (list(self.values), self.solver_state())
            self.step(current_time, step_size)
            self.step_count += 1
            return True
        except BaseException as exc:  # noqa: BLE001
            failed = self._fail(f"doStep at t = {current_time:.9g} s failed", exc)
            self._rollback(snapshot)
            return failed

    def _rollback(self, snapshot) -> None:
        if snapshot is None:
            return
        try:
            self.values[:] = snapshot[0]
            self.restore_solver_state(snapshot[1])
        except BaseException as exc:  # noqa: BLE001
            self.broken = f"state could not be rolled back after a failed step: {describe_exception(exc)}"
            self.log(self.broken, Fmi2Status.error)
