"""RingPack.fmu driven through fmpy gives exactly what PackSimulator gives when called directly.

The communication step equals the model's max_step_angle d, so the FMU makes one
solver step per doStep and the direct loop below is the plain use of the
solver API, not a copy of the FMU's sub-stepping.  The host's crank angles
k omega h are on the crank-angle grid to rounding, so the FMU takes the step
at the grid angle k d (fmi_support.substep.grid_substeps); the direct loop
calls the solver at k d.  Assertion: every output of every step identical
(tolerance 0) over one full revolution (a two-stroke cycle), the gas outputs
(``gas.*``) included; with the gas network switched on by the FMU's
``gas.model`` parameter as well.
"""
from __future__ import annotations

import math

from fmuhelp import OMEGA, Slave, ring_inputs, run_ringpack

from ringpack import PackInputs, PackSimulator, load_model
from ringpack.outputs import GAS_OUTPUTS
from twin.build import REPO


def _gas(sim) -> dict:
    """The gas outputs of the solver under the FMU's names."""
    vec = sim.gas_output_vector()
    names = [f"gas.{name}" for name, _, _ in GAS_OUTPUTS]
    names += [f"gas.p_land[{k}]" for k in range(1, sim.n_rings)]
    return dict(zip(names, vec.tolist()))


def _assert_solver_matches(model, fmu_rows, n: int, h: float) -> dict:
    """Step the solver ``n`` times as :func:`run_ringpack` stepped the FMU; every output equal, bit for bit.

    Returns the solver's outputs of the last step (with the gas outputs)."""
    sim = PackSimulator(model)
    for k in range(n):
        u = ring_inputs(k, h)
        out = sim.step(PackInputs(k * model.numerics.max_step_angle, u["crank_speed"], u["p_cyl"], u["p_scav"],
                                  u["T_liner_top"], u["T_liner_bottom"], u["q_inj"]), h).as_dict()
        out.update(_gas(sim))
        mismatch = {name: (value, fmu_rows[k][name]) for name, value in out.items()
                    if fmu_rows[k][name] != value}
        assert not mismatch, f"step {k}: {mismatch}"
    return out

def test_fmu_equals_direct_solver_over_a_cycle(ringpack_fmu):
    model = load_model(REPO / "models" / "4t50mex_pack4.toml")
    h = model.numerics.max_step_angle / OMEGA
    n = round(2.0 * math.pi / model.numerics.max_step_angle)
    slave = Slave(ringpack_fmu)
    try:
        fmu_rows = run_ringpack(slave, n, h)
    finally:
        slave.free()
    out = _assert_solver_matches(model, fmu_rows, n, h)
    assert set(out) == set(fmu_rows[-1])  # the FMU exposes exactly the solver's outputs


def test_land_pressures_from_inputs_reach_the_solver(ringpack_fmu):
    from dataclasses import replace

    model = load_model(REPO / "models" / "4t50mex_pack4.toml")
    model = replace(model, gas=replace(model.gas, land_pressure_from_inputs=True))
    h = model.numerics.max_step_angle / OMEGA
    lands = {"p_land[1]": 6e5, "p_land[2]": 4e5, "p_land[3]": 3e5}
    slave = Slave(ringpack_fmu)
    sim = PackSimulator(model)
    try:
        assert slave.initialize({"land_pressure_from_inputs": True}) == 0
        for k in range(10):
            u = ring_inputs(k, h, constant_pressure=True)
            assert slave.step(k * h, h, {**u, **lands}) == 0, slave.messages[-2:]
            u["crank_angle"] = k * model.numerics.max_step_angle   # the grid angle the FMU steps from
            out = sim.step(PackInputs(*u.values(), p_land=tuple(lands.values())), h)
            assert slave.get(["ring[2].W_oil", "ring[3].h_min"]) == [out.rings[1].W_oil, out.rings[2].h_min]
    finally:
        slave.free()


def test_fmu_with_the_gas_network_equals_the_direct_solver(ringpack_fmu):
    """gas.model = 1 and a wider top ring gap, set by the host: the FMU runs the network as the solver does."""
    from dataclasses import replace

    model = load_model(REPO / "models" / "4t50mex_pack4.toml")
    rings = (replace(model.rings[0], end_gap=3e-3), *model.rings[1:])
    model = replace(model, rings=rings, gas=replace(model.gas, model="network", discharge_coefficient=0.7))
    h = model.numerics.max_step_angle / OMEGA
    n = 120
    slave = Slave(ringpack_fmu)
    try:
        fmu_rows = run_ringpack(slave, n, h, {"gas.model": 1, "ring[1].end_gap": 3e-3,
                                              "gas.discharge_coefficient": 0.7})
    finally:
        slave.free()
    _assert_solver_matches(model, fmu_rows, n, h)
    assert fmu_rows[-1]["gas.m_blowby"] > 0.0 and fmu_rows[-1]["gas.p_land[1]"] > ring_inputs(n - 1, h)["p_scav"]


def test_fmu_with_evaporation_equals_the_direct_solver(ringpack_fmu):
    """evaporation.model = 1 and another k_g, set by the host: the FMU evaporates as the solver does, and
    V_evaporated is appended after the gas outputs."""
    from dataclasses import replace

    model = load_model(REPO / "models" / "4t50mex_pack4.toml")
    model = replace(model, evaporation=replace(model.evaporation, model="lumped", mass_transfer_coefficient=0.03))
    h = model.numerics.max_step_angle / OMEGA
    n = 120
    slave = Slave(ringpack_fmu)
    try:
        fmu_rows = run_ringpack(slave, n, h, {"evaporation.model": 1, "evaporation.mass_transfer_coefficient": 0.03})
    finally:
        slave.free()
    _assert_solver_matches(model, fmu_rows, n, h)
    assert fmu_rows[-1]["V_evaporated"] > 0.0 and abs(fmu_rows[-1]["budget_error"]) < 1e-12
