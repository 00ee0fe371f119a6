"""The oil booked at a reversal converges with the step only where the step is fine at the dead centre
(physics.md, Convergence: "At the dead centres").

The oil the top ring pushes into the chamber at TDC (consumption) and the bottom ring leaves at
BDC (drain) is what has accumulated in front of the ring when it stops: it is settled by the
squeeze film and the regime switches of the last degrees before the dead centre. With a uniform
step it converges only from about 0.125° (4-ring pack, nx = 200, firing, revolution 4:
consumption 0.093, 0.204, 0.258, 0.268, 0.265, 0.268 mm³ at 1° … 0.03125°), so the solver
refines any step that comes within ``numerics.dead_centre_window`` (5°) of a dead centre to
``numerics.dead_centre_step`` (0.125°): then 0.2694, 0.2695, 0.2704 mm³ at 1°, 0.5°, 0.25°.

Steps that start less than ``numerics.reversal_window`` (1°) after a dead centre are cut into steps
of ``numerics.reversal_step`` (1/1024°) at the dead centre, growing as 1/16 of the angle past it
(``numerics.reversal_step_ratio``), at breakpoints fixed past the dead centre: under the engine model the top ring's film lifts off
the liner there or not, and that decides the oil it loses one revolution later (physics.md,
"Under the engine"; ``tests/soak/test_step_convergence.py``).

Case: ``models/4t50mex_pack4.toml`` at nx = 100, 96.7 RPM, ``ringpack.bench.firing_pressure``, no
injection, three revolutions from TDC; revolution 3 is compared.
"""
import dataclasses
import math
from pathlib import Path

import pytest

from ringpack import load_model, simulate
from ringpack.bench import firing_pressure
from ringpack.model_overrides import apply_overrides
from ringpack.packloop import dead_centre_parts, reversal_offset, reversal_step

MODELS = Path(__file__).resolve().parents[2] / "models"
RPM = 96.7
DEG = math.radians(1.0)


@pytest.mark.parametrize("theta0, dtheta, parts", [
    (10 * DEG, 0.5 * DEG, 1),                 # far from a dead centre
    (175.5 * DEG, 0.5 * DEG, 4),              # ending 4° before BDC: 0.5° / 0.125°
    (174 * DEG, 0.5 * DEG, 1),                # ending 5.5° before BDC
    (179.8 * DEG, 0.5 * DEG, 4),              # containing BDC
    (359.9 * DEG, 1.0 * DEG, 8),              # containing TDC (the next revolution's 0)
    (5.9 * DEG, -1.0 * DEG, 8),               # astern, ending 4.9° from TDC
    (6.5 * DEG, -1.0 * DEG, 1),               # astern, ending 5.5° from TDC
    (-3 * DEG, 0.1 * DEG, 1),                 # already finer than the refined step
    (2 * DEG, 0.0, 1),                        # a stopped engine: no angle, no parts
])
def test_steps_near_a_dead_centre_are_cut_to_the_refined_step(theta0, dtheta, parts):
    assert dead_centre_parts(theta0, dtheta, 5 * DEG, 0.125 * DEG) == parts


def test_no_window_no_refinement():
    assert dead_centre_parts(179.8 * DEG, 0.5 * DEG, 0.0, 0.125 * DEG) == 1


FINE = math.radians(1.0 / 1024.0)


@pytest.mark.parametrize("theta0, dtheta, offset", [
    (0.0, 0.5 * DEG, 0.0),                    # starting at TDC
    (180.3 * DEG, 0.125 * DEG, 0.3 * DEG),    # 0.3° past BDC
    (360.99 * DEG, 0.125 * DEG, 0.99 * DEG),  # 0.99° past TDC, reaching beyond the window
    (181.2 * DEG, 0.5 * DEG, -1.0),           # 1.2° past BDC: outside the window
    (179.8 * DEG, 0.5 * DEG, -1.0),           # containing BDC: split there first, its part after is graded
    (179.999 * DEG, 0.5 * DEG, 0.0),          # 0.001° short of BDC (0.2 % of the step): at it
    (179.7 * DEG, 0.25 * DEG, -1.0),          # ending 0.05° before BDC: approaching
    (0.0, -0.5 * DEG, 0.0),                   # astern from TDC
    (359.7 * DEG, -0.5 * DEG, 0.3 * DEG),     # astern, 0.3° past TDC (360°)
    (0.3 * DEG, -0.5 * DEG, -1.0),            # astern, 0.3° before TDC: approaching
    (0.0, 0.0, -1.0),                         # a stopped engine at TDC
])
def test_how_far_a_step_starts_past_a_dead_centre(theta0, dtheta, offset):
    assert reversal_offset(theta0, dtheta, 1.0 * DEG) == pytest.approx(offset, abs=1e-12)


def test_no_reversal_window_no_refinement():
    assert reversal_offset(0.0, 0.5 * DEG, 0.0) == -1.0


def test_the_step_after_a_dead_centre_grows_in_proportion_to_the_angle_past_it():
    assert reversal_step(0.0, FINE, 1 / 16) == FINE
    assert reversal_step(8 * FINE, FINE, 1 / 16) == FINE          # below 16 first steps: the first step
    assert reversal_step(1.0 * DEG, FINE, 1 / 16) == pytest.approx(DEG / 16, rel=1e-15)
    assert reversal_step(1.0 * DEG, FINE, 0.0) == FINE              # ratio 0: uniform


def third_revolution(model, step_deg):
    """(oil consumed, oil drained) in revolution 3 [m³]."""
    r = simulate(model, 3, RPM, pressure=firing_pressure, step_deg=step_deg, inject=False)
    n = r.time.size // 3
    return tuple(r.pack[k][-1] - r.pack[k][-n - 1] for k in ("V_consumed", "V_drained"))


def test_consumption_and_drain_at_half_a_degree_are_within_the_resolution_of_a_thirty_second():
    """Measured 2026-12-23 (issue 19): the drain of revolution 3 is 1.5000 mm³ at the default against
    1.4978 uniform at 0.03125° (0.15 %; uniform 0.0625°, 0.125°: 1.4979), 1.5222 at 0.5° with no
    refinement (1.6 %). The top ring throws nothing off at TDC at any step: the 0.33 mm³ "consumed"
    here before was its spurious lift after firing TDC (a film of zero length that held the
    cylinder-to-land pressure step, docs/physics.md §4), which the gas leak over the unwetted face
    removed."""
    base = apply_overrides(load_model(MODELS / "4t50mex_pack4.toml"), {"nx": 100})
    uniform = dataclasses.replace(base, numerics=dataclasses.replace(base.numerics, dead_centre_window=0.0,
                                                                     reversal_window=0.0))
    ref = third_revolution(uniform, 0.03125)        # uniform 0.03125°: the converged figure
    refined = third_revolution(base, 0.5)           # the default: 0.5°, refined near and after the dead centres
    coarse = third_revolution(uniform, 0.5)         # 0.5° everywhere
    for run in (ref, refined, coarse):
        assert 0.0 <= run[0] <= 1e-3 * run[1], run  # no throw-off at TDC: the ring does not lift
    assert ref[1] > 0.0
    assert abs(refined[1] - ref[1]) <= 0.005 * ref[1], (refined, ref)
    # without the refinement the drain is further off (the test can fail)
    assert abs(coarse[1] - ref[1]) > 3.0 * abs(refined[1] - ref[1]), (coarse, refined, ref)


def test_the_reversal_grading_alone_moves_the_drain_by_less_than_a_tenth_of_a_percent_here():
    """Without a second root of the force balance (this synthetic trace) the step after the dead centre
    matters little: measured 2026-12-23 the drain 1.5003 mm³ without the grading against 1.5000, nothing
    consumed either way."""
    base = apply_overrides(load_model(MODELS / "4t50mex_pack4.toml"), {"nx": 100})
    off = dataclasses.replace(base, numerics=dataclasses.replace(base.numerics, reversal_window=0.0))
    with_it, without = third_revolution(base, 0.5), third_revolution(off, 0.5)
    assert with_it[0] <= 1e-3 * with_it[1] and without[0] <= 1e-3 * without[1], (with_it, without)
    assert abs(with_it[1] - without[1]) <= 0.001 * with_it[1], (with_it, without)
