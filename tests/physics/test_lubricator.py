"""Cylinder lubricator: volume balance against feed rate × energy (1e-9), pulse volumes and
timing against the analytic constant-speed values, cycles per injection by load, sulphur
feed rate with its floor, astern and stopped engine, bad inputs."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from ringpack.errors import InputError

from enginemodel import (LUBRICATOR_INPUTS, LUBRICATOR_OUTPUTS, LUBRICATOR_PARAMETERS, EngineParams,
                         EngineSimulator, LubricatorOutputs, LubricatorParams, LubricatorSimulator,
                         cycles_per_injection, feed_rate)

RHO = 930.0
TIMING = math.radians(310.0)
DURATION = math.radians(10.0)


def owed_volume(feed_g_per_kWh: float, energy_J: float) -> float:
    return feed_g_per_kWh * energy_J / 3.6e6 / 1000.0 / RHO


def run_constant(params: LubricatorParams, load: float, power: float, omega: float, dts, theta0=0.0):
    """Drive the lubricator at constant speed; return (simulator, outputs list, angles)."""
    sim = LubricatorSimulator(params)
    sim.step(theta0, power, load, 0.0)  # first call records the angle
    theta, outs, angles = theta0, [], []
    for dt in dts:
        theta += omega * dt
        outs.append(sim.step(theta, power, load, dt))
        angles.append(theta)
    return sim, outs, np.array(angles)


def test_volume_balance_over_50_cycles_with_random_steps():
    """V_injected + V_pending = f·E/3.6e9/ρ to 1e-9, Σ q_inj dt = V_injected."""
    rng = np.random.default_rng(7)
    omega, power = 12.0, 1.2e6
    dts = rng.uniform(2e-4, 6e-3, 40000)  # ~0.12 s mean → ~50+ revolutions
    assert np.sum(dts) * omega / (2 * math.pi) > 50
    sim, outs, _ = run_constant(LubricatorParams(), 0.9, power, omega, dts)
    last = outs[-1]
    energy = power * float(np.sum(dts))
    assert last.E_shaft == pytest.approx(energy, rel=1e-12)
    owed = owed_volume(1.0, energy)
    assert (last.V_injected + last.V_pending) == pytest.approx(owed, rel=1e-9)
    assert sum(o.q_inj * dt for o, dt in zip(outs, dts)) == pytest.approx(last.V_injected, rel=1e-12)
    assert last.injections >= 50
    # pending: what accrued since the last injection start plus the rest of an open pulse
    assert 0.0 <= last.V_pending <= owed_volume(1.0, power * 2 * (2 * math.pi / omega)) * 1.0001


def test_pulse_volume_and_timing_at_constant_speed():
    """At 50 % load (2 cycles/injection): V = f P (2·2π/ω) per injection, inside [310°, 320°]."""
    omega = 123.0 * math.pi / 30.0 * 0.5 ** (1 / 3)
    power = 6.0e6 * 0.5 / 4
    dt = math.radians(0.5) / omega  # 0.5° steps
    n = int(round(12 * 2 * math.pi / omega / dt))
    sim, outs, angles = run_constant(LubricatorParams(), 0.5, power, omega, [dt] * n)
    q = np.array([o.q_inj for o in outs])
    injected = np.array([o.V_injected for o in outs])
    counts = np.array([o.injections for o in outs])
    # flow only in steps overlapping the window [310°, 320°] (mod 360°)
    start = np.mod(angles - omega * dt, 2 * math.pi)
    end = start + omega * dt
    in_window = (end > TIMING - 1e-9) & (start < TIMING + DURATION + 1e-9)
    assert np.all(q[~in_window] == 0.0)
    # the second and later injections carry exactly two revolutions' worth of oil
    per_injection = owed_volume(1.0, power * 2 * (2 * math.pi / omega))
    first_done = np.flatnonzero(counts == 2)[0] - 1  # last step before injection 2 starts
    second_done = np.flatnonzero(counts == 3)[0] - 1
    assert injected[second_done] - injected[first_done] == pytest.approx(per_injection, rel=1e-9)
    # thesis Table 5.1 order of magnitude: ~0.3 cm³ every 2 cycles at 50 % load
    assert 0.2e-6 < per_injection < 0.4e-6
    # constant flow during the pulse: V ω / Δθ in full steps
    full = q[q > 0.0].max()
    assert full == pytest.approx(per_injection * omega / DURATION, rel=1e-9)


def test_one_big_step_delivers_exact_fractions():
    """Steps straddling the pulse start/end deliver the exact fractional volumes."""
    omega, power = 10.0, 1.0e6
    params = LubricatorParams(cpi_load_max=(1.1,), cpi_cycles=(1,))
    sim = LubricatorSimulator(params)
    sim.step(0.0, power, 1.0, 0.0)
    t_cross = TIMING / omega
    # step 1 ends 3° into the pulse, step 2 ends 2° after it
    t1 = (TIMING + math.radians(3.0)) / omega
    t2 = (TIMING + DURATION + math.radians(2.0)) / omega
    a = sim.step(omega * t1, power, 1.0, t1)
    b = sim.step(omega * t2, power, 1.0, t2 - t1)
    volume = owed_volume(1.0, power * t_cross)
    assert a.injections == 1
    assert a.V_injected == pytest.approx(0.3 * volume, rel=1e-12)
    assert b.V_injected == pytest.approx(volume, rel=1e-12)
    assert b.q_inj * (t2 - t1) == pytest.approx(0.7 * volume, rel=1e-12)


def test_cycles_per_injection_by_load():
    p = LubricatorParams()
    table = {0.0: 3, 0.25: 3, 0.4: 3, 0.41: 2, 0.5: 2, 0.7: 2, 0.71: 1, 1.0: 1, 1.1: 1}
    for load, cycles in table.items():
        assert cycles_per_injection(load, p) == cycles
    # 12 revolutions at 30 % load → 4 injections
    omega = 8.0
    dts = [math.radians(1.0) / omega] * (12 * 360)
    _, outs, _ = run_constant(p, 0.3, 5e5, omega, dts)
    assert outs[-1].injections == 4 and outs[-1].cycles_per_injection == 3


def test_sulphur_dependent_feed_rate_with_floor():
    assert feed_rate(LubricatorParams()) == 1.0
    assert feed_rate(LubricatorParams(feed_rate_mode="sulphur", sulphur=3.0)) == pytest.approx(0.78)
    assert feed_rate(LubricatorParams(feed_rate_mode="sulphur", sulphur=1.0)) == pytest.approx(0.6)  # floor
    assert feed_rate(LubricatorParams(feed_rate_mode="sulphur", sulphur=0.5, feed_rate_min=0.0)) == pytest.approx(0.13)
    params = LubricatorParams(feed_rate_mode="sulphur", sulphur=3.0)
    _, outs, _ = run_constant(params, 1.0, 1e6, 12.0, [1e-3] * 5000)
    assert outs[-1].feed_rate == pytest.approx(0.78)
    assert outs[-1].V_injected + outs[-1].V_pending == pytest.approx(owed_volume(0.78, 1e6 * 5.0), rel=1e-9)


def test_astern_injects_at_the_mirrored_angle_and_balances():
    omega = -11.0
    dt = math.radians(0.25) / abs(omega)
    n = 10 * 1440
    params = LubricatorParams(astern=True)
    sim, outs, angles = run_constant(params, 0.8, 8e5, omega, [dt] * n)
    q = np.array([o.q_inj for o in outs])
    phase = np.mod(-angles, 2 * math.pi)  # progress within the cycle
    assert np.all(phase[q > 0] > TIMING - 1e-9) and np.all(phase[q > 0] < TIMING + DURATION + math.radians(0.26))
    assert outs[-1].injections == 10
    assert outs[-1].V_injected + outs[-1].V_pending == pytest.approx(owed_volume(1.0, 8e5 * n * dt), rel=1e-9)


def test_stopped_engine_loses_nothing():
    sim = LubricatorSimulator()
    sim.step(1.0, 0.0, 0.0, 0.0)
    for _ in range(100):
        out = sim.step(1.0, 2e5, 0.0, 0.1)  # standing still, power reported
    assert out.injections == 0 and out.q_inj == 0.0 and out.V_injected == 0.0
    assert out.V_pending == pytest.approx(owed_volume(1.0, 2e5 * 10.0), rel=1e-12)
    # restart: the first injection carries all that was owed up to the crossing
    t = (TIMING - 1.0) / 5.0 + 0.5
    out = sim.step(1.0 + 5.0 * t, 2e5, 1.0, t)
    assert out.injections == 1
    assert out.V_injected + out.V_pending == pytest.approx(owed_volume(1.0, 2e5 * (10.0 + t)), rel=1e-12)


def test_coupled_with_the_engine_model():
    """Engine outputs drive the lubricator through a load step; the balance still holds."""
    engine = EngineSimulator(EngineParams(initial_load=0.75))
    lub = LubricatorSimulator()
    lub.step(engine.outputs().crank_angle, 0.0, 0.75, 0.0)
    total_q_dt, energy = 0.0, 0.0
    dt = 0.002
    for i in range(3000):
        load = 0.75 if i < 1500 else 0.5
        e = engine.step(load, dt)
        out = lub.step(e.crank_angle, e.shaft_power, load, dt)
        total_q_dt += out.q_inj * dt
        energy += e.shaft_power * dt
    assert out.injections > 5
    assert total_q_dt == pytest.approx(out.V_injected, rel=1e-12)
    assert out.V_injected + out.V_pending == pytest.approx(owed_volume(1.0, energy), rel=1e-9)


def test_state_round_trip_through_json():
    sim, _, angles = run_constant(LubricatorParams(), 0.6, 7e5, 12.0, [0.003] * 517)
    copy = LubricatorSimulator()
    copy.set_state(json.loads(json.dumps(sim.get_state())))
    theta = angles[-1]
    for _ in range(400):
        theta += 12.0 * 0.003
        assert copy.step(theta, 7e5, 0.6, 0.003) == sim.step(theta, 7e5, 0.6, 0.003)


def test_bad_inputs_raise_input_error_naming_the_quantity():
    sim = LubricatorSimulator()
    sim.step(5.0, 1e5, 0.5, 0.01)
    with pytest.raises(InputError, match="shaft_power.*-1"):
        sim.step(5.1, -1.0, 0.5, 0.01)
    with pytest.raises(InputError, match="crank_angle.*backwards"):
        sim.step(4.9, 1e5, 0.5, 0.01)
    sim.step(5.0 - 5e-4, 1e5, 0.5, 0.01)  # jitter below 1e-3 rad is ignored
    with pytest.raises(InputError, match="load.*nan"):
        sim.step(5.1, 1e5, float("nan"), 0.01)
    with pytest.raises(InputError, match="crank_angle.*nan"):
        sim.step(float("nan"), 1e5, 0.5, 0.01)
    astern = LubricatorSimulator(LubricatorParams(astern=True))
    astern.step(-5.0, 1e5, 0.5, 0.01)
    with pytest.raises(InputError, match="crank_angle.*astern"):
        astern.step(-4.9, 1e5, 0.5, 0.01)


def test_interface_lists_match_the_outputs():
    assert [n for n, _, _ in LUBRICATOR_OUTPUTS] == list(LubricatorOutputs.__dataclass_fields__)
    for row in LUBRICATOR_OUTPUTS + LUBRICATOR_INPUTS + LUBRICATOR_PARAMETERS:
        assert row[2].endswith(f"[{row[1]}]"), row
    assert {r[0]: r[3] for r in LUBRICATOR_PARAMETERS} == LubricatorParams().flat()


def test_reset_with_a_start_angle_processes_the_first_step():
    sim = LubricatorSimulator(LubricatorParams(cpi_load_max=(1.1,), cpi_cycles=(1,)))
    sim.reset(crank_angle=TIMING - 0.1)
    out = sim.step(TIMING + 1.0, 1e6, 1.0, 0.1)  # crosses the timing in the first step
    assert out.injections == 1 and out.V_injected == pytest.approx(owed_volume(1.0, 1e6 * 0.1 * 0.1 / 1.1))
