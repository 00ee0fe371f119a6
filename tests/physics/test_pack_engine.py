"""The 4-ring pack driven by the engine model (what the twin does): firing pressures of
13-15 MPa, liner at 200+ °C (oil at ~3 mPa s). Every step must be solved and its force
balance must close: right after firing TDC the top ring is carried by its asperities at a
nominal separation that may be ≤ 0 (mean planes interfering, physics.md §7), never by a
floor film with an unbalanced load."""
import math
from pathlib import Path

import numpy as np
import pytest

from enginemodel.engine import EngineSimulator
from enginemodel.parameters import load_engine_params
from ringpack import PackInputs, PackSimulator, load_model
from ringpack.forcebalance import _STALL_TOL

MODELS = Path(__file__).resolve().parents[2] / "models"


@pytest.mark.parametrize("load", [0.75, 0.4])
def test_force_balance_closes_in_heavy_contact_after_firing(load):
    eng = EngineSimulator(load_engine_params(MODELS / "engine_4t50mex.toml"))
    model = load_model(MODELS / "4t50mex_pack4.toml")
    sim = PackSimulator(model)
    dt = math.radians(0.5) / abs(eng.outputs().crank_speed)
    res, hmin, hgap, wasp = [], [], [], []
    for _ in range(2 * 720):
        o = eng.outputs()
        out = sim.step(PackInputs(o.crank_angle, o.crank_speed, o.p_cyl, o.p_scav, o.T_liner_top,
                                  o.T_liner_bottom, 0.0), dt)
        eng.step(load, dt)
        res.append([r.residual for r in out.rings])
        hmin.append([r.h_min for r in out.rings])
        hgap.append([r.h_gap for r in out.rings])
        wasp.append([r.W_asp for r in out.rings])
        assert abs(out.budget_error) < 1e-12
    res, hmin, hgap = np.array(res), np.array(hmin), np.array(hgap)
    sigma = model.surface.sigma
    # every step balanced: to the force tolerance, or (a stalled iteration) within 1e-6
    assert res.max() <= _STALL_TOL
    assert (res > model.numerics.force_rtol).mean() < 0.01
    # the nominal separation stays inside the contact tables' range; the expected gap is a gap
    assert hmin.min() >= -3.0 * sigma and np.all(hgap > 0.0)
    assert np.all(hgap >= hmin - 1e-15)  # E[max(h + z, 0)] >= h (equal to rounding for H > 8)
    if load == 0.75:  # heavy contact after firing at 75 % load: the top ring's mean planes interfere
        assert hmin[:, 0].min() < 0.5 * sigma
