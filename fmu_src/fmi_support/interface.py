"""The interface listing: one tuple of :class:`Variable` drives an FMU.

An FMU of this project lists its interface once, as data: name, causality,
type, unit, description, start and range of every variable.  The value
reference of a variable is its position in the tuple.  The same tuple is used
to register the variables with pythonfmu (:mod:`fmi_support.slave`), to write
the modelDescription (:mod:`fmi_support.xmldesc`) and to check inputs and
parameters against their ranges at run time.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .units import DIMENSIONLESS, check_unit

__all__ = ["Variable", "real_input", "real_output", "parameter", "string_parameter",
           "validate_interface", "TYPES", "CAUSALITIES"]

TYPES = ("Real", "Integer", "Boolean", "String")
CAUSALITIES = ("input", "output", "parameter", "calculatedParameter", "local")


@dataclass(frozen=True)
class Variable:
    """One FMI scalar variable.

    Parameters
    ----------
    name : str
        FMI name, structured convention (``ring[2].h_min``).
    causality : str
        One of :data:`CAUSALITIES`.
    type : str
        One of :data:`TYPES`.
    unit : str
        Unit, a key of :data:`fmi_support.units.UNITS`; ``"-"`` for non-Real variables. [-]
    description : str
        Text without the unit; :attr:`text` appends ``[unit]``.
    start : float or int or bool or str or None
        Start value (required for inputs and parameters).
    min, max : float or None
        Allowed range (Real and Integer); inputs and parameters outside it are rejected. [unit]
    nominal : float or None
        Nominal magnitude (Real), for importers' scaling. [unit]
    variability : str or None
        FMI variability; None picks the default for the causality and type.
    """

    name: str
    causality: str
    type: str = "Real"
    unit: str = DIMENSIONLESS
    description: str = ""
    start: float | int | bool | str | None = None
    min: float | None = None
    max: float | None = None
    nominal: float | None = None
    variability: str | None = None

    @property
    def text(self) -> str:
        """Description ending with the unit in brackets, e.g. ``"Bore diameter [m]"``."""
        tail = f"[{self.unit}]"
        body = self.description.strip()
        return body if body.endswith(tail) else f"{body} {tail}".strip()

    @property
    def fmi_variability(self) -> str:
        """Variability written to the XML."""
        if self.variability is not None:
            return self.variability
        if self.causality in ("parameter", "calculatedParameter"):
            return "fixed"
        return "continuous" if self.type == "Real" else "discrete"

    def out_of_range(self, value) -> str | None:
        """Why ``value`` is not acceptable for this variable, or None if it is."""
        if self.type in ("Real", "Integer"):
            v = float(value)
            if not math.isfinite(v):
                return f"{self.name} must be finite, got {v!r} {self.unit}"
            if (self.min is not None and v < self.min) or (self.max is not None and v > self.max):
                return (f"{self.name} = {v:.9g} {self.unit} is outside its range "
                        f"[{_fmt(self.min)}, {_fmt(self.max)}] {self.unit}")
        return None


def _fmt(x: float | None) -> str:
    return "-inf" if x is None else f"{x:.9g}"


def real_input(name, unit, description, start, min=None, max=None, nominal=None) -> Variable:
    """An input of type Real with start value and range."""
    return Variable(name, "input", "Real", unit, description, float(start),
                    None if min is None else float(min), None if max is None else float(max),
                    None if nominal is None else float(nominal))


def real_output(name, unit, description, nominal=None) -> Variable:
    """An output of type Real (initial = calculated, so no start value)."""
    return Variable(name, "output", "Real", unit, description,
                    nominal=None if nominal is None else float(nominal))


def parameter(name, unit, description, start, min=None, max=None) -> Variable:
    """A fixed parameter; its FMI type follows the Python type of ``start``.

    ``bool`` gives Boolean, ``int`` gives Integer, ``float`` gives Real, ``str`` gives String.
    """
    if isinstance(start, bool):
        return Variable(name, "parameter", "Boolean", DIMENSIONLESS, description, start)
    if isinstance(start, int):
        return Variable(name, "parameter", "Integer", DIMENSIONLESS, description, int(start),
                        None if min is None else int(math.ceil(min)),
                        None if max is None else int(math.floor(max)))
    if isinstance(start, str):
        return string_parameter(name, description, start)
    return Variable(name, "parameter", "Real", unit, description, float(start),
                    None if min is None else float(min), None if max is None else float(max))


def string_parameter(name, description, start="") -> Variable:
    """A fixed String parameter (e.g. a model file path)."""
    return Variable(name, "parameter", "String", DIMENSIONLESS, description, str(start))


def validate_interface(variables: tuple[Variable, ...]) -> tuple[Variable, ...]:
    """Check an interface listing; return it unchanged or raise ``ValueError``.

    Checks: unique names, known type/causality, units defined (Real) or ``-``
    (others), a start value on inputs and parameters and none on outputs, start
    values inside their ranges, and a non-empty description.
    """
    seen = set()
    for v in variables:
        if v.name in seen:
            raise ValueError(f"variable {v.name!r} is listed twice")
        seen.add(v.name)
        if v.type not in TYPES or v.causality not in CAUSALITIES:
            raise ValueError(f"variable {v.name!r}: bad type {v.type!r} or causality {v.causality!r}")
        check_unit(v.unit, v.name)
        if v.type != "Real" and v.unit != DIMENSIONLESS:
            raise ValueError(f"variable {v.name!r}: only Real variables carry a unit")
        if not v.description.strip():
            raise ValueError(f"variable {v.name!r} has no description")
        needs_start = v.causality in ("input", "parameter")
        if needs_start and v.start is None:
            raise ValueError(f"variable {v.name!r} ({v.causality}) needs a start value")
        if v.causality == "output" and v.start is not None:
            raise ValueError(f"output {v.name!r} is calculated and must not have a start value")
        if v.start is not None and (why := v.out_of_range(v.start)):
            raise ValueError(f"start value: {why}")
    return tuple(variables)
