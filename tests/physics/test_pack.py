"""Pack simulator: conservation, force balance, astern/stopped, bad input, state."""
import math
from pathlib import Path

import numpy as np
import pytest

from ringpack import (ConvergenceError, InputError, PackInputs, PackSimulator, apply_overrides, load_model,
                      simulate)

MODELS = Path(__file__).resolve().parents[2] / "models"
RPM = 96.7
OMEGA = RPM * 2 * math.pi / 60


@pytest.fixture(scope="module")
def two_ring():
    return load_model(MODELS / "4t50mex_2ring.toml")


def p_cyl(theta):
    """A synthetic firing cycle: 2.5 bar + 9 MPa peak just after TDC. [Pa]"""
    t = theta % (2 * math.pi)
    return 2.5e5 + 9e6 * math.exp(-((t - 0.1) / 0.35) ** 2)


@pytest.fixture(scope="module")
def three_cycles(two_ring):
    return simulate(two_ring, 3, RPM, pressure=p_cyl, step_deg=0.5)


def test_budget_closes_every_step_with_injection_starvation_accumulation(two_ring, three_cycles):
    r = three_cycles
    # physics.md §6: injected + initial = liner + accumulated + under rings + consumed + drained
    assert np.max(np.abs(r.pack["budget_error"])) < 1e-9
    # ... and the run exercised every state of §6
    assert r.pack["V_injected"][-1] == pytest.approx(2 * two_ring.quill.volume_per_injection, rel=1e-12)
    assert r.ring["starved"].mean() > 0.1 and r.ring["starved"].mean() < 0.99
    assert r.ring["V_acc"].max() > 0
    assert r.pack["V_consumed"][-1] > 0 and r.pack["V_drained"][-1] > 0


def test_force_residual_below_tolerance_every_step(two_ring, three_cycles):
    assert np.max(three_cycles.ring["residual"]) <= two_ring.numerics.force_rtol
    assert np.all(three_cycles.ring["h_min"] > 0)


def test_friction_opposes_sliding(three_cycles):
    r = three_cycles
    v_sign = -np.sign(np.sin(r.crank_angle))  # piston velocity sign (downward +) -> friction toward TDC when moving down
    moving = np.abs(np.sin(r.crank_angle)) > 0.05
    f = r.ring["F_fric"][moving].sum(axis=1)
    assert np.all(np.sign(f) == -v_sign[moving] * -1) or np.mean(np.sign(f) == np.sign(np.sin(r.crank_angle[moving]))) > 0.99
    assert np.all(r.pack["P_fric"] >= 0)
    # E_fric integrates the power of every internal step: a step is one internal step, except within
    # numerics.dead_centre_window of a dead centre, where it is solved in parts and its outputs are
    # those of the last part (the speed, and the power, are small there)
    dt = r.time[1] - r.time[0]
    de = np.diff(np.concatenate([[0.0], r.pack["E_fric"]]))
    start = r.crank_angle - math.radians(0.5)
    to_dc = np.minimum(np.mod(start, math.pi), math.pi - np.mod(r.crank_angle, math.pi))
    one_part = (to_dc > math.radians(5.0) + 1e-9) & (np.mod(start, math.pi) < np.mod(r.crank_angle, math.pi))
    assert one_part.mean() > 0.9
    assert np.allclose(de[one_part], r.pack["P_fric"][one_part] * dt, rtol=1e-9, atol=1e-12 * r.pack["E_fric"][-1])
    assert r.pack["E_fric"][-1] == pytest.approx(np.sum(r.pack["P_fric"]) * dt, rel=2e-3)


def run(sim, thetas, omega, p=2.5e5, q=0.0, dt=None):
    dt = dt if dt is not None else abs(thetas[1] - thetas[0]) / abs(omega)
    return [sim.step(PackInputs(t, omega, p, 2.5e5, 358.15, 348.15, q), dt) for t in thetas]


def test_astern_mirrors_ahead(two_ring):
    # ahead at θ and astern (ω < 0) at -θ have the same piston position and velocity
    n, d = 240, math.radians(0.5)
    ahead = run(PackSimulator(two_ring), np.arange(n) * d, OMEGA)
    astern = run(PackSimulator(two_ring), -np.arange(n) * d, -OMEGA)
    for a, b in zip(ahead, astern):
        assert b.rings[0].h_min == pytest.approx(a.rings[0].h_min, rel=1e-9)
        assert b.F_fric == pytest.approx(a.F_fric, rel=1e-9, abs=1e-9)
    assert abs(astern[-1].budget_error) < 1e-12


def test_stopped_engine_is_a_legal_state(two_ring):
    sim = PackSimulator(two_ring)
    run(sim, np.arange(20) * math.radians(0.5), OMEGA)
    theta = sim.get_state().crank_angle
    outs = [sim.step(PackInputs(theta, 0.0, 2.5e5, 2.5e5, 358.15, 348.15, 0.0), 0.05) for _ in range(50)]
    h = [o.rings[0].h_min for o in outs]
    assert all(np.isfinite(h)) and all(x > 0 for x in h)
    assert h[-1] <= h[0]  # squeezes out, never grows without sliding
    assert outs[-1].P_fric == 0.0 and abs(outs[-1].budget_error) < 1e-12


@pytest.mark.parametrize("field,value,word", [
    ("p_cyl", math.nan, "p_cyl"), ("p_cyl", -1e5, "p_cyl"), ("p_scav", math.inf, "p_scav"),
    ("T_liner_top", 5000.0, "T_liner_top"), ("T_liner_bottom", math.nan, "T_liner_bottom"),
    ("crank_speed", math.nan, "crank_speed"), ("q_inj", -1e-9, "q_inj"),
])
def test_bad_input_raises_and_changes_nothing(two_ring, field, value, word):
    sim = PackSimulator(two_ring)
    run(sim, np.arange(5) * math.radians(0.5), OMEGA)
    before = sim.serialize()
    good = dict(crank_angle=sim.get_state().crank_angle, crank_speed=OMEGA, p_cyl=2.5e5, p_scav=2.5e5,
                T_liner_top=358.15, T_liner_bottom=348.15, q_inj=0.0)
    good[field] = value
    with pytest.raises(InputError, match=word):
        sim.step(PackInputs(**good), 1e-3)
    assert sim.serialize() == before
    sim.step(PackInputs(**{**good, field: 2.5e5 if field.startswith("p") else 358.15 if field.startswith("T")
                           else OMEGA if field == "crank_speed" else 0.0}), 1e-3)


def test_crank_angle_jumping_backwards_is_rejected(two_ring):
    sim = PackSimulator(two_ring)
    run(sim, np.arange(5) * math.radians(0.5), OMEGA)
    theta = sim.get_state().crank_angle
    with pytest.raises(InputError, match="backwards"):
        sim.step(PackInputs(theta - 0.1, OMEGA, 2.5e5, 2.5e5, 358.15, 348.15, 0.0), 1e-3)
    sim.step(PackInputs(theta, OMEGA, 2.5e5, 2.5e5, 358.15, 348.15, 0.0), 1e-3)  # still usable


def test_state_round_trip_reproduces_outputs(two_ring):
    sim = PackSimulator(two_ring)
    d = math.radians(0.5)
    run(sim, np.arange(100) * d, OMEGA, p=3e5)
    saved, blob = sim.get_state(), sim.serialize()
    first = run(sim, (100 + np.arange(50)) * d, OMEGA, p=3e5)
    sim.set_state(saved)
    again = run(sim, (100 + np.arange(50)) * d, OMEGA, p=3e5)
    other = PackSimulator(two_ring)
    other.deserialize(blob)
    third = run(other, (100 + np.arange(50)) * d, OMEGA, p=3e5)
    for a, b, c in zip(first, again, third):
        assert a.as_dict() == b.as_dict() == c.as_dict()


def test_convergence_error_is_typed_and_bounded(two_ring):
    # no asperity contact and no oil: nothing can carry the ring -> ConvergenceError, no hang
    dry = apply_overrides(two_ring, {"liner.h_initial": 1e-9})
    import dataclasses
    dry = dataclasses.replace(dry, contact=dataclasses.replace(dry.contact, eta_beta_sigma=0.0))
    sim = PackSimulator(dry)
    with pytest.raises(ConvergenceError) as info:
        run(sim, np.arange(400) * math.radians(0.5), OMEGA)
    err = info.value
    assert err.ring in (1, 2) and math.isfinite(err.crank_angle) and err.iterations <= 200


def _flooded_model(two_ring, nx):
    m = apply_overrides(two_ring, {"liner.h_initial": 60e-6, "nx": nx})
    return m


def test_second_order_in_nx(two_ring):
    # flooded quarter stroke: h_min at the end converges as nx^-2
    vals = []
    for nx in (50, 100, 200, 400):
        r = simulate(_flooded_model(two_ring, nx), 0.25, RPM, step_deg=1.0, inject=False)
        vals.append(r.ring["h_min"][-1, 0])
    d = np.abs(np.diff(vals))
    orders = np.log2(d[:-1] / d[1:])
    assert np.all(orders > 1.7), orders


def test_first_order_or_better_in_crank_step(two_ring):
    # the ring outputs hold at the midpoint of the last step (t - dt/2), so h_min read at a
    # fixed end time differs by the half step: first order (the transport itself is second
    # order, tests/physics/test_transport.py). The top ring runs starved on the film the
    # second ring leaves, whose liner cells add a small step-independent part, so the order
    # is taken over the whole sequence.
    vals = []
    for step in (2.0, 1.0, 0.5, 0.25):
        r = simulate(_flooded_model(two_ring, 100), 0.25, RPM, step_deg=step, inject=False)
        vals.append(r.ring["h_min"][-1])
    d = np.abs(np.diff(np.array(vals), axis=0))
    assert np.all(d[1:] < d[:-1])
    order = np.log2(d[0] / d[-1]) / (len(d) - 1)
    assert np.all(order > 0.85), order


def test_outputs_before_the_first_step_describe_the_initial_state(two_ring):
    sim = PackSimulator(two_ring)
    out = sim.outputs()
    assert out.V_liner > 0 and out.V_injected == 0 and out.budget_error == 0.0
    assert all(r.h_min > 0 and r.F_fric == 0 for r in out.rings)
    stepped = run(sim, np.arange(3) * math.radians(0.5), OMEGA)[-1]
    assert sim.outputs().as_dict() == stepped.as_dict()


def test_checkpoint_is_not_changed_by_later_steps(two_ring):
    # the FMU rolls a failed doStep back to a checkpoint taken without copying
    sim = PackSimulator(two_ring)
    run(sim, np.arange(10) * math.radians(0.5), OMEGA)
    cp = sim.checkpoint()
    frozen = sim.serialize()
    later = run(sim, (10 + np.arange(20)) * math.radians(0.5), OMEGA)
    sim.restore(cp)
    assert sim.serialize() == frozen
    again = run(sim, (10 + np.arange(20)) * math.radians(0.5), OMEGA)
    assert [o.as_dict() for o in again] == [o.as_dict() for o in later]


def test_simulate_takes_the_pressure_below_a_one_ring_pack_and_the_land_pressures(two_ring):
    # P3's combustion case: one ring, the gas below it at 2/3 of the cylinder's (PD1 = 33 %)
    p3 = load_model(MODELS / "large_bore_p3.toml")
    below = lambda th: 1e5 + 0.67 * (p_cyl(th) - 1e5)  # noqa: E731
    r = simulate(p3, 0.2, 40, pressure=p_cyl, pressure_below=below, step_deg=1.0, inject=False)
    sim = PackSimulator(p3)
    omega, dth = 40 * math.pi / 30, math.radians(1.0)
    for i in range(r.time.size):
        th = i * dth
        out = sim.step(PackInputs(th, omega, p_cyl(th), below(th), p3.liner.T_top, p3.liner.T_bottom), dth / omega)
    assert out.rings[0].h_min == r.ring["h_min"][-1, 0] and out.V_consumed == r.pack["V_consumed"][-1]
    # land pressures as callables: used instead of the pressure-drop model
    lands = simulate(two_ring, 0.1, RPM, pressure=p_cyl, land_pressures=[lambda th: 2e5], step_deg=1.0)
    drops = simulate(two_ring, 0.1, RPM, pressure=p_cyl, step_deg=1.0)
    assert not np.allclose(lands.ring["h_min"][:, 1], drops.ring["h_min"][:, 1])
    with pytest.raises(InputError, match="land_pressures must be 1 callables"):
        simulate(two_ring, 0.1, RPM, land_pressures=[2e5, 1e5])
