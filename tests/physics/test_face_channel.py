"""Gas through a ring face no film seals (issue 22 item 1: the ring–liner path of a film that does not seal).

ringpack.facechannel: the viscous, isothermal, compressible channel flow of the gas across an open
ring face, K (p1² − p2²)/(24 μ R T), K = π D / ∫ ds/h³; the gas network adds it to a ring's end-gap
orifice when the ring's film had no wetted length in the step before.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from enginemodel.engine import EngineSimulator
from enginemodel.parameters import load_engine_params
from ringpack import PackInputs, PackSimulator, load_model
from ringpack import gasnetwork as gn
from ringpack.facechannel import (SUTHERLAND_MU0, SUTHERLAND_T0, channel_flow, face_conductance, gas_viscosity)
from ringpack.orifice import R_AIR
from ringpack.outputs import RingOutputs
from ringpack.profile import BarrelProfile

MODELS = Path(__file__).resolve().parents[2] / "models"
PERIMETER = math.pi * 0.5


def test_gas_viscosity_is_sutherlands_air():
    """μ0 at T0 exactly; 300 K: 1.846e-5 Pa s (White, Viscous Fluid Flow, table A-2 for air: 1.846e-5) within
    0.5 %; rising with the temperature."""
    assert gas_viscosity(SUTHERLAND_T0) == pytest.approx(SUTHERLAND_MU0, rel=1e-15)
    assert gas_viscosity(300.0) == pytest.approx(1.846e-5, rel=5e-3)
    assert gas_viscosity(300.0) < gas_viscosity(600.0) < gas_viscosity(1200.0)


def test_a_flat_face_is_the_parallel_channel():
    """A face of (practically) no curvature, no roughness: K = π D h³ / l0 to 1e-6."""
    flat = BarrelProfile(0.003, 1e6, 0.5)
    h = 1.0e-6
    assert face_conductance(flat, h, 0.0, PERIMETER) == pytest.approx(PERIMETER * h ** 3 / 0.003, rel=1e-6)


def _parabolic_resistance(a, r, x1, x2):
    """∫_x1^x2 dx / (a + x²/(2r))³, closed form (antiderivative of 1/(a + b x²)³)."""
    b = 1.0 / (2.0 * r)

    def prim(x):
        q = a + b * x * x
        return (x / (4.0 * a * q * q) + 3.0 * x / (8.0 * a * a * q)
                + 3.0 / (8.0 * a ** 2.5 * math.sqrt(b)) * math.atan(x * math.sqrt(b / a)))
    return prim(x2) - prim(x1)


@pytest.mark.parametrize("h, xh0", [(1e-6, 0.5), (0.3e-6, 0.5), (2e-6, 0.3)])
def test_a_barrel_face_against_the_closed_form(h, xh0):
    """The 4T50ME-X ring's face (2.96 mm, barrel radius 0.1 m, parabolic), no roughness: K from the
    trapezoidal integral within 1e-5 of the closed form at 0.3-2 µm films (measured 2026-12-23:
    largest 1.1e-6)."""
    width, r = 0.00296, 0.1
    face = BarrelProfile(width, r, xh0, shape="parabolic")
    exact = PERIMETER / _parabolic_resistance(h, r, -xh0 * width, (1.0 - xh0) * width)
    assert face_conductance(face, h, 0.0, PERIMETER) == pytest.approx(exact, rel=1e-5)


def test_roughness_keeps_a_face_in_contact_open():
    """At a nominal film of −0.2 µm the expected gap (σ 0.5 µm) keeps the face open: K > 0, and smaller than
    at +0.5 µm."""
    face = BarrelProfile(0.00296, 0.1, 0.5)
    k_contact = face_conductance(face, -0.2e-6, 0.5e-6, PERIMETER)
    assert 0.0 < k_contact < face_conductance(face, 0.5e-6, 0.5e-6, PERIMETER)


@pytest.mark.parametrize("p1, p2", [(5e6, 2e6), (2e5, 8e5), (3e5, 3e5)])
def test_channel_flow_direction_and_derivatives(p1, p2):
    """ṁ has the sign of p1 − p2, zero at equal pressures, and its derivatives are the central differences
    (1e-6)."""
    k = 1e-18
    w, a, b = channel_flow(p1, p2, 500.0, 450.0, k)
    assert math.copysign(1.0, w) == math.copysign(1.0, p1 - p2) or p1 == p2
    if p1 == p2:
        assert w == 0.0
    d = 1.0
    fd1 = (channel_flow(p1 + d, p2, 500.0, 450.0, k)[0] - channel_flow(p1 - d, p2, 500.0, 450.0, k)[0]) / (2 * d)
    fd2 = (channel_flow(p1, p2 + d, 500.0, 450.0, k)[0] - channel_flow(p1, p2 - d, 500.0, 450.0, k)[0]) / (2 * d)
    assert a == pytest.approx(fd1, rel=1e-6) and b == pytest.approx(fd2, rel=1e-6)
    assert channel_flow(p1, p2, 500.0, 450.0, 0.0) == (0.0, 0.0, 0.0)


def test_a_land_between_two_open_faces_settles_at_the_root_mean_square():
    """One land, no end gaps, both faces open with the same K at a uniform temperature: in the steady state
    K (p_c² − p²) = K (p² − p_s²), so p = sqrt((p_c² + p_s²)/2), and the mass flow is the formula's; the gas
    budget closed to rounding on the way."""
    t, k = 450.0, 2e-14
    geo = gn.NetworkGeometry((2e-5,), (0.0, 0.0), PERIMETER, 0.65, 1.4, (0.055,), (0.0415, 0.0715),
                             0.04, 2.2, 1.1, 2.8)
    s = gn.started(gn.fresh_state(2), geo, [1e5], 0.0, t, t)
    for _ in range(3000):
        s = gn.advance(s, geo, 6e6, 2e5, t, t, 0.0, 0.0, 2e-3, (0.0, 0.0), (k, k))
    p = gn.land_pressures(s)[0]
    assert p == pytest.approx(math.sqrt((6e6 ** 2 + 2e5 ** 2) / 2.0), rel=1e-9)
    out = gn.output_vector(s, np.zeros(8 + 1))
    assert out[0] == pytest.approx(k * (p ** 2 - 2e5 ** 2) / (24.0 * gas_viscosity(t) * R_AIR * t), rel=1e-9)
    assert abs(out[7]) < 1e-13


def test_without_open_faces_the_network_is_unchanged():
    """face_conductances None or zeros: the same state bit for bit as before the open-face path."""
    t = 450.0
    geo = gn.NetworkGeometry((2e-5,), (2e-6, 1e-6), PERIMETER, 0.65, 1.4, (0.055,), (0.0415, 0.0715),
                             0.04, 2.2, 1.1, 2.8)
    s0 = gn.started(gn.fresh_state(2), geo, [1e6], 0.0, t, t)
    a = gn.advance(s0, geo, 6e6, 2e5, t, t, 0.0, 0.0, 1e-4, (0.0, 0.0))
    b = gn.advance(s0, geo, 6e6, 2e5, t, t, 0.0, 0.0, 1e-4, (0.0, 0.0), (0.0, 0.0))
    assert np.array_equal(a, b)


def test_under_the_engine_an_empty_film_opens_its_face_and_only_then():
    """The 4T50ME-X pack with the network, the engine at 75 % load, 6 revolutions: after every step a ring's
    face conductance is > 0 exactly when its film had no wetted length (and it did not collapse); the bottom
    ring runs so in some of the steps (without the network 148 of the 1,440 communication steps of
    revolutions 3-6, measured 2026-12-23); both budgets stay closed."""
    model = load_model(MODELS / "4t50mex_pack4.toml")
    model = dataclasses.replace(model, gas=dataclasses.replace(model.gas, model="network"))
    eng = EngineSimulator(load_engine_params(MODELS / "engine_4t50mex.toml"))
    sim = PackSimulator(model)
    dt = math.radians(1.0) / abs(eng.outputs().crank_speed)
    i_in, i_cav = RingOutputs._fields.index("x_inlet"), RingOutputs._fields.index("x_cav")
    opened = np.zeros(sim.n_rings, dtype=int)
    for _ in range(6 * 360):
        o = eng.outputs()
        sim.step(PackInputs(o.crank_angle, o.crank_speed, o.p_cyl, o.p_scav, o.T_liner_top, o.T_liner_bottom), dt)
        eng.step(0.75, dt)
        k_face = sim._face_conductances()
        for k, r in enumerate(sim.outputs().rings):
            empty = abs(r[i_cav] - r[i_in]) <= 1e-9 and r.regime != 4
            assert (k_face[k] > 0.0) == empty, (k, r, k_face[k])
            opened[k] += empty
        assert abs(sim.gas_outputs()["mass_error"]) < 1e-13
    assert opened[-1] > 20, opened
    assert abs(sim.outputs().budget_error) < 1e-12
