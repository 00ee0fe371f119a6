"""Radial force equilibrium of one ring by the perturbation (stiffness) method.

Per unit circumference (physics.md §5, thesis eq. [1.4.1] plus asperity load)::

    R(h0) = ∫_a^b p ds + p_lead a + p_dry (l0 - b) + W_asp(h0) - (p_back + p_sp) l0 = 0

Newton iteration with the stiffness ``Kz = dR/dh0`` of the linearised
perturbation method, taken in ``ln h0`` (``ln h0 ← ln h0 - R/(h0 Kz)``: the
load varies roughly as a power of h0, so this converges in fewer steps from far
away than ``h0 ← h0 - R/Kz`` and can never step to h0 <= 0) (see :mod:`ringpack.film`), thesis §1.4.1,
eqs. [1.4.3]-[1.4.6], stopping when ``|R| < rtol·(p_back + p_sp) l0``. (The thesis stops at
``|Δz| < 1e-9 m``; with quadratic convergence the residual test is the
stricter one, and |Δh0| is then far below 1e-9 m.)

Every balance takes the ring's kernel arrays as one
:class:`~ringpack.ring.KernelArrays` ``kern`` (``kern.work`` is the film
solution ``res`` of :func:`ringpack.film.evaluate`, holding the solution at
the returned film) and the tolerances as :class:`~ringpack.ring.Tolerances`
``tol`` (``rtol``, ``max_iter``).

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
from ._roots import illinois_point, illinois_update
from .film import MODE_EMPTY, MODE_INLET, R_DQ, R_DQA, R_DW, R_DWA, R_QA, R_W, evaluate
from .reynolds import H_CEIL, H_FLOOR, H_LIN, JUMP_OK

CONVERGED, MAX_ITER, NO_BRACKET, PINNED_INNER, COLLAPSED = 0, 1, 2, 3, 4
_STALL_TOL = 1e-6  # relative residual accepted when the iteration cannot improve further
_INLET_BISECT = 100  # trial inlets after which the starved search bisects its bracket (a flux that jumps)
_LN4 = math.log(4.0)


@njit(inline="always")
def film_coordinate(h, h_lin):
    """The Newton coordinate ξ of a film h [m]: ``ln h`` above ``h_lin``, linear below (C¹).

    With ``h_lin = 0`` (no contact model: the film stays > 0) it is ``ln h``.
    Below ``h_lin`` (contact: the nominal separation may go ≤ 0, physics.md §7)
    ``ξ = ln h_lin + (h - h_lin)/h_lin``.
    """
    if h_lin <= 0.0 or h >= h_lin:
        return math.log(h)
    return math.log(h_lin) + (h - h_lin) / h_lin


@njit(inline="always")
def film_of(xi, h_lin):
    """Inverse of :func:`film_coordinate`. [m]"""
    if h_lin > 0.0:
        x_lin = math.log(h_lin)
        if xi < x_lin:
            return h_lin * (1.0 + xi - x_lin)
    return math.exp(xi)


@njit(inline="always")
def film_slope(h, h_lin):
    """dh/dξ of :func:`film_of` at film h. [m]"""
    return h if (h_lin <= 0.0 or h >= h_lin) else h_lin


@njit
def _stalled(rel, jump_ok, bracketed):
    """Status of an iteration that cannot go on: CONVERGED within the stall tolerance, or, in the
    last retry (``jump_ok``), at the last point of a closed bracket (a root or a jump of the load
    inside it); else MAX_ITER."""
    return CONVERGED if rel <= _STALL_TOL or (jump_ok > 0.0 and bracketed) else MAX_ITER


@njit
def equilibrium(h_guess, w_applied, w_ref, mode, q_target, a_max, tol, kern):
    """Film ``h0`` [m] at which the ring's load equals ``w_applied`` [N/m].

    Newton with the perturbation stiffness in the coordinate ξ of
    :func:`film_coordinate` (the inlet is fixed by ``mode``: the leading
    edge, ``a_max``, or the empty film), h0 kept in ``[par[H_FLOOR],
    par[H_CEIL]]``. A step is accepted only inside the bracket; otherwise
    Illinois (modified regula falsi) on the bracket, or expansion while it is
    open.

    Returns
    -------
    (h0, iterations, relative residual, status) : (float, int, float, int)
        ``res`` holds the film solution at the returned h0 (the last evaluation
        is always at the returned value). Status NO_BRACKET: the ring needs a
        film below the floor; COLLAPSED: the film carries more than the
        applied load even at the ceiling (the ring lifts off the liner).
        With ``par[JUMP_OK]`` set (the solver's last retry) a bracket that
        closes on a jump of the film load (open-end cavitation, a film that
        switches branch), or that is still closed when the iterations run
        out, is CONVERGED at its last point, with its residual.
    """
    rtol, max_iter = tol.rtol, tol.max_iter
    par, tx, tf, face, cum, res = kern
    h_floor, h_ceil, h_lin = par[H_FLOOR], par[H_CEIL], par[H_LIN]
    h = min(max(h_guess, h_floor), h_ceil)
    have_lo = False
    have_hi = False
    lo = 0.0
    hi = 0.0
    r_lo = 0.0
    r_hi = 0.0
    side = 0
    evaluate(h, mode, q_target, a_max, par, tx, tf, face, cum, res)
    n_eval = 1
    r = res[R_W] - w_applied
    while True:
        rel = abs(r) / w_ref
        if not (have_lo and have_hi):  # bracket still open: the sign says which end
            if r > 0.0:
                lo, r_lo, have_lo = h, r, True
            else:
                hi, r_hi, have_hi = h, r, True
        else:
            lo, hi, r_lo, r_hi, side = illinois_update(h, r, lo, hi, r_lo, r_hi, side)
        if rel <= rtol:
            return h, n_eval, rel, CONVERGED
        if n_eval >= max_iter:
            # out of iterations: a stall within 1e-6 (the noise of regime switches in R)
            # is kept, and reported as the step's residual; in the last retry a closed bracket
            # (a root or a jump inside it) is kept too
            return h, n_eval, rel, _stalled(rel, par[JUMP_OK], have_lo and have_hi)
        k = res[R_DW]
        xi = film_coordinate(h, h_lin)
        # Newton in ξ (W ~ h0^-n is far closer to linear in ln h0 than in h0)
        h_new = film_of(xi + min(max(-r / (k * film_slope(h, h_lin)), -2.3), 2.3), h_lin) if k < 0.0 else math.nan
        if not ((not have_lo or h_new > lo) and (not have_hi or h_new < hi)):
            if not have_hi:
                h_new = film_of(xi + _LN4, h_lin)
            elif not have_lo:
                h_new = film_of(xi - _LN4, h_lin)
            else:
                h_new = illinois_point(lo, hi, r_lo, r_hi)
        h_new = min(max(h_new, film_of(xi - 2.3, h_lin)), film_of(xi + 2.3, h_lin))
        if h_new < h_floor:
            if h <= h_floor:
                return h, n_eval, rel, NO_BRACKET
            h_new = h_floor
        if h_new > h_ceil:
            if h >= h_ceil:
                return h, n_eval, rel, COLLAPSED
            h_new = h_ceil
        step = abs(h_new - h)
        h = h_new
        evaluate(h, mode, q_target, a_max, par, tx, tf, face, cum, res)
        n_eval += 1
        r = res[R_W] - w_applied
        rel = abs(r) / w_ref
        if rel <= rtol:
            return h, n_eval, rel, CONVERGED
        scale = max(abs(h), h_lin, 1e-300)
        if step < 1e-15 * scale:
            # no representable progress: the residual is at its rounding floor (or at a jump)
            return h, n_eval, rel, _stalled(rel, par[JUMP_OK], have_lo and have_hi)
        if have_lo and have_hi and hi - lo < 1e-13 * max(abs(hi), abs(lo), h_lin):
            # bracket collapsed onto a jump of R(h0): no root; the last retry holds the ring at the
            # jump (the load changes sign across it) and reports the residual
            return h, n_eval, rel, _stalled(rel, par[JUMP_OK], True)


_CONTINUITY = math.log(1.5)   # a root farther than this from the last film (in ξ) is checked against a second solve


@njit
def continued_equilibrium(h_start, h_prev, w_applied, w_ref, mode, a_max, tol, kern):
    """:func:`equilibrium` with the inlet fixed by ``mode`` (q_target 0), from ``h_start``, keeping
    the root that continues the last film ``h_prev`` [m].

    In heavy contact the load can balance at two films (after firing TDC in the 4T50ME-X pack:
    0.25 µm, continuing a film of 0.29 µm, and 0.82 µm, reached from a start of 0.57 µm or
    more): the film does not jump between them, so when the root found from the (extrapolated)
    start lies more than a factor 1.5 from ``h_prev`` (in ξ, :func:`film_coordinate`) the balance
    is solved again from ``h_prev`` and the root nearer to it is kept. ``res`` holds the
    solution at the returned h0. Returns (h0, iterations, relative residual, status).
    """
    par, tx, tf, face, cum, res = kern
    h, it, rel, st = equilibrium(h_start, w_applied, w_ref, mode, 0.0, a_max, tol, kern)
    h_lin = par[H_LIN]
    if st != CONVERGED or h_start == h_prev or (h_prev <= 0.0 and h_lin <= 0.0):
        return h, it, rel, st
    x_prev = film_coordinate(h_prev, h_lin)
    d = abs(film_coordinate(h, h_lin) - x_prev)
    if d <= _CONTINUITY:
        return h, it, rel, st
    h2, it2, rel2, st2 = equilibrium(h_prev, w_applied, w_ref, mode, 0.0, a_max, tol, kern)
    it += it2
    if st2 == CONVERGED and abs(film_coordinate(h2, h_lin) - x_prev) < d - 1e-9:
        return h2, it, rel2, st2
    evaluate(h, mode, 0.0, a_max, par, tx, tf, face, cum, res)   # the first root's solution again
    return h, it + 1, rel, st


@njit
def empty_film_equilibrium(h_guess, w_applied, w_ref, q_target, a_max, tol, kern):
    """Ring whose innermost inlet (at the minimum film) still takes more oil than arrives.

    The film from the innermost inlet carries the ring (MODE_INLET at
    ``a_max``): with the squeeze term its h0 falls at the rate the squeeze film
    lets it, while the pack books only the oil that arrived (the film under the
    ring gives the rest). Only where no such film balances the load (no
    bracket, or it would lift the ring off) the film is treated as empty:
    asperities and dry gas pressures carry the ring and the oil ``q_target``
    passes under it (MODE_EMPTY).

    The order matters for convergence in the crank step: the empty film has no
    squeeze, so choosing it first made h0 jump to the asperity equilibrium
    (1.3 µm from 10 µm in the 4T50ME-X pack) within one step whatever the
    step, and a ring at that brink re-triggered it each time the step resolved
    a drop of its supply: the collapses per cycle grew as the step fell and
    the friction per cycle did not converge (physics.md, Convergence).
    Returns (h0, iterations, residual, status).
    """
    h, it, rel, st = equilibrium(h_guess, w_applied, w_ref, MODE_INLET, 0.0, a_max, tol, kern)
    if st == CONVERGED:
        return h, it, rel, st
    h, it2, rel, st = equilibrium(h_guess, w_applied, w_ref, MODE_EMPTY, q_target, a_max, tol, kern)
    return h, it + it2, rel, st


@njit
def starved_equilibrium(h_flooded, q_flooded, a_guess, h_guess, w_applied, w_ref, q_target, a_max, tol, kern):
    """Starved ring: inlet position and film at which the ring takes exactly ``q_target``.

    Thesis Fig. 1.11: for a trial inlet ``a`` the force balance is solved with
    the inlet fixed there (Newton, :func:`equilibrium` in MODE_INLET), giving the
    flux ``q(a)`` the balanced ring takes; ``a`` is moved until
    ``q(a) = q_target`` (``q`` falls as the inlet moves inward: less load
    capacity, thinner film). The flooded solution (``h_flooded``,
    ``q_flooded > q_target``) is the a = 0 end of the bracket; ``a_guess``
    (last step's inlet) is tried first, from the film ``h_guess``; then secant
    steps through the last two trials, falling back to Illinois on the bracket
    [lo, hi] (``hi = a_max`` until evaluated). If even ``a = a_max`` (inlet at
    the minimum film) takes more than the oil available,
    :func:`empty_film_equilibrium` decides: the squeeze film of the innermost
    inlet carries the ring while the pack books only the oil that arrived, or,
    where no such film balances, the empty film (MODE_EMPTY). Where ``q(a)``
    jumps across ``q_target`` (no root: just after a dead centre, where the
    squeeze film of a ring in contact turns the inlet flux from a few 1e-11 to
    -1e-8 m²/s within the bracket) the secant and Illinois steps crawl towards
    the jump; after ``_INLET_BISECT`` trial inlets the search bisects the
    bracket, and the ring is held at the jump once the bracket is 1e-13 of
    ``a_max`` (the pack books the oil that arrived, as for any starved ring). A
    search that has not met ``q_target`` after 200 trial inlets returns MAX_ITER.

    Returns (h0, iterations, relative residual, status, a).
    """
    res = kern.work
    n_total = 0
    lo, f_lo, h_lo = 0.0, q_flooded - q_target, h_flooded
    hi, f_hi, h_hi = a_max, math.nan, math.nan
    tol_q = 1e-9 * abs(q_target) + 1e-30
    a = a_guess if 0.0 < a_guess < a_max else 0.5 * a_max
    h = h_guess
    a_last, f_last = 0.0, f_lo
    rel = 0.0
    st = CONVERGED
    side = 0
    for trial in range(200):
        h, it, rel, st = equilibrium(h, w_applied, w_ref, MODE_INLET, 0.0, a, tol, kern)
        n_total += it
        if st != CONVERGED:
            return h, n_total, rel, st, a
        f = res[R_QA] - q_target
        if abs(f) <= tol_q:
            return h, n_total, rel, st, a
        if f > 0.0 and a >= a_max:  # even the innermost inlet takes too much: empty film
            h, it, rel, st = empty_film_equilibrium(h, w_applied, w_ref, q_target, a_max, tol, kern)
            return h, n_total + it, rel, st, a_max
        if f > 0.0:
            h_lo = h
        else:
            h_hi = h
        lo, hi, f_lo, f_hi, side = illinois_update(a, f, lo, hi, f_lo, f_hi, side)
        if hi - lo <= 1e-13 * a_max:
            return h, n_total, rel, st, a
        a_new = a - f * (a - a_last) / (f - f_last) if f != f_last else math.nan
        a_last, f_last = a, f
        if trial >= _INLET_BISECT and f_hi == f_hi:
            a_new = 0.5 * (lo + hi)
        elif not (lo < a_new < hi):
            if f_hi == f_hi:
                a_new = illinois_point(lo, hi, f_lo, f_hi)
            else:
                a_new = a_max
        # film guess: interpolate between the bracket ends' films
        if f_hi == f_hi and hi > lo:
            h = h_lo + (h_hi - h_lo) * (a_new - lo) / (hi - lo)
        a = a_new
    # the inlet search did not close on q_target: not a solution (the caller retries the step)
    return h, n_total, rel, MAX_ITER, a


@njit
def starved_newton(h_guess, a_guess, w_applied, w_ref, q_target, a_max, rtol, max_iter, kern):
    """Starved ring by Newton on (ln h0, a) together: load and inlet flux both balanced.

    Residuals ``R1 = W - W_applied`` and ``R2 = q_a - q_target``. Jacobian:
    ``∂R1/∂h0`` and ``∂R2/∂h0`` from the linearised perturbation at a fixed
    inlet (exact: the rupture point moves at zero first-order cost), ``∂/∂a``
    from the flux form's closed expressions (:func:`ringpack.film.evaluate_span`:
    ``dq_a/da = (q_a - c(a))/(G(a) B) - e(a)``, ``dW/da = (q_a - c(a))/G(a) (b - a)
    - (e(a) + dq_a/da) ∫B ds``, their continuous limits, good to ~1e-4). Steps are halved (up to 6 times)
    until the scaled residual falls. ``a`` stays in [0, a_max].

    Returns (h0, a, evaluations, relative load residual, status); status
    PINNED_INNER when the inlet runs into ``a_max`` with the flux still above
    ``q_target`` (the caller goes to :func:`empty_film_equilibrium`), CONVERGED when ``|R1| <= rtol w_ref`` and ``|R2| <= 1e-9 q_target``, with
    ``a`` then possibly pinned at 0 (the ring is flooded) or ``a_max`` (the
    film is empty) — the caller decides; otherwise MAX_ITER, and the caller falls
    back to the bracketed :func:`starved_equilibrium`.
    """
    par, tx, tf, face, cum, res = kern
    h_floor, h_ceil, h_lin = par[H_FLOOR], par[H_CEIL], par[H_LIN]
    h = min(max(h_guess, h_floor), h_ceil)
    a = min(max(a_guess, 0.0), a_max)
    tol_q = 1e-9 * abs(q_target) + 1e-30
    n = 0
    evaluate(h, MODE_INLET, 0.0, a, par, tx, tf, face, cum, res)
    n += 1
    r1 = res[R_W] - w_applied
    r2 = res[R_QA] - q_target
    norm = abs(r1) / w_ref + abs(r2) / (abs(q_target) + 1e-30)
    while n < max_iter:
        if abs(r1) <= rtol * w_ref and abs(r2) <= tol_q:
            return h, a, n, abs(r1) / w_ref, CONVERGED
        j11 = res[R_DW] * film_slope(h, h_lin)
        j21 = res[R_DQ] * film_slope(h, h_lin)
        j12 = res[R_DWA]
        j22 = res[R_DQA]
        det = j11 * j22 - j12 * j21
        if det == 0.0 or not math.isfinite(det):
            return h, a, n, abs(r1) / w_ref, MAX_ITER
        du = -(r1 * j22 - r2 * j12) / det
        dA = -(j11 * r2 - j21 * r1) / det
        du = min(max(du, -2.3), 2.3)
        lam = 1.0
        accepted = False
        for _ in range(7):
            h_new = min(max(film_of(film_coordinate(h, h_lin) + lam * du, h_lin), h_floor), h_ceil)
            a_new = min(max(a + lam * dA, 0.0), a_max)
            evaluate(h_new, MODE_INLET, 0.0, a_new, par, tx, tf, face, cum, res)
            n += 1
            r1n = res[R_W] - w_applied
            r2n = res[R_QA] - q_target
            norm_new = abs(r1n) / w_ref + abs(r2n) / (abs(q_target) + 1e-30)
            if norm_new < norm or (abs(r1n) <= rtol * w_ref and abs(r2n) <= tol_q):
                accepted = True
                break
            lam *= 0.5
        if not accepted:
            return h_new, a_new, n, abs(r1n) / w_ref, MAX_ITER
        if a_new == a_max and a == a_max and dA > 0.0 and r2n > 0.0:
            return h_new, a_new, n, abs(r1n) / w_ref, PINNED_INNER  # innermost inlet takes too much
        if (a_new == 0.0 and a == 0.0 and dA < 0.0) or (a_new == a_max and a == a_max and dA > 0.0):
            return h_new, a_new, n, abs(r1n) / w_ref, MAX_ITER  # pinned at an end: caller decides
        h, a, r1, r2, norm = h_new, a_new, r1n, r2n, norm_new
    return h, a, n, abs(r1) / w_ref, MAX_ITER
