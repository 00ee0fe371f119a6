"""Solver states as plain data: a JSON header and raw little-endian numbers, never code.

A state is a frozen dataclass (:class:`ringpack.pack.PackState`) whose fields
are numpy arrays, Python/numpy scalars (bool, int, float), ``None`` or tuples
of NamedTuple records (``last_ring_outputs``). It is written as

    magic (8 bytes) | header length (4 bytes, little endian) | JSON header (UTF-8) | body

The header names the format, its version, the solver version, the state type
and, per dataclass field in order, its dtype and shape (records: their type,
count and one dtype per column); the body is those fields' bytes, in that
order, little endian, nothing before, between or after them.

Reading is the part that matters: nothing is ever unpickled or evaluated. The
header is parsed as JSON and checked against a *reference* state -- the state
the reading simulator holds now -- field by field: the same fields in the
same order, each array with the reference's dtype and shape, each scalar of
the reference's kind, records of the known type with the known columns and
either none or as many as the reference's ``records`` row count (one per
ring). Only then is anything read, with :func:`numpy.frombuffer` (copied, so
the state owns its arrays), and the values are checked: finite everywhere,
the volumes and films in :data:`NONNEGATIVE` ``>= 0`` (to :data:`ROUNDING`), ``direction`` one of
:data:`ALLOWED`. Sizes come from the reference, never from the header, so a
header that claims more bytes than it carries is refused before anything is
allocated. The codec follows the dataclass's fields, so fields that
``PackState`` gains are carried without changing this module (a tuple field
must be listed in :data:`RECORDS`).
"""
from __future__ import annotations

import dataclasses
import functools
import json
import math
import struct
import typing

import numpy as np

from . import __version__
from .errors import InputError
from .outputs import RingOutputs

__all__ = ["StateFormatError", "frame", "unframe", "encode_fields", "decode_fields", "declared_size",
           "state_to_bytes", "state_from_bytes", "RECORDS", "NONNEGATIVE", "ROUNDING", "ALLOWED",
           "MAX_HEADER_BYTES"]

MAGIC = b"RPSTATE\x01"
FORMAT = "ringpack-state"
VERSION = 1
MAX_HEADER_BYTES = 1 << 20        #: largest JSON header read [bytes]
MAX_FIELDS = 4096                 #: most fields (and record columns) a header may list
MAX_DIMS = 8                      #: most dimensions of an array field

#: Tuple fields: record type and the array field whose first dimension is the record count.
RECORDS = {"last_ring_outputs": (RingOutputs, "h0")}
#: Volumes [m³/m], films [m], counters and the time that can never be negative.
NONNEGATIVE = frozenset({"v_acc", "v_under", "liner_h", "v_consumed", "v_drained", "v_injected",
                         "v_initial", "e_fric", "step", "time", "v_short", "v_evaporated", "content"})
#: How far below 0 a NONNEGATIVE value may lie: the conservative liner updates leave films of
#: order -1e-19 m by rounding. [SI: m, m³/m]
ROUNDING = 1e-15
#: Fields with a fixed set of legal values.
ALLOWED = {"direction": (-1.0, 1.0)}
#: The only dtypes a header may name (little endian), with their item sizes [bytes].
DTYPES = {"<f8": 8, "<f4": 4, "<i8": 8, "<i4": 4, "<i2": 2, "|i1": 1, "<u8": 8, "<u4": 4, "<u2": 2,
          "|u1": 1, "|b1": 1}
_SCALARS = (((bool, np.bool_), "|b1"), ((int, np.integer), "<i8"), ((float, np.floating), "<f8"))
_PYTHON = {"|b1": bool, "<i8": int, "<f8": float}


class StateFormatError(InputError):
    """Bytes that are not a state of this solver, or not one this simulator can take."""


# ------------------------------------------------------------------ framing
def _plain(value):
    """numpy scalars in a header (values written from solver outputs) as Python numbers."""
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} cannot go into a state header")


def frame(magic: bytes, header: dict, body: bytes) -> bytes:
    """``magic | u32 LE header length | JSON header | body``."""
    text = json.dumps(header, separators=(",", ":"), default=_plain).encode("utf-8")
    return magic + struct.pack("<I", len(text)) + text + body


def unframe(data, magic: bytes, what: str) -> tuple[dict, memoryview]:
    """Split :func:`frame` output into (header, body); raise :class:`StateFormatError`.

    Parameters
    ----------
    data : bytes-like
        The serialized bytes.
    magic : bytes
        The 8 bytes the data must start with.
    what : str
        Name of the format for messages ("serialized FMU state").
    """
    view = memoryview(data).cast("B")
    if len(view) < len(magic) + 4 or bytes(view[:len(magic)]) != magic:
        raise StateFormatError(f"not a {what} of this project ({len(view)} bytes, "
                               f"{'too short' if len(view) < len(magic) + 4 else 'wrong magic'})")
    (n,) = struct.unpack_from("<I", view, len(magic))
    start = len(magic) + 4
    if n > MAX_HEADER_BYTES:
        raise StateFormatError(f"{what}: header length {n} bytes exceeds the limit of {MAX_HEADER_BYTES}")
    if start + n > len(view):
        raise StateFormatError(f"{what} is truncated: header length {n} bytes, {len(view) - start} follow")
    try:
        header = json.loads(bytes(view[start:start + n]).decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise StateFormatError(f"{what}: unreadable header ({type(exc).__name__}: {str(exc)[:120]})") from None
    if not isinstance(header, dict):
        raise StateFormatError(f"{what}: header is a {type(header).__name__}, not a JSON object")
    return header, view[start + n:]


# ------------------------------------------------------------------ encoding
def _scalar_dtype(value) -> str | None:
    for types, dtype in _SCALARS:
        if isinstance(value, types):
            return dtype
    return None


@functools.lru_cache(maxsize=None)
def _column_dtypes(record_type) -> dict:
    """``{column: dtype}`` of a NamedTuple from its annotations (bool, int or float)."""
    hints = typing.get_type_hints(record_type)
    return {name: {bool: "|b1", int: "<i8", float: "<f8"}.get(hints.get(name)) for name in record_type._fields}


def _column_dtype(record_type, name: str) -> str:
    dtype = _column_dtypes(record_type)[name]
    if dtype is None:
        raise TypeError(f"{record_type.__name__}.{name}: only bool, int or float columns can be serialized")
    return dtype


def _column(record_type, name: str, values: list) -> np.ndarray:
    dtype = _column_dtype(record_type, name)
    for v in values:
        if _scalar_dtype(v) != dtype:
            raise TypeError(f"{record_type.__name__}.{name} = {v!r} is not a {_PYTHON[dtype].__name__}")
    return np.asarray(values, dtype=dtype)


def encode_fields(state) -> tuple[list[dict], bytes]:
    """Field list (for the header) and body of a dataclass state.

    Raises
    ------
    TypeError
        A field of a kind the format does not carry (a new tuple field not in
        :data:`RECORDS`, an object array, a string...).
    """
    specs, parts = [], []
    for f in dataclasses.fields(state):
        value = getattr(state, f.name)
        if isinstance(value, np.ndarray):
            dtype = value.dtype.newbyteorder("<").str
            if dtype not in DTYPES:
                raise TypeError(f"state field {f.name}: dtype {value.dtype} cannot be serialized")
            specs.append({"name": f.name, "dtype": dtype, "shape": list(value.shape)})
            parts.append(np.ascontiguousarray(value, dtype=dtype).tobytes())
        elif isinstance(value, tuple):
            if f.name not in RECORDS:
                raise TypeError(f"state field {f.name} is a tuple: list its record type in "
                                "ringpack.state_codec.RECORDS")
            record_type = RECORDS[f.name][0]
            if not all(type(r) is record_type for r in value):
                raise TypeError(f"state field {f.name} holds records other than {record_type.__name__}")
            columns = []
            for j, name in enumerate(record_type._fields):
                col = _column(record_type, name, [r[j] for r in value])
                columns.append({"name": name, "dtype": col.dtype.str})
                parts.append(col.tobytes())
            specs.append({"name": f.name, "record": record_type.__name__, "count": len(value),
                          "columns": columns})
        elif value is None:
            specs.append({"name": f.name, "dtype": None, "shape": []})
        else:
            dtype = _scalar_dtype(value)
            if dtype is None:
                raise TypeError(f"state field {f.name}: {type(value).__name__} cannot be serialized")
            specs.append({"name": f.name, "dtype": dtype, "shape": []})
            parts.append(np.asarray(value, dtype=dtype).tobytes())
    return specs, b"".join(parts)


# ------------------------------------------------------------------ decoding
def _known_dtype(value) -> bool:
    return isinstance(value, str) and value in DTYPES


def _is_count(value) -> bool:
    return type(value) is int and 0 <= value


def declared_size(fields, what: str = "state") -> int:
    """Bytes a field list declares (checked for form only; no reference needed).

    Raises
    ------
    StateFormatError
        The list is not a list of field descriptions of this format.
    """
    if not isinstance(fields, list) or len(fields) > MAX_FIELDS:
        raise StateFormatError(f"{what}: the field list must be a list of at most {MAX_FIELDS} entries")
    total = 0
    for spec in fields:
        if not isinstance(spec, dict) or not isinstance(spec.get("name"), str):
            raise StateFormatError(f"{what}: field entry {str(spec)[:80]!r} is not a named field")
        if "record" in spec:
            columns, count = spec.get("columns"), spec.get("count")
            if not _is_count(count) or not isinstance(columns, list) or len(columns) > MAX_FIELDS:
                raise StateFormatError(f"{what}: field {spec['name'][:80]!r}: bad record count or columns")
            for col in columns:
                if not isinstance(col, dict) or col.get("dtype") not in DTYPES:
                    raise StateFormatError(f"{what}: field {spec['name'][:80]!r}: bad column {str(col)[:80]!r}")
                total += DTYPES[col["dtype"]] * count
            continue
        dtype, shape = spec.get("dtype"), spec.get("shape")
        if not isinstance(shape, list) or len(shape) > MAX_DIMS or not all(map(_is_count, shape)):
            raise StateFormatError(f"{what}: field {spec['name'][:80]!r}: bad shape {str(shape)[:80]}")
        if dtype is None:
            continue
        if not _known_dtype(dtype):
            raise StateFormatError(f"{what}: field {spec['name'][:80]!r}: dtype {str(dtype)[:20]!r} is not "
                                   f"one of {', '.join(DTYPES)}")
        total += DTYPES[dtype] * math.prod(shape)
    return total


def _check_values(name: str, values: np.ndarray) -> None:
    if values.dtype.kind == "f" and not np.all(np.isfinite(values)):
        raise StateFormatError(f"state field {name} is not finite (NaN or infinity)")
    if values.dtype.kind == "b" and values.size and values.view(np.uint8).max() > 1:
        raise StateFormatError(f"state field {name}: a boolean byte is neither 0 nor 1")
    if name in NONNEGATIVE and values.size and values.min() < -ROUNDING:
        raise StateFormatError(f"state field {name} is negative ({float(values.min())!r}); it must be >= 0")
    if name in ALLOWED and not np.all(np.isin(values, ALLOWED[name])):
        raise StateFormatError(f"state field {name} is not one of {ALLOWED[name]}")


class _Body:
    """The body, read front to back with numpy.frombuffer; sizes come from the caller."""

    def __init__(self, body):
        self.view, self.pos = memoryview(body).cast("B"), 0

    def take(self, name: str, dtype: str, shape: tuple) -> np.ndarray:
        n = math.prod(shape)
        size = DTYPES[dtype] * n
        if self.pos + size > len(self.view):
            raise StateFormatError(f"state is truncated: field {name} needs {size} bytes, "
                                   f"{len(self.view) - self.pos} are left")
        out = np.frombuffer(self.view, dtype=dtype, count=n, offset=self.pos).reshape(shape)
        self.pos += size
        out = out.astype(out.dtype.newbyteorder("="), copy=True)
        _check_values(name, out)
        return out


def _expect(spec, name: str, keys: dict, what: str) -> None:
    got = {k: spec.get(k) for k in keys}
    if got != keys or set(spec) != set(keys) | {"name"}:
        raise StateFormatError(f"{what}: field {name}: {json.dumps(spec)[:160]} does not match this "
                               f"simulator's {json.dumps({'name': name, **keys})[:160]}")


def decode_fields(fields, body, reference, what: str = "state"):
    """Rebuild a state of ``type(reference)`` from a field list and body, checked against ``reference``.

    Parameters
    ----------
    fields : list
        The header's field list (:func:`encode_fields`).
    body : bytes-like
        The field bytes, exactly.
    reference : dataclass instance
        The state the reading simulator holds now: fixes the fields, dtypes,
        shapes, scalar kinds and record counts that are accepted.

    Raises
    ------
    StateFormatError
        Naming the first field that does not match, is truncated, not finite or out of range.
    """
    declared = declared_size(fields, what)
    if declared != len(memoryview(body).cast("B")):
        raise StateFormatError(f"{what}: the fields declare {declared} bytes, the body has "
                               f"{len(memoryview(body).cast('B'))}")
    ref_fields = dataclasses.fields(reference)
    names = [spec["name"] for spec in fields]
    if names != [f.name for f in ref_fields]:
        raise StateFormatError(f"{what}: fields {', '.join(n[:40] for n in names[:40])} do not match this "
                               f"simulator's {', '.join(f.name for f in ref_fields)}")
    reader, values = _Body(body), {}
    for spec, f in zip(fields, ref_fields):
        ref = getattr(reference, f.name)
        if isinstance(ref, np.ndarray):
            dtype = ref.dtype.newbyteorder("<").str
            _expect(spec, f.name, {"dtype": dtype, "shape": list(ref.shape)}, what)
            values[f.name] = reader.take(f.name, dtype, ref.shape)
        elif isinstance(ref, tuple):
            values[f.name] = _decode_records(spec, f.name, reference, reader, what)
        elif ref is None:
            _expect(spec, f.name, {"dtype": None, "shape": []}, what)
            values[f.name] = None
        else:
            dtype = _scalar_dtype(ref)
            _expect(spec, f.name, {"dtype": dtype, "shape": []}, what)
            values[f.name] = _PYTHON[dtype](reader.take(f.name, dtype, ())[()])
    return type(reference)(**values)


def _decode_records(spec, name: str, reference, reader: _Body, what: str) -> tuple:
    record_type, count_field = RECORDS[name]
    n = getattr(reference, count_field).shape[0]
    columns = [{"name": c, "dtype": _column_dtype(record_type, c)} for c in record_type._fields]
    count = spec.get("count")
    if count not in (0, n) or type(count) is not int:
        raise StateFormatError(f"{what}: field {name} holds {str(count)[:20]} records, expected 0 or {n}")
    _expect(spec, name, {"record": record_type.__name__, "count": count, "columns": columns}, what)
    cols = [reader.take(f"{name}.{c['name']}", c["dtype"], (count,)).tolist() for c in columns]
    return tuple(record_type(*row) for row in zip(*cols))


# ------------------------------------------------------------------ whole states
def state_to_bytes(state) -> bytes:
    """A dataclass state as bytes (see the module docstring)."""
    fields, body = encode_fields(state)
    header = {"format": FORMAT, "version": VERSION, "solver_version": __version__,
              "type": type(state).__name__, "fields": fields}
    return frame(MAGIC, header, body)


def check_header(header: dict, type_name: str, what: str) -> None:
    """Format, version, solver version and state type of a header; raise :class:`StateFormatError`."""
    for key, want in (("format", FORMAT), ("version", VERSION), ("solver_version", __version__),
                      ("type", type_name)):
        if header.get(key) != want:
            raise StateFormatError(f"{what}: {key} is {str(header.get(key))[:80]!r}, this solver "
                                   f"reads {want!r}")


def state_from_bytes(data, reference):
    """Inverse of :func:`state_to_bytes`, checked against ``reference`` (see :func:`decode_fields`)."""
    what = "serialized solver state"
    header, body = unframe(data, MAGIC, what)
    check_header(header, type(reference).__name__, what)
    return decode_fields(header.get("fields"), body, reference, what)
