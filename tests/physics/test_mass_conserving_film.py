"""The film that carries its content (:mod:`ringpack.masscons`, Elrod–Adams / JFO).

Against the quasi-steady Reynolds film where both must agree (a flooded ring at
its steady state), and against conservation where the Reynolds film cannot
(reversals, starvation, a ring that lifts with no oil under it).
"""
import math

import numpy as np
import pytest

from ringpack import masscons as mc
from ringpack.content import film_content
from ringpack.model_io import load_model
from ringpack.reynolds import ETA, NX, P_CAV, P_LEAD, P_TRAIL, REV, USPEED
from ringpack.ring import (O_H0, O_QA, O_XEND, FilmStart, RingKernel, RingLoad, Tolerances,
                           solve_ring_kernel)
from ringpack.film import R_A, R_B

P_ABOVE, P_BELOW = 10e6, 5e6   # Pa: the top ring's gas under compression
ETA_OIL = 0.01                 # Pa s


@pytest.fixture(scope="module")
def top_ring():
    model = load_model("models/4t50mex_pack4.toml")
    ring = model.rings[0]
    return ring, RingKernel(ring, model)


def _set_direction(par, speed, forward):
    """Flow frame of a ring sliding at ``speed`` with oil entering at the top edge (forward) or bottom."""
    par[REV] = 0.0 if forward else 1.0
    par[USPEED] = abs(speed)
    par[ETA] = ETA_OIL
    p_lead, p_trail = (P_ABOVE, P_BELOW) if forward else (P_BELOW, P_ABOVE)
    par[P_LEAD], par[P_TRAIL], par[P_CAV] = p_lead, p_trail, p_trail
    return p_lead, p_trail


def _full_content(kern, h0, ws):
    """The content of a full film of minimum h0 (every node filled)."""
    nx = int(kern.par[NX])
    mc.ea_film(h0, np.zeros(nx), 0.0, 1.0, kern.par[P_LEAD], kern.par[P_TRAIL], kern.arrays(ws))
    c = ws[mc.W_V].copy()
    c[0] = c[-1] = 0.0
    return c


def _step(kern, h_start, w_applied, content, q_supply, dt, ws):
    """One equilibrium step: (status, h0, film result tuple, new content)."""
    par = kern.par
    status, h0, _, _, film = mc.ea_equilibrium(h_start, w_applied, w_applied, content, q_supply, dt,
                                               Tolerances(1e-10, 80), kern.arrays(ws))
    res = mc.ea_film(h0, content, q_supply, dt, par[P_LEAD], par[P_TRAIL], kern.arrays(ws), False, True)
    new = np.empty_like(content)
    mc.new_content(int(par[NX]), ws, new)
    return status, h0, res, new


def test_a_flooded_ring_at_its_steady_state_is_the_reynolds_film(top_ring):
    """Flooded inlet, rupture at the trailing gas: at the steady state JFO and the Reynolds condition agree.

    Measured: h0 1.32863 µm against 1.32898 µm (-0.026 %), the flux 4.0849e-6 against 4.0857e-6 m²/s
    (-0.02 %), the full zone ending at the Reynolds rupture point. Tolerances: 0.2 % and two face cells.
    """
    ring, kern = top_ring
    par = kern.par
    nx = int(par[NX])
    ws = mc.work_array(nx)
    speed = 5.0
    _set_direction(par, speed, True)
    out = np.empty(21)
    status = solve_ring_kernel(RingLoad(speed, 1.0, ETA_OIL, P_ABOVE, P_BELOW, 1.0, 1e-4, True),
                               FilmStart(5e-6, 0.0, 0.0, 0.0, 0.0, 0.0), kern.shape(ring.p_spring),
                               Tolerances(1e-10, 100), kern.arrays(), out)
    assert status == 0
    _set_direction(par, speed, True)
    w_applied = (P_ABOVE + ring.p_spring) * kern.width
    h = 10e-6
    content = _full_content(kern, h, ws)
    for _ in range(300):
        status, h, res, content = _step(kern, h, w_applied, content, 1e9, 2e-5, ws)
        assert status == mc.EA_CONVERGED
    ok, _, _, _, _, q_in, q_out, theta0, _ = res
    assert ok and theta0 == 1.0
    assert h == pytest.approx(out[O_H0], rel=2e-3)
    assert q_in == pytest.approx(out[O_QA], rel=2e-3)
    assert q_out == pytest.approx(q_in, rel=1e-6)  # steady: what enters leaves
    full = np.nonzero(ws[mc.W_FULL, 1:-1] > 0.5)[0] + 1
    ds = kern.width / (nx - 1)
    assert full[0] == 1
    assert abs(full[-1] * ds - out[O_XEND]) <= 2 * ds


@pytest.mark.parametrize("forward, tol", [(True, 1e-3), (False, 3e-3)], ids=["gas-falling", "gas-adverse"])
def test_a_starved_ring_at_its_steady_state_is_the_reynolds_film(top_ring, forward, tol):
    """Starved at 80, 50 and 30 % of the flooded flux: the steady state is the Reynolds film's starved one.

    The cavities' gas decides it (:func:`ringpack.masscons.cavity_pressures`): the inlet cavity holds
    the leading gas and the face behind the rupture the gas leaking in from the trailing edge, as the
    Reynolds film puts p_lead before its inlet and the leak of :mod:`ringpack.gasface` behind its
    rupture. Top ring at 5 m/s, 10 / 5 MPa, the groove at 10 MPa; 3,000 steps of 20 µs from a 2 µm film.
    Measured 2026-12-24, h0 against the Reynolds film's: oil entering on the 10 MPa side (the gas
    falls across the ring) -0.02 / +0.01 / +0.04 %; on the 5 MPa side (adverse: the downstroke after
    firing TDC) +0.14 / +0.08 / -0.09 % (with the striations' share of a cavity's load θ instead of θ^8:
    -0.79 / -0.88 / -1.29 %). With one cavity pressure min(p_lead, p_trail) (before 2026-12-24):
    -0.33 / -2.13 / -3.04 % and -11.3 / -2.7 / -3.7 %. Tolerances 0.1 % and 0.3 %; the film takes
    what arrives and passes it on (q_in = q_out = the supply to 1e-4).
    """
    ring, kern = top_ring
    par = kern.par
    nx = int(par[NX])
    ws = mc.work_array(nx)
    speed = 5.0
    direction = 1.0 if forward else -1.0
    out = np.empty(21)
    tol_r = Tolerances(1e-10, 100)
    shape = kern.shape(ring.p_spring)
    assert solve_ring_kernel(RingLoad(speed, direction, ETA_OIL, P_ABOVE, P_BELOW, 1.0, 1e-4, True),
                             FilmStart(5e-6, 0.0, 0.0, 0.0, 0.0, 0.0), shape, tol_r, kern.arrays(), out) == 0
    q_flooded = out[O_QA]
    w_applied = (P_ABOVE + ring.p_spring) * kern.width
    for share in (0.8, 0.5, 0.3):
        q_s = share * q_flooded
        dt = 1e-4
        assert solve_ring_kernel(RingLoad(speed, direction, ETA_OIL, P_ABOVE, P_BELOW, q_s * dt, dt, False),
                                 FilmStart(1e-6, 0.0, 0.0, 0.5, 0.0, 0.0), shape, tol_r, kern.arrays(), out) == 0
        h_reynolds = out[O_H0]
        assert out[O_QA] == pytest.approx(q_s, rel=1e-9)   # starved: it takes all that arrives
        _set_direction(par, speed, forward)
        h = 2e-6
        content = _full_content(kern, h, ws)
        for n in range(3000):
            status, h, res, content = _step(kern, h, w_applied, content, q_s, 2e-5, ws)
            assert status == mc.EA_CONVERGED, (share, n)
        _, _, _, _, _, q_in, q_out, theta0, _ = res
        assert theta0 < 1.0 and q_in == pytest.approx(q_s, rel=1e-4) and q_out == pytest.approx(q_s, rel=1e-4)
        assert h == pytest.approx(h_reynolds, rel=tol), share


def test_the_content_is_conserved_at_every_step_through_reversals_and_starvation(top_ring):
    """Σ content changes by exactly (q_in - q_out) Δt at every step, over 2,400 steps through 7 reversals.

    The sliding speed is sinusoidal (a reversal every 300 steps, the content turned round with the flow
    frame), the supply alternates between flooded and starved, the spring load varies by ±50 %. Required per step:
    |ΔΣ - (q_in - q_out) Δt| <= 1e-12 Σ (+1e-24); the fills within [0, 1] to 1e-12; and over the whole
    run the content equals the start plus what entered minus what left to 1e-11 relative.
    """
    ring, kern = top_ring
    par = kern.par
    nx = int(par[NX])
    ws = mc.work_array(nx)
    dt = 5e-5
    forward = True
    _set_direction(par, 5.0, forward)
    h = 3e-6
    content = _full_content(kern, h, ws)
    start = content.sum()
    entered = left = 0.0
    for n in range(2400):
        phase = 2.0 * math.pi * (n + 0.5) / 600.0
        speed = 6.0 * math.sin(phase)
        now_forward = speed >= 0.0
        if now_forward != forward:
            content = content[::-1].copy()   # the face stays; the flow frame turns round
            forward = now_forward
        _set_direction(par, speed, forward)
        q_supply = 1e9 if (n // 150) % 2 == 0 else 0.3 * abs(speed) * 2e-6
        # the groove gas behind the ring is the top side's; the spring load varies by ±50 %
        w_applied = (P_ABOVE + ring.p_spring * (1.0 + 0.5 * math.sin(3.0 * phase))) * kern.width
        status, h, res, new = _step(kern, h, w_applied, content, q_supply, dt, ws)
        assert status == mc.EA_CONVERGED, n
        ok, _, _, _, _, q_in, q_out, _, _ = res
        assert ok
        change = new.sum() - content.sum()
        assert abs(change - (q_in - q_out) * dt) <= 1e-12 * content.sum() + 1e-24, n
        fills = np.where(ws[mc.W_FULL, 1:-1] > 0.5, 1.0, ws[mc.W_TH, 1:-1])
        assert fills.min() >= -1e-12 and fills.max() <= 1.0 + 1e-12, n
        assert q_in * dt <= q_supply * dt * (1.0 + 1e-12) + 1e-30  # never more than arrives
        entered += q_in * dt
        left += q_out * dt
        content = new
    assert content.sum() == pytest.approx(start + entered - left, rel=1e-11)


def test_no_film_appears_without_the_oil_it_holds(top_ring):
    """A dry face under a falling load: the ring lifts, but no film fills the gap from nowhere.

    With nothing under the ring and nothing arriving, the content stays zero at every step while the
    load falls to a fifth and the asperities let the ring rise; the quasi-steady Reynolds film at the
    same h0 would hold a flooded film's oil (film_content > 0) that never reached it.
    """
    ring, kern = top_ring
    par = kern.par
    nx = int(par[NX])
    ws = mc.work_array(nx)
    _set_direction(par, 2.0, True)
    content = np.zeros(nx)
    h = 0.1e-6
    heights = []
    for n in range(60):
        # the spring load falls to a fifth
        w_applied = (P_ABOVE + ring.p_spring * (1.0 - 0.8 * min(n / 30.0, 1.0))) * kern.width
        status, h, res, content = _step(kern, h, w_applied, content, 0.0, 2e-5, ws)
        assert status == mc.EA_CONVERGED
        _, _, _, _, _, q_in, q_out, theta0, _ = res
        assert theta0 == 0.0 and q_in == 0.0 and q_out == 0.0
        assert content.max() == 0.0
        heights.append(h)
    assert heights[-1] > heights[0]  # the ring did rise
    # the Reynolds film at that h0 would hold oil: a flooded film over its wetted interval
    out = np.empty(21)
    solve_ring_kernel(RingLoad(2.0, 1.0, ETA_OIL, P_ABOVE, P_BELOW, 1.0, 1e-4, True),
                      FilmStart(heights[-1], 0.0, 0.0, 0.0, 0.0, 0.0), kern.shape(ring.p_spring),
                      Tolerances(1e-10, 100), kern.arrays(), out)
    held = film_content(kern.res[R_A], kern.res[R_B], out[O_H0], par, kern.tx, kern.tf, kern.face)
    assert held > 1e-9  # m³/m: ≈ 1.5 cm³ around the 500 mm bore


def _mixed_state(ring, kern, ws):
    """A state the film reached, full and cavitated nodes: 20 steps from a 3 µm film with a starved supply.

    Returns ``(h0, content, q_supply, dt, p_lead, p_trail)`` (the ring sliding at 4 m/s, oil entering at the top).
    """
    p_lead, p_trail = _set_direction(kern.par, 4.0, True)
    w_applied = (P_ABOVE + ring.p_spring) * kern.width
    h, dt, q_s = 3e-6, 5e-5, 4.0 * 1e-6
    content = _full_content(kern, h, ws)
    for _ in range(20):
        status, h, _, content = _step(kern, h, w_applied, content, q_s, dt, ws)
        assert status == mc.EA_CONVERGED
    return h, content, q_s, dt, p_lead, p_trail


def test_the_stiffness_is_the_derivative_of_the_face_load(top_ring):
    """dW/dh0 at a mixed full/cavitated state against a central difference (1e-4 relative)."""
    ring, kern = top_ring
    nx = int(kern.par[NX])
    ws = mc.work_array(nx)
    h0, content, q_s, dt, p_lead, p_trail = _mixed_state(ring, kern, ws)
    ok, w, dw, _, dw_asp, *_ = mc.ea_film(h0, content, q_s, dt, p_lead, p_trail, kern.arrays(ws))
    assert ok
    full = ws[mc.W_FULL, 1:-1] > 0.5
    assert 0 < full.sum() < nx - 2  # a mixed state
    d = 1e-5 * h0
    wp = mc.ea_film(h0 + d, content, q_s, dt, p_lead, p_trail, kern.arrays(ws))
    wm = mc.ea_film(h0 - d, content, q_s, dt, p_lead, p_trail, kern.arrays(ws))
    fd = (wp[1] - wm[1]) / (2 * d)
    assert dw == pytest.approx(fd, rel=1e-4)
    assert dw < 0.0


def test_a_film_solve_started_from_another_h0s_solution_is_the_cold_one(top_ring):
    """``warm``: the Newton started from the solution at another h0 (as each force balance's later solves are)
    lands on the film solved from the content's fills, and ``complete`` false leaves out only the fluxes.

    In the mixed state of the stiffness test, at steps of 5e-5 s and 1e-8 s (the graded dead centres':
    the balances' tolerance, a fraction of V/Δt, is widest there), the film at h0 from the solution at
    h0 (1 ± 1e-3), (1 + 1e-9) and (1 ± 1e-12): from the last the old solution meets the Newton's
    tolerance, and without its one step at least the load stayed up to 7.8e-9 off (measured with it
    left out). Measured: the load the same to 2.5e-16, the fills to 2.2e-16. Tolerances: 1e-12 of the
    load, 1e-12 on the fills.
    """
    ring, kern = top_ring
    nx = int(kern.par[NX])
    ws = mc.work_array(nx)
    h, content, q_s, _, p_lead, p_trail = _mixed_state(ring, kern, ws)
    worst_w, worst_fill = 0.0, 0.0
    for dt in (5e-5, 1e-8):
        cold = mc.ea_film(h, content, q_s, dt, p_lead, p_trail, kern.arrays(ws))
        assert cold[0]
        fills = ws[mc.W_TH].copy()
        assert 0 < (ws[mc.W_FULL, 1:-1] > 0.5).sum() < nx - 2  # a mixed state: the start matters
        for rel in (1e-3, -1e-3, 1e-9, 1e-12, -1e-12):
            mc.ea_film(h * (1.0 + rel), content, q_s, dt, p_lead, p_trail, kern.arrays(ws), False, True)
            warm = mc.ea_film(h, content, q_s, dt, p_lead, p_trail, kern.arrays(ws), False, True, None, True,
                              False)
            assert warm[0] and warm[8] >= 1
            worst_w = max(worst_w, abs(warm[1] - cold[1]) / abs(cold[1]))
            worst_fill = max(worst_fill, float(np.max(np.abs(ws[mc.W_TH] - fills))))
            assert warm[5] == warm[6] == warm[2] == 0.0   # not completed: no fluxes, no stiffness
    print(f"warm against cold: load {worst_w:.1e}, fills {worst_fill:.1e}")
    assert worst_w < 1e-12
    assert worst_fill < 1e-12


def test_bad_input_is_a_failed_solve_not_a_crash(top_ring):
    """NaN film or content: the solve reports failure (ok False / not converged), no exception."""
    ring, kern = top_ring
    par = kern.par
    nx = int(par[NX])
    ws = mc.work_array(nx)
    p_lead, p_trail = _set_direction(par, 4.0, True)
    ok = mc.ea_film(math.nan, np.zeros(nx), 0.0, 1e-4, p_lead, p_trail, kern.arrays(ws))[0]
    assert not ok
    bad = np.full(nx, math.nan)
    status = mc.ea_equilibrium(1e-6, 3e4, 3e4, bad, 1.0, 1e-4, Tolerances(1e-10, 20), kern.arrays(ws))[0]
    assert status != mc.EA_CONVERGED
