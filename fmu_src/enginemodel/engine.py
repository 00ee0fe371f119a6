"""The engine model: one cylinder's view of a crosshead two-stroke engine.

:class:`EngineSimulator` combines the exact speed lag (:mod:`.speed`), the crank
kinematics (``ringpack.kinematics``), the cylinder-pressure cycle
(:mod:`.cylinder_pressure`) and the load-dependent scavenge pressure, liner
temperatures and shaft power (:mod:`.operating_point`).

Step contract (FMI co-simulation semantics)
-------------------------------------------
``step(load, dt)`` holds ``load`` constant over [t, t + dt], advances speed and
crank angle by the exact solution of the lag, and returns the outputs at the
END of the step, t + dt.  The simulator keeps no time of its own (the caller
owns time, as an integer step count); results do not depend on how a time
interval is split into steps, up to rounding.

- crank angle: continuous, not wrapped; increases ahead, decreases astern.
- operating load λ = (|ω|/ω_MCR)³ of the lagged speed drives p_cyl, p_scav,
  T_liner and the shaft power, so they form one operating point with the speed.
- piston acceleration includes the crank's angular acceleration
  α = (ω_set − ω)/τ at the end of the step.
- cycle: completed revolutions = TDC passages in the running direction,
  ``floor(±θ/2π)`` (+ ahead, − astern), so it counts up both ways.
"""
from __future__ import annotations

import math
from dataclasses import astuple, dataclass, fields
from typing import Any, Mapping

from ringpack.kinematics import piston_acceleration, piston_position, piston_velocity

from enginemodel.cylinder_pressure import CylinderPressureModel
from enginemodel.operating_point import liner_temperatures, scavenge_pressure, shaft_power_per_cylinder
from enginemodel.parameters import EngineParams
from enginemodel._state import check_state, state_number
from enginemodel.speed import check_load, lag_step, operating_load, speed_setpoint

__all__ = ["EngineOutputs", "EngineSimulator"]

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class EngineOutputs:
    """Engine outputs at one instant (the end of a step), SI.

    Attributes
    ----------
    crank_angle : float
        Continuous crank angle, 0 = TDC. [rad]
    crank_speed : float
        dθ/dt, negative astern. [rad/s]
    piston_position : float
        Piston below TDC. [m]
    piston_velocity : float
        dy/dt, positive toward BDC. [m/s]
    piston_acceleration : float
        d²y/dt². [m/s²]
    p_cyl : float
        Cylinder gas pressure, absolute. [Pa]
    p_scav : float
        Scavenge-air pressure, absolute. [Pa]
    T_liner_top, T_liner_bottom : float
        Liner temperature at the top / bottom of the stroke. [K]
    shaft_power : float
        Shaft power of one cylinder. [W]
    cycle : float
        Completed revolutions (integer-valued). [-]
    load_actual : float
        Operating load (|ω|/ω_MCR)³ of the lagged speed. [-]
    """

    crank_angle: float
    crank_speed: float
    piston_position: float
    piston_velocity: float
    piston_acceleration: float
    p_cyl: float
    p_scav: float
    T_liner_top: float
    T_liner_bottom: float
    shaft_power: float
    cycle: float
    load_actual: float

    def as_dict(self) -> dict[str, float]:
        """``{output name: value}`` in the order of ``ENGINE_OUTPUTS``."""
        return {f.name: v for f, v in zip(fields(self), astuple(self))}


class EngineSimulator:
    """Engine model stepped by the caller.

    Parameters
    ----------
    params : EngineParams, optional
        The engine; default the 4T50ME-X.

    Attributes
    ----------
    params : EngineParams
    pressure : CylinderPressureModel
        The calibrated pressure cycle (``pressure.Q_MCR`` etc.).
    """

    def __init__(self, params: EngineParams | None = None):
        self.params = params if params is not None else EngineParams()
        self.pressure = CylinderPressureModel.from_params(self.params)
        self.reset()

    def reset(self) -> None:
        """Return to the start: steady state at ``initial_load``, ``initial_crank_angle``."""
        p = self.params
        self._theta = p.initial_crank_angle
        self._omega = speed_setpoint(p.initial_load, p.omega_MCR, p.direction)
        self._load = p.initial_load

    def step(self, load: float, dt: float) -> EngineOutputs:
        """Advance over [t, t + dt] with ``load`` held; return the outputs at t + dt.

        Parameters
        ----------
        load : float
            Engine load, fraction of MCR power, in [0, 1.1]. [-]
        dt : float
            Step size, >= 0. [s]

        Raises
        ------
        ringpack.errors.InputError
            Load NaN or outside [0, 1.1]; dt negative or not finite.
        """
        p = self.params
        load = check_load(load)
        omega_set = speed_setpoint(load, p.omega_MCR, p.direction)
        omega, dtheta = lag_step(self._omega, omega_set, p.speed_time_constant, dt)
        self._theta += dtheta
        self._omega = omega
        self._load = load
        return self.outputs()

    def outputs(self) -> EngineOutputs:
        """Outputs of the current state (e.g. at initialisation, before any step)."""
        p = self.params
        theta, omega = self._theta, self._omega
        alpha = (speed_setpoint(self._load, p.omega_MCR, p.direction) - omega) / p.speed_time_constant
        lam = operating_load(omega, p.omega_MCR)
        T_top, T_bottom = liner_temperatures(lam, p)
        R, L = p.crank_radius, p.rod_length
        return EngineOutputs(
            crank_angle=theta,
            crank_speed=omega,
            piston_position=float(piston_position(theta, R, L)),
            piston_velocity=float(piston_velocity(theta, omega, R, L)),
            piston_acceleration=float(piston_acceleration(theta, omega, alpha, R, L)),
            p_cyl=self.pressure.p_cyl(theta, lam),
            p_scav=scavenge_pressure(lam, p),
            T_liner_top=T_top,
            T_liner_bottom=T_bottom,
            shaft_power=shaft_power_per_cylinder(lam, p),
            cycle=float(math.floor(p.direction * theta / _TWO_PI)),
            load_actual=lam,
        )

    def get_state(self) -> dict[str, Any]:
        """Copy of the state as a JSON-serialisable dict (crank angle, speed, held load)."""
        return {"model": "EngineSimulator", "version": 1,
                "crank_angle": self._theta, "crank_speed": self._omega, "load": self._load}

    def set_state(self, state: Mapping[str, Any]) -> None:
        """Restore a state from :meth:`get_state`; nothing changes if it is refused.

        Raises
        ------
        ringpack.errors.InputError
            Not an engine state, a key missing, a value not a finite number or not a legal load.
        """
        check_state(state, "EngineSimulator", 1)
        theta = state_number(state, "crank_angle", "rad")
        omega = state_number(state, "crank_speed", "rad/s")
        load = check_load(state_number(state, "load", "-"))
        self._theta, self._omega, self._load = theta, omega, load
