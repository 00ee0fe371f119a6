"""The pack's inner loop over its rings, compiled: sweep, solve, book, deposit.

Called once per step (or part of a step split at a dead centre) by the compiled
step loop (:func:`ringpack.packloop.advance_rows`); the rings are
processed in the order they meet the oil (top ring first when oil enters at the
top edges). Per ring (physics.md §6, §10): the leading edge takes up the liner
oil it sweeps (:func:`ringpack.liner.take`), the ring solves its force balance
with flooded/starved mass conservation (:func:`ringpack.ring.solve_ring_kernel`),
the volumes are booked, and the trailing edge leaves its outlet film on the band
it swept (:func:`ringpack.liner.put`). The caller passes copies of the state
arrays and commits them only when every ring has converged.
"""
from __future__ import annotations

import math

from ._jit import njit
from .forcebalance import CONVERGED
from .content import film_content
from .film import R_A, R_B
from .liner import liner_temperature, put, take
from .masscons import solve_ring_mc
from .ring import (O_AFRAC, O_COLLAPSED, O_H0, O_HFLOOD, O_QA, O_QB, O_REGIME, O_STARVED, REGIME_ACCUMULATING,
                   REGIME_ASPERITY, REGIME_COLLAPSED, REGIME_CONSUMING, REGIME_FLOODED, REGIME_STARVED,
                   solve_ring_kernel)
from .viscosity import walther_dynamic


@njit
def extrapolate(h1, h2):
    """Next film from the last two, h1 then h2 before it [m]; 0 (unknown) if h1 is.

    Log-linear ``h1²/h2`` within [h1/2, 2 h1] for positive films; linear
    ``2 h1 - h2`` when either is ≤ 0 (heavy contact); h1 if h2 is unknown (0).
    """
    if h1 == 0.0 or h2 == 0.0:
        return h1
    if h1 < 0.0 or h2 < 0.0:
        return 2.0 * h1 - h2
    return min(max(h1 * h1 / h2, 0.5 * h1), 2.0 * h1)


@njit
def extrapolate3(h1, h2, h3):
    """Next film from the last three, h1 newest [m]: quadratic in ln h, ``h1³ h3 / h2³``.

    Within [h1/2, 2 h1], like :func:`extrapolate`, which it falls back to when
    a film is ≤ 0 (heavy contact) or unknown (0). For a film smooth in time
    its error is O(Δt³) against O(Δt²) of the linear one: the starved ring's
    joint Newton (:func:`ringpack.forcebalance.starved_newton`) then
    converges with one step more often (physics.md, Convergence).
    """
    if h1 <= 0.0 or h2 <= 0.0 or h3 <= 0.0:
        return extrapolate(h1, h2)
    r = h1 / h2
    return min(max(h1 * r * r * (h3 / h2), 0.5 * h1), 2.0 * h1)


@njit
def squeeze_coefficients(spacing, spacing_prev):
    """Coefficients ``(c0, c1, c2)`` of the squeeze rate ``dh0/dt ≈ c0 h_new + c1 h_last + c2 h_before``. [1/s]

    The film is evaluated once per step, at the step's midpoint; ``spacing`` is
    the time from the last evaluation to this one and ``spacing_prev`` the time
    between the two before (0 when there is none). Variable-step BDF2
    (second order, L-stable, so the stiff squeeze film near the dead centres
    does not ring) with ``ω = spacing/spacing_prev``::

        dh0/dt ≈ [(1+2ω)/(1+ω) h_new - (1+ω) h_last + ω²/(1+ω) h_before] / spacing

    when ``0.25 <= ω <= 2`` (inside the zero-stable range ω < 1 + √2), else
    BDF1 ``(h_new - h_last)/spacing`` (the first step, or after a jump in the
    step size). ``spacing = 0`` (no time passes): all zero.

    References
    ----------
    E. Hairer, G. Wanner, *Solving Ordinary Differential Equations II*, §III.5
    (variable-step BDF).
    """
    if spacing <= 0.0:
        return 0.0, 0.0, 0.0
    if spacing_prev > 0.0:
        w = spacing / spacing_prev
        if 0.25 <= w <= 2.0:
            return ((1.0 + 2.0 * w) / (1.0 + w) / spacing, -(1.0 + w) / spacing,
                    w * w / (1.0 + w) / spacing)
    return 1.0 / spacing, -1.0 / spacing, 0.0


@njit
def ring_loop(direction, u, dt, squeeze, y_top_old, y_top_mid, y_top_new, widths, xh0s, p_spring, p_above,
              p_below, t_top, dt_liner, z1, stroke, visc, flooded_supply, bounded, liner, y0, dy, v_acc, v_under,
              v_passed, books, h0, h0_old, h0_older, a_frac, a_prev, a_older, h_flood, deposit, h0_tol, rtol, max_iter, pars,
              tx2d, tf2d, ntab, faces, cums, ress, outs, mass_conserving, content, wss):
    """Step every ring of the pack over [t, t + dt]; returns the index of a ring that failed, or -1.

    Every ring is solved once, at the step's midpoint (physics.md §6, time
    integration): ``u`` is the sliding speed there, the liner temperature is
    taken at the ring's midpoint position ``y_top_mid``, the squeeze rate comes
    from ``squeeze`` = (c0, c1, c2) of :func:`squeeze_coefficients` applied to
    the films ``h0`` (last evaluation) and ``h0_old`` (the one before), while
    the bands the edges sweep run from ``y_top_old`` to ``y_top_new`` and the
    volumes moved are the midpoint fluxes times ``dt``. So the swept band, the
    film flux and the booking belong to the same interval and the transported
    volumes are second order in the step.

    ``visc`` = (eta_fixed, C1, C2, density): a fixed viscosity if eta_fixed > 0,
    else Walther at the liner temperature of the ring, linear in the ring's
    travel between ``t_top`` and ``t_top + dt_liner``. With ``flooded_supply``
    the ring's inlet stays at its leading edge: the liner oil it sweeps goes to
    the supply and the film draws what it passes from it, so ``books[0]`` (the
    net volume the supply gave [m³/m]) grows by ``q* dt - V_swept``; ``books[1]``
    (set to 0 by the caller) sums what the films' solutions hold beyond the store
    under each ring. With ``bounded`` (outside ``thesis_mode``) the store under a
    ring is kept within [0, its film's content] (:mod:`ringpack.content`). Arrays
    ``liner``, ``v_acc``, ``v_under``, ``v_passed`` (volume left behind the
    trailing edge so far), ``h0``, ``h0_old``, ``h0_older`` (the last three
    films), ``a_frac``, ``a_prev``, ``a_older`` (the last three inlets, for the
    extrapolated starved Newton start),
    ``h_flood``, ``deposit``, ``books`` and ``outs`` are updated in place; row k
    of ``outs`` holds ring k's solution (``ring.O_*``, ``O_REGIME`` the
    regime code of :mod:`ringpack.ring`).

    With ``mass_conserving`` (``[numerics] film = "mass_conserving"``) each
    ring's film carries its content (:func:`ringpack.masscons.solve_ring_mc`;
    ``content`` (n, nx) the oil per face node, ring frame, updated in place,
    ``wss`` its work arrays): the film takes ``q_in dt`` (never more than
    arrives), leaves ``q_out dt``, and the store under the ring is the sum of
    its content, exactly.
    """
    c0, c1, c2 = squeeze[0], squeeze[1], squeeze[2]
    n = widths.shape[0]
    for i in range(n):
        k = i if direction > 0 else n - 1 - i
        top0 = y_top_old[k]
        top1 = y_top_new[k]
        bot0 = top0 + widths[k]
        bot1 = top1 + widths[k]
        if direction > 0:
            lead0, lead1, trail0, trail1 = top0, top1, bot0, bot1
        else:
            lead0, lead1, trail0, trail1 = bot0, bot1, top0, top1
        v_acc_before = v_acc[k]
        v_avail = v_acc[k] + take(liner, y0, dy, lead0, lead1)
        if visc[0] > 0.0:
            eta = visc[0]
        else:
            eta = walther_dynamic(liner_temperature(y_top_mid[k], z1, stroke, t_top, dt_liner), visc[1], visc[2],
                                  visc[3])
        out = outs[k]
        # the starved Newton starts extrapolated from the last steps while they were starved:
        # quadratic from three, linear from two
        a_start = a_frac[k]
        h_starved = 0.0
        if 0.0 < a_start < 1.0 and a_prev[k] > 0.0:  # (a_start = 1: empty film, kept as a flag)
            if 0.0 < a_older[k] < 1.0:
                a_start = min(max(3.0 * (a_start - a_prev[k]) + a_older[k], 1e-6), 1.0 - 1e-6)
                h_starved = extrapolate3(h0[k], h0_old[k], h0_older[k])
            else:
                a_start = min(max(2.0 * a_start - a_prev[k], 1e-6), 1.0 - 1e-6)
                h_starved = extrapolate(h0[k], h0_old[k])
        a_older[k] = a_prev[k]
        a_prev[k] = a_frac[k]
        if mass_conserving:
            status = solve_ring_mc(content[k], u, direction, eta, p_above[k], p_below[k], p_spring[k], v_avail,
                                   dt if dt > 0.0 else 1e-12, flooded_supply, h0[k], widths[k], xh0s[k], rtol,
                                   max_iter, pars[k], tx2d[k, :ntab[k]], tf2d[k, :ntab[k]], faces[k], cums[k],
                                   wss[k], out)
            if status != 0 or not (math.isfinite(out[O_H0]) and math.isfinite(out[O_QA])
                                   and math.isfinite(out[O_QB])):
                return k
            v_taken = out[O_QA] * dt
            if flooded_supply:
                books[0] += v_taken - v_avail
                v_avail = v_taken
            v_acc[k] = v_avail - v_taken
            v_dep = max(out[O_QB], 0.0) * dt
            total = 0.0
            for j in range(content.shape[1]):
                total += content[k, j]
            v_under[k] = total
            _book_ring(k, out, v_acc, v_acc_before, trail0, trail1, v_dep, liner, y0, dy, v_passed, deposit, h0,
                       h0_old, h0_older, a_frac, h_flood)
            continue
        status = solve_ring_kernel(h0[k], c1 * h0[k] + c2 * h0_old[k], c0, u, direction, eta, p_above[k],
                                   p_below[k], p_spring[k], v_avail, dt, flooded_supply, a_start,
                                   extrapolate(h_flood[0, k], h_flood[1, k]), h_starved, widths[k],
                                   xh0s[k], h0_tol, rtol, max_iter, pars[k],
                                   tx2d[k, :ntab[k]], tf2d[k, :ntab[k]], faces[k], cums[k], ress[k], out)
        if status != CONVERGED or not (math.isfinite(out[O_H0]) and math.isfinite(out[O_QA])
                                       and math.isfinite(out[O_QB])):
            return k
        # the oil the film takes: its inlet flux, and never more than arrived (a starved film takes
        # what arrives to the search tolerance; what it does not take stays in the bank in front)
        if out[O_STARVED] > 0.5:
            v_taken = min(out[O_QA] * dt, v_avail)
        elif flooded_supply:
            v_taken = out[O_QA] * dt
            books[0] += v_taken - v_avail  # the supply makes up the difference (either sign)
            v_avail = v_taken
        else:
            v_taken = out[O_QA] * dt
        v_acc[k] = v_avail - v_taken
        if bounded and v_under[k] + v_taken < 0.0:
            # a film flowing back out of its inlet gives at most what it holds; the bank gets back only that
            v_acc[k] += v_under[k] + v_taken
            v_taken = -v_under[k]
        # the Reynolds outflow, while the store under the ring lasts
        v_dep = min(max(out[O_QB], 0.0) * dt, max(v_under[k] + v_taken, 0.0))
        v_under[k] += v_taken - v_dep
        if bounded:
            # the store under the ring is oil the film holds: what the film cannot hold (ringpack.content)
            # leaves it at the trailing edge with the outflow; books[1]: what the films lack
            res = ress[k]
            v_film = film_content(res[R_A], res[R_B], out[O_H0], pars[k], tx2d[k, :ntab[k]], tf2d[k, :ntab[k]],
                                  faces[k]) if out[O_COLLAPSED] < 0.5 else 0.0
            if v_under[k] > v_film:
                v_dep += v_under[k] - v_film
                v_under[k] = v_film
            books[1] += v_film - v_under[k]
        _book_ring(k, out, v_acc, v_acc_before, trail0, trail1, v_dep, liner, y0, dy, v_passed, deposit, h0, h0_old,
                   h0_older, a_frac, h_flood)
    return -1


@njit(inline="always")
def _book_ring(k, out, v_acc, v_acc_before, trail0, trail1, v_dep, liner, y0, dy, v_passed, deposit, h0, h0_old,
               h0_older, a_frac, h_flood):
    """Ring k after its solve: its regime, the film it leaves on the band its trailing edge swept, its history."""
    if out[O_COLLAPSED] > 0.5:
        out[O_REGIME] = REGIME_COLLAPSED
    elif out[O_REGIME] != REGIME_ASPERITY:
        if out[O_STARVED] > 0.5:
            out[O_REGIME] = REGIME_STARVED
        elif v_acc[k] > v_acc_before:
            out[O_REGIME] = REGIME_ACCUMULATING
        elif v_acc[k] < v_acc_before:
            out[O_REGIME] = REGIME_CONSUMING
        else:
            out[O_REGIME] = REGIME_FLOODED
    # the film left behind varies linearly along the band, from the last deposit's film
    length = abs(trail1 - trail0)
    y_mid = 0.5 * (trail0 + trail1)
    h_dep = v_dep / length if length > 0.0 else 0.0
    slope = 0.0
    if deposit[1, k] != 0.0 and y_mid != deposit[1, k] and length > 0.0:
        slope = (h_dep - deposit[0, k]) / (y_mid - deposit[1, k])
    put(liner, y0, dy, trail0, trail1, v_dep, slope)
    v_passed[k] += v_dep
    deposit[0, k] = h_dep
    deposit[1, k] = y_mid if length > 0.0 else 0.0
    h0_older[k] = h0_old[k]
    h0_old[k] = h0[k]
    h0[k] = out[O_H0]
    a_frac[k] = out[O_AFRAC]
    if out[O_HFLOOD] > 0.0:  # a flooded solve was made this step: shift the history
        h_flood[1, k] = h_flood[0, k]
        h_flood[0, k] = out[O_HFLOOD]
