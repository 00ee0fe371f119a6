"""Oil lost by evaporation from the liner film exposed to the cylinder gas (docs/physics.md, "Oil lost by evaporation").

Opt-in per pack file (``[evaporation] model = "lumped"``; the default ``"off"``
leaves every result as it was). The cylinder oil is one lumped pseudo-component:
a liquid of molar mass M whose vapour pressure follows the Clausius–Clapeyron
equation through its normal boiling point T_b with a constant enthalpy of
vaporisation ΔH (:func:`vapour_pressure`). At the film surface the vapour is
at that pressure; the cylinder gas carries it away (and burns it) so that far
from the wall its concentration is taken as zero, and a gas-side mass-transfer
coefficient k_g sets the flux (:func:`evaporation_flux`)::

    m'' = k_g · M p_vap(T) / (R T)                        [kg/(m² s)]

the definition of a mass-transfer coefficient in the dilute limit (R. B. Bird,
W. E. Stewart, E. N. Lightfoot, *Transport Phenomena*, 2nd ed., ch. 22), with
the surface concentration c_A0 = p_vap/(R T) and none in the gas, c_A∞ = 0.
T is the film's temperature, taken as the liner's at that height: linear over
the top ring's travel between ``T_liner_top`` and ``T_liner_bottom``
(:func:`ringpack.liner.liner_temperature`, the rule the rings' Walther
viscosity uses). The flux does not depend on the film's
thickness, so a film at constant temperature thins linearly,
``h(t) = h0 − m'' t / ρ``, until it is gone.

Only the liner above the top ring's upper edge sees the cylinder gas
(:func:`evaporate_exposed`): once per internal step, at its end, each cell
above the edge (the cell the edge is in for its exposed part) loses
``min(m''/ρ · Δt · length, the oil on that length)``; a cell never goes below
zero, and what it loses is returned, to be booked as evaporated, so the oil
budget closes to rounding. The liner cells wholly above the top ring's upper
edge at TDC, which no ring passes, start dry when the evaporation is on
(:meth:`ringpack.pack.PackSimulator.reset`).

What it is not: no distillation (the light ends of a real oil go first and the
rest grows less volatile; one pseudo-component has one volatility), no heat
balance of the film (it is at the wall's temperature, not heated by the gas or
cooled by its own evaporation), no vapour back-pressure in the gas, k_g a
constant over the cycle (no dependence on the gas state or the swirl), and no
evaporation from the banks, the films under the rings or the oil on the piston.
"""
from __future__ import annotations

import math

import numpy as np

from ._jit import njit
from .liner import liner_temperature

__all__ = ["R_GAS", "P_NORMAL", "vapour_pressure", "evaporation_flux", "evaporate_exposed"]

#: Molar gas constant (CODATA 2018, exact). [J/(mol K)]
R_GAS = 8.314462618
#: The pressure a normal boiling point is given at. [Pa]
P_NORMAL = 101325.0


@njit
def vapour_pressure(temperature, boiling_point, enthalpy):
    """Vapour pressure of the lumped oil at ``temperature`` [K]. [Pa]

    Parameters
    ----------
    temperature : float
        Film temperature. [K]
    boiling_point : float
        Normal boiling point T_b of the lumped pseudo-component (p_vap = 101.325 kPa). [K]
    enthalpy : float
        Enthalpy of vaporisation ΔH, constant over [T, T_b]. [J/mol]

    Notes
    -----
    The integrated Clausius–Clapeyron equation
    ``p_vap = p_n exp(−ΔH/R (1/T − 1/T_b))`` (P. Atkins, J. de Paula,
    *Physical Chemistry*, 8th ed., ch. 4: ideal vapour, the liquid's volume
    neglected, ΔH constant).
    """
    return P_NORMAL * math.exp(-enthalpy / R_GAS * (1.0 / temperature - 1.0 / boiling_point))


@njit
def evaporation_flux(temperature, mass_transfer, molar_mass, boiling_point, enthalpy):
    """Evaporated mass per unit film area and time at ``temperature`` [K]. [kg/(m² s)]

    Parameters
    ----------
    temperature : float
        Film temperature T. [K]
    mass_transfer : float
        Gas-side mass-transfer coefficient k_g. [m/s]
    molar_mass : float
        Molar mass M of the lumped pseudo-component. [kg/mol]
    boiling_point, enthalpy : float
        Its normal boiling point [K] and enthalpy of vaporisation [J/mol] (:func:`vapour_pressure`).

    Notes
    -----
    ``m'' = k_g M p_vap(T) / (R T)``: the vapour concentration at the surface
    [kg/m³] (ideal gas at the film temperature) times k_g, into gas that holds
    none (module docstring).
    """
    return (mass_transfer * molar_mass * vapour_pressure(temperature, boiling_point, enthalpy)
            / (R_GAS * temperature))


@njit
def evaporate_exposed(liner, edges, y_edge, dt, z_top, stroke, t_top, dt_liner, mass_transfer, molar_mass,
                      boiling_point, enthalpy, density):
    """Evaporate the liner film above ``y_edge`` for ``dt``, in place; the volume removed [m³/m].

    Parameters
    ----------
    liner : ndarray
        Cell-average films h[c] on the cells [edges[c], edges[c + 1]]. [m]
    edges : ndarray
        The liner grid's cell edges (:class:`ringpack.liner.LinerGrid`). [m]
    y_edge : float
        The top ring's upper edge: the liner above it (y < y_edge) sees the cylinder gas. [m]
    dt : float
        Duration. [s]
    z_top, stroke : float
        The top ring's upper edge at TDC and the stroke: the liner temperature's
        profile (:func:`ringpack.liner.liner_temperature`). [m]
    t_top, dt_liner : float
        Liner temperature at the top [K] and its change to the bottom [K].
    mass_transfer, molar_mass, boiling_point, enthalpy : float
        :func:`evaporation_flux`'s parameters. [m/s, kg/mol, K, J/mol]
    density : float
        Oil density ρ. [kg/m³]

    Notes
    -----
    A cell wholly above the edge loses ``min(h m''/ρ Δt / h, 1)`` of its film,
    the cell holding the edge the same on its exposed length only (its film
    taken uniform over the cell); the temperature is the liner's at the middle
    of the exposed length. A cell that would lose more than it holds loses what
    it holds (a wholly exposed one is set to exactly 0), so no film goes below
    zero, and the sum of the volumes removed is returned (the budget's books).
    """
    n = liner.shape[0]
    if dt <= 0.0 or n == 0:
        return 0.0
    if y_edge < edges[0]:
        return 0.0
    edge_cell = np.searchsorted(edges, y_edge, side="right") - 1
    last = min(edge_cell, n - 1)
    total = 0.0
    for c in range(last + 1):
        h = liner[c]
        if h <= 0.0:
            continue
        cs = edges[c]
        dy = edges[c + 1] - cs
        whole = c < edge_cell
        length = dy if whole else y_edge - cs
        if length <= 0.0:
            continue
        t = liner_temperature(cs + 0.5 * length, z_top, stroke, t_top, dt_liner)
        demand = evaporation_flux(t, mass_transfer, molar_mass, boiling_point, enthalpy) / density * dt * length
        have = h * length
        if demand >= have:
            total += have
            liner[c] = 0.0 if whole else max(h - have / dy, 0.0)
        else:
            total += demand
            liner[c] = max(h - demand / dy, 0.0)
    return total
