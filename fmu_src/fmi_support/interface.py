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
from decimal import ROUND_HALF_EVEN, Context

from .units import DIMENSIONLESS, NO_UNIT, check_display_unit, check_unit

__all__ = ["Variable", "real_input", "real_output", "typed_output", "calculated_parameter", "parameter",
           "string_parameter", "validate_interface", "is_float_noise", "TYPES", "CAUSALITIES", "FMI_TYPE_OF", "CASTS"]

TYPES = ("Real", "Integer", "Boolean", "String")
CAUSALITIES = ("input", "output", "parameter", "calculatedParameter", "local")
#: FMI type of a Python value type (bool before int: bool is an int).
FMI_TYPE_OF = {bool: "Boolean", int: "Integer", float: "Real", str: "String"}
#: Python conversion of a value to the FMI type (counters and flags arrive as whole-valued floats).
CASTS = {"Real": float, "Integer": int, "Boolean": bool, "String": str}
#: A noisy value is a decimal of at most this many significant digits plus rounding error.
LIMIT_DIGITS = 12


#: ... at most this many ulps away from it.
NOISE_ULPS = 2


def _rounded(x: float) -> float:
    return float(Context(prec=LIMIT_DIGITS, rounding=ROUND_HALF_EVEN).create_decimal(float(x)))


def is_float_noise(x: float) -> bool:
    """Whether ``x`` is a short decimal plus rounding error (``72.96 * 1e-3 = 0.07296000000000001``).

    True when the 12-significant-digit rounding of ``x`` differs from it by at
    most :data:`NOISE_ULPS` ulps; ``math.pi`` or ``math.radians(10)`` are not noise.
    """
    if not math.isfinite(x):
        return False
    r = _rounded(x)
    return r != x and abs(r - x) <= NOISE_ULPS * math.ulp(x)


def _limit(x: float | None) -> float | None:
    """``x`` without float noise (:func:`is_float_noise`); None stays None.

    ``0.07296000000000001`` becomes ``0.07296``; the slave checks against the
    same numbers the XML shows.
    """
    if x is None or not is_float_noise(x):
        return x
    return _rounded(x)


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
    unit : str or None
        Unit of a Real, a key of :data:`fmi_support.units.UNITS` (``"1"`` dimensionless);
        ``"-"`` for Integer, Boolean and String, which carry no unit.  None picks that default.
    description : str
        Text without the unit; :attr:`text` appends ``[unit]``.
    start : float or int or bool or str or None
        Start value (required for inputs and parameters).
    min, max : float or None
        Allowed range (Real and Integer); inputs and parameters outside it are rejected.
        Float noise is removed from Reals (:func:`is_float_noise`); a start value that
        equalled a noisy limit is moved onto the cleaned one. [unit]
    nominal : float or None
        Nominal magnitude (Real), for importers' scaling. [unit]
    variability : str or None
        FMI variability; None picks the default for the causality and type.
    display_unit : str or None
        Unit a tool shows the value in (a key of ``DISPLAY_UNITS[unit]``), e.g. ``um`` for a film. [-]
    """

    name: str
    causality: str
    type: str = "Real"
    unit: str | None = None
    description: str = ""
    start: float | int | bool | str | None = None
    min: float | None = None
    max: float | None = None
    nominal: float | None = None
    variability: str | None = None
    display_unit: str | None = None

    def __post_init__(self):
        if self.unit is None:
            object.__setattr__(self, "unit", DIMENSIONLESS if self.type == "Real" else NO_UNIT)
        if self.type == "Real":
            lo, hi = _limit(self.min), _limit(self.max)
            object.__setattr__(self, "min", lo)
            object.__setattr__(self, "max", hi)
            object.__setattr__(self, "nominal", _limit(self.nominal))
            start = self.start
            if isinstance(start, float) and lo is not None and start < lo and _limit(start) == lo:
                object.__setattr__(self, "start", lo)   # a start equal to its unrounded limit stays inside
            if isinstance(start, float) and hi is not None and start > hi and _limit(start) == hi:
                object.__setattr__(self, "start", hi)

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


def _opt(x) -> float | None:
    return None if x is None else float(x)


def real_input(name, unit, description, start, min=None, max=None, nominal=None,
               display_unit=None) -> Variable:
    """An input of type Real with start value and range."""
    return Variable(name, "input", "Real", unit, description, float(start), _opt(min), _opt(max),
                    _opt(nominal), display_unit=display_unit)


def real_output(name, unit, description, nominal=None, display_unit=None) -> Variable:
    """An output of type Real (initial = calculated, so no start value)."""
    return Variable(name, "output", "Real", unit, description, nominal=_opt(nominal),
                    display_unit=display_unit)


def typed_output(name, fmi_type, unit, description, display_unit=None) -> Variable:
    """An output of any FMI type: Real keeps ``unit``, Integer and Boolean carry none."""
    if fmi_type == "Real":
        return real_output(name, unit, description, display_unit=display_unit)
    return Variable(name, "output", fmi_type, NO_UNIT, description)


def calculated_parameter(name, unit, description, display_unit=None) -> Variable:
    """A Real fixed after initialisation, computed from the parameters (``calculatedParameter``)."""
    return Variable(name, "calculatedParameter", "Real", unit, description, display_unit=display_unit)


def parameter(name, unit, description, start, min=None, max=None, display_unit=None) -> Variable:
    """A fixed parameter; its FMI type follows the Python type of ``start``.

    ``bool`` gives Boolean, ``int`` gives Integer, ``float`` gives Real, ``str`` gives String.
    """
    if isinstance(start, bool):
        return Variable(name, "parameter", "Boolean", NO_UNIT, description, start)
    if isinstance(start, int):
        return Variable(name, "parameter", "Integer", NO_UNIT, description, int(start),
                        None if min is None else int(math.ceil(min)),
                        None if max is None else int(math.floor(max)))
    if isinstance(start, str):
        return string_parameter(name, description, start)
    return Variable(name, "parameter", "Real", unit, description, float(start), _opt(min), _opt(max),
                    display_unit=display_unit)


def string_parameter(name, description, start="") -> Variable:
    """A fixed String parameter (e.g. a model file path)."""
    return Variable(name, "parameter", "String", NO_UNIT, description, str(start))


def validate_interface(variables: tuple[Variable, ...]) -> tuple[Variable, ...]:
    """Check an interface listing; return it unchanged or raise ``ValueError``.

    Checks: unique names, known type/causality, units defined (Real, never ``-``)
    or ``-`` (others), display units defined for their unit, a start value on
    inputs and parameters and none on outputs and calculated parameters, start
    values inside their ranges, and a non-empty description.
    """
    seen = set()
    for v in variables:
        if v.name in seen:
            raise ValueError(f"variable {v.name!r} is listed twice")
        seen.add(v.name)
        if v.type not in TYPES or v.causality not in CAUSALITIES:
            raise ValueError(f"variable {v.name!r}: bad type {v.type!r} or causality {v.causality!r}")
        if v.type == "Real":
            check_unit(v.unit, v.name)
            check_display_unit(v.unit, v.display_unit, v.name)
        elif v.unit != NO_UNIT or v.display_unit is not None:
            raise ValueError(f"variable {v.name!r}: only Real variables carry a unit")
        if not v.description.strip():
            raise ValueError(f"variable {v.name!r} has no description")
        needs_start = v.causality in ("input", "parameter")
        if needs_start and v.start is None:
            raise ValueError(f"variable {v.name!r} ({v.causality}) needs a start value")
        if v.causality in ("output", "calculatedParameter") and v.start is not None:
            raise ValueError(f"{v.causality} {v.name!r} is calculated and must not have a start value")
        if v.start is not None and (why := v.out_of_range(v.start)):
            raise ValueError(f"start value: {why}")
    return tuple(variables)
