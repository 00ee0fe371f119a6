"""The flooded force balance keeps the root that continues the last film (forcebalance.continued_equilibrium).

Since the unwetted face became a gas leak (2026-12-23, issue 19) the second root below is gone:
ring 1 is starved at the innermost inlet here (81 evaluations, the bracketed search); the test
keeps asserting what matters, that the answer does not depend on the Newton's start. Before:

In heavy contact just after firing TDC the top ring of the 4T50ME-X pack balances its load at
two films: 0.25 µm, continuing the 0.29 µm of the step before, and 0.82 µm. Which one the
Newton found depended on its start: from the extrapolated last films the first, from a start of
0.57 µm or more the second (and then a starved search of 730 evaluations). The film cannot jump
threefold in half a degree, so the answer must not depend on the start.

Case: ``models/4t50mex_pack4.toml`` at nx = 200, 96.7 RPM, ``ringpack.bench.firing_pressure``,
0.5° steps without the dead-centre refinement (so that step 1441, 0.5° after the third TDC, is
one internal step), the state after 1440 steps with ring 1's flooded-film history forged.
"""
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from ringpack import PackInputs, PackSimulator, load_model
from ringpack.bench import firing_pressure
from ringpack.model_overrides import apply_overrides

MODELS = Path(__file__).resolve().parents[2] / "models"


@pytest.fixture(scope="module")
def after_third_tdc():
    model = apply_overrides(load_model(MODELS / "4t50mex_pack4.toml"), {"nx": 200})
    model = dataclasses.replace(model, numerics=dataclasses.replace(model.numerics, dead_centre_window=0.0,
                                                                    reversal_window=0.0))
    sim = PackSimulator(model)
    omega = 96.7 * 2.0 * math.pi / 60.0
    d = math.radians(0.5)
    inputs = [PackInputs(i * d, omega, firing_pressure(i * d), model.gas.p_scav, model.liner.T_top,
                         model.liner.T_bottom, 0.0) for i in range(1441)]
    rows = sim.step_table(inputs, d / omega)
    sim.run_rows(rows[:1440])
    return sim, sim.get_state(), rows[1440:1441]


def _step_from(sim, state, row, start):
    s = state.copy()
    if start is not None:
        s.h_flood[:, 0] = start          # the flooded Newton of ring 1 starts at `start`
    sim.set_state(s)
    sim.run_rows(row)
    return sim.outputs().rings[0]


def test_the_flooded_root_does_not_depend_on_the_start(after_third_tdc):
    sim, state, row = after_third_tdc
    ref = _step_from(sim, state, row, None)
    assert ref.h_min < 0.4e-6                          # in contact (σ ≈ 0.8 µm)
    for start in (0.15e-6, 0.5e-6, 0.6e-6, 0.8e-6, 1.2e-6):
        got = _step_from(sim, state, row, start)
        assert got.h_min == pytest.approx(ref.h_min, rel=1e-6), start
        assert got.starved == ref.starved and got.iterations <= ref.iterations + 10, (start, got.iterations)
    assert np.isfinite(ref.F_fric)
