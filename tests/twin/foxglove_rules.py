"""What the open-source Foxglove Studio / Lichtblick JSON-schema parser accepts, as a checker.

Written from the rules of ``parseJsonSchema`` in Lichtblick's
``packages/mcap-support`` (the parser Foxglove Studio's open-source releases
and Lichtblick share), which turns a channel's jsonschema into the field list
its panels (Plot, Raw Messages, 3D) offer:

- the root and every nested object has ``"type": "object"`` and a
  ``properties`` table;
- a property is either ``oneOf`` alternatives that all carry a numeric
  ``const`` (an enumeration), or has one ``type`` that is the *string*
  ``boolean``, ``string`` (no ``contentEncoding``, or ``base64``), ``number``,
  ``integer``, ``object`` (recursively) or ``array``;
- an array's ``items`` has one ``type``: ``boolean``, ``string`` (without
  ``contentEncoding``), ``number``, ``integer`` or ``object`` (recursively).

Anything else -- a list of types such as ``["number", "null"]``, ``"null"``,
no type -- makes the parser throw "Unsupported type", and the channel's fields
are then unknown to the panels. :func:`problems` lists every such place.
"""
from __future__ import annotations

__all__ = ["problems"]

_SCALARS = ("boolean", "number", "integer")


def _object(schema, path: str, out: list[str]) -> None:
    if schema.get("type") != "object":
        out.append(f"{path or '<root>'}: expected \"type\": \"object\", got {schema.get('type')!r}")
        return
    props = schema.get("properties")
    if not isinstance(props, dict):
        out.append(f"{path or '<root>'}: an object needs a properties table")
        return
    for name, field in props.items():
        _property(field, f"{path}.{name}" if path else name, out)


def _property(field, path: str, out: list[str]) -> None:
    if not isinstance(field, dict):
        out.append(f"{path}: a property must be a schema object, got {field!r}")
        return
    if isinstance(field.get("oneOf"), list):
        if not all(isinstance(alt, dict) and isinstance(alt.get("const"), (int, float)) for alt in field["oneOf"]):
            out.append(f"{path}: oneOf alternatives must have number values")
        return
    kind = field.get("type")
    if kind in _SCALARS:
        return
    if kind == "string":
        if field.get("contentEncoding") not in (None, "base64"):
            out.append(f"{path}: unsupported contentEncoding {field['contentEncoding']!r}")
        return
    if kind == "object":
        _object(field, path, out)
        return
    if kind == "array":
        items = field.get("items")
        item_kind = items.get("type") if isinstance(items, dict) else None
        if item_kind in _SCALARS:
            return
        if item_kind == "string":
            if items.get("contentEncoding") is not None:
                out.append(f"{path}[]: unsupported contentEncoding for an array item")
            return
        if item_kind == "object":
            _object(items, f"{path}[]", out)
            return
        out.append(f"{path}[]: unsupported type {item_kind!r} for an array item")
        return
    out.append(f"{path}: unsupported type {kind!r}")


def problems(schema: dict) -> list[str]:
    """Every place where the Foxglove/Lichtblick parser would reject ``schema`` (empty: accepted)."""
    out: list[str] = []
    _object(schema, "", out)
    return out
