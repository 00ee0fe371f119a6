"""Hydrodynamic and asperity friction on one ring (physics.md §7-8).

Viscous shear on the ring's running face, per unit circumference, in the flow
frame (s from the leading edge, liner moving at ``u = |U|`` in +s relative to
the ring). For a smooth film the traction of the oil on the ring (at z = h,
liner at z = 0) is ``η u/h - (h/2) dp/ds`` in +s; with Patir–Cheng shear
factors (thesis [1.6.3]-[1.6.7])::

    τ = (φf + φfs) η u / h - φfp (h/2) dp/ds,     F'_oil = Σ_cells Δ τ(h_m, Δp/Δ)

evaluated on the wetted cells (cavitated and dry parts carry no shear, a stated
simplification of physics.md §8). Asperity friction (Greenwood–Tripp, §7)::

    F'_asp = μs W'_asp + τ0 A'_d,    A'_d = ∫_0^l0 π²(ηβσ)² F_2(H) ds

Both act on the ring in +s (dragged along with the liner); the ring step turns
them into the axial force positive toward TDC.
"""
from __future__ import annotations

from ._jit import njit
from .contact import contact_area_fraction
from .flowfactors import phi_f, phi_fp, phi_fs
from .facegrid import wetted_cells
from .reynolds import EBS, ETA, F_H, FLOWF, L0, MU_S, NX, SIGMA, TAU0, USPEED, flux_pressure


@njit
def film_friction(cells, p, par):
    """Viscous shear force on the ring in +s [N/m] from the wetted cells and node pressures."""
    eta = par[ETA]
    u = par[USPEED]
    sigma = par[SIGMA]
    rough = par[FLOWF] > 0.5 and sigma > 0.0
    total = 0.0
    for m in range(cells.shape[1]):
        d = cells[0, m]
        h = cells[1, m]
        dpds = (p[m + 1] - p[m]) / d
        if rough:
            H = h / sigma
            tau = (phi_f(H) + phi_fs(H)) * eta * u / h - phi_fp(H) * 0.5 * h * dpds
        else:
            tau = eta * u / h - 0.5 * h * dpds
        total += d * tau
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
def ring_friction(h0, a, b, q_a, p_lead, w_asp, sliding, par, tx, tf, face):
    """(F'_oil, F'_asp) on the ring in +s [N/m] for the converged film (one call per step).

    ``face`` must hold the face coefficients at ``h0``. No asperity friction
    without sliding (``sliding`` False).
    """
    f_oil = 0.0
    if b > a:
        cells = wetted_cells(a, b, h0, par, tx, tf, face)
        f_oil = film_friction(cells, flux_pressure(cells, p_lead, q_a), par)
    f_asp = 0.0
    if sliding:
        f_asp, _ = asperity_friction(face, w_asp, par)
    return f_oil, f_asp
