"""Cylinder gas pressure over the two-stroke cycle: single-zone polytropic + Wiebe.

Phases, in the ahead crank angle φ = θ mod 2π (0 = TDC):

- **Blow-down** EVO <= φ < SPO: the exhaust valve is open; the pressure relaxes
  from its value at EVO to the scavenge level,
  ``p = p_scav + (p_EVO − p_scav)(1 − s)^k``, ``s = (φ − EVO)/(SPO − EVO)``
  (a parametric shape, not a gas-exchange model; k = ``blowdown_exponent``).
- **Gas exchange** SPO <= φ < EVC: ports open (SPO to 2π − SPO, symmetric about
  BDC because the piston uncovers them), then the exhaust valve still open:
  ``p = p_scav`` (the exhaust receiver is taken at the scavenge level).
- **Closed cycle** EVC -> TDC -> EVO: compression from p_scav at EVC, Wiebe heat
  release around TDC, expansion.  The single-zone first law with the polytropic
  exponent n in place of γ (heat loss folded into n),
  ``dp = −n p dV/V + (n − 1) dQ/V``, integrates exactly to

      p V^n = p_scav V_EVC^n + (n − 1) Q(λ) I(φ),   I(φ) = ∫_EVC^φ V^(n−1) dx_b

  with the Wiebe burned fraction ``x_b = 1 − exp(−a u^(m+1))``,
  ``u = (φ − φ_SOC)/Δφ``.  I(φ) depends on geometry and timing only: it is
  tabulated once on a fine grid (``pressure_grid_step``, 0.1°) with
  ``ΔI = ½(V_i^(n−1) + V_(i+1)^(n−1)) Δx_b`` (exact Δx_b), and interpolated
  linearly; V is evaluated exactly from the crank kinematics at every call.
  Before combustion I = 0, so compression satisfies ``p V^n = const`` to
  rounding.  Cost per call: O(1), no per-load tables, no cache.

Volumes: ``V = V_c + (π/4) D² y(θ)`` with ``y`` from ``ringpack.kinematics``;
the clearance volume follows from the effective compression ratio
``ε = V_EVC/V_c``: ``V_c = (π/4) D² y(EVC)/(ε − 1)``.

Load: p_scav(λ) (``operating_point.scavenge_pressure``) and the heat per cycle
``Q(λ) = Q_MCR λ^x`` (x = 2/3: fuel per cycle ∝ torque ∝ N² ∝ λ^(2/3) on the
propeller curve).  **Calibration**: Q_MCR is solved in closed form so that the
peak of the tabulated MCR cycle equals ``p_max_MCR``: at each grid node
p_i(Q) = a_i + b_i Q is linear in Q, so ``Q_MCR = min_i (p_max − a_i)/b_i``
over the nodes with b_i > 0.  The peak then rises monotonically with load.

Astern: the same cycle mirrored in crank angle, ``p_astern(θ) = p_ahead(−θ)``;
since y(θ) is even this is the same pressure history in time.

References
----------
J. B. Heywood, *Internal Combustion Engine Fundamentals*, McGraw-Hill (1988),
§9.2 (single-zone heat-release analysis) and §9.2.4 (Wiebe function);
I. I. Vibe, *Brennverlauf und Kreisprozeß von Verbrennungsmotoren*, VEB (1970).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ringpack.errors import InputError
from ringpack.kinematics import piston_position

from enginemodel.operating_point import scavenge_pressure
from enginemodel.parameters import EngineParams

__all__ = ["CylinderPressureModel"]

_TWO_PI = 2.0 * math.pi


def _burned_fraction(psi: np.ndarray, params: EngineParams) -> np.ndarray:
    """Wiebe burned fraction at cycle angles psi (EVC .. EVO + 2π). [-]"""
    u = (psi - (_TWO_PI + params.combustion_start)) / params.combustion_duration
    u = np.maximum(u, 0.0)
    return -np.expm1(-params.wiebe_a * u ** (params.wiebe_shape + 1.0))


@dataclass(frozen=True)
class CylinderPressureModel:
    """Cylinder pressure p_cyl(θ, λ) of one engine (see the module docstring).

    Build with :meth:`from_params`.  Attributes are read-only.

    Attributes
    ----------
    params : EngineParams
        The engine.
    piston_area : float
        (π/4) D². [m²]
    clearance_volume : float
        V_c at TDC. [m³]
    grid_step : float
        Step h of the heat-release table. [rad]
    heat_integral : numpy.ndarray
        I(ψ_i) at ψ_i = EVC + i h, i = 0..N (ψ_N = EVO + 2π). [m^(3(n−1))]
    Q_MCR : float
        Calibrated apparent heat release per cycle at MCR. [J]
    """

    params: EngineParams
    piston_area: float
    clearance_volume: float
    grid_step: float
    heat_integral: np.ndarray
    Q_MCR: float

    @classmethod
    def from_params(cls, params: EngineParams) -> "CylinderPressureModel":
        """Tabulate I(ψ) and calibrate Q_MCR to ``params.p_max_MCR``.

        Raises
        ------
        ringpack.errors.ModelFileError
            (from EngineParams) if the timing or the peak target is inconsistent.
        """
        n = params.polytropic_exponent
        area = 0.25 * math.pi * params.bore**2
        y_evc = float(piston_position(params.exhaust_valve_close, params.crank_radius, params.rod_length))
        v_clear = area * y_evc / (params.compression_ratio - 1.0)
        span = params.exhaust_valve_open + _TWO_PI - params.exhaust_valve_close
        n_steps = max(int(math.ceil(span / params.pressure_grid_step)), 2)
        psi = params.exhaust_valve_close + span * np.arange(n_steps + 1) / n_steps
        volume = v_clear + area * piston_position(psi, params.crank_radius, params.rod_length)
        x_b = _burned_fraction(psi, params)
        weight = volume ** (n - 1.0)
        integral = np.concatenate(([0.0], np.cumsum(0.5 * (weight[1:] + weight[:-1]) * np.diff(x_b))))
        integral.flags.writeable = False
        # closed-form calibration: p_i(Q) = a_i + b_i Q at every node
        p_scav = scavenge_pressure(1.0, params)
        a = p_scav * (volume[0] / volume) ** n
        b = (n - 1.0) * integral / volume**n
        burning = b > 0.0
        q_mcr = float(np.min((params.p_max_MCR - a[burning]) / b[burning]))
        return cls(params, area, v_clear, span / n_steps, integral, q_mcr)

    # -- pieces -------------------------------------------------------------
    def volume(self, theta: float) -> float:
        """Cylinder volume V = V_c + A y(θ). [m³]"""
        p = self.params
        return self.clearance_volume + self.piston_area * float(piston_position(theta, p.crank_radius, p.rod_length))

    def heat_release(self, load: float) -> float:
        """Apparent heat release per cycle Q(λ) = Q_MCR λ^x. [J]"""
        return self.Q_MCR * max(load, 0.0) ** self.params.heat_release_exponent

    def compression_pressure(self, load: float) -> float:
        """Motored pressure at TDC, p_scav ε^n (no combustion). [Pa]"""
        p = self.params
        return scavenge_pressure(load, p) * p.compression_ratio**p.polytropic_exponent

    def _closed(self, psi: float, p_scav: float, heat: float) -> float:
        """Closed-cycle pressure at cycle angle psi in [EVC, EVO + 2π]. [Pa]"""
        p = self.params
        n = p.polytropic_exponent
        x = (psi - p.exhaust_valve_close) / self.grid_step
        table = self.heat_integral
        i = min(max(int(x), 0), table.size - 2)
        w = x - i
        integral = float(table[i]) + w * float(table[i + 1] - table[i])
        v_evc = self.clearance_volume * p.compression_ratio
        return (p_scav * v_evc**n + (n - 1.0) * heat * integral) / self.volume(psi) ** n

    # -- the model ----------------------------------------------------------
    def p_cyl(self, theta: float, load: float) -> float:
        """Cylinder pressure, absolute.

        Parameters
        ----------
        theta : float
            Crank angle, continuous, 0 = TDC; astern engines mirror it. [rad]
        load : float
            Operating load λ >= 0 (1 = MCR). [-]

        Returns
        -------
        float
            p_cyl > 0 (below p_scav only late in a motored expansion). [Pa]

        Notes
        -----
        .. math:: p V^n = p_{scav} V_{EVC}^n + (n - 1)\\,Q(\\lambda)
                  \\int_{EVC}^{\\varphi} V^{n-1}\\,dx_b

        in the closed part of the cycle; p_scav with the ports or the valve
        open; the blow-down relaxation between EVO and the port opening.
        """
        if not (math.isfinite(load) and load >= 0.0):
            raise InputError(f"load must be finite and >= 0, got {load!r}")
        if not math.isfinite(theta):
            raise InputError(f"crank_angle must be finite, got {theta!r} rad")
        p = self.params
        phi = math.fmod(-theta if p.astern else theta, _TWO_PI)
        if phi < 0.0:
            phi += _TWO_PI
        p_scav = scavenge_pressure(load, p)
        if p.exhaust_valve_open <= phi < p.scavenge_ports_open:
            p_evo = self._closed(p.exhaust_valve_open + _TWO_PI, p_scav, self.heat_release(load))
            s = (phi - p.exhaust_valve_open) / (p.scavenge_ports_open - p.exhaust_valve_open)
            return p_scav + (p_evo - p_scav) * (1.0 - s) ** p.blowdown_exponent
        if p.scavenge_ports_open <= phi < p.exhaust_valve_close:
            return p_scav
        psi = phi if phi >= p.exhaust_valve_close else phi + _TWO_PI
        return self._closed(psi, p_scav, self.heat_release(load))

    def peak_pressure(self, load: float) -> tuple[float, float]:
        """Peak pressure of the cycle and its crank angle, from the table nodes.

        Returns
        -------
        p_max : float
            Largest closed-cycle pressure at the nodes. [Pa]
        theta_max : float
            Its crank angle after TDC (ahead). [rad]
        """
        p = self.params
        n = p.polytropic_exponent
        psi = p.exhaust_valve_close + self.grid_step * np.arange(self.heat_integral.size)
        volume = self.clearance_volume + self.piston_area * piston_position(psi, p.crank_radius, p.rod_length)
        v_evc = self.clearance_volume * p.compression_ratio
        pressure = (scavenge_pressure(load, p) * v_evc**n
                    + (n - 1.0) * self.heat_release(load) * self.heat_integral) / volume**n
        k = int(np.argmax(pressure))
        return float(pressure[k]), float(psi[k] - _TWO_PI)

    def indicated_work(self, load: float, n_points: int = 36000) -> float:
        """Indicated work per cycle ∮ p dV by the trapezoidal rule. [J]

        Parameters
        ----------
        load : float
            Operating load. [-]
        n_points : int
            Intervals over one revolution. [-]
        """
        sign = -1.0 if self.params.astern else 1.0
        theta = sign * _TWO_PI * np.arange(n_points + 1) / n_points
        pressure = np.array([self.p_cyl(float(t), load) for t in theta])
        volume = np.array([self.volume(float(t)) for t in theta])
        return float(np.sum(0.5 * (pressure[1:] + pressure[:-1]) * np.diff(volume)))
