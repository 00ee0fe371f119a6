"""Compressible flow of an ideal gas through an orifice (a ring's end gap, a collapsed ring's face).

One-dimensional isentropic flow from the upstream stagnation state
(``p_u``, ``T_u``) through a throat of area ``A`` to the downstream pressure
``p_d``, with a discharge coefficient ``C_d`` for the vena contracta and the
friction of a real orifice. Subsonic while ``p_d/p_u`` is above the critical
ratio, choked (sonic throat, the flow independent of ``p_d``) below it.

Near equal pressures the isentropic flow goes as sqrt(Δp): its derivative is
unbounded at Δp = 0, which no implicit step can linearise. Below a pressure
difference of :data:`LINEAR_RATIO` (0.1 % of the upstream pressure) the flow
is taken linear in Δp instead, through the flow at that ratio (continuous,
the derivative bounded): the usual regularisation of orifice models in
system codes. Above it the flow is the isentropic one to the last bit.

References
----------
J. B. Heywood, *Internal Combustion Engine Fundamentals* (McGraw-Hill, 1988),
App. C, eqs. (C.8)-(C.9): compressible flow through a flow restriction.
"""
from __future__ import annotations

import math

__all__ = ["R_AIR", "LINEAR_RATIO", "critical_ratio", "flow_function", "orifice_flow"]

#: Specific gas constant of air (the burnt gas of a lean two-stroke is within 1 %). [J/(kg K)]
R_AIR = 287.05
#: Pressure ratio p_d/p_u above which the flow is taken linear in Δp (see the module docstring). [-]
LINEAR_RATIO = 0.999


def critical_ratio(gamma: float) -> float:
    """Critical pressure ratio ``(2/(γ+1))^(γ/(γ-1))`` below which the flow chokes. [-]

    Parameters
    ----------
    gamma : float
        Ratio of specific heats γ > 1. [-]
    """
    return (2.0 / (gamma + 1.0)) ** (gamma / (gamma - 1.0))


def flow_function(ratio: float, gamma: float) -> tuple[float, float]:
    """The isentropic flow function ψ(r) and its derivative dψ/dr, r = p_d/p_u in [0, 1). [-]

    Notes
    -----
    .. math:: \\psi = \\sqrt{\\frac{2\\gamma}{\\gamma - 1}\\left(r^{2/\\gamma} - r^{(\\gamma+1)/\\gamma}\\right)}
              \\quad (r > r_c), \\qquad
              \\psi = \\sqrt{\\gamma}\\left(\\frac{2}{\\gamma + 1}\\right)^{(\\gamma+1)/(2(\\gamma-1))},
              \\ \\psi' = 0 \\quad (r \\le r_c)

    so that the mass flow is :math:`\\dot m = C_d A\\, p_u \\psi / \\sqrt{R T_u}` [Heywood C.8, C.9].
    """
    if ratio <= critical_ratio(gamma):
        return math.sqrt(gamma) * (2.0 / (gamma + 1.0)) ** ((gamma + 1.0) / (2.0 * (gamma - 1.0))), 0.0
    c = 2.0 * gamma / (gamma - 1.0)
    a = ratio ** (2.0 / gamma)
    b = ratio ** ((gamma + 1.0) / gamma)
    psi = math.sqrt(c * (a - b))
    dpsi = c * ((2.0 / gamma) * a / ratio - ((gamma + 1.0) / gamma) * b / ratio) / (2.0 * psi)
    return psi, dpsi


def orifice_flow(p1: float, p2: float, t1: float, t2: float, area: float, cd: float,
                 gamma: float, gas_constant: float = R_AIR) -> tuple[float, float, float]:
    """Mass flow from side 1 to side 2 (negative: from 2 to 1) and its derivatives.

    Parameters
    ----------
    p1, p2 : float
        Pressures either side, absolute, >= 0. [Pa]
    t1, t2 : float
        Gas temperatures either side (the upstream one is used). [K]
    area : float
        Geometric flow area A >= 0. [m²]
    cd : float
        Discharge coefficient C_d. [-]
    gamma : float
        Ratio of specific heats. [-]
    gas_constant : float
        Specific gas constant R. [J/(kg K)]

    Returns
    -------
    (w, dw_dp1, dw_dp2) : tuple of float
        Mass flow [kg/s] and its partial derivatives [kg/(s Pa)].

    Notes
    -----
    With the upstream side u (the higher pressure) and r = p_d/p_u:
    ``w = ±C_d A p_u ψ(r)/sqrt(R T_u)`` for r < :data:`LINEAR_RATIO`, and
    ``w = K (p1 - p2)``, ``K = C_d A ψ(r_lin)/((1 - r_lin) sqrt(R T_u))`` above it
    (equal to the isentropic flow at r = r_lin, so continuous).
    """
    if area <= 0.0:
        return 0.0, 0.0, 0.0
    if p1 >= p2:
        sign, p_up, p_dn, t_up = 1.0, p1, p2, t1
    else:
        sign, p_up, p_dn, t_up = -1.0, p2, p1, t2
    if p_up <= 0.0:   # vacuum both sides
        return 0.0, 0.0, 0.0
    c = cd * area / math.sqrt(gas_constant * t_up)
    ratio = p_dn / p_up
    if ratio >= LINEAR_RATIO:
        psi, _ = flow_function(LINEAR_RATIO, gamma)
        k = c * psi / (1.0 - LINEAR_RATIO)
        return k * (p1 - p2), k, -k
    psi, dpsi = flow_function(ratio, gamma)
    w = sign * c * p_up * psi
    d_up = sign * c * (psi - ratio * dpsi)
    d_dn = sign * c * dpsi
    return (w, d_up, d_dn) if sign > 0.0 else (w, d_dn, d_up)
