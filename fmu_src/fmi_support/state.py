"""FMU state: the slave's variable values plus the solver's full state, as plain data.

pythonfmu's default FMU state holds the registered variables only and is
serialized as JSON, which loses the solver (liner film, accumulated volumes,
films, step counters: numpy arrays in frozen dataclasses).  Here an FMU state is
a :class:`FmuState` that keeps a deep copy of the solver state next to the
variable values; it serializes to

    magic (8 bytes) | header length (4 bytes, little endian) | JSON header | body

The JSON header carries the format name and version, the model identifier,
the GUID, the solver version, the variable values (value-reference order),
the slave's bookkeeping and the solver state: ``null`` before initialisation,
``{"encoding": "json", "state": {...}}`` for the Engine and Lubricator (their
states are a few numbers), or ``{"encoding": "fields", "type": "PackState",
"fields": [...]}`` with the field list of :mod:`ringpack.state_codec`, whose
raw little-endian arrays are the body.  Nothing is ever unpickled or
evaluated.

Reading is done in two stages, because pythonfmu deserializes on the class
(no instance at hand): :func:`state_from_bytes` checks the form (magic,
lengths, JSON, format, the declared body size against the bytes given) and
keeps the solver part encoded; :func:`check_restorable` and
:func:`decode_solver`, called by ``fmi2SetFMUstate`` on the instance, check
everything against that instance (model identifier, GUID, variable types,
parameters, bookkeeping, and the solver's fields against its current state)
before anything is changed.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from ringpack import __version__
from ringpack.state_codec import StateFormatError, declared_size, decode_fields, encode_fields, frame, unframe

__all__ = ["FmuState", "EncodedSolver", "StateError", "state_to_bytes", "state_from_bytes",
           "check_restorable", "decode_solver", "MAGIC", "FORMAT", "FORMAT_VERSION"]

MAGIC = b"RPFMUST\x02"
FORMAT = "ringpack-twin FMU state"
FORMAT_VERSION = 2
MODES = ("instantiated", "initialization", "step", "terminated")
_WHAT = "serialized FMU state"
StateError = StateFormatError   # one error type for the FMU state and the solver state


@dataclass
class FmuState:
    """Snapshot of one slave instance.

    Parameters
    ----------
    model_identifier : str
        FMI model identifier of the slave that took the snapshot.
    guid : str
        Interface GUID of that slave.
    values : list
        Variable values in value-reference order (inputs, parameters, outputs).
    solver : object
        Deep copy of the solver state (``ringpack.PackState``, a dict), an
        :class:`EncodedSolver` (read from bytes, not yet checked), or None
        before initialisation.
    extra : dict
        Slave bookkeeping (step counters, set-by-host flags, initialisation status).
    """

    model_identifier: str
    guid: str
    values: list
    solver: object = None
    extra: dict = field(default_factory=dict)

    @property
    def refusal(self) -> str | None:
        """Why this state cannot be used (it stands for bytes or a snapshot that failed), else None.

        The FMU's launcher reads it after ``fmi2DeSerializeFMUstate`` and returns
        ``fmi2Error`` with this message for a refused state.
        """
        error = self.extra.get("error")
        return None if error is None else str(error)


@dataclass(frozen=True)
class EncodedSolver:
    """A solver state as read from bytes: its header entry and its body, not yet checked."""

    header: dict
    body: bytes


def _solver_header(solver) -> tuple[dict | None, bytes]:
    if solver is None:
        return None, b""
    if isinstance(solver, EncodedSolver):
        return solver.header, solver.body
    if isinstance(solver, dict):
        return {"encoding": "json", "state": solver}, b""
    if dataclasses.is_dataclass(solver):
        fields, body = encode_fields(solver)
        return {"encoding": "fields", "type": type(solver).__name__, "fields": fields}, body
    raise TypeError(f"solver state of type {type(solver).__name__} cannot be serialized")


def state_to_bytes(state: FmuState) -> bytes:
    """Serialize a :class:`FmuState` (see the module docstring for the layout)."""
    solver, body = _solver_header(state.solver)
    header = {"format": FORMAT, "version": FORMAT_VERSION, "model": state.model_identifier,
              "guid": state.guid, "solver_version": __version__, "values": list(state.values),
              "extra": state.extra, "solver": solver}
    return frame(MAGIC, header, body)


def state_from_bytes(data, model_identifier: str | None = None) -> FmuState:
    """Check the form of serialized bytes and return the :class:`FmuState` they hold.

    The solver part stays an :class:`EncodedSolver`; :func:`decode_solver`
    checks it against the instance it is set on.

    Parameters
    ----------
    data : bytes
        The serialized state.
    model_identifier : str, optional
        The FMU reading it: a state of another model is refused here already.

    Raises
    ------
    StateError
        Wrong magic, truncated, extra bytes, unreadable header, another format
        or solver version, or a body of another size than the header declares.
    """
    header, body = unframe(data, MAGIC, _WHAT)
    for key, want in (("format", FORMAT), ("version", FORMAT_VERSION), ("solver_version", __version__)):
        if header.get(key) != want:
            raise StateError(f"{_WHAT}: {key} is {str(header.get(key))[:80]!r}, this FMU reads {want!r}")
    model, guid, values, extra = (header.get(k) for k in ("model", "guid", "values", "extra"))
    if not (isinstance(model, str) and isinstance(guid, str) and isinstance(values, list)
            and isinstance(extra, dict)):
        raise StateError(f"{_WHAT}: model, guid, values or extra missing or of the wrong type")
    if model_identifier is not None and model != model_identifier:
        raise StateError(f"{_WHAT}: a state of {model[:80]!r}, this FMU is {model_identifier!r}")
    solver = header.get("solver")
    declared = 0
    if solver is not None:
        if not isinstance(solver, dict) or solver.get("encoding") not in ("json", "fields"):
            raise StateError(f"{_WHAT}: the solver entry must be null or carry an encoding "
                             "'json' or 'fields'")
        if solver["encoding"] == "fields":
            declared = declared_size(solver.get("fields"), _WHAT)
        solver = EncodedSolver(solver, bytes(body))
    if declared != len(body):
        raise StateError(f"{_WHAT}: the header declares {declared} bytes of solver data, "
                         f"{len(body)} bytes follow it" + (" (truncated)" if len(body) < declared else ""))
    return FmuState(model, guid, values, solver, extra)


def _is_kind(value, kind: str) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return kind == "Boolean"
    if kind == "Real":
        return isinstance(value, (float, int, np.floating, np.integer))
    return isinstance(value, {"Integer": (int, np.integer), "Boolean": (), "String": str}[kind])


def _check_values(values: list, variables) -> None:
    if len(values) != len(variables):
        raise StateError(f"FMU state has {len(values)} values, this FMU has {len(variables)} variables")
    for value, var in zip(values, variables):
        if not _is_kind(value, var.type):
            raise StateError(f"FMU state: {var.name} = {str(value)[:40]!r} is not a {var.type}")


def _check_extra(extra: dict, variables) -> None:
    keys = {"mode", "initialized", "init_error", "set_by_host", "step_count", "dirty"}
    if set(extra) != keys:
        raise StateError(f"FMU state bookkeeping has keys {sorted(extra)[:10]}, expected {sorted(keys)}")
    if extra["mode"] not in MODES:
        raise StateError(f"FMU state: mode {str(extra['mode'])[:40]!r} is not one of {MODES}")
    if type(extra["initialized"]) is not bool or type(extra["dirty"]) is not bool:
        raise StateError("FMU state: initialized and dirty must be booleans")
    if extra["init_error"] is not None and not isinstance(extra["init_error"], str):
        raise StateError("FMU state: init_error must be null or a message")
    if type(extra["step_count"]) is not int or extra["step_count"] < 0:
        raise StateError(f"FMU state: step_count {str(extra['step_count'])[:40]} is not a count")
    flags = extra["set_by_host"]
    parameters = {vr for vr, v in enumerate(variables) if v.causality == "parameter"}
    if (not isinstance(flags, list) or not all(type(vr) is int for vr in flags)
            or not set(flags) <= parameters or len(set(flags)) != len(flags)):
        raise StateError("FMU state: set_by_host must list distinct parameter value references")


def check_restorable(state, model_identifier: str, guid: str, variables, current_values: list) -> None:
    """Refuse a state that does not belong to this instance (raise :class:`StateError`).

    Parameters
    ----------
    state : FmuState
        From ``fmi2GetFMUstate`` or :func:`state_from_bytes`.
    model_identifier, guid : str
        This FMU's.
    variables : sequence of fmi_support.interface.Variable
        This FMU's interface (value-reference order).
    current_values : list
        This instance's variable values now: a state taken after
        initialisation can only be set on an instance whose parameters have
        the same values (its solver was built from them).
    """
    if not isinstance(state, FmuState):
        raise StateError(f"not an FMU state of this FMU: {type(state).__name__}")
    if "error" in state.extra:
        raise StateError(f"the FMU state is unusable: {str(state.extra['error'])[:400]}")
    if state.model_identifier != model_identifier or state.guid != guid:
        raise StateError(f"FMU state of {state.model_identifier[:80]} {state.guid[:80]} cannot be set "
                         f"on {model_identifier} {guid}")
    _check_values(state.values, variables)
    _check_extra(state.extra, variables)
    if not state.extra["initialized"]:
        return   # (a solver built during initialisation mode is rebuilt when it ends)
    if state.solver is None and state.extra["init_error"] is None:
        raise StateError("FMU state: initialised without an error, but without its solver state")
    for vr, var in enumerate(variables):
        if var.causality == "parameter" and not _same(state.values[vr], current_values[vr]):
            raise StateError(f"the FMU state was taken with parameter {var.name} = "
                             f"{str(state.values[vr])[:200]!r}, this instance was initialised with "
                             f"{str(current_values[vr])[:200]!r}")


def _same(a, b) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def decode_solver(solver, reference):
    """The solver state of an FMU state, checked against ``reference`` (the instance's current one).

    In-memory states (from ``fmi2GetFMUstate``) pass through; an
    :class:`EncodedSolver` is decoded: JSON states are returned as dicts (the
    simulator's ``set_state`` checks them), field states are rebuilt by
    :func:`ringpack.state_codec.decode_fields`.
    """
    if not isinstance(solver, EncodedSolver):
        return solver
    header = solver.header
    if header["encoding"] == "json":
        if not isinstance(header.get("state"), dict) or not isinstance(reference, dict):
            raise StateError(f"{_WHAT}: a JSON solver state does not fit this FMU's solver")
        return header["state"]
    if not dataclasses.is_dataclass(reference) or header.get("type") != type(reference).__name__:
        raise StateError(f"{_WHAT}: solver state of type {str(header.get('type'))[:80]!r}, this FMU's "
                         f"solver holds a {type(reference).__name__}")
    return decode_fields(header["fields"], solver.body, reference, _WHAT)
