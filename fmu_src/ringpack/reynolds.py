"""Average Reynolds equation across one ring: cell coefficients, flux form, FDM.

The 1-D average Reynolds equation (physics.md §3, thesis [1.1.2], [1.6.1])

    d/ds( φx h³/(12η) dp/ds ) = d/ds( U (h̄T + σ Vr φs)/2 ) + ∂h̄T/∂t

is written in the *flow frame*: ``s`` runs from the leading edge (where oil
enters) to the trailing edge and the sliding speed ``u = |U| >= 0``.  The ring
frame of physics.md §1 (``x`` from the top edge) maps to it by ``s = x`` when
``U > 0`` (upstroke) and ``s = l0 - x`` when ``U < 0``.

Discrete model (shared by both solution paths)
----------------------------------------------
Nodes: the wetted interval ``[a, b]`` is split at the face-grid nodes
``s_i = i l0/(nx-1)`` that fall strictly inside it, plus the end points ``a``
and ``b``; each cell ``m`` has length ``Δm`` and its film ``h_m`` evaluated at
its midpoint (the "half nodes" of [1.2.1]).  Per cell:

    G_m = φx h³/(12η)         Poiseuille coefficient            [m³/(Pa s)]
    c_m = u (h̄T + σ Vr φs)/2  Couette flux                       [m²/s]
    e_m = ḣ0 dh̄T/dh            squeeze rate ∂h̄T/∂t, implicit in h0 [m/s]

Finite-volume balance at interior node j (second-order central FDM):

    G_j (p_{j+1}-p_j)/Δ_j - G_{j-1}(p_j-p_{j-1})/Δ_{j-1}
        = c_j - c_{j-1} + (e_{j-1}Δ_{j-1} + e_jΔ_j)/2

This tridiagonal system (:func:`fdm_pressure`, Thomas algorithm, O(nx)) is the
*reference*.  It integrates once exactly: with the flux in cell m
``q_m = q_a - E_m``, ``E_m = Σ_{k<m} e_kΔ_k + e_mΔ_m/2``,

    p_{m+1} - p_m = Δ_m (c_m + E_m - q_a)/G_m

so ``p_b = p_a + A - q_a B`` with ``A = Σ Δ(c+E)/G`` and ``B = Σ Δ/G``
(:func:`span_sums`).  The flux form is the same discrete model (:func:`flux_pressure`); evaluated in
O(1) per trial interval from cumulative sums over the face grid
(:mod:`ringpack.facegrid`) it is what the cavitation search and the force
balance call.

References
----------
Overgaard, H. T. (2018). Lubricant Transport across Piston Rings in Large
Two-Stroke Diesel Engines. PhD thesis, DTU, §1.1-1.2, §1.6, App. A1.
Patir, N., Cheng, H. S. (1978). ASME J. Lubr. Technol. 100(1), 12-17.
"""
from __future__ import annotations

import math

import numpy as np

from ._jit import njit
from .flowfactors import H_MIN_X, dphi_s_dH, expected_gap, phi_s
from .profile import profile_height

# ---- layout of the parameter vector ``par`` passed to every kernel -------------------------
L0, KIND, RADIUS, XH0, REV, SIGMA, VR, FLOWF, ETA, USPEED, SV0, SV1 = range(12)
P_LEAD, P_TRAIL, P_CAV, P_SAT, BC, E_COMP, EBS, SOB, NX, MU_S, TAU0 = range(12, 23)
H_FLOOR, H_CEIL, H_LIN = range(23, 26)  # film bounds of the force balance (ringpack.ring.film_bounds)
JUMP_OK = 26  # 1: a force balance whose bracket closes on a jump of the film load is accepted (the last retry)
NPAR = 27

# ---- rows of the face-grid array ``face`` (one column per face cell) -------------------------
F_S, F_H, F_G, F_C, F_E, F_DG, F_DC, F_DE, F_PASP, F_DPASP, F_FFWD, F_FREV = range(12)
NFACE = 12  # F_FFWD/F_FREV: profile at the cell midpoints for each flow direction (set once)
# ---- rows of the cumulative array ``cum`` (one column per face node) ------------------------
C_B, C_E, C_A = range(3)

_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)
_SQRT2 = math.sqrt(2.0)
_SQRT_2_OVER_PI = math.sqrt(2.0 / math.pi)
_H_GAP_EXACT = 8.0     # flowfactors.expected_gap returns H exactly above this
_H_CONTACT_ZERO = 6.0   # p_asp(H > 6) < 1e-3 Pa (F52(6) ~ 4e-11): below any force tolerance
H_CONT = 0.5            # below h = H_CONT σ the film continues as film_gap (the fits' range ends there)


@njit(inline="always")
def film_gap(h, sigma):
    """Film the pressure flow sees, ``(g, dg/dh, d²g/dh²)`` [m, -, 1/m], continued below ``h_c = 0.5 σ``.

    ``g = h`` for ``h >= h_c`` (or σ = 0). Below, where the mean planes
    approach and interfere (h may be ≤ 0 in heavy contact, physics.md §7)
    and h³ loses its meaning, ``g = h_c exp((h - h_c)/h_c)``: C¹ at h_c,
    positive, and falling fast (g = 9e-4 h_c at H = -3), so the Poiseuille
    conductance ``φx g³/(12η)`` of the flooded valleys vanishes smoothly
    instead of changing sign (a stated extension below the Patir–Cheng range,
    H > 0.5). The smooth-film Couette and squeeze terms use g as well; the
    rough ones use the expected gap, which is positive for every H.
    """
    hc = H_CONT * sigma
    if sigma <= 0.0 or h >= hc:
        return h, 1.0, 0.0
    e = math.exp((h - hc) / hc)
    return hc * e, e, e / hc


@njit(inline="always")
def film_shape(s, par, tx, tf):
    """Profile height f at flow-frame position ``s`` [m] (ring frame x = s or l0 - s)."""
    l0 = par[L0]
    x = l0 - s if par[REV] > 0.5 else s
    if x < 0.0:
        x = 0.0
    elif x > l0:
        x = l0
    return profile_height(x, int(par[KIND]), l0, par[RADIUS], par[XH0], tx, tf)


@njit(inline="always")
def cell_coefficients(h, hdot, par):
    """Coefficients of one cell with film ``h`` [m] and squeeze rate ``hdot`` [m/s].

    Returns
    -------
    (G, c, e, dG, dc, de) : tuple of float
        Poiseuille coefficient G [m³/(Pa s)], Couette flux c [m²/s], squeeze
        rate e = ∂h̄T/∂t [m/s], and their derivatives with respect to h0
        (h = h0 + f, so d/dh0 = d/dh) [per m].

    Notes
    -----
    Rough surfaces (``par[FLOWF] = 1`` and σ > 0): φx, φs of Patir & Cheng and
    the expected gap h̄T (physics.md §3); ``dh̄T/dh = (1 + erf(H/√2))/2`` and
    its derivative ``φ(H)/σ`` (standard normal density). Smooth: φx = 1,
    φs = 0, h̄T = h. Below ``h = 0.5 σ`` the h of the Poiseuille term (and of
    the smooth Couette and squeeze terms) is :func:`film_gap`'s continuation.

    Inlined into every caller (the face grid evaluates it once per cell and
    film evaluation): a call would cost as much as the arithmetic.
    """
    eta = par[ETA]
    u = par[USPEED]
    sigma = par[SIGMA]
    if par[FLOWF] > 0.5 and sigma > 0.0:
        # the flowfactors formulas with their exponentials shared (same expressions)
        H = h / sigma
        ex = math.exp(-0.56 * max(H, H_MIN_X))
        px = 1.0 - 0.90 * ex
        dpx = 0.90 * 0.56 * ex if H >= H_MIN_X else 0.0
        g, dg, _ = film_gap(h, sigma)
        G = px * g * g * g / (12.0 * eta)
        dG = (dpx / sigma * g * g * g + 3.0 * px * g * g * dg) / (12.0 * eta)
        if H > _H_GAP_EXACT:
            gap = h
            dgap = 1.0
            d2gap = 0.0
        else:
            er = math.erf(H / _SQRT2)
            ph = math.exp(-0.5 * H * H)
            gap = sigma * 0.5 * (H * (1.0 + er) + _SQRT_2_OVER_PI * ph)
            dgap = 0.5 * (1.0 + er)
            d2gap = _INV_SQRT_2PI * ph / sigma
        vr = par[VR]
        if vr != 0.0:
            c = 0.5 * u * (gap + sigma * vr * phi_s(H))
            dc = 0.5 * u * (dgap + vr * dphi_s_dH(H))
        else:
            c = 0.5 * u * gap
            dc = 0.5 * u * dgap
        e = hdot * dgap
        de = par[SV1] * dgap + hdot * d2gap
    else:
        g, dg, d2g = film_gap(h, sigma)
        G = g * g * g / (12.0 * eta)
        dG = 3.0 * g * g * dg / (12.0 * eta)
        c = 0.5 * u * g
        dc = 0.5 * u * dg
        e = hdot * dg
        de = par[SV1] * dg + hdot * d2g
    return G, c, e, dG, dc, de


@njit(inline="always")
def couette_flux(h, par):
    """Couette flux ``u (h̄T + σ Vr φs)/2`` at film ``h`` [m²/s]."""
    sigma = par[SIGMA]
    u = par[USPEED]
    if par[FLOWF] > 0.5 and sigma > 0.0:
        H = h / sigma
        vr = par[VR]
        if vr != 0.0:
            return 0.5 * u * (sigma * expected_gap(H) + sigma * vr * phi_s(H))
        return 0.5 * u * (sigma * expected_gap(H))  # no shear flow: the same value, without phi_s
    return 0.5 * u * film_gap(h, sigma)[0]


@njit
def grid_cells(nodes, h0, par, tx, tf):
    """Cell arrays (Δ, h, G, c, e, dG, dc, de) on a wetted grid, films at midpoints."""
    n = nodes.shape[0] - 1
    out = np.empty((8, n))
    hdot = par[SV0] + par[SV1] * h0
    for m in range(n):
        _fill_partial(out, m, nodes[m], nodes[m + 1], h0, hdot, par, tx, tf)
    return out


@njit
def fdm_pressure(cells, p_a, p_b):
    """Reference FDM: solve the tridiagonal node balance for p with Dirichlet ends.

    Parameters
    ----------
    cells : ndarray (8, n)
        Output of :func:`grid_cells`.
    p_a, p_b : float
        Pressures at the first and last node. [Pa]

    Returns
    -------
    (p, q_a) : ndarray (n+1,), float
        Node pressures [Pa] and the flux entering the first cell [m²/s]
        (``q_a = c_0 - G_0 (p_1 - p_0)/Δ_0 + e_0 Δ_0/2``).

    Notes
    -----
    Thomas algorithm (no pivoting; the matrix is diagonally dominant).
    """
    n = cells.shape[1]
    p = np.empty(n + 1)
    p[0] = p_a
    p[n] = p_b
    m_int = n - 1
    if m_int > 0:
        lo = np.empty(m_int)
        di = np.empty(m_int)
        up = np.empty(m_int)
        rhs = np.empty(m_int)
        for k in range(m_int):
            j = k + 1
            wl = cells[2, j - 1] / cells[0, j - 1]
            wr = cells[2, j] / cells[0, j]
            lo[k] = wl
            up[k] = wr
            di[k] = -(wl + wr)
            rhs[k] = (cells[3, j] - cells[3, j - 1]
                      + 0.5 * (cells[4, j - 1] * cells[0, j - 1] + cells[4, j] * cells[0, j]))
        rhs[0] -= lo[0] * p_a
        rhs[m_int - 1] -= up[m_int - 1] * p_b
        for k in range(1, m_int):
            w = lo[k] / di[k - 1]
            di[k] -= w * up[k - 1]
            rhs[k] -= w * rhs[k - 1]
        p[m_int] = rhs[m_int - 1] / di[m_int - 1]
        for k in range(m_int - 2, -1, -1):
            p[k + 1] = (rhs[k] - up[k] * p[k + 2]) / di[k]
    q_a = cells[3, 0] - cells[2, 0] * (p[1] - p[0]) / cells[0, 0] + 0.5 * cells[4, 0] * cells[0, 0]
    return p, q_a


@njit
def flux_pressure(cells, p_a, q_a):
    """Flux form on the same grid: node pressures from the inlet flux ``q_a`` (one pass)."""
    n = cells.shape[1]
    p = np.empty(n + 1)
    p[0] = p_a
    E = 0.0
    for m in range(n):
        d = cells[0, m]
        e = cells[4, m]
        p[m + 1] = p[m] + d * (cells[3, m] + E + 0.5 * e * d - q_a) / cells[2, m]
        E += e * d
    return p


@njit(inline="always")
def cell_between(s0, s1, h0, hdot, par, tx, tf):
    """(Δ, h, G, c, e, dG, dc, de) of the cell [s0, s1], its film at the midpoint (a column of :func:`grid_cells`)."""
    h = h0 + film_shape(0.5 * (s0 + s1), par, tx, tf)
    G, c, e, dG, dc, de = cell_coefficients(h, hdot, par)
    return s1 - s0, h, G, c, e, dG, dc, de


@njit
def _fill_partial(out, m, s0, s1, h0, hdot, par, tx, tf):
    d, h, G, c, e, dG, dc, de = cell_between(s0, s1, h0, hdot, par, tx, tf)
    out[0, m] = d
    out[1, m] = h
    out[2, m] = G
    out[3, m] = c
    out[4, m] = e
    out[5, m] = dG
    out[6, m] = dc
    out[7, m] = de
