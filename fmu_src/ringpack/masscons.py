"""A film that carries its content: JFO cavitation in the Elrod–Adams p–θ form, one ring, one step.

The quasi-steady Reynolds film of :mod:`ringpack.film` knows no more of the oil
under a ring than a number: after every reversal its new wetted interval wants
oil that is not there (docs/physics.md, "The oil under the rings"). Here the
oil under the ring is a field: at every face node j the content ``C_j`` (oil
per unit circumference in the node's control volume [m³/m]) is the state, and
one implicit (backward Euler) step of the mass-conserving average Reynolds
equation (Elrod & Adams 1974; Jakobsson–Floberg–Olsson conditions) moves it:

    (θ_j V_j(h0) - C_j) / Δt + q_{j+½} - q_{j-½} = 0,
    q_{m} = θ_up c_m - θ_hp G_m (p_{m+1} - p_m)/Δ,

    p_j ≥ p_c,j,  θ_j ≤ 1,  (p_j - p_c,j)(1 - θ_j) = 0

in the flow frame of :mod:`ringpack.reynolds` (s from the leading edge; the
face-grid nodes ``s_j = j Δ``; ``G``, ``c`` the Poiseuille coefficient and
Couette flux of the cell between nodes m and m+1 at its midpoint film, Patir–
Cheng factors included; ``V_j`` the expected gap h̄T integrated over the node's
control volume, the two edge half-cells lumped into the first and last
interior nodes; ``θ_up`` the fill of the cell's upstream node, ``θ_hp`` that of
its node of higher pressure). A full node
(θ = 1) carries pressure; a cavitated node (p = p_c) carries the fraction θ of
its gap as striations that the liner drags along (the Couette term). The
pressure flux of a cell carries the fill of its node of higher pressure
(:func:`_cell_flux`): between two cavities of one gas pressure nothing.

Gas in the cavities (:func:`cavity_pressures`): a cavity holds the gas of the
edge it is open to, as the Reynolds film's unwetted faces do. The node
balances' cavity pressure ``p_c,j`` is ``p_lead`` in a starved inlet's cavity
(before the first node the content fills) and the rupture pressure
``min(p_lead, p_trail)`` from there on (:func:`ringpack.cavitation.rupture_pressure`);
the gas of a cavity at higher pressure pushes its striations into a
neighbour of lower pressure (the pressure flux carries the fill of its
higher-pressure node, :func:`_cell_flux`), so the fluxes stay continuous in u
where a node next to the split fills. The face load of a cavity's unwetted
part is the gas leaking through the gap the oil leaves free,
from ``p_lead`` to ``p_trail`` (``W_PG``): behind the rupture the trailing
gas, where the Reynolds film puts the leak of :mod:`ringpack.gasface`. Both
are taken from the content (extrapolated to the step's end,
:func:`ringpack.packstep.ring_loop_mc`) at the start of a force balance and
kept for all its h0, so W(h0) is continuous; the leak enters only the load,
never the node balances (where, node-wise, it made the Newton cycle:
docs/physics.md, "The gas in the cavities"). A starved ring's steady state is
then the Reynolds film's to 0.04 % where the gas falls across the ring and to
0.14 % where it rises (tests/physics/test_mass_conserving_film.py).

Edges: node 0 (leading edge) holds ``p_lead`` and feeds the first cell with
the fill ``θ_0 = min(1, q_s / c_0)``, ``q_s = V_avail/Δt`` the oil in front of
the ring for the step (accumulated + swept, :mod:`ringpack.packstep`): a
flooded edge (θ_0 = 1) takes what the film passes and the rest stays in front;
a starved edge takes all that arrives and the film is partly filled until the
converging gap closes on it (starvation without an inlet search). The last
node holds ``p_trail``; the outflow is the flux of the last cell.

Discrete conservation: Σ_j C_j changes by exactly (q_in - q_out) Δt in a step
(to rounding), at every step, also across the reversals (the content stays
where it is on the face; only the flow frame turns round). The force balance
is a safeguarded Newton in h0 on ``R = W(h0) - W_applied`` with
``W = ∫_0^l0 p ds + W_asp`` (trapezoidal over the nodes) and the stiffness from
the linear system's derivative at the converged active set (one more
tridiagonal solve). The complementarity problem at a given h0 is solved by
active-set iteration (a tridiagonal solve in the mixed unknowns, p at full
nodes and θ at cavitated ones, then the nodes violating their condition
switch), started from the nodes the content fills.

References
----------
Elrod, H. G., Adams, M. L. (1974). A computer program for cavitation and
starvation problems. Cavitation and Related Phenomena in Lubrication, 37-41.
Giacopini, M., Fowell, M. T., Dini, D., Strozzi, A. (2010). A mass-conserving
complementarity formulation to study lubricant films in the presence of
cavitation. ASME J. Tribol. 132, 041702.
Woloszynski, T., Podsiadlo, P., Stachowiak, G. W. (2015). Efficient solution
of the Elrod–Adams cavitation problem by a Fischer–Burmeister–Newton method.
Tribol. Lett. 58, 18.
"""
from __future__ import annotations

import math

import numpy as np

from ._jit import njit
from .facegrid import face_precompute
from .friction import asperity_friction, cell_shear
from .reynolds import (_H_GAP_EXACT, _INV_SQRT_2PI, F_C, F_DC, F_DG, F_E, F_G, F_H, FLOWF, H_CEIL, H_FLOOR, L0, NX,
                       P_LEAD, P_TRAIL, REV, SIGMA, SV0, SV1, film_gap)
from .ring import O_IT, O_REL, Solution, set_flow_frame, write_outputs

#: rows of the work array ``ws`` (nx columns): node volume, its h0-derivative, pressure, fill, and scratch
#: (``W_HIST``: the content a BDF2 step starts from, :func:`ringpack.packstep.ring_loop_mc`; ``W_PC`` the
#: pressure a cavitated node holds, ``W_PG`` the gas pressure on its unwetted part, :func:`cavity_pressures`;
#: ``W_GC`` the content they are taken from, predicted at the step's end)
W_V, W_DV, W_P, W_TH, W_FULL, W_PC, W_LO, W_DI, W_UP, W_RHS, W_DZ, W_GAP, W_X, W_C, W_TC, W_TD, W_ST, W_HIST, W_PG, \
    W_GC = range(20)
N_WORK = 20

#: status codes of :func:`ea_equilibrium`
EA_CONVERGED, EA_MAX_ITER, EA_ACTIVE_SET, EA_COLLAPSED = 0, 1, 2, 3

_NEWTON_MAX = 200    # semismooth Newton iterations per film evaluation before it reports failure
_WARM_MAX = 12       # the same from the last h0's solution, before it starts again from the content's fills
_EDGE_DRY = 1.0 - 1e-15   # the fill of a leading edge that is not a full node though the supply would fill it
#: a cavitated node's face load: θ^k of it at the cavity pressure p_c, the rest at the gas W_PG (the striations
#: are at the gas pressure; only near full must the load go over to the full node's, continuously). k = 8: a
#: starved ring's steady state within 0.14 % of the Reynolds film's (k = 1: 1.3 %, 4: 0.31 %, 16: 0.24 %)
_NEAR_FULL_POWER = 8


def work_array(nx: int) -> np.ndarray:
    """Scratch of :func:`ea_film` for a face of ``nx`` nodes (allocated once per ring)."""
    return np.zeros((N_WORK, nx))


@njit(inline="always")
def _gap(h, dgap, sigma, rough):
    """Expected gap h̄T of a cell [m]: the content of a full cell per unit length.

    Rough: ``σ (H Φ(H) + φ(H))`` (:func:`ringpack.flowfactors.expected_gap`) with
    ``Φ(H) = dh̄T/dh`` the cell's ``dgap`` (``face[F_E]`` at unit squeeze rate,
    :func:`ringpack.reynolds.cell_coefficients`), so that only φ is evaluated here.
    """
    if rough:
        H = h / sigma
        if H > _H_GAP_EXACT:
            return h
        return sigma * (H * dgap + _INV_SQRT_2PI * math.exp(-0.5 * H * H))
    return film_gap(h, sigma)[0]


@njit
def node_volumes(h0, par, face, ws):
    """Fill ``ws[W_V]``, ``ws[W_DV]``: the full-film content of each interior node and d/dh0. [m³/m], [m²/m]

    Requires ``face`` from :func:`ringpack.facegrid.face_precompute` at ``h0``
    with ``par[SV0] = 1, par[SV1] = 0`` (so that ``face[F_E]`` is dh̄T/dh).
    """
    nx = int(par[NX])
    ds = par[L0] / (nx - 1)
    sigma = par[SIGMA]
    rough = par[FLOWF] > 0.5 and sigma > 0.0
    for m in range(nx - 1):
        ws[W_GAP, m] = _gap(face[F_H, m], face[F_E, m], sigma, rough)
    for j in range(nx):
        ws[W_V, j] = 0.0
        ws[W_DV, j] = 0.0
    for m in range(nx - 1):
        # cell m is shared by nodes m and m+1; the edge cells go wholly to their interior node
        v = ds * ws[W_GAP, m]
        dv = ds * face[F_E, m]
        if m == 0:
            ws[W_V, 1] += v
            ws[W_DV, 1] += dv
        elif m == nx - 2:
            ws[W_V, nx - 2] += v
            ws[W_DV, nx - 2] += dv
        else:
            ws[W_V, m] += 0.5 * v
            ws[W_DV, m] += 0.5 * dv
            ws[W_V, m + 1] += 0.5 * v
            ws[W_DV, m + 1] += 0.5 * dv
    return ds


@njit
def _thomas(n, ws, rhs_row, out_row):
    """Solve the tridiagonal rows W_LO/W_DI/W_UP (n unknowns) for ``ws[rhs_row]`` into ``ws[out_row]``.

    Thomas algorithm without pivoting; False if a pivot vanishes.
    """
    c = ws[W_TC]
    d = ws[W_TD]
    beta = ws[W_DI, 0]
    if beta == 0.0 or not math.isfinite(beta):
        return False
    c[0] = ws[W_UP, 0] / beta
    d[0] = ws[rhs_row, 0] / beta
    for k in range(1, n):
        beta = ws[W_DI, k] - ws[W_LO, k] * c[k - 1]
        if beta == 0.0 or not math.isfinite(beta):
            return False
        c[k] = ws[W_UP, k] / beta
        d[k] = (ws[rhs_row, k] - ws[W_LO, k] * d[k - 1]) / beta
    ws[out_row, n - 1] = d[n - 1]
    for k in range(n - 2, -1, -1):
        ws[out_row, k] = d[k] - c[k] * ws[out_row, k + 1]
    return True


@njit
def cavity_pressures(nx, p_lead, p_trail, content, face, ws):
    """``ws[W_PC]``, ``ws[W_PG]``: the pressure a cavitated node holds, and the gas on its unwetted part. [Pa]

    ``W_PC`` (the node balances' cavity pressure, the bound of a full node):
    ``p_lead`` in the inlet cavity, before the first node the content fills
    (at most up to the narrowest cell's downstream node: on a face the content
    fills nowhere the gas drops its pressure where the gap is narrowest);
    from there on the rupture pressure ``min(p_lead, p_trail)``
    (:func:`ringpack.cavitation.rupture_pressure`). Its gas pushes the
    striations of its cavity where the neighbour's pressure is lower
    (:func:`_cell_flux`).

    ``W_PG`` (the face load of a cavity's unwetted part, :func:`ea_film`): the
    gas leaking through the gap the oil leaves free, from ``p_lead`` at the
    leading edge to ``p_trail`` at the trailing edge, quasi-steady and
    isothermal as the Reynolds film's unwetted face (:mod:`ringpack.gasface`):
    ``p² = p_lead² + (p_trail² - p_lead²) R(s)/R(l0)``, each cell's resistance
    ``1/(G κ)`` with ``κ = (1 - f)³ + 1e-9`` of its mean fill f (a full cell
    seals). So a starved inlet's cavity holds the leading gas, the face behind
    the rupture the trailing gas, continuous in the content.

    Both from the content and ``ws[W_V]`` at the h0 of the call (:func:`node_volumes`);
    :func:`ea_equilibrium` keeps them for every h0 of one force balance, so
    that W(h0) is continuous.
    """
    narrow = 0
    for m in range(1, nx - 1):
        if face[F_H, m] < face[F_H, narrow]:
            narrow = m
    split = narrow + 1
    for j in range(1, narrow + 1):
        if content[j] >= ws[W_V, j]:
            split = j
            break
    p_r = min(p_lead, p_trail)
    for j in range(nx):
        ws[W_PC, j] = p_lead if j < split else p_r
    ws[W_PC, 0] = p_lead
    ws[W_PC, nx - 1] = p_trail
    # the leak: cumulative resistance into W_PG (then the pressures from it)
    r = 0.0
    ws[W_PG, 0] = 0.0
    f_r = _fill(1, content, ws)   # the edges take the fill of their interior neighbour
    for m in range(nx - 1):
        f_l = f_r
        f_r = _fill(min(m + 1, nx - 2), content, ws)
        f = 0.5 * (f_l + f_r)
        kappa = (1.0 - f) ** 3 + 1e-9
        g = face[F_G, m]
        r += 1.0 / (g * kappa) if g > 0.0 else 1e300
        ws[W_PG, m + 1] = r
    r_tot = ws[W_PG, nx - 1]
    span2 = p_trail * p_trail - p_lead * p_lead
    for j in range(nx):
        phi = ws[W_PG, j] / r_tot if r_tot > 0.0 and math.isfinite(r_tot) else 0.0
        ws[W_PG, j] = math.sqrt(max(p_lead * p_lead + span2 * phi, 0.0))


@njit(inline="always")
def _fill(j, content, ws):
    """The fill of interior node j from its content, within [0, 1]."""
    v = ws[W_V, j]
    if v <= 0.0:
        return 1.0
    return min(max(content[j] / v, 0.0), 1.0)


@njit(inline="always")
def _striation_share(th):
    """(θ^k, d(θ^k)/dθ): the share of a cavitated node's face at its cavity pressure (``_NEAR_FULL_POWER``)."""
    if th <= 0.0:
        return 0.0, 0.0
    t = 1.0
    for _ in range(_NEAR_FULL_POWER - 1):   # θ^(k-1) by products (a power call costs a tenth of a film solve)
        t *= th
    return t * th, _NEAR_FULL_POWER * t


@njit(inline="always")
def _pressure_scale(p_lead, p_trail):
    """S of the universal variable, p = p_c + S u at a full node [Pa]: every reader of u must take the same."""
    return max(abs(p_lead), abs(p_trail), 1e5)


@njit(inline="always")
def _node(j, u, nx, theta0, scale, ws):
    """(full, p, θ, dp/du, dθ/du) of node j at the universal variable ``u`` (edges: fixed)."""
    if j == 0:
        return theta0 >= 1.0, ws[W_PC, 0], theta0, 0.0, 0.0
    if j == nx - 1:
        return False, ws[W_PC, nx - 1], 0.0, 0.0, 0.0
    if u > 0.0:
        return True, ws[W_PC, j] + scale * u, 1.0, scale, 0.0
    return False, ws[W_PC, j], 1.0 + u, 0.0, 1.0


@njit(inline="always")
def _cell_flux(m, ul, ur, nx, theta0, scale, ds, face, ws):
    """Flux of cell m (nodes m, m+1) and its derivatives: (q, dq/du_m, dq/du_{m+1}, q_pressure). [m²/s]

    Couette from the upstream node's fill. The pressure flux ``G/Δ θ_up (p_m -
    p_{m+1})`` carries the fill ``θ_up`` of the node of higher pressure: both
    nodes full, a full node into a cavity of lower pressure (θ_up = 1), or the
    gas of a cavity at higher pressure pushing its liquid into the lower node
    (the inlet cavity's gas on the film behind the meniscus). Continuous in u
    where a node fills (θ → 1, p → p_c) and where the pressures cross; with one
    cavity pressure a cavity's gas never drives anything. The leading edge cell
    of a starved edge (θ0 < 1) takes no gas push: the bank in front gives what
    arrives, its Couette share, no more.
    """
    lf, pl, tl, dpl, dtl = _node(m, ul, nx, theta0, scale, ws)
    rf, pr, tr, dpr, dtr = _node(m + 1, ur, nx, theta0, scale, ws)
    c = face[F_C, m]
    g = face[F_G, m] / ds
    q_p = 0.0
    dq_l = c * dtl
    dq_r = 0.0
    if m == 0 and not lf:
        if rf and pr > pl:
            q_p = -g * (pr - pl)
            dq_l += g * dpl
            dq_r -= g * dpr
    elif pl >= pr:
        q_p = g * tl * (pl - pr)
        dq_l += g * (dtl * (pl - pr) + tl * dpl)
        dq_r -= g * tl * dpr
    else:
        q_p = g * tr * (pl - pr)
        dq_l += g * tr * dpl
        dq_r += g * (dtr * (pl - pr) - tr * dpr)
    return tl * c + q_p, dq_l, dq_r, q_p


@njit
def _residual(u, content, theta0, dt, nx, ds, scale, face, ws, jacobian):
    """Node balances ``r_j`` into ``ws[W_RHS]`` (row j-1) and, with ``jacobian``, their tridiagonal
    derivative in u into W_LO/W_DI/W_UP; returns Σ r². [m⁴/s²]"""
    inv_dt = 1.0 / dt
    ss = 0.0
    q_prev, _, dqp_r, _ = _cell_flux(0, 0.0, u[1], nx, theta0, scale, ds, face, ws)
    for j in range(1, nx - 1):
        q_next, dqn_l, dqn_r, _ = _cell_flux(j, u[j], u[j + 1] if j + 1 <= nx - 2 else 0.0, nx, theta0, scale,
                                             ds, face, ws)
        full, _, th, _, dth = _node(j, u[j], nx, theta0, scale, ws)
        r = (th * ws[W_V, j] - content[j]) * inv_dt + q_next - q_prev
        ws[W_RHS, j - 1] = r
        ss += r * r
        if jacobian:
            ws[W_DI, j - 1] = ws[W_V, j] * inv_dt * dth + dqn_l - dqp_r
            ws[W_UP, j - 1] = dqn_r if j + 1 <= nx - 2 else 0.0
        # the next node's inflow cell is this one; its derivative in u_j enters the next row's W_LO
        if jacobian and j + 1 <= nx - 2:
            ws[W_LO, j] = -dqn_l
        q_prev, dqp_r = q_next, dqn_r
    if jacobian:
        ws[W_LO, 0] = 0.0
    return ss


@njit
def _fluxes(u, theta0, nx, ds, scale, face, ws):
    """(q_in, q_out): the flux into the first cell and out of the last one. [m²/s]"""
    q_in = _cell_flux(0, 0.0, u[1], nx, theta0, scale, ds, face, ws)[0]
    q_out = _cell_flux(nx - 2, u[nx - 2], 0.0, nx, theta0, scale, ds, face, ws)[0]
    return q_in, q_out


@njit
def ea_film(h0, content, q_supply, dt, p_lead, p_trail, kern, edge_dry=False, keep_gas=False, gas_content=None,
            warm=False, complete=True):
    """Solve one step of the mass-conserving film at minimum film ``h0``.

    ``content`` (nx, flow frame; entries 0 and nx-1 unused) is the content at
    the step's start [m³/m]; ``q_supply`` the oil the leading edge can take,
    V_avail/Δt [m²/s]; ``kern`` the ring's :class:`~ringpack.ring.KernelArrays`
    (its ``work`` the rows of :func:`work_array`). The complementarity conditions are solved in the
    universal variable u (p = p_c + S u, θ = 1 for u > 0; θ = 1 + u, p = p_c
    for u ≤ 0; S a pressure scale): a semismooth Newton on the node balances,
    full steps without a line search, from the fills the content gives at
    this h0, one tridiagonal solve per iteration; piecewise linear, so once
    the full set is right the next step is exact. On return ``ws[W_P]`` holds the node pressures, ``ws[W_TH]``
    the fills, ``ws[W_FULL]`` 1 at the full nodes, ``ws[W_DZ]`` the solution u.

    ``keep_gas``: the cavities' gas (``ws[W_PC]``, ``ws[W_PG]``) of the last call
    at another h0 of the same step, else from ``gas_content`` (default: ``content``)
    at this h0 (:func:`cavity_pressures`). The Newton iterates are kept at θ >= 0.

    ``warm``: the Newton starts from the solution of the last call (``ws[W_DZ]``, at
    another h0 of the same step: its full set is nearly this one's) and, should it
    fail from there, again from the content's fills. ``complete`` false: the
    fluxes, the new content and the stiffness are left out (zeros returned; the
    force balance asks for what it needs, :func:`_complete`, :func:`_stiffness`).

    ``edge_dry``: the leading edge is not a full node even where the supply would
    fill it (its fill just below 1, 0 without a Couette flux), so the film takes
    the oil in front by the Couette flux only, not also by its pressure gradient
    (:func:`solve_ring_mc` where the film would draw more than arrives).

    Returns ``(ok, W, dW/dh0, W_asp, dW_asp/dh0, q_in, q_out, theta0, iterations)``:
    ``W`` the face pressure integral ∫_0^l0 p ds [N/m] (asperities apart; a cavity's
    face pressure θ^k p_c + (1 - θ^k) p_gas, k = ``_NEAR_FULL_POWER``) and its derivative
    at the solution [N/m²].
    """
    par, tx, tf, face, cum, ws = kern
    nx = int(par[NX])
    par[SV0] = 1.0
    par[SV1] = 0.0
    w_asp, dw_asp = face_precompute(h0, par, tx, tf, face, cum)
    ds = node_volumes(h0, par, face, ws)
    if not keep_gas:
        if gas_content is None:
            cavity_pressures(nx, p_lead, p_trail, content, face, ws)
        else:
            cavity_pressures(nx, p_lead, p_trail, gas_content, face, ws)
    c0 = face[F_C, 0]
    if c0 <= q_supply or c0 <= 0.0:
        theta0 = 1.0
    else:
        theta0 = max(q_supply, 0.0) / c0
    if edge_dry:   # the leading edge is not a full node: the oil in front enters by the Couette flux only
        theta0 = min(theta0, _EDGE_DRY) if c0 > 0.0 else 0.0
    scale = _pressure_scale(p_lead, p_trail)
    u = ws[W_DZ]
    ok, it = False, 0
    if warm:
        ok, it = _newton(u, content, theta0, dt, nx, ds, scale, face, ws, 1, _WARM_MAX)
    if not ok:
        _start_from_content(u, content, nx, ws)
        ok, it2 = _newton(u, content, theta0, dt, nx, ds, scale, face, ws, 0, _NEWTON_MAX)
        it += it2
    w = 0.5 * ds * (p_lead + p_trail)
    for j in range(1, nx - 1):
        full, p, th, _, _ = _node(j, u[j], nx, theta0, scale, ws)
        if not full:   # the cavity's gas, but for the striations of a node near full (continuous at θ = 1)
            wk = _striation_share(th)[0]
            p = wk * p + (1.0 - wk) * ws[W_PG, j]
        ws[W_P, j] = p
        ws[W_TH, j] = th
        ws[W_FULL, j] = 1.0 if full else 0.0
        w += ds * p
    ws[W_P, 0], ws[W_P, nx - 1] = p_lead, p_trail
    ws[W_TH, 0], ws[W_TH, nx - 1] = theta0, 0.0
    if not ok or not complete:
        return ok, w, 0.0, w_asp, dw_asp, 0.0, 0.0, theta0, it
    q_in, q_out = _complete(u, content, theta0, dt, nx, ds, scale, face, ws)
    dw = _stiffness(u, theta0, dt, nx, ds, scale, face, ws)
    return True, w, dw, w_asp, dw_asp, q_in, q_out, theta0, it


@njit
def _start_from_content(u, content, nx, ws):
    """The Newton's start: the fills the content gives at this h0 (full where it fills its gap, ``ws[W_V]``)."""
    for j in range(1, nx - 1):
        v = ws[W_V, j]
        fill = content[j] / v if v > 0.0 else 1.0
        u[j] = 1e-3 if fill >= 1.0 else fill - 1.0
    u[0] = 0.0
    u[nx - 1] = 0.0


@njit
def _newton(u, content, theta0, dt, nx, ds, scale, face, ws, min_it, max_it):
    """The node balances solved for u from its present value: ``(converged, iterations)``.

    Semismooth Newton, full steps, one tridiagonal solve per iteration, the
    iterates projected on θ >= 0; converged where the balances are below 1e-11
    of the largest flux or at the rounding of the pressure fluxes (a thick film:
    G/Δ p ≫ the net flux, the differences cancel). On return the Jacobian rows
    are those at u (:func:`_stiffness` reads them).
    """
    f_scale = 0.0
    g_scale = 0.0
    for j in range(1, nx - 1):
        f_scale = max(f_scale, ws[W_V, j] / dt, abs(face[F_C, j]))
        g_scale = max(g_scale, face[F_G, j] / ds)
    tol = max(1e-11 * f_scale, 1e-13 * g_scale * scale, 1e-30)
    n = nx - 2
    ss = _residual(u, content, theta0, dt, nx, ds, scale, face, ws, True)
    it = 0
    step = ws[W_ST]
    while it < max_it:
        r_max = 0.0
        for k in range(n):
            r_max = max(r_max, abs(ws[W_RHS, k]))
        if not math.isfinite(ss):
            return False, it
        if r_max <= tol and it >= min_it:
            return True, it
        it += 1
        for k in range(n):
            ws[W_RHS, k] = -ws[W_RHS, k]
        if not _thomas(n, ws, W_RHS, W_X):
            return False, it
        step[0] = 0.0
        step[nx - 1] = 0.0
        for j in range(1, nx - 1):
            step[j] = ws[W_X, j - 1]
        for j in range(1, nx - 1):
            # projected on θ >= 0: a negative fill would reverse the gas push on the striations
            u[j] = max(u[j] + step[j], -1.0)
        ss = _residual(u, content, theta0, dt, nx, ds, scale, face, ws, True)
    return False, it


@njit
def _complete(u, content, theta0, dt, nx, ds, scale, face, ws):
    """(q_in, q_out) of the solution u, and the new content into ``ws[W_C]``. [m²/s]

    The new content from the fluxes, so that it telescopes: Σ changes by
    (q_in - q_out) Δt to rounding whatever the solve's tolerance (it differs
    from θ_j V_j by the node residual × Δt).
    """
    q_in, q_out = _fluxes(u, theta0, nx, ds, scale, face, ws)
    ws[W_C, 0] = 0.0
    ws[W_C, nx - 1] = 0.0
    q_prev = q_in
    for j in range(1, nx - 1):
        q_next = _cell_flux(j, u[j], u[j + 1] if j + 1 <= nx - 2 else 0.0, nx, theta0, scale, ds, face, ws)[0]
        ws[W_C, j] = content[j] + dt * (q_prev - q_next)
        q_prev = q_next
    return q_in, q_out


@njit
def _stiffness(u, theta0, dt, nx, ds, scale, face, ws):
    """dW/dh0 of the face pressures at the solution: ``J du/dh0 = -∂r/∂h0``. [N/m²]

    J is the residual's derivative in u at the solution (same active set);
    ∂r/∂h0 at fixed u comes from V_j(h0), c(h0), G(h0): the Couette flux of a
    starved edge, θ0 c0 = q_s, does not change with h0.
    """
    # (the Jacobian of the last _residual call of ea_film is the one at the solution: rows W_LO/W_DI/W_UP)
    inv_dt = 1.0 / dt
    starved_edge = theta0 < 1.0
    dq_prev = 0.0
    for m in range(nx - 1):
        _, _, _, q_p = _cell_flux(m, u[m] if m >= 1 else 0.0, u[m + 1] if m + 1 <= nx - 2 else 0.0, nx, theta0,
                                  scale, ds, face, ws)
        if m == 0:
            th_l = 0.0 if starved_edge else 1.0
        else:
            th_l = _node(m, u[m], nx, theta0, scale, ws)[2]
        g = face[F_G, m]
        dq = th_l * face[F_DC, m] + (q_p * face[F_DG, m] / g if g > 0.0 else 0.0)
        if m >= 1:
            th = _node(m, u[m], nx, theta0, scale, ws)[2]
            ws[W_RHS, m - 1] = -(th * ws[W_DV, m] * inv_dt + dq - dq_prev)
        dq_prev = dq
    n = nx - 2
    if not _thomas(n, ws, W_RHS, W_X):
        return 0.0
    dw = 0.0
    for j in range(1, nx - 1):
        if u[j] > 0.0:
            dw += ds * scale * ws[W_X, j - 1]
        else:          # θ = 1 + u: the striations' share θ^k of the face load
            dw += ds * (ws[W_PC, j] - ws[W_PG, j]) * _striation_share(1.0 + u[j])[1] * ws[W_X, j - 1]
    return dw


@njit
def new_content(nx, ws, out):
    """The content at the step's end into ``out`` (flow frame; of the last :func:`ea_film`); returns its sum.

    ``C_j + Δt (q_{j-½} - q_{j+½})`` from the solution's fluxes: θ_j V_j to the solve's
    tolerance, and conserved to rounding. [m³/m]
    """
    total = 0.0
    for j in range(nx):
        out[j] = ws[W_C, j]
        total += out[j]
    return total


@njit
def ea_equilibrium(h_start, w_applied, w_ref, content, q_supply, dt, tol, kern, edge_dry=False, keep_gas=False,
                   gas_content=None):
    """Force balance of the mass-conserving film: h0 with ``W(h0) + W_asp(h0) = W_applied``.

    Safeguarded Newton in h0 with the stiffness of :func:`ea_film`: a bracket
    ``lo < h0 < hi`` with ``R(lo) > 0 > R(hi)`` from every iterate, bisection
    where the Newton step leaves it, the stiffness is not negative or the last
    step did not halve the residual (W(h0) steep between flat ends), between
    the film bounds ``par[H_FLOOR]`` and ``par[H_CEIL]``. Stops at
    ``|R| < tol.rtol·w_ref`` within ``tol.max_iter`` film solves (``tol``
    :class:`~ringpack.ring.Tolerances`, ``kern`` as :func:`ea_film`). Returns
    ``(status, h0, iterations, |R|/w_ref, film)``;
    ``EA_COLLAPSED`` when the film still carries more than the load at the
    groove clearance (the ring lifts off the liner, physics.md §5).
    On return the work arrays hold the solution at the returned h0, and
    ``film`` is :func:`ea_film`'s result there (when converged; its stiffness,
    not wanted there, 0). Each film solve after the first starts its Newton from
    the last one's solution (``warm``), and only a balance that goes on asks for
    the stiffness, only the converged one for the fluxes and the new content:
    2.3 Newton iterations per film solve instead of 4 under the engine
    (docs/physics.md, "The cost of the film that carries its content"). The cavities'
    gas comes from the first evaluation (at ``h_start``, from ``gas_content``)
    and holds for all (``keep_gas``: from the call before, as :func:`ea_film`).
    """
    rtol, max_iter = tol.rtol, tol.max_iter
    par = kern.par
    ws = kern.work
    u = ws[W_DZ]
    nx = int(par[NX])
    ds = par[L0] / (nx - 1)
    scale = _pressure_scale(par[P_LEAD], par[P_TRAIL])
    h_floor = par[H_FLOOR]
    h_ceil = par[H_CEIL]
    lo = h_floor
    hi = h_ceil
    have_lo = False
    have_hi = False
    h = min(max(h_start, h_floor), h_ceil)
    it = 0
    rel = math.inf
    r_last = math.inf
    film = (False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0)
    while it < max_iter:
        it += 1
        film = ea_film(h, content, q_supply, dt, par[P_LEAD], par[P_TRAIL], kern, edge_dry, keep_gas, gas_content,
                       it > 1, False)
        keep_gas = True   # the cavities' gas of the first evaluation (h_start) for all: W(h0) continuous
        ok, w, w_asp, dw_asp, theta0 = film[0], film[1], film[3], film[4], film[7]
        if not ok:
            return EA_ACTIVE_SET, h, it, rel, film
        r = w + w_asp - w_applied
        rel = abs(r) / w_ref
        if rel < rtol:   # the fluxes and the new content at the solution (the stiffness is not wanted)
            q_in, q_out = _complete(u, content, theta0, dt, nx, ds, scale, kern.face, ws)
            film = (True, w, 0.0, w_asp, dw_asp, q_in, q_out, theta0, film[8])
            return EA_CONVERGED, h, it, rel, film
        dw = _stiffness(u, theta0, dt, nx, ds, scale, kern.face, ws) + dw_asp
        if r > 0.0:
            lo, have_lo = h, True
            if h >= h_ceil:
                return EA_COLLAPSED, h, it, rel, film
        else:
            hi, have_hi = h, True
        h_new = h - r / dw if dw < 0.0 else math.nan
        inside = math.isfinite(h_new) and h_new > lo and h_new < hi
        # a Newton step that did not halve the residual (W(h0) steep between flat ends: the steps
        # alternate across the root) gives way to bisection
        slow = have_lo and have_hi and abs(r) > 0.5 * r_last
        r_last = abs(r)
        if slow or not inside:
            if have_lo and have_hi:
                h_new = 0.5 * (lo + hi)
            elif have_lo:  # load too high everywhere tried: open the film
                h_new = min(h_ceil, h + max(abs(h), 1e-7) * 3.0)
            else:
                h_new = max(h_floor, h - max(abs(h), 1e-7) * 0.75)
        if have_lo and have_hi and abs(hi - lo) <= 1e-15 * max(abs(hi), 1e-9):
            return EA_MAX_ITER, h, it, rel, film
        h = h_new
    return EA_MAX_ITER, h, it, rel, film



# ---- one ring of the pack, one step (:func:`ringpack.packstep.ring_loop_mc`, ``[numerics] film``) -----------

@njit
def _ring_friction(nx, ds, u, theta0, scale, par, face, ws):
    """Viscous shear of the film on the ring in +s [N/m]: each cell's shear times its mean fill.

    The shear stress of :func:`ringpack.friction.cell_shear`; in a cell with a
    full node the pressure gradient acts where the pressure flux does
    (:func:`_cell_flux`); cavitated striations shear in proportion to their fill
    (the Elrod–Adams reading of the Couette shear).
    """
    total = 0.0
    for m in range(nx - 1):
        ul = u[m] if m >= 1 else 0.0
        ur = u[m + 1] if m + 1 <= nx - 2 else 0.0
        _, pl, tl, _, _ = _node(m, ul, nx, theta0, scale, ws)
        _, pr, tr, _, _ = _node(m + 1, ur, nx, theta0, scale, ws)
        q_p = _cell_flux(m, ul, ur, nx, theta0, scale, ds, face, ws)[3]
        if m + 1 == nx - 1:
            tr = tl  # the trailing edge holds no fill of its own: the last node's
        fill = 0.5 * (tl + tr)
        dpds = (pr - pl) / ds if q_p != 0.0 else 0.0
        total += fill * cell_shear(ds, face[F_H, m], dpds, par)
    return total


@njit
def solve_ring_mc(content_body, gas_body, load, h_start, shape, tol, kern, out):
    """Force balance of one ring with the mass-conserving film over one step; fills ``out`` (rows ``ring.O_*``).

    ``content_body`` (nx, ring frame: node j at x = j l0/(nx-1) from the top
    edge) is the ring's content at the step's start and is replaced by the
    content at its end; ``gas_body`` (same frame) the content the cavities' gas
    is taken from (:func:`cavity_pressures`; the pack passes it extrapolated to
    the step's end). ``h_start`` [m] starts the force balance. The rest as
    :func:`ringpack.ring.solve_ring_kernel`: ``load``
    (:class:`~ringpack.ring.RingLoad`: the speed where the film is solved, the
    direction, η, the gas pressures, the oil in front, ``dt`` > 0, the flooded
    supply), ``shape`` (:class:`~ringpack.ring.RingShape`), ``tol``
    (:class:`~ringpack.ring.Tolerances`: ``rtol`` and ``max_iter``), ``kern``
    (:class:`~ringpack.ring.KernelArrays`, its ``work`` the rows of
    :func:`work_array`). Collapse (physics.md §5) as there: the ring lifts to
    the groove clearance when the gas on the bare face outweighs the back
    pressure and spring, or the film still carries more at the clearance; the
    content then passes under it with the liner (the film is solved at the
    clearance).

    Returns the status: ``EA_CONVERGED`` or the failure (``out[O_REL]``,
    ``out[O_IT]`` the residual and iterations).
    """
    sliding_speed, direction, eta, p_above, p_below, v_avail, dt, flooded_supply = load
    p_spring, l0, xh0 = shape
    par, face, ws = kern.par, kern.face, kern.work
    nx = int(par[NX])
    rev, p_lead, p_trail = set_flow_frame(par, direction, sliding_speed, eta, p_above, p_below)
    flow = np.empty(nx)
    gas = np.empty(nx)
    for j in range(nx):
        flow[j] = content_body[nx - 1 - j] if rev else content_body[j]
        gas[j] = gas_body[nx - 1 - j] if rev else gas_body[j]
    w_applied = (p_above + p_spring) * l0
    w_ref = max(w_applied, p_spring * l0, 1e-12)
    q_supply = 1e300 if flooded_supply else max(v_avail, 0.0) / dt
    a_max = (1.0 - xh0) * l0 if rev else xh0 * l0
    collapsed = p_lead * a_max + min(p_lead, p_trail) * (l0 - a_max) > w_applied
    it = 0
    rel = 0.0
    h0 = par[H_CEIL]
    film = (False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0)
    if not collapsed:
        status, h0, it, rel, film = ea_equilibrium(h_start, w_applied, w_ref, flow, q_supply, dt, tol, kern, False,
                                                   False, gas)
        if status == EA_CONVERGED and film[5] > q_supply and film[7] >= 1.0:
            # the film draws more than arrives (its pressure pulls oil in besides the Couette flux): the bank
            # runs dry at the edge, which then passes the Couette share of what there is, at most
            status, h0, it2, rel, film = ea_equilibrium(h0, w_applied, w_ref, flow, q_supply, dt, tol, kern, True,
                                                        True)
            it += it2
        if status == EA_COLLAPSED:
            collapsed = True
            h0 = par[H_CEIL]
        elif status != EA_CONVERGED:
            out[O_IT] = it
            out[O_REL] = rel
            return status
    if collapsed:  # the content passes under the ring at the groove clearance
        film = ea_film(h0, flow, q_supply, dt, p_lead, p_trail, kern, False, False, gas)
        it += 1
        if film[0] and film[5] > q_supply and film[7] >= 1.0:
            film = ea_film(h0, flow, q_supply, dt, p_lead, p_trail, kern, True, True)
            it += 1
    ok, w_asp, q_in, q_out, theta0 = film[0], film[3], film[5], film[6], film[7]
    out[O_IT] = it
    out[O_REL] = 0.0 if collapsed else rel
    if not ok:
        return EA_ACTIVE_SET
    for j in range(nx):   # the new content (new_content's), back into the ring frame
        content_body[j] = ws[W_C, nx - 1 - j] if rev else ws[W_C, j]
    u = ws[W_DZ]
    ds = l0 / (nx - 1)
    scale = _pressure_scale(p_lead, p_trail)
    first = -1
    last = -1
    p_max = max(p_lead, p_trail)
    w_film = 0.0
    for j in range(1, nx - 1):
        if ws[W_FULL, j] > 0.5:
            if first < 0:
                first = j
            last = j
            w_film += ds * ws[W_P, j]
            p_max = max(p_max, ws[W_P, j])
    a = first * ds if first >= 0 else a_max
    b = last * ds if last >= 0 else a_max
    f_oil_s = _ring_friction(nx, ds, u, theta0, scale, par, face, ws) if sliding_speed != 0.0 else 0.0
    f_asp_s = asperity_friction(face, w_asp, par)[0] if sliding_speed != 0.0 else 0.0
    write_outputs(out, Solution(h0, a, b, q_in, q_out, p_max, w_film, w_asp, f_oil_s, f_asp_s, theta0 < 1.0,
                                collapsed, 0.0, 0.0), w_applied, rev, load, shape, kern)
    return EA_CONVERGED


def full_content(kern, h0: float) -> np.ndarray:
    """Content of a full film of minimum ``h0`` under a ring, per face node in the ring frame. [m³/m]

    The start of every ring's content (:meth:`ringpack.pack.PackSimulator.reset`);
    its sum is the store under the ring.
    """
    par = kern.par.copy()
    par[REV] = 0.0
    nx = int(par[NX])
    ws = work_array(nx)
    face = kern.face.copy()
    cum = kern.cum.copy()
    par[SV0] = 1.0
    par[SV1] = 0.0
    face_precompute(h0, par, kern.tx, kern.tf, face, cum)
    node_volumes(h0, par, face, ws)
    c = ws[W_V].copy()
    c[0] = 0.0
    c[-1] = 0.0
    return c
