"""The time integration of the film that carries its content: BDF2 is second order, backward Euler first.

One ring of the 4T50ME-X pack (the top ring, flooded supply: no change between starved and fed,
so nothing but the step size differs between the runs) in mid-stroke, from 20° to 160° after TDC
at 111.75 rpm, the gas at 10 / 5 MPa, from the start-up film: the friction energy and the film at
the end are compared with the same scheme at 1/64°. Halving the step divides the error by about
four with BDF2 (``[numerics] film = "mass_conserving"``) and by about two with backward Euler
(``"mass_conserving_euler"``, the scheme before 2026-12-24). Measured 2026-12-24: see the asserts.

Since the cavities hold the gas of the edge they are open to (2026-12-24, later: ``masscons.cavity_pressures``;
here the oil enters on the 5 MPa side, so the face behind the rupture holds the leak from the 10 MPa
side) BDF2's friction errors are 1.80e-6 / 4.27e-7 / 1.72e-7 at 0.5 / 0.25 / 0.125° (ratios 4.20,
2.49; before, 2.8e-5 at 0.25°), the film's 1.36e-7 / 3.39e-8 / 9.47e-9 (4.03, 3.58). At these
relative errors (1e-7) the friction is not yet in its asymptotic range (with the striations' share θ
instead of θ^8 its ratios were 3.04, 2.86, and against a 1/128° reference 3.06, 2.92, 4.90 down to
1/16°): the test asks the film for second order and the friction for falling errors, below a third of
backward Euler's. Backward Euler: 6.4e-6 / 2.7e-6 / 1.3e-6 (2.36, 2.08) and 7.2e-3 / 3.5e-3 /
1.6e-3 (2.06, 2.14).
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from ringpack import PackSimulator, load_model
from ringpack.outputs import PackInputs

MODELS = Path(__file__).resolve().parents[2] / "models"
RPM = 111.75
START_DEG, MEASURE_DEG, END_DEG, COMM_DEG = 20.0, 40.0, 160.0, 1.0


def _run(film: str, step_deg: float) -> tuple[float, float]:
    """(friction energy from 40° to 160° [J], h_min at 160° [m]) of the top ring with internal steps of
    ``step_deg`` (the energy from 40° on: the start-up film's first degrees are a fast transient)."""
    model = load_model(MODELS / "4t50mex_pack4.toml")
    model = dataclasses.replace(
        model, rings=model.rings[:1], liner=dataclasses.replace(model.liner, supply="flooded"),
        numerics=dataclasses.replace(model.numerics, film=film, switch_step=0.0,
                                     max_step_angle=math.radians(step_deg)))
    sim = PackSimulator(model)
    omega = RPM * 2.0 * math.pi / 60.0
    h = math.radians(COMM_DEG) / omega
    sim.reset(math.radians(START_DEG))
    n = int(round(COMM_DEG / step_deg))
    e_start = 0.0
    for k in range(int(round((END_DEG - START_DEG) / COMM_DEG))):
        theta = math.radians(START_DEG + k * COMM_DEG)
        if theta >= math.radians(MEASURE_DEG) - 1e-12 and not e_start:
            e_start = sim.outputs().E_fric
        sim.advance_substeps(PackInputs(theta, omega, 10e6, 5e6, 473.15, 373.15, 0.0), h, n)
    out = sim.outputs()
    return out.E_fric - e_start, out.rings[0].h_min


@pytest.fixture(scope="module")
def errors():
    result = {}
    for film in ("mass_conserving", "mass_conserving_euler"):
        ref = _run(film, 1.0 / 64.0)
        result[film] = [tuple(abs(a - b) / abs(b) for a, b in zip(_run(film, s), ref)) for s in (0.5, 0.25, 0.125)]
    return result


def test_bdf2_is_second_order(errors):
    e = np.array(errors["mass_conserving"])
    ratios = e[:-1] / e[1:]
    print("BDF2 relative errors (friction, film) at 0.5/0.25/0.125 deg:", e.tolist(), "ratios", ratios.tolist())
    assert np.all(ratios[:, 1] > 3.0), ratios    # the film
    assert np.all(ratios[:, 0] > 1.0), ratios    # the friction energy: falling (pre-asymptotic: see the module)


def test_backward_euler_is_first_order_and_less_accurate(errors):
    e = np.array(errors["mass_conserving_euler"])
    ratios = e[:-1] / e[1:]
    print("Euler relative errors (friction, film) at 0.5/0.25/0.125 deg:", e.tolist(), "ratios", ratios.tolist())
    assert np.all(ratios < 2.6), ratios
    assert np.all(np.array(errors["mass_conserving"])[1:] < 0.33 * e[1:])
