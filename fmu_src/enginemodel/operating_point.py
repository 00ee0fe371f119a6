"""Quantities that follow the operating load: scavenge pressure, liner temperatures, power.

All take the operating load λ = (|ω|/ω_MCR)³ of the lagged speed (equal to the
load input in steady state), so pressure, temperatures and power move together
with the speed during a load change.  λ may reach 1.1 (overload); the linear
laws are extrapolated there.  The liner temperatures have no thermal lag of
their own (the liner's thermal time constant of minutes is long against the
few cycles of a ring-pack study; a scenario wanting it can filter the load).
"""
from __future__ import annotations

from enginemodel.parameters import EngineParams

__all__ = ["scavenge_pressure", "liner_temperatures", "shaft_power_per_cylinder"]


def scavenge_pressure(load: float, params: EngineParams) -> float:
    """Scavenge-air pressure, absolute.

    Parameters
    ----------
    load : float
        Operating load λ >= 0. [-]
    params : EngineParams
        ``p_scav_zero_load``, ``p_scav_MCR`` [Pa] and ``scavenge_exponent`` [-].

    Returns
    -------
    float
        p_scav. [Pa]

    Notes
    -----
    .. math:: p_{scav} = p_0 + (p_{MCR} - p_0)\\,\\lambda^k

    Defaults p0 = 0.101325 MPa (no boost), p_MCR = 0.45 MPa, k = 1: the boost
    (gauge) pressure of a turbocharged two-stroke rises roughly in proportion to
    load (MAN B&W shop-test curves); the auxiliary blowers at low load are not
    modelled.
    """
    return params.p_scav_zero_load + (params.p_scav_MCR - params.p_scav_zero_load) * max(load, 0.0) ** params.scavenge_exponent


def liner_temperatures(load: float, params: EngineParams) -> tuple[float, float]:
    """Liner temperature at the top and at the bottom of the stroke.

    Parameters
    ----------
    load : float
        Operating load λ >= 0. [-]
    params : EngineParams
        Zero-load and MCR temperatures, top and bottom. [K]

    Returns
    -------
    T_top, T_bottom : float
        Liner surface temperatures at TDC and BDC ring positions. [K]

    Notes
    -----
    .. math:: T = T_0 + (T_{MCR} - T_0)\\,\\lambda

    Defaults: top 170 -> 220 °C, bottom 100 -> 125 °C (zero load -> MCR), in
    the range measured on large-bore two-stroke liners (top 180-250 °C near the
    TDC position of the top ring, bottom ~100-130 °C near the scavenge ports).
    """
    lam = max(load, 0.0)
    top = params.T_liner_top_zero_load + (params.T_liner_top_MCR - params.T_liner_top_zero_load) * lam
    bottom = params.T_liner_bottom_zero_load + (params.T_liner_bottom_MCR - params.T_liner_bottom_zero_load) * lam
    return top, bottom


def shaft_power_per_cylinder(load: float, params: EngineParams) -> float:
    """Shaft (brake) power delivered by one cylinder.

    Parameters
    ----------
    load : float
        Operating load λ = (|N|/N_MCR)³ of the lagged speed. [-]
    params : EngineParams
        ``P_MCR`` [W], ``n_cylinders`` [-].

    Returns
    -------
    float
        P = P_MCR λ / n_cyl >= 0, also astern. [W]

    Notes
    -----
    .. math:: P = \\frac{P_{MCR}}{n_{cyl}} \\left(\\frac{|N|}{N_{MCR}}\\right)^3

    The propeller law with the lagged speed, so power, speed and the pressure
    cycle are one consistent operating point; in steady state P = P_MCR·load/n_cyl.
    """
    return params.P_MCR * max(load, 0.0) / params.n_cylinders
