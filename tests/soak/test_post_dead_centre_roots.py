"""One force balance after every dead centre under the engine (issue 19: the spurious root after firing TDC).

The engine model drives the 4-ring pack (as ``test_step_convergence.py``) at 75 % and at 50 % load;
at the dead centres of revolutions 3-5 the state is taken and, for every ring, the residual
R(h0) = W(h0) - (p_back + p_spring) l0 of the first graded step after the dead centre (the pack
file's ``reversal_step``, its squeeze, speed, viscosity and gas pressures as the pack computes them) is
swept over the whole film range, flooded and with the innermost inlet. Asserted: at most one sign
change each — one equilibrium; and after every firing TDC the top ring's flooded equilibrium next to its last
film (with the thesis's unwetted face it is at h0 ≈ 1.17 µm from a film of -0.06 µm at 75 % load,
where the asperities alone carry the spring: the spurious lift). The flooded and innermost-inlet
sweeps are the two ends of the starved search; the ring's actual mode is not re-derived here,
and at 50 % load (the ring not in contact at TDC) the two faces give the same roots.
Not marked soak (about 90 s).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from enginemodel.engine import EngineSimulator
from enginemodel.parameters import load_engine_params
from fmi_support.substep import substep_count
from ringpack import PackSimulator, load_model
from ringpack.film import MODE_FLOODED, MODE_INLET, R_W, evaluate
from ringpack.packloop import N_ROW_FIXED, _position, _velocity
from ringpack.packstep import squeeze_coefficients
from ringpack.reynolds import ETA, H_CEIL, H_FLOOR, P_CAV, P_LEAD, P_TRAIL, REV, SIGMA, SV0, SV1, USPEED
from ringpack.viscosity import walther_dynamic
from test_step_convergence import COMM_DEG, MODELS, _engine_inputs


def _sweep(par, kern_tx, kern_tf, face, cum, res, mode, a_max, w_applied):
    hs = np.concatenate([np.linspace(par[H_FLOOR], 0.5 * par[SIGMA], 300),
                         np.geomspace(0.5 * par[SIGMA] * 1.0001, min(par[H_CEIL], 30e-6), 300)])
    r = np.empty(hs.size)
    for i, h in enumerate(hs):
        evaluate(h, mode, 0.0, a_max, par, kern_tx, kern_tf, face, cum, res)
        r[i] = res[R_W] - w_applied
    return hs[np.flatnonzero(np.sign(r[1:]) != np.sign(r[:-1]))]


def _residual_roots(sim, model, eng, h):
    """Sign changes of R(h0) per ring and mode for the first graded step after the dead centre at hand."""
    o = eng.outputs()
    rows = sim._rows(_engine_inputs(o, model, h), h, 1)
    row = rows[0]
    n = sim.n_rings
    state = sim.get_state()
    num = model.numerics
    dt = num.reversal_step / abs(o.crank_speed)
    theta_mid = o.crank_angle + 0.5 * o.crank_speed * dt
    u = -_velocity(theta_mid, o.crank_speed, sim._R, sim._L)
    direction = math.copysign(1.0, u) if u != 0.0 else state.direction
    c0, c1, c2 = squeeze_coefficients(state.eval_lag + 0.5 * dt, state.eval_gap)
    y_mid = _position(theta_mid, sim._R, sim._L)
    found = []
    for k in range(n):
        par = sim._pars[k].copy()
        tx, tf = sim._tx2d[k, :sim._ntab[k]], sim._tf2d[k, :sim._ntab[k]]
        face, cum, res = sim._faces[k].copy(), sim._cums[k].copy(), sim._ress[k].copy()
        p_above, p_below = row[N_ROW_FIXED + k], row[N_ROW_FIXED + n + k]
        rev = direction < 0.0
        par[REV], par[USPEED] = (1.0 if rev else 0.0), abs(u)
        frac = min(max((sim._offsets[k] + y_mid - sim._offsets[0]) / model.geometry.stroke, 0.0), 1.0)
        t = row[4] * frac + row[3] * (1.0 - frac)
        par[ETA] = walther_dynamic(t, sim._visc[1], sim._visc[2], sim._visc[3]) if sim._visc[0] <= 0 else sim._visc[0]
        par[P_LEAD], par[P_TRAIL] = (p_below, p_above) if rev else (p_above, p_below)
        par[P_CAV] = par[P_TRAIL]
        par[SV0], par[SV1] = c1 * state.h0[k] + c2 * state.h0_old[k], c0
        l0, xh0 = sim._widths[k], sim._xh0s[k]
        a_max = (1.0 - xh0) * l0 if rev else xh0 * l0
        w_applied = (p_above + sim._p_spring[k]) * l0
        for mode in (MODE_FLOODED, MODE_INLET):
            found.append((k + 1, mode, _sweep(par, tx, tf, face, cum, res, mode, a_max, w_applied)))
    return found


@pytest.mark.parametrize("load", [0.75, 0.5])
def test_one_equilibrium_after_every_dead_centre(load):
    model = load_model(MODELS / "4t50mex_pack4.toml")
    eng = EngineSimulator(load_engine_params(MODELS / "engine_4t50mex.toml"))
    sim = PackSimulator(model)
    h = math.radians(COMM_DEG) / abs(eng.outputs().crank_speed)
    per_half = int(round(180.0 / COMM_DEG))
    checked = 0
    for step in range(int(round(5 * 360.0 / COMM_DEG))):
        if step >= 2 * 2 * per_half and step % per_half == 0:     # at a dead centre, from revolution 3
            h_last = sim.get_state().h0
            for ring, mode, roots in _residual_roots(sim, model, eng, h):
                assert roots.size <= 1, (load, step * COMM_DEG, ring, mode, roots)
                if load == 0.75 and ring == 1 and mode == MODE_FLOODED and step % (2 * per_half) == 0:
                    # after firing TDC the top ring, in contact, stays where it was within the 1.6 µs
                    # step: measured 2026-12-23 within 0.05 µm at every TDC; the thesis's face puts its
                    # root at 1.17 µm from -0.06 µm here (the spurious lift), so this can fail. (At 50 %
                    # load the ring is not in contact at TDC and is starved: its flooded root is 0.08-0.73
                    # µm from its last film, the same with either face.)
                    assert roots.size == 1 and abs(roots[0] - h_last[0]) <= 0.05e-6, (load, step, roots, h_last)
                checked += 1
        o = eng.outputs()
        n = substep_count(o.crank_speed, h, model.numerics.max_step_angle, model.numerics.max_step_time)
        sim.advance_substeps(_engine_inputs(o, model, h), h, n)
        eng.step(load, h)
    assert checked == 6 * 4 * 2
