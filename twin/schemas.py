"""JSON schemas (jsonschema, draft 2020-12) and JSON encoding of the recorded channels.

One schema per kind of message: channels with the same fields (the rings)
share one. Non-finite numbers are written as ``null`` (JSON has no NaN) and
the schema allows it; readers turn ``null`` back into NaN.
"""
from __future__ import annotations

import json
import math
import re

from .cycles import CYCLE_FIELDS
from .system import Channel

__all__ = ["channel_schema", "schema_name", "cycle_schema", "LOG_SCHEMA", "encode", "decode",
           "JSON_SCHEMA_DRAFT"]

JSON_SCHEMA_DRAFT = "https://json-schema.org/draft/2020-12/schema"
_TYPES = {"Real": ["number", "null"], "Integer": "integer", "Boolean": "boolean"}

#: Foxglove's Log message (shown by Foxglove's Log panel); FMU warnings/errors and the run outcome.
LOG_SCHEMA = {
    "$schema": JSON_SCHEMA_DRAFT,
    "title": "foxglove.Log",
    "description": "A log message",
    "type": "object",
    "properties": {
        "timestamp": {"type": "object", "description": "simulation time of the message",
                      "properties": {"sec": {"type": "integer", "minimum": 0},
                                     "nsec": {"type": "integer", "minimum": 0}}},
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


def channel_schema(channel: Channel) -> dict:
    """The jsonschema of one channel's messages (units in the descriptions)."""
    props = {}
    for f in channel.fields:
        desc = f"{f.description} [{f.unit or '-'}]".strip()
        item = {"type": _TYPES[f.type], "description": desc}
        if f.is_array:
            props[f.name] = {"type": "array", "items": {"type": _TYPES[f.type]}, "minItems": len(f.variables),
                             "maxItems": len(f.variables), "description": desc}
        else:
            props[f.name] = item
    return {"$schema": JSON_SCHEMA_DRAFT, "title": schema_name(channel.topic), "type": "object",
            "properties": props, "required": [f.name for f in channel.fields],
            "additionalProperties": False}


def cycle_schema() -> dict:
    """The jsonschema of ``/cycle`` (per-cycle summary) messages."""
    props = {}
    for name, unit, desc in CYCLE_FIELDS:
        typ = "boolean" if name == "complete" else ["number", "null"]
        props[name] = {"type": typ, "description": f"{desc} [{unit}]"}
    return {"$schema": JSON_SCHEMA_DRAFT, "title": "twin.cycle", "type": "object", "properties": props,
            "required": [name for name, _, _ in CYCLE_FIELDS], "additionalProperties": False}


def _clean(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, list):
        return [_clean(v) for v in value]
    return value


_ENCODER = json.JSONEncoder(allow_nan=False, separators=(",", ":"))


def encode(message: dict) -> bytes:
    """JSON bytes of ``message``; NaN and infinities become ``null``."""
    try:
        return _ENCODER.encode(message).encode()
    except ValueError:
        return json.dumps({k: _clean(v) for k, v in message.items()}, separators=(",", ":")).encode()


def decode(data: bytes) -> dict:
    """Inverse of :func:`encode` (``null`` -> NaN)."""
    message = json.loads(data)
    for k, v in message.items():
        if v is None:
            message[k] = math.nan
        elif isinstance(v, list) and any(x is None for x in v):
            message[k] = [math.nan if x is None else x for x in v]
    return message
