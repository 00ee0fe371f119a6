"""The 4-ring pack with the film that carries its content (``[numerics] film = "mass_conserving"``).

Stepped by BDF2 (``"mass_conserving_euler"``, backward Euler, in test_mass_conserving_time_order.py).
Under the 4T50ME-X engine model at 75 % load (1° communication steps, sub-stepped as RingPack.fmu
does, the quill feeding), from the flat start-up film: the store under each ring is the sum of its
film's content and never more than a full film holds, the budget closes to rounding at every step,
no film holds oil it did not receive (``v_short`` stays 0), and a saved state continues bit for bit.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from enginemodel.engine import EngineSimulator
from enginemodel.parameters import load_engine_params
from fmi_support.substep import substep_count
from ringpack import PackSimulator, load_model
from ringpack.errors import InputError, ModelFileError
from ringpack.simulation import injection_volumes
from ringpack.masscons import full_content
from ringpack.model import NumericsSpec
from ringpack.outputs import PackInputs

MODELS = Path(__file__).resolve().parents[2] / "models"
REVOLUTIONS = 2


def _model(film="mass_conserving"):
    model = load_model(MODELS / "4t50mex_pack4.toml")
    return dataclasses.replace(model, numerics=dataclasses.replace(model.numerics, film=film))


def _drive(sim, model, revolutions, check=None, load=0.75):
    """Run the engine-driven pack for ``revolutions`` (by crank angle); ``check(sim)`` after every step."""
    eng = EngineSimulator(load_engine_params(MODELS / "engine_4t50mex.toml"))
    h = math.radians(1.0) / abs(eng.outputs().crank_speed)
    while True:
        o = eng.outputs()
        theta0 = np.array([o.crank_angle])
        v_inj = injection_volumes(theta0, theta0 + o.crank_speed * h, model.quill)[0]
        inputs = PackInputs(o.crank_angle, o.crank_speed, o.p_cyl, o.p_scav, o.T_liner_top, o.T_liner_bottom,
                            v_inj / h)
        n = substep_count(o.crank_speed, h, model.numerics.max_step_angle, model.numerics.max_step_time)
        sim.advance_substeps(inputs, h, n)
        eng.step(load, h)
        if check is not None:
            check(sim)
        if sim.outputs().crank_angle >= 2.0 * math.pi * revolutions - 1e-9:
            return sim.outputs()


@pytest.fixture(scope="module")
def engine_run():
    model = _model()
    sim = PackSimulator(model)
    worst = {"budget": 0.0, "sum": 0.0, "fill": -np.inf, "negative": 0.0, "short": 0.0, "steps": 0, "bank": 0.0}

    def check(s):
        out = s.outputs()
        state = s.get_state()
        worst["steps"] += 1
        worst["budget"] = max(worst["budget"], abs(out.budget_error))
        sums = state.content.sum(axis=1)
        worst["sum"] = max(worst["sum"], float(np.max(np.abs(sums - state.v_under) / np.maximum(sums, 1e-300))))
        worst["negative"] = min(worst["negative"], float(state.content.min()))
        worst["short"] = max(worst["short"], abs(state.v_short))
        worst["bank"] = min(worst["bank"], float(state.v_acc.min()))   # a film never takes more than arrives
        if worst["steps"] % 8 == 0:   # the fill against a full film at the current h0, every 8th step
            for k, kern in enumerate(s._kernels):
                full = full_content(kern, float(state.h0[k]))
                inner = full[1:-1] > 0.0
                worst["fill"] = max(worst["fill"], float(np.max(state.content[k][1:-1][inner] / full[1:-1][inner])))

    last = _drive(sim, model, REVOLUTIONS, check)
    return sim, worst, last


def test_the_oil_under_each_ring_is_what_its_film_holds_and_the_budget_closes(engine_run):
    """Store = Σ content to 1e-12; every node at most full (fill ≤ 1 + 1e-6); budget ≤ 1e-12; no shortfall."""
    sim, worst, last = engine_run
    assert worst["steps"] >= 700
    assert worst["budget"] <= 1e-12, worst
    assert worst["sum"] <= 1e-12, worst
    assert worst["negative"] >= -1e-18, worst
    assert worst["fill"] <= 1.0 + 1e-6, worst
    assert worst["short"] == 0.0, worst   # no film holds oil it did not receive
    assert worst["bank"] >= -1e-18, worst   # the oil in front of a ring (the BDF2 step retried where it was not)
    assert last.retries == 0 or last.retries < 5


def test_a_saved_state_continues_bit_for_bit(engine_run):
    """get_state / set_state and serialize / deserialize: the same next steps to the last bit."""
    sim, _, _ = engine_run
    model = sim.model
    state = sim.get_state()
    data = sim.serialize()
    inputs = PackInputs(state.crank_angle, 2.0 * math.pi * 1.5, 8e6, 3e5, 493.0, 393.0, 0.0)
    h = math.radians(1.0) / (2.0 * math.pi * 1.5)
    sim.advance_substeps(inputs, h, 4)
    a = sim.output_vector().copy()
    sim.set_state(state)
    sim.advance_substeps(inputs, h, 4)
    b = sim.output_vector().copy()
    other = PackSimulator(model)
    other.deserialize(data)
    other.advance_substeps(inputs, h, 4)
    c = other.output_vector().copy()
    assert np.array_equal(a, b) and np.array_equal(a, c)
    assert np.array_equal(sim.get_state().content, other.get_state().content)
    assert np.array_equal(sim.get_state().content_history, other.get_state().content_history)


def test_a_state_without_the_bdf2_history_is_taken_and_steps_by_backward_euler_first(engine_run):
    """A state saved before the history was kept (``content_history`` empty): accepted; the next step starts
    the history afresh (backward Euler), the budget still closes; a history of the wrong shape is refused."""
    sim, _, _ = engine_run
    state = sim.get_state()
    other = PackSimulator(sim.model)
    other.set_state(dataclasses.replace(state, content_history=np.zeros((0, 0))))
    inputs = PackInputs(state.crank_angle, 2.0 * math.pi * 1.5, 8e6, 3e5, 493.0, 393.0, 0.0)
    other.advance_substeps(inputs, math.radians(1.0) / (2.0 * math.pi * 1.5), 4)
    assert abs(other.outputs().budget_error) <= 1e-12
    assert np.allclose(other.get_state().content.sum(axis=1), other.get_state().v_under, rtol=1e-12, atol=0.0)
    with pytest.raises(InputError, match="does not belong"):
        other.set_state(dataclasses.replace(state, content_history=np.zeros((4, 3))))


def test_a_state_of_the_other_film_is_refused():
    """A Reynolds-film state has no content: the mass-conserving simulator refuses it, naming why."""
    reynolds = PackSimulator(_model("reynolds"))
    mc = PackSimulator(_model())
    with pytest.raises(InputError, match="film model"):
        mc.set_state(reynolds.get_state())
    with pytest.raises(InputError):
        mc.deserialize(reynolds.serialize())


@pytest.mark.parametrize("changes, message", [
    (dict(film="elrod"), "numerics.film"),
    (dict(film="mass_conserving", cavitation="open-end"), "Reynolds cavitation"),
    (dict(film="mass_conserving", thesis_mode=True), "thesis_mode"),
])
def test_settings_the_film_cannot_take_are_refused(changes, message):
    with pytest.raises(ModelFileError, match=message):
        NumericsSpec(**changes)
