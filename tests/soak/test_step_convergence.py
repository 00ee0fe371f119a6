"""The internal crank step (``max_step_angle``) under the engine: a convergence study (issue 12, item 3).

The twin drives RingPack with 1° communication steps (inputs held over each);
the FMU sub-steps each to at most ``max_step_angle``. Here the same: the
4T50ME-X engine model at 75 % load feeds the 4-ring pack (its own model file,
nx = 100, liner cells 0.5 mm, the quill injecting) every 1°, and the pack is
sub-stepped as RingPack.fmu does it (:meth:`PackSimulator.advance_substeps`).
Compared per engine cycle after the first (which starts from the initial
film): oil consumed, oil drained, friction energy, smallest film (the expected
gap h_gap of the thinnest ring). Measured 2026-12-16 (docs/physics.md, "Under
the engine"), with the steps near the dead centres refined to 0.125°: 0.125° is
within 0.7 % of 0.0625° over cycles 2-6 for the friction energy and the film per
cycle and for the drain summed; the consumption is the same from 0.125° to 1° but
9 % off 0.0625° summed (16-18 % per cycle: a known limitation, kept as a strict
expected failure); 0.25°-1° are 1-3 % off in friction energy and the drain is
66 % high at 0.5°.
The test asserts the converged part (soak: about
a minute on a quiet machine); the script prints the whole table:

    .venv/bin/python tests/soak/test_step_convergence.py --cycles 6 --steps 0.0625 0.125 0.25 0.5 1
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from enginemodel.engine import EngineSimulator
from enginemodel.parameters import load_engine_params
from fmi_support.substep import substep_count
from ringpack import PackInputs, PackSimulator, load_model
from ringpack.simulate import injection_volumes

MODELS = Path(__file__).resolve().parents[2] / "models"
COMM_DEG = 1.0
CYCLES = 3
QUANTITIES = ("V_consumed", "V_drained", "E_fric", "h_gap_min")


def per_cycle(max_step_deg: float, cycles: int = CYCLES, load: float = 0.75) -> dict[str, np.ndarray]:
    """Per-cycle figures of the engine-driven pack with sub-steps of at most ``max_step_deg``.

    Returns arrays (one value per revolution) of the oil consumed and drained
    [m³], the friction energy [J] and the smallest h_gap of any ring [m].
    """
    model = load_model(MODELS / "4t50mex_pack4.toml")
    eng = EngineSimulator(load_engine_params(MODELS / "engine_4t50mex.toml"))
    sim = PackSimulator(model)
    omega0 = abs(eng.outputs().crank_speed)
    h = math.radians(COMM_DEG) / omega0
    steps = int(round(cycles * 360.0 / COMM_DEG))
    rows = []
    for _ in range(steps):
        o = eng.outputs()
        theta0 = np.array([o.crank_angle])
        v_inj = injection_volumes(theta0, theta0 + o.crank_speed * h, model.quill)[0]
        n = substep_count(o.crank_speed, h, math.radians(max_step_deg), model.numerics.max_step_time)
        sim.advance_substeps(PackInputs(o.crank_angle, o.crank_speed, o.p_cyl, o.p_scav, o.T_liner_top,
                                        o.T_liner_bottom, v_inj / h), h, n)
        eng.step(load, h)
        out = sim.outputs()
        rows.append((out.crank_angle, out.V_consumed, out.V_drained, out.E_fric, min(r.h_gap for r in out.rings)))
    a = np.array(rows)
    cycle = np.floor(a[:, 0] / (2.0 * math.pi) + 1e-9).astype(int)
    out = {name: [] for name in QUANTITIES}
    for c in range(cycles):
        inside = cycle == c
        last = np.flatnonzero(inside)[-1]
        first = np.flatnonzero(inside)[0]
        start = a[first - 1] if first > 0 else np.zeros(a.shape[1])
        for j, name in enumerate(("V_consumed", "V_drained", "E_fric"), start=1):
            out[name].append(a[last, j] - start[j])
        out["h_gap_min"].append(a[inside, 4].min())
    return {k: np.array(v) for k, v in out.items()}


@pytest.fixture(scope="module")
def eighth_and_sixteenth():
    return per_cycle(0.0625, cycles=6), per_cycle(0.125, cycles=6)


@pytest.mark.soak
def test_an_eighth_of_a_degree_is_converged_to_one_percent(eighth_and_sixteenth):
    ref, got = eighth_and_sixteenth
    for name in ("E_fric", "h_gap_min"):
        rel = np.abs(got[name][1:] - ref[name][1:]) / np.abs(ref[name][1:])
        assert np.all(rel <= 0.01), (name, rel)
    # small per cycle (mm³): summed over cycles 2-6
    total = abs(got["V_drained"][1:].sum() - ref["V_drained"][1:].sum()) / ref["V_drained"][1:].sum()
    assert total <= 0.01, total
    assert np.all(ref["V_consumed"][1:] > 0.0) and np.all(ref["E_fric"] > 0.0)


@pytest.mark.soak
@pytest.mark.xfail(strict=True, reason="known limitation (docs/physics.md, Under the engine): the top ring's "
                                       "collapse into contact in the last 2 deg before firing TDC sets the "
                                       "consumption, which converges at first order in the step there")
def test_the_consumption_at_an_eighth_of_a_degree_is_converged_to_one_percent(eighth_and_sixteenth):
    ref, got = eighth_and_sixteenth
    total = abs(got["V_consumed"][1:].sum() - ref["V_consumed"][1:].sum()) / ref["V_consumed"][1:].sum()
    assert total <= 0.01, total


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description="per-cycle figures against max_step_angle")
    ap.add_argument("--cycles", type=int, default=CYCLES)
    ap.add_argument("--steps", type=float, nargs="+", default=[0.125, 0.25, 0.5, 1.0])
    args = ap.parse_args(argv)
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
