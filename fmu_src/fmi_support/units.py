"""Units the FMUs of this project may declare, and their ``<UnitDefinitions>``.

Every ``Real`` variable of every FMU names one of these units; the build fails
on a unit that is not listed here, so the modelDescription never refers to an
undefined unit.  Each unit is given by its SI base-unit exponents and, for the
few non-SI units an interface may show, the ``factor``/``offset`` of FMI 2.0
§2.2.2 (value in SI = factor * value + offset).

References
----------
FMI 2.0.4 standard, §2.2.2 "Definition of Units (UnitDefinitions)".
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from xml.etree.ElementTree import Element, SubElement

__all__ = ["UnitDef", "UNITS", "DIMENSIONLESS", "NO_UNIT", "DISPLAY_UNITS", "DEFAULT_DISPLAY_UNITS",
           "MODEL_UNITS", "unit_definitions", "check_unit", "check_display_unit", "fmi_unit",
           "default_display_unit", "is_unit_string"]

#: The unit of a dimensionless Real (FMI: ``unit="1"``).
DIMENSIONLESS = "1"
#: Placeholder of Integer, Boolean and String variables, which carry no unit in FMI 2.0.
NO_UNIT = "-"

_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class UnitDef:
    """One unit: SI base exponents plus factor and offset (FMI 2.0 ``<BaseUnit>``).

    Parameters
    ----------
    quantity : str
        Physical quantity, for the reader of the XML.
    kg, m, s, A, K, mol, cd, rad : int
        Exponents of the SI base units (rad counted as a base unit, as FMI does). [-]
    factor, offset : float
        SI value = factor * value + offset. [-]
    """

    quantity: str
    kg: int = 0
    m: int = 0
    s: int = 0
    A: int = 0
    K: int = 0
    mol: int = 0
    cd: int = 0
    rad: int = 0
    factor: float = 1.0
    offset: float = 0.0

    def base_unit_attributes(self) -> dict[str, str]:
        """Non-default attributes of the ``<BaseUnit>`` element."""
        attrib = {b: str(getattr(self, b)) for b in _BASE if getattr(self, b) != 0}
        if self.factor != 1.0:
            attrib["factor"] = repr(self.factor)
        if self.offset != 0.0:
            attrib["offset"] = repr(self.offset)
        return attrib


#: Every unit an FMU of this project may use, keyed by the name written in the XML.
UNITS: dict[str, UnitDef] = {
    DIMENSIONLESS: UnitDef("dimensionless"),
    "m": UnitDef("length", m=1),
    "m2": UnitDef("area", m=2),
    "m3": UnitDef("volume", m=3),
    "s": UnitDef("time", s=1),
    "1/s": UnitDef("frequency", s=-1),
    "m/s": UnitDef("velocity", m=1, s=-1),
    "m/s2": UnitDef("acceleration", m=1, s=-2),
    "rad": UnitDef("angle", rad=1),
    "deg": UnitDef("angle", rad=1, factor=math.pi / 180.0),
    "rad/s": UnitDef("angular velocity", rad=1, s=-1),
    "rad/s2": UnitDef("angular acceleration", rad=1, s=-2),
    "Pa": UnitDef("pressure", kg=1, m=-1, s=-2),
    "bar": UnitDef("pressure", kg=1, m=-1, s=-2, factor=1e5),
    "K": UnitDef("thermodynamic temperature", K=1),
    "degC": UnitDef("Celsius temperature", K=1, offset=273.15),
    "N": UnitDef("force", kg=1, m=1, s=-2),
    "N/m": UnitDef("force per unit length", kg=1, s=-2),
    "N.m": UnitDef("torque", kg=1, m=2, s=-2),
    "W": UnitDef("power", kg=1, m=2, s=-3),
    "kW": UnitDef("power", kg=1, m=2, s=-3, factor=1e3),
    "J": UnitDef("energy", kg=1, m=2, s=-2),
    "kg": UnitDef("mass", kg=1),
    "kg/s": UnitDef("mass flow rate", kg=1, s=-1),
    "kg/m3": UnitDef("density", kg=1, m=-3),
    "kg/J": UnitDef("specific consumption", m=-2, s=2),
    "g/(kW.h)": UnitDef("specific consumption", m=-2, s=2, factor=1e-3 / 3.6e6),
    "m3/s": UnitDef("volume flow rate", m=3, s=-1),
    "l/min": UnitDef("volume flow rate", m=3, s=-1, factor=1e-3 / 60.0),
    "m3/J": UnitDef("volume per energy", kg=-1, m=1, s=2),
    "Pa.s": UnitDef("dynamic viscosity", kg=1, m=-1, s=-1),
    "m2/s": UnitDef("kinematic viscosity", m=2, s=-1),
    "cSt": UnitDef("kinematic viscosity", m=2, s=-1, factor=1e-6),
    "1/K": UnitDef("thermal expansion coefficient", K=-1),
    "W/(m.K)": UnitDef("thermal conductivity", kg=1, m=1, s=-3, K=-1),
    "J/(kg.K)": UnitDef("specific heat capacity", m=2, s=-2, K=-1),
    "kg/mol": UnitDef("molar mass", kg=1, mol=-1),
    "J/mol": UnitDef("molar energy", kg=1, m=2, s=-2, mol=-1),
}


#: Display units offered per unit: ``{unit: {display unit: (factor, offset)}}`` with
#: display value = factor * value + offset (FMI 2.0 ``<DisplayUnit>``).
DISPLAY_UNITS: dict[str, dict[str, tuple[float, float]]] = {
    DIMENSIONLESS: {"%": (100.0, 0.0)},
    "m": {"mm": (1e3, 0.0), "um": (1e6, 0.0)},
    "m3": {"cm3": (1e6, 0.0)},
    "m3/s": {"cm3/s": (1e6, 0.0)},
    "m/s2": {"km/s2": (1e-3, 0.0)},
    "rad": {"deg": (180.0 / math.pi, 0.0)},
    "rad/s": {"rev/min": (30.0 / math.pi, 0.0)},
    "Pa": {"bar": (1e-5, 0.0)},
    "K": {"degC": (1.0, -273.15)},
    "W": {"kW": (1e-3, 0.0)},
    "J": {"kJ": (1e-3, 0.0)},
    "Pa.s": {"mPa.s": (1e3, 0.0)},
    "m2/s": {"cSt": (1e6, 0.0)},
}

#: The display unit a Real of a unit gets unless its interface names another.
DEFAULT_DISPLAY_UNITS: dict[str, str] = {
    "m": "mm", "m3": "cm3", "m3/s": "cm3/s", "rad": "deg", "rad/s": "rev/min", "Pa": "bar", "K": "degC",
    "W": "kW", "Pa.s": "mPa.s", "m2/s": "cSt",
}
#: Below this magnitude a length is shown in um rather than mm (films, roughness). [m]
MICRO_LENGTH = 1e-3

#: Unit notation of the model packages that is not an FMI unit string:
#: ``{model unit: (FMI unit, scale, display unit)}`` with FMI value = scale * model value.
MODEL_UNITS: dict[str, tuple[str, float, str | None]] = {
    "-": (DIMENSIONLESS, 1.0, None),
    "%": (DIMENSIONLESS, 1e-2, "%"),
    "g/kWh": ("g/(kW.h)", 1.0, None),
    "g/kWh/%": ("g/(kW.h)", 1e2, None),   # per percent -> per unit mass fraction
}


def fmi_unit(unit: str) -> tuple[str, float, str | None]:
    """FMI unit of a Real given in a model package's notation, the value scale and a display unit.

    Parameters
    ----------
    unit : str
        Unit as the model package writes it (``"-"``, ``"%"``, ``"g/kWh"``, ``"m"``). [-]

    Returns
    -------
    (str, float, str or None)
        A key of :data:`UNITS`, the factor FMI value / model value, and the display
        unit (:func:`default_display_unit` unless the notation implies one). [-]
    """
    if unit in MODEL_UNITS:
        return MODEL_UNITS[unit]
    return unit, 1.0, default_display_unit(unit)


def default_display_unit(unit: str, magnitude: float | None = None) -> str | None:
    """Display unit for a Real of ``unit`` whose values are about ``magnitude``.

    Parameters
    ----------
    unit : str
        FMI unit (a key of :data:`UNITS`). [-]
    magnitude : float or None
        Typical absolute value (start or nominal); a length below :data:`MICRO_LENGTH`
        is shown in um. [unit]
    """
    if unit == "m" and magnitude is not None and 0.0 < abs(magnitude) < MICRO_LENGTH:
        return "um"
    return DEFAULT_DISPLAY_UNITS.get(unit)


#: Unit symbols a unit string may use (Modelica Language Specification 3.6, §19.1, SI and a few more).
UNIT_SYMBOLS = frozenset(("m", "s", "g", "A", "K", "mol", "cd", "rad", "sr", "Hz", "N", "Pa", "J", "W",
                          "C", "V", "Ohm", "degC", "deg", "h", "min", "rev", "bar", "l", "St"))
#: SI prefixes ("u" is micro).
UNIT_PREFIXES = ("da", "Y", "Z", "E", "P", "T", "G", "M", "k", "h", "d", "c", "m", "u", "n", "p", "f", "a")
_OPERAND = re.compile(r"([A-Za-z]+)([+-]?\d+)?")


def is_unit_string(text: str) -> bool:
    """Whether ``text`` is a unit expression of the Modelica/FMI grammar.

    ``unit_expression = "1" | factors ["/" (factor | "(" unit_expression ")")]``,
    ``factors = factor {"." factor}``, ``factor = [prefix] symbol [exponent]``.
    ``m/s2``, ``W/(m.K)`` and ``g/(kW.h)`` are unit strings; ``-``, ``%`` and
    ``g/kWh`` are not (``kWh`` is no symbol).

    References
    ----------
    Modelica Language Specification 3.6, §19.1 "Unit Expressions"; FMI 2.0.4 §2.2.2.
    """
    def operand(tok: str) -> bool:
        m = _OPERAND.fullmatch(tok)
        if not m:
            return False
        name = m.group(1)
        return name in UNIT_SYMBOLS or any(name.startswith(p) and name[len(p):] in UNIT_SYMBOLS
                                           for p in UNIT_PREFIXES)

    def factors(part: str) -> bool:
        if part.startswith("(") and part.endswith(")"):
            return expression(part[1:-1])
        return part == "1" or all(operand(tok) for tok in part.split("."))

    def expression(expr: str) -> bool:
        if not expr:
            return False
        num, slash, den = expr.partition("/")
        if "/" in den and not (den.startswith("(") and den.endswith(")")):
            return False
        return factors(num) and (not slash or factors(den))

    return expression(text)


def check_unit(unit: str, where: str = "") -> str:
    """Return ``unit`` if it is defined in :data:`UNITS`, else raise ``ValueError``.

    Parameters
    ----------
    unit : str
        Unit name as written in the interface listing. [-]
    where : str
        Variable name, for the message.
    """
    if unit not in UNITS:
        raise ValueError(f"unit {unit!r}{' of ' + where if where else ''} is not defined in "
                         f"fmi_support.units.UNITS (known: {', '.join(sorted(UNITS))})")
    return unit


def check_display_unit(unit: str, display_unit: str | None, where: str = "") -> str | None:
    """Return ``display_unit`` if :data:`DISPLAY_UNITS` offers it for ``unit`` (None passes)."""
    if display_unit is not None and display_unit not in DISPLAY_UNITS.get(unit, {}):
        raise ValueError(f"display unit {display_unit!r}{' of ' + where if where else ''} is not defined "
                         f"for unit {unit!r} in fmi_support.units.DISPLAY_UNITS")
    return display_unit


def _number(x: float) -> str:
    """Shortest text of ``x`` that reads back as the same double."""
    return repr(float(x))


def unit_definitions(units) -> Element:
    """``<UnitDefinitions>`` element for the given unit names, sorted, each defined once.

    Every unit lists its display units (:data:`DISPLAY_UNITS`), so a tool can show
    films in um, angles in deg, pressures in bar and temperatures in degC.

    Parameters
    ----------
    units : iterable of str
        Unit names used by the model's Real variables. [-]
    """
    root = Element("UnitDefinitions")
    for name in sorted(set(units)):
        unit = UNITS[check_unit(name)]
        node = SubElement(root, "Unit", {"name": name})
        SubElement(node, "BaseUnit", unit.base_unit_attributes())
        for display, (factor, offset) in DISPLAY_UNITS.get(name, {}).items():
            attrib = {"name": display, "factor": _number(factor)}
            if offset:
                attrib["offset"] = _number(offset)
            SubElement(node, "DisplayUnit", attrib)
    return root
