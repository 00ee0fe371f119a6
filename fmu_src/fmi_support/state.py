"""FMU state: the slave's variable values plus the solver's full state.

pythonfmu's default FMU state holds the registered variables only and is
serialized as JSON, which loses the solver (liner film, accumulated volumes,
films, step counters: numpy arrays in frozen dataclasses).  Here an FMU state is
a :class:`FmuState` that keeps a deep copy of the solver state next to the
variable values; it serializes to a versioned byte string

    magic (8 bytes) | header length (4 bytes, big endian) | JSON header | pickle

The JSON header carries the format version, the model identifier and the GUID,
so bytes from another FMU or another interface are refused before anything is
unpickled, and unpickling admits only the classes of this project's packages,
numpy and the Python builtins (:class:`_ProjectUnpickler`).
"""
from __future__ import annotations

import io
import json
import pickle
import struct
from dataclasses import dataclass, field

__all__ = ["FmuState", "StateError", "state_to_bytes", "state_from_bytes", "MAGIC"]

MAGIC = b"RPFMUST\x01"
FORMAT_VERSION = 1
_ALLOWED_MODULES = ("builtins", "collections", "copyreg", "numpy", "ringpack", "enginemodel",
                    "fmi_support", "_codecs")


class StateError(ValueError):
    """Bytes that are not a serialized state of this FMU (wrong magic, GUID or content)."""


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
        Deep copy of the solver state (e.g. ``ringpack.PackState``), or None before initialisation.
    extra : dict
        Slave bookkeeping (step counters, set-by-host flags, initialisation status).
    """

    model_identifier: str
    guid: str
    values: list
    solver: object = None
    extra: dict = field(default_factory=dict)


class _ProjectUnpickler(pickle.Unpickler):
    """Unpickler that only builds classes of this project, numpy and builtins."""

    def find_class(self, module, name):
        if module.split(".")[0] not in _ALLOWED_MODULES:
            raise StateError(f"serialized FMU state refers to {module}.{name}, which is not allowed")
        return super().find_class(module, name)


def state_to_bytes(state: FmuState) -> bytes:
    """Serialize a :class:`FmuState` (see the module docstring for the layout)."""
    header = json.dumps({"format": FORMAT_VERSION, "model": state.model_identifier,
                         "guid": state.guid}).encode("utf-8")
    body = pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)
    return MAGIC + struct.pack(">I", len(header)) + header + body


def state_from_bytes(data: bytes, model_identifier: str | None = None,
                     guid: str | None = None) -> FmuState:
    """Rebuild a :class:`FmuState`; raise :class:`StateError` if the bytes are not one.

    Parameters
    ----------
    data : bytes
        Output of :func:`state_to_bytes`.
    model_identifier, guid : str or None
        When given, the header must carry these values.
    """
    data = bytes(data)
    if len(data) < len(MAGIC) + 4 or not data.startswith(MAGIC):
        raise StateError(f"not a serialized FMU state of this project ({len(data)} bytes, bad magic)")
    (n,) = struct.unpack(">I", data[len(MAGIC):len(MAGIC) + 4])
    start = len(MAGIC) + 4
    try:
        header = json.loads(data[start:start + n].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise StateError(f"serialized FMU state has an unreadable header: {exc}") from None
    if header.get("format") != FORMAT_VERSION:
        raise StateError(f"serialized FMU state format {header.get('format')!r}, "
                         f"expected {FORMAT_VERSION}")
    if model_identifier is not None and header.get("model") != model_identifier:
        raise StateError(f"serialized FMU state is from {header.get('model')!r}, "
                         f"not {model_identifier!r}")
    if guid is not None and header.get("guid") != guid:
        raise StateError(f"serialized FMU state has GUID {header.get('guid')}, this FMU has {guid}")
    try:
        state = _ProjectUnpickler(io.BytesIO(data[start + n:])).load()
    except StateError:
        raise
    except Exception as exc:
        raise StateError(f"serialized FMU state is corrupt: {type(exc).__name__}: {exc}") from None
    if not isinstance(state, FmuState):
        raise StateError(f"serialized FMU state holds a {type(state).__name__}, not an FmuState")
    return state
