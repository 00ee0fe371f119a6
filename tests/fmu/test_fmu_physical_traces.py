"""RingPack.fmu through fmpy on the traces that used to end a run (issue 8): a 14 MPa firing
peak on a 473 K liner (heavy contact right after firing TDC) and a cylinder pressure 0.1 MPa
below a 0.3 MPa scavenge pressure for 80° of every cycle (the top ring collapses). Every
doStep must return fmi2OK, the force balance must close, and the oil budget too."""
from __future__ import annotations

import math

import pytest

from fmuhelp import Slave

OMEGA = 96.7 * 2.0 * math.pi / 60.0
H = math.radians(1.0) / OMEGA


def firing(theta: float) -> float:
    """2.5 bar plus a 14 MPa peak 6 deg after TDC. [Pa]"""
    t = math.remainder(theta - 0.1, 2.0 * math.pi)
    return 2.5e5 + 1.4e7 * math.exp(-(t / 0.35) ** 2)


def reversed_gradient(theta: float) -> float:
    """The firing trace, but 0.2 MPa (0.1 MPa below the scavenge pressure) over 140-220 deg. [Pa]"""
    deg = math.degrees(theta) % 360.0
    return 2.0e5 if 140.0 <= deg <= 220.0 else firing(theta) + 0.5e5


@pytest.mark.parametrize("trace, p_scav, sense", [(firing, 2.5e5, 1.0), (reversed_gradient, 3.0e5, 1.0),
                                                   (reversed_gradient, 3.0e5, -1.0)],
                         ids=["firing-14MPa-473K", "reversed-gradient", "reversed-gradient-astern"])
def test_physical_traces_never_discard_a_step(ringpack_fmu, trace, p_scav, sense):
    slave = Slave(ringpack_fmu)
    try:
        assert slave.initialize() == 0, slave.messages
        n_rings = sum(1 for v in slave.vars if v.startswith("ring[") and v.endswith("].h_min"))
        worst, regimes = 0.0, set()
        for k in range(720):
            theta = sense * k * math.radians(1.0)
            status = slave.step(k * H, H, {"crank_angle": theta, "crank_speed": sense * OMEGA,
                                           "p_cyl": trace(sense * theta if sense < 0 else theta),
                                           "p_scav": p_scav, "T_liner_top": 473.0, "T_liner_bottom": 393.0,
                                           "q_inj": 0.0})
            assert status == 0, slave.messages[-3:]
            out = slave.outputs()
            worst = max(worst, *(out[f"ring[{r}].residual"] for r in range(1, n_rings + 1)))
            regimes.add(out["ring[1].regime"])
            assert abs(out["budget_error"]) < 1e-12
        assert worst <= 1e-6
        if trace is reversed_gradient:
            assert 4.0 in regimes            # the top ring collapsed, and came back
            assert len(regimes) > 1
    finally:
        slave.free()


@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_a_reversal_an_ulp_either_side_of_a_dead_centre_gives_the_same_outputs(ringpack_fmu, side):
    """Hosts whose clocks add steps land an ulp either side of a dead centre (issue 9): the
    FMU's outputs must agree to 1e-9 (the solver splits a step at the dead centre exactly)."""
    def run(shift):
        slave = Slave(ringpack_fmu)
        try:
            assert slave.initialize() == 0, slave.messages
            dth = math.radians(1.0)
            theta0 = math.pi - 20 * dth
            t = 0.0
            for k in range(40):
                start, end = theta0 + k * dth, theta0 + (k + 1) * dth
                if k == 19:
                    end = math.nextafter(math.pi, math.pi + shift) if shift else math.pi
                elif k == 20:
                    start = math.nextafter(math.pi, math.pi + shift) if shift else math.pi
                h = (end - start) / OMEGA
                assert slave.step(t, h, {"crank_angle": start, "crank_speed": OMEGA, "p_cyl": 2e5,
                                         "p_scav": 1.5e5, "T_liner_top": 450.0, "T_liner_bottom": 380.0,
                                         "q_inj": 0.0}) == 0, slave.messages[-3:]
                t += h
            return slave.outputs()
        finally:
            slave.free()

    ref, got = run(0.0), run(side)
    for name, value in ref.items():
        if name.endswith(("iterations", "residual", "budget_error")):
            continue   # solver diagnostics follow the Newton path
        assert got[name] == pytest.approx(value, rel=1e-9, abs=1e-12), name
