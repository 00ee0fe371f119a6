"""A warm start: a new run from a run-in's saved state (PackSimulator.warm_start, docs/physics.md).

Case: the 4-ring 4T50ME-X pack at 96.7 RPM under ``ringpack.bench.firing_pressure``, 1°
steps, the quill injecting; two revolutions of run-in, then the saved state continued as a new
run from 0°, against the run-in simply going on (same inputs, 720° apart).
"""
import math
from pathlib import Path

import numpy as np
import pytest

from ringpack import PackInputs, PackSimulator, load_model
from ringpack.bench import firing_pressure
from ringpack.errors import InputError
from ringpack.simulation import injection_volumes

MODELS = Path(__file__).resolve().parents[2] / "models"
OMEGA = 96.7 * 2.0 * math.pi / 60.0
STEP = math.radians(1.0)


def _inputs(model, theta):
    v = injection_volumes(np.array([theta]), np.array([theta + STEP]), model.quill)[0]
    return PackInputs(theta, OMEGA, firing_pressure(theta), model.gas.p_scav, model.liner.T_top,
                      model.liner.T_bottom, v * OMEGA / STEP)


def _run(sim, model, start_deg, steps):
    for i in range(steps):
        sim.advance(_inputs(model, math.radians(start_deg + i)), STEP / OMEGA)


@pytest.fixture(scope="module")
def run_in():
    model = load_model(MODELS / "4t50mex_pack4.toml")
    sim = PackSimulator(model)
    _run(sim, model, 0.0, 720)
    return model, sim, sim.serialize()


def test_the_saved_state_starts_a_new_run_with_its_films_and_fresh_counters(run_in):
    model, old, data = run_in
    new = PackSimulator(model)
    new.warm_start(data, 0.0)
    a, b = old.get_state(), new.get_state()
    for name in ("h0", "v_acc", "v_under", "liner_h"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    out = new.outputs()
    assert (out.V_consumed, out.V_drained, out.V_injected, out.E_fric) == (0.0, 0.0, 0.0, 0.0)
    assert b.crank_angle == 0.0 and b.step == 0
    assert np.allclose(a.y_top, b.y_top, rtol=0.0, atol=1e-9)   # 720° on: the same seats
    # the oil in the model is the new run's initial oil: the budget closes from here
    assert out.budget_error == 0.0 or abs(out.budget_error) <= 1e-15


def test_the_warm_run_goes_on_as_the_run_in_would(run_in):
    model, _, data = run_in
    cont = PackSimulator(model)
    cont.deserialize(data)
    _run(cont, model, 720.0, 90)
    warm = PackSimulator(model)
    warm.warm_start(data, 0.0)
    _run(warm, model, 0.0, 90)
    c, w = cont.outputs(), warm.outputs()
    # the same inputs 720° apart: the kinematics differ by rounding only
    for rc, rw in zip(c.rings, w.rings):
        assert rw.h_min == pytest.approx(rc.h_min, rel=1e-6, abs=1e-12)
    assert abs(w.budget_error) <= 1e-12
    assert w.V_liner + w.V_acc_total + w.V_under_rings == pytest.approx(
        c.V_liner + c.V_acc_total + c.V_under_rings, rel=1e-9)


def test_a_state_from_another_point_of_the_revolution_is_refused(run_in):
    model, _, data = run_in
    sim = PackSimulator(model)
    before = sim.get_state()
    with pytest.raises(InputError, match="stands at 0.0000 deg of the revolution, the run starts at 90.0000 deg"):
        sim.warm_start(data, math.radians(90.0))
    assert np.array_equal(sim.get_state().liner_h, before.liner_h)   # nothing changed


def test_a_state_of_another_model_is_refused(run_in):
    _, _, data = run_in
    other = PackSimulator(load_model(MODELS / "4t50mex_2ring.toml"))
    with pytest.raises(InputError):
        other.warm_start(data, 0.0)
