"""The unwetted face behind a film that does not seal: a gas leak (ringpack.gasface, docs/physics.md §4).

Checks: the leak against its closed form in a parallel gap; its derivatives against finite
differences; the thesis's value where the film ruptures at the trailing gas; and the case that
mattered (issue 19): the top ring of the 4T50ME-X pack in the first graded step after firing TDC,
in contact, downstroke, the cylinder gas (10.16 MPa) on its trailing edge and the land gas (5.08
MPa) on its leading edge. With the thesis's face at the trailing gas pressure behind a film
ruptured at its own inlet, the force balance R(h0) has its only sign change at h0 ≈ 1.18 µm,
where the asperities alone carry the spring: the ring "lifts" 1.2 µm in 1.6 µs. With the leak it
has one, in contact, next to the last film.
"""
from pathlib import Path

import numpy as np
import pytest

from ringpack import load_model
from ringpack.cavitation import REGIME_EMPTY, REGIME_RUPTURE, rupture_pressure
from ringpack.facegrid import face_precompute
from ringpack.film import MODE_FLOODED, R_B, R_REGIME, R_W, evaluate
from ringpack.gasface import leak_face_load
from ringpack.reynolds import C_B, ETA, F_DG, F_G, H_CEIL, H_FLOOR, L0, NX, P_CAV, P_LEAD, P_TRAIL, REV, SIGMA, SV0, \
    SV1, USPEED
from ringpack.ring import RingKernel

MODELS = Path(__file__).resolve().parents[2] / "models"


@pytest.fixture(scope="module")
def top_ring():
    model = load_model(MODELS / "4t50mex_pack4.toml")
    return model, RingKernel(model.rings[0], model)


def test_parallel_gap_against_the_closed_form():
    # uniform resistance: p² linear in s, ∫ p ds = (l0 - b) (2/3)(p_d³ - p_r³)/(p_d² - p_r²)
    nx, l0 = 401, 3e-3
    par = np.zeros(40)
    par[L0], par[NX] = l0, nx
    face = np.zeros((12, nx - 1))
    face[F_G] = 1e-12
    cum = np.zeros((3, nx))
    cum[C_B] = np.arange(nx) * (l0 / (nx - 1)) / 1e-12
    b, p_r, p_d = 0.7e-3, 5.08e6, 10.16e6
    w, _, dwb = leak_face_load(b, p_r, p_d, par, face, cum)
    exact = (l0 - b) * (2.0 / 3.0) * (p_d ** 3 - p_r ** 3) / (p_d ** 2 - p_r ** 2)
    assert w == pytest.approx(exact, rel=1e-6)
    # the load lies between the two gas pressures' and moves continuously with b
    assert p_r * (l0 - b) < w < p_d * (l0 - b)
    d = 1e-9
    fd = (leak_face_load(b + d, p_r, p_d, par, face, cum)[0]
          - leak_face_load(b - d, p_r, p_d, par, face, cum)[0]) / (2 * d)
    assert dwb == pytest.approx(fd, rel=1e-6)


def test_where_the_film_ruptures_at_the_trailing_gas_it_is_the_thesis_face(top_ring):
    _, k = top_ring
    face_precompute(2e-6, k.par, k.tx, k.tf, k.face, k.cum)
    w, dw, dwb = leak_face_load(1.2e-3, 3e5, 3e5, k.par, k.face, k.cum)
    assert (w, dw, dwb) == (3e5 * (k.par[L0] - 1.2e-3), 0.0, -3e5)


def test_derivatives_against_finite_differences(top_ring):
    _, k = top_ring
    par = k.par
    par[REV], par[USPEED], par[ETA], par[SV0], par[SV1] = 0.0, 5.0, 0.01, 0.0, 0.0
    b, p_r, p_d, h0 = 1.75e-3, 3e5, 2e6, 2e-6
    face_precompute(h0, par, k.tx, k.tf, k.face, k.cum)
    w, dw, dwb = leak_face_load(b, p_r, p_d, par, k.face, k.cum)
    d = 1e-9
    fd_b = (leak_face_load(b + d, p_r, p_d, par, k.face, k.cum)[0]
            - leak_face_load(b - d, p_r, p_d, par, k.face, k.cum)[0]) / (2 * d)
    assert dwb == pytest.approx(fd_b, rel=1e-6)
    face_precompute(h0 * (1 + 1e-6), par, k.tx, k.tf, k.face, k.cum)
    w_hi = leak_face_load(b, p_r, p_d, par, k.face, k.cum)[0]
    face_precompute(h0 * (1 - 1e-6), par, k.tx, k.tf, k.face, k.cum)
    w_lo = leak_face_load(b, p_r, p_d, par, k.face, k.cum)[0]
    assert dw == pytest.approx((w_hi - w_lo) / (4e-12), rel=1e-5)


def _post_firing_tdc(model, kern):
    """Ring 1 in the first graded step after firing TDC (the state the issue traced at 8280°)."""
    par = kern.par
    p_above, p_below = 10.16e6, 5.08e6                   # cylinder (trailing) and land (leading) gas
    c0, h_prev = 9e5, -0.003e-6                          # implicit squeeze [1/s], the last film [m]
    par[REV], par[USPEED], par[ETA] = 1.0, 2e-4, 0.01    # downstroke, just past TDC
    par[P_LEAD], par[P_TRAIL], par[P_CAV] = p_below, p_above, p_above
    par[SV0], par[SV1] = -c0 * h_prev, c0
    return (p_above + model.rings[0].p_spring) * kern.width, h_prev


def _sweep(kern, w_applied, thesis_face):
    par = kern.par
    hs = np.concatenate([np.linspace(par[H_FLOOR], 0.5 * par[SIGMA], 600),
                         np.geomspace(0.5 * par[SIGMA] * 1.0001, min(par[H_CEIL], 20e-6), 600)])
    r = np.empty(hs.size)
    for i, h in enumerate(hs):
        evaluate(h, MODE_FLOODED, 0.0, 0.0, par, kern.tx, kern.tf, kern.face, kern.cum, kern.res)
        r[i] = kern.res[R_W] - w_applied
        if thesis_face and int(kern.res[R_REGIME]) in (REGIME_RUPTURE, REGIME_EMPTY):
            b = kern.res[R_B]
            r[i] += par[P_CAV] * (par[L0] - b) - leak_face_load(b, rupture_pressure(par), par[P_CAV], par,
                                                                kern.face, kern.cum)[0]
    return hs, r


def test_one_equilibrium_after_firing_tdc_in_contact(top_ring):
    model, kern = top_ring
    w_applied, h_prev = _post_firing_tdc(model, kern)
    hs, r = _sweep(kern, w_applied, thesis_face=False)
    crossings = np.flatnonzero(np.sign(r[1:]) != np.sign(r[:-1]))
    assert crossings.size == 1, hs[crossings]
    h_root = hs[crossings[0]]
    assert abs(h_root - h_prev) < 0.02e-6, h_root        # the ring stays where it was, in contact
    # the thesis's face (the trailing gas behind the meniscus) has its only sign change where the
    # asperities carry just the spring: the spurious lift (the test can fail)
    hs, r_thesis = _sweep(kern, w_applied, thesis_face=True)
    lifted = np.flatnonzero(np.sign(r_thesis[1:]) != np.sign(r_thesis[:-1]))
    assert lifted.size >= 1 and 1.0e-6 < hs[lifted[-1]] < 1.4e-6, hs[lifted]
