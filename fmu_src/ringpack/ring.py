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
it on the liner); the film under the ring changes by ``(q_in - q_out) dt``. An
outlet flux below zero (adverse pressure gradient so strong that the film would
draw oil from behind the trailing edge, where the liner moves away from the
ring) is not drawn from the liner: the film under the ring supplies it.

Contact limit: if no film h0 above the floor (:func:`film_floor`) balances the ring — the
Greenwood–Tripp pressure saturates as H → 0, so a back pressure larger than
asperities, film and face gas pressures can give has no equilibrium — the ring
rests on its asperities at the floor film and the unbalanced load is the step's
``residual`` (above the force tolerance). With asperity contact switched off this
is a :class:`~ringpack.errors.ConvergenceError`.
"""
from __future__ import annotations

import numpy as np

from ._jit import njit
from .cavitation import CAVITATION_CODES, REGIME_EMPTY
from .film import (MODE_EMPTY, MODE_FLOODED, MODE_INLET, R_A, R_B, R_PMAX, R_QA, R_QB, R_REGIME, R_WASP, evaluate,
                   R_WOIL, make_par, work_arrays)
from .forcebalance import (CONVERGED, MAX_ITER, NO_BRACKET, PINNED_INNER, empty_film_equilibrium, equilibrium,
                           starved_equilibrium, starved_newton)
from .flowfactors import expected_gap
from .friction import ring_friction
from .reynolds import (E_COMP, EBS, ETA, FLOWF, P_CAV, P_LEAD, P_TRAIL, REV, SIGMA, SV0, SV1, USPEED,
                       film_shape)


def film_floor(sigma: float) -> float:
    """Smallest film the force balance may return, ``max(1e-4 σ, 1e-10 m)``. [m]"""
    return max(1e-4 * sigma, 1e-10)


class RingKernel:
    """Parameter vector and scratch arrays of one ring (allocated once, reused every step).

    Not state: everything that persists between steps lives in the simulator's
    state arrays; this object only avoids re-allocating work arrays.
    """

    def __init__(self, profile, model):
        numerics, surface, contact = model.numerics, model.surface, model.contact
        self.width = profile.width
        self.xh0 = profile.xh0
        self.par, self.tx, self.tf = make_par(
            profile, 1.0, 1.0, 0.0, 0.0, 0.0, numerics.p_sat,
            CAVITATION_CODES[numerics.cavitation], numerics.nx, sigma=surface.sigma,
            variance_ratio=surface.variance_ratio, flow_factors=surface.flow_factors,
            e_composite=contact.E_composite if contact.eta_beta_sigma > 0 else 0.0,
            eta_beta_sigma=contact.eta_beta_sigma, sigma_over_beta=contact.sigma_over_beta,
            mu_s=contact.mu_s, tau0=contact.tau0)
        self.face, self.cum, self.res = work_arrays(numerics.nx, self.par, self.tx, self.tf)
        self.h_floor = film_floor(surface.sigma)
        self.h0_tol = numerics.h0_tol
        self.rtol = numerics.force_rtol
        self.max_iter = numerics.max_iterations
        self.out = np.empty(N_OUT)


(O_H0, O_XIN, O_XEND, O_HA, O_HB, O_HOUT, O_QA, O_QB, O_PMAX, O_WOIL, O_WASP, O_FOIL, O_FASP, O_STARVED,
 O_REGIME, O_IT, O_REL, O_HFLOOD, O_AFRAC) = range(19)
N_OUT = 19
_NEWTON2_MAX = 16  # evaluations for the joint (h0, a) Newton, a fast path with a bracketed fallback


@njit
def solve_ring_kernel(h_prev, sv0, sv1, sliding_speed, direction, eta, p_above, p_below, p_spring, v_avail, dt,
                      a_guess, h_flooded_guess, h_starved_guess, l0, xh0, h_floor, h0_tol, rtol, max_iter, par, tx, tf,
                      face, cum, res, out):
    """Force balance and mass conservation of one ring over one step; fills ``out`` (rows O_*).

    Parameters (SI): ``h_prev`` film of the previous step (the Newton's default start) [m];
    ``sv0``, ``sv1`` the squeeze rate of the step as ``dh0/dt = sv0 + sv1 h0``
    (the time discretisation, :func:`ringpack.packstep.squeeze_coefficients`) [m/s], [1/s];
    ``sliding_speed`` U = -v at the step's evaluation point (its midpoint) [m/s]; ``direction`` +1 if oil
    enters at the top edge, -1 at the bottom edge (used when U = 0); ``eta`` [Pa s];
    ``p_above``, ``p_below`` gas pressures, the groove behind the ring sees
    p_above [Pa]; ``p_spring`` [Pa]; ``v_avail`` oil in front of the ring for this
    step (accumulated + swept) [m³/m]; ``dt`` [s]; ``a_guess`` last starved inlet
    as a fraction of the distance to the minimum film (0: none); ``h_flooded_guess``
    and ``h_starved_guess`` starts of the flooded and starved Newton (0: ``h_prev``) [m]; ``l0``, ``xh0`` ring width [m]
    and minimum position [-]; then the numerics and the ring's kernel arrays
    (:class:`RingKernel`).

    Returns the force-balance status: CONVERGED, or the failure the caller
    raises as :class:`~ringpack.errors.ConvergenceError` (``out[O_REL]``,
    ``out[O_IT]`` hold the residual and iterations).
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
    par[SV0] = sv0
    par[SV1] = sv1
    w_applied = (p_above + p_spring) * l0
    w_ref = max(w_applied, p_spring * l0, 1e-12)
    a_max = (1.0 - xh0) * l0 if rev else xh0 * l0
    starved = False
    h0, it, rel, status = 0.0, 0, 0.0, MAX_ITER
    tried_newton = False
    if dt > 0.0 and v_avail <= 0.0:
        # no oil in front of the ring at all: no film can be fed, the film is empty
        h0, it, rel, status = empty_film_equilibrium(h_prev, w_applied, w_ref, 0.0, a_max, h_floor,
                                                     h0_tol, rtol, max_iter, par, tx, tf, face, cum, res)
        starved = True
    elif a_guess >= 1.0 and dt > 0.0:
        # empty film last step (inlet at the minimum film): most likely still so. Solve it
        # directly and confirm that the innermost inlet still takes more than arrives.
        q_target = v_avail / dt
        h0, it, rel, status = empty_film_equilibrium(h_prev, w_applied, w_ref, q_target, a_max, h_floor,
                                                     h0_tol, rtol, max_iter, par, tx, tf, face, cum, res)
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
    if not starved and a_guess > 0.0 and dt > 0.0 and v_avail > 0.0:
        tried_newton = True
        # starved last step: try the joint (h0, a) Newton first; the flooded solve is only
        # needed if the inlet wants to return to the leading edge
        q_target = v_avail / dt
        h_start = h_starved_guess if h_starved_guess > 0.0 else h_prev
        h0, a_new, it, rel, status = starved_newton(h_start, a_guess * a_max, w_applied, w_ref, q_target,
                                                     a_max, h_floor, rtol, _NEWTON2_MAX, par, tx, tf, face, cum, res)
        if status == CONVERGED and 0.0 < a_new < a_max:
            starved = True
        elif status == PINNED_INNER:
            h0, it2, rel, status = empty_film_equilibrium(h0, w_applied, w_ref, q_target, a_max, h_floor,
                                                          h0_tol, rtol, max_iter, par, tx, tf, face, cum, res)
            it += it2
            starved = True
        else:
            status = MAX_ITER
    h_flooded = 0.0
    if not starved:
        h_start = h_flooded_guess if h_flooded_guess > 0.0 else h_prev
        h0, it2, rel, status = equilibrium(h_start, w_applied, w_ref, MODE_FLOODED, 0.0, a_max, h_floor,
                                           h0_tol, rtol, max_iter, par, tx, tf, face, cum, res)
        it += it2
        h_flooded = h0
        if status == CONVERGED and dt > 0.0 and res[R_QA] * dt > v_avail:
            q_target = v_avail / dt
            q_flooded = res[R_QA]
            a_new = 0.0
            if not tried_newton:  # (the same attempt already failed above)
                h0, a_new, it2, rel, status = starved_newton(h_prev, 0.5 * a_max, w_applied, w_ref, q_target,
                                                              a_max, h_floor, rtol, _NEWTON2_MAX, par, tx, tf,
                                                              face, cum, res)
                it += it2
            if status == PINNED_INNER and not tried_newton:
                h0, it2, rel, status = empty_film_equilibrium(h0, w_applied, w_ref, q_target, a_max, h_floor,
                                                              h0_tol, rtol, max_iter, par, tx, tf, face, cum, res)
                it += it2
            elif tried_newton or not (status == CONVERGED and 0.0 < a_new < a_max):
                h0, it2, rel, status, _ = starved_equilibrium(h_flooded, q_flooded, a_guess * a_max, h_prev,
                                                              w_applied, w_ref, q_target, a_max, h_floor,
                                                              h0_tol, rtol, max_iter, par, tx, tf, face, cum, res)
                it += it2
            starved = True
    if status == NO_BRACKET and par[E_COMP] > 0.0 and par[EBS] > 0.0:
        # contact limit: no film h0 > h_floor balances the ring (the Greenwood–Tripp
        # pressure saturates as H -> 0 and the back pressure exceeds what asperities,
        # film and face gas pressures give). The ring rests on its asperities at the
        # floor film; the unbalanced load is reported as the step's residual.
        status = CONVERGED
    out[O_IT] = it
    out[O_REL] = rel
    if status != CONVERGED:
        return status
    a, b, q_a, q_b = res[R_A], res[R_B], res[R_QA], res[R_QB]
    regime = int(res[R_REGIME])
    f_oil_s, f_asp_s = ring_friction(h0, a, b if regime != REGIME_EMPTY else a, q_a, p_lead, res[R_WASP],
                                     sliding_speed != 0.0, par, tx, tf, face)
    # forces in +s act toward BDC when oil enters at the top edge (s = x, x downward)
    sign = 1.0 if rev else -1.0
    u = abs(sliding_speed)
    out[O_H0] = h0
    out[O_XIN] = l0 - a if rev else a
    out[O_XEND] = l0 - b if rev else b
    out[O_HA] = h0 + film_shape(a, par, tx, tf)
    out[O_HB] = h0 + film_shape(b, par, tx, tf)
    out[O_HOUT] = max(q_b, 0.0) / u if u > 0.0 else 0.0
    out[O_QA] = q_a
    out[O_QB] = q_b
    out[O_PMAX] = res[R_PMAX]
    out[O_WOIL] = res[R_WOIL]
    out[O_WASP] = res[R_WASP]
    out[O_FOIL] = sign * f_oil_s
    out[O_FASP] = sign * f_asp_s
    out[O_STARVED] = 1.0 if starved else 0.0
    out[O_REGIME] = regime
    out[O_HFLOOD] = h_flooded
    out[O_AFRAC] = a / a_max if (starved and a_max > 0.0) else 0.0
    return status


def film_volume(kern: RingKernel, h0: float) -> float:
    """Oil volume of a full film of minimum ``h0`` under the ring, ∫ h̄T dx. [m³/m]"""
    par = kern.par
    x = np.linspace(0.0, kern.width, 201)
    h = np.array([h0 + film_shape(s, par, kern.tx, kern.tf) for s in x])
    sigma = par[SIGMA]
    if sigma > 0.0 and par[FLOWF] > 0.5:
        h = sigma * np.array([expected_gap(v / sigma) for v in h])
    return float(np.trapezoid(h, x))

