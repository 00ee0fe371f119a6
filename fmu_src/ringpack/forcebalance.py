"""Radial force equilibrium of one ring by the perturbation (stiffness) method.

Per unit circumference (physics.md §5, thesis eq. [1.4.1] plus asperity load)::

    R(h0) = ∫_a^b p ds + p_lead a + p_dry (l0 - b) + W_asp(h0) - (p_back + p_sp) l0 = 0

Newton iteration ``h0 ← h0 - R/Kz`` with the stiffness ``Kz = dR/dh0`` of the
linearised perturbation method (see :mod:`ringpack.film`), thesis §1.4.1,
eqs. [1.4.3]-[1.4.6], stopping when ``|Δh0| < h0_tol`` or
``|R| < rtol·(p_back + p_sp) l0``.

Safeguards (the thesis's plain iteration can fail at starvation switching and
in contact):

* a bracket ``lo < h0 < hi`` with ``R(lo) > 0 > R(hi)`` is kept from every
  evaluated iterate; a Newton step leaving the bracket, or with a non-negative
  stiffness, is replaced by geometric bisection ``sqrt(lo hi)``, or by
  expansion ×/÷ 4 while one side of the bracket is still open;
* a step never changes h0 by more than a factor 10 and h0 never goes below
  ``h_floor > 0``;
* at most ``max_iter`` evaluations: the loop has a cap and reports failure
  (status) instead of hanging; the caller raises
  :class:`ringpack.errors.ConvergenceError`.
"""
from __future__ import annotations

import math

from ._jit import njit
from .film import MODE_INLET, MODE_STARVED, R_DW, R_QA, R_W, evaluate

CONVERGED, MAX_ITER, NO_BRACKET = 0, 1, 2


@njit
def equilibrium(h_guess, w_applied, w_ref, mode, q_target, a_max, h_floor, h0_tol, rtol, max_iter,
                par, tx, tf, face, cum, res):
    """Film ``h0`` [m] at which the ring's load equals ``w_applied`` [N/m].

    Flooded: Newton with the perturbation stiffness. Starved: the inlet moves
    with h0, which the fixed-domain stiffness does not see, so after the first
    step the slope is the secant of the last two iterates. Either step is
    accepted only inside the bracket; otherwise Illinois (modified regula
    falsi) on the bracket, or expansion while it is open.

    Returns
    -------
    (h0, iterations, relative residual, status) : (float, int, float, int)
        ``res`` holds the film solution at the returned h0 (the last evaluation
        is always at the returned value).
    """
    h = max(h_guess, h_floor)
    lo = 0.0
    hi = math.inf
    r_lo = 0.0
    r_hi = 0.0
    side = 0
    evaluate(h, mode, q_target, a_max, par, tx, tf, face, cum, res)
    n_eval = 1
    r = res[R_W] - w_applied
    h_prev = math.nan
    r_prev = math.nan
    while True:
        rel = abs(r) / w_ref
        if r > 0.0:
            lo, r_lo = h, r
            if side == 1:
                r_hi *= 0.5
            side = 1
        else:
            hi, r_hi = h, r
            if side == -1:
                r_lo *= 0.5
            side = -1
        if rel <= rtol:
            return h, n_eval, rel, CONVERGED
        if n_eval >= max_iter:
            return h, n_eval, rel, MAX_ITER
        if mode != MODE_STARVED or not (h_prev == h_prev):
            k = res[R_DW]
        else:
            k = (r - r_prev) / (h - h_prev) if h != h_prev else res[R_DW]
        h_new = h - r / k if k < 0.0 else math.nan
        if not (h_new > lo and h_new < hi):
            if hi == math.inf:
                h_new = 4.0 * h
            elif lo == 0.0:
                h_new = 0.25 * h
            else:
                h_new = (lo * r_hi - hi * r_lo) / (r_hi - r_lo)
                if not (h_new > lo and h_new < hi):
                    h_new = math.sqrt(lo * hi)
        h_new = min(max(h_new, 0.1 * h), 10.0 * h)
        if h_new < h_floor:
            if h <= h_floor:
                return h, n_eval, rel, NO_BRACKET
            h_new = h_floor
        step = abs(h_new - h)
        h_prev, r_prev = h, r
        h = h_new
        evaluate(h, mode, q_target, a_max, par, tx, tf, face, cum, res)
        n_eval += 1
        r = res[R_W] - w_applied
        if step < h0_tol or (hi < math.inf and hi - lo < 1e-13 * hi):
            rel = abs(r) / w_ref
            return h, n_eval, rel, CONVERGED if (rel <= max(rtol, 1e-6) or step < h0_tol) else MAX_ITER


@njit
def starved_equilibrium(h_guess, w_applied, w_ref, q_target, a_max, h_floor, h0_tol, rtol, max_iter,
                        par, tx, tf, face, cum, res):
    """Starved ring: inlet position and film at which the ring takes exactly ``q_target``.

    Thesis Fig. 1.11: for a trial inlet ``a`` the force balance is solved with
    the inlet fixed there (Newton, :func:`equilibrium` in MODE_INLET), giving the
    flux ``q(a)`` the balanced ring takes; ``a`` is moved by Illinois on
    [0, a_max] until ``q(a) = q_target``. ``q`` falls as the inlet moves inward
    (less load capacity, thinner film). If even ``a = a_max`` (inlet at the
    minimum film) takes more than the oil available, the film is empty: the
    ring rides on its asperities and the oil passes under it (MODE_STARVED,
    REGIME_EMPTY).

    Returns (h0, iterations, relative residual, status) like :func:`equilibrium`.
    """
    h, it, rel, st = equilibrium(h_guess, w_applied, w_ref, MODE_INLET, 0.0, a_max, h_floor,
                                 h0_tol, rtol, max_iter, par, tx, tf, face, cum, res)
    n_total = it
    if st != CONVERGED:
        return h, n_total, rel, st
    f_hi = res[R_QA] - q_target
    if f_hi >= 0.0:
        h, it, rel, st = equilibrium(h, w_applied, w_ref, MODE_STARVED, q_target, a_max, h_floor,
                                     h0_tol, rtol, max_iter, par, tx, tf, face, cum, res)
        return h, n_total + it, rel, st
    h_hi = h
    h, it, rel, st = equilibrium(h_guess, w_applied, w_ref, MODE_INLET, 0.0, 0.0, h_floor,
                                 h0_tol, rtol, max_iter, par, tx, tf, face, cum, res)
    n_total += it
    if st != CONVERGED:
        return h, n_total, rel, st
    f_lo = res[R_QA] - q_target
    lo, hi = 0.0, a_max
    h_lo = h
    side = 0
    tol_q = 1e-10 * abs(q_target) + 1e-30
    for _ in range(200):
        if f_lo <= tol_q:
            break
        if hi - lo <= 1e-13 * a_max:
            break
        a = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        if not (lo < a < hi):
            a = 0.5 * (lo + hi)
        guess = h_lo + (h_hi - h_lo) * (a - lo) / (hi - lo)
        h, it, rel, st = equilibrium(guess, w_applied, w_ref, MODE_INLET, 0.0, a, h_floor,
                                     h0_tol, rtol, max_iter, par, tx, tf, face, cum, res)
        n_total += it
        if st != CONVERGED:
            return h, n_total, rel, st
        f = res[R_QA] - q_target
        if abs(f) <= tol_q:
            break
        if f > 0.0:
            lo, f_lo, h_lo = a, f, h
            if side == -1:
                f_hi *= 0.5
            side = -1
        else:
            hi, f_hi, h_hi = a, f, h
            if side == 1:
                f_lo *= 0.5
            side = 1
    return h, n_total, rel, st
