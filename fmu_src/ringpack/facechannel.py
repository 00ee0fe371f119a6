"""Gas through a ring face that no film seals: laminar, isothermal, compressible channel flow.

A ring whose film has no wetted length (the empty film of a starved ring,
:mod:`ringpack.cavitation`: ``b - a = 0``) leaves the gap between its running
face and the liner open to the gas either side. That gap is microns high and
millimetres long, so the gas crosses it as a viscous channel flow, not as an
orifice jet: per unit circumference, with the gap ``h(s)`` along the face,

    q_m ∫_0^l0 ds / h(s)³ = (p_1² − p_2²) / (24 μ R T)                 [kg/(m s)]

(the compressible Reynolds equation of gas-lubricated films, steady and
without sliding, for an isothermal ideal gas: ρ = p/(RT) and
q_m = −ρ h³/(12 μ) dp/ds constant along s, integrated from side 1 to side 2). The ring's mass flow is ``π D q_m``: the
conductance ``K = π D / ∫ ds/h³`` [m³] holds the geometry
(:func:`face_conductance`), :func:`channel_flow` the gas. The gap is the
expected gap of Patir & Cheng at each point of the profile (the roughness
keeps it open where the nominal film is in contact); the gas temperature the
mean of the two sides'.

Not represented: rarefaction (slip at the walls raises the flow by about
6 Kn, Kn = mean free path / h: 1–2 % at a few bar across a micron), the
Couette flow the sliding ring drags (the gas is far less viscous than the
pressure flow it carries needs), inertia at the gap's ends, and leakage through
the roughness of a face in heavy contact beyond what the expected gap carries.
"""
from __future__ import annotations

import numpy as np

from .flowfactors import expected_gaps
from .orifice import R_AIR

__all__ = ["gas_viscosity", "face_conductance", "channel_flow", "SUTHERLAND_MU0", "SUTHERLAND_T0",
           "SUTHERLAND_S", "FACE_POINTS", "SEALING_LENGTH"]

#: Sutherland's law for air: μ0 at T0 and the constant S (F. M. White, *Viscous Fluid Flow*, 3rd ed.,
#: eq. 1-36, table 1-2: within 2 % from 170 to 1,900 K). [Pa s], [K], [K]
SUTHERLAND_MU0, SUTHERLAND_T0, SUTHERLAND_S = 1.716e-5, 273.15, 110.4
#: Points along the face for ∫ ds/h³ (trapezoidal; within 1.1e-6 of the closed form for the 4T50ME-X
#: face as a parabolic barrel at 0.3-2 µm films, tests/physics/test_face_channel.py). [-]
FACE_POINTS = 401
#: A wetted length at most this leaves the face open to the gas (an empty film has exactly 0). [m]
SEALING_LENGTH = 1e-9


def gas_viscosity(temperature: float) -> float:
    """Dynamic viscosity of air (the burnt gas of a lean two-stroke within a few %) by Sutherland's law. [Pa s]

    Parameters
    ----------
    temperature : float
        Gas temperature T > 0. [K]
    """
    t = temperature
    return SUTHERLAND_MU0 * (t / SUTHERLAND_T0) ** 1.5 * (SUTHERLAND_T0 + SUTHERLAND_S) / (t + SUTHERLAND_S)


def face_conductance(profile, h_min: float, sigma: float, perimeter: float) -> float:
    """``K = π D / ∫_0^l0 ds / h̄(s)³`` of a ring face open to the gas. [m³]

    Parameters
    ----------
    profile : BarrelProfile or TabulatedProfile
        The running face, ``profile.f(x)`` over ``[0, profile.width]``.
    h_min : float
        Nominal film at the face's minimum (may be <= 0 in contact). [m]
    sigma : float
        Composite roughness; the gap is σ·expected_gap(h/σ) (the nominal gap where σ = 0). [m]
    perimeter : float
        π D. [m]
    """
    x = np.linspace(0.0, profile.width, FACE_POINTS)
    h = h_min + np.asarray(profile.f(x), dtype=float)
    gap = expected_gaps(h, sigma)
    if not np.all(gap > 0.0):
        return 0.0
    inv = 1.0 / gap ** 3
    resistance = float(np.sum(0.5 * (inv[1:] + inv[:-1]) * np.diff(x)))
    return perimeter / resistance


def channel_flow(p1: float, p2: float, t1: float, t2: float, conductance: float) -> tuple[float, float, float]:
    """Mass flow from side 1 to side 2 through an open face and its derivatives: (ṁ, ∂ṁ/∂p1, ∂ṁ/∂p2).

    ``ṁ = K (p1² − p2²) / (24 μ(T̄) R T̄)``, T̄ = (t1 + t2)/2 (module docstring).
    [kg/s], [kg/(s Pa)], [kg/(s Pa)]

    Parameters
    ----------
    p1, p2 : float
        Pressures either side. [Pa]
    t1, t2 : float
        Gas temperatures either side. [K]
    conductance : float
        K of :func:`face_conductance` (0: the face is sealed). [m³]
    """
    if conductance <= 0.0:
        return 0.0, 0.0, 0.0
    t = 0.5 * (t1 + t2)
    c = conductance / (24.0 * gas_viscosity(t) * R_AIR * t)
    return c * (p1 * p1 - p2 * p2), 2.0 * c * p1, -2.0 * c * p2

