"""Hydrodynamic and asperity friction on one ring (physics.md §7-8).

Viscous shear on the ring's running face, per unit circumference, in the flow
frame (s from the leading edge, liner moving at ``u = |U|`` in +s relative to
the ring). For a smooth film the traction of the oil on the ring (at z = h,
liner at z = 0) is ``η u/h - (h/2) dp/ds`` in +s; with Patir–Cheng shear
factors (thesis [1.6.3]-[1.6.7])::

    τ = (φf + φfs) η u / h - φfp (h/2) dp/ds,     F'_oil = Σ_cells Δ τ(h_m, Δp/Δ)

(the factors from :func:`ringpack.flowfactors.shear_factors`, tabulated to a
relative 1e-11)

evaluated on the wetted cells (cavitated and dry parts carry no shear, a stated
simplification of physics.md §8). Asperity friction (Greenwood–Tripp, §7)::

    F'_asp = μs W'_asp + τ0 A'_d,    A'_d = ∫_0^l0 π²(ηβσ)² F_2(H) ds

Both act on the ring in +s (dragged along with the liner); the ring step turns
them into the axial force positive toward TDC.
"""
from __future__ import annotations

from ._jit import njit
from .contact import contact_area_fraction
from .flowfactors import shear_factors
from .facegrid import span_cells
from .reynolds import (H_CONT, EBS, ETA, F_C, F_E, F_G, F_H, FLOWF, L0, MU_S, NX, SIGMA, TAU0, USPEED,
                       cell_coefficients, film_shape)


@njit(inline="always")
def cell_shear(d, h, dpds, par):
    """Δ τ of one cell: the shear force of a cell of length ``d`` [N/m].

    Below ``h_c = 0.5 σ`` (the end of the shear-factor fits; h may be ≤ 0 in
    heavy contact) the oil's shear stress is held at its h_c value: the oil
    in the valleys does not shear harder as the mean planes interfere, the
    asperities carry the friction there (a stated extension).
    """
    eta = par[ETA]
    u = par[USPEED]
    sigma = par[SIGMA]
    h = max(h, H_CONT * sigma)
    if par[FLOWF] > 0.5 and sigma > 0.0:
        couette, poiseuille = shear_factors(h / sigma)
        return d * (couette * eta * u / h - poiseuille * 0.5 * h * dpds)
    return d * (eta * u / h - 0.5 * h * dpds)


@njit
def film_friction(cells, p, par):
    """Viscous shear force on the ring in +s [N/m] from the wetted cells and node pressures."""
    total = 0.0
    for m in range(cells.shape[1]):
        d = cells[0, m]
        total += cell_shear(d, cells[1, m], (p[m + 1] - p[m]) / d, par)
    return total


@njit
def asperity_friction(face, w_asp, par):
    """(F'_asp [N/m] in +s, A'_d [m/m]) from the face-grid films and the asperity load [N/m]."""
    nx = int(par[NX])
    ds = par[L0] / (nx - 1)
    sigma = par[SIGMA]
    area = 0.0
    if sigma > 0.0:
        for m in range(nx - 1):
            H = face[F_H, m] / sigma
            if H < 6.0:  # F_2(6) ~ 1e-10: no contact beyond (as for the asperity load)
                area += contact_area_fraction(H, par[EBS]) * ds
    return par[MU_S] * w_asp + par[TAU0] * area, area


@njit
def film_friction_span(a, b, h0, q_a, par, tx, tf, face):
    """Viscous shear force on the ring in +s [N/m] over the wetted interval [a, b].

    Same cells as :func:`ringpack.facegrid.wetted_cells` (face cells inside read
    from ``face``, which must hold :func:`~ringpack.facegrid.face_precompute` at
    ``h0``; the two partial end cells evaluated), with the flux form's
    ``dp/ds = (c + E - q_a)/G`` per cell, so no cell or pressure array is built.
    """
    ds, hdot, ia, ib = span_cells(a, b, h0, par)
    if ia == ib:
        h = h0 + film_shape(0.5 * (a + b), par, tx, tf)
        G, c, e, _, _, _ = cell_coefficients(h, hdot, par)
        d = b - a
        return cell_shear(d, h, (c + 0.5 * e * d - q_a) / G, par)
    total = 0.0
    s_first = (ia + 1) * ds
    d = s_first - a
    h = h0 + film_shape(0.5 * (a + s_first), par, tx, tf)
    G, c, e, _, _, _ = cell_coefficients(h, hdot, par)
    total += cell_shear(d, h, (c + 0.5 * e * d - q_a) / G, par)
    E = e * d
    for j in range(ia + 1, ib):
        e = face[F_E, j]
        total += cell_shear(ds, face[F_H, j], (face[F_C, j] + E + 0.5 * e * ds - q_a) / face[F_G, j], par)
        E += e * ds
    s_last = ib * ds
    if b > s_last:
        d = b - s_last
        h = h0 + film_shape(0.5 * (s_last + b), par, tx, tf)
        G, c, e, _, _, _ = cell_coefficients(h, hdot, par)
        total += cell_shear(d, h, (c + E + 0.5 * e * d - q_a) / G, par)
    return total


@njit
def ring_friction(h0, a, b, q_a, p_lead, w_asp, sliding, par, tx, tf, face):
    """(F'_oil, F'_asp) on the ring in +s [N/m] for the converged film (one call per step).

    ``face`` must hold the face coefficients at ``h0``. No asperity friction
    without sliding (``sliding`` False).
    """
    f_oil = film_friction_span(a, b, h0, q_a, par, tx, tf, face) if b > a else 0.0
    f_asp = 0.0
    if sliding:
        f_asp, _ = asperity_friction(face, w_asp, par)
    return f_oil, f_asp
