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

With the default numerics (0.5 deg sub-steps, refined to 0.125 deg within 5 deg
of a dead centre, graded from 1/1024 deg after it) and no gas load at a
constant 100 rpm, communication steps of 0.5, 1, 5 and 10 deg over a revolution
and a bit (TDC, BDC, TDC and their windows) must give every output, diagnostics
included, to 1e-9 at the common 10-deg points: the sub-steps are anchored to
the crank-angle grid (fmi_support.substep.grid_substeps).  Before that, 1 vs
0.5 deg differed by up to 7.6e-4 from 715 deg on (the edge of the dead-centre
window) and 5 vs 0.5 deg by 3.5e-3.
"""
from __future__ import annotations

import math

from fmuhelp import Slave, run_ringpack

from fmi_support.substep import GRID_TOL, grid_substeps, substep_angles, substep_count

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


RPM100 = 100.0 * 2.0 * math.pi / 60.0   # [rad/s]
GRID_SPAN_DEG = 370.0


def _run_default(fmu, step_deg: float) -> dict[int, dict]:
    """Default numerics, no gas load (p_cyl = p_scav), 100 rpm: outputs at every 10-deg point."""
    from fmuhelp import P_SCAV, ring_inputs

    h = math.radians(step_deg) / RPM100
    slave = Slave(fmu)
    rows = {}
    try:
        assert slave.initialize() == 0
        for k in range(round(GRID_SPAN_DEG / step_deg)):
            inputs = dict(ring_inputs(k, h, RPM100), p_cyl=P_SCAV)
            assert slave.step(k * h, h, inputs) == 0, slave.messages[-3:]
            end = round((k + 1) * step_deg, 9)
            if end % 10.0 == 0.0:
                rows[round(end)] = slave.outputs()
    finally:
        slave.free()
    return rows


def test_outputs_do_not_depend_on_the_communication_step_at_default_numerics(ringpack_fmu):
    runs = {deg: _run_default(ringpack_fmu, deg) for deg in (0.5, 1.0, 5.0, 10.0)}
    reference = runs[0.5]
    assert sorted(reference) == list(range(10, 371, 10))
    for deg in (1.0, 5.0, 10.0):
        assert sorted(runs[deg]) == sorted(reference)
        for point, row in runs[deg].items():
            for name, value in row.items():
                ref = reference[point][name]
                assert abs(value - ref) <= 1e-9 * max(abs(value), abs(ref)), (
                    f"{deg} deg steps, {point} deg: {name} = {value!r} vs {ref!r} with 0.5 deg steps")


def test_grid_substeps_are_the_grid_cells_from_the_integer_index():
    d, omega = math.radians(0.5), RPM100
    h5 = math.radians(5.0) / omega
    theta = 37 * (omega * h5)                                  # a host's k * omega * h: off the grid by ulps
    starts, durations = grid_substeps(theta, omega, h5, d, 0.01)
    assert starts == [j * d for j in range(370, 380)] and durations == [d / omega] * 10
    starts, _ = grid_substeps(-theta, -omega, h5, d, 0.01)    # astern: downwards
    assert starts == [-j * d for j in range(370, 380)]
    assert grid_substeps(theta + 0.3 * d, omega, h5, d, 0.01) is None            # starts off the grid
    assert grid_substeps(theta + 2 * GRID_TOL * d, omega, h5, d, 0.01) is None   # just outside the tolerance
    assert grid_substeps(theta, omega, 0.73 * h5, d, 0.01) is None               # ends off the grid
    assert grid_substeps(theta, 0.0, h5, d, 0.01) is None                        # stopped
    starts, durations = grid_substeps(0.0, 1.0, 4 * d, d, 0.4 * d)               # time bound: d/4 cells
    assert starts == [k * d / 4 for k in range(16)] and max(durations) <= 0.4 * d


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
