"""Oil lost by evaporation from the liner film above the top ring (ringpack.evaporation; docs/physics.md,
"Oil lost by evaporation").

Analytic: the Clausius–Clapeyron vapour pressure through its normal boiling point, and a uniform film at
constant temperature thinning linearly at m''/ρ until it is gone (the kernel, and the stopped engine
through the pack). Conservation: what leaves the film is booked as evaporated, the budget closed to
rounding at every step under the engine. Monotonic in the liner temperature, zero when off, only above
the top ring. Bad pack files refused, in a child process under an address-space limit.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ringpack import PackInputs, PackSimulator, load_model
from ringpack.evaporation import P_NORMAL, R_GAS, evaporate_exposed, evaporation_flux, vapour_pressure
from ringpack.model import EvaporationSpec

from engine_drive import drive

REPO = Path(__file__).resolve().parents[2]
MODELS = REPO / "models"
LUMPED = EvaporationSpec(model="lumped")
PARAMS = (LUMPED.mass_transfer_coefficient, LUMPED.molar_mass, LUMPED.boiling_point, LUMPED.enthalpy)
RHO = 930.0
#: address-space limit of the child that reads hostile pack files [bytes]
MEMORY_LIMIT = 3 << 30


def _model(evaporation: EvaporationSpec | None = LUMPED):
    model = load_model(MODELS / "4t50mex_pack4.toml")
    return model if evaporation is None else dataclasses.replace(model, evaporation=evaporation)


# ---------------------------------------------------------------- the model against closed forms
def test_vapour_pressure_is_clausius_clapeyron_through_the_boiling_point():
    t_b, dh = LUMPED.boiling_point, LUMPED.enthalpy
    assert vapour_pressure(t_b, t_b, dh) == pytest.approx(P_NORMAL, rel=1e-15)
    temps = np.linspace(350.0, 800.0, 10)
    lnp = np.log([vapour_pressure(t, t_b, dh) for t in temps])
    slope = np.polyfit(1.0 / temps, lnp, 1)[0]
    assert slope == pytest.approx(-dh / R_GAS, rel=1e-10)
    # the flux is the surface vapour concentration (ideal gas) times k_g
    t = 480.0
    k_g, m, _, _ = PARAMS
    assert evaporation_flux(t, *PARAMS) == pytest.approx(k_g * m * vapour_pressure(t, t_b, dh) / (R_GAS * t),
                                                         rel=1e-15)


def test_a_uniform_film_at_constant_temperature_thins_linearly_until_it_is_gone():
    """h(t) = max(h0 - m'' t / ρ, 0) cell by cell, to 1e-12; the cell holding the edge on its exposed part
    (its film the cell average, so it loses the exposed fraction of m''/ρ Δt a step while it lasts)."""
    t = 500.0
    rate = evaporation_flux(t, *PARAMS) / RHO          # [m/s] of film
    h0, dy, n = 2e-6, 0.5e-3, 40
    edge = 30.25 * dy                                   # cells 0-29 wholly exposed, a quarter of cell 30
    dt = 0.2 * h0 / rate                                 # gone after 5 steps
    liner = np.full(n, h0)
    removed = 0.0
    for step in range(1, 8):
        removed += evaporate_exposed(liner, np.arange(n + 1) * dy, edge, dt, 0.0, 2.2, t, 0.0, *PARAMS, RHO)
        expect = max(h0 - rate * dt * step, 0.0)
        assert np.allclose(liner[:30], expect, rtol=1e-12, atol=1e-12 * h0), step
        # the edge cell's film is its cell average: its exposed quarter loses m''/ρ Δt of it every step
        assert liner[30] == pytest.approx(h0 - 0.25 * rate * dt * step, rel=1e-12)
        assert np.all(liner[31:] == h0)                 # covered by the ring: untouched
        assert np.all(liner >= 0.0)
        # what left the film is what is booked, to rounding
        assert (n * h0 - liner.sum()) * dy == pytest.approx(removed, rel=1e-13)
    assert np.all(liner[:30] == 0.0)                    # gone exactly, never below zero
    assert liner[30] == pytest.approx(0.65 * h0, rel=1e-12)


def test_the_stopped_engine_loses_oil_at_the_closed_form_rate():
    """Crank at 90°, liner at 480 K top and bottom: V_evaporated = π D L m''/ρ t, budget closed.

    L is the wetted liner above the top ring's upper edge: from the cell holding the ring's TDC edge (above
    it the liner starts dry with the evaporation on; a cell's film is its cell average) to the edge."""
    model = _model()
    sim = PackSimulator(model)
    theta = math.pi / 2
    sim.reset(theta)
    t_liner = 480.0
    inputs = PackInputs(theta, 0.0, model.gas.p_scav, model.gas.p_scav, t_liner, t_liner, 0.0)
    state = sim.get_state()
    edge, grid = state.y_top[0], sim.grid
    first = int(grid.cells_of(model.rings[0].offset))     # the cell holding the TDC edge
    assert np.all(state.liner_h[:first] == 0.0) and state.liner_h[first] > 0.0
    wetted = edge - grid.edges[first]
    dt, steps = 0.01, 50
    for _ in range(steps):
        out = sim.step(inputs, dt)
        assert abs(out.budget_error) <= 1e-14
    rate = evaporation_flux(t_liner, *PARAMS) / model.oil.density
    assert rate * dt * steps < 0.01 * state.liner_h[first]             # no cell runs dry in this test
    expect = math.pi * model.geometry.bore * wetted * rate * dt * steps
    assert out.V_evaporated == pytest.approx(expect, rel=1e-12)
    assert sim.get_state().v_evaporated * math.pi * model.geometry.bore == out.V_evaporated


def _stopped(t_top: float, t_bottom: float, evaporation=LUMPED, steps: int = 20):
    model = _model(evaporation)
    sim = PackSimulator(model)
    sim.reset(math.pi / 2)
    inputs = PackInputs(math.pi / 2, 0.0, model.gas.p_scav, model.gas.p_scav, t_top, t_bottom, 0.0)
    for _ in range(steps):
        out = sim.step(inputs, 0.01)
    return sim, out


def test_monotonic_in_the_liner_temperature():
    temps = np.linspace(300.0, 800.0, 51)
    flux = [evaporation_flux(t, *PARAMS) for t in temps]
    assert np.all(np.diff(flux) > 0.0)
    lost = [_stopped(t, t - 80.0)[1].V_evaporated for t in (450.0, 480.0, 510.0)]
    assert 0.0 < lost[0] < lost[1] < lost[2]
    # with the top hotter than the bottom, the upper liner loses more than a uniform liner at the bottom's
    assert _stopped(480.0, 400.0)[1].V_evaporated > _stopped(400.0, 400.0)[1].V_evaporated


def test_only_the_liner_above_the_top_ring_loses_oil():
    on, _ = _stopped(480.0, 400.0)
    off, out_off = _stopped(480.0, 400.0, EvaporationSpec())
    h_on, h_off = on.get_state().liner_h, off.get_state().liner_h
    edge_cell = int(on.grid.cells_of(on.get_state().y_top[0]))
    assert np.array_equal(h_on[edge_cell + 1:], h_off[edge_cell + 1:])
    assert np.all(h_on[:edge_cell + 1] <= h_off[:edge_cell + 1])
    assert np.any(h_on[:edge_cell] < h_off[:edge_cell])
    assert out_off.V_evaporated == 0.0


# ---------------------------------------------------------------- under the engine
def _engine_run(model, revolutions: float, load: float = 0.75):
    """The pack under the engine model as test_oil_budget drives it (1° communication steps, the quill
    injecting); per communication step (V_evaporated, |budget_error|, smallest liner film)."""
    rows = []

    def each(sim):
        out = sim.outputs()
        rows.append((out.V_evaporated, abs(out.budget_error), float(sim.get_state().liner_h.min()),
                     out.V_consumed, out.V_drained))

    sim = drive(model, revolutions, each, load)
    return np.array(rows), sim


def test_the_budget_closes_at_every_step_with_evaporation_under_the_engine():
    rows, sim = _engine_run(_model(), 3)
    evaporated, budget, film_min = rows[:, 0], rows[:, 1], rows[:, 2]
    assert budget.max() <= 1e-12
    assert film_min.min() >= -1e-18
    assert np.all(np.diff(evaporated) >= 0.0) and evaporated[-1] > 0.0
    # a third of the steps at least: the film above the top ring is there every step
    assert np.count_nonzero(np.diff(evaporated) > 0.0) > 0.9 * (len(evaporated) - 1)
    # a saved state carries the evaporated oil (the codec follows PackState)
    again = PackSimulator(sim.model)
    again.deserialize(sim.serialize())
    assert again.outputs().V_evaporated == sim.outputs().V_evaporated


def test_zero_when_off_and_the_same_run_as_without_the_model():
    off, _ = _engine_run(_model(None), 1)
    explicit, _ = _engine_run(_model(EvaporationSpec(model="off")), 1)
    assert np.all(off[:, 0] == 0.0)
    assert np.array_equal(off, explicit)


# ---------------------------------------------------------------- bad pack files
_CHILD = r"""
import json, resource, sys
resource.setrlimit(resource.RLIMIT_AS, (int(sys.argv[1]), int(sys.argv[1])))
from ringpack.errors import ModelFileError
from ringpack.model_io import model_from_toml_string
out = []
for text in json.loads(sys.stdin.read()):
    try:
        model_from_toml_string(text, "bad.toml", sys.argv[2])
        out.append("accepted")
    except ModelFileError as exc:
        out.append("refused: " + str(exc))
print(json.dumps(out))
"""

BASE = (MODELS / "4t50mex_pack4.toml").read_text()
BAD = {
    "unknown model": ('[evaporation]\nmodel = "volatile"\n', 'evaporation.model = \'volatile\' is not one of'),
    "model not text": ("[evaporation]\nmodel = 1\n", "evaporation.model must be a str"),
    "NaN boiling point": ('[evaporation]\nmodel = "lumped"\nboiling_point_C = nan\n',
                          "evaporation.boiling_point_C = nan is outside the allowed range"),
    "absurd boiling point": ('[evaporation]\nmodel = "lumped"\nboiling_point_K = 1e300\n',
                             "evaporation.boiling_point_K = 1e+300 is outside the allowed range [300, 2000]"),
    "negative enthalpy": ('[evaporation]\nmodel = "lumped"\nenthalpy_kJ_mol = -95.0\n',
                          "evaporation.enthalpy_kJ_mol = -95 is outside the allowed range"),
    "infinite k_g": ('[evaporation]\nmodel = "lumped"\nmass_transfer_m_s = inf\n',
                     "evaporation.mass_transfer_m_s = inf is outside the allowed range (0, 10]"),
    "zero molar mass": ('[evaporation]\nmodel = "lumped"\nmolar_mass_kg_mol = 0.0\n',
                        "evaporation.molar_mass_kg_mol = 0 is outside the allowed range [0.01, 10]"),
    "text for a number": ('[evaporation]\nmodel = "lumped"\nboiling_point_C = "hot"\n',
                          "evaporation.boiling_point_C must be a number"),
    "unknown key": ('[evaporation]\nmodel = "lumped"\nvolatility = 3\n', "unknown key 'evaporation.volatility'"),
    "both boiling points": ('[evaporation]\nmodel = "lumped"\nboiling_point_C = 520\nboiling_point_K = 793\n',
                            "give only one of evaporation.boiling_point_C, evaporation.boiling_point_K"),
}


def _liner_temperature_bad(value: str) -> str:
    return BASE.replace("T_top_C = 85.0", f"T_top_C = {value}") + '\n[evaporation]\nmodel = "lumped"\n'


def test_bad_pack_files_are_refused_with_the_key_under_a_memory_limit():
    texts = [BASE + extra for extra, _ in BAD.values()]
    texts += [_liner_temperature_bad("nan"), _liner_temperature_bad("-300.0"), _liner_temperature_bad("1e9"),
              BASE + '\n[evaporation]\nmodel = "lumped"\n']
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO / "fmu_src"), os.environ.get("PYTHONPATH", "")]))
    res = subprocess.run([sys.executable, "-c", _CHILD, str(MEMORY_LIMIT), str(MODELS)], input=json.dumps(texts),
                         capture_output=True, text=True, timeout=120, env=env)
    assert res.returncode == 0, res.stderr[-2000:]
    verdicts = json.loads(res.stdout)
    for (case, (_, message)), verdict in zip(BAD.items(), verdicts):
        assert verdict.startswith("refused: bad.toml: ") and message in verdict, (case, verdict)
    for value, verdict in zip(("nan", "-300", "1e+09"), verdicts[len(BAD):len(BAD) + 3]):
        assert verdict.startswith("refused: ") and f"liner.T_top_C = {value} is outside the allowed range" in verdict, \
            verdict
    assert verdicts[-1] == "accepted"


def test_the_oil_at_the_start_does_not_depend_on_where_the_rings_are_seated():
    """With the evaporation on the cells above the top ring's TDC edge (a cell edge of the grid) start dry,
    the cell below it wet unless the ring sits on it; the oil in the model at the start is the same at every
    seating angle (the FMU reseats at the host's first crank angle)."""
    model = _model()
    sim = PackSimulator(model)
    first = int(sim.grid.cells_of(model.rings[0].offset))
    assert sim.grid.edges[first] == model.rings[0].offset
    oil = []
    for theta in (0.0, 1e-6, 1e-3, 0.01, 0.5, 2.0, math.pi):
        sim.reset(theta)
        state = sim.get_state()
        assert np.all(state.liner_h[:first] == 0.0) and (state.liner_h[first] > 0.0 or theta < 0.01)
        oil.append(state.v_initial)
    assert max(oil) - min(oil) <= 1e-15 * max(oil)


def test_simulate_returns_the_evaporated_oil_and_its_budget_closes_with_it():
    """``simulate()`` records V_evaporated beside the pack outputs: with it the oil budget of every step
    closes to rounding (the change of what the model holds and has lost equals the oil injected), without
    it the budget would be open by the evaporated oil; zero when the model is off."""
    from ringpack.simulation import simulate

    def budget_changes(res):
        p = res.pack
        held = (p["V_liner"] + p["V_acc_total"] + p["V_under_rings"] + p["V_consumed"] + p["V_drained"]
                + p["V_evaporated"])
        return np.diff(held) - np.diff(p["V_injected"]), p["V_evaporated"]

    on = simulate(_model(), 0.5, 96.7)
    gap, evaporated = budget_changes(on)
    assert evaporated[-1] > 0.0 and np.all(np.diff(evaporated) >= 0.0)
    assert np.abs(gap).max() <= 1e-12 * on.pack["V_liner"][0], np.abs(gap).max()
    # the column matters: the budget is open by the evaporated oil without it
    assert evaporated[-1] - evaporated[0] > 1e3 * np.abs(gap).max()
    off = simulate(_model(None), 0.5, 96.7)
    assert np.all(off.pack["V_evaporated"] == 0.0)
