"""Inputs and outputs of the pack simulator: the one list the FMU interface is built from.

``RING_OUTPUTS`` and ``PACK_OUTPUTS`` are tuples of (name, unit, description);
the FMU registers ``ring[k].<name>`` for k = 1..N, the pack names as they are,
and ``liner.y[j]``/``liner.h[j]`` for j = 1..M. Descriptions end with the unit.
``FMI_TYPES`` names the outputs that are not Real at the FMU interface
(flags: Boolean, counters and codes: Integer); the values stay floats here,
whole-valued, and the FMU casts them.  A row not listed is Real.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

#: names of the ``ring[k].regime`` codes 0..5 (:mod:`ringpack.ring`)
REGIMES = ("flooded", "accumulating", "consuming", "starved", "collapsed", "asperity")

RING_OUTPUTS = (
    ("h_min", "m", "Minimum nominal film (mean-plane separation) under the ring; <= 0 in heavy contact [m]"),
    ("h_gap", "m", "Expected (average) gap at the minimum film, always > 0 [m]"),
    ("h_inlet", "m", "Film thickness at the inlet meniscus [m]"),
    ("h_cav", "m", "Film thickness where the film ends (rupture point or trailing edge) [m]"),
    ("h_out", "m", "Oil film left on the liner behind the ring, q_out/|U| [m]"),
    ("x_inlet", "m", "Inlet meniscus position from the ring's top edge [m]"),
    ("x_cav", "m", "Film end (cavitation) position from the ring's top edge [m]"),
    ("p_max", "Pa", "Peak film pressure [Pa]"),
    ("W_oil", "N/m", "Hydrodynamic load per unit circumference [N/m]"),
    ("W_asp", "N/m", "Asperity contact load per unit circumference [N/m]"),
    ("F_fric_oil", "N", "Viscous friction force on the ring, positive toward TDC [N]"),
    ("F_fric_asp", "N", "Asperity friction force on the ring, positive toward TDC [N]"),
    ("F_fric", "N", "Total friction force on the ring, positive toward TDC [N]"),
    ("P_fric", "W", "Friction power loss of the ring |F v| [W]"),
    ("V_acc", "m3", "Oil accumulated in front of the ring [m3]"),
    ("V_passed", "m3", "Cumulative oil the ring has left behind its trailing edge [m3]"),
    ("starved", "1", "1 when the ring is starved (inlet moved inward), else 0 [1]"),
    ("regime", "1", "0 flooded, 1 accumulating, 2 consuming, 3 starved, 4 collapsed, 5 asperity-dominated [1]"),
    ("iterations", "1", "Force-balance iterations of the last step [1]"),
    ("residual", "1", "Relative force-balance residual of the last step [1]"),
)

PACK_OUTPUTS = (
    ("F_fric", "N", "Total friction force of the pack, positive toward TDC [N]"),
    ("P_fric", "W", "Total friction power loss of the pack [W]"),
    ("E_fric", "J", "Cumulative friction energy since the start [J]"),
    ("V_liner", "m3", "Oil on the liner [m3]"),
    ("V_acc_total", "m3", "Oil accumulated in front of all rings [m3]"),
    ("V_under_rings", "m3", "Oil in the films under the rings [m3]"),
    ("V_consumed", "m3", "Cumulative oil lost to the combustion chamber [m3]"),
    ("V_drained", "m3", "Cumulative oil drained to the scavenge space [m3]"),
    ("V_injected", "m3", "Cumulative oil injected by the lubricator [m3]"),
    ("V_supplied", "m3", "Cumulative net oil given by a flooded supply (0 with the film supply) [m3]"),
    ("retries", "1", "Cumulative number of steps the solver retried (sub-steps, then a relaxed tolerance) [1]"),
    ("budget_error", "1", "Oil budget error relative to initial plus injected oil [1]"),
)


#: The oil sinks beyond PACK_OUTPUTS (:meth:`ringpack.pack.PackSimulator.oil_output_vector` order; the FMU's
#: names as they are, appended after the gas outputs so that no earlier value reference moves).
OIL_OUTPUTS = (
    ("V_evaporated", "m3", "Cumulative oil evaporated from the liner film above the top ring into the cylinder "
                           "gas (0 unless the pack file's [evaporation] model is on) [m3]"),
)

#: The gas network's outputs (:func:`ringpack.gasnetwork.output_vector` order), then ``p_land[k]`` for the
#: N - 1 lands (the FMU's ``gas.<name>``; :meth:`ringpack.pack.PackSimulator.gas_output_vector`). With the
#: pressure drops or the land-pressure inputs the flows are 0 and ``p_land`` the pressures the rings saw.
GAS_OUTPUTS = (
    ("mdot_blowby", "kg/s", "Blow-by: net gas mass flow through the last ring into the scavenge space, at the "
                            "end of the step [kg/s]"),
    ("Q_blowby", "l/min", "Blow-by as a volume flow at normal conditions (0 degC, 101.325 kPa), as test beds "
                          "report it [l/min]"),
    ("mdot_reverse_top", "kg/s", "Reverse gas flow through the top ring's end gap, from the land below it into "
                                 "the cylinder, >= 0 [kg/s]"),
    ("m_blowby", "kg", "Cumulative net blow-by mass since the start [kg]"),
    ("m_reverse_top", "kg", "Cumulative reverse gas mass through the top ring's end gap [kg]"),
    ("m_blowby_cycle", "kg", "Blow-by mass of the last complete revolution (one two-stroke cycle, TDC to TDC); "
                             "0 before the first [kg]"),
    ("m_lands", "kg", "Gas mass in the land volumes between the rings [kg]"),
    ("mass_error", "1", "Gas mass budget error (lands + blow-by - inflow - initial) relative to the largest "
                        "of the initial, the inflow and the blow-by [1]"),
)
#: Unit and description of the land pressures ``p_land[k]``, k = 1 .. N - 1, after GAS_OUTPUTS.
GAS_LAND_OUTPUT = ("Pa", "Gas pressure between ring k and ring k + 1 (network, pressure drops or inputs), "
                         "absolute [Pa]")

#: FMI type of the ring and pack outputs that are not Real (names of RING_OUTPUTS / PACK_OUTPUTS).
FMI_TYPES = {"starved": "Boolean", "regime": "Integer", "iterations": "Integer"}


@dataclass(frozen=True)
class PackInputs:
    """Inputs held over one step [t, t + dt] (FMI co-simulation semantics).

    Parameters
    ----------
    crank_angle : float
        Crank angle at the start of the step, 0 at TDC, continuous. [rad]
    crank_speed : float
        ω; negative when running astern, 0 when stopped. [rad/s]
    p_cyl, p_scav : float
        Cylinder pressure above ring 1 and pressure below the pack (absolute). [Pa]
    T_liner_top, T_liner_bottom : float
        Liner temperature at the top and bottom of the stroke. [K]
    q_inj : float
        Lubricator flow (mean over the step). [m³/s]
    p_land : tuple of float, optional
        Inter-ring pressures (N - 1), used when the model says so. [Pa]
    """

    crank_angle: float
    crank_speed: float
    p_cyl: float
    p_scav: float
    T_liner_top: float
    T_liner_bottom: float
    q_inj: float = 0.0
    p_land: tuple | None = None


class RingOutputs(NamedTuple):
    """Per-ring results at the end of a step (units in RING_OUTPUTS); immutable."""

    h_min: float
    h_gap: float
    h_inlet: float
    h_cav: float
    h_out: float
    x_inlet: float
    x_cav: float
    p_max: float
    W_oil: float
    W_asp: float
    F_fric_oil: float
    F_fric_asp: float
    F_fric: float
    P_fric: float
    V_acc: float
    V_passed: float
    starved: float
    regime: float
    iterations: float
    residual: float


class PackOutputs(NamedTuple):
    """Pack results at the end of a step (units in PACK_OUTPUTS and OIL_OUTPUTS); immutable."""

    time: float
    crank_angle: float
    rings: tuple
    F_fric: float
    P_fric: float
    E_fric: float
    V_liner: float
    V_acc_total: float
    V_under_rings: float
    V_consumed: float
    V_drained: float
    V_injected: float
    V_supplied: float
    retries: int
    budget_error: float
    liner_y: np.ndarray
    liner_h: np.ndarray
    V_evaporated: float = 0.0

    def as_dict(self) -> dict[str, float]:
        """Flat {FMU variable name: value}, rings and liner samples 1-based."""
        out: dict[str, float] = {}
        for k, ring in enumerate(self.rings, start=1):
            for name, _, _ in RING_OUTPUTS:
                out[f"ring[{k}].{name}"] = float(getattr(ring, name))
        for name, _, _ in PACK_OUTPUTS + OIL_OUTPUTS:
            out[name] = float(getattr(self, name))
        for j, (y, h) in enumerate(zip(self.liner_y, self.liner_h), start=1):
            out[f"liner.y[{j}]"] = float(y)
            out[f"liner.h[{j}]"] = float(h)
        return out


assert RingOutputs._fields == tuple(n for n, _, _ in RING_OUTPUTS)
assert set(FMI_TYPES) <= {n for n, _, _ in RING_OUTPUTS + PACK_OUTPUTS}
assert all(n in PackOutputs._fields for n, _, _ in PACK_OUTPUTS + OIL_OUTPUTS)
