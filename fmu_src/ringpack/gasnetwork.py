"""Gas flow through the ring pack: land volumes joined by the rings' end gaps (``[gas] model = "network"``).

Nodes, top first: the cylinder (pressure ``p_cyl``, given), the N - 1 land
volumes between consecutive rings (the unknowns), the scavenge space below
the last ring (``p_scav``, given). Ring k joins node k to node k + 1 through
its end gap, an orifice of area ``A_k = g_k c`` (closed end gap ``g_k`` times
the radial clearance ``c`` between the piston lands and the liner, the gap's
opening outside the groove) with discharge coefficient ``C_d``
(:func:`ringpack.orifice.orifice_flow`: isentropic, choked or subsonic). A
ring the gas pushes off the liner opens a second path in parallel, the
ring–liner gap, as a relief valve solved with the land pressures
(:func:`collapse_excess`, :func:`valve_opening`): the gas on its bare face
outweighs the land above it and its spring by ``E`` [Pa] (the ring's collapse
criterion, :func:`ringpack.ring.solve_ring_kernel`), and the gap opens as
``π D s_g s(E/δ)`` (``s_g`` its groove clearance, ``s`` a smooth step from 0 at
E = 0 to 1 at E = δ = :data:`COLLAPSE_BAND` × its spring pressure). Open, the gap
is some 300 times the end gap and empties the land below within microseconds,
so the ring floats at the pressures that just collapse it: the sliding-mode
limit of a ring that collapses, vents and re-seats, which an explicit switch
(the gap opened in the step after the ring collapsed) resolves only as a
chatter whose duration falls with the step. A ring collapsed for another
reason (the film lifts it to its groove clearance with the valve shut) stands
on that film, which seals it; a ring
whose film had no wetted length (the empty film of a starved ring: nothing
seals its face) opens its face as a viscous channel
(:mod:`ringpack.facechannel`: ``K (p_1² − p_2²)/(24 μ R T)``, the gap along
the face at the film it stood at).

Land j (between rings j and j + 1) holds ideal gas at the liner temperature
at its height (isothermal crevice gas: a clearance of 0.5 mm against a wall
takes the wall's temperature within the step), in the volume

    V_j = π D [c (z_{j+1} - z_j - l0_j) + s_{j+1} l0_{j+1}]

the crevice between the piston land and the liner plus the groove space behind
ring j + 1 (depth ``s`` = its ``groove_clearance``), which is part of the land
above the ring: the ring is taken on its groove's lower flank (no axial ring
motion, so no flank path). The gas that leaves the cylinder or the scavenge
space enters at the liner temperature of the ring it passes.

Integration: backward Euler in the land masses (stiff: the land time
constants V/(C_d A c*) fall to milliseconds, and the flow's derivative grows
without bound as the pressures equalise), Newton on the land pressures with a
tridiagonal Jacobian and a backtracking line search, the step halved (up to
:data:`MAX_HALVINGS` times) if Newton fails. The masses move only by the
flows through the rings, each booked once for both its nodes, so the gas
budget ``m_lands + m_blowby - m_in = m_initial`` closes to rounding whatever
Newton's tolerance.

Coupling: explicit but for the gas's own collapse (the valve above, implicit).
Within a step the network sees the rings' films as they were at the end of the
step before (an empty film's open face), and the rings see the land
pressures at the end of this step (backward Euler's): the ring's back
pressure is the land above it, its face the lands either side.

Not modelled: axial ring motion and flutter (the ring lifting off its lower
flank, the flank and groove-back paths), ring twist, gas through a face that
a film partly wets (a wetted band seals it), heat transfer within the step,
and the piston's land temperature (the liner's is used).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ConvergenceError, InputError
from .facechannel import channel_flow
from .kinematics import piston_position, piston_velocity
from .liner import liner_temperature
from .orifice import R_AIR, orifice_flow

__all__ = ["NetworkGeometry", "network_geometry", "state_size", "fresh_state", "check_state", "restarted", "started",
           "with_lands", "advance", "implicit_step", "land_pressures", "output_vector", "P_NORMAL",
           "T_NORMAL", "RHO_NORMAL", "MAX_NEWTON", "MAX_HALVINGS", "RTOL", "COLLAPSE_BAND", "collapse_excess",
           "valve_opening"]

#: Normal conditions of a blow-by meter's reading (DIN 1343): 101.325 kPa, 0 °C. [Pa], [K]
P_NORMAL, T_NORMAL = 101325.0, 273.15
#: Density of air at normal conditions. [kg/m³]
RHO_NORMAL = P_NORMAL / (R_AIR * T_NORMAL)
MAX_NEWTON = 40     #: Newton iterations of one implicit step before it is halved [-]
MAX_HALVINGS = 10   #: halvings of a step whose Newton fails, then ConvergenceError [-]
RTOL = 1e-12        #: mass residual of a land relative to its mass at the largest pressure [-]
#: Width of the collapse valve's opening, from shut at the collapse pressure to the full groove clearance,
#: relative to the ring's spring pressure [-] (the answers do not depend on it from 1e-3 to 3e-2: physics.md,
#: "The gas between the rings")
COLLAPSE_BAND = 1e-2

# state vector: scalars, then the land masses [kg] and the land pressures [Pa] (N - 1 each)
# (the counters M_IN, M_OUT carry their rounding in M_IN_C, M_OUT_C: Neumaier's compensated sum, so
# that the budget does not drift over a long run)
(READY, M_IN, M_OUT, M_REV, M_START, CYC_START, CYC_LAST, REV, FULL, W_IN, W_OUT, W_REV, ITER, M_IN_C,
 M_OUT_C) = range(15)
NS = 15


@dataclass(frozen=True)
class NetworkGeometry:
    """The pack's gas network, built once from a model (:func:`network_geometry`); SI.

    Parameters
    ----------
    volumes : tuple of float
        Land volumes V_j, N - 1. [m³]
    gap_areas : tuple of float
        End-gap flow areas A_k = g_k c, N. [m²]
    perimeter : float
        π D: the ring–liner path's area per unit film. [m]
    cd, gamma : float
        Discharge coefficient and ratio of specific heats. [-]
    land_heights, ring_heights : tuple of float
        Mid-heights of the lands and the rings below the piston-crown reference. [m]
    z0, stroke, crank_radius, rod_length : float
        Top ring offset, stroke, crank geometry (for the liner temperature at a height). [m]
    p_springs, xh0s : tuple of float
        Per ring, the spring pressure [Pa] and the position of the smallest film from the top edge
        relative to the width [-] (the collapse criterion, :func:`collapse_excess`).
    valve_areas : tuple of float
        Per ring, the ring–liner gap fully collapsed, π D times the groove clearance. [m²]
    open_end : bool
        The films' cavitation condition is open-end (a bare face at ``p_sat``), else the bare
        face behind the rupture point is at the trailing gas pressure.
    p_sat : float
        The open-end condition's saturation pressure. [Pa]
    """

    volumes: tuple
    gap_areas: tuple
    perimeter: float
    cd: float
    gamma: float
    land_heights: tuple
    ring_heights: tuple
    z0: float
    stroke: float
    crank_radius: float
    rod_length: float
    p_springs: tuple = ()
    xh0s: tuple = ()
    valve_areas: tuple = ()
    open_end: bool = False
    p_sat: float = 0.0


def network_geometry(model) -> NetworkGeometry:
    """:class:`NetworkGeometry` of a :class:`~ringpack.model.PackModel` (see the module docstring)."""
    rings, gas, g = model.rings, model.gas, model.geometry
    per = math.pi * g.bore
    volumes = tuple(per * (gas.land_clearance * (b.offset - a.offset - a.width) + b.groove_clearance * b.width)
                    for a, b in zip(rings[:-1], rings[1:]))
    return NetworkGeometry(volumes, tuple(r.end_gap * gas.land_clearance for r in rings), per,
                           gas.discharge_coefficient, gas.gamma,
                           tuple(0.5 * (a.offset + a.width + b.offset) for a, b in zip(rings[:-1], rings[1:])),
                           tuple(r.offset + 0.5 * r.width for r in rings), rings[0].offset, g.stroke,
                           g.crank_radius, g.rod_length, tuple(r.p_spring for r in rings),
                           tuple(r.profile.xh0 for r in rings), tuple(per * r.groove_clearance for r in rings),
                           model.numerics.cavitation == "open-end", model.numerics.p_sat)


def collapse_excess(geo: NetworkGeometry, k: int, downstroke: bool) -> tuple[float, float, float]:
    """Ring k's collapse criterion as ``E = c_a p_above + c_b p_below + c_0`` [Pa]: ``(c_a, c_b, c_0)``.

    ``E`` is the gas force on the ring's bare face per unit face length less its back
    pressure (the land above, in the groove behind it) and its spring: the leading side's gas
    up to the smallest film (``1 - xh0`` of the width on a downstroke, ``xh0`` on an upstroke),
    the bare face behind it at the trailing gas pressure (Reynolds; ``p_sat`` open-end); the
    ring collapses where ``E > 0``, the test of :func:`ringpack.ring.solve_ring_kernel`. With the
    Reynolds condition both strokes give ``E = (1 - xh0)(p_below - p_above) - p_spring``.
    """
    f = 1.0 - geo.xh0s[k] if downstroke else geo.xh0s[k]
    c_a, c_b, c_0 = -1.0, 0.0, -geo.p_springs[k]
    if downstroke:
        c_b += f
    else:
        c_a += f
    if geo.open_end:
        c_0 += geo.p_sat * (1.0 - f)
    elif downstroke:
        c_a += 1.0 - f
    else:
        c_b += 1.0 - f
    return c_a, c_b, c_0


def valve_opening(excess: float, band: float) -> tuple[float, float]:
    """The collapse valve's open fraction ``s`` [-] at the excess ``E`` [Pa] and ``ds/dE`` [1/Pa].

    ``s = 3u² - 2u³`` with ``u = E/band`` clipped to [0, 1]: shut at and below the collapse
    pressure, fully open ``band`` above it, continuous with its slope (Newton needs both).
    """
    if excess <= 0.0:
        return 0.0, 0.0
    if excess >= band:
        return 1.0, 0.0
    u = excess / band
    return u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u) / band


def state_size(n_rings: int) -> int:
    """Length of a network state vector for ``n_rings`` rings. [-]"""
    return NS + 2 * (n_rings - 1)


def fresh_state(n_rings: int, p_land: float = 0.0) -> np.ndarray:
    """A state before the first step, showing the land pressures ``p_land`` [Pa] (the lands are
    filled by :func:`started`)."""
    s = np.zeros(state_size(n_rings))
    s[NS + n_rings - 1:] = p_land
    return s


def check_state(state: np.ndarray) -> None:
    """Raise :class:`~ringpack.errors.InputError` unless ``state`` can be a network state: finite, the
    land masses and pressures >= 0, the flags 0 or 1 (a restored state is checked before it is used)."""
    n = (state.size - NS) // 2
    if not np.all(np.isfinite(state)):
        raise InputError("gas network state is not finite")
    if n and (state[NS:].min() < 0.0):
        raise InputError("gas network state: a land mass or pressure is negative")
    if state[READY] not in (0.0, 1.0) or state[FULL] not in (0.0, 1.0):
        raise InputError("gas network state: a flag is neither 0 nor 1")


def _count_from(s: np.ndarray, theta: float) -> None:
    """Revolutions counted from ``theta`` [rad]: a start at TDC counts its first revolution."""
    turn = theta / (2.0 * math.pi)
    s[REV] = math.floor(turn + 1e-9)
    s[FULL] = 1.0 if abs(turn - round(turn)) < 1e-9 else 0.0


def restarted(state: np.ndarray, theta: float) -> np.ndarray:
    """The same gas in the lands, the counters from zero and the revolutions from ``theta`` [rad]
    (a warm start's run; a copy)."""
    s = state.copy()
    s[[M_IN, M_OUT, M_REV, CYC_START, CYC_LAST, W_IN, W_OUT, W_REV, ITER, M_IN_C, M_OUT_C]] = 0.0
    s[M_START] = float(s[NS:NS + (s.size - NS) // 2].sum())
    _count_from(s, theta)
    return s


def _temperatures(geo: NetworkGeometry, theta: float, t_top: float, t_bottom: float, heights) -> list:
    """Liner temperature at ``heights`` below the crown at crank angle ``theta``: the rule the rings'
    viscosity and the evaporation use (:func:`ringpack.liner.liner_temperature`). [K]"""
    x = piston_position(theta, geo.crank_radius, geo.rod_length)
    return [liner_temperature(z + x, geo.z0, geo.stroke, t_top, t_bottom - t_top) for z in heights]


def land_pressures(state: np.ndarray) -> np.ndarray:
    """The land pressures of a state, N - 1 (a copy). [Pa]"""
    n = (state.size - NS) // 2
    return state[NS + n:].copy()


def with_lands(state: np.ndarray, p_land) -> np.ndarray:
    """A state whose land pressures are ``p_land`` (the pressure-drop model's or the inputs', no flow). [Pa]"""
    s = state.copy()
    n = (s.size - NS) // 2
    s[NS + n:] = p_land
    return s


def started(state: np.ndarray, geo: NetworkGeometry, p_land, theta: float, t_top: float,
            t_bottom: float) -> np.ndarray:
    """A state whose lands hold ideal gas at ``p_land`` [Pa] and the liner temperature [K] at
    ``theta`` [rad], the revolution counted from there: the network's start (a copy)."""
    s = state.copy()
    n = len(geo.volumes)
    temps = _temperatures(geo, theta, t_top, t_bottom, geo.land_heights)
    masses = [p * v / (R_AIR * t) for p, v, t in zip(p_land, geo.volumes, temps)]
    s[NS:NS + n] = masses
    s[NS + n:] = p_land
    s[READY] = 1.0
    s[M_START] = math.fsum(masses)
    _count_from(s, theta)
    return s


def _flows(p, temps, areas, cd, gamma, conductances, valves=None):
    """Flow through each ring, node k to k + 1 (orifice, open face, collapse valve), and its derivatives in
    p_k, p_k+1. ``valves``: per ring ``(area, c_a, c_b, c_0, band)`` (:func:`collapse_excess`) or None."""
    n = len(areas)
    w, a, b = [0.0] * n, [0.0] * n, [0.0] * n
    for k in range(n):
        w[k], a[k], b[k] = orifice_flow(p[k], p[k + 1], temps[k], temps[k + 1], areas[k], cd, gamma)
        if conductances[k] > 0.0:
            wc, ac, bc = channel_flow(p[k], p[k + 1], temps[k], temps[k + 1], conductances[k])
            w[k], a[k], b[k] = w[k] + wc, a[k] + ac, b[k] + bc
        if valves is not None and valves[k] is not None:
            area, c_a, c_b, c_0, band = valves[k]
            s, ds = valve_opening(_excess(valves[k], p[k], p[k + 1]), band)
            if s > 0.0:
                wv, av, bv = orifice_flow(p[k], p[k + 1], temps[k], temps[k + 1], area, cd, gamma)
                w[k] += s * wv
                a[k] += s * av + wv * ds * c_a
                b[k] += s * bv + wv * ds * c_b
    return w, a, b


def _newton(masses, caps, areas, temps, p_top, p_bottom, dt, cd, gamma, conductances, valves=None):
    """Backward Euler over ``dt``: (flows through the rings at the new state, iterations), or None."""
    n = len(masses)
    x = [m / c for m, c in zip(masses, caps)]
    scale = [c * max(p_top, p_bottom, max(x, default=0.0), 1.0) for c in caps]

    def residual(x):
        w, a, b = _flows([p_top, *x, p_bottom], temps, areas, cd, gamma, conductances, valves)
        f = [caps[j] * x[j] - masses[j] - dt * (w[j] - w[j + 1]) for j in range(n)]
        return w, a, b, f, max((abs(fj) / sj for fj, sj in zip(f, scale)), default=0.0)

    w, a, b, f, norm = residual(x)
    for it in range(MAX_NEWTON + 1):
        if norm <= RTOL:
            return w, it
        if it == MAX_NEWTON:
            return None
        # tridiagonal Jacobian dF_j/dx: sub -dt a_j, diagonal c_j - dt (b_j - a_{j+1}), super dt b_{j+1}
        diag = [caps[j] - dt * (b[j] - a[j + 1]) for j in range(n)]
        sub = [-dt * a[j] for j in range(n)]
        sup = [dt * b[j + 1] for j in range(n)]
        rhs = list(f)
        for j in range(1, n):   # Thomas algorithm
            m = sub[j] / diag[j - 1]
            diag[j] -= m * sup[j - 1]
            rhs[j] -= m * rhs[j - 1]
        dx = [0.0] * n
        for j in range(n - 1, -1, -1):
            dx[j] = (rhs[j] - (sup[j] * dx[j + 1] if j + 1 < n else 0.0)) / diag[j]
        lam = 1.0
        while True:   # backtracking, pressures kept positive
            trial = [max(xj - lam * dj, 0.1 * xj) for xj, dj in zip(x, dx)]
            out = residual(trial)
            if out[4] < norm or lam < 1e-3:
                break
            lam *= 0.5
        x = trial
        w, a, b, f, norm = out
    return None


def implicit_step(masses, caps, areas, temps, p_top, p_bottom, dt, cd, gamma, halvings=0, conductances=None,
                  valves=None, gap_area=0.0):
    """Land masses after ``dt`` [s] and the masses through the rings: (masses, in, out, flows, iterations, back
    through the top gap).

    Parameters
    ----------
    masses : sequence of float
        Land masses at the start. [kg]
    caps : sequence of float
        V_j/(R T_j): mass per pressure of each land. [kg/Pa]
    areas : sequence of float
        Flow area of each ring (end gap plus ring–liner path). [m²]
    temps : sequence of float
        Node temperatures, N + 1 (the cylinder side, the lands, the scavenge side). [K]
    p_top, p_bottom : float
        Cylinder and scavenge pressures, held over the step. [Pa]
    conductances : sequence of float, optional
        Per ring, the open face's K (:func:`ringpack.facechannel.face_conductance`; 0 or None:
        sealed). [m³]
    valves : sequence, optional
        Per ring, its collapse valve ``(area [m²], c_a, c_b, c_0 [Pa], band [Pa])``
        (:func:`collapse_excess`) or None; None: no valves.
    gap_area : float
        Ring 1's end-gap area [m²]: the mass that flows back through it alone is counted.

    Returns
    -------
    masses [kg], mass in through ring 1 [kg], mass out through ring N [kg], the flows through the
    rings at the end [kg/s], the Newton iterations (summed over halves) and the mass that flowed from
    land 1 back to the cylinder through ring 1's end gap [kg] (its flow at the end of each (half) step,
    as backward Euler books every flow).

    Raises
    ------
    ConvergenceError
        Newton failed on a step halved :data:`MAX_HALVINGS` times.
    """
    n = len(masses)
    if conductances is None:
        conductances = [0.0] * len(areas)
    result = _newton(masses, caps, areas, temps, p_top, p_bottom, dt, cd, gamma, conductances, valves)
    if result is not None:
        w, it = result
        new = [masses[j] + dt * (w[j] - w[j + 1]) for j in range(n)]
        p1 = new[0] / caps[0] if n else p_bottom
        w_gap = orifice_flow(p_top, p1, temps[0], temps[1], gap_area, cd, gamma)[0]
        return new, dt * w[0], dt * w[-1], w, it, dt * max(-w_gap, 0.0)
    if halvings >= MAX_HALVINGS:
        raise ConvergenceError(f"gas network: Newton did not converge on a step of {dt:.3e} s "
                               f"(p_cyl {p_top:.6g} Pa, p_scav {p_bottom:.6g} Pa)", iterations=MAX_NEWTON)
    m1, in1, out1, _, it1, rev1 = implicit_step(masses, caps, areas, temps, p_top, p_bottom, 0.5 * dt, cd, gamma,
                                                halvings + 1, conductances, valves, gap_area)
    m2, in2, out2, w, it2, rev2 = implicit_step(m1, caps, areas, temps, p_top, p_bottom, 0.5 * dt, cd, gamma,
                                                halvings + 1, conductances, valves, gap_area)
    return m2, in1 + in2, out1 + out2, w, it1 + it2, rev1 + rev2


def advance(state: np.ndarray, geo: NetworkGeometry, p_cyl: float, p_scav: float, t_top: float, t_bottom: float,
            theta0: float, omega: float, dt: float, face_gaps, face_conductances=None) -> np.ndarray:
    """The network after one step [θ0, θ0 + ω dt] (a new state; ``state`` is not changed).

    Parameters
    ----------
    state : ndarray
        Network state (:func:`started` before the first step).
    p_cyl, p_scav : float
        Pressures above ring 1 and below ring N, held over the step. [Pa]
    t_top, t_bottom : float
        Liner temperatures at the top and bottom of the stroke. [K]
    theta0, omega, dt : float
        Start angle [rad], crank speed [rad/s], duration [s]; temperatures at the midpoint.
    face_gaps : sequence of float
        Per ring, a ring–liner gap open to the gas besides the end gap and the collapse valve,
        held over the step (0: the film seals; the pack passes 0 for every ring: a ring the gas
        collapses is its valve's, one its film lifts stands on that film). [m]
    face_conductances : sequence of float, optional
        Per ring, the conductance of a face no film seals (:mod:`ringpack.facechannel`; 0 or None:
        sealed). [m³]
    """
    s = state.copy()
    n = len(geo.volumes)
    theta_mid = theta0 + 0.5 * omega * dt
    t_land = _temperatures(geo, theta_mid, t_top, t_bottom, geo.land_heights)
    t_ring = _temperatures(geo, theta_mid, t_top, t_bottom, (geo.ring_heights[0], geo.ring_heights[-1]))
    temps = [t_ring[0], *t_land, t_ring[1]]
    caps = [v / (R_AIR * t) for v, t in zip(geo.volumes, t_land)]
    valves = _valves(geo, theta_mid, omega)
    areas = [a + geo.perimeter * h for a, h in zip(geo.gap_areas, face_gaps)]
    conductances = [0.0] * len(areas) if face_conductances is None else list(face_conductances)
    masses, m_in, m_out, w, it, m_rev = implicit_step(s[NS:NS + n].tolist(), caps, areas, temps, p_cyl, p_scav,
                                                      dt, geo.cd, geo.gamma, conductances=conductances,
                                                      valves=valves, gap_area=geo.gap_areas[0])
    p1 = masses[0] / caps[0] if n else p_scav
    w_gap = orifice_flow(p_cyl, p1, temps[0], temps[1], geo.gap_areas[0], geo.cd, geo.gamma)[0]
    s[NS:NS + n] = masses
    s[NS + n:] = [m / c for m, c in zip(masses, caps)]
    out_before = s[M_OUT] + s[M_OUT_C]
    _add(s, M_IN, M_IN_C, m_in)
    _add(s, M_OUT, M_OUT_C, m_out)
    s[M_REV] += m_rev
    s[W_IN], s[W_OUT], s[W_REV] = w[0], w[-1], max(-w_gap, 0.0)
    s[ITER] = it
    theta1 = theta0 + omega * dt
    rev = math.floor(theta1 / (2.0 * math.pi) + 1e-9)
    if rev != s[REV] and omega != 0.0:   # a revolution boundary in the step: split its blow-by there
        boundary = 2.0 * math.pi * (max(rev, s[REV]))
        frac = min(max((boundary - theta0) / (omega * dt), 0.0), 1.0)
        at = out_before + frac * m_out
        if s[FULL] > 0.5:
            s[CYC_LAST] = at - s[CYC_START]
        s[CYC_START], s[FULL], s[REV] = at, 1.0, rev
    return s


def _valves(geo: NetworkGeometry, theta: float, omega: float):
    """Per ring ``(area, c_a, c_b, c_0, band)`` of its collapse valve at crank angle ``theta`` [rad] (the
    stroke's direction there), or None when the geometry has no valves."""
    if not geo.valve_areas:
        return None
    down = piston_velocity(theta, omega, geo.crank_radius, geo.rod_length) > 0.0
    return [(area, *collapse_excess(geo, k, down), COLLAPSE_BAND * max(geo.p_springs[k], 1e3))
            for k, area in enumerate(geo.valve_areas)]


def _excess(valve, p_above: float, p_below: float) -> float:
    """The collapse excess E [Pa] of a valve tuple of :func:`_valves` at the two pressures."""
    return valve[1] * p_above + valve[2] * p_below + valve[3]


def _add(s: np.ndarray, total: int, carry: int, value: float) -> None:
    """``s[total] += value`` with its rounding error collected in ``s[carry]`` (Neumaier 1974)."""
    t = s[total] + value
    if abs(s[total]) >= abs(value):
        s[carry] += (s[total] - t) + value
    else:
        s[carry] += (value - t) + s[total]
    s[total] = t


def output_vector(state: np.ndarray, out: np.ndarray) -> np.ndarray:
    """The GAS_OUTPUTS of :mod:`ringpack.outputs` of a state, in that order, into ``out``."""
    n = (state.size - NS) // 2
    m_lands = math.fsum(state[NS:NS + n])
    m_in, m_out = state[M_IN] + state[M_IN_C], state[M_OUT] + state[M_OUT_C]
    entered = max(abs(m_in), abs(m_out), state[M_START], 1e-300)
    out[0] = state[W_OUT]
    out[1] = state[W_OUT] / RHO_NORMAL * 6e4
    out[2] = state[W_REV]
    out[3] = m_out
    out[4] = state[M_REV]
    out[5] = state[CYC_LAST]
    out[6] = m_lands
    error = math.fsum((m_lands, state[M_OUT], state[M_OUT_C], -state[M_IN], -state[M_IN_C], -state[M_START]))
    out[7] = error / entered if state[READY] > 0.5 else 0.0
    out[8:8 + n] = state[NS + n:]
    return out
