"""The 4-ring pack driven by the engine model (what the twin does): firing pressures of
13-15 MPa, liner at 200+ °C (oil at ~3 mPa s). Every step must be solved; steps at the
contact limit (ring resting on its asperities, see ringpack.ring) report their residual."""
import math
from pathlib import Path

import numpy as np
import pytest

from enginemodel.engine import EngineSimulator
from enginemodel.parameters import load_engine_params
from ringpack import PackInputs, PackSimulator, load_model
from ringpack.ring import film_floor

MODELS = Path(__file__).resolve().parents[2] / "models"


@pytest.mark.parametrize("load", [0.75, 0.4])
def test_pack_under_engine_loads(load):
    eng = EngineSimulator(load_engine_params(MODELS / "engine_4t50mex.toml"))
    model = load_model(MODELS / "4t50mex_pack4.toml")
    sim = PackSimulator(model)
    dt = math.radians(0.5) / abs(eng.outputs().crank_speed)
    floor = film_floor(model.surface.sigma)
    res, hmin = [], []
    for _ in range(2 * 720):
        o = eng.outputs()
        out = sim.step(PackInputs(o.crank_angle, o.crank_speed, o.p_cyl, o.p_scav, o.T_liner_top,
                                  o.T_liner_bottom, 0.0), dt)
        eng.step(load, dt)
        res.append([r.residual for r in out.rings])
        hmin.append([r.h_min for r in out.rings])
        assert abs(out.budget_error) < 1e-12
    res, hmin = np.array(res), np.array(hmin)
    assert np.all(hmin > 0) and np.all(np.isfinite(res))
    unbalanced = res > model.numerics.force_rtol
    assert np.all(hmin[unbalanced] <= floor * (1 + 1e-9))  # only at the contact limit
    assert unbalanced.mean() < 0.05
