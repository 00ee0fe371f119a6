"""The oil a ring's film holds: the bound on the store under the ring (physics.md §6, "The film under a ring").

The content of the film under a ring is

    V_film = ∫_a^b h̄T(s) ds                                   [m³/m]

over its wetted interval [a, b] (flow frame; ``h̄T`` the expected gap of
Patir & Cheng where the flow factors are on, else ``h``), in the discrete
model of :mod:`ringpack.reynolds`: the face cells inside [a, b] at their
midpoints, the two partial end cells at theirs — the cells whose squeeze
term ``∫ e ds`` the Reynolds equation balances. Its largest value, the
full film ``[0, l0]``, is the film's capacity at that ``h0``.

The thesis books the store under a ring as ``Σ (q_a - q_b) dt``, which
misses the Leibniz terms ``h̄(b) ḃ - h̄(a) ȧ`` of a moving inlet or rupture
point and the flip of the wetted interval at every reversal, so it ratchets
up without bound (issue 19: 8-31 times the films' capacity after 24
revolutions). Outside ``thesis_mode`` the pack keeps the store at most
``V_film`` (:func:`ringpack.packstep.ring_loop`): what the film cannot hold
leaves it at the trailing edge with the Reynolds outflow. The store can be
below ``V_film`` (a film that has not received the oil its solution would
hold: the quasi-steady film does not carry its content, physics.md §6); the
pack records that shortfall (``PackState.v_short``).

Booking the outlet as ``V_film(t) + q_a dt - V_film(t + dt)`` instead (the
store equal to the content at every step) was tried and measured: it makes
the films' shortfall a per-step quantity that grows with the number of steps
(P3, 40 RPM: 184 → 1,505 → 7,022 mm³ summed at 1°, 0.25°, 0.0625°) and the
engine's friction per cycle 20-30 % apart between 0.5° and 0.0625°; a film
that carries its content (Elrod–Adams) is the remedy, not a booking.
"""
from __future__ import annotations

from ._jit import njit
from .facegrid import face_cell_of
from .flowfactors import expected_gap
from .reynolds import F_FFWD, F_FREV, FLOWF, L0, NX, REV, SIGMA, film_shape


@njit(inline="always")
def _gap(h, sigma, rough):
    return sigma * expected_gap(h / sigma) if rough else h


@njit
def film_content(a, b, h0, par, tx, tf, face):
    """Oil held by the wetted interval [a, b] (flow frame) of film ``h0``. [m³/m]

    ``face`` only for its profile rows (set once per ring,
    :func:`ringpack.facegrid.face_profile`); ``par[REV]`` the flow direction of
    the solution. Zero for an empty film (b <= a).
    """
    if b <= a:
        return 0.0
    nx = int(par[NX])
    l0 = par[L0]
    ds = l0 / (nx - 1)
    sigma = par[SIGMA]
    rough = par[FLOWF] > 0.5 and sigma > 0.0
    frow = F_FREV if par[REV] > 0.5 else F_FFWD
    ia = face_cell_of(a, par)
    ib = face_cell_of(b, par)
    if ia == ib:
        return (b - a) * _gap(h0 + film_shape(0.5 * (a + b), par, tx, tf), sigma, rough)
    s1 = (ia + 1) * ds
    v = (s1 - a) * _gap(h0 + film_shape(0.5 * (a + s1), par, tx, tf), sigma, rough)
    for m in range(ia + 1, ib):
        v += ds * _gap(h0 + face[frow, m], sigma, rough)
    s2 = ib * ds
    if b > s2:
        v += (b - s2) * _gap(h0 + film_shape(0.5 * (s2 + b), par, tx, tf), sigma, rough)
    return v
