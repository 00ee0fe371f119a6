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
from .reynolds import F_DG, F_G, L0, NX


@njit(inline="always")
def _node(r, dr, r_tot, dr_tot, p_r2, span2):
    """Pressure and its derivatives at one node of the leak: ``(p, ∂p/∂h0, ∂p/∂b / (1/G_b))``."""
    phi = r / r_tot
    p = math.sqrt(p_r2 + span2 * phi)
    k = 0.5 * span2 / p
    return p, k * (dr - phi * dr_tot) / r_tot, k * (phi - 1.0) / r_tot


@njit
def leak_face_load(b, p_r, p_dry, par, face):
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
    face : ndarray
        The face grid filled by :func:`ringpack.facegrid.face_precompute` at the
        film being evaluated (rows F_G, F_DG).

    Returns
    -------
    (W, dW/dh0, dW/db) : (float, float, float)
        ``∫_b^l0 p ds`` with ``p`` the leak pressure above; its change with
        ``h0`` at fixed ``b`` (through the resistances); its change with ``b``
        at fixed ``h0`` (the end cell shrinking, ``-p_r`` in the continuous
        limit, plus the distribution shifting). Where ``p_r = p_dry``: ``(p_dry (l0 - b), 0, -p_dry)``.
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
    # resistance from b to the trailing edge, and its h0-derivative
    d1 = (ib + 1) * ds - b
    r_tot = d1 / g_b
    dr_tot = -d1 * face[F_DG, ib] / (g_b * g_b)
    for j in range(ib + 1, nx - 1):
        g = face[F_G, j]
        r_tot += ds / g
        dr_tot -= ds * face[F_DG, j] / (g * g)
    p_r2 = p_r * p_r
    span2 = p_dry * p_dry - p_r2
    # trapezoidal integrals over the nodes b, s_{ib+1}, ..., l0
    p0, dp0, db0 = p_r, 0.0, 0.0       # the meniscus node: at p_r wherever b is
    r = d1 / g_b
    dr = -d1 * face[F_DG, ib] / (g_b * g_b)
    p1, dp1, db1 = _node(r, dr, r_tot, dr_tot, p_r2, span2)
    w = 0.5 * d1 * (p0 + p1)
    dw = 0.5 * d1 * (dp0 + dp1)
    dwb = 0.5 * d1 * (db0 + db1)
    end = -0.5 * (p0 + p1)      # the partial cell's length shrinks as b moves in (its trapezoid)
    for j in range(ib + 1, nx - 1):
        g = face[F_G, j]
        r += ds / g
        dr -= ds * face[F_DG, j] / (g * g)
        p2, dp2, db2 = _node(r, dr, r_tot, dr_tot, p_r2, span2)
        w += 0.5 * ds * (p1 + p2)
        dw += 0.5 * ds * (dp1 + dp2)
        dwb += 0.5 * ds * (db1 + db2)
        p1, dp1, db1 = p2, dp2, db2
    return w, dw, end + dwb / g_b
