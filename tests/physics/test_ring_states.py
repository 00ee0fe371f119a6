"""Edge states of a ring that a measured trace drives it into: collapse under a reversed gas
gradient (physics.md §5), heavy asperity contact (§7), and the solver's retries (§5: never
hang, never end a run on a physical input)."""
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import ringpack.pack as pack_module
from ringpack import ConvergenceError, PackInputs, PackSimulator, load_model
from ringpack.forcebalance import COLLAPSED, CONVERGED, equilibrium
from ringpack.film import MODE_FLOODED, R_DW, R_W, evaluate
from ringpack.packloop import C_DT, C_THETA
from ringpack.reynolds import ETA, H_CEIL, P_CAV, P_LEAD, P_TRAIL, REV, SV0, SV1, USPEED
from ringpack.ring import REGIME_COLLAPSED, RingKernel, Tolerances

MODELS = Path(__file__).resolve().parents[2] / "models"


@pytest.fixture(scope="module")
def pack4():
    return load_model(MODELS / "4t50mex_pack4.toml")


def reversed_trace(theta):
    """p_cyl 0.1 MPa below a 0.3 MPa scavenge pressure for 80° around BDC, else a firing cycle. [Pa]"""
    deg = math.degrees(theta) % 360.0
    if 140.0 <= deg <= 220.0:
        return 2e5
    return 3e5 + 9e6 * math.exp(-(((deg + 180.0) % 360.0 - 180.0 - 8.0) / 20.0) ** 2)


@pytest.mark.parametrize("omega", [10.1, -10.1], ids=["ahead", "astern"])
def test_reversed_gas_gradient_collapses_the_ring_and_it_returns(pack4, omega):
    sim = PackSimulator(pack4)
    dt = math.radians(0.5) / abs(omega)
    regimes, h = [], []
    for i in range(2 * 720):
        theta = i * math.radians(0.5) * math.copysign(1.0, omega)
        out = sim.step(PackInputs(theta, omega, reversed_trace(theta), 3e5, 470.0, 390.0), dt)
        regimes.append([r.regime for r in out.rings])
        h.append([r.h_min for r in out.rings])
        assert abs(out.budget_error) < 1e-12
    regimes, h = np.array(regimes), np.array(h)
    ring1 = regimes[:, 0]
    collapsed = ring1 == REGIME_COLLAPSED
    assert collapsed.any() and not collapsed.all()            # it lifts off ...
    assert np.all(h[collapsed, 0] == pack4.rings[0].groove_clearance)  # ... to the groove root
    returns = np.flatnonzero(np.diff(collapsed.astype(int)) == -1)
    assert returns.size >= 2                                   # ... and lands again, every cycle
    assert np.all(h[~collapsed, 0] < 1e-4)                     # on a film, once the load is back


@pytest.mark.parametrize("ring", [1, 2, 3, 4])
def test_every_ring_collapses_under_its_own_reversed_gradient(pack4, ring):
    # the pressures between the rings as inputs: reverse the gradient across one ring only
    model = replace(pack4, gas=replace(pack4.gas, land_pressure_from_inputs=True))
    sim = PackSimulator(model)
    omega, dt = 10.1, math.radians(0.5) / 10.1
    seen = 0
    for i in range(720):
        theta = i * math.radians(0.5)
        p = [3e5, 3e5, 3e5, 3e5, 3e5]                 # above ring 1 ... below ring 4
        if 60.0 < math.degrees(theta) % 360.0 < 120.0:
            p[ring] = 8e5                               # the gas below ring k exceeds the gas above it
        out = sim.step(PackInputs(theta, omega, p[0], p[4], 470.0, 390.0, 0.0, tuple(p[1:4])), dt)
        seen += out.rings[ring - 1].regime == REGIME_COLLAPSED
        assert abs(out.budget_error) < 1e-12
    assert seen > 0


def _kernel(model):
    kern = RingKernel(model.rings[0], model)
    par = kern.par
    par[REV], par[USPEED], par[ETA] = 0.0, 5.0, 0.01
    par[SV0], par[SV1] = 0.0, 0.0
    return kern, par


def test_equilibrium_reports_collapse_at_the_groove_clearance(pack4):
    kern, par = _kernel(pack4)
    par[P_LEAD], par[P_TRAIL], par[P_CAV] = 3e5, 8e5, 8e5   # face pressures far above the back pressure
    w_applied = (3e5 + 1e4) * kern.width
    h, _, _, status = equilibrium(2e-6, w_applied, w_applied, MODE_FLOODED, 0.0, 0.0, Tolerances(1e-9, 60),
                                  kern.arrays())
    assert status == COLLAPSED and h == par[H_CEIL]


def test_flooded_newton_converges_quadratically(pack4):
    kern, par = _kernel(pack4)
    for p_lead, p_trail in ((3e5, 3e5), (3e5, 2e6), (5e6, 3e5)):  # equal, adverse, favourable gradient
        par[P_LEAD], par[P_TRAIL], par[P_CAV] = p_lead, p_trail, p_trail
        # the load at 2 um, then the force balance from 0.1 % off
        evaluate(2e-6, MODE_FLOODED, 0.0, 0.0, par, kern.tx, kern.tf, kern.face, kern.cum, kern.res)
        w = kern.res[R_W]
        # stiffness consistent with the residual: against a central difference
        k = kern.res[R_DW]
        evaluate(2e-6 * (1 + 1e-6), MODE_FLOODED, 0.0, 0.0, par, kern.tx, kern.tf, kern.face, kern.cum, kern.res)
        w_hi = kern.res[R_W]
        evaluate(2e-6 * (1 - 1e-6), MODE_FLOODED, 0.0, 0.0, par, kern.tx, kern.tf, kern.face, kern.cum, kern.res)
        assert k == pytest.approx((w_hi - kern.res[R_W]) / 4e-12, rel=2e-3)
        rel = []
        for n in (1, 2, 3):
            _, _, r, _ = equilibrium(2.002e-6, w, w, MODE_FLOODED, 0.0, 0.0, Tolerances(0.0, n), kern.arrays())
            rel.append(r)
        # Newton: each residual below a constant times the square of the one before
        assert rel[0] < 5e-3 and rel[1] < 10.0 * rel[0] ** 2 + 1e-13 and rel[2] < 1e-9, rel
        _, it, r, status = equilibrium(2.002e-6, w, w, MODE_FLOODED, 0.0, 0.0, Tolerances(1e-9, 60), kern.arrays())
        assert status == CONVERGED and it <= 3, (p_lead, p_trail, it)


class _FailUntil:
    """Replace PackSimulator._call (the compiled step): report a failed ring while ``fails(dt, numerics)`` holds."""

    def __init__(self, original, fails):
        self.original, self.fails, self.calls = original, fails, []

    def __call__(self, sim, src, rows, parts, numerics, record):
        dt = rows[0, C_DT] / parts
        self.calls.append((dt, numerics[0]))   # the force rtol
        if self.fails(dt, numerics):
            sim._info[:] = (0, 0, rows[0, C_THETA], 1.0, 60, src)   # row 0, ring 1 failed; state: src
            return -1
        return self.original(sim, src, rows, parts, numerics, record)


STEP = PackInputs(0.3, 10.1, 2e5, 1.5e5, 470.0, 390.0)
DT = math.radians(1.0) / 10.1


@pytest.mark.parametrize("substeps", [2, 4, 8])
def test_a_failed_step_is_retried_with_smaller_sub_steps(pack4, monkeypatch, substeps):
    patched = _FailUntil(PackSimulator._call, lambda dt, num: dt > DT / substeps * (1 + 1e-12))
    monkeypatch.setattr(PackSimulator, "_call", lambda self, *a: patched(self, *a))
    sim = PackSimulator(pack4)
    out = sim.step(STEP, DT)
    assert out.retries == 1
    monkeypatch.undo()
    ref = PackSimulator(pack4)
    for k in range(substeps):  # the same as stepping the sub-steps directly
        ref.advance(replace(STEP, crank_angle=STEP.crank_angle + k * STEP.crank_speed * DT / substeps), DT / substeps)
    assert np.array_equal(sim.get_state().liner_h, ref.get_state().liner_h)
    assert sim.outputs().rings[0].h_min == ref.outputs().rings[0].h_min


def test_the_last_retry_relaxes_the_tolerance_and_then_gives_up_cleanly(pack4, monkeypatch):
    relaxed = pack_module._RELAXED_RTOL
    patched = _FailUntil(PackSimulator._call, lambda dt, num: num[0] != relaxed)
    monkeypatch.setattr(PackSimulator, "_call", lambda self, *a: patched(self, *a))
    sim = PackSimulator(pack4)
    out = sim.step(STEP, DT)
    assert out.retries == 1 and patched.calls[-1][1] == relaxed
    # a step that fails every way raises, names the retries, and changes nothing
    patched.fails = lambda dt, num: True
    before = sim.get_state()
    with pytest.raises(ConvergenceError, match="relaxed tolerance"):
        sim.step(replace(STEP, crank_angle=STEP.crank_angle + STEP.crank_speed * DT), DT)
    after = sim.get_state()
    assert after.step == before.step and np.array_equal(after.liner_h, before.liner_h)


# P3's artificial combustion trace (models/studies/p3-transport.toml, absolute): deg after TDC, MPa
_P3_THETA = np.radians([0.0, 5.0, 10.0, 20.0, 30.0, 45.0, 60.0, 90.0, 120.0, 128.0, 135.0, 180.0, 225.0, 270.0,
                        300.0, 320.0, 335.0, 345.0, 352.0])
_P3_P = 1e6 * np.array([16.0, 18.0, 17.2, 13.0, 9.5, 6.2, 4.4, 2.6, 1.9, 1.7, 0.2, 0.15, 0.15, 0.3, 0.8, 2.0, 4.5,
                        8.0, 12.5])


def _p3_pressure(theta):
    t = theta % (2.0 * math.pi)
    return float(np.interp(t, np.concatenate((_P3_THETA, [2.0 * math.pi])), np.concatenate((_P3_P, _P3_P[:1]))))


@pytest.mark.parametrize("profile", [{"inject": False}, {"inject": True, "liner.h_initial": 8.336e-6}],
                         ids=["flat", "third"])
def test_a_force_balance_without_a_root_holds_the_ring_at_the_jump(monkeypatch, profile):
    """The P3 ring with open-end cavitation under P3's combustion trace (18 MPa, p2 = 2/3 p1) at 40 RPM:
    at 359.75° the film load jumps across the applied load, so no h0 balances it, not with 8 sub-steps nor
    with the relaxed tolerance (the run used to end there with a ConvergenceError). The last retry holds the
    ring at the jump (or at the last point of a bracket still closed when the iterations run out: the 1/3
    profile): the run goes on, the step is counted (``jump_steps``, ``retries``), the oil budget
    still closes to rounding and every output is finite."""
    import importlib

    from ringpack.model_overrides import apply_overrides

    simulate_module = importlib.import_module("ringpack.simulation")   # the module (the package exports the function)

    made = []

    class Kept(PackSimulator):
        def __init__(self, model):
            super().__init__(model)
            made.append(self)

    monkeypatch.setattr(simulate_module, "PackSimulator", Kept)
    overrides = {"cavitation": 2.0, **{k: v for k, v in profile.items() if k != "inject"}}
    model = apply_overrides(load_model(MODELS / "p3_injection_profiles.toml"), overrides)
    r = simulate_module.simulate(model, 1.01, 40.0, pressure=_p3_pressure, step_deg=0.5, inject=profile["inject"],
                                 pressure_below=lambda th: max(1e5, 0.6667 * _p3_pressure(th)))
    sim = made[0]
    assert sim.jump_steps >= 1 and r.pack["retries"][-1] >= 1
    assert np.all(np.abs(r.pack["budget_error"]) < 1e-12)
    assert all(np.all(np.isfinite(v)) for v in r.ring.values()) and np.all(np.isfinite(r.liner_h))
