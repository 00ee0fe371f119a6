"""The gas network of the ring pack (``[gas] model = "network"``, :mod:`ringpack.gasnetwork`).

Analytic checks of the orifice and of the implicit integration (one land between two fixed
pressures: its steady pressure, choked and subsonic; a land discharging through a choked gap:
backward Euler's exact geometric decay, and the exponential it converges to), the gas budget over
a long run, the collapse valve (its opening, its criterion against the ring's force balance, a steady
land behind a collapsed ring, its convergence with the step), the trends (blow-by with the end gap and
with the engine load), the coupling to the rings and bad input.

The isentropic flow function below is written out from the textbook (Heywood 1988, App. C,
eqs. C.8-C.9) for these tests, not imported from the code under test.
"""
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from enginemodel.engine import EngineSimulator
from enginemodel.parameters import load_engine_params
from ringpack import PackInputs, PackSimulator, load_model
from ringpack import gasnetwork as gn
from ringpack.errors import InputError, ModelFileError
from ringpack.gas import inter_ring_pressures
from ringpack.model_io import model_from_toml_string
from ringpack.orifice import LINEAR_RATIO, R_AIR, critical_ratio, orifice_flow
from ringpack.simulation import simulate

MODELS = Path(__file__).resolve().parents[2] / "models"
GAMMA = 1.4
CD = 0.65


def _psi(r, gamma=GAMMA):
    """Heywood (C.8)/(C.9): the isentropic flow function, subsonic or choked."""
    rc = (2.0 / (gamma + 1.0)) ** (gamma / (gamma - 1.0))
    if r <= rc:
        return math.sqrt(gamma) * (2.0 / (gamma + 1.0)) ** ((gamma + 1.0) / (2.0 * (gamma - 1.0)))
    return math.sqrt(2.0 * gamma / (gamma - 1.0) * (r ** (2.0 / gamma) - r ** ((gamma + 1.0) / gamma)))


def _geometry(volume, areas, t=450.0):
    """One land (two rings) at a uniform temperature ``t`` [K] (the liner's top and bottom equal)."""
    return gn.NetworkGeometry((volume,), tuple(areas), math.pi * 0.5, CD, GAMMA, (0.055,), (0.0415, 0.0715),
                              0.04, 2.2, 1.1, 2.8)


def _steady(geo, p_cyl, p_scav, p0, t=450.0, dt=1e-3, steps=4000):
    s = gn.started(gn.fresh_state(2), geo, [p0], 0.0, t, t)
    for _ in range(steps):
        s = gn.advance(s, geo, p_cyl, p_scav, t, t, 0.0, 0.0, dt, (0.0, 0.0))
    return s


# ------------------------------------------------------------------ the orifice
def test_choked_flow_and_critical_ratio_are_the_textbook_values():
    # gamma = 1.4: critical ratio 0.5283, choked psi 0.6847 (Heywood App. C)
    assert critical_ratio(1.4) == pytest.approx(0.528282, abs=1e-6)
    w, d1, d2 = orifice_flow(5e6, 1e6, 450.0, 450.0, 1e-6, CD, GAMMA)
    assert w == pytest.approx(CD * 1e-6 * 5e6 * 0.684731 / math.sqrt(R_AIR * 450.0), rel=1e-6)
    assert d2 == 0.0 and d1 == pytest.approx(w / 5e6, rel=1e-12)   # choked: independent of p_d
    assert orifice_flow(1e6, 5e6, 300.0, 450.0, 1e-6, CD, GAMMA)[0] == pytest.approx(-w, rel=1e-12)  # upstream T


def test_subsonic_flow_approaches_bernoulli_at_small_pressure_differences():
    p_u, t = 1e6, 450.0
    for r in (0.99, 0.995):
        w = orifice_flow(p_u, r * p_u, t, t, 1e-6, CD, GAMMA)[0]
        bernoulli = CD * 1e-6 * math.sqrt(2.0 * p_u / (R_AIR * t) * (1.0 - r) * p_u)
        assert w == pytest.approx(bernoulli, rel=0.01)   # compressibility: below 1 % at 1 % drop


@pytest.mark.parametrize("p2", [3e5, 7e5, 9.9e5, 0.9995e6, 1.0005e6, 1.2e6, 4e6])
def test_orifice_derivatives_match_finite_differences(p2):
    p1, e = 1e6, 1.0
    w, d1, d2 = orifice_flow(p1, p2, 400.0, 500.0, 1e-6, CD, GAMMA)
    f = lambda a, b: orifice_flow(a, b, 400.0, 500.0, 1e-6, CD, GAMMA)[0]  # noqa: E731
    assert d1 == pytest.approx((f(p1 + e, p2) - f(p1 - e, p2)) / (2 * e), rel=1e-5, abs=1e-16)
    assert d2 == pytest.approx((f(p1, p2 + e) - f(p1, p2 - e)) / (2 * e), rel=1e-5, abs=1e-16)


def test_flow_is_continuous_where_it_turns_linear():
    p_u = 2e6
    r = LINEAR_RATIO
    below = orifice_flow(p_u, r * p_u * (1 - 1e-12), 450.0, 450.0, 1e-6, CD, GAMMA)[0]
    above = orifice_flow(p_u, r * p_u * (1 + 1e-12), 450.0, 450.0, 1e-6, CD, GAMMA)[0]
    assert above == pytest.approx(below, rel=1e-8)
    assert orifice_flow(p_u, p_u, 450.0, 450.0, 1e-6, CD, GAMMA)[0] == 0.0


# ------------------------------------------------------------------ steady land: analytic
def test_steady_land_between_two_choked_gaps_is_the_area_ratio():
    """Both gaps choked at one temperature: A1 p_cyl = A2 p_land, so p_land = p_cyl A1/A2."""
    geo = _geometry(2e-5, (1e-6, 4e-6))
    s = _steady(geo, 1e7, 1e5, 3e5)
    p = gn.land_pressures(s)[0]
    assert p == pytest.approx(2.5e6, rel=1e-10)
    assert p / 1e7 < critical_ratio(GAMMA) and 1e5 / p < critical_ratio(GAMMA)   # both choked indeed
    out = gn.output_vector(s, np.empty(9))
    assert out[0] == pytest.approx(CD * 1e-6 * 1e7 * _psi(0.0) / math.sqrt(R_AIR * 450.0), rel=1e-9)


def test_steady_land_between_two_subsonic_gaps_solves_the_flow_balance():
    """Both subsonic: p_cyl psi(p/p_cyl) = p psi(p_scav/p), solved here by bisection."""
    p_cyl, p_scav = 3e5, 2e5
    geo = _geometry(2e-5, (1e-6, 1e-6))
    lo, hi = p_scav, p_cyl
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if p_cyl * _psi(mid / p_cyl) > mid * _psi(p_scav / mid):
            lo = mid
        else:
            hi = mid
    s = _steady(geo, p_cyl, p_scav, p_scav)
    p = gn.land_pressures(s)[0]
    assert p == pytest.approx(lo, rel=1e-9)
    assert p / p_cyl > critical_ratio(GAMMA) and p_scav / p > critical_ratio(GAMMA)   # both subsonic


def test_land_discharging_through_a_choked_gap_decays_geometrically():
    """Ring 1 sealed, the land empties through ring 2, choked: dp/dt = -p/tau,
    tau = V/(Cd A psi* sqrt(R T)). Backward Euler gives p0/(1 + dt/tau)^n exactly, and converges
    to p0 exp(-t/tau) at first order."""
    v, a, t = 2e-5, 1e-6, 450.0
    geo = _geometry(v, (0.0, a))
    tau = v / (CD * a * _psi(0.0) * math.sqrt(R_AIR * t))
    p0, p_scav = 5e6, 1e5
    for n in (50, 200):
        dt = tau / n
        s = gn.started(gn.fresh_state(2), geo, [p0], 0.0, t, t)
        for _ in range(n):   # to t = tau: p = p0/e = 1.84 MPa, still choked
            s = gn.advance(s, geo, 0.0, p_scav, t, t, 0.0, 0.0, dt, (0.0, 0.0))
        p = gn.land_pressures(s)[0]
        assert p == pytest.approx(p0 / (1.0 + dt / tau) ** n, rel=1e-9)
        assert abs(p / (p0 / math.e) - 1.0) < 0.6 / n   # first order: the error ~ t dt/(2 tau^2)


# ------------------------------------------------------------------ the collapse valve
def test_the_collapse_valve_opens_smoothly_over_its_band():
    band = 45.0
    assert gn.valve_opening(-1.0, band) == (0.0, 0.0) and gn.valve_opening(0.0, band) == (0.0, 0.0)
    assert gn.valve_opening(band, band) == (1.0, 0.0) and gn.valve_opening(1e6, band) == (1.0, 0.0)
    e = np.linspace(1e-3, band - 1e-3, 101)
    s = np.array([gn.valve_opening(x, band)[0] for x in e])
    assert np.all(np.diff(s) > 0.0)
    for x in (0.1, 10.0, 22.5, 40.0):   # the slope Newton uses, against central differences
        d = 1e-6 * band
        fd = (gn.valve_opening(x + d, band)[0] - gn.valve_opening(x - d, band)[0]) / (2.0 * d)
        assert gn.valve_opening(x, band)[1] == pytest.approx(fd, rel=1e-6)


@pytest.mark.parametrize("cavitation", ["reynolds", "open-end"])
def test_the_collapse_excess_is_the_ring_force_balance_criterion(pack4, cavitation):
    """E = c_a p_above + c_b p_below + c_0 equals, per unit face length, the ring kernel's collapse test
    (ringpack.ring.solve_ring_kernel): the leading gas up to the smallest film, the bare face behind it at
    the trailing gas (Reynolds) or p_sat (open-end), against the back pressure (the land above) and the
    spring; written out here from the force balance, for both strokes and an asymmetric ring."""
    ring = dataclasses.replace(pack4.rings[0], profile=dataclasses.replace(pack4.rings[0].profile, xh0=0.3))
    model = dataclasses.replace(pack4, rings=(ring, *pack4.rings[1:]),
                                numerics=dataclasses.replace(pack4.numerics, cavitation=cavitation, p_sat=2e4))
    geo = gn.network_geometry(model)
    rng = np.random.default_rng(5)
    l0, xh0, p_spring = ring.width, 0.3, ring.p_spring
    for down in (True, False):
        c_a, c_b, c_0 = gn.collapse_excess(geo, 0, down)
        for p_above, p_below in rng.uniform(1e5, 1e7, size=(50, 2)):
            p_lead, p_trail = (p_below, p_above) if down else (p_above, p_below)
            a_max = (1.0 - xh0) * l0 if down else xh0 * l0
            p_dry = 2e4 if cavitation == "open-end" else p_trail
            kernel = (p_lead * a_max + p_dry * (l0 - a_max) - (p_above + p_spring) * l0) / l0
            assert c_a * p_above + c_b * p_below + c_0 == pytest.approx(kernel, rel=1e-12, abs=1e-6)


def test_a_steady_land_behind_a_collapsed_ring_sits_at_its_collapse_pressure():
    """One land between a ring with a small gap and its collapse valve (above) and a ring with a gap ten
    times larger (below), the pressures fixed: without the valve the land would settle 148 kPa above the
    cylinder; with it the top ring collapses and vents the land down to its collapse pressure
    p_spring/(1 - xh0) above the cylinder (within the valve's band), where the flow in through the lower
    gap equals the upper gap's plus the part-open valve's (the orifice law written out here)."""
    p_spring, xh0, t = 44.92e3, 0.5, 450.0
    a1, a2, a_valve = 1e-6, 1e-5, 3.1e-4
    geo = dataclasses.replace(_geometry(1e-4, (a1, a2), t), p_springs=(p_spring, p_spring), xh0s=(xh0, xh0),
                              valve_areas=(a_valve, a_valve))
    p_cyl, p_scav = 1e5, 2.5e5
    s = _steady(geo, p_cyl, p_scav, 2e5, t, dt=1e-4, steps=3000)
    p1 = gn.land_pressures(s)[0]
    p_collapse = p_spring / (1.0 - xh0)
    band = gn.COLLAPSE_BAND * p_spring / (1.0 - xh0)
    assert p_collapse < p1 - p_cyl < p_collapse + band
    unvalved = _steady(_geometry(1e-4, (a1, a2), t), p_cyl, p_scav, 2e5, t, dt=1e-4, steps=3000)
    assert gn.land_pressures(unvalved)[0] - p_cyl > 1.4e5   # the land the valve vents

    def flow(p_u, p_d, area):
        return CD * area * p_u * _psi(p_d / p_u) / math.sqrt(R_AIR * t)
    opening = gn.valve_opening((1.0 - xh0) * (p1 - p_cyl) - p_spring, gn.COLLAPSE_BAND * p_spring)[0]
    assert 0.0 < opening < 1.0
    # the subsonic flows, within the linearised 0.1 % nowhere near: the balance to Newton's tolerance
    inflow = flow(p_scav, p1, a2)
    assert inflow == pytest.approx(flow(p1, p_cyl, a1) + opening * flow(p1, p_cyl, a_valve), rel=1e-6)


def test_the_collapse_converges_with_the_step(pack4):
    """Three revolutions under the synthetic firing trace, revolution 3: how long the top ring stays
    collapsed (in one spell), the gas back through its gap and the blow-by agree between 0.5° and 0.25°
    steps (measured 2026-12-23: 43.0 / 42.75°, 0.09546 / 0.09509 g, 0.1312 / 0.1307 g; at 2° and 1°: 44
    and 43°). Before the valve, with the path opened in the step after the ring collapsed, the collapse
    chattered step by step and lasted 42, 30, 20 and 12° at 2, 1, 0.5 and 0.25° under the engine. No
    change between starved and fed is located here (the scheme's own convergence); with them located
    to 1/128°, as the pack file sets, the spell lasts 42.5 / 43.25° and the blow-by is the same, but at
    0.25° the ring's flag flickers back for one step (72-72.25°) where the located re-seat falls
    (docs/physics.md, "The 4T50ME-X pack's numerics")."""
    got = {}
    plain = dataclasses.replace(pack4, numerics=dataclasses.replace(pack4.numerics, switch_step=0.0))
    for deg in (0.5, 0.25):
        r = simulate(_network(plain), 3, 96.7, pressure=_firing, step_deg=deg)
        per = round(360 / deg)
        g = r.gas
        collapsed = r.ring["regime"][-per:, 0] == 4
        assert np.count_nonzero(np.diff(collapsed.astype(int)) == 1) == 1, deg   # one spell, no chatter
        got[deg] = (np.count_nonzero(collapsed) * deg,
                    g["m_reverse_top"][-1] - g["m_reverse_top"][-per - 1], g["m_blowby_cycle"][-1])
    (c1, rev1, bb1), (c2, rev2, bb2) = got[0.5], got[0.25]
    assert c1 > 30.0 and abs(c1 / c2 - 1.0) < 0.03, got
    assert abs(rev1 / rev2 - 1.0) < 0.01 and abs(bb1 / bb2 - 1.0) < 0.01, got


# ------------------------------------------------------------------ budget over a long run
def _firing(theta):
    t = math.remainder(theta - 0.1, 2.0 * math.pi)
    return 2.5e5 + 1.4e7 * math.exp(-(t / 0.35) ** 2)


def test_gas_budget_closes_to_rounding_over_300_revolutions_and_blowby_is_periodic():
    model = load_model(MODELS / "4t50mex_pack4.toml")
    geo = gn.network_geometry(model)
    omega, step = 10.13, math.radians(1.0)
    dt = step / omega
    s = gn.started(gn.fresh_state(4), geo, inter_ring_pressures(_firing(0.0), 2.5e5, (0.5, 0.75, 0.75))[1][:3],
                   0.0, 473.0, 393.0)
    errors, cycles = [], []
    out = np.empty(11)
    for i in range(300 * 360):
        theta = i * step
        s = gn.advance(s, geo, _firing(theta), 2.5e5, 473.0, 393.0, theta, omega, dt, (0.0,) * 4)
        if (i + 1) % 360 == 0:
            gn.output_vector(s, out)
            errors.append(out[7])
            cycles.append(out[5])
    errors, cycles = np.abs(errors), np.array(cycles)
    assert errors.max() < 1e-14                      # rounding, no drift (measured 3.5e-16)
    # ... with a throughput of 20 times the gas in the lands (measured 25.7; 50 before the rings' collapse
    # valves vented land 1 back into the cylinder as the trace falls)
    assert s[gn.M_OUT] > 20 * s[gn.M_START]
    assert cycles[-1] > 0 and abs(cycles[-1] / cycles[-2] - 1.0) < 1e-9   # a periodic blow-by per cycle
    # from the pressure drops' start: 5 % off in revolution 2, 1e-3 in 3, 3e-7 in 5 (measured)
    assert abs(cycles[2] / cycles[-1] - 1.0) < 2e-3 and abs(cycles[4] / cycles[-1] - 1.0) < 1e-6


# ------------------------------------------------------------------ the pack with the network
def _network(model, **gas):
    return dataclasses.replace(model, gas=dataclasses.replace(model.gas, model="network", **gas))


@pytest.fixture(scope="module")
def pack4():
    return load_model(MODELS / "4t50mex_pack4.toml")


@pytest.fixture(scope="module")
def networked(pack4):
    """Three revolutions of the 4-ring pack with the network under the synthetic firing pressure."""
    return simulate(_network(pack4), 3, 96.7, pressure=_firing, step_deg=1.0)


def test_pack_with_network_keeps_both_budgets_and_reports_blowby(networked):
    g = networked.gas
    assert np.abs(g["mass_error"]).max() < 1e-13 and np.abs(networked.pack["budget_error"]).max() < 1e-12
    assert g["m_blowby_cycle"][-1] > 0.0 and g["m_blowby"][-1] > 2.0 * g["m_blowby_cycle"][-1]
    assert np.allclose(g["Q_blowby"], g["mdot_blowby"] / gn.RHO_NORMAL * 6e4, rtol=1e-15, atol=0)
    # the lands fall from the top: peak pressures ordered, all below the cylinder's peak
    peaks = g["p_land"].max(axis=0)
    assert np.all(np.diff(peaks) < 0) and peaks[0] < 1.43e7
    # the rings saw the network's pressures: the top ring's back pressure is p_cyl, its face
    # sees land 1, so a reverse pressure difference late in the expansion flows back into the cylinder
    assert g["mdot_reverse_top"].max() > 0.0 and g["m_reverse_top"][-1] > 0.0


def test_a_ring_the_gas_collapses_holds_the_land_below_at_its_collapse_pressure(networked, pack4):
    """Ring 1 collapses late in the expansion, when land 1 exceeds the cylinder by p_spring/(1 - xh0);
    its collapse valve then vents land 1 so that it stays there (the relief valve's sliding mode): in
    95 % of the rows the ring is collapsed, land 1 is that far above the cylinder pressure of the row
    within the valve's band (0.5 % of it), never 1 % below it."""
    reg = networked.ring["regime"]
    rows = np.nonzero(reg[:, 0] == 4)[0]
    assert rows.size > 20, "the top ring collapses under the reverse pressure difference after firing"
    ring = pack4.rings[0]
    p_collapse = ring.p_spring / (1.0 - ring.profile.xh0)
    p_cyl = np.array([_firing(t - math.radians(1.0)) for t in networked.crank_angle[rows]])  # held over the row
    excess = (networked.gas["p_land"][rows, 0] - p_cyl) / p_collapse - 1.0
    band = gn.COLLAPSE_BAND * (1.0 - ring.profile.xh0)            # the valve's band, relative to p_collapse
    assert np.mean((excess > -1e-3) & (excess < band)) > 0.95     # held there, within the valve's band
    # and only while the valve is open: a ring back on the liner when its gas no longer holds it off
    # (before, its squeeze history at the groove clearance kept it collapsed 20-30° longer)
    assert np.all(excess > -0.01)


def test_fractions_stay_the_default_and_their_land_pressures_are_reported(pack4):
    assert pack4.gas.model == "fractions"
    sim = PackSimulator(pack4)
    out_before = sim.outputs()
    sim.step(PackInputs(0.0, 10.13, 1e7, 2.5e5, 473.0, 393.0), 1e-3)
    _, below = inter_ring_pressures(1e7, 2.5e5, (0.5, 0.75, 0.75))
    g = sim.gas_outputs()
    assert list(g["p_land"]) == list(below[:3]) and g["mdot_blowby"] == 0.0 and g["m_blowby"] == 0.0
    assert out_before.budget_error == 0.0


def _blowby_flow(model, load, revolutions=2):
    """Mean blow-by over the last revolution [kg/s] (per cycle times cycles per second)."""
    params = dataclasses.replace(load_engine_params(MODELS / "engine_4t50mex.toml"), initial_load=load)
    eng = EngineSimulator(params)
    sim = PackSimulator(model)
    omega = abs(eng.outputs().crank_speed)
    dt = math.radians(1.0) / omega
    for _ in range(int(revolutions * 360)):
        o = eng.outputs()
        sim.step(PackInputs(o.crank_angle, o.crank_speed, o.p_cyl, o.p_scav, o.T_liner_top, o.T_liner_bottom), dt)
        eng.step(load, dt)
    return sim.gas_outputs()["m_blowby_cycle"] * omega / (2.0 * math.pi)


def test_blowby_rises_with_the_end_gap_and_with_the_load(pack4):
    def gapped(g):
        return _network(dataclasses.replace(pack4, rings=tuple(dataclasses.replace(r, end_gap=g)
                                                                for r in pack4.rings)))
    by_gap = [_blowby_flow(gapped(g), 0.75) for g in (1e-3, 2e-3, 4e-3)]
    by_load = [_blowby_flow(_network(pack4), load) for load in (0.25, 0.5, 1.0)]
    assert 0.0 < by_gap[0] < by_gap[1] < by_gap[2]
    assert 0.0 < by_load[0] < by_load[1] < by_load[2]


def test_network_state_round_trips_and_goes_on_identically(pack4):
    model = _network(pack4)
    a = PackSimulator(model)
    inputs = [PackInputs(math.radians(k), 10.13, _firing(math.radians(k)), 2.5e5, 473.0, 393.0) for k in range(80)]
    dt = math.radians(1.0) / 10.13
    for x in inputs[:40]:
        a.step(x, dt)
    b = PackSimulator(model)
    b.deserialize(a.serialize())
    assert np.array_equal(b.get_state().gas, a.get_state().gas)
    for x in inputs[40:]:
        a.step(x, dt)
        b.step(x, dt)
    assert np.array_equal(a.gas_output_vector(), b.gas_output_vector())
    assert np.array_equal(a.output_vector(), b.output_vector())


# ------------------------------------------------------------------ bad input
_BASE = (MODELS / "4t50mex_pack4.toml").read_text()


@pytest.mark.parametrize("old, new, words", [
    ('model = "fractions"', 'model = "orifices"', ["gas.model", "orifices", "fractions", "network"]),
    ("discharge_coefficient = 0.65", "discharge_coefficient = 1.5", ["gas.discharge_coefficient", "1.5"]),
    ("discharge_coefficient = 0.65", "discharge_coefficient = nan", ["gas.discharge_coefficient", "nan"]),
    ("land_clearance_mm = 0.5", "land_clearance_mm = -0.5", ["gas.land_clearance_mm", "-0.5"]),
    ("gamma = 1.4", "gamma = 0.9", ["gas.gamma", "0.9"]),
    ("end_gap_mm = 2.0                 # gas", "end_gap_mm = -1.0                 # gas", ["ring[1].end_gap_mm", "-1"]),
    ("end_gap_mm = 2.0                 # gas", "end_gap_mm = 5000.0               # gas", ["ring[1].end_gap_mm", "5000"]),
    ('land_pressure_from_inputs = false\nmodel = "fractions"', 'land_pressure_from_inputs = true\nmodel = "network"',
     ["network", "land_pressure_from_inputs"]),
])
def test_bad_gas_parameters_are_refused_with_the_key(old, new, words):
    assert old in _BASE
    with pytest.raises(ModelFileError) as info:
        model_from_toml_string(_BASE.replace(old, new, 1), "pack.toml", MODELS)
    assert all(w in str(info.value) for w in words), str(info.value)


@pytest.mark.parametrize("field, value", [("p_cyl", math.nan), ("p_scav", -1.0), ("p_cyl", math.inf)])
def test_bad_pressure_inputs_are_refused_and_change_nothing(pack4, field, value):
    sim = PackSimulator(_network(pack4))
    sim.step(PackInputs(0.0, 10.13, 5e6, 2.5e5, 473.0, 393.0), 1e-3)
    before = sim.serialize()
    x = dataclasses.replace(PackInputs(math.radians(0.58), 10.13, 5e6, 2.5e5, 473.0, 393.0), **{field: value})
    with pytest.raises(InputError, match=field):
        sim.step(x, 1e-3)
    assert sim.serialize() == before


def test_a_forged_network_state_is_refused(pack4):
    sim = PackSimulator(_network(pack4))
    sim.step(PackInputs(0.0, 10.13, 5e6, 2.5e5, 473.0, 393.0), 1e-3)
    state = sim.get_state()
    bad = state.gas.copy()
    bad[gn.NS] = -1e-3                      # a negative land mass
    with pytest.raises(InputError, match="negative"):
        sim.set_state(dataclasses.replace(state, gas=bad))
    with pytest.raises(InputError, match="gas state"):
        sim.set_state(dataclasses.replace(state, gas=state.gas[:-1]))
    assert np.array_equal(sim.get_state().gas, state.gas)   # unchanged
