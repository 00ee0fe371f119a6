"""The FMU-state callbacks of :class:`fmi_support.slave.SupportSlave` (a mixin).

pythonfmu calls ``_get_fmu_state``/``_set_fmu_state`` on the instance and
``_fmu_state_to_bytes``/``_fmu_state_from_bytes`` on the class; none of them
may raise (an escaping exception is ``fmi2Fatal``).  The state holds the
variable values, the slave's bookkeeping and the solver's full state
(:meth:`solver_state`); see :mod:`fmi_support.state` for the byte format.
A state that does not belong to this instance is refused with a message of
status ``fmi2Error`` naming what is wrong, and the instance keeps its state.

pythonfmu 0.7.0 reports ``fmi2OK`` for every call that does not raise, so the
status reaches the host through the FMU's launcher (``launcher.c``): it returns
``fmi2Error`` from ``fmi2SetFMUstate`` and ``fmi2GetFMUstate`` when the call
logged a message of status ``fmi2Error``, and from ``fmi2DeSerializeFMUstate``
when the state read carries a :attr:`~fmi_support.state.FmuState.refusal`
(bytes that fail :func:`~fmi_support.state.state_from_bytes`).
"""
from __future__ import annotations

from pythonfmu.enums import Fmi2Status

from .guard import describe_exception
from .state import EncodedSolver, FmuState, StateError, check_restorable, decode_solver, state_from_bytes, state_to_bytes

__all__ = ["FmuStateCalls"]


class FmuStateCalls:
    """Mixin: FMU state get/set/serialize of a SupportSlave."""

    def _get_fmu_state(self):
        try:
            extra = {"mode": self.mode, "initialized": self.initialized, "init_error": self.init_error,
                     "set_by_host": sorted(self.set_by_host), "step_count": self.step_count,
                     "dirty": self._dirty}
            return FmuState(self.modelName, self.guid, list(self.values), self.solver_state(), extra)
        except BaseException as exc:  # noqa: BLE001
            self._fail("fmi2GetFMUstate", exc, Fmi2Status.error)
            return FmuState(self.modelName, self.guid, [], None, {"error": describe_exception(exc)})

    def _set_fmu_state(self, state):
        try:
            check_restorable(state, self.modelName, self.guid, self.variables, self.values)
            if state.solver is not None:
                solver = state.solver
                if isinstance(solver, EncodedSolver):   # read from bytes: check against this instance
                    reference = self.solver_state()
                    if reference is None:
                        raise StateError("the FMU state holds a solver state but this instance is not "
                                         "initialised (initialise it with the same parameters first)")
                    solver = decode_solver(solver, reference)
                self.restore_solver_state(solver)   # checks, then commits: nothing changed if it raises
            values = [float(v) if var.type == "Real" else v for v, var in zip(state.values, self.variables)]
            self.values[:] = values
            extra = state.extra
            self.mode, self.initialized = extra["mode"], extra["initialized"]
            self.init_error, self.step_count = extra["init_error"], extra["step_count"]
            self.set_by_host, self._dirty = set(extra["set_by_host"]), extra["dirty"]
        except BaseException as exc:  # noqa: BLE001
            self._fail("fmi2SetFMUstate", exc, Fmi2Status.error)

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        try:
            cached = getattr(state, "_cached_bytes", None)
            if cached is None:
                cached = state_to_bytes(state)
                state.__dict__["_cached_bytes"] = cached
            return cached
        except BaseException as exc:  # noqa: BLE001
            broken = FmuState("", "", [], None, {"error": f"serialization failed: {describe_exception(exc)}"})
            return state_to_bytes(broken)

    @classmethod
    def _fmu_state_from_bytes(cls, data):
        try:
            return state_from_bytes(data, cls.__name__)
        except BaseException as exc:  # noqa: BLE001
            return FmuState("", "", [], None, {"error": f"deserialization failed: {describe_exception(exc)}"})
