"""The oil booked at a reversal converges with the step only where the step is fine at the dead centre
(physics.md, Convergence: "At the dead centres").

The oil the top ring pushes into the chamber at TDC (consumption) and the bottom ring leaves at
BDC (drain) is what has accumulated in front of the ring when it stops: it is settled by the
squeeze film and the regime switches of the last degrees before the dead centre. With a uniform
step it converges only from about 0.125° (4-ring pack, firing, revolution 3 per cycle:
consumption 0.093, 0.204, 0.258, 0.268, 0.265, 0.268 mm³ at 1° … 0.03125°), so the solver
refines any step that comes within ``numerics.dead_centre_window`` (5°) of a dead centre to
``numerics.dead_centre_step`` (0.125°): then 0.266, 0.267, 0.268 mm³ at 1°, 0.5°, 0.25°.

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
from ringpack.packloop import dead_centre_parts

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


def third_revolution(model, step_deg):
    """(oil consumed, oil drained) in revolution 3 [m³]."""
    r = simulate(model, 3, RPM, pressure=firing_pressure, step_deg=step_deg, inject=False)
    n = r.time.size // 3
    return tuple(r.pack[k][-1] - r.pack[k][-n - 1] for k in ("V_consumed", "V_drained"))


def test_consumption_and_drain_at_half_a_degree_are_within_one_percent_of_an_eighth():
    base = apply_overrides(load_model(MODELS / "4t50mex_pack4.toml"), {"nx": 100})
    uniform = dataclasses.replace(base, numerics=dataclasses.replace(base.numerics, dead_centre_window=0.0))
    ref = third_revolution(uniform, 0.125)          # uniform 0.125°: the converged figure (±1 %)
    refined = third_revolution(base, 0.5)           # the default: 0.5°, refined to 0.125° within 5°
    coarse = third_revolution(uniform, 0.5)         # 0.5° everywhere
    for name, r, got, bad in zip(("consumed", "drained"), ref, refined, coarse):
        assert r > 0.0, name
        assert abs(got - r) <= 0.01 * r, (name, got, r)
    # without the refinement the consumption at 0.5° is a fifth short (the test can fail)
    assert coarse[0] < 0.9 * ref[0], (coarse[0], ref[0])
