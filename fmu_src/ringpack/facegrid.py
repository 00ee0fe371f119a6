"""The face grid and the flux form of the Reynolds equation over a trial wetted interval.

The face grid is fixed for a ring: ``nx`` nodes ``s_i = i l0/(nx-1)`` across its
running face, in the flow frame. For one minimum film ``h0``
:func:`face_precompute` fills the cell coefficients of :mod:`ringpack.reynolds`
at every face-cell midpoint and their cumulative sums, after which
:func:`span_sums` gives the flux-form sums (A, B, E) of any wetted interval
[a, b] in O(1) (two partial end cells evaluated, the face cells inside read
from the sums) — what the rupture and starvation searches iterate on — and
:func:`wetted_cells` the cell arrays of that interval for the load pass. The
cells are exactly those of ``reynolds.grid_cells(wetted_nodes(a, b))``, so the
discrete model is the one the tridiagonal FDM solves.
"""
from __future__ import annotations


import numpy as np

from ._jit import njit
from .contact import asperity_pressure_slope
from .reynolds import (C_A, C_B, C_E, E_COMP, EBS, F_C, F_DC, F_DE, F_DG, F_DPASP, F_E, F_FFWD, F_FREV, F_G,
                       F_H, F_PASP, F_S, L0, NX, REV, SIGMA, SOB, SV0, SV1, _fill_partial, _H_CONTACT_ZERO,
                       cell_coefficients, film_shape)


@njit
def face_profile(par, tx, tf, face):
    """Profile heights at the face-cell midpoints for both flow directions (once per ring).

    Rows F_FFWD (s = x) and F_FREV (s = l0 - x) of ``face``; :func:`face_precompute`
    reads them instead of evaluating the profile for every cell and every h0.
    """
    nx = int(par[NX])
    ds = par[L0] / (nx - 1)
    rev = par[REV]
    for m in range(nx - 1):
        s = (m + 0.5) * ds
        par[REV] = 0.0
        face[F_FFWD, m] = film_shape(s, par, tx, tf)
        par[REV] = 1.0
        face[F_FREV, m] = film_shape(s, par, tx, tf)
    par[REV] = rev


@njit
def face_precompute(h0, par, tx, tf, face, cum):
    """Fill the face-grid cell arrays and their cumulative sums for film ``h0``.

    ``face`` has shape (NFACE, nx-1) and ``cum`` (3, nx). ``cum[C_B, j]``,
    ``cum[C_E, j]``, ``cum[C_A, j]`` are Σ Δ/G, Σ eΔ, Σ Δ(c + E)/G over face
    cells m < j, E measured from face node 0. Asperity pressure per cell too.

    Returns
    -------
    (W_asp, dW_asp/dh0) : (float, float)
        The asperity load of the face, ``Σ p_asp Δ`` [N/m], and its derivative
        [N/m²] (summed in this pass, cell by cell).
    """
    nx = int(par[NX])
    ds = par[L0] / (nx - 1)
    hdot = par[SV0] + par[SV1] * h0
    sigma = par[SIGMA]
    cb = 0.0
    ce = 0.0
    ca = 0.0
    cum[C_B, 0] = 0.0
    cum[C_E, 0] = 0.0
    cum[C_A, 0] = 0.0
    frow = F_FREV if par[REV] > 0.5 else F_FFWD
    w_asp = 0.0
    dw_asp = 0.0
    for m in range(nx - 1):
        s = (m + 0.5) * ds
        h = h0 + face[frow, m]
        G, c, e, dG, dc, de = cell_coefficients(h, hdot, par)
        face[F_S, m] = s
        face[F_H, m] = h
        face[F_G, m] = G
        face[F_C, m] = c
        face[F_E, m] = e
        face[F_DG, m] = dG
        face[F_DC, m] = dc
        face[F_DE, m] = de
        if sigma > 0.0 and par[E_COMP] > 0.0 and h < _H_CONTACT_ZERO * sigma:
            H = h / sigma
            pa, dpa = asperity_pressure_slope(H, par[E_COMP], par[EBS], par[SOB])
            dpa_dh = dpa / sigma
            face[F_PASP, m] = pa
            face[F_DPASP, m] = dpa_dh
        else:
            pa = 0.0
            dpa_dh = 0.0
            face[F_PASP, m] = 0.0
            face[F_DPASP, m] = 0.0
        w_asp += pa * ds
        dw_asp += dpa_dh * ds
        ca += ds * (c + ce + 0.5 * e * ds) / G
        cb += ds / G
        ce += e * ds
        cum[C_B, m + 1] = cb
        cum[C_E, m + 1] = ce
        cum[C_A, m + 1] = ca
    return w_asp, dw_asp


@njit
def face_cell_of(s, par):
    """Index of the face cell containing ``s`` (the last cell for s = l0)."""
    nx = int(par[NX])
    ds = par[L0] / (nx - 1)
    m = int(s / ds)
    if m < 0:
        m = 0
    if m > nx - 2:
        m = nx - 2
    return m


@njit(inline="always")
def span_cells(a, b, h0, par):
    """``(ds, hdot, ia, ib)`` of the wetted interval [a, b]: face-cell length [m], squeeze rate [m/s],
    and the face cells holding a and b (the split :func:`wetted_cells` makes)."""
    nx = int(par[NX])
    return par[L0] / (nx - 1), par[SV0] + par[SV1] * h0, face_cell_of(a, par), face_cell_of(b, par)


@njit(inline="always")
def _partial_cell(s0, s1, h0, par, tx, tf):
    """(Δ, G, c, e) of the partial cell [s0, s1] evaluated at its midpoint."""
    d = s1 - s0
    hdot = par[SV0] + par[SV1] * h0
    h = h0 + film_shape(0.5 * (s0 + s1), par, tx, tf)
    G, c, e, dG, dc, de = cell_coefficients(h, hdot, par)
    return d, G, c, e


@njit(inline="always")
def first_partial(a, h0, par, tx, tf):
    """The partial cell [a, s_{ia+1}] of every interval starting at ``a``: ``(ia, A1, B1, E1)``.

    ``ia`` the face cell of ``a``; A1, B1, E1 the cell's own flux-form sums
    (zero when the cell is empty). Computed once per inlet position and passed
    to :func:`span_sums_from`, which the rupture search calls for many b.
    """
    nx = int(par[NX])
    ds = par[L0] / (nx - 1)
    ia = face_cell_of(a, par)
    s_first = (ia + 1) * ds
    if s_first > a:
        d1, G1, c1, e1 = _partial_cell(a, s_first, h0, par, tx, tf)
        return ia, d1 * (c1 + 0.5 * e1 * d1) / G1, d1 / G1, e1 * d1
    return ia, 0.0, 0.0, 0.0


@njit(inline="always")
def span_sums_from(a, b, h0, first, par, tx, tf, cum):
    """:func:`span_sums` of [a, b] with the first partial cell given (``first`` of :func:`first_partial`)."""
    nx = int(par[NX])
    ds = par[L0] / (nx - 1)
    if b <= a:
        return 0.0, 0.0, 0.0
    ia, A, B, Ea = first
    ib = face_cell_of(b, par)
    if ia == ib:
        d, G, c, e = _partial_cell(a, b, h0, par, tx, tf)
        A = d * (c + 0.5 * e * d) / G
        return A, d / G, e * d
    s_last = ib * ds
    j0 = ia + 1
    j1 = ib
    # full cells j0 .. j1-1: E_m(rel. to a) = Ea + (CE[m] - CE[j0]) + e_m Δ/2
    A += cum[C_A, j1] - cum[C_A, j0] + (Ea - cum[C_E, j0]) * (cum[C_B, j1] - cum[C_B, j0])
    B += cum[C_B, j1] - cum[C_B, j0]
    E = Ea + cum[C_E, j1] - cum[C_E, j0]
    if b > s_last:
        d2, G2, c2, e2 = _partial_cell(s_last, b, h0, par, tx, tf)
        A += d2 * (c2 + E + 0.5 * e2 * d2) / G2
        B += d2 / G2
        E += e2 * d2
    return A, B, E


@njit
def span_sums(a, b, h0, par, tx, tf, cum):
    """Flux-form sums over the wetted interval [a, b]: (A, B, E_total) in O(1).

    ``p_b = p_a + A - q_a B`` and the flux leaving at b is ``q_a - E_total``.
    Cells are: the partial cell [a, s_{ia+1}], the full face cells strictly
    inside, and the partial cell [s_ib, b]; when a and b share a face cell the
    single cell [a, b]. Same discrete model as :func:`fdm_pressure`.
    """
    return span_sums_from(a, b, h0, first_partial(a, h0, par, tx, tf), par, tx, tf, cum)


@njit
def wetted_nodes(a, b, par):
    """Node positions of the wetted grid on [a, b] (end points plus interior face nodes)."""
    nx = int(par[NX])
    ds = par[L0] / (nx - 1)
    # same cell split as span_sums: face nodes strictly inside (a, b)
    i0 = face_cell_of(a, par) + 1
    i1 = face_cell_of(b, par)
    if i1 * ds >= b:
        i1 -= 1
    n_in = max(i1 - i0 + 1, 0)
    nodes = np.empty(n_in + 2)
    nodes[0] = a
    for k in range(n_in):
        nodes[k + 1] = (i0 + k) * ds
    nodes[n_in + 1] = b
    return nodes


@njit
def wetted_cells(a, b, h0, par, tx, tf, face):
    """Cell arrays (rows as :func:`grid_cells`) on [a, b], interior cells copied from ``face``.

    Same cells and values as ``grid_cells(wetted_nodes(a, b))`` (the face cells
    strictly inside are the face grid's own); only the two partial end cells
    are evaluated. Must follow :func:`face_precompute` at the same ``h0``.
    """
    nx = int(par[NX])
    ds = par[L0] / (nx - 1)
    ia = face_cell_of(a, par)
    ib = face_cell_of(b, par)
    hdot = par[SV0] + par[SV1] * h0
    if ia == ib:
        n = 1
    else:
        n = (ib - ia - 1) + 1 + (1 if b > ib * ds else 0)
    out = np.empty((8, n))
    if ia == ib:
        _fill_partial(out, 0, a, b, h0, hdot, par, tx, tf)
        return out
    _fill_partial(out, 0, a, (ia + 1) * ds, h0, hdot, par, tx, tf)
    m = 1
    for j in range(ia + 1, ib):
        out[0, m] = ds
        out[1, m] = face[F_H, j]
        out[2, m] = face[F_G, j]
        out[3, m] = face[F_C, j]
        out[4, m] = face[F_E, j]
        out[5, m] = face[F_DG, j]
        out[6, m] = face[F_DC, j]
        out[7, m] = face[F_DE, j]
        m += 1
    if b > ib * ds:
        _fill_partial(out, m, ib * ds, b, h0, hdot, par, tx, tf)
    return out
