"""Allowed parameter ranges and the error that reports them (used by the model modules).

:data:`LIMITS` is the one table of allowed ranges, SI, keyed ``section.field``
(ring fields without the ring number).  :func:`check` validates a value
against it and raises :class:`RangeError`, which keeps key, value and range so
that the file reader and the override layer can restate the message in their
own key spelling and units (``ring[2].radius_mm = 1 is outside the allowed
range (1.48, 100000]``).
"""
from __future__ import annotations

import math
from typing import NamedTuple

from ringpack.errors import ModelFileError

__all__ = ["CAVITATION_MODELS", "SUPPLY_MODES", "GAS_MODELS", "EVAPORATION_MODELS", "LIMITS", "Limit", "RangeError", "check"]

#: Legal trailing-edge conditions (physics.md §4); the FMU parameter ``cavitation`` is the index.
CAVITATION_MODELS = ("half-sommerfeld", "reynolds", "open-end")
#: the ring films (``[numerics] film``): the thesis's quasi-steady film, or the one that carries its content
FILM_MODELS = ("reynolds", "mass_conserving", "mass_conserving_euler")
#: Legal oil supplies of the leading edge (physics.md §6); the FMU parameter ``liner.supply`` is the index.
SUPPLY_MODES = ("film", "flooded")
#: Legal models of the gas between the rings (physics.md §11); the FMU parameter ``gas.model`` is the index.
GAS_MODELS = ("fractions", "network")
#: Legal models of the oil the liner film loses by evaporation (docs/physics.md, "Oil lost by evaporation");
#: the FMU parameter ``evaporation.model`` is the index.
EVAPORATION_MODELS = ("off", "lumped")


class Limit(NamedTuple):
    """Allowed interval of one quantity, SI. Closed ends unless ``*_open``."""

    lo: float
    hi: float
    unit: str = "-"
    lo_open: bool = False
    hi_open: bool = False

    def contains(self, value: float) -> bool:
        """True if ``value`` is finite and inside the interval (NaN never is)."""
        above = value > self.lo if self.lo_open else value >= self.lo
        below = value < self.hi if self.hi_open else value <= self.hi
        return math.isfinite(value) and above and below

    def text(self, scale: float = 1.0, offset: float = 0.0) -> str:
        """The interval as ``[lo, hi)``, in units where ``SI = scale*shown + offset``."""
        lo, hi = ((b - offset) / scale for b in (self.lo, self.hi))
        return f"{'(' if self.lo_open else '['}{lo:.6g}, {hi:.6g}{')' if self.hi_open else ']'}"


#: Allowed ranges, SI, keyed "section.field" (ring fields without the ring number).
LIMITS: dict[str, Limit] = {
    "geometry.bore": Limit(1e-3, 2.0, "m", lo_open=True),
    "geometry.crank_radius": Limit(0.0, 3.0, "m", lo_open=True),
    "geometry.rod_length": Limit(0.0, 10.0, "m", lo_open=True),
    "ring.width": Limit(0.0, 0.05, "m", lo_open=True),
    "ring.radius": Limit(0.0, 100.0, "m", lo_open=True),
    "ring.xh0": Limit(0.0, 1.0),
    "ring.p_spring": Limit(0.0, 10e6, "Pa"),
    "ring.offset": Limit(0.0, 1.0, "m"),
    "ring.groove_clearance": Limit(1e-6, 0.01, "m"),
    "ring.pressure_drop": Limit(0.0, 1.0),
    "ring.end_gap": Limit(0.0, 0.05, "m"),
    "oil.nu40": Limit(0.0, 1e-2, "m2/s", lo_open=True),
    "oil.nu100": Limit(0.0, 1e-2, "m2/s", lo_open=True),
    "oil.density": Limit(500.0, 2000.0, "kg/m3"),
    "oil.eta_fixed": Limit(0.0, 10.0, "Pa.s"),
    "surface.sigma_ring": Limit(0.0, 50e-6, "m"),
    "surface.sigma_liner": Limit(0.0, 50e-6, "m"),
    "surface.sigma": Limit(0.0, 50e-6, "m", lo_open=True),
    "contact.eta_beta_sigma": Limit(0.0, 1.0),
    "contact.sigma_over_beta": Limit(0.0, 1.0, lo_open=True),
    "contact.E_ring": Limit(1e9, 1e12, "Pa"),
    "contact.nu_ring": Limit(0.0, 0.5, hi_open=True),
    "contact.E_liner": Limit(1e9, 1e12, "Pa"),
    "contact.nu_liner": Limit(0.0, 0.5, hi_open=True),
    "contact.mu_s": Limit(0.0, 1.0),
    "contact.tau0": Limit(0.0, 1e9, "Pa"),
    "liner.h_initial": Limit(0.0, 1e-3, "m"),
    "liner.cell_size": Limit(0.0, 0.0125, "m", lo_open=True),
    "liner.n_samples": Limit(1, 10000),
    "liner.T_top": Limit(200.0, 800.0, "K"),
    "liner.T_bottom": Limit(200.0, 800.0, "K"),
    "quill.position": Limit(0.0, 1.0, lo_open=True, hi_open=True),
    "quill.width": Limit(0.0, 1.0, "m", lo_open=True),
    "quill.volume_per_injection": Limit(0.0, 1e-4, "m3"),
    "quill.cycles_per_injection": Limit(1, 1000),
    "quill.timing": Limit(0.0, 2.0 * math.pi, "rad", hi_open=True),
    "quill.duration": Limit(0.0, 2.0 * math.pi, "rad", lo_open=True),
    "gas.p_scav": Limit(0.0, 10e6, "Pa"),
    "gas.discharge_coefficient": Limit(0.0, 1.0, lo_open=True),
    "gas.land_clearance": Limit(1e-6, 0.01, "m"),
    "gas.gamma": Limit(1.0, 1.67, lo_open=True),
    "evaporation.mass_transfer_coefficient": Limit(0.0, 10.0, "m/s", lo_open=True),
    "evaporation.molar_mass": Limit(0.01, 10.0, "kg/mol"),
    "evaporation.boiling_point": Limit(300.0, 2000.0, "K"),
    "evaporation.enthalpy": Limit(1e3, 1e6, "J/mol"),
    "numerics.nx": Limit(10, 100000),
    "numerics.p_sat": Limit(0.0, 10e6, "Pa"),
    "numerics.max_step_angle": Limit(0.0, math.radians(10.0), "rad", lo_open=True),
    "numerics.max_step_time": Limit(0.0, 1.0, "s", lo_open=True),
    "numerics.dead_centre_window": Limit(0.0, math.radians(90.0), "rad"),
    "numerics.dead_centre_step": Limit(0.0, math.radians(10.0), "rad", lo_open=True),
    "numerics.reversal_window": Limit(0.0, math.radians(10.0), "rad"),
    "numerics.reversal_step": Limit(0.0, math.radians(10.0), "rad", lo_open=True),
    "numerics.reversal_step_ratio": Limit(0.0, 1.0),
    "numerics.switch_step": Limit(0.0, math.radians(10.0), "rad"),
    "numerics.h0_tol": Limit(0.0, 1e-6, "m", lo_open=True),
    "numerics.force_rtol": Limit(0.0, 1e-2, lo_open=True),
    "numerics.max_iterations": Limit(1, 10000),
}


class RangeError(ModelFileError):
    """A parameter outside its allowed range; keeps key, value and range for re-wording.

    Parameters
    ----------
    key : str
        Name of the quantity, e.g. ``"ring[2].radius"``.
    value : float
        Offending value. [SI]
    limit : Limit
        Allowed interval. [SI]
    note : str
        Why the range is what it is (for ranges that depend on other values).
    where : str
        Prefix naming the origin (file name or ``"override"``).
    """

    def __init__(self, key: str, value: float, limit: Limit, note: str = "", where: str = ""):
        self.key, self.value, self.limit, self.note, self.where = key, value, limit, note, where
        super().__init__(self.wording(key, 1.0, 0.0, "" if limit.unit == "-" else limit.unit))

    def wording(self, key: str, scale: float, offset: float, unit: str) -> str:
        """The message with ``key`` shown in units where ``SI = scale*shown + offset``."""
        shown = (self.value - offset) / scale
        text = (f"{self.where + ': ' if self.where else ''}{key} = {shown:.6g} is outside the "
                f"allowed range {self.limit.text(scale, offset)}{' ' + unit if unit else ''}")
        return text + (f" ({self.note})" if self.note else "")

    def restated(self, where: str, key: str, scale: float = 1.0, offset: float = 0.0,
                 unit: str | None = None) -> ModelFileError:
        """A new :class:`RangeError` with the origin, the key spelling and the units of the caller."""
        new = RangeError(self.key, self.value, self.limit, self.note, where)
        shown_unit = ("" if self.limit.unit == "-" else self.limit.unit) if unit is None else unit
        new.args = (new.wording(key, scale, offset, shown_unit),)
        return new


def check(key: str, value, limit: Limit | None = None, note: str = "", integer: bool = False):
    """Return ``value`` as float (or int) if inside ``limit`` (default ``LIMITS[key]``).

    Raises
    ------
    RangeError
        If ``value`` is outside the range or not finite.
    ModelFileError
        If ``value`` is not a number, or not integral when ``integer``.
    """
    limit = LIMITS[key] if limit is None else limit
    try:
        if isinstance(value, (bool, str)):
            raise TypeError
        value = float(value)
    except (TypeError, ValueError):
        raise ModelFileError(f"{key} must be a number, got {value!r}") from None
    if not limit.contains(value):
        raise RangeError(key, value, limit, note)
    if integer:
        if value != int(value):
            raise ModelFileError(f"{key} must be an integer, got {value!r}")
        return int(value)
    return value
