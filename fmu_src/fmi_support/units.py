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
from dataclasses import dataclass
from xml.etree.ElementTree import Element, SubElement

__all__ = ["UnitDef", "UNITS", "DIMENSIONLESS", "unit_definitions", "check_unit"]

#: Unit name used for dimensionless quantities, flags and counters.
DIMENSIONLESS = "-"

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
    "1": UnitDef("dimensionless"),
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
    "rpm": UnitDef("rotational speed", rad=1, s=-1, factor=2.0 * math.pi / 60.0),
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
    "g/kWh": UnitDef("specific consumption", m=-2, s=2, factor=1e-3 / 3.6e6),
    "g/kWh/%": UnitDef("specific consumption per mass fraction", m=-2, s=2, factor=1e-3 / 3.6e6 / 1e-2),
    "%": UnitDef("fraction", factor=1e-2),
    "m3/s": UnitDef("volume flow rate", m=3, s=-1),
    "m3/J": UnitDef("volume per energy", kg=-1, m=1, s=2),
    "Pa.s": UnitDef("dynamic viscosity", kg=1, m=-1, s=-1),
    "m2/s": UnitDef("kinematic viscosity", m=2, s=-1),
    "cSt": UnitDef("kinematic viscosity", m=2, s=-1, factor=1e-6),
    "1/K": UnitDef("thermal expansion coefficient", K=-1),
    "W/(m.K)": UnitDef("thermal conductivity", kg=1, m=1, s=-3, K=-1),
    "J/(kg.K)": UnitDef("specific heat capacity", m=2, s=-2, K=-1),
}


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


def unit_definitions(units) -> Element:
    """``<UnitDefinitions>`` element for the given unit names, sorted, each defined once.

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
    return root
