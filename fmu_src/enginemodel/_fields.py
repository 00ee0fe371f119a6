"""Parameter tables shared by the engine and lubricator parameter sets.

Every parameter is declared once as a :class:`Field`: its SI name (the dataclass
field and the FMU parameter), the TOML table and key that hold it in a model
file (the key states the file unit, e.g. ``bore_m``, ``N_MCR_rpm``), the unit
conversion file -> SI, the default, and the allowed range in SI.  The same
table drives TOML loading, validation, the flat FMU parameter list and the
interface listing, so a range or a description is never written twice.

Validation messages name where the value came from: the file, the TOML key and
the allowed range in file units; or, for values given directly (constructor,
FMU parameter), the SI name and the range in SI.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

from ringpack.errors import ModelFileError
from ringpack.filelimits import MAX_MODEL_BYTES, parse_toml, read_text

__all__ = ["Field", "FILE_UNITS", "check_value", "read_toml_fields", "load_fields", "flat_items",
           "unflatten", "validator"]

#: File unit -> (scale, offset) with ``SI = file * scale + offset``.
FILE_UNITS: dict[str, tuple[float, float]] = {
    "": (1.0, 0.0),
    "m": (1.0, 0.0),
    "s": (1.0, 0.0),
    "deg": (math.pi / 180.0, 0.0),
    "rpm": (2.0 * math.pi / 60.0, 0.0),
    "MPa": (1.0e6, 0.0),
    "MW": (1.0e6, 0.0),
    "C": (1.0, 273.15),
}

#: Value kinds a field may have.
KINDS = ("float", "int", "bool", "str", "floats", "ints")


@dataclass(frozen=True)
class Field:
    """One parameter: SI name, model-file location, unit conversion, default and range.

    Parameters
    ----------
    name : str
        SI name: the dataclass field and the FMU parameter. [-]
    section : str
        TOML table holding the key ("" = top level). [-]
    key : str
        TOML key; its suffix states the file unit. [-]
    unit : str
        SI unit of the field ("-" for dimensionless). [-]
    description : str
        One line, ending with the SI unit in brackets. [-]
    default : object
        Default value in SI (the 4T50ME-X set). [SI]
    minimum, maximum : float or None
        Allowed closed range in SI; None = unbounded. [SI]
    file_unit : str
        Key of :data:`FILE_UNITS` converting the file value to SI. [-]
    kind : str
        One of :data:`KINDS`. [-]
    choices : tuple of str
        Legal values of a ``str`` field. [-]
    """

    name: str
    section: str
    key: str
    unit: str
    description: str
    default: Any
    minimum: float | None = None
    maximum: float | None = None
    file_unit: str = ""
    kind: str = "float"
    choices: tuple[str, ...] = ()

    def to_si(self, value: float) -> float:
        """Convert a file value to SI. [SI]"""
        scale, offset = FILE_UNITS[self.file_unit]
        return value * scale + offset

    def to_file(self, value: float) -> float:
        """Convert an SI value to the file unit. [file unit]"""
        scale, offset = FILE_UNITS[self.file_unit]
        return (value - offset) / scale

    @property
    def location(self) -> str:
        """``[section] key`` as written in the model file. [-]"""
        return f"[{self.section}] {self.key}" if self.section else self.key


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _range_text(field: Field, in_file_units: bool) -> str:
    conv = field.to_file if in_file_units else (lambda v: v)
    lo = "-inf" if field.minimum is None else _fmt(conv(field.minimum))
    hi = "inf" if field.maximum is None else _fmt(conv(field.maximum))
    unit = field.file_unit if in_file_units else ("" if field.unit == "-" else field.unit)
    return f"[{lo}, {hi}]{(' ' + unit) if unit else ''}"


def check_value(field: Field, value: Any, where: str, in_file_units: bool = False) -> Any:
    """Type- and range-check one value; return it in SI (tuples for list kinds).

    Parameters
    ----------
    field : Field
        The parameter's declaration.
    value : object
        The value, in file units when ``in_file_units`` else in SI.
    where : str
        Prefix of the error message: the file path or the class name. [-]
    in_file_units : bool
        True when ``value`` comes from a model file (convert, report the TOML key).

    Raises
    ------
    ModelFileError
        Wrong type, not finite, outside the allowed range or not a legal choice.
    """
    label = field.location if in_file_units else field.name
    if field.kind == "bool":
        if not isinstance(value, bool):
            raise ModelFileError(f"{where}: {label} must be true or false, got {value!r}")
        return value
    if field.kind == "str":
        if not isinstance(value, str) or (field.choices and value not in field.choices):
            raise ModelFileError(f"{where}: {label} must be one of {list(field.choices)}, got {value!r}")
        return value
    if field.kind in ("floats", "ints"):
        if not isinstance(value, (list, tuple)) or len(value) == 0:
            raise ModelFileError(f"{where}: {label} must be a non-empty list, got {value!r}")
        scalar = Field(**{**field.__dict__, "kind": field.kind[:-1]})
        return tuple(check_value(scalar, v, where, in_file_units) for v in value)
    integer = field.kind == "int"
    ok_types = (int,) if integer else (int, float)
    if isinstance(value, bool) or not isinstance(value, ok_types):
        if integer and isinstance(value, float) and value.is_integer() and not in_file_units:
            value = int(value)  # FMU integer parameters may arrive as floats
        else:
            kind = "an integer" if integer else "a number"
            raise ModelFileError(f"{where}: {label} must be {kind}, got {value!r}")
    if integer:
        si = int(value)
    else:
        si = float(field.to_si(float(value))) if in_file_units else float(value)
    if not integer and not math.isfinite(si):
        raise ModelFileError(f"{where}: {label} must be finite, got {value!r}")
    if (field.minimum is not None and si < field.minimum) or (field.maximum is not None and si > field.maximum):
        unit = field.file_unit if in_file_units else ("" if field.unit == "-" else field.unit)
        raise ModelFileError(
            f"{where}: {label} = {_fmt(value)}{(' ' + unit) if unit else ''} is outside the allowed range "
            f"{_range_text(field, in_file_units)}"
        )
    return si


def read_toml_fields(path: str | Path, fields: tuple[Field, ...]) -> dict[str, Any]:
    """Read a model file and return ``{field name: SI value}`` for the keys present.

    Keys that are absent take the field default later (a file may state only what
    differs from the 4T50ME-X set); unknown tables or keys are errors.

    Raises
    ------
    ModelFileError
        Missing/unreadable file, TOML syntax error, unknown key, bad value.
    """
    path = Path(path)
    try:
        text = read_text(path, MAX_MODEL_BYTES)
    except FileNotFoundError:
        raise ModelFileError(f"{path}: model file not found") from None
    except (OSError, ValueError) as exc:
        raise ModelFileError(f"{path}: cannot read model file: {exc}") from None
    data = parse_toml(text, str(path))
    by_location = {(f.section, f.key): f for f in fields}
    sections = {f.section for f in fields if f.section}
    values: dict[str, Any] = {}

    def take(section: str, key: str, value: Any) -> None:
        field = by_location.get((section, key))
        if field is None:
            allowed = sorted(f.key for f in fields if f.section == section)
            where = f"[{section}] {key}" if section else key
            raise ModelFileError(f"{path}: unknown key {where}; allowed keys here: {allowed}")
        values[field.name] = check_value(field, value, str(path), in_file_units=True)

    for key, value in data.items():
        if isinstance(value, dict):
            if key not in sections:
                raise ModelFileError(f"{path}: unknown table [{key}]; allowed tables: {sorted(sections)}")
            for sub_key, sub_value in value.items():
                take(key, sub_key, sub_value)
        else:
            take("", key, value)
    return values


def flat_items(fields: tuple[Field, ...], values: Mapping[str, Any]) -> list[tuple[str, Field, Any]]:
    """Flatten list parameters to scalar ``name[k]`` entries (k 1-based) for the FMU.

    Returns
    -------
    list of (flat name, field, SI value)
    """
    items: list[tuple[str, Field, Any]] = []
    for f in fields:
        v = values[f.name]
        if f.kind in ("floats", "ints"):
            items.extend((f"{f.name}[{k + 1}]", f, x) for k, x in enumerate(v))
        else:
            items.append((f.name, f, v))
    return items


def unflatten(fields: tuple[Field, ...], base: Mapping[str, Any], overrides: Mapping[str, Any],
              where: str) -> dict[str, Any]:
    """Apply flat overrides (``name`` or ``name[k]``) to ``base``; return new field values.

    Raises
    ------
    ModelFileError
        Unknown name or index out of range.
    """
    out = dict(base)
    by_name: dict[str, Field] = {f.name: f for f in fields}
    for flat, value in overrides.items():
        name, _, index = flat.partition("[")
        field = by_name.get(name)
        if field is None:
            raise ModelFileError(f"{where}: unknown parameter {flat!r}")
        if index:
            if field.kind not in ("floats", "ints"):
                raise ModelFileError(f"{where}: parameter {name!r} is not a list, got {flat!r}")
            k = int(index.rstrip("]")) - 1
            current = list(out[name])
            if not 0 <= k < len(current):
                raise ModelFileError(f"{where}: {flat!r} index outside 1..{len(current)}")
            current[k] = value
            out[name] = tuple(current)
        else:
            out[name] = value
    return out


def validator(fields: tuple[Field, ...], cross_check: Callable[[Mapping[str, Any], Callable[[str], str]], str | None]):
    """Return ``validate(obj)`` for a frozen dataclass's ``__post_init__``.

    It range-checks each field in SI (normalising ints and tuples in place) and
    then runs ``cross_check(values, label)``, which returns an error text or
    None; ``label(name)`` renders ``"name = value unit"``.
    """
    by_name = {f.name: f for f in fields}

    def validate(obj: Any) -> None:
        where = type(obj).__name__
        values = {}
        for f in fields:
            v = check_value(f, getattr(obj, f.name), where)
            object.__setattr__(obj, f.name, v)
            values[f.name] = v

        def label(name: str) -> str:
            unit = "" if by_name[name].unit == "-" else f" {by_name[name].unit}"
            return f"{name} = {values[name]!r}{unit}"

        error = cross_check(values, label)
        if error:
            raise ModelFileError(f"{where}: {error}")

    return validate


def load_fields(path: str | Path, fields: tuple[Field, ...],
                cross_check: Callable[[Mapping[str, Any], Callable[[str], str]], str | None]) -> dict[str, Any]:
    """Read a model file, fill absent keys with defaults, cross-check with file labels.

    Returns
    -------
    dict
        ``{field name: SI value}`` for every field, ready for the dataclass.

    Raises
    ------
    ModelFileError
        Naming the file, the TOML key(s) and the allowed range or constraint.
    """
    values = {f.name: f.default for f in fields}
    values.update(read_toml_fields(path, fields))
    by_name = {f.name: f for f in fields}

    def label(name: str) -> str:
        f = by_name[name]
        v = values[name]
        shown = _fmt(f.to_file(v)) if f.kind == "float" else repr(v)
        return f"{f.location} = {shown}{(' ' + f.file_unit) if f.file_unit and f.kind == 'float' else ''}"

    error = cross_check(values, label)
    if error:
        raise ModelFileError(f"{path}: {error}")
    return values
