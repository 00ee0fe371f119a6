"""JSON schemas (jsonschema, draft 2020-12) and JSON encoding of the recorded channels.

One schema per kind of message: channels with the same fields (the rings)
share one. The schemas follow what the open-source Foxglove Studio and
Lichtblick JSON-schema parsers accept (``tests/twin/foxglove_rules.py``
checks it): every property has one plain ``type`` (``number``, ``integer``,
``boolean``, ``string``, ``object`` with ``properties``, ``array`` with typed
``items``), never a list of types.

Non-finite numbers
------------------
JSON has no NaN or infinity. A Real field whose value is not finite is left
out of the message, and the message's ``nonfinite`` array names it with its
value: ``"x_cav=nan"``, ``"p_max=inf"``, ``"F_fric=-inf"``. An array field
with any non-finite element is left out as a whole and given there in full,
``"h=[1e-06,nan,2e-06]"``. A plot panel shows a gap there; :func:`decode`
puts the values back. Real fields are therefore not ``required``; Integer and
Boolean fields (always finite) are, as JSON integers and booleans.
"""
from __future__ import annotations

import json
import math
import re

import orjson

from .cycles import CYCLE_FIELDS
from .system import Channel, Field

__all__ = ["channel_schema", "schema_name", "cycle_schema", "grid_schema", "LOG_SCHEMA", "encode", "decode",
           "JSON_SCHEMA_DRAFT", "NONFINITE", "described"]

JSON_SCHEMA_DRAFT = "https://json-schema.org/draft/2020-12/schema"
#: The field listing the non-finite values of a message (see the module docstring).
NONFINITE = "nonfinite"
_TYPES = {"Real": "number", "Integer": "integer", "Boolean": "boolean"}
_NONFINITE_PROPERTY = {
    "type": "array", "items": {"type": "string"},
    "description": "fields left out because their value is not finite (JSON has no NaN or infinity), as "
                   "name=value: x_cav=nan, p_max=inf; an array with a non-finite element as h=[1e-06,nan]",
}
_TIME = {"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0},
                                          "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}}

#: Foxglove's Log message (shown by Foxglove's Log panel); FMU warnings/errors and the run outcome.
LOG_SCHEMA = {
    "$schema": JSON_SCHEMA_DRAFT,
    "title": "foxglove.Log",
    "description": "A log message",
    "type": "object",
    "properties": {
        "timestamp": dict(_TIME, description="log time of the message"),
        "level": {"type": "integer", "description": "1 DEBUG, 2 INFO, 3 WARNING, 4 ERROR, 5 FATAL",
                  "minimum": 0, "maximum": 5},
        "message": {"type": "string"},
        "name": {"type": "string", "description": "source: FMU instance or 'twin'"},
        "file": {"type": "string"},
        "line": {"type": "integer", "minimum": 0},
    },
    "required": ["timestamp", "level", "message", "name", "file", "line"],
}


def schema_name(topic: str) -> str:
    """``/ringpack/ring3`` -> ``twin.ringpack.ring`` (ring channels share a schema)."""
    return "twin" + re.sub(r"\d+$", "", topic).replace("/", ".")


def described(text: str, unit: str) -> str:
    """``text`` ending with its unit in brackets, once: ``"Film [m]"`` stays, ``"Film"`` -> ``"Film [m]"``."""
    text = text.strip()
    unit = unit or "-"
    if text.endswith(f"[{unit}]") or (unit in ("-", "1") and (text.endswith("[-]") or text.endswith("[1]"))):
        return text
    return f"{text} [{unit}]".strip()


def _property(f: Field) -> dict:
    desc = described(f.description, f.unit)
    if f.is_array:
        return {"type": "array", "items": {"type": _TYPES[f.type]}, "minItems": len(f.variables),
                "maxItems": len(f.variables), "description": desc}
    return {"type": _TYPES[f.type], "description": desc}


def channel_schema(channel: Channel) -> dict:
    """The jsonschema of one channel's messages (each description ends with the unit, once).

    Constant fields (parameters, read once) are not in the messages: they are in the
    channel's metadata (``constants``).
    """
    fields = [f for f in channel.fields if not f.constant]
    props = {f.name: _property(f) for f in fields}
    props[NONFINITE] = _NONFINITE_PROPERTY
    return {"$schema": JSON_SCHEMA_DRAFT, "title": schema_name(channel.topic), "type": "object",
            "properties": props, "required": [f.name for f in fields if f.type != "Real"],
            "additionalProperties": False}


#: Types of the ``/cycle`` fields that are not Real numbers.
_CYCLE_TYPES = {"complete": "boolean", "film_ring": "integer"}


def cycle_schema() -> dict:
    """The jsonschema of ``/cycle`` (per-cycle summary) messages."""
    props = {name: {"type": _CYCLE_TYPES.get(name, "number"), "description": described(desc, unit)}
             for name, unit, desc in CYCLE_FIELDS}
    props[NONFINITE] = _NONFINITE_PROPERTY
    return {"$schema": JSON_SCHEMA_DRAFT, "title": "twin.cycle", "type": "object", "properties": props,
            "required": [name for name in _CYCLE_TYPES], "additionalProperties": False}


def grid_schema() -> dict:
    """``foxglove.Grid`` (Foxglove's schema, JSON encoding: ``data`` in base64): the Grid of a channel."""
    vector = {"type": "object", "properties": {a: {"type": "number"} for a in "xyz"}}
    quaternion = {"type": "object", "properties": {a: {"type": "number"} for a in "xyzw"}}
    numeric = {"description": "numeric type of the field (7 = FLOAT32)",
               "oneOf": [{"title": t, "const": i} for i, t in enumerate(
                   ("UNKNOWN", "UINT8", "INT8", "UINT16", "INT16", "UINT32", "INT32", "FLOAT32", "FLOAT64"))]}
    return {
        "$schema": JSON_SCHEMA_DRAFT, "title": "foxglove.Grid", "description": "A 2D grid of data",
        "type": "object",
        "properties": {
            "timestamp": dict(_TIME, description="log time of the grid"),
            "frame_id": {"type": "string", "description": "frame of reference"},
            "pose": {"type": "object", "description": "origin of the grid's corner; the grid lies in its x-y plane",
                     "properties": {"position": vector, "orientation": quaternion}},
            "column_count": {"type": "integer", "minimum": 0, "description": "number of grid columns"},
            "cell_size": {"type": "object", "description": "size of one cell along x and y [m]",
                          "properties": {"x": {"type": "number"}, "y": {"type": "number"}}},
            "row_stride": {"type": "integer", "minimum": 0, "description": "bytes between rows in data"},
            "cell_stride": {"type": "integer", "minimum": 0, "description": "bytes between cells in a row"},
            "fields": {"type": "array", "description": "fields in data",
                       "items": {"type": "object", "properties": {
                           "name": {"type": "string"}, "offset": {"type": "integer", "minimum": 0},
                           "type": numeric}}},
            "data": {"type": "string", "contentEncoding": "base64",
                     "description": "cell data, row-major (y-major), little-endian"},
        },
        "required": ["timestamp", "frame_id", "pose", "column_count", "cell_size", "row_stride", "cell_stride",
                     "fields", "data"],
    }


def _text(value: float) -> str:
    return repr(float(value))


def _finite_only(message: dict) -> dict:
    """``message`` with its non-finite values moved into the ``nonfinite`` field."""
    out, told = {}, []
    for k, v in message.items():
        if isinstance(v, float) and not math.isfinite(v):
            told.append(f"{k}={_text(v)}")
        elif isinstance(v, list) and not all(math.isfinite(x) for x in v if isinstance(x, float)):
            told.append(f"{k}=[{','.join(_text(x) for x in v)}]")
        else:
            out[k] = v
    out[NONFINITE] = told
    return out


_ENCODER = json.JSONEncoder(allow_nan=False, separators=(",", ":"))


def encode(message: dict) -> bytes:
    """JSON bytes of ``message``; non-finite values go to ``nonfinite`` (see the module docstring).

    orjson first (about ten times faster than the standard library's encoder, so
    the writer keeps up with the simulation at any real-time factor); it writes
    NaN and infinities as ``null`` and refuses types it does not know (numpy
    scalars), so a message whose orjson text holds ``null`` at all, or that it
    refuses, is encoded by the standard library's encoder as before. Both write
    the shortest text that reads back as the same float.
    """
    try:
        data = orjson.dumps(message)
    except TypeError:
        data = b"null"
    if b"null" not in data:
        return data
    try:
        return _ENCODER.encode(message).encode()
    except ValueError:
        return _ENCODER.encode(_finite_only(message)).encode()


def _value(text: str):
    if text.startswith("["):
        return [float(x) for x in text[1:-1].split(",") if x]
    return float(text)


def decode(data: bytes) -> dict:
    """Inverse of :func:`encode`: the non-finite values back in place (also ``null`` of older files -> NaN)."""
    message = json.loads(data)
    for entry in message.pop(NONFINITE, ()):
        name, _, text = entry.partition("=")
        message[name] = _value(text)
    for k, v in message.items():
        if v is None:
            message[k] = math.nan
        elif isinstance(v, list) and any(x is None for x in v):
            message[k] = [math.nan if x is None else x for x in v]
    return message
