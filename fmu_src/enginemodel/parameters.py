"""Engine parameters: the 4T50ME-X research engine by default (physics.md §12).

:class:`EngineParams` is a frozen dataclass in SI, validated on construction;
:func:`load_engine_params` reads a model file (``models/engine_4t50mex.toml``)
whose keys state their units (``bore_m``, ``N_MCR_rpm``, ``p_max_MCR_MPa``,
``T_top_MCR_C``...).  Keys absent from a file keep the 4T50ME-X default.

Default values and their sources
--------------------------------
- Geometry, rating: 4 cylinders, bore 0.5 m, R/L = 1.1/2.8 m (stroke 2.2 m),
  6 MW at 123 RPM MCR [physics.md §12; Overgaard thesis Table 5.1].
- Speed lag 5 s: first-order time constant of engine + shafting + propeller
  (test-bed brake) speed response; a modelling choice, not a published value.
- Scavenge pressure 0.101325 MPa abs at zero load rising linearly to 0.45 MPa
  abs at MCR (≈ 3.5 bar gauge, typical of MAN B&W ME shop tests).
- Compression: effective ratio V(EVC)/V_c = 14, n = 1.35 -> 15.9 MPa
  compression pressure at MCR; EVO 110°, scavenge ports 140°-220° (symmetric
  about BDC, piston controlled), EVC 260° ATDC: typical two-stroke timing.
- Combustion: Wiebe a = 6.908 (99.9 % burned), m = 1.0, start 2° BTDC,
  duration 50°; heat per cycle ∝ load^(2/3) (fuel per cycle ∝ torque under the
  propeller law) and calibrated to 18 MPa peak at MCR [thesis Fig. 5.2].  With
  these the peak falls ≈ 10° ATDC and the indicated power at MCR is ≈ 1.06 x
  the shaft power (mechanical efficiency ≈ 0.94), a plausibility check.
- Liner temperature at the top/bottom of the stroke: 170 -> 220 °C and
  100 -> 125 °C from zero load to MCR (linear), typical of large-bore liners.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

from enginemodel._fields import Field, flat_items, load_fields, unflatten, validator

__all__ = ["EngineParams", "ENGINE_FIELDS", "load_engine_params", "LOAD_MAX"]

#: Largest legal load input (10 % overload). [-]
LOAD_MAX = 1.1

_D = math.pi / 180.0

ENGINE_FIELDS: tuple[Field, ...] = (
    Field("n_cylinders", "geometry", "n_cylinders", "-", "Number of cylinders [-]", 4, 1, 20, kind="int"),
    Field("bore", "geometry", "bore_m", "m", "Cylinder bore D [m]", 0.5, 0.05, 1.2, "m"),
    Field("crank_radius", "geometry", "crank_radius_m", "m", "Crank radius R, half the stroke [m]",
          1.1, 0.02, 2.5, "m"),
    Field("rod_length", "geometry", "rod_length_m", "m", "Connecting-rod length L > R [m]", 2.8, 0.05, 8.0, "m"),
    Field("P_MCR", "rating", "P_MCR_MW", "W", "Engine shaft power at MCR, all cylinders [W]",
          6.0e6, 1.0e3, 1.0e8, "MW"),
    Field("omega_MCR", "rating", "N_MCR_rpm", "rad/s", "Crank speed at MCR (123 RPM) [rad/s]",
          123.0 * math.pi / 30.0, 0.5, 400.0, "rpm"),
    Field("speed_time_constant", "speed", "time_constant_s", "s",
          "Time constant of the first-order speed lag [s]", 5.0, 1.0e-3, 3600.0, "s"),
    Field("astern", "speed", "astern", "-", "Run astern: negative speed, decreasing crank angle [-]",
          False, kind="bool"),
    Field("initial_load", "speed", "initial_load", "-",
          "Load of the steady state the engine starts from (0 = at rest) [-]", 0.75, 0.0, 1.1),
    Field("initial_crank_angle", "speed", "initial_crank_angle_deg", "rad",
          "Crank angle at the start, 0 = TDC [rad]", 0.0, -1.0e6, 1.0e6, "deg"),
    Field("compression_ratio", "pressure", "compression_ratio_effective", "-",
          "Effective compression ratio V(EVC)/V_clearance [-]", 14.0, 2.0, 40.0),
    Field("polytropic_exponent", "pressure", "polytropic_exponent", "-",
          "Polytropic exponent n of compression, combustion and expansion [-]", 1.35, 1.01, 1.67),
    Field("p_scav_zero_load", "pressure", "p_scav_zero_load_MPa", "Pa",
          "Scavenge pressure at zero load, absolute [Pa]", 0.101325e6, 0.05e6, 1.0e6, "MPa"),
    Field("p_scav_MCR", "pressure", "p_scav_MCR_MPa", "Pa", "Scavenge pressure at MCR, absolute [Pa]",
          0.45e6, 0.05e6, 1.5e6, "MPa"),
    Field("scavenge_exponent", "pressure", "scavenge_exponent", "-",
          "Exponent k of p_scav = p0 + (p_MCR - p0) load^k [-]", 1.0, 0.1, 5.0),
    Field("p_max_MCR", "pressure", "p_max_MCR_MPa", "Pa",
          "Peak cylinder pressure at MCR, calibration target [Pa]", 18.0e6, 1.0e6, 40.0e6, "MPa"),
    Field("exhaust_valve_open", "pressure", "exhaust_valve_open_deg", "rad",
          "Exhaust valve opening, after TDC [rad]", 110.0 * _D, 60.0 * _D, 170.0 * _D, "deg"),
    Field("scavenge_ports_open", "pressure", "scavenge_ports_open_deg", "rad",
          "Scavenge ports open after TDC; they close at 360 deg minus this [rad]",
          140.0 * _D, 90.0 * _D, 179.0 * _D, "deg"),
    Field("exhaust_valve_close", "pressure", "exhaust_valve_close_deg", "rad",
          "Exhaust valve closing, after TDC; compression starts here [rad]",
          260.0 * _D, 181.0 * _D, 340.0 * _D, "deg"),
    Field("combustion_start", "pressure", "combustion_start_deg", "rad",
          "Start of heat release relative to TDC (negative = before TDC) [rad]",
          -2.0 * _D, -40.0 * _D, 40.0 * _D, "deg"),
    Field("combustion_duration", "pressure", "combustion_duration_deg", "rad",
          "Wiebe combustion duration [rad]", 50.0 * _D, 5.0 * _D, 150.0 * _D, "deg"),
    Field("wiebe_shape", "pressure", "wiebe_shape", "-", "Wiebe shape factor m [-]", 1.0, 0.0, 10.0),
    Field("wiebe_a", "pressure", "wiebe_a", "-", "Wiebe efficiency factor a (6.908: 99.9 % burned) [-]",
          6.908, 0.1, 20.0),
    Field("heat_release_exponent", "pressure", "heat_release_exponent", "-",
          "Exponent x of the heat per cycle Q = Q_MCR load^x [-]", 2.0 / 3.0, 0.0, 3.0),
    Field("blowdown_exponent", "pressure", "blowdown_exponent", "-",
          "Exponent of the blow-down relaxation (1 - s)^k [-]", 3.0, 0.5, 10.0),
    Field("pressure_grid_step", "pressure", "grid_step_deg", "rad",
          "Crank-angle step of the tabulated heat-release integral [rad]", 0.1 * _D, 0.005 * _D, 1.0 * _D, "deg"),
    Field("T_liner_top_zero_load", "liner", "T_top_zero_load_C", "K",
          "Liner temperature at the top of the stroke at zero load [K]", 443.15, 250.0, 800.0, "C"),
    Field("T_liner_top_MCR", "liner", "T_top_MCR_C", "K",
          "Liner temperature at the top of the stroke at MCR [K]", 493.15, 250.0, 800.0, "C"),
    Field("T_liner_bottom_zero_load", "liner", "T_bottom_zero_load_C", "K",
          "Liner temperature at the bottom of the stroke at zero load [K]", 373.15, 250.0, 800.0, "C"),
    Field("T_liner_bottom_MCR", "liner", "T_bottom_MCR_C", "K",
          "Liner temperature at the bottom of the stroke at MCR [K]", 398.15, 250.0, 800.0, "C"),
)


def _cross_check(v: Mapping[str, Any], label: Callable[[str], str]) -> str | None:
    """Relations between fields; return the first violation as text, else None."""
    if v["rod_length"] <= v["crank_radius"]:
        return f"{label('rod_length')} must exceed {label('crank_radius')}"
    if v["p_scav_MCR"] < v["p_scav_zero_load"]:
        return f"{label('p_scav_MCR')} must not be below {label('p_scav_zero_load')}"
    if not v["exhaust_valve_open"] < v["scavenge_ports_open"]:
        return f"{label('exhaust_valve_open')} must come before {label('scavenge_ports_open')}"
    if not v["exhaust_valve_close"] >= 2.0 * math.pi - v["scavenge_ports_open"]:
        return (f"{label('exhaust_valve_close')} must not come before the scavenge ports close "
                f"(360 deg minus {label('scavenge_ports_open')})")
    start = v["combustion_start"]
    if not v["exhaust_valve_close"] < 2.0 * math.pi + start:
        return f"{label('combustion_start')} must come after {label('exhaust_valve_close')}"
    if not start + v["combustion_duration"] < v["exhaust_valve_open"]:
        return (f"combustion must end before the exhaust valve opens: {label('combustion_start')} "
                f"+ {label('combustion_duration')} >= {label('exhaust_valve_open')}")
    # compression peak at MCR must stay below the target (checked exactly in cylinder_pressure)
    p_comp = v["p_scav_MCR"] * v["compression_ratio"] ** v["polytropic_exponent"]
    if not p_comp < v["p_max_MCR"]:
        return (f"{label('p_max_MCR')} must exceed the compression pressure at MCR "
                f"p_scav_MCR*ratio^n = {p_comp / 1e6:.4g} MPa")
    if v["T_liner_top_MCR"] < v["T_liner_top_zero_load"] or v["T_liner_bottom_MCR"] < v["T_liner_bottom_zero_load"]:
        return "liner temperatures must not fall with load (MCR value below the zero-load value)"
    return None


_validate = validator(ENGINE_FIELDS, _cross_check)
_DEFAULT = {f.name: f.default for f in ENGINE_FIELDS}


@dataclass(frozen=True)
class EngineParams:
    """Parameters of the engine model, SI; defaults: the 4T50ME-X (see module docstring).

    Each field is declared, with unit, range and description, in
    :data:`ENGINE_FIELDS`; construction validates every field and the relations
    between them (``rod_length > crank_radius``; EVO < ports open < BDC < ports
    close <= EVC < start of combustion; combustion ends before EVO; peak target
    above the compression pressure) and raises ``ModelFileError``.
    """

    n_cylinders: int = _DEFAULT["n_cylinders"]
    bore: float = _DEFAULT["bore"]
    crank_radius: float = _DEFAULT["crank_radius"]
    rod_length: float = _DEFAULT["rod_length"]
    P_MCR: float = _DEFAULT["P_MCR"]
    omega_MCR: float = _DEFAULT["omega_MCR"]
    speed_time_constant: float = _DEFAULT["speed_time_constant"]
    astern: bool = _DEFAULT["astern"]
    initial_load: float = _DEFAULT["initial_load"]
    initial_crank_angle: float = _DEFAULT["initial_crank_angle"]
    compression_ratio: float = _DEFAULT["compression_ratio"]
    polytropic_exponent: float = _DEFAULT["polytropic_exponent"]
    p_scav_zero_load: float = _DEFAULT["p_scav_zero_load"]
    p_scav_MCR: float = _DEFAULT["p_scav_MCR"]
    scavenge_exponent: float = _DEFAULT["scavenge_exponent"]
    p_max_MCR: float = _DEFAULT["p_max_MCR"]
    exhaust_valve_open: float = _DEFAULT["exhaust_valve_open"]
    scavenge_ports_open: float = _DEFAULT["scavenge_ports_open"]
    exhaust_valve_close: float = _DEFAULT["exhaust_valve_close"]
    combustion_start: float = _DEFAULT["combustion_start"]
    combustion_duration: float = _DEFAULT["combustion_duration"]
    wiebe_shape: float = _DEFAULT["wiebe_shape"]
    wiebe_a: float = _DEFAULT["wiebe_a"]
    heat_release_exponent: float = _DEFAULT["heat_release_exponent"]
    blowdown_exponent: float = _DEFAULT["blowdown_exponent"]
    pressure_grid_step: float = _DEFAULT["pressure_grid_step"]
    T_liner_top_zero_load: float = _DEFAULT["T_liner_top_zero_load"]
    T_liner_top_MCR: float = _DEFAULT["T_liner_top_MCR"]
    T_liner_bottom_zero_load: float = _DEFAULT["T_liner_bottom_zero_load"]
    T_liner_bottom_MCR: float = _DEFAULT["T_liner_bottom_MCR"]
    name: str = "4T50ME-X"

    def __post_init__(self):
        _validate(self)

    @property
    def direction(self) -> float:
        """+1 ahead, -1 astern. [-]"""
        return -1.0 if self.astern else 1.0

    @property
    def stroke(self) -> float:
        """Stroke S = 2R. [m]"""
        return 2.0 * self.crank_radius

    def flat(self) -> dict[str, Any]:
        """``{FMU parameter name: SI value}`` (the ``name`` string is not included)."""
        values = {f.name: getattr(self, f.name) for f in ENGINE_FIELDS}
        return {n: v for n, _, v in flat_items(ENGINE_FIELDS, values)}

    def replace(self, overrides: Mapping[str, Any], where: str = "engine parameters") -> "EngineParams":
        """Return a validated copy with flat SI overrides ``{name: value}`` applied."""
        values = {f.name: getattr(self, f.name) for f in ENGINE_FIELDS}
        return dataclasses.replace(self, **unflatten(ENGINE_FIELDS, values, overrides, where))


def load_engine_params(path: str | Path) -> EngineParams:
    """Read an engine model file.

    Parameters
    ----------
    path : str or Path
        TOML file with tables ``[geometry] [rating] [speed] [pressure] [liner]``
        and an optional top-level ``name``. [-]

    Returns
    -------
    EngineParams

    Raises
    ------
    ringpack.errors.ModelFileError
        Naming the file, the key and the allowed range.
    """
    fields = ENGINE_FIELDS + (Field("name", "", "name", "-", "Model name [-]", "4T50ME-X", kind="str"),)
    return EngineParams(**load_fields(path, fields, _cross_check))
