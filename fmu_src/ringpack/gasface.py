"""Gas pressure on the unwetted face behind a film that does not seal (physics.md §4, "The unwetted face").

Behind the film end ``b`` (the rupture point, or the inlet itself when the
film is empty) the face is not wetted: gas fills the gap between ``b`` and the
trailing edge. The thesis puts it at one pressure, ``p_dry`` (the trailing
gas, vented), while the Reynolds film ruptures at ``p_r = min(p_cav, p_lead)``.
Where ``p_r = p_dry`` (the gas pressure falls across the ring, the usual case)
that is the same thing as here. Where it does not — an adverse gas-pressure
difference, ``p_trail > p_lead``: the downstroke after firing TDC — the
thesis's face holds a pressure step ``p_dry - p_r`` at the meniscus, which a
gas–liquid interface cannot, and which a film of zero length (b = a) would
hold over nothing: the face load then jumps from the film's to
``p_trail l0`` as the wetted length goes to zero, and the force balance gains
a spurious root where the asperities alone carry the spring (issue 19: the
"bistable" consumption under the engine).

Here the gas in the unwetted gap is a quasi-steady leak from the trailing
edge (``p_dry``) to the meniscus (``p_r``): isothermal laminar flow of an ideal
gas in the gap, mass flux ``∝ (φx h³/12η) p dp/ds`` constant along it, so
``p²`` is linear in the pressure-flow resistance ``R(s) = ∫_b^s ds/G``
(``G = φx h³/(12η)`` the film's own Poiseuille coefficient, the viscosity
cancels in the ratio)::

    p(s)² = p_r² + (p_dry² - p_r²) R(s)/R(l0),    b <= s <= l0

The face pressure is then continuous at the meniscus, the load continuous as
the wetted length goes to zero (the empty face is a leak from the inlet
pressure to the trailing gas), and where ``p_r = p_dry`` it is the thesis's
``p_dry (l0 - b)`` to the last bit.

References
----------
Overgaard (2018), §1.3 (the thesis's dry face at the cavitation pressure).
Schlichting, H., Gersten, K., *Boundary-Layer Theory* (2017), §5.3: isothermal
laminar flow in a narrow channel (Hagen–Poiseuille, compressible: p² linear).
"""
from __future__ import annotations

import math

from ._jit import njit
from .facegrid import face_cell_of
from .reynolds import C_B, F_DG, F_G, L0, NX


@njit
def leak_face_load(b, p_r, p_dry, par, face, cum):
    """Gas load on the unwetted face ``[b, l0]`` (flow frame) and its derivatives. [N/m, N/m², Pa]

    Parameters
    ----------
    b : float
        Where the film ends (the meniscus). [m]
    p_r : float
        Pressure at the meniscus (the rupture pressure). [Pa]
    p_dry : float
        Gas pressure at the trailing edge. [Pa]
    par : ndarray
        Kernel parameters (:mod:`ringpack.reynolds` layout).
    face, cum : ndarray
        The face grid and its cumulative sums filled by
        :func:`ringpack.facegrid.face_precompute` at the film being evaluated
        (rows F_G, F_DG; the resistance ``Σ Δ/G`` of row C_B).

    Returns
    -------
    (W, dW/dh0, dW/db) : (float, float, float)
        ``∫_b^l0 p ds`` with ``p`` the leak pressure above (trapezoidal over the
        face nodes behind b); its change with ``h0`` at fixed ``b`` (through the
        resistances); its change with ``b`` at fixed ``h0`` (the end cell
        shrinking, ``-p_r`` in the continuous limit, plus the distribution
        shifting). Where ``p_r = p_dry``: ``(p_dry (l0 - b), 0, -p_dry)``.

    Notes
    -----
    One pass over the nodes: with ``Φ = R/R(l0)`` and ``k = (p_dry² - p_r²)/(2p)``,
    ``∂p/∂h0 = k (R' - Φ R'(l0))/R(l0)`` and ``∂p/∂b = k (Φ - 1)/(G(b) R(l0))``,
    so the integrals of ``k R'``, ``k Φ`` and ``k (Φ - 1)`` are summed and
    combined at the end; ``R`` at the nodes comes from the face grid's
    cumulative sums.
    """
    l0 = par[L0]
    if b >= l0:
        return 0.0, 0.0, 0.0
    if p_r == p_dry or p_r <= 0.0 or p_dry <= 0.0:
        # no step to leak across (or a gauge/zero pressure: no gas to speak of)
        return p_dry * (l0 - b), 0.0, -p_dry
    nx = int(par[NX])
    ds = l0 / (nx - 1)
    ib = face_cell_of(b, par)
    g_b = face[F_G, ib]
    d1 = (ib + 1) * ds - b
    r1 = d1 / g_b                                   # resistance of the partial cell [b, s_ib+1]
    c1 = cum[C_B, ib + 1]
    r_tot = r1 + (cum[C_B, nx - 1] - c1)
    inv_r = 1.0 / r_tot
    p_r2 = p_r * p_r
    span2 = p_dry * p_dry - p_r2
    # the meniscus node: p = p_r wherever b is, Φ = 0, R' = 0
    p_prev, kdr_prev, kphi_prev, kb_prev = p_r, 0.0, 0.0, 0.0
    dr = -d1 * face[F_DG, ib] / (g_b * g_b)
    w = 0.0
    i_kdr = 0.0
    i_kphi = 0.0
    i_kb = 0.0
    width = d1
    end = 0.0
    for j in range(ib + 1, nx):
        phi = (r1 + (cum[C_B, j] - c1)) * inv_r
        p = math.sqrt(p_r2 + span2 * phi)
        k = 0.5 * span2 / p
        kdr, kphi, kb = k * dr, k * phi, k * (phi - 1.0)
        if j == ib + 1:
            end = -0.5 * (p_prev + p)             # the partial cell's trapezoid shrinks as b moves in
        w += 0.5 * width * (p_prev + p)
        i_kdr += 0.5 * width * (kdr_prev + kdr)
        i_kphi += 0.5 * width * (kphi_prev + kphi)
        i_kb += 0.5 * width * (kb_prev + kb)
        p_prev, kdr_prev, kphi_prev, kb_prev = p, kdr, kphi, kb
        if j < nx - 1:
            g = face[F_G, j]
            dr -= ds * face[F_DG, j] / (g * g)
        width = ds
    # dr now holds R'(l0)
    return w, (i_kdr - dr * i_kphi) * inv_r, end + i_kb * inv_r / g_b
