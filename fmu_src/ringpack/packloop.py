"""The pack's compiled step loop: many steps in one call, over preallocated state buffers.

:meth:`ringpack.pack.PackSimulator.advance` and the FMU's communication step
come here once: :func:`advance_rows` takes a table of steps (one row each:
start angle, crank speed, duration, liner temperatures, lubricator flow, the
gas pressures of every ring), and for each step splits it at a dead centre it
contains, books the accumulated oil at a reversal, injects, runs the rings
(:func:`ringpack.packstep.ring_loop`), evaporates the film above the top ring
when the pack file asks for it (:func:`ringpack.evaporation.evaporate_exposed`)
and assembles the ring outputs, all in compiled code. Python touches the call once.

State buffers. The state of a simulator is one float64 vector (layout below:
scalars, per-ring rows, the ring outputs of the last internal step, the liner
cells). A simulator keeps three (``bufs``, shape (3, size)); a call reads the
committed one (``src``) and writes every step into one of the other two,
alternately, copying its source first, so the source of a call is never
written: a failed step leaves the state after the last step that succeeded in
one buffer and the call's start in another, and nothing half done is kept
(physics.md §6; the retries of :class:`~ringpack.pack.PackSimulator`).

The arithmetic is that of the Python step it replaces (same operations in the
same order), so results are the same to the last bit.
"""
from __future__ import annotations

import math

import numpy as np

from ._jit import njit
from .evaporation import evaporate_exposed
from .kinematics import position_of, root_argument, velocity_of
from .liner import inject_triangle, land_injection, lay_bank, put_back
from .reynolds import film_shape
from .packstep import (LinerFilm, Loads, RingState, Solver, Travel, ring_loop, ring_loop_mc,
                       squeeze_coefficients)
from .ring import (O_FASP, O_FOIL, O_HA, O_HB, O_HGAP, O_HOUT, O_H0, O_IT, O_PMAX, O_REGIME, O_REL, O_STARVED,
                   O_WASP, O_WOIL, O_XEND, O_XIN, Tolerances)

# ---- layout of a state buffer ----------------------------------------------------------------
#: scalars, in this order at the start of the buffer
#: (the last two are not PackState fields: whether the ring outputs are set, and the content nodes per ring)
SCALARS = ("step", "time", "crank_angle", "direction", "started", "eval_lag", "eval_gap", "v_consumed",
           "v_drained", "v_injected", "v_supplied", "v_initial", "e_fric", "retries", "v_short", "v_evaporated",
           "has_outputs", "content_nodes")
(S_STEP, S_TIME, S_ANGLE, S_DIR, S_STARTED, S_LAG, S_GAP, S_CONS, S_DRAIN, S_INJ, S_SUPP, S_INIT, S_EFRIC,
 S_RETRIES, S_SHORT, S_EVAP, S_HASOUT, S_NCONT) = range(len(SCALARS))
N_STATE_SCALARS = len(SCALARS) - 2  #: the scalars that are PackState fields
NS = len(SCALARS)
#: per-ring rows (n values each) after the scalars; (name, rows): h_flood and deposit have two
RING_ROWS = (("h0", 1), ("h0_old", 1), ("v_acc", 1), ("v_under", 1), ("v_passed", 1), ("a_frac", 1),
             ("a_prev", 1), ("h_flood", 2), ("deposit", 2), ("y_top", 1), ("h0_older", 1), ("a_older", 1))
(R_H0, R_H0OLD, R_VACC, R_VUNDER, R_VPASSED, R_AFRAC, R_APREV, R_HFLOOD, R_DEPOSIT, R_YTOP, R_H0OLDER,
 R_AOLDER) = (0, 1, 2, 3, 4, 5, 6, 7, 9, 11, 12, 13)
N_RING_ROWS = 14
#: ring outputs of the last internal step (RING_OUTPUTS order), n rows of N_RING_OUT
N_RING_OUT = 20
(RO_FOIL, RO_FASP, RO_F, RO_P, RO_VACC, RO_VPASSED, RO_STARVED) = (10, 11, 12, 13, 14, 15, 16)
#: pack outputs (PACK_OUTPUTS order) of :func:`output_vector`
N_PACK_OUT = 12

# columns of a step row of :func:`advance_rows`, then p_above[n], p_below[n]
C_THETA, C_OMEGA, C_DT, C_TTOP, C_TBOT, C_QINJ = range(6)
N_ROW_FIXED = 6
# geometry vector ``geo``
# (then the evaporation of the exposed liner film, ringpack.evaporation: on (1) or off (0), k_g [m/s],
# M [kg/mol], T_b [K], enthalpy [J/mol]; then, from G_EDGES, the liner grid's n + 1 cell edges [m])
(G_R, G_L, G_CIRC, G_STROKE, G_QUILL_Y, G_QUILL_W, G_THESIS, G_FLOODED, G_MASSCONS, G_EVAP, G_KG,
 G_MOLAR, G_TB, G_DH) = range(14)
N_GEO = 14
G_EDGES = N_GEO
# numerics vector ``numerics`` of :func:`advance_rows`: force rtol, iteration cap, dead-centre window [rad], the
# largest step in it [rad], window after a dead centre [rad], its first step [rad], growth ratio, the step to
# which a change between starved and fed is located [rad]
U_RTOL, U_MAX_IT, U_DC_WINDOW, U_DC_STEP, U_REV_WINDOW, U_REV_STEP, U_REV_RATIO, U_SWITCH = range(8)
# failure report ``info``: step row, ring (0-based), crank angle, residual, iterations, buffer after the last success
I_ROW, I_RING, I_ANGLE, I_RESIDUAL, I_ITER, I_BUFFER = range(6)
N_INFO = 6

_SPLIT_MIN = 0.01     # a dead centre closer than this fraction to a step's end is left at that end


def buffer_size(n_rings: int, n_cells: int, content_nodes: int = 0) -> int:
    """Length of a state buffer for ``n_rings`` rings, ``n_cells`` liner cells and ``content_nodes`` per ring. [-]

    The content of the mass-conserving films (:mod:`ringpack.masscons`; 0 nodes
    with the Reynolds film) closes the buffer, after the liner.
    """
    return NS + (N_RING_ROWS + N_RING_OUT) * n_rings + n_cells + n_rings * content_nodes


@njit
def _ring_row(buf, n, row, rows=1):
    start = NS + row * n
    return buf[start:start + rows * n]


@njit
def _ring_out(buf, n):
    start = NS + N_RING_ROWS * n
    return buf[start:start + N_RING_OUT * n].reshape((n, N_RING_OUT))


@njit
def _liner(buf, n):
    return buf[NS + (N_RING_ROWS + N_RING_OUT) * n:buf.shape[0] - n * int(buf[S_NCONT])]


@njit
def _content(buf, n):
    """The films' content per ring and face node, (n, content_nodes), ring frame [m³/m]."""
    m = int(buf[S_NCONT])
    return buf[buf.shape[0] - n * m:].reshape((n, m))


# the kinematics' arithmetic, compiled (the same functions the Python path calls)
_position_of = njit(inline="always")(position_of)
_root_argument = njit(inline="always")(root_argument)
_velocity_of = njit(inline="always")(velocity_of)


@njit(inline="always")
def _position(theta, R, L):
    """:func:`ringpack.kinematics.piston_position` (the same arithmetic). [m]"""
    return _position_of(math.cos(theta), math.sqrt(_root_argument(math.sin(theta), R, L)), R, L)


@njit(inline="always")
def _velocity(theta, omega, R, L):
    """:func:`ringpack.kinematics.piston_velocity` (the same arithmetic). [m/s]"""
    s = math.sin(theta)
    return _velocity_of(s, math.cos(theta), math.sqrt(_root_argument(s, R, L)), omega, R)


@njit
def split_fraction(theta0, dtheta):
    """Fraction of the step [θ0, θ0 + Δθ] at which it crosses a dead centre θ = kπ; -1 if none.

    See :func:`ringpack.pack.dead_centre_split` (the Python face of this function).
    """
    if dtheta == 0.0:
        return -1.0
    if dtheta > 0.0:
        lo, hi = theta0, theta0 + dtheta
    else:
        lo, hi = theta0 + dtheta, theta0
    k = math.ceil(lo / math.pi)
    theta_d = k * math.pi
    if not lo < theta_d < hi:
        return -1.0
    frac = (theta_d - theta0) / dtheta
    if frac < _SPLIT_MIN or frac > 1.0 - _SPLIT_MIN:
        return -1.0
    return frac


@njit
def dead_centre_parts(theta0, dtheta, window, max_step):
    """Equal parts a step [θ0, θ0 + Δθ] is cut into so that near a dead centre no part exceeds ``max_step``. [-]

    1 unless the step comes within ``window`` [rad] of a dead centre θ = kπ
    (or ``window`` is 0); then ``ceil(|Δθ| / max_step)`` (physics.md §6: the
    oil booked at a reversal converges only with about 0.125° steps there).
    """
    if window <= 0.0 or dtheta == 0.0:
        return 1
    span = abs(dtheta)
    if span <= max_step:
        return 1
    lo = min(theta0, theta0 + dtheta)
    hi = max(theta0, theta0 + dtheta)
    k = math.floor(lo / math.pi)   # the dead centres either side of lo: k pi <= lo < (k + 1) pi
    contains = (k + 1) * math.pi <= hi
    if not contains and min(lo - k * math.pi, (k + 1) * math.pi - hi) >= window:
        return 1
    return int(math.ceil(span / max_step * (1.0 - 1e-12)))


@njit
def reversal_offset(theta0, dtheta, window):
    """How far [rad] a step [θ0, θ0 + Δθ] starts past a dead centre θ = kπ in its direction of motion; -1 if not in ``window``.

    Δθ > 0 runs ahead, < 0 astern; a start within 1 % of the step short of the
    dead centre counts as at it (offset 0), as in :func:`split_fraction`. -1
    also for a stopped engine (Δθ = 0), ``window`` 0, a start ``window`` [rad]
    or more past the dead centre, or one approaching it.
    """
    if window <= 0.0 or dtheta == 0.0:
        return -1.0
    k = math.floor(theta0 / math.pi + 0.5)   # the nearest dead centre
    behind = (theta0 - k * math.pi) * math.copysign(1.0, dtheta)  # > 0: passed, < 0: ahead
    if behind < -_SPLIT_MIN * abs(dtheta) or behind >= window:
        return -1.0
    return max(behind, 0.0)


@njit
def reversal_step(offset, first_step, ratio):
    """Largest step [rad] at ``offset`` [rad] past a dead centre: ``max(first_step, ratio · offset)``.

    The sliding speed grows from zero in proportion to the angle past the dead
    centre, so a step in proportion to it resolves the same relative change of
    the speed everywhere in the window (a graded mesh: 1/ratio steps of
    ``first_step``, then ln(ratio · window / first_step) / ln(1 + ratio)
    growing ones — 85 in a 1° window at 1/1024° and 1/16, instead of 1024).
    ``ratio`` 0: ``first_step`` everywhere.
    """
    return max(first_step, ratio * offset)


@njit
def _advance_part(buf, n, theta0, omega, dt, row, rings, geo, visc, numerics, work):
    """One step (or part of one) within which the sliding direction does not change, in place on ``buf``.

    ``rings`` and ``work`` are :class:`ringpack.packstep.RingSet` and :class:`~ringpack.packstep.Work`.
    Returns -1, or the index of the ring whose force balance failed (``work.info`` then holds
    the crank angle, residual and iterations).
    """
    offsets, widths, pars = rings.offsets, rings.widths, rings.pars
    tx2d, tf2d, ntab = rings.tx2d, rings.tf2d, rings.ntab
    outs, info = work.outs, work.info
    R, L, circ = geo[G_R], geo[G_L], geo[G_CIRC]
    liner = _liner(buf, n)
    edges = geo[G_EDGES:G_EDGES + liner.shape[0] + 1]
    h0 = _ring_row(buf, n, R_H0)
    h0_old = _ring_row(buf, n, R_H0OLD)
    v_acc = _ring_row(buf, n, R_VACC)
    v_under = _ring_row(buf, n, R_VUNDER)
    v_passed = _ring_row(buf, n, R_VPASSED)
    a_frac = _ring_row(buf, n, R_AFRAC)
    a_prev = _ring_row(buf, n, R_APREV)
    h_flood = _ring_row(buf, n, R_HFLOOD, 2).reshape((2, n))
    deposit = _ring_row(buf, n, R_DEPOSIT, 2).reshape((2, n))
    h0_older = _ring_row(buf, n, R_H0OLDER)
    a_older = _ring_row(buf, n, R_AOLDER)
    y_top = _ring_row(buf, n, R_YTOP)
    theta1 = theta0 + omega * dt
    theta_mid = theta0 + 0.5 * omega * dt
    v = _velocity(theta_mid, omega, R, L)
    u = -v
    direction = buf[S_DIR] if u == 0.0 else math.copysign(1.0, u)
    y_top_old = y_top.copy()
    y_mid = _position(theta_mid, R, L)
    y_new = _position(theta1, R, L)
    y_top_mid = np.empty(n)
    y_top_new = np.empty(n)
    for k in range(n):
        y_top_mid[k] = offsets[k] + y_mid
        y_top_new[k] = offsets[k] + y_new
    thesis = geo[G_THESIS] > 0.5
    reversal = buf[S_STARTED] > 0.5 and direction != buf[S_DIR]
    if reversal:  # dead centre: book the accumulated oil
        for k in range(n):
            vol = v_acc[k]
            if vol == 0.0:
                continue
            # the bank was held in the gap at the ring's leading edge (s = 0 of the last step's flow frame)
            height = max(h0[k], 0.0) + film_shape(0.0, pars[k], tx2d[k, :ntab[k]], tf2d[k, :ntab[k]])
            if buf[S_DIR] > 0:  # end of upstroke (TDC): oil sits on the top side
                if k == 0 or thesis:
                    buf[S_CONS] += vol
                else:
                    lay_bank(liner, edges, y_top_old[k], -1.0, vol, height, y_top_old[k - 1] + widths[k - 1])
            else:  # end of downstroke (BDC): oil sits on the bottom side
                edge = y_top_old[k] + widths[k]
                if k == n - 1 or thesis:
                    buf[S_DRAIN] += vol
                else:
                    lay_bank(liner, edges, edge, 1.0, vol, height, y_top_old[k + 1])
            v_acc[k] = 0.0
    q_inj = row[C_QINJ]
    v_inj = q_inj * dt / circ
    inject_triangle(liner, edges, geo[G_QUILL_Y], geo[G_QUILL_W], v_inj)
    behind = np.zeros(0)
    if not thesis and v_inj > 0.0:
        # the oil lands at an even rate while the rings move: on a ring's face it is that ring's, behind its
        # trailing edge it stays on the liner, put back once the rings have swept (physics.md §10)
        behind = land_injection(liner, edges, geo[G_QUILL_Y], geo[G_QUILL_W], v_inj, y_top_old, y_top_new,
                                widths, direction, v_acc)
    if reversal:
        deposit[:] = 0.0
        # the inlet positions were measured from the former leading edges: start afresh
        a_frac[:] = 0.0
        a_prev[:] = 0.0
        a_older[:] = 0.0
    spacing = buf[S_LAG] + 0.5 * dt
    c0, c1, c2 = squeeze_coefficients(spacing, buf[S_GAP])
    squeeze = np.array([c0, c1, c2])
    books = np.array([buf[S_SUPP], 0.0])
    p_above = row[N_ROW_FIXED:N_ROW_FIXED + n]
    p_below = row[N_ROW_FIXED + n:N_ROW_FIXED + 2 * n]
    t_top = row[C_TTOP]
    bounded = not thesis   # the store under each ring bounded by its film's content (physics.md §6)
    # the film that carries its content by BDF2 is solved at the step's end: the speed there (physics.md)
    mc = geo[G_MASSCONS] > 1.5
    v_end = _velocity(theta1, omega, R, L) if mc else v
    travel = Travel(direction, u, dt, squeeze, y_top_old, y_top_mid, y_top_new, -v_end)
    loads = Loads(p_above, p_below, t_top, row[C_TBOT] - t_top, offsets[0], geo[G_STROKE], visc,
                  geo[G_FLOODED] > 0.5)
    film = LinerFilm(liner, edges)
    state = RingState(v_acc, v_under, v_passed, h0, h0_old, h0_older, a_frac, a_prev, a_older, h_flood, deposit)
    solver = Solver(Tolerances(numerics[U_RTOL], int(numerics[U_MAX_IT])), bounded)
    if geo[G_MASSCONS] > 0.5:   # the film that carries its content (ringpack.masscons)
        failed = ring_loop_mc(travel, rings, loads, film, state, solver, books, work, _content(buf, n), mc)
    else:
        failed = ring_loop(travel, rings, loads, film, state, solver, books, work)
    if failed >= 0:
        info[I_ANGLE] = theta_mid
        info[I_RESIDUAL] = outs[failed, O_REL]
        info[I_ITER] = outs[failed, O_IT]
        return failed
    put_back(liner, edges, behind)
    if geo[G_EVAP] > 0.5:   # the film above the top ring sees the cylinder gas (opt-in: ringpack.evaporation)
        buf[S_EVAP] += evaporate_exposed(liner, edges, y_top_new[0], dt, offsets[0], geo[G_STROKE], t_top,
                                         row[C_TBOT] - t_top, geo[G_KG], geo[G_MOLAR], geo[G_TB], geo[G_DH],
                                         visc[3])
    # ring outputs at the step's midpoint (RING_OUTPUTS order; its end for the film that carries its content);
    # the midpoint power gives E_fric
    ring_out = _ring_out(buf, n)
    # the film that carries its content by BDF2: its power at the step's end, and E_fric by the trapezoid
    # from the last step's (second order, as the midpoint power of the other films)
    trapezoid = mc and buf[S_HASOUT] > 0.5
    p_before = 0.0
    if trapezoid:
        for k in range(n):
            p_before += ring_out[k, RO_P]
    p_total = 0.0
    for k in range(n):
        out = outs[k]
        f_oil = out[O_FOIL] * circ
        f_asp = out[O_FASP] * circ
        f = f_oil + f_asp
        r = ring_out[k]
        r[0] = out[O_H0]
        r[1] = out[O_HGAP]
        r[2] = out[O_HA]
        r[3] = out[O_HB]
        r[4] = out[O_HOUT]
        r[5] = out[O_XIN]
        r[6] = out[O_XEND]
        r[7] = out[O_PMAX]
        r[8] = out[O_WOIL]
        r[9] = out[O_WASP]
        r[RO_FOIL] = f_oil
        r[RO_FASP] = f_asp
        r[RO_F] = f
        r[RO_P] = abs(f * v_end)
        r[RO_VACC] = v_acc[k] * circ
        r[RO_VPASSED] = v_passed[k] * circ
        r[RO_STARVED] = out[O_STARVED]
        r[17] = out[O_REGIME]
        r[18] = out[O_IT]
        r[19] = out[O_REL]
        p_total += r[RO_P]
    for k in range(n):
        y_top[k] = y_top_new[k]
    buf[S_STEP] += 1.0
    buf[S_TIME] = buf[S_TIME] + dt
    buf[S_ANGLE] = theta1
    buf[S_DIR] = direction
    buf[S_STARTED] = 1.0
    buf[S_LAG] = 0.5 * dt
    buf[S_GAP] = spacing
    buf[S_INJ] = buf[S_INJ] + v_inj
    buf[S_SUPP] = books[0]
    buf[S_SHORT] = books[1]
    if trapezoid:
        buf[S_EFRIC] = buf[S_EFRIC] + 0.5 * (p_before + p_total) * dt
    else:
        buf[S_EFRIC] = buf[S_EFRIC] + p_total * dt
    buf[S_HASOUT] = 1.0
    return -1


@njit
def _advance_after(buf, n, theta0, omega, dt, row, rings, geo, visc, numerics, work):
    """:func:`_advance_part` over [θ0, θ0 + ω dt], cut at the graded breakpoints after a dead centre; the failed
    ring or -1.

    ``numerics[U_REV_WINDOW:U_REV_RATIO + 1]`` = (window after a dead centre [rad], first step [rad],
    growth ratio [-]). The
    breakpoints are offsets past the dead centre, the same for every step: g₀ = 0,
    g_{i+1} = g_i + :func:`reversal_step` (g_i), up to the window. A part that starts in the window
    (:func:`reversal_offset`) is cut at those inside it, except those closer than 1 % of the local
    step to its ends, so that the internal steps do not depend on where the importer's steps fall.
    """
    pos = reversal_offset(theta0, omega * dt, numerics[U_REV_WINDOW])
    start = pos
    if pos >= 0.0:
        end = pos + abs(omega * dt)
        speed = abs(omega)
        g = 0.0
        while g < end:
            step = reversal_step(g, numerics[U_REV_STEP], numerics[U_REV_RATIO])
            g += step
            if g >= numerics[U_REV_WINDOW]:
                break
            if start + 0.01 * step < g < end - 0.01 * step:
                failed = _advance_part(buf, n, theta0 + math.copysign(start - pos, omega), omega,
                                       (g - start) / speed, row, rings, geo, visc, numerics, work)
                if failed >= 0:
                    return failed
                start = g
        if start != pos:   # the rest after the last cut (uncut: the part as given, its dt exactly)
            theta0, dt = theta0 + math.copysign(start - pos, omega), (end - start) / speed
    return _advance_part(buf, n, theta0, omega, dt, row, rings, geo, visc, numerics, work)


@njit
def _advance_piece(buf, n, start, omega, dt, row, rings, geo, visc, numerics, work):
    """One part [θ, θ + ω dt]: split at a dead centre it contains (:func:`split_fraction`), graded after one
    (:func:`_advance_after`); the failed ring or -1."""
    frac = split_fraction(start, omega * dt)
    if frac < 0.0:
        return _advance_after(buf, n, start, omega, dt, row, rings, geo, visc, numerics, work)
    failed = _advance_part(buf, n, start, omega, frac * dt, row, rings, geo, visc, numerics, work)
    if failed < 0:
        failed = _advance_after(buf, n, start + frac * omega * dt, omega, (1.0 - frac) * dt, row, rings, geo,
                                visc, numerics, work)
    return failed


@njit(inline="always")
def _keep(buf, n, work):
    """Keep the state and the rings' starved flags before a trial part (``work.undo``, ``work.flags``)."""
    work.undo[:] = buf
    ring_out = _ring_out(buf, n)
    for k in range(n):
        work.flags[k] = ring_out[k, RO_STARVED]


@njit(inline="always")
def _switched(buf, n, work):
    """Whether a ring's starved flag differs from the one kept by :func:`_keep`."""
    ring_out = _ring_out(buf, n)
    for k in range(n):
        if ring_out[k, RO_STARVED] != work.flags[k]:
            return True
    return False


@njit
def advance_located(buf, n, start, omega, dt, row, rings, geo, visc, numerics, work):
    """:func:`_advance_piece`, with a ring's change between starved and fed located in time; the failed ring or -1.

    Where a starved ring's inlet meets the edge of the oil on the liner (or a
    fed ring runs out of it) the film, the oil it takes and its friction
    change within a fraction of a degree: a step that only notices the change
    at its end books it early or late by up to the whole step, an error of
    the first order in the step that adds up over the revolutions (physics.md,
    "Where the long-run friction gap comes from"). So when the part changes
    any ring's starved flag and is longer than ``numerics[U_SWITCH]`` [rad] (0: off),
    it is stepped again from the state before it: bisection finds the
    interval of at most ``numerics[U_SWITCH]`` that holds the change (a trial half
    that changes no flag is kept, one that does is undone), that interval is
    one step, and steps doubling from it run to the part's end, so the film
    after the change is resolved as after a dead centre (:func:`reversal_step`).
    A part that changes no flag costs one copy of the state.
    """
    fine = numerics[U_SWITCH]
    span = abs(omega * dt)
    if fine <= 0.0 or span <= fine * (1.0 + 1e-9) or buf[S_HASOUT] < 0.5:
        return _advance_piece(buf, n, start, omega, dt, row, rings, geo, visc, numerics, work)
    _keep(buf, n, work)
    failed = _advance_piece(buf, n, start, omega, dt, row, rings, geo, visc, numerics, work)
    if failed >= 0 or not _switched(buf, n, work):
        return failed
    buf[:] = work.undo
    dt_fine = dt * fine / span
    a, b = 0.0, dt   # time offsets from the part's start; a step from a to b changes a flag
    while b - a > dt_fine * (1.0 + 1e-9):
        mid = 0.5 * (a + b)
        _keep(buf, n, work)
        failed = _advance_piece(buf, n, start + omega * a, omega, mid - a, row, rings, geo, visc, numerics, work)
        if failed >= 0:
            return failed
        if _switched(buf, n, work):
            buf[:] = work.undo
            b = mid
        else:
            a = mid
    failed = _advance_piece(buf, n, start + omega * a, omega, b - a, row, rings, geo, visc, numerics, work)
    g = b - a
    t = b
    while failed < 0 and t < dt:
        g = min(2.0 * g, dt - t)
        if dt - (t + g) < 0.01 * g:
            g = dt - t
        failed = _advance_piece(buf, n, start + omega * t, omega, g, row, rings, geo, visc, numerics, work)
        t += g
    return failed


@njit
def advance_rows(bufs, src, rows, parts, rings, geo, visc, numerics, work, record, lengths, circ, sample_cells):
    """Advance over every step row of ``rows`` in turn, from state buffer ``src``; returns the buffer of the result.

    Row j is solved as ``parts`` equal sub-steps (1 normally; 2, 4, 8 on a retry),
    each cut into :func:`dead_centre_parts` equal parts near a dead centre, each
    part split at a dead centre it contains (:func:`split_fraction`), and each
    piece that starts just after a dead centre cut into graded steps (:func:`reversal_step`); a part in
    which a ring changes between starved and fed is stepped again with the change located
    (:func:`advance_located`). A failure stops
    the call: it returns -1 with ``info`` = (row, ring, crank angle, residual,
    iterations, buffer holding the state after the last row that succeeded).
    ``numerics`` = (force rtol, iteration cap, dead-centre window [rad], largest step in it
    [rad], window after a dead centre [rad], its first step [rad], growth ratio: :func:`reversal_step`,
    the step to which a change between starved and fed is located [rad]: :func:`advance_located`);
    ``rings`` the pack's rings (:class:`ringpack.packstep.RingSet`), ``work`` its work arrays
    (:class:`~ringpack.packstep.Work`), ``visc`` the viscosity rule (:class:`~ringpack.packstep.Loads`). With
    ``record`` not empty (one row per step row), the outputs after each row (:func:`output_vector`).
    """
    n = rings.widths.shape[0]
    info = work.info
    cur = src
    for j in range(rows.shape[0]):
        row = rows[j]
        dst = (cur + 1) % 3
        if dst == src:
            dst = (dst + 1) % 3
        bufs[dst, :] = bufs[cur]
        buf = bufs[dst]
        theta0, omega, dt = row[C_THETA], row[C_OMEGA], row[C_DT]
        h = dt / parts
        failed = -1
        for p in range(parts):
            start_p = theta0 + p * omega * h
            m = dead_centre_parts(start_p, omega * h, numerics[U_DC_WINDOW], numerics[U_DC_STEP])
            hm = h / m
            for q in range(m):
                failed = advance_located(buf, n, start_p + q * omega * hm, omega, hm, row, rings, geo, visc,
                                         numerics, work)
                if failed >= 0:
                    break
            if failed >= 0:
                break
        if failed >= 0:
            info[I_ROW] = j
            info[I_RING] = failed
            info[I_BUFFER] = cur
            return -1
        if record.shape[0] > 0:
            output_vector(buf, n, lengths, circ, sample_cells, record[j])
        cur = dst
    return cur


@njit(inline="always")
def _block_sum(a, start, n):
    """numpy's pairwise-sum leaf (n <= 128): a plain sum below 8, else eight running sums."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[start + i]
        return res
    r0 = a[start]
    r1 = a[start + 1]
    r2 = a[start + 2]
    r3 = a[start + 3]
    r4 = a[start + 4]
    r5 = a[start + 5]
    r6 = a[start + 6]
    r7 = a[start + 7]
    i = 8
    while i < n - (n % 8):
        r0 += a[start + i]
        r1 += a[start + i + 1]
        r2 += a[start + i + 2]
        r3 += a[start + i + 3]
        r4 += a[start + i + 4]
        r5 += a[start + i + 5]
        r6 += a[start + i + 6]
        r7 += a[start + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[start + i]
        i += 1
    return res


@njit
def pairwise_sum(a, start, n):
    """``numpy.sum`` of ``a[start:start + n]`` to the last bit: numpy's pairwise summation.

    Blocks of at most 128 (:func:`_block_sum`); above, the halves (the first a
    multiple of 8) summed apart and added, walked here with an explicit stack
    (numba's cache does not take recursive functions).
    """
    if n <= 128:
        return _block_sum(a, start, n)
    s_start = np.empty(64, np.int64)
    s_n = np.empty(64, np.int64)
    s_stage = np.zeros(64, np.int64)   # 0 new, 1 left half pending, 2 right half pending
    s_left = np.empty(64)
    top = 0
    s_start[0] = start
    s_n[0] = n
    while True:
        m = s_n[top]
        if m > 128:   # split: the left half first
            half = m // 2
            half -= half % 8
            s_stage[top] = 1
            top += 1
            s_start[top] = s_start[top - 1]
            s_n[top] = half
            s_stage[top] = 0
            continue
        v = _block_sum(a, s_start[top], m)
        while True:   # hand the value up until a right half is still to do
            top -= 1
            if top < 0:
                return v
            if s_stage[top] == 1:
                s_left[top] = v
                s_stage[top] = 2
                m = s_n[top]
                half = m // 2
                half -= half % 8
                top += 1
                s_start[top] = s_start[top - 1] + half
                s_n[top] = m - half
                s_stage[top] = 0
                break
            v = s_left[top] + v


@njit
def output_vector(buf, n, lengths, circ, sample_cells, out):
    """The outputs of state ``buf`` in the FMU's order: ring outputs (n x 20), pack outputs (12), liner films.

    ``out`` [n*20 + 12 + len(sample_cells)] is filled, and an element more, if
    there is one, with the oil sinks (:data:`ringpack.outputs.OIL_OUTPUTS`: the
    evaporated oil [m³]); the ring rows must exist (``has_outputs``).
    """
    f_total = 0.0
    p_total = 0.0
    ring_out = _ring_out(buf, n)
    k = 0
    for i in range(n):
        for j in range(N_RING_OUT):
            out[k] = ring_out[i, j]
            k += 1
        f_total += ring_out[i, RO_F]
        p_total += ring_out[i, RO_P]
    pack_outputs(buf, n, lengths, circ, f_total, p_total, out[k:k + N_PACK_OUT])
    k += N_PACK_OUT
    liner = _liner(buf, n)
    for j in range(sample_cells.shape[0]):
        out[k + j] = liner[sample_cells[j]]
    k += sample_cells.shape[0]
    if out.shape[0] > k:   # room for the oil sinks after the liner films
        oil_outputs(buf, circ, out[k:])


@njit
def oil_outputs(buf, circ, out):
    """The oil sinks beyond the pack outputs (:data:`ringpack.outputs.OIL_OUTPUTS` order) of state ``buf``
    into ``out``: the oil evaporated [m³]."""
    out[0] = buf[S_EVAP] * circ


@njit
def pack_outputs(buf, n, lengths, circ, f_total, p_total, out):
    """The 12 pack outputs (PACK_OUTPUTS order) of state ``buf`` into ``out``.

    Volumes × π D [m³], the budget error from the stores (evaporated oil
    included, :mod:`ringpack.evaporation`) relative to the initial plus
    injected (or supplied) oil; ``f_total``, ``p_total`` the
    pack's friction force [N] and power [W]; ``lengths`` the liner cells' [m].
    """
    liner = _liner(buf, n)
    v_liner = pairwise_sum(liner * lengths, 0, liner.shape[0])
    v_acc = pairwise_sum(_ring_row(buf, n, R_VACC), 0, n)
    v_under = pairwise_sum(_ring_row(buf, n, R_VUNDER), 0, n)
    stores = v_liner + v_acc + v_under + buf[S_CONS] + buf[S_DRAIN] + buf[S_EVAP]
    source = buf[S_INIT] + buf[S_INJ] + buf[S_SUPP]
    budget = (stores - source) / max(buf[S_INIT] + buf[S_INJ], abs(buf[S_SUPP]), 1e-300)
    out[0] = f_total
    out[1] = p_total
    out[2] = buf[S_EFRIC]
    out[3] = v_liner * circ
    out[4] = v_acc * circ
    out[5] = v_under * circ
    out[6] = buf[S_CONS] * circ
    out[7] = buf[S_DRAIN] * circ
    out[8] = buf[S_INJ] * circ
    out[9] = buf[S_SUPP] * circ
    out[10] = buf[S_RETRIES]
    out[11] = budget
