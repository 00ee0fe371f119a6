"""The internal crank step (``max_step_angle``) under the engine: a convergence study (issue 12, item 3).

The twin drives RingPack with 1° communication steps (inputs held over each);
the FMU sub-steps each to at most ``max_step_angle``. Here the same: the
4T50ME-X engine model at 75 % load feeds the 4-ring pack (its own model file,
nx = 100, liner cells 0.5 mm, the quill injecting) every 1°, and the pack is
sub-stepped as RingPack.fmu does it (:meth:`PackSimulator.advance_substeps`).
Compared per engine cycle after the first (which starts from the initial
film): oil consumed, oil drained, friction energy, smallest film (the expected
gap h_gap of the thinnest ring). Measured 2026-12-23 (docs/physics.md, "Under
the engine" and "The liner cells at the dead centres"), with the unwetted face behind a film a gas leak
(issue 19) and the liner's cell edges at the rings' dead-centre positions: the friction per cycle at
0.125° and 0.5° within 0.17 % and 0.65 % of 0.0625°, the top ring no longer lifting after firing TDC
(0.016-0.042 mm³ thrown off per revolution at every step instead of 0.14 or 4.1), the smallest film
within 0.5 %, the drain of cycles 2-6 within 0.07 % and 3.7 %. The pack file sets 0.125° with the
changes between starved and fed located to 1/128° (2026-12-24, issue 19 item 5: docs/physics.md, "The
4T50ME-X pack's numerics"); the tests of cycles 1-6 and of the first graded step run without location
(``switch_step=0``), the scheme's own convergence in the step, and the long-run tests name theirs. The
tests take about 15 s and run in ``make test``, except those of revolutions 23-40 (marked soak, ``make
soak``). The
script prints the whole table, or the figures per cycle against the numerics:

    .venv/bin/python tests/soak/test_step_convergence.py --cycles 6 --steps 0.0625 0.125 0.25 0.5 1
    .venv/bin/python tests/soak/test_step_convergence.py --cycles 5 --dead-centre-steps 0.125 0.0078125 0.0009765625
"""
from __future__ import annotations

import dataclasses
import functools
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from enginemodel.engine import EngineSimulator
from enginemodel.parameters import load_engine_params
from fmi_support.substep import substep_count
from ringpack import PackInputs, PackSimulator, load_model
from ringpack.simulation import injection_volumes

MODELS = Path(__file__).resolve().parents[2] / "models"
COMM_DEG = 1.0
CYCLES = 3
QUANTITIES = ("V_consumed", "V_drained", "E_fric", "h_gap_min")


def _engine_inputs(o, model, h: float) -> PackInputs:
    """The pack's inputs over a communication step of ``h`` [s] from engine outputs ``o`` (quill flow included)."""
    theta0 = np.array([o.crank_angle])
    v_inj = injection_volumes(theta0, theta0 + o.crank_speed * h, model.quill)[0]
    return PackInputs(o.crank_angle, o.crank_speed, o.p_cyl, o.p_scav, o.T_liner_top, o.T_liner_bottom, v_inj / h)


def trace_top_ring(step_deg: float, until_deg: float, span_deg: float = 2.0, load: float = 0.75) -> list[str]:
    """Ring 1 step by step in the ``span_deg`` before crank angle ``until_deg`` (continuous) [deg].

    Steps of ``step_deg`` within 6° of every dead centre, 0.5° elsewhere
    (the refinements off, so that each step is a recorded row): regime, h_min,
    inlet, oil in front, force-balance iterations and the consumption, every
    1/16° (physics.md, "Under the engine": the consumption that was bistable).
    """
    from ringpack.outputs import PACK_OUTPUTS, RING_OUTPUTS

    model = load_model(MODELS / "4t50mex_pack4.toml")
    model = dataclasses.replace(model, numerics=dataclasses.replace(model.numerics, dead_centre_window=0.0,
                                                                    reversal_window=0.0))
    eng = EngineSimulator(load_engine_params(MODELS / "engine_4t50mex.toml"))
    sim = PackSimulator(model)
    h = math.radians(COMM_DEG) / abs(eng.outputs().crank_speed)
    names = [n for n, _, _ in RING_OUTPUTS]
    cons = sim.n_rings * len(names) + [n for n, _, _ in PACK_OUTPUTS].index("V_consumed")
    lines = []
    for _ in range(int(until_deg / COMM_DEG)):
        o = eng.outputs()
        deg = math.degrees(o.crank_angle)
        n = int(round(COMM_DEG / step_deg)) if min(deg % 180.0, 180.0 - deg % 180.0) < 6.0 else 2
        rows = sim._rows(_engine_inputs(o, model, h), h, n)
        rec = np.empty((n, sim.n_outputs))
        sim.run_rows(rows, rec)
        eng.step(load, h)
        if deg >= until_deg - span_deg:
            for j in range(0, n, max(1, n // 16)):
                r = dict(zip(names, rec[j, :len(names)]))
                lines.append(f"{deg + (j + 1) * COMM_DEG / n:9.4f} deg: regime {r['regime']:.0f}, h_min "
                             f"{r['h_min'] * 1e6:+.4f} um, x_inlet {r['x_inlet'] * 1e3:.3f} mm, V_acc "
                             f"{r['V_acc'] * 1e9:.4f} mm3, iterations {r['iterations']:.0f}, consumed "
                             f"{rec[j, cons] * 1e9:.3f} mm3")
    return lines


def _numerics_value(name: str, value: float):
    """A ``[numerics]`` field from the command line's units: nx a count, a ratio as is, angles in degrees."""
    if name == "nx":
        return int(value)
    return value if name.endswith("ratio") else math.radians(value)


def per_cycle(max_step_deg: float, cycles: int = CYCLES, load: float = 0.75, start_deg: float = 0.0,
              part_load_from: int | None = None, cell_size: float | None = None,
              dead_centre_cells: bool = True, h_initial_scale: float = 1.0, film: str | None = None,
              **numerics_deg) -> dict[str, np.ndarray]:
    """Per-cycle figures of the engine-driven pack with sub-steps of at most ``max_step_deg``.

    Returns arrays (one value per revolution) of the oil consumed and drained
    [m³], the friction energy [J] and the smallest h_gap of any ring [m].
    ``numerics_deg``: fields of ``[numerics]`` by name, angles in degrees
    (``dead_centre_step=0.0078125``, ``reversal_window=0.5``,
    ``reversal_step_ratio=0.125``, ``nx=200``; default the model's); ``start_deg``: the
    engine's initial crank angle (0: the communication steps end on the dead
    centres); ``part_load_from``: from this communication step on the load is
    50 % (the default scenario: 1440, after 4 revolutions at 75 %); ``cell_size``:
    the liner cell [m] instead of the model's (0.5 mm); ``dead_centre_cells`` false:
    the uniform liner grid (docs/physics.md, "The liner cells at the dead centres"); ``h_initial_scale``:
    the start-up liner film times this (a perturbation of the input); ``film``: ``[numerics] film``
    (default the model's, the quasi-steady Reynolds film). Revolutions
    the run does not reach (the engine slows at part load) are left out.
    """
    model = load_model(MODELS / "4t50mex_pack4.toml")
    if cell_size is not None or not dead_centre_cells or h_initial_scale != 1.0:
        model = dataclasses.replace(model, liner=dataclasses.replace(
            model.liner, cell_size=cell_size or model.liner.cell_size, dead_centre_cells=bool(dead_centre_cells),
            h_initial=model.liner.h_initial * h_initial_scale))
    if numerics_deg:
        model = dataclasses.replace(model, numerics=dataclasses.replace(
            model.numerics, **{k: _numerics_value(k, v) for k, v in numerics_deg.items()}))
    if film is not None:
        model = dataclasses.replace(model, numerics=dataclasses.replace(model.numerics, film=film))
    params = dataclasses.replace(load_engine_params(MODELS / "engine_4t50mex.toml"),
                                 initial_crank_angle=math.radians(start_deg))
    eng = EngineSimulator(params)
    sim = PackSimulator(model)
    h = math.radians(COMM_DEG) / abs(eng.outputs().crank_speed)
    steps = int(round(cycles * 360.0 / COMM_DEG))
    rows = []
    for _ in range(steps):
        o = eng.outputs()
        n = substep_count(o.crank_speed, h, math.radians(max_step_deg), model.numerics.max_step_time)
        sim.advance_substeps(_engine_inputs(o, model, h), h, n)
        eng.step(load if part_load_from is None or len(rows) < part_load_from else 0.5, h)
        out = sim.outputs()
        rows.append((out.crank_angle, out.V_consumed, out.V_drained, out.E_fric, min(r.h_gap for r in out.rings)))
    a = np.array(rows)
    cycle = np.floor(a[:, 0] / (2.0 * math.pi) + 1e-9).astype(int)
    out = {name: [] for name in QUANTITIES}
    for c in range(min(cycles, cycle.max() + 1)):
        inside = cycle == c
        last = np.flatnonzero(inside)[-1]
        first = np.flatnonzero(inside)[0]
        start = a[first - 1] if first > 0 else np.zeros(a.shape[1])
        for j, name in enumerate(("V_consumed", "V_drained", "E_fric"), start=1):
            out[name].append(a[last, j] - start[j])
        out["h_gap_min"].append(a[inside, 4].min())
    return {k: np.array(v) for k, v in out.items()}


@pytest.fixture(scope="module")
def runs():
    """Cycles 1-6 at 0.0625° (the reference), 0.125° and 0.5°, the changes not located (the scheme's own
    convergence in the step; the pack file locates them, which adds a noise of its own), with the first graded
    step after the dead centres named (1/1024°, as the pack file's), since here it matters. Unlocated, the
    smallest film from cycle 3 on is two-valued in the first graded step: at 0.125° 0.227 µm with 1/1024° and
    1/8192°, 0.267 µm with 1/2048°, 1/4096° and 1/16384° (measured 2026-12-24; a change between starved and fed
    that falls in one step or the next); located, as the pack file steps, it is single-valued (the test after
    these)."""
    return {deg: per_cycle(deg, cycles=6, switch_step=0.0, reversal_step=1.0 / 1024.0)
            for deg in (0.0625, 0.125, 0.5)}


def _per_cycle_error(runs, deg, name):
    ref, got = runs[0.0625][name][1:], runs[deg][name][1:]
    return np.abs(got - ref) / np.abs(ref)


def _summed(runs, deg, name):
    ref, got = runs[0.0625][name][1:].sum(), runs[deg][name][1:].sum()
    return abs(got - ref) / abs(ref)


def test_films_per_cycle_at_an_eighth_of_a_degree(runs):
    """Smallest film per cycle at 0.125° and 0.5° within 0.5 % of 0.0625° in cycles 5-6, within 5 % in cycles
    2-4 while the rings settle from the flat start-up film (measured 2026-12-23: within 0.47 % in every cycle,
    0.22 % in cycles 5-6; before the store under the rings was kept non-negative, 4.8, 3.8, 1.4 % in cycles
    2-4)."""
    for deg in (0.125, 0.5):
        err = _per_cycle_error(runs, deg, "h_gap_min")
        assert np.all(err[3:] <= 0.005) and np.all(err[:3] <= 0.05), (deg, err)
    assert np.all(runs[0.0625]["E_fric"] > 0.0)


def test_the_smallest_film_does_not_depend_on_the_first_graded_step_at_the_pack_files_numerics():
    """At the pack file's steps (0.125°, the changes located to 1/128°) the first graded step after the dead
    centres of 1/1024° (the pack file's), 1/4096° and 1/16384° gives the same smallest film in cycles 3-6
    within 1 % and the same friction in cycles 2-6 within 0.1 % (measured 2026-12-24: 0.68 % in cycle 3,
    at most 0.44 % after; friction within 0.01 %). Without the location the smallest film jumps between
    0.227 and 0.267 µm with the first graded step (the fixture above), a discontinuity the location removes."""
    films, fric = [], []
    for first in (1.0 / 1024.0, 1.0 / 4096.0, 1.0 / 16384.0):
        r = per_cycle(0.125, cycles=6, reversal_step=first)
        films.append(r["h_gap_min"][2:])
        fric.append(r["E_fric"][1:])
    films, fric = np.array(films), np.array(fric)
    assert np.all(films.max(axis=0) / films.min(axis=0) - 1.0 <= 0.01), films
    assert np.all(fric.max(axis=0) / fric.min(axis=0) - 1.0 <= 1e-3), fric


def test_friction_per_cycle_is_converged_to_one_percent_at_the_default_step(runs):
    """Friction energy per cycle at 0.125° and 0.5° within 1 % of 0.0625° (measured 2026-12-23: 0.17 % and
    0.65 %; before the unwetted face became a gas leak, issue 19: up to 1.9 % and 2.6 %)."""
    for deg in (0.125, 0.5):
        err = _per_cycle_error(runs, deg, "E_fric")
        assert np.all(err <= 0.01), (deg, err)


def test_the_top_ring_does_not_lift_after_firing_tdc(runs):
    """Single-valued consumption: revolutions 3-6 throw off 0.016-0.042 mm³ each at every step (measured
    2026-12-23 with the liner's cell edges at the dead centres; 0.065-0.124 mm³ on the uniform grid), never
    the 3.9-4.1 mm³ of the spurious lift of the top ring after firing TDC (a second root of its force
    balance where a film of zero length held the cylinder-to-land pressure step: 0.14 or 4.13 mm³ by step
    before the reversal grading, 4.11 with it); cycles 2-6 together within 1 % of 0.0625° (measured
    0.08 %, most of it the start-up film thrown off at the first TDC)."""
    for deg in (0.0625, 0.125, 0.5):
        assert np.all(runs[deg]["V_consumed"][2:] < 1e-9), (deg, runs[deg]["V_consumed"])
    for deg in (0.125, 0.5):
        assert _summed(runs, deg, "V_consumed") <= 0.01


def test_the_friction_does_not_depend_on_where_the_communication_steps_fall(runs):
    """With the engine started 0.3° after TDC no communication step ends on a dead centre: the friction of
    revolutions 3-6 within 0.5 % of the aligned run, the throw-off still below 1 mm³ per revolution."""
    shifted = per_cycle(0.5, cycles=6, start_deg=0.3, switch_step=0.0)
    ref = runs[0.5]["E_fric"][2:]
    rel = np.abs(shifted["E_fric"][2:] - ref) / ref
    assert np.all(rel <= 0.005), rel
    assert np.all(shifted["V_consumed"][2:] < 1e-9), shifted["V_consumed"]


@functools.lru_cache(maxsize=None)
def _first_graded_step(reversal_step_deg: float | None) -> dict[str, np.ndarray]:
    """14 revolutions at 50 % load with the first graded step after the dead centres these tests were
    written for (1/1024°, NumericsSpec's default and the pack file's), or this one; 0.5° steps without
    the changes located (the grading's own effect, not the location's noise)."""
    return per_cycle(0.5, cycles=14, load=0.5, reversal_step=reversal_step_deg or 1.0 / 1024.0, switch_step=0.0)


def test_a_finer_first_step_after_the_dead_centres_runs_through_and_agrees():
    """At 50 % load a first graded step of 1/4096° (a quarter of the default) used to end the run at the
    eleventh firing TDC (the starved inlet search ran out of trial inlets where the inlet flux jumps,
    ``forcebalance.starved_equilibrium`` now bisects to the jump). Revolutions 2-13 against the default
    (measured 2026-12-23, the liner's cell edges at the dead centres): friction within 4e-5, smallest film
    within 0.3 %, the throw-off per revolution within 2 % (1.8 %; 0.012-0.048 mm³)."""
    ref, fine = _first_graded_step(None), _first_graded_step(1.0 / 4096.0)
    for name, tol in (("E_fric", 1e-3), ("h_gap_min", 0.02), ("V_consumed", 0.03)):
        rel = np.abs(fine[name][2:-1] - ref[name][2:-1]) / np.abs(ref[name][2:-1])
        assert np.all(rel <= tol), (name, rel)


@pytest.mark.xfail(strict=True, reason="known limitation (docs/physics.md, 'The liner cells at the dead centres'): "
                                       "with cell edges at the dead centres the part-load drain, a trickle of "
                                       "0.01-0.65 mm3 per revolution while the model fills, depends on the first "
                                       "graded step: up to 30 % apart between 1/1024 and 1/4096 deg (1/4096 and "
                                       "1/16384 within 2 %), at the 0.5 deg unlocated steps it was written for; "
                                       "at the pack file's 0.125 deg located steps there is no trickle (below "
                                       "2e-7 mm3 per revolution in revolutions 3-13 at 1/1024, 1/4096, 1/16384)")
def test_the_part_load_drain_does_not_depend_on_the_first_graded_step():
    ref, fine = _first_graded_step(None), _first_graded_step(1.0 / 4096.0)
    rel = np.abs(fine["V_drained"][1:-1] - ref["V_drained"][1:-1]) / np.abs(ref["V_drained"][1:-1])
    assert np.all(rel[rel == rel] <= 5e-3), rel


def test_the_drain_at_an_eighth_of_a_degree_is_converged_to_one_percent(runs):
    """The drain of cycles 2-6 summed at 0.125° within 1 % of 0.0625° (measured 2026-12-23: 0.07 %, 3.7 % at
    0.5°; on the uniform liner grid 5.5 % and 9.3 %, a strict expected failure until the cell edges were put
    at the dead centres)."""
    assert _summed(runs, 0.125, "V_drained") <= 0.01


def two_wide_rings_without_gas(sub_steps: int, thesis: bool, revolutions: int = 6) -> tuple[float, float]:
    """The smallest case of the long-run gap (docs/physics.md, "Where the long-run friction gap comes from").

    The 4T50ME-X pack's first two rings made 8 mm wide, no gas load (4 bar either side), no injection,
    96.7 rpm, 1° steps cut into ``sub_steps``; returns the liner oil's centre of mass along the stroke [m]
    and the oil drained [m³] after ``revolutions``. At 0.5° a ring moves 9.6 mm a step mid-stroke, more than
    its width; at 0.25°, 4.8 mm.
    """
    from ringpack.profile import BarrelProfile

    model = load_model(MODELS / "4t50mex_pack4.toml")
    rings = tuple(dataclasses.replace(r, profile=BarrelProfile(0.008, r.profile.radius, r.profile.xh0))
                  for r in model.rings[:2])
    model = dataclasses.replace(model, rings=rings,
                                numerics=dataclasses.replace(model.numerics, thesis_mode=thesis))
    sim = PackSimulator(model)
    omega = 96.7 * 2.0 * math.pi / 60.0
    h = math.radians(1.0) / omega
    for step in range(360 * revolutions):
        sim.advance_substeps(PackInputs(math.radians(step), omega, 4e5, 4e5, model.liner.T_top,
                                        model.liner.T_bottom, 0.0), h, sub_steps)
    film = sim.get_state().liner_h
    y = sim.grid.centers
    return float((film * y).sum() / film.sum()), sim.outputs().V_drained


def test_the_unbounded_store_moves_the_same_oil_at_half_and_a_quarter_degree():
    """The companion of the expected failure below, with the store under the rings unbounded (thesis_mode):
    the liner oil's centre of mass within 0.2 mm and the drain within 8 % between 0.5° and 0.25° (measured
    2026-12-23: 0.14 mm, 6.4 % with the liner's cell edges at the dead centres; 0.033 mm, 1.0 % on the
    uniform grid, whose 0.5 mm cells at the dead centres averaged over what the steps lay there)."""
    com_a, drain_a = two_wide_rings_without_gas(2, thesis=True)
    com_b, drain_b = two_wide_rings_without_gas(4, thesis=True)
    assert abs(com_a - com_b) <= 2e-4, (com_a, com_b)
    assert abs(drain_a - drain_b) <= 0.08 * drain_b, (drain_a, drain_b)


@pytest.mark.xfail(strict=True, reason="known limitation (docs/physics.md, 'Where the long-run friction gap comes "
                                       "from'): the store under a ring bounded by its film's content is booked "
                                       "once per step (a min and a max per step), so a step longer than the ring "
                                       "width skips the content's changes within it: measured 9.2 mm and 42 % "
                                       "apart (uniform liner grid: 0.64 mm and 35 %)")
def test_the_bounded_store_moves_the_same_oil_at_half_and_a_quarter_degree():
    com_a, drain_a = two_wide_rings_without_gas(2, thesis=False)
    com_b, drain_b = two_wide_rings_without_gas(4, thesis=False)
    assert abs(com_a - com_b) <= 1e-4, (com_a, com_b)
    assert abs(drain_a - drain_b) <= 0.03 * drain_b, (drain_a, drain_b)


@functools.lru_cache(maxsize=None)
def _long_run(max_step_deg: float, cell_size: float | None = None, dead_centre_cells: bool = True,
              **numerics_deg) -> dict[str, np.ndarray]:
    """44 revolutions at the default scenario's load (75 % for 4, then 50 %), per revolution."""
    return per_cycle(max_step_deg, 44, part_load_from=1440, cell_size=cell_size, dead_centre_cells=dead_centre_cells,
                     **numerics_deg)


def test_a_tiny_change_of_the_input_makes_a_tiny_change_of_the_long_run_at_the_default():
    """Well-posed: 12 revolutions at the scenario's load (part load from revolution 5) with the start-up
    liner film scaled by 1 + 1e-6 against the unscaled run. At the pack file's setting (0.125°, changes
    located) the throw-off and smallest film per revolution within 1e-5 relative and the drain per
    revolution within 1e-4 of the oil fed per revolution, the friction per revolution within 0.5 %: a
    located run carries a noise of its own, where a change's location moves by a bisection step
    (measured 2026-12-24: 0.17 %, the throw-off 5e-7, the film 2e-10, the drain 1e-6 of the feed;
    docs/physics.md, "A located run's own noise"). The 0.5° scheme without location is smooth: all
    within 1e-5 (measured 1.5e-7 in friction). A result that jumped under such a change (a step path
    chosen by a discrete test, a knife-edge regime change) would make every sweep noisy."""
    for max_step, numerics, friction in ((0.125, {}, 5e-3), (0.5, {"switch_step": 0.0}, 1e-5)):
        base = per_cycle(max_step, cycles=12, part_load_from=1440, **numerics)
        tilted = per_cycle(max_step, cycles=12, part_load_from=1440, h_initial_scale=1.0 + 1e-6, **numerics)
        for name, tol in (("E_fric", friction), ("V_consumed", 1e-5), ("h_gap_min", 1e-5)):
            # from revolution 2 (the first throws off nothing)
            assert np.all(np.abs(tilted[name][1:] / base[name][1:] - 1.0) <= tol), (max_step, name)
        assert np.all(np.abs(tilted["V_drained"] - base["V_drained"]) <= 1e-4 * 175e-9), max_step


def _revolutions_23_to_40(run: dict[str, np.ndarray], name: str) -> np.ndarray:
    values = run[name][22:40]   # per_cycle's index 0 is revolution 1
    assert values.size == 18, f"the run reached revolution {run[name].size}, not 40"
    return values


def _long_run_reference() -> dict[str, np.ndarray]:
    """The step-converged reference of the long run: 1/32° with the dead centres and the changes between
    starved and fed at 1/128° (against 1/64° with 1/256°: the test below)."""
    return _long_run(0.03125, dead_centre_step=1.0 / 128.0, switch_step=1.0 / 128.0)


def _apart(run, ref, name, how):
    got, want = _revolutions_23_to_40(run, name), _revolutions_23_to_40(ref, name)
    if how == "each":
        return float(np.abs(got / want - 1.0).max())
    return abs(got.sum() / want.sum() - 1.0)


@pytest.mark.soak
def test_the_long_run_reference_is_converged_in_the_step():
    """Issue 19 item 5's study, its reference: 1/32° against 1/64° (dead centres and changes located at
    1/256°) over revolutions 23-40: friction per revolution within 1 % and summed within 0.5 %, the
    throw-off summed within 1 % and per revolution within 5 %, the drain summed within 0.5 % (measured
    2026-12-24 with the quill's injection timed within the step: 0.32 %, 0.13 %, 0.18 %, 4.2 %, 0.23 %;
    2026-12-23 with the quill's oil on a ring's face given to that ring: 0.25 %, 0.08 %, 0.18 %, 4.2 %,
    0.14 %; before it 0.59 %, 0.32 %, 0.18 %, 4.2 %, 0.39 %; 1/16° was 1.00 % from 1/64° in friction). Per revolution a located run resolves no better than
    its own path: the start-up film scaled by 1 + 1e-6 or 1 - 1e-7 moves the 1/32° run's friction per
    revolution by up to 0.42 % (its sum by 0.16-0.18 %), the 1/64° run's by 0.016 %, the default's (no
    location) by 0.001 % (docs/physics.md, "A located run's own noise"). The throw-off of one revolution
    (a bank of 0.04 mm³ made in the last degree before TDC) is not converged to the 2 % the issue asks
    even here. About 5 minutes."""
    ref = _long_run(0.015625, dead_centre_step=1.0 / 256.0, switch_step=1.0 / 256.0)
    run = _long_run_reference()
    assert _apart(run, ref, "E_fric", "each") <= 0.01
    assert _apart(run, ref, "E_fric", "sum") <= 0.005
    assert _apart(run, ref, "V_consumed", "sum") <= 0.01
    assert _apart(run, ref, "V_consumed", "each") <= 0.05
    assert _apart(run, ref, "V_drained", "sum") <= 0.005


@pytest.mark.soak
def test_long_run_figures_at_an_eighth_of_a_degree_with_the_changes_located():
    """The setting docs/physics.md gives for long runs ("Where the rings meet the oil"): max_step_angle
    0.125° and switch_step 1/128° against the reference over revolutions 23-40: friction per revolution
    within 1 %, the drain summed within 1 %, the throw-off summed within 3 % (measured 2026-12-24 with the
    quill's injection timed within the step: 0.70 %, 0.01 %, 2.60 %; against 1/64°: 0.86 %, 0.23 %, 2.77 %;
    2026-12-23 with the quill's oil on a ring's face given to that ring: 0.65 %, 0.28 %, 1.97 %; against
    1/64°: 0.75 %, 0.41 %, 2.15 %; before it 0.74 %, 0.07 %, 1.59 %; on the uniform liner grid of before, against its own
    reference: 1.79 %, 0.43 %, 1.49 %)."""
    ref = _long_run_reference()
    run = _long_run(0.125, switch_step=1.0 / 128.0)
    assert _apart(run, ref, "E_fric", "each") <= 0.01
    assert _apart(run, ref, "V_drained", "sum") <= 0.01
    assert _apart(run, ref, "V_consumed", "sum") <= 0.03


@pytest.mark.soak
@pytest.mark.xfail(strict=True, reason="known limitation (issue 19 item 5; docs/physics.md, 'The 4T50ME-X pack's "
                                       "numerics'): at 0.5 deg without the changes located (the default before "
                                       "2026-12-24, still NumericsSpec's) the long-run friction drifts 8.4 % from "
                                       "the step-converged run over revolutions 23-40")
def test_long_run_friction_at_half_a_degree_unlocated_is_within_one_percent():
    assert _apart(_long_run(0.5, switch_step=0.0), _long_run_reference(), "E_fric", "each") <= 0.01


@pytest.mark.soak
@pytest.mark.xfail(strict=True, reason="known limitation (issue 19; docs/physics.md, \"The 4T50ME-X pack's numerics\"): "
                                       "at constant 75 % load the pack file's located steps let the top ring's "
                                       "throw-off drop to 0-0.03 mm3 in revolutions 34-37 (0.05 mm3 at 1/32 deg, and "
                                       "at 0.5 deg unlocated), recovering over about 10 revolutions, the smallest "
                                       "film up to 19 % lower there")
def test_the_throw_off_does_not_drop_at_constant_load_at_the_default():
    """100 revolutions at 75 % load at the pack file's numerics: from revolution 10 on no revolution throws off
    less than half the median of the five before it (a knife edge of a located change, not a trend: the
    1/32° and the unlocated 0.5° runs have none)."""
    cons = per_cycle(0.125, 100, load=0.75)["V_consumed"]
    for i in range(9, cons.size):
        assert cons[i] >= 0.5 * np.median(cons[i - 5:i]), (i + 1, cons[i - 5:i + 1])


@pytest.mark.soak
@pytest.mark.xfail(strict=True, reason="known limitation (issue 19; docs/physics.md, 'The cost of the film that "
                                       "carries its content, and where its throw-off comes from'): the film that "
                                       "carries its content floods its top ring's leading edge in the last tenths of "
                                       "a degree before TDC, on liner oil its own top edge left there (5.3 um "
                                       "against the about 5.2 um it can take back): its throw-off, summed over "
                                       "revolutions 4-8, is 0.223 / 0.157 mm3 at nx 100 / 200 (the quasi-steady "
                                       "film's the same at every nx)")
def test_the_throw_off_of_the_film_that_carries_its_content_is_resolved_in_nx():
    """The film that carries its content (``film = "mass_conserving"``, 1/16° within 5° of the dead centres,
    as it wants), 8 revolutions at 75 %: the throw-off summed over revolutions 4-8 within 5 % between nx 100
    and 200, the friction per revolution within 0.5 % (about 30 s)."""
    runs = {nx: per_cycle(0.125, 8, film="mass_conserving", dead_centre_step=0.0625, nx=nx) for nx in (100, 200)}
    a, b = (runs[nx]["V_consumed"][3:8].sum() for nx in (100, 200))
    assert abs(a - b) <= 0.05 * b, (a, b)
    for x, y in zip(runs[100]["E_fric"][1:], runs[200]["E_fric"][1:]):
        assert abs(x - y) <= 5e-3 * y


@pytest.mark.soak
def test_the_throw_off_does_not_depend_on_the_liner_cell():
    """With cell edges at the rings' dead-centre positions (the default grid) the throw-off summed over
    revolutions 23-40 is within 10 % between 0.5 and 0.125 mm cells, the friction per revolution within 1 %
    (measured 2026-12-23: 5.6 %, 0.21 %)."""
    coarse = _long_run(0.125, switch_step=1.0 / 128.0)
    fine = _long_run(0.125, cell_size=0.125e-3, switch_step=1.0 / 128.0)
    assert _apart(coarse, fine, "V_consumed", "sum") <= 0.1
    assert _apart(coarse, fine, "E_fric", "each") <= 0.01


@pytest.mark.soak
@pytest.mark.xfail(strict=True, reason="known limitation of the uniform liner grid ([liner] dead_centre_cells = "
                                       "false; docs/physics.md, 'The liner cells at the dead centres'): the "
                                       "throw-off falls with the cell at first order, 0.092 / 0.051 mm3 per "
                                       "revolution at 0.5 / 0.125 mm")
def test_on_the_uniform_grid_the_throw_off_does_not_depend_on_the_liner_cell():
    coarse = _long_run(0.125, dead_centre_cells=False, switch_step=1.0 / 128.0)
    fine = _long_run(0.125, cell_size=0.125e-3, dead_centre_cells=False, switch_step=1.0 / 128.0)
    assert _apart(coarse, fine, "V_consumed", "sum") <= 0.1


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description="per-cycle figures against max_step_angle")
    ap.add_argument("--cycles", type=int, default=CYCLES)
    ap.add_argument("--steps", type=float, nargs="+", default=[0.125, 0.25, 0.5, 1.0])
    ap.add_argument("--dead-centre-steps", type=float, nargs="+", default=None, metavar="DEG",
                    help="instead: max_step_angle 0.5 deg and these dead_centre_step values, per cycle")
    ap.add_argument("--variants", nargs="+", default=None, metavar="KEY=VALUE[,KEY=VALUE]",
                    help="instead: with these [numerics] fields (angles in deg), start_deg or max_step (deg, "
                         "default 0.5), per cycle; e.g. reversal_step_ratio=0 reversal_window=0 start_deg=0.3 "
                         "nx=200 max_step=0.0625,dead_centre_step=0.0078125")
    ap.add_argument("--scenario-load", action="store_true",
                    help="the default scenario's load: 75 %% for 4 revolutions, then 50 %% (with --variants)")
    ap.add_argument("--film", default=None, choices=["reynolds", "mass_conserving", "mass_conserving_euler"],
                    help="[numerics] film (with --variants; default the pack file's: reynolds)")
    ap.add_argument("--trace", type=float, default=None, metavar="DEG",
                    help="instead: ring 1 step by step in the 2 deg before this crank angle, at each of "
                         "--dead-centre-steps (within 6 deg of the dead centres)")
    args = ap.parse_args(argv)
    if args.trace is not None:
        for dc in args.dead_centre_steps or [0.125]:
            print(f"== steps of {dc:g} deg near the dead centres")
            print("\n".join(trace_top_ring(dc, args.trace)))
        return 0
    if args.dead_centre_steps or args.variants:
        print(f"4T50ME-X, {'75 % then 50 %' if args.scenario_load else '75 %'} load, 1 deg communication steps, "
              f"max_step_angle 0.5 deg unless given, film {args.film or 'of the pack file'}: per cycle from cycle 2")
        variants = [(f"dead_centre_step {dc:g} deg", {"dead_centre_step": dc}) for dc in args.dead_centre_steps or []]
        for v in args.variants or []:
            variants.append((v or "default", {k: float(x) for k, x in (kv.split("=", 1) for kv in v.split(",") if kv)}))
        for label, kw in variants:
            r = per_cycle(kw.pop("max_step", 0.5), args.cycles, part_load_from=1440 if args.scenario_load else None,
                          film=args.film, **kw)
            print(f"{label}: consumed " + " ".join(f"{v * 1e9:.4f}" for v in r["V_consumed"][1:])
                  + " mm3; drained " + " ".join(f"{v * 1e9:.3f}" for v in r["V_drained"][1:])
                  + " mm3; friction " + " ".join(f"{v:.1f}" for v in r["E_fric"][1:]) + " J")
        return 0
    degs = tuple(args.steps)
    runs = {deg: per_cycle(deg, args.cycles) for deg in degs}
    ref = runs[degs[0]]
    print(f"4T50ME-X, 75 % load, 1 deg communication steps, cycles 2-{args.cycles}: per-cycle figure at the "
          f"{degs[0]:g} deg reference, then the relative difference at each max_step_angle")
    for name in QUANTITIES:
        cells = [f"{v:.6g}" for v in ref[name][1:]]
        diffs = {deg: (runs[deg][name][1:] - ref[name][1:]) / np.abs(ref[name][1:]) for deg in degs[1:]}
        print(f"{name:>10}: {' / '.join(cells)}; " + "; ".join(
            f"{deg:g} deg: {' / '.join(f'{d:+.2e}' for d in diffs[deg])}" for deg in degs[1:]))
        totals = {deg: runs[deg][name][1:].sum() for deg in degs}
        if name != "h_gap_min":
            print(f"{'':>10}  cycles 2-{args.cycles} together: {totals[degs[0]]:.6g}; " + "; ".join(
                f"{deg:g} deg {(totals[deg] - totals[degs[0]]) / abs(totals[degs[0]]):+.2e}" for deg in degs[1:]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
