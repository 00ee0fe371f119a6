"""Parameters of the Alpha-type electronic cylinder lubricator (one cylinder).

:class:`LubricatorParams` (frozen, validated) and :func:`load_lubricator_params`
(``models/lubricator_4t50mex.toml``).  Feed rates stay in the unit the trade
uses, g/kWh of shaft (brake) energy; everything else is SI.

Defaults (4T50ME-X, Overgaard thesis Table 5.1 / Fig. 5.1, physics.md §12)
-------------------------------------------------------------------------
- feed rate: fixed 1.0 g/kWh (the thesis's basis).  Sulphur mode (MAN ACC):
  ``max(0.26 g/kWh/%S × S, 0.6 g/kWh)``, S = 2.5 % (HFO) by default.
- oil density 930 kg/m³ (BN 40-100 cylinder oils, 0.92-0.95 g/cm³ at 15 °C).
- cycles per injection: load <= 0.4 -> 3, <= 0.7 -> 2, else 1 (1-3 over
  25-100 % load, Fig. 5.1; 2 at 50 % as in Table 5.1).  At 1 g/kWh this gives
  0.20-0.28 cm³ per injection; Table 5.1's 0.35 cm³ every 2 cycles at 50 %
  load corresponds to ≈ 1.26 g/kWh.
- timing 310° (start of injection on the upstroke; the piston crown passes
  the quill at I = 0.2, y = 0.44 m, at 314.6°), duration 10°.
- the quill height is not a lubricator parameter: where the oil lands on the
  liner is the ring pack's ``quill.position`` (RingPack.fmu), its one source.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

from enginemodel._fields import Field, flat_items, load_fields, unflatten, validator
from enginemodel.parameters import LOAD_MAX

__all__ = ["LubricatorParams", "LUBRICATOR_FIELDS", "FEED_RATE_MODES", "load_lubricator_params"]

#: Legal values of ``feed_rate_mode``.
FEED_RATE_MODES = ("fixed", "sulphur")

_D = math.pi / 180.0

LUBRICATOR_FIELDS: tuple[Field, ...] = (
    Field("astern", "", "astern", "-", "The engine runs astern: crank angle decreases [-]", False, kind="bool"),
    Field("feed_rate_mode", "feed", "mode", "-", "Feed-rate mode: 'fixed' or 'sulphur' (ACC) [-]",
          "fixed", kind="str", choices=FEED_RATE_MODES),
    Field("feed_rate_fixed", "feed", "fixed_g_per_kWh", "g/kWh", "Feed rate in fixed mode [g/kWh]",
          1.0, 0.0, 20.0),
    Field("acc_factor", "feed", "acc_factor_g_per_kWh_per_pct_S", "g/kWh/%",
          "ACC factor: feed rate per % sulphur in sulphur mode [g/kWh/%]", 0.26, 0.0, 5.0),
    Field("sulphur", "feed", "sulphur_pct", "%", "Fuel sulphur content, mass [%]", 2.5, 0.0, 5.0),
    Field("feed_rate_min", "feed", "min_g_per_kWh", "g/kWh", "Floor of the sulphur-mode feed rate [g/kWh]",
          0.6, 0.0, 20.0),
    Field("oil_density", "feed", "oil_density_kg_m3", "kg/m3", "Cylinder-oil density [kg/m3]", 930.0, 700.0, 1200.0),
    Field("cpi_load_max", "injection", "cycles_per_injection_load_max", "-",
          "Cycles-per-injection table, upper load limit of the row [-]",
          (0.4, 0.7, LOAD_MAX), 0.0, LOAD_MAX, kind="floats"),
    Field("cpi_cycles", "injection", "cycles_per_injection", "-",
          "Cycles-per-injection table, cycles between injections [-]", (3, 2, 1), 1, 100, kind="ints"),
    Field("injection_timing", "injection", "timing_deg", "rad",
          "Crank angle of the start of injection within the cycle, 0 = TDC [rad]",
          310.0 * _D, 0.0, 359.9 * _D, "deg"),
    Field("injection_duration", "injection", "duration_deg", "rad", "Crank-angle duration of an injection [rad]",
          10.0 * _D, 0.01 * _D, 180.0 * _D, "deg"),
)


def _cross_check(v: Mapping[str, Any], label: Callable[[str], str]) -> str | None:
    limits, cycles = v["cpi_load_max"], v["cpi_cycles"]
    if len(limits) != len(cycles):
        return f"{label('cpi_load_max')} and {label('cpi_cycles')} must have the same length"
    if any(b <= a for a, b in zip(limits, limits[1:])):
        return f"{label('cpi_load_max')} must increase strictly"
    if limits[-1] < LOAD_MAX:
        return f"{label('cpi_load_max')} must end at {LOAD_MAX} or above (cover every legal load)"
    return None


_validate = validator(LUBRICATOR_FIELDS, _cross_check)
_DEFAULT = {f.name: f.default for f in LUBRICATOR_FIELDS}


@dataclass(frozen=True)
class LubricatorParams:
    """Lubricator parameters; each field is declared in :data:`LUBRICATOR_FIELDS`.

    Cycles-per-injection table: row k applies when ``load <= cpi_load_max[k]``
    (first such row); ``cpi_load_max`` increases strictly and ends at >= 1.1.
    """

    astern: bool = _DEFAULT["astern"]
    feed_rate_mode: str = _DEFAULT["feed_rate_mode"]
    feed_rate_fixed: float = _DEFAULT["feed_rate_fixed"]
    acc_factor: float = _DEFAULT["acc_factor"]
    sulphur: float = _DEFAULT["sulphur"]
    feed_rate_min: float = _DEFAULT["feed_rate_min"]
    oil_density: float = _DEFAULT["oil_density"]
    cpi_load_max: tuple[float, ...] = _DEFAULT["cpi_load_max"]
    cpi_cycles: tuple[int, ...] = _DEFAULT["cpi_cycles"]
    injection_timing: float = _DEFAULT["injection_timing"]
    injection_duration: float = _DEFAULT["injection_duration"]
    name: str = "4T50ME-X Alpha lubricator"

    def __post_init__(self):
        _validate(self)

    @property
    def direction(self) -> float:
        """+1 ahead, -1 astern. [-]"""
        return -1.0 if self.astern else 1.0

    def flat(self) -> dict[str, Any]:
        """``{FMU parameter name: value}``; table rows as ``cpi_load_max[k]``, ``cpi_cycles[k]`` (1-based)."""
        values = {f.name: getattr(self, f.name) for f in LUBRICATOR_FIELDS}
        return {n: v for n, _, v in flat_items(LUBRICATOR_FIELDS, values)}

    def replace(self, overrides: Mapping[str, Any], where: str = "lubricator parameters") -> "LubricatorParams":
        """Return a validated copy with flat overrides (``name`` or ``name[k]``) applied."""
        values = {f.name: getattr(self, f.name) for f in LUBRICATOR_FIELDS}
        return dataclasses.replace(self, **unflatten(LUBRICATOR_FIELDS, values, overrides, where))


def load_lubricator_params(path: str | Path) -> LubricatorParams:
    """Read a lubricator model file (tables ``[feed] [injection]``, top-level ``name``, ``astern``).

    Raises
    ------
    ringpack.errors.ModelFileError
        Naming the file, the key and the allowed range.
    """
    fields = LUBRICATOR_FIELDS + (Field("name", "", "name", "-", "Model name [-]", "lubricator", kind="str"),)
    return LubricatorParams(**load_fields(path, fields, _cross_check))
