"""Alpha-type electronic cylinder lubricator of one cylinder: volume-exact pulses.

Definitions (all hold exactly, up to rounding)
----------------------------------------------
- Energy: ``E = ∫ P_shaft dt``; the power input holds over each step, so a
  step adds ``P dt``.
- Volume owed: ``V_owed = Σ f · P dt / 3.6e6 [g] / 1000 / ρ``, f the feed rate
  [g/kWh] in force (:func:`feed_rate`).
- Injection start: the crank angle crosses the timing angle θ_inj + 2πk in the
  direction of rotation (progress ζ = ±θ, − astern: the timing is mirrored,
  −θ_inj, so it falls on the upstroke again).  Every crossing counts a cycle;
  the n-th since the last injection (n = :func:`cycles_per_injection` at the
  current load) starts one.  Its volume is everything owed since the previous
  injection start, evaluated at the crossing instant (ζ is linear in time
  within a step, as is the energy).
- Pulse: constant flow in crank angle over the duration Δθ, i.e. flow
  ``V_pulse ω/Δθ`` in time at the speed of the step (from its dθ/dt).  A step
  receives ``V_pulse [F(ζ_end) − F(ζ_start)]``, ``F = clip((ζ − ζ_pulse)/Δθ, 0, 1)``;
  the exact fractional part when a pulse starts or ends inside a step; the last
  part closes the pulse exactly.
- Output ``q_inj`` = volume delivered during the step / dt, so
  ``Σ q_inj dt = V_injected`` and ``V_injected + V_pending = V_owed``.

Step contract: ``step(crank_angle, shaft_power, load, dt)`` processes the crank
motion from the previous call's angle to this one over [t, t + dt]; the start
angle is given by ``reset(crank_angle)`` (else the first call only records its
angle).  In the twin's Gauss-Seidel order the input is the Engine's angle at
the end of its step; in Jacobi order the angle one step earlier: either way
every crank motion is processed once, in order, so no volume is lost.  Stopped engine
(no motion): no crossing, no injection; the owed volume keeps accumulating if
power is reported and nothing is lost.  An angle more than 1e-3 rad behind the
progress already made is an ``InputError``; smaller jitter is ignored.
"""
from __future__ import annotations

import math
from dataclasses import astuple, dataclass, fields
from typing import Any, Mapping

from ringpack.errors import InputError, check_finite

from enginemodel.lubricator_parameters import LubricatorParams
from enginemodel._state import check_state, state_count, state_number
from enginemodel.speed import check_load

__all__ = ["LubricatorOutputs", "LubricatorSimulator", "feed_rate", "cycles_per_injection"]

_TWO_PI = 2.0 * math.pi
#: Backward crank-angle jitter tolerated (as in the ring pack). [rad]
BACKWARD_TOLERANCE = 1e-3
_J_PER_KWH = 3.6e6


def feed_rate(params: LubricatorParams) -> float:
    """Feed rate in force.

    Parameters
    ----------
    params : LubricatorParams
        Mode, fixed rate [g/kWh], ACC factor [g/kWh/%], sulphur [%], floor [g/kWh].

    Returns
    -------
    float
        f [g/kWh].

    Notes
    -----
    fixed: ``f = f_fixed``; sulphur (ACC): ``f = max(ACC · S, f_min)``.

    The sulphur mode is the ACC principle of MAN B&W Alpha lubricators (feed
    rate proportional to the fuel sulphur, per kWh, with a minimum); the
    default factor and floor (0.26 g/kWh·%S, 0.6 g/kWh) are those of the
    project brief (issue 4), typical of MAN guidance for high-BN oils.
    """
    if params.feed_rate_mode == "sulphur":
        return max(params.acc_factor * params.sulphur, params.feed_rate_min)
    return params.feed_rate_fixed


def cycles_per_injection(load: float, params: LubricatorParams) -> int:
    """Cycles between injections at this load: first table row with load <= limit. [-]"""
    value = check_load(load)
    for limit, cycles in zip(params.cpi_load_max, params.cpi_cycles):
        if value <= limit:
            return cycles
    return params.cpi_cycles[-1]


@dataclass(frozen=True)
class LubricatorOutputs:
    """Lubricator outputs at the end of a step.

    Attributes
    ----------
    q_inj : float
        Mean injected flow during the step (volume / dt). [m3/s]
    V_injected : float
        Cumulative injected volume. [m3]
    injections : float
        Injections started so far (integer-valued). [-]
    feed_rate : float
        Feed rate in force. [g/kWh]
    cycles_per_injection : float
        n at the current load (integer-valued). [-]
    V_pending : float
        Owed but not yet injected volume. [m3]
    E_shaft : float
        Cumulative shaft energy of the cylinder. [J]
    """

    q_inj: float
    V_injected: float
    injections: float
    feed_rate: float
    cycles_per_injection: float
    V_pending: float
    E_shaft: float

    def as_dict(self) -> dict[str, float]:
        """``{output name: value}`` in the order of ``LUBRICATOR_OUTPUTS``."""
        return {f.name: v for f, v in zip(fields(self), astuple(self))}


class LubricatorSimulator:
    """Cylinder lubricator stepped by the caller (see the module docstring).

    Parameters
    ----------
    params : LubricatorParams, optional
        Default: the 4T50ME-X lubricator.
    """

    def __init__(self, params: LubricatorParams | None = None):
        self.params = params if params is not None else LubricatorParams()
        self.reset()

    def reset(self, crank_angle: float | None = None) -> None:
        """Forget all accumulated energy and volumes.

        Parameters
        ----------
        crank_angle : float, optional
            Crank angle at the start (e.g. the engine's initial output), so the
            first step already processes motion; None: the first step only
            records its angle. [rad]
        """
        self._zeta: float | None = None  # progress ±θ reached so far [rad]
        if crank_angle is not None:
            self._zeta = self.params.direction * check_finite("crank_angle", crank_angle, "rad")
        self._energy = 0.0
        self._owed = 0.0
        self._scheduled = 0.0  # owed volume at the last injection start [m3]
        self._injected = 0.0
        self._injections = 0
        self._counter = 0  # crossings since the last injection
        self._pulse: list[float] | None = None  # [zeta start, volume, delivered]
        self._load = 0.0

    def _advance_pulse(self, zeta: float) -> float:
        """Deliver the active pulse up to progress ``zeta``; return the volume. [m3]"""
        if self._pulse is None:
            return 0.0
        start, volume, done = self._pulse
        frac = (zeta - start) / self.params.injection_duration
        if frac >= 1.0:
            self._pulse = None
            return volume - done
        target = volume * max(frac, 0.0)
        self._pulse[2] = target
        return target - done

    def step(self, crank_angle: float, shaft_power: float, load: float, dt: float) -> LubricatorOutputs:
        """Process [t, t + dt]: crank motion to ``crank_angle``, power and load held.

        Parameters
        ----------
        crank_angle : float
            Continuous crank angle reached at the end of the step. [rad]
        shaft_power : float
            Shaft power of the cylinder, >= 0, held over the step. [W]
        load : float
            Engine load in [0, 1.1] (selects cycles per injection). [-]
        dt : float
            Step size, >= 0. [s]

        Raises
        ------
        ringpack.errors.InputError
            Non-finite inputs, negative power or dt, load outside [0, 1.1], the
            crank angle moving backwards (> 1e-3 rad) or moving with dt = 0.
        """
        p = self.params
        theta = check_finite("crank_angle", crank_angle, "rad")
        power = check_finite("shaft_power", shaft_power, "W")
        if power < 0.0:
            raise InputError(f"shaft_power must be >= 0 W, got {power!r} W")
        self._load = check_load(load)
        step = check_finite("dt", dt, "s")
        if step < 0.0:
            raise InputError(f"dt must be >= 0 s, got {step!r} s")
        z1 = p.direction * theta
        z0 = z1 if self._zeta is None else self._zeta
        if z1 < z0 - BACKWARD_TOLERANCE:
            sense = "astern (decreasing)" if p.astern else "ahead (increasing)"
            raise InputError(f"crank_angle moved backwards against the direction of rotation, {sense}: "
                             f"{theta!r} rad after {p.direction * z0!r} rad")
        z1 = max(z1, z0)
        if step == 0.0 and z1 > z0:
            raise InputError(f"crank_angle changed by {p.direction * (z1 - z0)!r} rad with dt = 0")
        owed_start = self._owed
        d_owed = feed_rate(p) * power * step / _J_PER_KWH / 1000.0 / p.oil_density
        delivered = self._advance_pulse(z1)
        k = math.floor((z0 - p.injection_timing) / _TWO_PI) + 1
        while (crossing := p.injection_timing + _TWO_PI * k) <= z1:
            k += 1
            if crossing <= z0:
                continue
            self._counter += 1
            if self._counter < cycles_per_injection(self._load, p):
                continue
            owed = owed_start + d_owed * (crossing - z0) / (z1 - z0)
            delivered += self._advance_pulse(math.inf)  # closes a pulse still open (duration < 2π)
            self._pulse = [crossing, owed - self._scheduled, 0.0]
            self._scheduled = owed
            self._counter = 0
            self._injections += 1
            delivered += self._advance_pulse(z1)
        self._zeta = z1
        self._owed = owed_start + d_owed
        self._energy += power * step
        self._injected += delivered
        return self._outputs(delivered / step if step > 0.0 else 0.0)

    def _outputs(self, q_inj: float) -> LubricatorOutputs:
        return LubricatorOutputs(
            q_inj=q_inj,
            V_injected=self._injected,
            injections=float(self._injections),
            feed_rate=feed_rate(self.params),
            cycles_per_injection=float(cycles_per_injection(self._load, self.params)),
            V_pending=self._owed - self._injected,
            E_shaft=self._energy,
        )

    def outputs(self) -> LubricatorOutputs:
        """Outputs of the current state with q_inj = 0 (e.g. at initialisation)."""
        return self._outputs(0.0)

    @property
    def V_owed(self) -> float:
        """Volume owed so far, Σ f P dt / 3.6e9 / ρ. [m3]"""
        return self._owed

    def get_state(self) -> dict[str, Any]:
        """Copy of the state as a JSON-serialisable dict."""
        return {"model": "LubricatorSimulator", "version": 1, "zeta": self._zeta, "energy": self._energy,
                "owed": self._owed, "scheduled": self._scheduled, "injected": self._injected,
                "injections": self._injections, "counter": self._counter,
                "pulse": None if self._pulse is None else list(self._pulse), "load": self._load}

    def set_state(self, state: Mapping[str, Any]) -> None:
        """Restore a state from :meth:`get_state`; nothing changes if it is refused.

        Raises
        ------
        ringpack.errors.InputError
            Not a lubricator state, a key missing, or a value of the wrong kind,
            not finite or out of range (volumes and energy >= 0, the open pulse
            ``[zeta start, volume, delivered]`` with 0 <= delivered <= volume).
        """
        check_state(state, "LubricatorSimulator", 1)
        zeta = None if state.get("zeta", 0.0) is None else state_number(state, "zeta", "rad")
        energy = state_number(state, "energy", "J", 0.0)
        owed, scheduled, injected = (state_number(state, k, "m3", 0.0) for k in ("owed", "scheduled", "injected"))
        injections, counter = state_count(state, "injections"), state_count(state, "counter")
        if "pulse" not in state:
            raise InputError("state lacks 'pulse'")
        pulse = state["pulse"]
        if pulse is not None:
            if not isinstance(pulse, list) or len(pulse) != 3:
                raise InputError(f"state pulse must be null or [zeta start, volume, delivered], got "
                                 f"{str(pulse)[:80]}")
            named = dict(zip(("pulse start", "pulse volume", "pulse delivered"), pulse))
            pulse = [state_number(named, "pulse start", "rad"), state_number(named, "pulse volume", "m3", 0.0),
                     state_number(named, "pulse delivered", "m3", 0.0)]
            if pulse[2] > pulse[1]:
                raise InputError(f"state pulse delivered {pulse[2]!r} m3, more than its volume {pulse[1]!r} m3")
        load = check_load(state_number(state, "load", "-"))
        (self._zeta, self._energy, self._owed, self._scheduled, self._injected, self._injections,
         self._counter, self._pulse, self._load) = (zeta, energy, owed, scheduled, injected, injections,
                                                    counter, pulse, load)
