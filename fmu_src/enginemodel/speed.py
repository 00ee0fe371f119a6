"""Crank speed from load: propeller law with a first-order lag, integrated exactly.

The governor/propeller system is reduced to

    dω/dt = (ω_set − ω)/τ,   ω_set = ±ω_MCR · load^(1/3)   (propeller law, − astern)

With the load input held over a step [t, t + Δt] (FMI semantics) the solution
is exact, so results do not depend on the step size:

    ω(t + Δt) = ω_set + (ω(t) − ω_set) e^(−Δt/τ)
    θ(t + Δt) = θ(t) + ω_set Δt + (ω(t) − ω_set) τ (1 − e^(−Δt/τ))

(the second line is the exact integral of the first).  ``1 − e^(−x)`` is
evaluated as ``−expm1(−x)`` to keep full precision for small steps.  The crank
angle is continuous (never wrapped); it decreases when running astern.
Load 0 gives ω_set = 0: the engine runs down exponentially; a stopped engine
(ω = 0) is a legal state.
"""
from __future__ import annotations

import math

from ringpack.errors import InputError, check_finite

from enginemodel.parameters import LOAD_MAX

__all__ = ["check_load", "speed_setpoint", "lag_step", "operating_load"]


def check_load(load: float) -> float:
    """Return ``float(load)`` or raise ``InputError`` naming ``load`` and its value.

    Parameters
    ----------
    load : float
        Engine load, fraction of MCR power, in [0, 1.1]. [-]
    """
    value = check_finite("load", load, "-")
    if not 0.0 <= value <= LOAD_MAX:
        raise InputError(f"load must be in [0, {LOAD_MAX}], got {value!r}")
    return value


def speed_setpoint(load: float, omega_MCR: float, direction: float = 1.0) -> float:
    """Steady crank speed of the propeller law.

    Parameters
    ----------
    load : float
        Engine load in [0, 1.1]. [-]
    omega_MCR : float
        Crank speed at MCR. [rad/s]
    direction : float
        +1 ahead, -1 astern. [-]

    Returns
    -------
    float
        ω_set. [rad/s]

    Notes
    -----
    .. math:: \\omega_{set} = \\pm\\omega_{MCR}\\,\\mathrm{load}^{1/3}
              \\quad(P \\propto N^3)

    References
    ----------
    physics.md §12; Overgaard, PhD thesis, DTU (2018), §5.1.
    """
    return direction * omega_MCR * check_load(load) ** (1.0 / 3.0)


def lag_step(omega: float, omega_set: float, time_constant: float, dt: float) -> tuple[float, float]:
    """Advance the first-order speed lag exactly over one step.

    Parameters
    ----------
    omega : float
        Crank speed at the start of the step. [rad/s]
    omega_set : float
        Set speed, held over the step. [rad/s]
    time_constant : float
        Lag time constant τ > 0. [s]
    dt : float
        Step size, >= 0. [s]

    Returns
    -------
    omega_end : float
        Crank speed at the end of the step. [rad/s]
    dtheta : float
        Exact crank-angle increment over the step. [rad]

    Notes
    -----
    .. math:: \\omega_1 = \\omega_0 + (\\omega_{set} - \\omega_0)(1 - e^{-\\Delta t/\\tau}),
              \\quad \\Delta\\theta = \\omega_{set}\\Delta t + (\\omega_0 - \\omega_{set})
              \\tau (1 - e^{-\\Delta t/\\tau})
    """
    step = check_finite("dt", dt, "s")
    if step < 0.0:
        raise InputError(f"dt must be >= 0 s, got {step!r} s")
    rise = -math.expm1(-step / time_constant)  # 1 - exp(-dt/tau)
    omega_end = omega + (omega_set - omega) * rise
    dtheta = omega_set * step + (omega - omega_set) * time_constant * rise
    return omega_end, dtheta


def operating_load(omega: float, omega_MCR: float) -> float:
    """Load of the current operating point on the propeller curve.

    Parameters
    ----------
    omega : float
        Crank speed (either sign). [rad/s]
    omega_MCR : float
        Crank speed at MCR. [rad/s]

    Returns
    -------
    float
        λ = (|ω|/ω_MCR)³; equals the load input in steady state. [-]
    """
    return (abs(omega) / omega_MCR) ** 3
