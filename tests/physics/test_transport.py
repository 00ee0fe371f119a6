"""Oil transport of the pack (physics.md §6): second order in the crank step, start-up oil
counted once, dead centres split exactly, a flooded supply, monotone regime switching.

Case: P3 (thesis Table 4.1), one ring, no gas load, 3 revolutions from TDC without further
supply, as the thesis's Ch.4 runs it.
"""
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from ringpack import PackInputs, PackSimulator, apply_overrides, load_model, simulate
from ringpack.pack import dead_centre_split
from ringpack.ring import REGIME_ACCUMULATING, REGIME_CONSUMING, film_volume

MODELS = Path(__file__).resolve().parents[2] / "models"
STEPS = (1.0, 0.5, 0.25, 0.125)
REFERENCE_STEP = 0.0625


@pytest.fixture(scope="module")
def p3():
    return load_model(MODELS / "large_bore_p3.toml")


def stroke_losses(result, strokes=6):
    """Oil lost (consumed + drained) in each stroke [m³], booked at the stroke's closing dead centre."""
    lost = result.pack["V_consumed"] + result.pack["V_drained"]
    deg = np.degrees(result.crank_angle)
    ends = [lost[min(np.searchsorted(deg, 180.0 * (s + 1) + 1e-9), lost.size - 1)] for s in range(strokes)]
    return np.diff([0.0] + ends)


@pytest.mark.parametrize("rpm", [40, 100])
def test_stroke_losses_second_order_in_crank_step(p3, rpm):
    # the scheme's order, with the same step everywhere (numerics.dead_centre_window = 0 and
    # reversal_window = 0: the default refines steps near a dead centre to 0.125 deg, and just after
    # it to 1/1024 deg, which leaves an error that no longer falls with the step above 0.125 deg; it
    # is checked below that it only ever lowers the error)
    uniform = replace(p3, numerics=replace(p3.numerics, dead_centre_window=0.0, reversal_window=0.0))
    # 3 revolutions (and a little, so the 6th stroke's dead centre is booked)
    runs = [stroke_losses(simulate(uniform, 3.02, rpm, step_deg=s, inject=False)) for s in (*STEPS, REFERENCE_STEP)]
    runs = np.array(runs)
    refined = np.array([stroke_losses(simulate(p3, 3.02, rpm, step_deg=s, inject=False)) for s in STEPS[:2]])
    whole = np.abs(runs[:2].sum(axis=1) - runs[-1].sum())
    assert np.all(np.abs(refined.sum(axis=1) - runs[-1].sum()) <= 1.05 * whole + 1e-6 * runs[-1].sum()), (
        refined.sum(axis=1), runs[:, :].sum(axis=1))
    ref, coarse = runs[-1], runs[:-1]
    total = ref.sum()
    share = ref / total
    err = np.abs(coarse - ref)
    for s in np.flatnonzero(share > 0.03):
        # strokes carrying more than 3 % of the loss: least-squares slope of log error vs log step
        slope = np.polyfit(np.log(STEPS), np.log(err[:, s]), 1)[0]
        assert slope >= 1.8, (rpm, s + 1, err[:, s], slope)
    # the small strokes (each below 3 % of the loss): their errors fall with the step, below 1e-2 of the
    # whole loss at 1 deg and 1e-4 at 0.125 deg (measured 2026-12-23 with the liner's cell edges at the
    # dead centres: at most 6.8e-3 and 4.5e-5; on the uniform grid they sat at its noise floor, below 1e-3
    # at every step, which hid the step's error there)
    small = share <= 0.03
    assert np.all(err[0, small] <= 1e-2 * total) and np.all(err[-1, small] <= 1e-4 * total), err / total
    # the whole loss: within 1e-2 of itself at 1 deg, 1e-4 at 0.125 deg (measured 2026-12-23 with the
    # liner's cell edges at the dead centres: 40 RPM 8.1e-4 and 1.7e-5, 100 RPM 7.8e-3 and 7.7e-5)
    assert abs(coarse[0].sum() - total) <= 1e-2 * total and abs(coarse[-1].sum() - total) <= 1e-4 * total


def test_start_up_oil_is_counted_once(p3):
    sim = PackSimulator(p3)
    out = sim.outputs()
    grid, circ = sim.grid, math.pi * p3.geometry.bore
    ring = p3.rings[0]
    h0 = sim.get_state().h0[0]
    # the liner holds the flat film except under the ring's footprint, the ring its own full film
    liner = p3.liner.h_initial * (grid.edges[-1] - grid.edges[0] - ring.width)
    assert out.V_liner == pytest.approx(liner * circ, rel=1e-12)
    assert out.V_under_rings == pytest.approx(film_volume(sim._kernels[0], h0) * circ, rel=1e-12)
    # and nothing of the start-up is lost: a run that starts elsewhere seats the ring there
    sim.step(PackInputs(1.0, 4.0, 1e5, 1e5, 340.0, 340.0), 1e-3)
    s = sim.get_state()
    cells = grid.cells_of(np.array([s.y_top[0] + 0.5 * ring.width - 0.2 * p3.liner.cell_size]))
    assert s.liner_h[cells[0]] < 0.5 * p3.liner.h_initial   # the footprint moved with the ring


def test_dead_centre_split_is_exact_and_continuous():
    assert dead_centre_split(math.pi - 0.01, 0.02) == pytest.approx(0.5)
    assert dead_centre_split(-0.01, 0.02) == pytest.approx(0.5)               # TDC, ahead
    assert dead_centre_split(0.01, -0.02) == pytest.approx(0.5)               # TDC, astern
    assert dead_centre_split(0.1, 0.5) is None                                 # no dead centre inside
    assert dead_centre_split(math.pi - 1e-5, 0.02) is None                     # within 1 % of an end


@pytest.mark.parametrize("side", [-1, 1])
def test_reversal_an_ulp_either_side_of_the_dead_centre_gives_the_same_outputs(side):
    model = load_model(MODELS / "4t50mex_2ring.toml")
    omega = 10.0
    dth = math.radians(0.5)

    def run(shift):
        sim = PackSimulator(model)
        theta = math.pi - 20 * dth
        for k in range(40):
            start = theta + k * dth
            end = theta + (k + 1) * dth
            if k == 19:  # this step ends at the dead centre, or an ulp beside it
                end = math.nextafter(math.pi, math.pi + shift) if shift else math.pi
            elif k == 20:
                start = math.nextafter(math.pi, math.pi + shift) if shift else math.pi
            out = sim.step(PackInputs(start, omega, 2e5, 1.5e5, 450.0, 380.0), (end - start) / omega)
        return np.array([list(r) for r in out.rings]), out

    ref, out_ref = run(0)
    got, out = run(side)
    assert np.allclose(got, ref, rtol=1e-9, atol=1e-12)
    assert out.F_fric == pytest.approx(out_ref.F_fric, rel=1e-9, abs=1e-9)


def test_flooded_supply_keeps_the_inlet_at_the_leading_edge_and_books_the_supply(p3):
    flooded = apply_overrides(p3, {"liner.supply": 1})
    r = simulate(flooded, 1.0, 70, step_deg=0.5, inject=False)
    width = p3.rings[0].width
    down = np.sin(r.crank_angle - math.radians(0.25)) > 0.05
    up = np.sin(r.crank_angle - math.radians(0.25)) < -0.05
    x_in = r.ring["x_inlet"][:, 0]
    assert np.all(x_in[up] == 0.0) and np.allclose(x_in[down], width, rtol=0, atol=1e-15)
    assert np.all(r.ring["regime"][:, 0] == 0) and np.all(r.ring["V_acc"] == 0.0)
    assert np.all(np.abs(r.pack["budget_error"]) < 1e-12)
    assert r.pack["V_supplied"][-1] != 0.0
    # flooded is independent of the liner film it runs on (once the start-up film, which is the
    # initial liner film, has been squeezed to its running value: from the second stroke on)
    thin = simulate(apply_overrides(flooded, {"liner.h_initial": 1e-6}), 1.0, 70, step_deg=0.5, inject=False)
    assert np.allclose(thin.ring["h_min"][360:], r.ring["h_min"][360:], rtol=1e-6)
    # ... and never thinner than the mass-conserving ring on a 1 um film
    starved = simulate(apply_overrides(p3, {"liner.h_initial": 1e-6}), 1.0, 70, step_deg=0.5, inject=False)
    assert np.all(starved.ring["h_min"][5:, 0] <= r.ring["h_min"][5:, 0] * (1 + 1e-6))


def test_accumulation_switches_monotonically_at_the_dead_centres(p3):
    # near a dead centre the ring first accumulates (the arriving oil cannot pass) and does not
    # alternate between accumulating and consuming from step to step
    r = simulate(p3, 2.0, 40, step_deg=0.25, inject=False)
    deg = np.degrees(r.crank_angle - math.radians(0.125)) % 360.0
    regime = r.ring["regime"][:, 0]
    for centre in (0.0, 180.0):
        near = np.abs(((deg - centre + 180.0) % 360.0) - 180.0) < 15.0
        seq = regime[near]
        flooded = seq[(seq == REGIME_ACCUMULATING) | (seq == REGIME_CONSUMING)]
        switches = np.count_nonzero(np.diff(flooded) != 0)
        assert switches <= 2 * 2, (centre, seq)  # at most acc -> cons once per passage (2 cycles)


def test_a_bank_laid_at_a_reversal_is_spread_at_the_edge_gap():
    """A middle ring's bank goes back on the liner as a film no thicker than the gap it was held in
    (ringpack.liner.lay_bank), over the length that takes, within the land: never into one cell."""
    from ringpack.liner import lay_bank

    dy, n = 0.5e-3, 400
    h = np.zeros(n)
    edges = np.arange(n + 1) * dy
    vol, height, edge = 2e-6, 40e-6, 0.1        # 2e-6 m³/m at 40 µm: 50 mm of land
    lay_bank(h, edges, edge, 1.0, vol, height, edge + 0.08)
    assert h.sum() * dy == pytest.approx(vol, rel=1e-12)
    assert h.max() <= height * (1 + 1e-12)
    assert np.count_nonzero(h) == pytest.approx(0.05 / dy, abs=1)
    assert np.all(h[:int(edge / dy)] == 0.0)       # laid away from the ring, below its edge
    # a bank too large for the land fills it, thicker, and nothing passes the next ring
    h[:] = 0.0
    lay_bank(h, edges, edge, -1.0, vol, height, edge - 0.02)
    assert h.sum() * dy == pytest.approx(vol, rel=1e-12)
    assert np.count_nonzero(h) == pytest.approx(0.02 / dy, abs=1) and h.max() == pytest.approx(vol / 0.02)
