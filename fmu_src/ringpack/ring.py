"""One ring, one time step: flooded / accumulating / starved film and its friction.

Mass conservation in front of the ring (physics.md §6, thesis §1.5, Fig. 1.11),
per unit circumference and per step ``dt``:

* ``V_avail = V_acc + V_arr``: the oil already accumulated in front plus the
  liner oil swept by the leading edge during the step (taken off the liner by
  the caller, :func:`ringpack.liner.take`);
* solve the force balance with the inlet at the leading edge (flooded). If the
  flooded film takes ``q* dt <= V_avail`` the ring is flooded and
  ``V_acc ← V_avail - q* dt`` (accumulating when more arrives than passes,
  consuming the accumulation otherwise);
* else the ring is starved: ``V_acc ← 0`` and the force balance is solved
  again with the inlet moved inward so that the film takes exactly
  ``q_target = V_avail/dt`` (:func:`ringpack.forcebalance.starved_newton`, with
  :func:`~ringpack.forcebalance.starved_equilibrium` as fallback); the
  shorter wetted length lowers the load capacity and h0 falls.

The film leaves ``max(q_out, 0) dt`` behind the trailing edge (the caller puts
it on the liner); the film under the ring changes by ``(q_in - q_out) dt``,
and outside ``thesis_mode`` it never holds more than its film's content, nor
less than nothing (:mod:`ringpack.content`, :func:`ringpack.packstep.ring_loop`).
An outlet flux below zero (adverse pressure gradient so strong that the film
would draw oil from behind the trailing edge, where the liner moves away from
the ring) is not drawn from the liner: the film under the ring supplies it.
A starved ring is booked what its inlet took, ``min(q_in dt, V_avail)``, the
rest staying in front of it; it counts as starved only where its balanced
innermost inlet takes at least what arrives.

Heavy contact: with a Greenwood–Tripp model the nominal separation h0 may go
below zero (mean planes interfering) down to -3σ (:func:`film_bounds`), where
the asperity pressure grows without bound, so the force balance closes also
right after firing TDC; ``h_gap`` (the expected gap) stays > 0.

Collapse: when the gas on the running face outweighs the back pressure and the
spring (a reversed gas gradient), the ring lifts off the liner to its groove
clearance and the oil passes under it; it returns when the load does.

Flooded supply (``[liner] supply = "flooded"``): the inlet stays at the leading
edge; the pack makes up from the supply what the liner lacks and returns what
the ring does not pass.
"""
from __future__ import annotations

from collections import namedtuple

import numpy as np

from ._jit import njit
from .cavitation import CAVITATION_CODES, REGIME_EMPTY, dry_trailing_pressure
from .film import (MODE_EMPTY, MODE_FLOODED, MODE_INLET, R_A, R_B, R_PMAX, R_QA, R_QB, R_REGIME, R_WASP, evaluate,
                   R_WOIL, make_par, work_arrays)
from .forcebalance import (COLLAPSED, CONVERGED, MAX_ITER, NO_BRACKET, PINNED_INNER, continued_equilibrium,
                           empty_film_equilibrium, starved_equilibrium, starved_newton)
from .flowfactors import expected_gap, expected_gaps
from .friction import ring_friction
from .reynolds import (ETA, FLOWF, H_CEIL, H_CONT, H_FLOOR, H_LIN, P_CAV, P_LEAD, P_TRAIL, REV, SIGMA, SV0, SV1,
                       USPEED, film_shape)


#: What the pack gives one ring for one step (per unit circumference, SI): ``sliding_speed`` U = -v where the
#: film is solved (the step's midpoint; its end for the film that carries its content by BDF2) [m/s];
#: ``direction`` +1 if oil enters at the top edge, -1 at the bottom edge (used when U = 0) [-]; ``eta`` [Pa s];
#: ``p_above``, ``p_below`` the gas pressures, the groove behind the ring seeing ``p_above`` [Pa]; ``v_avail``
#: the oil in front of the ring for the step (accumulated + swept) [m³/m]; ``dt`` [s]; ``flooded_supply`` the
#: inlet stays at the leading edge whatever arrives (``[liner] supply = "flooded"``).
RingLoad = namedtuple("RingLoad", "sliding_speed direction eta p_above p_below v_avail dt flooded_supply")

#: Where the ring's film comes from: ``h_prev`` the film of the previous step (the Newton's default start)
#: [m]; the squeeze rate of the step as ``dh0/dt = sv0 + sv1 h0`` (the time discretisation,
#: :func:`ringpack.packstep.squeeze_coefficients`) ``sv0`` [m/s], ``sv1`` [1/s]; ``a_guess`` the last starved
#: inlet as a fraction of the distance to the minimum film (0: none, 1: at the minimum film) [-];
#: ``h_flooded``, ``h_starved`` the starts of the flooded and the starved Newton (0: ``h_prev``) [m].
FilmStart = namedtuple("FilmStart", "h_prev sv0 sv1 a_guess h_flooded h_starved")

#: The ring itself: ``p_spring`` its own pressure on the liner [Pa], ``l0`` its width [m], ``xh0`` the
#: position of its minimum film as a fraction of the width [-].
RingShape = namedtuple("RingShape", "p_spring l0 xh0")

#: The force balance's numerics: it stops when the load residual is at most ``rtol`` [-] of the applied load,
#: after at most ``max_iter`` film evaluations (:func:`ringpack.forcebalance.equilibrium`).
Tolerances = namedtuple("Tolerances", "rtol max_iter")

#: One ring's kernel arrays (:class:`RingKernel`): ``par`` (the film bounds in it, :func:`film_bounds`), the
#: tabulated face ``tx``/``tf``, the face grid ``face``, ``cum``, and the solver's work array ``work``
#: (:func:`ringpack.film.evaluate`'s results ``res``; the mass-conserving film's rows ``ws``,
#: :func:`ringpack.masscons.work_array`).
KernelArrays = namedtuple("KernelArrays", "par tx tf face cum work")

#: One ring's solution of a step in the flow frame (s from the leading edge), per unit circumference:
#: ``h0`` [m]; the wetted interval ``a``, ``b`` [m] and the fluxes there ``q_a``, ``q_b`` [m²/s]; ``p_max``
#: [Pa]; the loads the film and the asperities carry ``w_oil``, ``w_asp`` [N/m]; the friction in +s
#: ``f_oil``, ``f_asp`` [N/m]; ``starved``, ``collapsed``; the flooded solution's film ``h_flooded`` (0: none)
#: [m] and the starved inlet ``a_frac`` as a fraction of the distance to the minimum film [-].
Solution = namedtuple("Solution", "h0 a b q_a q_b p_max w_oil w_asp f_oil f_asp starved collapsed h_flooded a_frac")


def film_bounds(sigma: float, contact: bool, clearance: float) -> tuple[float, float, float]:
    """(floor, ceiling, h_lin) of the force balance's film h0. [m]

    With asperity contact (σ > 0 and a Greenwood–Tripp model) the nominal
    separation may go down to ``-3 σ`` (H = -3, the range of the contact
    tables; mean planes interfering, physics.md §7), and the Newton
    coordinate is ``ln h0`` above ``h_lin = 0.5 σ`` and linear below
    (:func:`ringpack.forcebalance.film_coordinate`). Without contact nothing
    carries a ring at h0 ≤ 0: the floor is ``max(1e-4 σ, 1e-10 m)`` and the
    coordinate ``ln h0``. The ceiling is the groove clearance: a ring whose
    face carries more than the back pressure and spring at that film has
    collapsed (lifted off the liner to the groove root, physics.md §5).
    """
    if contact and sigma > 0.0:
        return -3.0 * sigma, clearance, H_CONT * sigma
    return max(1e-4 * sigma, 1e-10), clearance, 0.0


class RingKernel:
    """Parameter vector and scratch arrays of one ring (allocated once, reused every step).

    Not state: everything that persists between steps lives in the simulator's
    state arrays; this object only avoids re-allocating work arrays.
    """

    def __init__(self, ring, model):
        numerics, surface, contact = model.numerics, model.surface, model.contact
        profile = ring.profile
        self.width = profile.width
        self.xh0 = profile.xh0
        e_comp = contact.E_composite if contact.eta_beta_sigma > 0 else 0.0
        self.par, self.tx, self.tf = make_par(
            profile, 1.0, 1.0, 0.0, 0.0, 0.0, numerics.p_sat,
            CAVITATION_CODES[numerics.cavitation], numerics.nx, sigma=surface.sigma,
            variance_ratio=surface.variance_ratio, flow_factors=surface.flow_factors,
            e_composite=e_comp, eta_beta_sigma=contact.eta_beta_sigma, sigma_over_beta=contact.sigma_over_beta,
            mu_s=contact.mu_s, tau0=contact.tau0)
        self.par[H_FLOOR], self.par[H_CEIL], self.par[H_LIN] = film_bounds(surface.sigma, e_comp > 0.0,
                                                                           ring.groove_clearance)
        self.face, self.cum, self.res = work_arrays(numerics.nx, self.par, self.tx, self.tf)
        self.out = np.empty(N_OUT)

    def arrays(self, work=None) -> KernelArrays:
        """The arrays the compiled kernels take (``work``: the mass-conserving film's, else ``res``)."""
        return KernelArrays(self.par, self.tx, self.tf, self.face, self.cum, self.res if work is None else work)

    def shape(self, p_spring: float) -> RingShape:
        """The ring as the kernels take it, with its spring pressure ``p_spring`` [Pa]."""
        return RingShape(p_spring, self.width, self.xh0)


(O_H0, O_XIN, O_XEND, O_HA, O_HB, O_HOUT, O_QA, O_QB, O_PMAX, O_WOIL, O_WASP, O_FOIL, O_FASP, O_STARVED,
 O_REGIME, O_IT, O_REL, O_HFLOOD, O_AFRAC, O_HGAP, O_COLLAPSED) = range(21)
N_OUT = 21
_NEWTON2_MAX = 16  # evaluations for the joint (h0, a) Newton, a fast path with a bracketed fallback

#: ``ring[k].regime`` codes (outputs.REGIMES has their names)
(REGIME_FLOODED, REGIME_ACCUMULATING, REGIME_CONSUMING, REGIME_STARVED, REGIME_COLLAPSED,
 REGIME_ASPERITY) = range(6)


@njit
def _collapsed(h_ceil, v_avail, dt, a_max, par, tx, tf, face, cum, res):
    """The collapsed ring: no film at the groove clearance, the oil that arrives passes under it."""
    q_target = v_avail / dt if dt > 0.0 else 0.0
    evaluate(h_ceil, MODE_EMPTY, q_target, a_max, par, tx, tf, face, cum, res)


@njit(inline="always")
def set_flow_frame(par, direction, sliding_speed, eta, p_above, p_below):
    """Write the step's flow frame into ``par``; returns ``(rev, p_lead, p_trail)``.

    ``rev`` when oil enters at the bottom edge (``direction`` < 0); the
    leading and trailing gas pressures follow [Pa], the cavitation pressure
    is the trailing one (the Reynolds condition), ``|U|`` [m/s] and η [Pa s].
    """
    rev = direction < 0.0
    par[REV] = 1.0 if rev else 0.0
    par[USPEED] = abs(sliding_speed)
    par[ETA] = eta
    if rev:
        p_lead, p_trail = p_below, p_above
    else:
        p_lead, p_trail = p_above, p_below
    par[P_LEAD] = p_lead
    par[P_TRAIL] = p_trail
    par[P_CAV] = p_trail
    return rev, p_lead, p_trail


@njit(inline="always")
def write_outputs(out, sol, w_applied, rev, load, shape, kern):
    """Fill the rows ``O_*`` of one ring's solution ``sol`` (:class:`Solution`) under ``load`` (:class:`RingLoad`).

    The ring frame's inlet and film end, the films there, the outlet film
    ``q_b/u``, the friction turned into the axial sense (forces in +s act
    toward BDC when oil enters at the top edge: s = x, x downward), the
    regime (asperity-dominated or flooded against the applied load
    ``w_applied`` [N/m]; the caller refines it).
    """
    sign = 1.0 if rev else -1.0
    u = abs(load.sliding_speed)
    l0 = shape.l0
    par, tx, tf = kern.par, kern.tx, kern.tf
    sigma = par[SIGMA]
    h0, a, b = sol.h0, sol.a, sol.b
    out[O_H0] = h0
    out[O_HGAP] = sigma * expected_gap(h0 / sigma) if sigma > 0.0 else h0
    out[O_XIN] = l0 - a if rev else a
    out[O_XEND] = l0 - b if rev else b
    out[O_HA] = h0 + film_shape(a, par, tx, tf)
    out[O_HB] = h0 + film_shape(b, par, tx, tf)
    out[O_HOUT] = max(sol.q_b, 0.0) / u if u > 0.0 else 0.0
    out[O_QA] = sol.q_a
    out[O_QB] = sol.q_b
    out[O_PMAX] = sol.p_max
    out[O_WOIL] = sol.w_oil
    out[O_WASP] = sol.w_asp
    out[O_FOIL] = sign * sol.f_oil
    out[O_FASP] = sign * sol.f_asp
    out[O_STARVED] = 1.0 if sol.starved else 0.0
    out[O_COLLAPSED] = 1.0 if sol.collapsed else 0.0
    out[O_REGIME] = REGIME_ASPERITY if sol.w_asp > 0.5 * w_applied else REGIME_FLOODED
    out[O_HFLOOD] = sol.h_flooded
    out[O_AFRAC] = sol.a_frac


@njit
def solve_ring_kernel(load, start, shape, tol, kern, out):
    """Force balance and mass conservation of one ring over one step; fills ``out`` (rows O_*).

    ``load`` (:class:`RingLoad`) what the pack gives the ring for the step:
    speed, direction, viscosity, gas pressures, the oil in front, the step,
    the flooded supply; ``start`` (:class:`FilmStart`) the film it comes
    from: the last film, the squeeze rate, the Newton's starts; ``shape``
    (:class:`RingShape`) spring pressure, width, minimum position; ``tol``
    (:class:`Tolerances`); ``kern`` (:class:`KernelArrays`) the ring's kernel
    arrays (the film bounds in ``par``, :func:`film_bounds`).

    Collapse (physics.md §5): when the gas on the face alone outweighs the back
    pressure and the spring, or the film still carries more at the groove
    clearance, the ring has lifted off the liner: it rests against the groove
    root at ``h0 = par[H_CEIL]``, carries no film, and the oil that arrives
    passes under it (``out[O_COLLAPSED] = 1``; the groove root takes the
    unbalanced load, so the force residual is 0 by construction).

    Returns the force-balance status: CONVERGED, or the failure the caller
    raises as :class:`~ringpack.errors.ConvergenceError` (``out[O_REL]``,
    ``out[O_IT]`` hold the residual and iterations).
    """
    sliding_speed, direction, eta, p_above, p_below, v_avail, dt, flooded_supply = load
    h_prev, sv0, sv1, a_guess, h_flooded_guess, h_starved_guess = start
    p_spring, l0, xh0 = shape
    par, tx, tf, face, cum, res = kern
    rev, p_lead, p_trail = set_flow_frame(par, direction, sliding_speed, eta, p_above, p_below)
    par[SV0] = sv0
    par[SV1] = sv1
    w_applied = (p_above + p_spring) * l0
    w_ref = max(w_applied, p_spring * l0, 1e-12)
    a_max = (1.0 - xh0) * l0 if rev else xh0 * l0
    h_ceil = par[H_CEIL]
    starved = False
    collapsed = False
    h0, it, rel, status = 0.0, 0, 0.0, MAX_ITER
    tried_newton = False
    if p_lead * a_max + dry_trailing_pressure(par) * (l0 - a_max) > w_applied:
        collapsed = True  # the gas on the bare face alone pushes the ring off the liner
    elif flooded_supply:
        h_start = h_flooded_guess if h_flooded_guess != 0.0 else h_prev
        h0, it, rel, status = continued_equilibrium(h_start, h_prev, w_applied, w_ref, MODE_FLOODED, a_max, tol, kern)
    elif dt > 0.0 and v_avail <= 0.0:
        # no oil in front of the ring at all: the innermost inlet's squeeze film, else the empty film
        h0, it, rel, status = empty_film_equilibrium(h_prev, w_applied, w_ref, 0.0, a_max, tol, kern)
        starved = True
    elif a_guess >= 1.0 and dt > 0.0:
        # inlet at the minimum film last step (its squeeze film or the empty film): most likely still so. Solve it
        # directly and confirm that the innermost inlet still takes more than arrives.
        q_target = v_avail / dt
        h0, it, rel, status = empty_film_equilibrium(h_prev, w_applied, w_ref, q_target, a_max, tol, kern)
        if status == CONVERGED or status == NO_BRACKET:
            empty_mode = MODE_EMPTY if int(res[R_REGIME]) == REGIME_EMPTY else MODE_INLET
            evaluate(h0, MODE_INLET, 0.0, a_max, par, tx, tf, face, cum, res)
            it += 1
            if res[R_QA] > q_target:
                if empty_mode == MODE_EMPTY:  # restore the solution the pack books
                    evaluate(h0, MODE_EMPTY, q_target, a_max, par, tx, tf, face, cum, res)
                    it += 1
                starved = True
                tried_newton = True
        if not starved:
            a_guess = 0.999  # not empty any more: search from the innermost inlet as usual
    if (not collapsed and not flooded_supply and not starved and a_guess > 0.0 and dt > 0.0
            and v_avail > 0.0 and status != COLLAPSED):
        tried_newton = True
        # starved last step: try the joint (h0, a) Newton first; the flooded solve is only
        # needed if the inlet wants to return to the leading edge
        q_target = v_avail / dt
        h_start = h_starved_guess if h_starved_guess != 0.0 else h_prev
        h0, a_new, it, rel, status = starved_newton(h_start, a_guess * a_max, w_applied, w_ref, q_target,
                                                     a_max, tol.rtol, _NEWTON2_MAX, kern)
        if status == CONVERGED and 0.0 < a_new < a_max:
            starved = True
        elif status == PINNED_INNER:
            h0, it2, rel, status = empty_film_equilibrium(h0, w_applied, w_ref, q_target, a_max, tol, kern)
            it += it2
            # starved only where the balanced innermost inlet takes at least what arrives (the Newton
            # can stop pinned at unbalanced iterates): else the flooded solve and the bracketed search
            if status == CONVERGED and (int(res[R_REGIME]) == REGIME_EMPTY
                                        or res[R_QA] >= q_target * (1.0 - 1e-9)):
                starved = True
            else:
                status = MAX_ITER
        else:
            status = MAX_ITER
    h_flooded = 0.0
    if not collapsed and not flooded_supply and not starved and status != COLLAPSED:
        h_start = h_flooded_guess if h_flooded_guess != 0.0 else h_prev
        h0, it2, rel, status = continued_equilibrium(h_start, h_prev, w_applied, w_ref, MODE_FLOODED, a_max, tol, kern)
        it += it2
        h_flooded = h0
        if status == CONVERGED and dt > 0.0 and res[R_QA] * dt > v_avail:
            q_target = v_avail / dt
            q_flooded = res[R_QA]
            a_new = 0.0
            if not tried_newton:  # (the same attempt already failed above)
                h0, a_new, it2, rel, status = starved_newton(h_prev, 0.5 * a_max, w_applied, w_ref, q_target,
                                                              a_max, tol.rtol, _NEWTON2_MAX, kern)
                it += it2
            if status == PINNED_INNER and not tried_newton:
                h0, it2, rel, status = empty_film_equilibrium(h0, w_applied, w_ref, q_target, a_max, tol, kern)
                it += it2
            elif tried_newton or not (status == CONVERGED and 0.0 < a_new < a_max):
                h0, it2, rel, status, _ = starved_equilibrium(h_flooded, q_flooded, a_guess * a_max, h_prev,
                                                              w_applied, w_ref, q_target, a_max, tol, kern)
                it += it2
            starved = True
    elif flooded_supply and status == CONVERGED:
        h_flooded = h0
    if collapsed or status == COLLAPSED:
        # lifted off the liner: the groove root holds the ring at the clearance
        _collapsed(h_ceil, v_avail, dt, a_max, par, tx, tf, face, cum, res)
        h0, rel, status, starved, collapsed, h_flooded = h_ceil, 0.0, CONVERGED, True, True, 0.0
        it += 1
    out[O_IT] = it
    out[O_REL] = rel
    if status != CONVERGED:
        return status
    a, b, q_a, q_b = res[R_A], res[R_B], res[R_QA], res[R_QB]
    regime = int(res[R_REGIME])
    f_oil_s, f_asp_s = ring_friction(h0, a, b if regime != REGIME_EMPTY else a, q_a, p_lead, res[R_WASP],
                                     sliding_speed != 0.0, par, tx, tf, face)
    a_frac = a / a_max if (starved and not collapsed and a_max > 0.0) else 0.0
    write_outputs(out, Solution(h0, a, b, q_a, q_b, res[R_PMAX], res[R_WOIL], res[R_WASP], f_oil_s, f_asp_s,
                                starved, collapsed, h_flooded, a_frac), w_applied, rev, load, shape, kern)
    return status


def film_volume(kern: RingKernel, h0: float) -> float:
    """Oil volume of a full film of minimum ``h0`` under the ring, ∫ h̄T dx. [m³/m]"""
    par = kern.par
    x = np.linspace(0.0, kern.width, 201)
    h = np.array([h0 + film_shape(s, par, kern.tx, kern.tf) for s in x])
    sigma = par[SIGMA]
    if sigma > 0.0 and par[FLOWF] > 0.5:
        h = expected_gaps(h, sigma)
    return float(np.trapezoid(h, x))

