"""Film solution of one ring at a given minimum film ``h0``; the public ``solve_film``.

:func:`evaluate` is the kernel the force balance iterates on: for one ``h0``
it fills the face-grid coefficients, places the wetted interval (inlet at the
leading edge when flooded, or moved inward until the film takes exactly the
oil that arrives when starved, physics.md §6), integrates the pressure by the
flux form, and returns the radial load and its stiffness.

Load per unit circumference (physics.md §5, thesis [1.4.1] plus asperities)::

    W = ∫_a^b p ds + p_lead a + ∫_b^l0 p_gas ds + ∫_0^l0 p_asp ds

with ``p_gas`` the gas on the unwetted face behind the film
(:func:`ringpack.gasface.leak_face_load`: the trailing gas pressure where the
film ruptures at it, else a leak from it to the meniscus, so the load stays
continuous as the wetted length goes to zero).

Stiffness ``dW/dh0`` by the perturbation method in its linearised form
(thesis §1.4.1, eqs. 1.4.3-1.4.6 with Δz → 0): on the same wetted grid the
perturbed pressure ``p_Δ = ∂p/∂h0`` solves the once-integrated equation with the
differentiated right-hand side and homogeneous end conditions, so
``∂(p_{m+1}-p_m) = Δ[(c' + E' - q')/G - (c + E - q) G'/G²]`` with ``q'`` fixed by
``p_Δ(b) = 0``; ``Kz = ∫ p_Δ ds + dW_asp/dh0``. Moving a contributes nothing
to first order (the dry pressure equals the film pressure there), nor does
moving b where the film ruptures at the dry-part pressure; where it does not
(adverse gas gradient) ``(p_r + ∂W_gas/∂b) db/dh0`` (:func:`rupture_shift`) is
added, and the leak's own change with h0, so the stiffness is the residual's derivative and the Newton converges
quadratically.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._jit import njit
from .cavitation import (CAVITATION_CODES, HALF_SOMMERFELD, REGIME_EMPTY, REGIME_RUPTURE,
                         dry_trailing_pressure, rupture_pressure, solve_span)
from .errors import InputError, check_finite
from .friction import film_friction
from .gasface import leak_face_load
from .facegrid import face_precompute, face_profile, span_cells, wetted_nodes
from .reynolds import (BC, cell_between, cell_coefficients, E_COMP, EBS, ETA, F_C, F_DC, F_DE, F_DG, F_E, F_G, FLOWF,
                       KIND, L0, MU_S, NFACE, NPAR, NX, P_CAV, P_LEAD, P_SAT, P_TRAIL, RADIUS, REV, SIGMA, SOB, SV0,
                       SV1, TAU0, USPEED, VR, XH0, film_shape, grid_cells)

MODE_FLOODED, MODE_INLET, MODE_EMPTY = 0, 2, 3

# rows of the scalar result vector of ``evaluate``
R_W, R_DW, R_A, R_B, R_QA, R_QB, R_PMAX, R_REGIME, R_WOIL, R_WASP, R_DWASP, R_DQ, R_DWA, R_DQA = range(14)
NRES = 14


@njit(inline="always")
def _pass1_cell(d, G, c, e, dG, dc, de, q_a, acc):
    """Pass 1 of the load pass over one cell: (E, dE, D, B) so far -> after the cell."""
    E, dE, D, Bs = acc
    Em = E + 0.5 * e * d
    dEm = dE + 0.5 * de * d
    D += d * ((dc + dEm) / G - (c + Em - q_a) * dG / (G * G))
    Bs += d / G
    E += e * d
    dE += de * d
    return E, dE, D, Bs


@njit(inline="always")
def _pass2_cell(d, G, c, e, dG, dc, de, q_a, dq, p_clip, clip, acc):
    """Pass 2 over one cell: node pressure (the flux form), p_Δ, the trapezoidal integrals, the peak.

    ``acc`` = (E, dE, p_Δ, p, W, dW, B(s), ∫B ds, p_max) at the cell's start, returned at its end.
    """
    E, dE, pd, p0, W, dW, bcum, ib, p_max = acc
    p1 = p0 + d * (c + E + 0.5 * e * d - q_a) / G   # p_{m+1} - p_m = Δ (c + E_m - q_a)/G
    Em = E + 0.5 * e * d
    dEm = dE + 0.5 * de * d
    pd_next = pd + d * ((dc + dEm - dq) / G - (c + Em - q_a) * dG / (G * G))
    if clip:
        w0 = 1.0 if p0 > p_clip else 0.0
        w1 = 1.0 if p1 > p_clip else 0.0
        dW += 0.5 * d * (w0 * pd + w1 * pd_next)
        W += 0.5 * d * (max(p0, p_clip) + max(p1, p_clip))
    else:
        dW += 0.5 * d * (pd + pd_next)
        W += 0.5 * d * (p0 + p1)
    E += e * d
    dE += de * d
    b_next = bcum + d / G
    ib += 0.5 * d * (bcum + b_next)
    if p1 > p_max:
        p_max = p1
    return E, dE, pd_next, p1, W, dW, b_next, ib, p_max


@njit
def load_pass(cells, p_lead, q_a, p_clip, clip):
    """Pressure, load, its linearised perturbation and outlet flux on a wetted grid.

    Returns (p, W_oil [N/m], dW_oil/dh0 [N/m²], q_b [m²/s], dq_a/dh0 [m/s],
    B = Σ Δ/G [m·Pa s/m³], ∫_a^b B(a, s) ds, dE/dh0 [m/s] with E = ∫_a^b e ds the
    squeeze flux over the span); with ``clip`` pressures below ``p_clip`` count
    as ``p_clip`` (half-Sommerfeld). ``p`` at the nodes is the flux form's
    (:func:`ringpack.reynolds.flux_pressure`).
    """
    n = cells.shape[1]
    # pass 1: D(b), B(b) for q' (p_Δ(a) = p_Δ(b) = 0)
    acc1 = (0.0, 0.0, 0.0, 0.0)
    for m in range(n):
        acc1 = _pass1_cell(cells[0, m], cells[2, m], cells[3, m], cells[4, m], cells[5, m], cells[6, m],
                           cells[7, m], q_a, acc1)
    D, Bs = acc1[2], acc1[3]
    dq = D / Bs if Bs > 0.0 else 0.0
    # pass 2: pressures and p_Δ at nodes, trapezoidal integrals
    p = np.empty(n + 1)
    p[0] = p_lead
    acc = (0.0, 0.0, 0.0, p_lead, 0.0, 0.0, 0.0, 0.0, p_lead)
    for m in range(n):
        acc = _pass2_cell(cells[0, m], cells[2, m], cells[3, m], cells[4, m], cells[5, m], cells[6, m],
                          cells[7, m], q_a, dq, p_clip, clip, acc)
        p[m + 1] = acc[3]
    E, dE, _, _, W, dW, _, ib, _ = acc
    return p, W, dW, q_a - E, dq, Bs, ib, dE


@njit
def load_pass_face(a, b, h0, p_lead, q_a, p_clip, clip, par, tx, tf, face):
    """:func:`load_pass` on the wetted cells of [a, b] read from the face grid, without building them.

    The cells are those of :func:`ringpack.facegrid.wetted_cells` (the two
    partial end cells evaluated, the face cells inside read from ``face``,
    which must hold :func:`~ringpack.facegrid.face_precompute` at ``h0``), in
    the same order, so the results are the same to the last bit; no array is
    allocated. Returns (W_oil, dW_oil/dh0, q_b, dq_a/dh0, B, ∫B ds, dE/dh0, p_max).
    """
    ds, hdot, ia, ib = span_cells(a, b, h0, par)
    if ia == ib:
        first = cell_between(a, b, h0, hdot, par, tx, tf)
        j_end = ia + 1          # no face cells, no last cell
        has_last = False
    else:
        first = cell_between(a, (ia + 1) * ds, h0, hdot, par, tx, tf)
        j_end = ib
        has_last = b > ib * ds
    last = cell_between(ib * ds, b, h0, hdot, par, tx, tf) if has_last else first
    # pass 1
    d, _, G, c, e, dG, dc, de = first
    acc1 = _pass1_cell(d, G, c, e, dG, dc, de, q_a, (0.0, 0.0, 0.0, 0.0))
    for j in range(ia + 1, j_end):
        acc1 = _pass1_cell(ds, face[F_G, j], face[F_C, j], face[F_E, j], face[F_DG, j], face[F_DC, j],
                           face[F_DE, j], q_a, acc1)
    if has_last:
        d, _, G, c, e, dG, dc, de = last
        acc1 = _pass1_cell(d, G, c, e, dG, dc, de, q_a, acc1)
    D, Bs = acc1[2], acc1[3]
    dq = D / Bs if Bs > 0.0 else 0.0
    # pass 2
    d, _, G, c, e, dG, dc, de = first
    acc = _pass2_cell(d, G, c, e, dG, dc, de, q_a, dq, p_clip, clip,
                      (0.0, 0.0, 0.0, p_lead, 0.0, 0.0, 0.0, 0.0, p_lead))
    for j in range(ia + 1, j_end):
        acc = _pass2_cell(ds, face[F_G, j], face[F_C, j], face[F_E, j], face[F_DG, j], face[F_DC, j],
                          face[F_DE, j], q_a, dq, p_clip, clip, acc)
    if has_last:
        d, _, G, c, e, dG, dc, de = last
        acc = _pass2_cell(d, G, c, e, dG, dc, de, q_a, dq, p_clip, clip, acc)
    E, dE, _, _, W, dW, _, ib_int, p_max = acc
    return W, dW, q_a - E, dq, Bs, ib_int, dE, p_max


@njit
def rupture_shift(h0, b, dq, de_span, par, tx, tf):
    """How the rupture point moves with the film, ``db/dh0`` at the new h0. [-]

    From differentiating the rupture condition ``c(b) + E(b) - q = 0``
    (continuous limit; the pressure condition fixes ``dq/dh0``):
    ``db/dh0 = -(∂c/∂h0 + ∂E/∂h0 - dq/dh0) / (∂c/∂s + e)`` at b. The load changes
    with it by ``(p_r + ∂W_gas/∂b) db/dh0`` (the film gains ``p_r db``, the
    unwetted face :func:`ringpack.gasface.leak_face_load` changes by ``∂W_gas/∂b``;
    zero where the film ruptures at the trailing gas pressure).
    """
    l0 = par[L0]
    ds = 1e-4 * l0
    hb = h0 + film_shape(b, par, tx, tf)
    _, _, e, _, dc, _ = cell_coefficients(hb, par[SV0] + par[SV1] * h0, par)
    slope = (film_shape(min(b + ds, l0), par, tx, tf) - film_shape(max(b - ds, 0.0), par, tx, tf)) / (
        min(b + ds, l0) - max(b - ds, 0.0))
    denom = dc * slope + e   # d(c + E)/ds at b: dc/dh = dc/dh0, dE/ds = e
    if denom == 0.0:
        return 0.0
    return -(dc + de_span - dq) / denom


@njit
def evaluate(h0, mode, q_target, a_max, par, tx, tf, face, cum, res):
    """Film solution at ``h0`` [m]: :func:`face_precompute` then :func:`evaluate_span`."""
    w_asp, dw_asp = face_precompute(h0, par, tx, tf, face, cum)
    evaluate_span(h0, mode, q_target, a_max, w_asp, dw_asp, par, tx, tf, face, cum, res)


@njit
def evaluate_span(h0, mode, q_target, a_max, w_asp, dw_asp, par, tx, tf, face, cum, res):
    """Film solution at ``h0`` [m]; fills ``res`` (rows R_*); ``w_asp``, ``dw_asp`` the face's asperity load.

    ``mode`` MODE_FLOODED (inlet at the leading edge), MODE_INLET (inlet fixed
    at ``a_max``; the starved searches of :mod:`ringpack.forcebalance` move it) or
    MODE_EMPTY (no film carries load: the ring rides on its asperities and dry
    gas pressures, the oil ``q_target`` passes under it; inlet and film end at
    ``a_max``). ``face``/``cum`` must hold :func:`face_precompute` at ``h0``
    (so several inlet positions can be tried at one film for the price of one).
    """
    l0 = par[L0]
    if mode == MODE_INLET:
        a = a_max
        b, q_a, regime = solve_span(h0, a, par, tx, tf, face, cum)
    elif mode == MODE_EMPTY:
        a, b, q_a, regime = a_max, a_max, q_target, REGIME_EMPTY
    else:
        a = 0.0
        b, q_a, regime = solve_span(h0, a, par, tx, tf, face, cum)
    clip = int(par[BC]) == HALF_SOMMERFELD
    vented = regime == REGIME_RUPTURE or regime == REGIME_EMPTY
    if vented:   # the unwetted face behind the film: a leak from the trailing gas to the meniscus
        w_gas, dw_gas, dw_gas_db = leak_face_load(b, rupture_pressure(par), dry_trailing_pressure(par), par, face,
                                                      cum)
    else:        # a full film reaches the trailing edge: no unwetted face behind it
        w_gas, dw_gas, dw_gas_db = par[P_TRAIL] * (l0 - b), 0.0, 0.0
    if regime == REGIME_EMPTY or b <= a:
        w_oil, dw_oil, q_b, p_max, dq = 0.0, 0.0, q_a, par[P_LEAD], 0.0
        dqa, dwa = 0.0, 0.0
    else:
        w_oil, dw_oil, q_b, dq, bsum, ib, de_span, p_max = load_pass_face(a, b, h0, par[P_LEAD], q_a, par[P_CAV],
                                                                          clip, par, tx, tf, face)
        jump = rupture_pressure(par) + dw_gas_db
        if regime == REGIME_RUPTURE and jump != 0.0:
            dw_oil += jump * rupture_shift(h0, b, dq, de_span, par, tx, tf)
        # inlet derivatives at fixed h0 (flux form, continuous limit; the rupture point's
        # movement drops out at first order): dq_a/da and dW/da
        g_a, c_a, e_a, _, _, _ = cell_coefficients(h0 + film_shape(a, par, tx, tf),
                                                   par[SV0] + par[SV1] * h0, par)
        dqa = (q_a - c_a) / (g_a * bsum) - e_a
        dwa = (q_a - c_a) / g_a * (b - a) - (e_a + dqa) * ib
        if clip and p_max < par[P_CAV]:
            p_max = par[P_CAV]
    res[R_W] = w_oil + par[P_LEAD] * a + w_gas + w_asp
    res[R_DW] = dw_oil + dw_gas + dw_asp
    res[R_A] = a
    res[R_B] = b
    res[R_QA] = q_a
    res[R_QB] = q_b
    res[R_PMAX] = p_max
    res[R_REGIME] = regime
    res[R_WOIL] = w_oil
    res[R_WASP] = w_asp
    res[R_DWASP] = dw_asp
    res[R_DQ] = dq
    res[R_DQA] = dqa
    res[R_DWA] = dwa


def make_par(profile, sliding_speed, viscosity, p_lead, p_trail, p_cav, p_sat, cavitation, nx,
             squeeze_v0=0.0, squeeze_v1=0.0, sigma=0.0, variance_ratio=0.0, flow_factors=False,
             e_composite=0.0, eta_beta_sigma=0.05, sigma_over_beta=1e-4, mu_s=0.0, tau0=0.0):
    """Pack the kernel parameter vector (layout in :mod:`ringpack.reynolds`). Validated."""
    kind, width, radius, xh0, tx, tf = profile.kernel_args()
    if isinstance(cavitation, str):
        if cavitation not in CAVITATION_CODES:
            raise InputError(f"cavitation = {cavitation!r} is not one of {sorted(CAVITATION_CODES)}")
        bc = CAVITATION_CODES[cavitation]
    else:
        bc = int(cavitation)
        if bc not in CAVITATION_CODES.values():
            raise InputError(f"cavitation = {cavitation!r} is not one of 0, 1, 2")
    if int(nx) != nx or nx < 10:
        raise InputError(f"nx = {nx!r} must be an integer >= 10")
    viscosity = check_finite("viscosity", viscosity, "Pa s")
    if viscosity <= 0.0:
        raise InputError(f"viscosity = {viscosity!r} Pa s must be > 0")
    for name, v in (("sliding_speed", sliding_speed), ("p_lead", p_lead), ("p_trail", p_trail),
                    ("p_cav", p_cav), ("p_sat", p_sat), ("squeeze_velocity", squeeze_v0),
                    ("sigma", sigma)):
        check_finite(name, v)
    if sigma < 0.0:
        raise InputError(f"sigma = {sigma!r} m must be >= 0")
    par = np.zeros(NPAR)
    par[L0], par[KIND], par[RADIUS], par[XH0] = width, kind, radius, xh0
    par[REV] = 1.0 if sliding_speed < 0.0 else 0.0
    par[SIGMA], par[VR], par[FLOWF] = sigma, variance_ratio, 1.0 if flow_factors else 0.0
    par[ETA], par[USPEED] = viscosity, abs(sliding_speed)
    par[SV0], par[SV1] = squeeze_v0, squeeze_v1
    par[P_LEAD], par[P_TRAIL], par[P_CAV], par[P_SAT] = p_lead, p_trail, p_cav, p_sat
    par[BC] = bc
    par[E_COMP], par[EBS], par[SOB] = e_composite, eta_beta_sigma, sigma_over_beta
    par[NX], par[MU_S], par[TAU0] = nx, mu_s, tau0
    return par, np.ascontiguousarray(tx, dtype=float), np.ascontiguousarray(tf, dtype=float)


def work_arrays(nx, par, tx, tf):
    """Scratch arrays (face, cum, res) for the kernels at ``nx`` nodes, profile rows filled."""
    face = np.empty((NFACE, nx - 1))
    face_profile(par, tx, tf, face)
    return face, np.empty((3, nx)), np.empty(NRES)


@dataclass(frozen=True)
class FilmResult:
    """Film solution of one ring (ring frame: x from the top edge).

    Attributes
    ----------
    x : ndarray
        Wetted-grid node positions, ascending. [m]
    p : ndarray
        Film pressure at ``x`` (half-Sommerfeld: before clipping). [Pa]
    h : ndarray
        Film thickness at ``x``. [m]
    load : float
        Hydrodynamic load ∫ p dx over the wetted length (clipped for
        half-Sommerfeld). [N/m]
    friction : float
        Viscous shear force on the ring, in the direction the liner moves
        relative to the ring. [N/m]
    x_inlet, x_cav : float
        Inlet meniscus and film end (rupture point or trailing edge). [m]
    flow : float
        Flux entering the film, in the direction of oil motion. [m²/s]
    flow_out : float
        Flux leaving the film at its trailing end. [m²/s]
    p_max : float
        Peak pressure. [Pa]
    regime : str
        "full", "rupture" or "empty".
    converged : bool
    """

    x: np.ndarray
    p: np.ndarray
    h: np.ndarray
    load: float
    friction: float
    x_inlet: float
    x_cav: float
    flow: float
    flow_out: float
    p_max: float
    regime: str
    converged: bool


_REGIME_NAMES = {0: "full", 1: "rupture", 2: "empty"}


def solve_film(profile, h0, sliding_speed, viscosity, p_lead=0.0, p_trail=0.0,
               cavitation="reynolds", nx=200, squeeze_velocity=0.0, p_cav=None, p_sat=0.0,
               method="flux", sigma=0.0, variance_ratio=0.0, flow_factors=False):
    """Solve the average Reynolds equation under one ring at a prescribed film ``h0``.

    Parameters
    ----------
    profile : BarrelProfile or TabulatedProfile
        Running-face profile. [m]
    h0 : float
        Minimum film thickness. [m]
    sliding_speed : float
        U = -v; > 0 moves oil from the top edge to the bottom edge. [m/s]
    viscosity : float
        Dynamic viscosity. [Pa s]
    p_lead, p_trail : float
        Gas pressure on the leading and trailing side. [Pa]
    cavitation : {"half-sommerfeld", "reynolds", "open-end"}
    nx : int
        Face-grid nodes (>= 10). [-]
    squeeze_velocity : float
        dh0/dt. [m/s]
    p_cav : float, optional
        Cavitation pressure, default ``p_trail``. [Pa]
    p_sat : float
        Saturation pressure for the open-end condition. [Pa]
    method : {"flux", "fdm"}
        ``fdm`` re-solves the converged wetted grid by the tridiagonal FDM
        (reference) and searches the rupture point with FDM solves.
    sigma, variance_ratio, flow_factors
        Composite roughness [m], variance ratio [-] and whether to use the
        Patir–Cheng factors (default smooth).

    Returns
    -------
    FilmResult
    """
    h0 = check_finite("h0", h0, "m")
    if h0 <= 0.0:
        raise InputError(f"h0 = {h0!r} m must be > 0")
    p_cav = p_trail if p_cav is None else p_cav
    par, tx, tf = make_par(profile, sliding_speed, viscosity, p_lead, p_trail, p_cav, p_sat,
                           cavitation, nx, squeeze_v0=squeeze_velocity, sigma=sigma,
                           variance_ratio=variance_ratio, flow_factors=flow_factors)
    face, cum, res = work_arrays(int(nx), par, tx, tf)
    evaluate(h0, MODE_FLOODED, 0.0, 0.0, par, tx, tf, face, cum, res)
    regime = int(res[R_REGIME])
    empty = regime == REGIME_EMPTY or res[R_B] <= res[R_A]
    nodes = np.empty(0) if empty else wetted_nodes(res[R_A], res[R_B], par)
    if method not in ("flux", "fdm"):
        raise InputError(f"method = {method!r} is not 'flux' or 'fdm'")
    if method == "fdm" and nodes.size:
        from .reference import fdm_film  # the reference imports this module
        return fdm_film(h0, par, tx, tf, regime, res[R_B])
    return _film_result(nodes, h0, par, tx, tf, res[R_QA], regime, res[R_B])


def _film_result(nodes, h0, par, tx, tf, q_a, regime, b, p=None):
    """Assemble a FilmResult (ring frame) from the flow-frame wetted grid."""
    l0 = par[L0]
    if nodes.size == 0:
        x = np.empty(0)
        return FilmResult(x, x, x, 0.0, 0.0, l0, l0, q_a, q_a, par[P_LEAD], _REGIME_NAMES[regime], True)
    cells = grid_cells(nodes, h0, par, tx, tf)
    clip = int(par[BC]) == HALF_SOMMERFELD
    p_flux, w, _, q_b, _, _, _, _ = load_pass(cells, par[P_LEAD], q_a, par[P_CAV], clip)
    p = p_flux if p is None else p
    if p is not p_flux:
        pc = np.maximum(p, par[P_CAV]) if clip else p
        w = float(np.sum(0.5 * cells[0] * (pc[:-1] + pc[1:])))
    f_shear = film_friction(cells, p, par)
    h = h0 + np.array([film_shape(s, par, tx, tf) for s in nodes])
    a = nodes[0]
    if par[REV] > 0.5:
        x = (l0 - nodes)[::-1]
        return FilmResult(x, p[::-1].copy(), h[::-1].copy(), w, f_shear, l0 - a, l0 - b, q_a, q_b,
                          float(p.max()), _REGIME_NAMES[regime], True)
    return FilmResult(nodes.copy(), p, h, w, f_shear, a, b, q_a, q_b, float(p.max()),
                      _REGIME_NAMES[regime], True)

