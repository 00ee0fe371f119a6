"""The 4-ring 4T50ME-X pack under a firing pressure converges as the crank step halves
(physics.md, Convergence: the 4-ring firing table).

Before, a starved ring whose innermost inlet (at the minimum film) still took more oil than
arrived was given an *empty* film: no squeeze, so h0 fell to the asperity equilibrium (about
1.3 µm from 10 µm) within one step, whatever the step, and the film re-formed under squeeze
over the next degrees. A ring at that brink re-triggers it at each drop of its supply the step
resolves, so the number of such collapses per cycle grew as the step fell (ring 4: 0, 4, 8,
13, 26 at 0.5°, 0.25°, 0.125°, 0.0625°, 0.03125°), and each one left the film's oil in the
ring's store while the re-forming film drew as much again from the liner: the friction per
cycle drifted upwards (940.8, 942.0, 943.0, 945.7 J at 0.25° … 0.03125°, differences growing)
and the mean films fell. Now the squeeze film of the innermost inlet carries the ring (its h0
falls continuously), and the empty film is kept for where no film can balance.

Case: ``models/4t50mex_pack4.toml``, 96.7 RPM, ``ringpack.bench.firing_pressure``, no
injection, two revolutions from TDC; the second revolution is compared (the first starts from
the flat initial film). ``simulate`` takes each crank step as one internal step; the changes
between starved and fed are not located here (``switch_step`` 0): the scheme's own convergence.
With them located, as the pack file sets (1/128°), a located run's own noise shows: 952.3, 954.0,
953.8 J at 0.5, 0.25, 0.125° against 951.34, 951.30, 951.08 J (docs/physics.md, "The 4T50ME-X
pack's numerics").
"""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from ringpack import load_model, simulate
from ringpack.bench import firing_pressure
from ringpack.ring import N_OUT, O_AFRAC, O_H0, FilmStart, RingKernel, RingLoad, Tolerances, solve_ring_kernel

MODELS = Path(__file__).resolve().parents[2] / "models"
RPM = 96.7
STEPS = (0.5, 0.25, 0.125)   # crank steps [deg], halving


def second_cycle(model, step_deg):
    """(friction energy [J], consumed + drained [m³], mean h_min per ring [m]) of revolution 2."""
    r = simulate(model, 2, RPM, pressure=firing_pressure, step_deg=step_deg, inject=False)
    n = r.time.size // 2            # revolution 2 is the second half of the steps
    lost = r.pack["V_consumed"] + r.pack["V_drained"]
    return (r.pack["E_fric"][-1] - r.pack["E_fric"][n - 1], lost[-1] - lost[n - 1],
            np.asarray(r.ring["h_min"])[n:].mean(axis=0), r.pack["budget_error"])


def test_a_starved_ring_at_its_innermost_inlet_thins_at_a_rate_not_set_by_the_step():
    # The minimal case: one ring (ring 4 of the pack), no gas gradient (2.5 bar either side),
    # 3 m/s, 30 mPa s, a 10 um film last step, a 1 um supply film: even the innermost inlet
    # takes more than arrives. The squeeze rate (BDF1) couples h0 to the step; the film's
    # rate of thinning over one step must not depend on the step (it did: the empty film
    # jumped to 1.306 um at every step, a rate 0.087, 0.17, 0.35, 0.70 m/s ~ 1/dt).
    model = load_model(MODELS / "4t50mex_pack4.toml")
    ring = model.rings[3]
    kern = RingKernel(ring, model)
    u, eta, p, h_prev = 3.0, 0.03, 2.5e5, 10e-6
    rates = []
    for dt in (1e-4, 5e-5, 2.5e-5, 1.25e-5):
        out = np.empty(N_OUT)
        status = solve_ring_kernel(RingLoad(u, 1.0, eta, p, p, 1e-6 * u * dt, dt, False),
                                   FilmStart(h_prev, -h_prev / dt, 1.0 / dt, 0.5, 0.0, 0.0),
                                   kern.shape(ring.p_spring), Tolerances(1e-9, 60), kern.arrays(), out)
        assert status == 0 and out[O_AFRAC] == 1.0          # converged, inlet at the minimum film
        rates.append((h_prev - out[O_H0]) / dt)
    rates = np.array(rates)
    # measured 6.12, 6.28, 6.37, 6.42 mm/s: the thinning rate converges (first order), the
    # differences halve
    assert np.all(rates > 0.0) and np.all(rates < 0.02), rates
    d = np.abs(np.diff(rates))
    assert np.all(d[1:] <= 0.7 * d[:-1]), rates


@pytest.fixture(scope="module")
def runs():
    model = load_model(MODELS / "4t50mex_pack4.toml")
    model = dataclasses.replace(model, numerics=dataclasses.replace(model.numerics, switch_step=0.0))
    return [second_cycle(model, s) for s in STEPS]


def test_friction_energy_is_converged_to_the_resolution_at_half_a_degree(runs):
    e = np.array([r[0] for r in runs])
    # measured 2026-12-23 (the unwetted face as a gas leak, issue 19): 951.34, 951.30, 951.08 J at
    # 0.5, 0.25, 0.125 deg, 0.03 % apart, differences below the resolution of a friction figure
    # (before: 0.68 J then 0.23 J; before the innermost-inlet fix 0.03 J then 1.26 J, and 0.98,
    # 2.7 J further down, drifting upward)
    assert np.ptp(e) <= 5e-4 * e[-1], e
    # and no upward drift as the step halves
    assert e[-1] <= e[0] * (1.0 + 1e-4), e


def test_mean_films_converge_as_the_step_halves(runs):
    h = np.array([r[2] for r in runs])          # (steps, rings)
    d = np.abs(np.diff(h, axis=0))
    # every ring's mean h_min within 0.1 % at 0.125 deg of 0.25 deg (measured <= 5e-4;
    # before the fix the films fell by up to 3.4 % per halving: 8.55, 8.53, 8.25 um for ring 1)
    assert np.all(d[1] <= 1e-3 * h[-1]), h
    # and no ring's mean film falls as the step halves by more than that
    assert np.all(h[-1] - h[0] >= -1e-3 * h[-1]), h


def test_oil_lost_and_budget(runs):
    lost = np.array([r[1] for r in runs])
    # the oil lost in revolution 2 (consumed + drained, 0.0124-0.0127 cm3, mostly the drain of
    # the start-up film; the liner grid's noise, unchanged by the fix): within 3 % between halvings
    assert np.all(np.abs(np.diff(lost)) <= 0.03 * lost[-1]), lost
    for r in runs:
        assert np.max(np.abs(r[3])) <= 1e-12


def table(cycles=3, steps=(1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125)):
    """Rows of docs/physics.md's 4-ring firing table: per revolution 2..cycles, per step, with and
    without injection: friction energy [J], consumed and drained [mm³], mean h_min per ring [µm]."""
    model = load_model(MODELS / "4t50mex_pack4.toml")
    for inject in (False, True):
        for s in steps:
            r = simulate(model, cycles, RPM, pressure=firing_pressure, step_deg=s, inject=inject)
            per = r.time.size // cycles
            h = np.asarray(r.ring["h_min"])
            for c in range(1, cycles):
                i0, i1 = c * per - 1, (c + 1) * per - 1
                yield (inject, s, c + 1, r.pack["E_fric"][i1] - r.pack["E_fric"][i0],
                       (r.pack["V_consumed"][i1] - r.pack["V_consumed"][i0]) * 1e9,
                       (r.pack["V_drained"][i1] - r.pack["V_drained"][i0]) * 1e9,
                       h[i0 + 1:i1 + 1].mean(axis=0) * 1e6)


if __name__ == "__main__":   # the table: .venv/bin/python tests/physics/test_step_convergence_firing.py
    print("inject step_deg revolution E_fric_J consumed_mm3 drained_mm3 mean_h_min_um(rings 1-4)")
    for inject, s, c, e, cons, drain, h in table():
        print(f"{inject!s:6} {s:8.5f} {c} {e:10.4f} {cons:10.4f} {drain:10.4f} " + " ".join(f"{v:.4f}" for v in h),
              flush=True)
