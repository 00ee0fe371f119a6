"""Engine model: propeller law, exact speed lag and crank-angle integral, kinematics at the
dead centres, operating-point laws, astern running, state round trip, bad inputs.

Reference values are analytic (exponential solution of the lag, crank-slider
formulas); tolerances are rounding-level unless stated.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from ringpack.errors import InputError

from enginemodel import ENGINE_INPUTS, ENGINE_OUTPUTS, ENGINE_PARAMETERS, EngineOutputs, EngineParams, EngineSimulator

TAU = 5.0
W_MCR = 123.0 * math.pi / 30.0


def make(**kw) -> EngineSimulator:
    return EngineSimulator(EngineParams(**kw))


@pytest.mark.parametrize("load", [0.25, 0.5, 0.75, 1.0, 1.1])
def test_propeller_law_steady_state(load):
    sim = make(initial_load=0.0)
    out = None
    for _ in range(200):  # 200 s = 40 time constants: e^-40 ~ 4e-18
        out = sim.step(load, 1.0)
    assert out.crank_speed == pytest.approx(W_MCR * load ** (1.0 / 3.0), rel=1e-12)
    assert out.load_actual == pytest.approx(load, rel=1e-12)
    assert out.shaft_power == pytest.approx(6.0e6 * load / 4, rel=1e-12)


@pytest.mark.parametrize("n_steps", [1, 7, 1000])
def test_lag_reaches_63_percent_after_one_time_constant(n_steps):
    """A speed step from 25 % to 100 % load: 1 - e^-1 of the step after τ, any step size."""
    sim = make(initial_load=0.25)
    w0, w1 = W_MCR * 0.25 ** (1 / 3), W_MCR
    out = None
    for _ in range(n_steps):
        out = sim.step(1.0, TAU / n_steps)
    fraction = (out.crank_speed - w0) / (w1 - w0)
    assert fraction == pytest.approx(1.0 - math.exp(-1.0), abs=1e-9)


def test_crank_angle_is_the_exact_integral_of_the_speed():
    """θ(t) = ω_set t + (ω0 − ω_set) τ (1 − e^(−t/τ)) with random step sizes."""
    rng = np.random.default_rng(4)
    sim = make(initial_load=0.3, initial_crank_angle=0.7)
    w0, ws = W_MCR * 0.3 ** (1 / 3), W_MCR * 0.9 ** (1 / 3)
    dts = rng.uniform(1e-4, 0.05, 2000)
    for dt in dts:
        out = sim.step(0.9, dt)
    t = float(np.sum(dts))
    exact = 0.7 + ws * t + (w0 - ws) * TAU * (1.0 - math.exp(-t / TAU))
    assert out.crank_angle == pytest.approx(exact, rel=1e-12)
    assert out.crank_speed == pytest.approx(ws + (w0 - ws) * math.exp(-t / TAU), rel=1e-12)
    assert out.crank_angle > 2 * math.pi  # continuous, not wrapped
    assert out.cycle == math.floor(exact / (2 * math.pi))


def test_dead_centres_from_the_outputs():
    """TDC: y = 0, v = 0, a = ω²R(1 + R/L); BDC: y = 2R, v = 0, a = −ω²R(1 − R/L)."""
    R, L = 1.1, 2.8
    sim = make(initial_load=0.5)
    w = W_MCR * 0.5 ** (1 / 3)
    tdc = sim.outputs()
    assert tdc.piston_position == pytest.approx(0.0, abs=1e-12)
    assert tdc.piston_velocity == pytest.approx(0.0, abs=1e-12)
    assert tdc.piston_acceleration == pytest.approx(w * w * R * (1 + R / L), rel=1e-12)
    bdc = sim.step(0.5, math.pi / w)  # steady speed: half a revolution
    assert bdc.crank_angle == pytest.approx(math.pi, rel=1e-14)
    assert bdc.piston_position == pytest.approx(2 * R, rel=1e-12)
    assert bdc.piston_velocity == pytest.approx(0.0, abs=1e-9)
    assert bdc.piston_acceleration == pytest.approx(-w * w * R * (1 - R / L), rel=1e-9)


def test_acceleration_includes_the_angular_acceleration_term():
    """At θ = 90° during run-up: a = α·dy/dθ + ω²·d²y/dθ², dy/dθ = R at 90°."""
    R, L = 1.1, 2.8
    sim = make(initial_load=0.2, initial_crank_angle=math.pi / 2)
    out = sim.step(1.0, 0.0)  # dt = 0: state unchanged, set point now MCR
    w = W_MCR * 0.2 ** (1 / 3)
    alpha = (W_MCR - w) / TAU
    d2y = -R * R / math.sqrt(L * L - R * R)  # R cos θ + R² cos 2θ / r + 0 at 90°
    assert out.piston_acceleration == pytest.approx(alpha * R + w * w * d2y, rel=1e-12)


def test_zero_load_stops_the_engine():
    sim = make(initial_load=0.5)
    for _ in range(100):
        out = sim.step(0.0, 10.0)  # 1000 s = 200 τ
    assert abs(out.crank_speed) < 1e-80
    assert out.shaft_power < 1e-200
    theta = out.crank_angle
    out = sim.step(0.0, 1.0)
    assert out.crank_angle == pytest.approx(theta, abs=1e-60)  # a stopped engine is legal
    assert out.p_scav == pytest.approx(0.101325e6)


def test_astern_runs_backwards_with_mirrored_outputs():
    ahead = make(initial_load=0.6)
    astern = make(initial_load=0.6, astern=True)
    for _ in range(300):
        a = ahead.step(0.8, 0.0123)
        b = astern.step(0.8, 0.0123)
    assert b.crank_speed == pytest.approx(-a.crank_speed, rel=1e-14)
    assert b.crank_angle == pytest.approx(-a.crank_angle, rel=1e-14)
    assert b.piston_position == pytest.approx(a.piston_position, rel=1e-12)
    assert b.piston_velocity == pytest.approx(a.piston_velocity, rel=1e-9)
    assert b.p_cyl == pytest.approx(a.p_cyl, rel=1e-12)
    assert b.cycle == a.cycle > 0  # counts revolutions in the running direction
    assert b.shaft_power == pytest.approx(a.shaft_power, rel=1e-14)


def test_liner_temperatures_and_scavenge_pressure_rise_with_load():
    values = []
    for load in (0.0, 0.25, 0.5, 0.75, 1.0, 1.1):
        sim = make(initial_load=load)
        out = sim.outputs()
        values.append((out.T_liner_top, out.T_liner_bottom, out.p_scav))
    tops, bottoms, scav = (np.array(v) for v in zip(*values))
    assert np.all(np.diff(tops) > 0) and np.all(np.diff(bottoms) > 0) and np.all(np.diff(scav) > 0)
    assert tops[0] == pytest.approx(443.15) and tops[4] == pytest.approx(493.15)
    assert bottoms[0] == pytest.approx(373.15) and bottoms[4] == pytest.approx(398.15)
    assert scav[0] == pytest.approx(0.101325e6) and scav[4] == pytest.approx(0.45e6)
    assert np.all(tops > bottoms)


def test_outputs_are_at_the_end_of_the_step_and_step_splitting_does_not_matter():
    one, many = make(), make()
    a = one.step(0.4, 0.8)
    for _ in range(80):
        b = many.step(0.4, 0.01)
    for name, _, _ in ENGINE_OUTPUTS:
        assert getattr(b, name) == pytest.approx(getattr(a, name), rel=1e-10, abs=1e-6), name


def test_state_round_trip_through_json():
    sim = make()
    for _ in range(37):
        sim.step(0.9, 0.02)
    state = json.loads(json.dumps(sim.get_state()))
    copy = make()
    copy.set_state(state)
    for _ in range(10):
        assert copy.step(0.3, 0.02) == sim.step(0.3, 0.02)
    with pytest.raises(InputError, match="crank_speed"):
        copy.set_state({**state, "crank_speed": float("nan")})


@pytest.mark.parametrize("load, match", [(float("nan"), "load.*nan"), (1.2, "load.*1.2"), (-0.1, "load.*-0.1")])
def test_bad_load_raises_input_error_naming_it(load, match):
    with pytest.raises(InputError, match=match):
        make().step(load, 0.01)


def test_bad_dt_raises():
    with pytest.raises(InputError, match="dt"):
        make().step(0.5, -0.01)
    with pytest.raises(InputError, match="dt"):
        make().step(0.5, float("inf"))


def test_interface_lists_match_the_outputs_and_parameters():
    assert [n for n, _, _ in ENGINE_OUTPUTS] == list(EngineOutputs.__dataclass_fields__)
    assert list(make().outputs().as_dict()) == [n for n, _, _ in ENGINE_OUTPUTS]
    for row in ENGINE_OUTPUTS + ENGINE_INPUTS + ENGINE_PARAMETERS:
        assert row[2].endswith(f"[{row[1]}]"), row
    params = EngineParams()
    assert {r[0]: r[3] for r in ENGINE_PARAMETERS} == params.flat()
    assert set(params.flat()) == set(EngineParams.__dataclass_fields__) - {"name"}
