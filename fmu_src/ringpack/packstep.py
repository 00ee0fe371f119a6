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
from collections import namedtuple

from ._jit import njit
from .forcebalance import CONVERGED
from .content import film_content
from .film import R_A, R_B
from .reynolds import H_CEIL
from .liner import liner_temperature, put, ring_edges, take
from .masscons import W_GC, W_HIST, solve_ring_mc
from .ring import (O_AFRAC, O_COLLAPSED, O_H0, O_HFLOOD, O_QA, O_QB, O_REGIME, O_STARVED, REGIME_ACCUMULATING,
                   REGIME_ASPERITY, REGIME_COLLAPSED, REGIME_CONSUMING, REGIME_FLOODED, REGIME_STARVED,
                   FilmStart, KernelArrays, RingLoad, RingShape, solve_ring_kernel)
from .viscosity import walther_dynamic


# ---- the named containers of the compiled step ------------------------------------------------------------
# (numba passes a named tuple of arrays and scalars by value: no copies of the arrays, no cost per field)

#: One step of the pack: ``direction`` the sliding direction (+1: the rings' top edges lead, upstroke toward
#: TDC) [-], ``u`` the sliding speed at the step's midpoint [m/s], ``dt`` [s], ``squeeze`` the coefficients
#: (c0, c1, c2) of :func:`squeeze_coefficients` [1/s], ``y_top_old``, ``y_top_mid``, ``y_top_new`` the rings'
#: top edges at its start, midpoint and end (liner coordinate from TDC, downward) [m], ``u_end`` the sliding
#: speed at its end [m/s] (read only by the film that carries its content by BDF2, solved there; the
#: midpoint's speed for the other films).
Travel = namedtuple("Travel", "direction u dt squeeze y_top_old y_top_mid y_top_new u_end")

#: The pack's rings, one row each: ``offsets`` top edge below the piston's reference [m], ``widths`` [m],
#: ``xh0s`` where the film is taken as h0, a fraction of the width [-], ``p_spring`` the ring's own pressure
#: on the liner [Pa], and the film kernels' tables (:class:`ringpack.ring.RingKernel`): ``pars``,
#: ``tx2d``/``tf2d`` (``ntab`` points each: the tabulated face), ``faces`` (the face grid), ``cums``.
RingSet = namedtuple("RingSet", "offsets widths xh0s p_spring pars tx2d tf2d ntab faces cums")

#: What loads the rings over a step: the gas above and below each ring [Pa], the liner temperature at the
#: top ring's TDC position ``t_top`` [K] and its rise ``dt_liner`` [K] over the stroke ``stroke`` [m] from
#: ``z1`` [m], the viscosity rule ``visc`` = (eta_fixed [Pa s], Walther C1, C2, density [kg/m³]), and whether
#: the supply is flooded (the inlet at the leading edge, the supply books the difference).
Loads = namedtuple("Loads", "p_above p_below t_top dt_liner z1 stroke visc flooded_supply")

#: The liner oil film (:mod:`ringpack.liner`): ``h`` its thickness per cell [m], ``edges`` the cells' edges
#: (liner coordinate from TDC, downward) [m].
LinerFilm = namedtuple("LinerFilm", "h edges")

#: What persists per ring between steps (n values each; updated in place): the oil in front ``v_acc``, under
#: the ring ``v_under`` and left behind so far ``v_passed`` [m³/m]; the last three films ``h0``, ``h0_old``,
#: ``h0_older`` [m] and starved inlets ``a_frac``, ``a_prev``, ``a_older`` [-]; ``h_flood`` (2, n) the last
#: two flooded films [m]; ``deposit`` (2, n) the last film laid behind and where (its band's midpoint) [m].
RingState = namedtuple("RingState", "v_acc v_under v_passed h0 h0_old h0_older a_frac a_prev a_older h_flood "
                                    "deposit")

#: How the rings are solved: ``tol`` the force balance's :class:`ringpack.ring.Tolerances`, and ``bounded``:
#: the store under a ring kept within its film's content.
Solver = namedtuple("Solver", "tol bounded")

#: Work arrays, one row per ring: the film solutions ``ress``, the ring outputs ``outs`` (``ring.O_*``), the
#: mass-conserving film's ``wss``, and ``info``, the failure report of :func:`ringpack.packloop.advance_rows`;
#: ``undo`` a state buffer and ``flags`` (n) the starved flags, kept while a change between starved and fed
#: is located (:func:`ringpack.packloop.advance_located`).
Work = namedtuple("Work", "ress wss outs info undo flags")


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


@njit(inline="always")
def _shape(rings, k):
    """Ring ``k`` as the ring kernels take it (:class:`ringpack.ring.RingShape`)."""
    return RingShape(rings.p_spring[k], rings.widths[k], rings.xh0s[k])


@njit(inline="always")
def _arrays(rings, k, work_k):
    """Ring ``k``'s kernel arrays with its work array ``work_k`` (:class:`ringpack.ring.KernelArrays`)."""
    m = rings.ntab[k]
    return KernelArrays(rings.pars[k], rings.tx2d[k, :m], rings.tf2d[k, :m], rings.faces[k], rings.cums[k], work_k)


@njit(inline="always")
def _sweep(k, travel, rings, loads, liner, v_acc, at_end):
    """Ring k's leading edge takes the liner oil it sweeps: ``(trail0, trail1, v_acc before, V_avail, η)``.

    The trailing edge's band [m], the oil in front before the step and all
    there is for it (accumulated + swept) [m³/m], the viscosity at the ring's
    midpoint position, or with ``at_end`` at its position at the step's end
    (fixed, or Walther at the liner temperature) [Pa s].
    """
    lead0, trail0 = ring_edges(travel.y_top_old[k], rings.widths[k], travel.direction)
    lead1, trail1 = ring_edges(travel.y_top_new[k], rings.widths[k], travel.direction)
    v_acc_before = v_acc[k]
    v_avail = v_acc[k] + take(liner.h, liner.edges, lead0, lead1)
    visc = loads.visc
    if visc[0] > 0.0:
        eta = visc[0]
    else:
        y = travel.y_top_new[k] if at_end else travel.y_top_mid[k]
        eta = walther_dynamic(liner_temperature(y, loads.z1, loads.stroke, loads.t_top,
                                                loads.dt_liner), visc[1], visc[2], visc[3])
    return trail0, trail1, v_acc_before, v_avail, eta


#: Largest ratio of a step to the one before for which the content is stepped by BDF2 (variable-step
#: BDF2 is zero-stable below 1 + √2); a longer step, the first step, the first after a reversal, and a
#: step whose history would ask more oil than is in front of the ring or make a node's start negative
#: are backward Euler steps.
BDF2_MAX_RATIO = 2.0
#: The content block of a ring in the state buffer: its content (nx nodes), the content one step before
#: (nx), then (``H_*``) the oil that went in over the last step [m³/m], that step [s] and the direction
#: it moved in (0: no step yet).
H_IN, H_DT, H_DIR = 0, 1, 2
N_HIST = 3


@njit
def ring_loop_mc(travel, rings, loads, liner, state, solver, books, work, content, bdf2):
    """:func:`ring_loop` with the film that carries its content (``[numerics] film = "mass_conserving"``).

    Each ring's film is :func:`ringpack.masscons.solve_ring_mc`; ``content``
    (n, 2 nx + :data:`N_HIST`) per ring the oil per face node in the ring
    frame, the same one step before, and the last step's history (``H_*``),
    updated in place; ``work.wss`` its work arrays. The film takes its oil
    from the bank in front (never more than arrives), leaves what flows out
    of its trailing edge on the band that edge swept, and the store under the
    ring is the sum of its content, exactly. Returns the index of a ring that
    failed, or -1.

    Time integration (physics.md, "A film that carries its content"): with
    ``bdf2`` the variable-step BDF2, second order: with ω = Δt/Δt_prev,
    β = (1 + ω)/(1 + 2ω), γ = ω²/(1 + 2ω) the node balances are backward
    Euler's over β Δt from Ĉ = (1 + γ) C_n − γ C_{n−1}, so one solver serves
    both; the film takes X_in = β Δt q_in + γ X_in,prev (the supply the
    solver sees is (V_avail − γ X_in,prev)/(β Δt)) and leaves X_out =
    X_in − ΔΣC (= β Δt q_out + γ X_out,prev to rounding). Everything is taken
    at the step's end: the sliding speed ``travel.u_end``, the start of the
    force balance extrapolated from the last two films, the content the
    cavities' gas is taken from likewise, C_n + ω (C_n − C_{n−1})
    (:func:`ringpack.masscons.cavity_pressures`). Where
    :data:`BDF2_MAX_RATIO` says, and without ``bdf2`` (``film =
    "mass_conserving_euler"``: the first-order scheme as it was, at the
    step's midpoint speed), backward Euler.
    """
    n = rings.widths.shape[0]
    dt = travel.dt
    v_acc = state.v_acc
    tol = solver.tol
    for i in range(n):
        k = i if travel.direction > 0 else n - 1 - i
        trail0, trail1, v_acc_before, v_avail, eta = _sweep(k, travel, rings, loads, liner, v_acc, bdf2)
        out = work.outs[k]
        row = content[k]
        nx = (row.shape[0] - N_HIST) // 2
        cur = row[:nx]
        hist = row[2 * nx:]
        body = work.wss[k][W_HIST]
        beta, gamma, omega = 1.0, 0.0, 0.0
        h_start = state.h0[k]
        if bdf2 and dt > 0.0 and hist[H_DT] > 0.0 and hist[H_DIR] == travel.direction:
            omega = dt / hist[H_DT]
            if omega <= BDF2_MAX_RATIO:
                beta = (1.0 + omega) / (1.0 + 2.0 * omega)
                gamma = omega * omega / (1.0 + 2.0 * omega)
                if state.h0_old[k] > 0.0:
                    h_start = state.h0[k] + omega * (state.h0[k] - state.h0_old[k])
        total_old = 0.0
        for j in range(nx):
            total_old += cur[j]
            body[j] = cur[j]
        if gamma > 0.0:
            ok = loads.flooded_supply or v_avail >= gamma * hist[H_IN]
            for j in range(nx):
                body[j] = (1.0 + gamma) * cur[j] - gamma * row[nx + j]
                ok = ok and body[j] >= 0.0
            if not ok:
                beta, gamma = 1.0, 0.0
                for j in range(nx):
                    body[j] = cur[j]
        # the cavities' gas from the content extrapolated to the step's end (as h_start): second order
        gas = work.wss[k][W_GC]
        for j in range(nx):
            gas[j] = max(cur[j] + omega * (cur[j] - row[nx + j]), 0.0) if gamma > 0.0 else cur[j]
        dt_eff = beta * dt if dt > 0.0 else 1e-12
        load = RingLoad(travel.u_end if bdf2 else travel.u, travel.direction, eta, loads.p_above[k],
                        loads.p_below[k], v_avail - gamma * hist[H_IN], dt_eff, loads.flooded_supply)
        status = solve_ring_mc(body, gas, load, h_start, _shape(rings, k), tol, _arrays(rings, k, work.wss[k]), out)
        if status != 0 or not (math.isfinite(out[O_H0]) and math.isfinite(out[O_QA]) and math.isfinite(out[O_QB])):
            return k
        v_taken = out[O_QA] * (beta * dt) + gamma * hist[H_IN]
        if loads.flooded_supply:
            books[0] += v_taken - v_avail
            v_avail = v_taken
        v_acc[k] = v_avail - v_taken
        total = 0.0
        for j in range(nx):
            row[nx + j] = cur[j]
            cur[j] = body[j]
            total += body[j]
        if bdf2:   # what left at the trailing edge: the rest of the change (the budget closes to rounding)
            v_dep = max(v_taken - (total - total_old), 0.0)
        else:
            v_dep = max(out[O_QB], 0.0) * dt
        hist[H_IN] = v_taken
        hist[H_DT] = dt
        hist[H_DIR] = travel.direction
        state.v_under[k] = total
        _book_ring(k, out, state, liner, v_acc_before, trail0, trail1, v_dep)
    return -1


@njit
def ring_loop(travel, rings, loads, liner, state, solver, books, work):
    """Step every ring of the pack over [t, t + dt]; returns the index of a ring that failed, or -1.

    Every ring is solved once, at the step's midpoint (physics.md §6, time
    integration): ``travel.u`` is the sliding speed there, the liner
    temperature is taken at the ring's midpoint position ``travel.y_top_mid``,
    the squeeze rate comes from ``travel.squeeze`` = (c0, c1, c2) of
    :func:`squeeze_coefficients` applied to the films ``state.h0`` (last
    evaluation) and ``state.h0_old`` (the one before), while the bands the
    edges sweep run from ``travel.y_top_old`` to ``travel.y_top_new`` and the
    volumes moved are the midpoint fluxes times ``travel.dt``. So the swept
    band, the film flux and the booking belong to the same interval and the
    transported volumes are second order in the step.

    The viscosity follows ``loads.visc`` (:class:`Loads`). With
    ``loads.flooded_supply`` the ring's inlet stays at its leading edge: the
    liner oil it sweeps goes to the supply and the film draws what it passes
    from it, so ``books[0]`` (the net volume the supply gave [m³/m]) grows by
    ``q* dt - V_swept``; ``books[1]`` (set to 0 by the caller) sums what the
    films' solutions hold beyond the store under each ring. With
    ``solver.bounded`` (outside ``thesis_mode``) the store under a ring is kept
    within [0, its film's content] (:mod:`ringpack.content`). ``liner.h``, every
    array of ``state`` (:class:`RingState`), ``books`` and ``work.outs`` are
    updated in place; row k of ``work.outs`` holds ring k's solution
    (``ring.O_*``, ``O_REGIME`` the regime code of :mod:`ringpack.ring`).

    :func:`ring_loop_mc` is the same loop with the film that carries its content.
    """
    c0, c1, c2 = travel.squeeze[0], travel.squeeze[1], travel.squeeze[2]
    n = rings.widths.shape[0]
    dt = travel.dt
    tol = solver.tol
    v_acc, v_under = state.v_acc, state.v_under
    h0, h0_old, a_frac, a_prev, a_older = state.h0, state.h0_old, state.a_frac, state.a_prev, state.a_older
    for i in range(n):
        k = i if travel.direction > 0 else n - 1 - i
        trail0, trail1, v_acc_before, v_avail, eta = _sweep(k, travel, rings, loads, liner, v_acc, False)
        out = work.outs[k]
        # the starved Newton starts extrapolated from the last steps while they were starved:
        # quadratic from three, linear from two
        a_start = a_frac[k]
        h_starved = 0.0
        if 0.0 < a_start < 1.0 and a_prev[k] > 0.0:  # (a_start = 1: empty film, kept as a flag)
            if 0.0 < a_older[k] < 1.0:
                a_start = min(max(3.0 * (a_start - a_prev[k]) + a_older[k], 1e-6), 1.0 - 1e-6)
                h_starved = extrapolate3(h0[k], h0_old[k], state.h0_older[k])
            else:
                a_start = min(max(2.0 * a_start - a_prev[k], 1e-6), 1.0 - 1e-6)
                h_starved = extrapolate(h0[k], h0_old[k])
        a_older[k] = a_prev[k]
        a_prev[k] = a_frac[k]
        # a ring that stood collapsed at its groove clearance has no film to squeeze: it is solved without
        # the squeeze history (quasi-static), so it returns to the liner as soon as its gas no longer holds
        # it off, and its history restarts from the film it returns to (below)
        returning = h0[k] >= rings.pars[k][H_CEIL]
        sv0, sv1 = (0.0, 0.0) if returning else (c1 * h0[k] + c2 * h0_old[k], c0)
        load = RingLoad(travel.u, travel.direction, eta, loads.p_above[k], loads.p_below[k], v_avail, dt,
                        loads.flooded_supply)
        start = FilmStart(h0[k], sv0, sv1, a_start, extrapolate(state.h_flood[0, k], state.h_flood[1, k]),
                          h_starved)
        kern = _arrays(rings, k, work.ress[k])
        status = solve_ring_kernel(load, start, _shape(rings, k), tol, kern, out)
        if status != CONVERGED or not (math.isfinite(out[O_H0]) and math.isfinite(out[O_QA])
                                       and math.isfinite(out[O_QB])):
            return k
        # the oil the film takes: its inlet flux, and never more than arrived (a starved film takes
        # what arrives to the search tolerance; what it does not take stays in the bank in front)
        if out[O_STARVED] > 0.5:
            v_taken = min(out[O_QA] * dt, v_avail)
        elif loads.flooded_supply:
            v_taken = out[O_QA] * dt
            books[0] += v_taken - v_avail  # the supply makes up the difference (either sign)
            v_avail = v_taken
        else:
            v_taken = out[O_QA] * dt
        v_acc[k] = v_avail - v_taken
        if solver.bounded and v_under[k] + v_taken < 0.0:
            # a film flowing back out of its inlet gives at most what it holds; the bank gets back only that
            v_acc[k] += v_under[k] + v_taken
            v_taken = -v_under[k]
        # the Reynolds outflow, while the store under the ring lasts
        v_dep = min(max(out[O_QB], 0.0) * dt, max(v_under[k] + v_taken, 0.0))
        v_under[k] += v_taken - v_dep
        if solver.bounded:
            # the store under the ring is oil the film holds: what the film cannot hold (ringpack.content)
            # leaves it at the trailing edge with the outflow; books[1]: what the films lack
            res = kern.work
            v_film = film_content(res[R_A], res[R_B], out[O_H0], kern.par, kern.tx, kern.tf,
                                  kern.face) if out[O_COLLAPSED] < 0.5 else 0.0
            if v_under[k] > v_film:
                v_dep += v_under[k] - v_film
                v_under[k] = v_film
            books[1] += v_film - v_under[k]
        _book_ring(k, out, state, liner, v_acc_before, trail0, trail1, v_dep)
        if returning and out[O_COLLAPSED] < 0.5:
            state.h0_old[k] = state.h0_older[k] = state.h0[k]
    return -1


@njit(inline="always")
def _book_ring(k, out, state, liner, v_acc_before, trail0, trail1, v_dep):
    """Ring k after its solve: its regime, the film it leaves on the band its trailing edge swept, its history."""
    v_acc, deposit = state.v_acc, state.deposit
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
    put(liner.h, liner.edges, trail0, trail1, v_dep, slope)
    state.v_passed[k] += v_dep
    deposit[0, k] = h_dep
    deposit[1, k] = y_mid if length > 0.0 else 0.0
    state.h0_older[k] = state.h0_old[k]
    state.h0_old[k] = state.h0[k]
    state.h0[k] = out[O_H0]
    state.a_frac[k] = out[O_AFRAC]
    if out[O_HFLOOD] > 0.0:  # a flooded solve was made this step: shift the history
        state.h_flood[1, k] = state.h_flood[0, k]
        state.h_flood[0, k] = out[O_HFLOOD]
