"""Boundary conditions and cavitation at the trailing side of the film (physics.md §4).

The inlet meniscus ``a`` is at the leading gas pressure ``p_lead``. Three
trailing conditions, selected by ``par[BC]``:

``HALF_SOMMERFELD`` (0)
    Full film to the trailing edge, ``p(l0) = p_trail``; pressures below
    ``p_cav`` are clipped afterwards (done where the load is integrated).
    Cheap; violates continuity.
``REYNOLDS`` (1, default)
    If the full-film pressure, after its maximum, falls below the rupture
    pressure ``p_r = min(p_cav, p_lead)`` (:func:`rupture_pressure`), the film
    ruptures at ``b`` with ``p(b) = p_r`` and
    ``dp/ds = 0``. In the discrete model ``dp/ds(b) = 0`` is "the flux leaving
    the last cell equals the Couette flux at b": ``q_a - E(a,b) = c(b)``
    (:func:`rupture_residual`); b is found by a bracketed Illinois search.
    Otherwise the film is full with ``p(l0) = p_trail``. If the pressure of a
    film ending at p_r still falls where it ends, for every end point up to the
    trailing edge (no zero-slope point), the film runs to the trailing edge and
    leaves at p_r there, returning to p_trail at the edge (the limit b → l0 of
    the Reynolds solution).
``OPEN_END`` (2)
    After Han & Lee (1998) as the thesis's Fig. 1.6 draws it: the film may go
    below ``p_trail`` down to the saturation pressure ``p_sat``. If the
    full-film pressure never falls below ``p_sat`` the film is full to the
    trailing edge (sub-ambient loop allowed). Otherwise it ruptures at b where
    ``p = p_sat`` and ``dp/ds = 0`` (same search as Reynolds with ``p_sat``);
    between b and the trailing edge the cavity is at ``p_sat``, and the return
    to ``p_trail`` happens at the trailing edge itself (the open end). Compared
    with Reynolds (rupture at ``p_trail``) the film runs further, the load is
    lower by the sub-ambient loop and the outlet film differs — see
    tests/physics/test_film.py.

Rupture is sought when the full-film pressure, scanned from the inlet, falls
below the rupture pressure after having been at or above it (the inlet
counts); a film whose pressure rises monotonically
(adverse gradient on a downstroke under combustion load, ``p_trail > p_lead``)
is full, with reverse Poiseuille flow.

References
----------
Han, D.-C., Lee, J.-S. (1998). Analysis of the piston ring lubrication with a
new boundary condition. Tribology International 31(12), 753-760.
Overgaard (2018), §1.3, Figs. 1.6, A1.6.
"""
from __future__ import annotations

from ._jit import njit
from ._roots import illinois_point, illinois_update
from .facegrid import face_cell_of, first_partial, span_sums_from
from .reynolds import BC, C_A, C_B, C_E, F_C, L0, NX, P_CAV, P_LEAD, P_SAT, P_TRAIL, couette_flux, film_shape

HALF_SOMMERFELD, REYNOLDS, OPEN_END = 0, 1, 2
CAVITATION_CODES = {"half-sommerfeld": HALF_SOMMERFELD, "reynolds": REYNOLDS, "open-end": OPEN_END}

REGIME_FULL, REGIME_RUPTURE, REGIME_EMPTY = 0, 1, 2
_MAX_BISECT = 200


@njit
def rupture_pressure(par):
    """Pressure at which the film ruptures [Pa].

    Reynolds: ``min(p_cav, p_lead)`` — with an adverse gas-pressure difference
    (``p_trail > p_lead``, downstroke under combustion load) a film that falls
    below the leading-side pressure ruptures there rather than running on at
    pressures below both gas pressures (down to negative absolute pressure in
    a divergent gap); a film whose pressure rises toward the trailing edge stays
    full. Open-end: the saturation pressure ``p_sat``.
    """
    if int(par[BC]) == OPEN_END:
        return par[P_SAT]
    return min(par[P_CAV], par[P_LEAD])


@njit
def dry_trailing_pressure(par):
    """Pressure on the face between the rupture point and the trailing edge [Pa].

    Reynolds: p_cav (vented to the trailing-side gas). Open-end: p_sat (the
    cavity reaches the trailing edge, where the pressure returns to p_trail).
    """
    return par[P_SAT] if int(par[BC]) == OPEN_END else par[P_CAV]


@njit(inline="always")
def inlet_flux(a, b, p_b, h0, first, par, tx, tf, cum):
    """Flux entering at a for the wetted interval [a, b] with p(a)=p_lead, p(b)=p_b. [m²/s]

    ``first``: the interval's first partial cell (:func:`ringpack.facegrid.first_partial` at a).
    """
    A, B, E = span_sums_from(a, b, h0, first, par, tx, tf, cum)
    return (par[P_LEAD] - p_b + A) / B, E


@njit
def rupture_residual(b, a, h0, first, par, tx, tf, cum):
    """c(b) - q(b): Couette flux at b minus the flux leaving the film [m²/s].

    Zero at the Reynolds rupture point; negative where dp/ds(b) < 0.
    """
    q_a, E = inlet_flux(a, b, rupture_pressure(par), h0, first, par, tx, tf, cum)
    return couette_flux(h0 + film_shape(b, par, tx, tf), par) - (q_a - E)


@njit
def _full_film_scan(a, q_a, p_r, par, cum, face_first):
    """Where the full-film pressure first falls below the rupture pressure ``p_r``.

    Evaluates the full-film pressure at the interior face nodes inside (a, l0)
    in O(1) each from the cumulative sums (first partial cell passed in
    ``face_first`` as (A1, B1, E1)), from the inlet on, and stops at the first
    node below ``p_r - tol`` after the pressure has been at or above ``p_r``
    (the inlet counts). Rounding noise (``tol``) is ignored. Returns
    (s_peak, p_peak, p_dip): the position and value of the maximum before the
    dip, and the pressure at the dip node (1e300 if the film never dips).
    """
    nx = int(par[NX])
    ds = par[L0] / (nx - 1)
    ia = face_cell_of(a, par)
    j0 = ia + 1
    A1, B1, E1 = face_first
    p_a = par[P_LEAD]
    tol = 1e-9 * (abs(par[P_LEAD]) + abs(par[P_TRAIL]) + 1.0)
    p_peak = p_a
    s_peak = a
    seen_above = p_a >= p_r - tol
    for j in range(j0, nx - 1):
        A = A1 + cum[C_A, j] - cum[C_A, j0] + (E1 - cum[C_E, j0]) * (cum[C_B, j] - cum[C_B, j0])
        B = B1 + cum[C_B, j] - cum[C_B, j0]
        p = p_a + A - q_a * B
        if p > p_peak + tol:
            p_peak = p
            s_peak = j * ds
        if p >= p_r - tol:
            seen_above = True
        elif seen_above:
            return s_peak, p_peak, p
    return s_peak, p_peak, 1e300


@njit
def solve_span(h0, a, par, tx, tf, face, cum):
    """Wetted interval and inlet flux for film ``h0`` with the inlet at ``a``.

    Returns
    -------
    (b, q_a, regime) : (float, float, int)
        Trailing end of the film [m], flux entering at a [m²/s], and
        REGIME_FULL (film to the trailing edge), REGIME_RUPTURE (cavitated at b)
        or REGIME_EMPTY (zero wetted length).
    """
    l0 = par[L0]
    if a >= l0:
        return l0, 0.0, REGIME_EMPTY
    # the partial cell at the inlet is the same for every trial end b: evaluated once
    first_cell = first_partial(a, h0, par, tx, tf)
    q_full, E_full = inlet_flux(a, l0, par[P_TRAIL], h0, first_cell, par, tx, tf, cum)
    bc = int(par[BC])
    if bc == HALF_SOMMERFELD:
        return l0, q_full, REGIME_FULL
    p_r = rupture_pressure(par)
    nx = int(par[NX])
    ds = l0 / (nx - 1)
    ia = face_cell_of(a, par)
    s_first = (ia + 1) * ds
    first = span_sums_from(a, s_first, h0, first_cell, par, tx, tf, cum)
    s_peak, p_peak, p_dip = _full_film_scan(a, q_full, p_r, par, cum, first)
    if p_dip >= p_r:
        return l0, q_full, REGIME_FULL
    # one node before the discrete peak: the continuous maximum lies within ±ds of it
    lo = max(s_peak - ds, a + 1e-9 * l0)
    hi = l0
    lo, hi = _rupture_cell(lo, a, p_r, first, par, face, cum)
    g_lo = rupture_residual(lo, a, h0, first_cell, par, tx, tf, cum)
    g_hi = rupture_residual(hi, a, h0, first_cell, par, tx, tf, cum)
    for _ in range(4):  # the cheap scan may be off by a cell near the root: widen until bracketed
        if g_lo > 0.0 and lo > a + 1e-9 * l0:
            hi, g_hi = lo, g_lo
            lo = max(lo - ds, a + 1e-9 * l0)
            g_lo = rupture_residual(lo, a, h0, first_cell, par, tx, tf, cum)
        elif g_hi < 0.0 and hi < l0:
            lo, g_lo = hi, g_hi
            hi = min(hi + ds, l0)
            g_hi = rupture_residual(hi, a, h0, first_cell, par, tx, tf, cum)
        else:
            break
    if g_lo > 0.0 or g_hi < 0.0:  # not bracketed in the cell: the whole interval
        lo, hi = max(s_peak - ds, a + 1e-9 * l0), l0
        g_lo = rupture_residual(lo, a, h0, first_cell, par, tx, tf, cum)
        g_hi = rupture_residual(hi, a, h0, first_cell, par, tx, tf, cum)
    if g_lo > 0.0:
        # the truncated film already leaves with a rising pressure: rupture at the peak
        g_hi = g_lo
        hi = lo
    if g_hi < 0.0:
        # no zero-slope point: the pressure still falls at the trailing edge (e.g. a
        # separating squeeze film under an adverse gas-pressure difference). The film runs
        # to the edge and leaves at p_r there (the limit of the Reynolds root b -> l0);
        # the pressure returns to p_trail at the edge itself.
        q_a, E = inlet_flux(a, l0, p_r, h0, first_cell, par, tx, tf, cum)
        return l0, q_a, REGIME_RUPTURE
    b = _illinois_b(lo, hi, g_lo, g_hi, a, h0, first_cell, par, tx, tf, cum)
    q_a, E = inlet_flux(a, b, p_r, h0, first_cell, par, tx, tf, cum)
    return b, q_a, REGIME_RUPTURE


@njit
def _rupture_cell(lo, a, p_r, first, par, face, cum):
    """Face cell [s_j-1, s_j] (within [lo, l0]) where the rupture residual changes sign.

    Cheap scan: at face node j the flux leaving a film ending there follows
    from the cumulative sums in O(1) (as :func:`span_sums`), and the Couette
    flux there is taken as the mean of the two neighbouring cells' (no
    transcendental functions). The exact residual then decides in the caller.
    Returns (lo, l0) when no sign change is seen.
    """
    nx = int(par[NX])
    l0 = par[L0]
    ds = l0 / (nx - 1)
    ia = face_cell_of(a, par)
    j0 = ia + 1
    A1, B1, E1 = first
    p_a = par[P_LEAD]
    j_start = max(int(lo / ds) + 1, j0)
    prev = lo
    for j in range(j_start, nx):
        A = A1 + cum[C_A, j] - cum[C_A, j0] + (E1 - cum[C_E, j0]) * (cum[C_B, j] - cum[C_B, j0])
        B = B1 + cum[C_B, j] - cum[C_B, j0]
        E = E1 + cum[C_E, j] - cum[C_E, j0]
        q_a = (p_a - p_r + A) / B
        c = face[F_C, nx - 2] if j == nx - 1 else 0.5 * (face[F_C, j - 1] + face[F_C, j])
        if c - (q_a - E) > 0.0:
            return prev, min(j * ds, l0)
        prev = j * ds
    return lo, l0


@njit
def _illinois_b(lo, hi, g_lo, g_hi, a, h0, first, par, tx, tf, cum):
    """Bracketed Illinois (modified regula falsi) search of the rupture point."""
    if hi <= lo:
        return hi
    tol = 1e-13 * par[L0]
    side = 0
    b = hi
    for _ in range(_MAX_BISECT):
        if hi - lo <= tol:
            break
        b = illinois_point(lo, hi, g_lo, g_hi)
        g = rupture_residual(b, a, h0, first, par, tx, tf, cum)
        if g == 0.0:
            return b
        lo, hi, g_lo, g_hi, side = illinois_update(b, g, lo, hi, g_lo, g_hi, side)
    return b
