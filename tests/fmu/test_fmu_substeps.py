"""Sub-stepping: results do not depend on the importer's communication step.

With max_step_angle = 0.1 deg and constant pressures, communication steps of
0.1, 1 and 5 deg all make the same 0.1-deg solver steps; the FMU recomputes the
sub-step angles from the step's start angle (theta + k omega h / n), so runs
differ only by rounding.  Assertion: at every common 5-deg point, every output
agrees to a relative 1e-9 (absolute floor 1e-15 in SI units, for outputs that
are exactly zero in one run, e.g. asperity loads at a thick film).  Solver
diagnostics are left out: the force-balance ``residual`` and ``iterations`` (they
follow the Newton path, whose stopping test sits at the 1e-9 tolerance itself)
and ``budget_error`` (rounding-level by construction, ~1e-16).
"""
from __future__ import annotations

import math

from fmuhelp import Slave, run_ringpack

from fmi_support.substep import substep_angles, substep_count

MAX_STEP = math.radians(0.1)
DIAGNOSTICS = ("residual", "iterations", "budget_error")
SPAN_DEG = 40.0


def _run(fmu, step_deg: float) -> dict[int, dict]:
    from fmuhelp import OMEGA

    h = math.radians(step_deg) / OMEGA
    n = round(SPAN_DEG / step_deg)
    slave = Slave(fmu)
    try:
        rows = run_ringpack(slave, n, h, {"max_step_angle": MAX_STEP}, constant_pressure=True)
    finally:
        slave.free()
    every = round(5.0 / step_deg)
    return {(k + 1) // every: row for k, row in enumerate(rows) if (k + 1) % every == 0}


def test_communication_step_does_not_change_results(ringpack_fmu):
    runs = {deg: _run(ringpack_fmu, deg) for deg in (0.1, 1.0, 5.0)}
    reference = runs[0.1]
    assert len(reference) == SPAN_DEG / 5.0
    for deg in (1.0, 5.0):
        for point, row in runs[deg].items():
            for name, value in row.items():
                if name.rsplit(".", 1)[-1] in DIAGNOSTICS:
                    continue
                ref = reference[point][name]
                assert abs(value - ref) <= 1e-9 * max(abs(value), abs(ref)) + 1e-15, (
                    f"{deg} deg steps, point {point}: {name} = {value!r} vs {ref!r} with 0.1 deg steps")


def test_substep_count_takes_the_tighter_bound():
    omega = 12.88
    h5 = math.radians(5.0) / omega
    assert substep_count(omega, h5, math.radians(0.1), 1.0) == 50        # not 51 from rounding
    assert substep_count(-omega, h5, math.radians(0.1), 1.0) == 50       # astern: |omega|
    assert substep_count(0.0, 0.35, math.radians(0.1), 0.01) == 35       # stopped: time bound
    assert substep_count(omega, 1e-9, math.radians(0.1), 0.01) == 1


def test_substep_angles_come_from_the_integer_index():
    angles, dt = substep_angles(1.0, 2.0, 0.3, 3)
    assert angles == [1.0, 1.0 + 1 * (2.0 * 0.3 / 3), 1.0 + 2 * (2.0 * 0.3 / 3)]
    assert dt == 0.3 / 3


def test_astern_and_stopped_engine_run(ringpack_fmu):
    from fmuhelp import OMEGA, ring_inputs

    slave = Slave(ringpack_fmu)
    try:
        assert slave.initialize() == 0
        h = math.radians(2.0) / OMEGA
        for k in range(10):                                      # astern: crank angle decreasing
            assert slave.step(k * h, h, ring_inputs(k, h, -OMEGA)) == 0, slave.messages[-2:]
        stopped = ring_inputs(10, h, -OMEGA)
        stopped["crank_speed"] = 0.0                             # then stopped for 0.05 s (5 x 0.01 s)
        assert slave.step(10 * h, 0.05, stopped) == 0, slave.messages[-2:]
        assert slave.get(["ring[1].h_min"])[0] > 0.0
    finally:
        slave.free()
