"""The gas network under the twin: ``models/scenario_network.toml`` (``gas.model = 1``) with the real FMUs.

The Engine FMU's ``p_cyl`` and ``p_scav`` drive the ring pack's land volumes and end gaps
(docs/physics.md, "The gas between the rings"); the scenario records them on ``/ringpack/gas``
(fields ``gas.<output>``, ringpack.outputs.GAS_OUTPUTS). One short run (3.5 revolutions at a 4 deg
communication step, the load stepping from 75 % to 50 % after the first revolution; about 5 s) is
read back from its MCAP file: the gas channel is there, the gas budget closes, every whole
revolution the network has counted leaks a positive blow-by, and the lands stay between the
pressures that drive them.

The record at t0 holds the outputs before the first doStep: the network has not started (its lands
are empty, ``gas.m_lands`` = 0, and show the pack file's scavenge pressure), so the checks on the
gas in the lands start at the first step.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from twinscenarios import NETWORK, write_scenario
from twin.cycles import CycleObserver
from twin.master import Master
from twin.mcapio import read_run
from twin.recorder import McapRecorder
from twin.scenario import load_scenario
from twin.system import resolve

CYCLES = 3.5        # [engine revolutions]: three whole ones from the start at TDC, half of a fourth
LANDS = 3           # the 4-ring pack of models/4t50mex_pack4.toml: N - 1 lands


@pytest.fixture(scope="module")
def network_run(tmp_path_factory, fmu_dir):
    tmp = tmp_path_factory.mktemp("network")
    path = write_scenario(tmp, fmu_dir, name="network", cycles=CYCLES, step_deg=4.0, change_at=1.0, source=NETWORK)
    system = resolve(load_scenario(path))
    assert system.scenario.run.cycles == CYCLES          # the short variant, not the scenario's 8 revolutions
    cycles = CycleObserver()
    result = Master(system, [cycles, McapRecorder(system.scenario.record.path, cycles)]).run()
    return system, result, cycles, read_run(system.scenario.record.path)


def _series(run, topic: str, field: str) -> np.ndarray:
    return np.asarray(run.series(topic, field)[1], dtype=float)


def _gas(run, name: str) -> np.ndarray:
    """A ``/ringpack/gas`` field: the FMU's ``gas.<name>`` (the channel keeps the ``gas.`` prefix)."""
    return _series(run, "/ringpack/gas", f"gas.{name}")


def test_the_network_scenario_records_the_gas_channel(network_run):
    _, result, _, run = network_run
    assert run.complete and run.metadata["outcome"]["status"] == "completed"
    assert run.metadata["parameters"]["RingPack.gas.model"] == "1"          # the scenario switched it on
    fields = set(run.fields("/ringpack/gas"))
    assert {f"gas.{n}" for n in ("mdot_blowby", "Q_blowby", "mdot_reverse_top", "m_blowby", "m_reverse_top",
                                 "m_blowby_cycle", "m_lands", "mass_error")} <= fields
    assert {f"gas.p_land[{k}]" for k in range(1, LANDS + 1)} <= fields
    assert len(run.topic("/ringpack/gas")[1]) == result.steps + 1
    # the network ran: gas went through the pack and filled the lands (the pressure drops report no flow)
    assert _gas(run, "m_blowby")[-1] > 0.0
    assert _gas(run, "m_lands")[1:].min() > 0.0


def test_the_gas_budget_closes_to_rounding(network_run):
    """``gas.mass_error``: (lands + blow-by - inflow - initial) over the largest of the initial gas, the inflow
    and the blow-by (ringpack.gasnetwork.output_vector); physics.md gives <= 3.5e-16 over 300 revolutions."""
    _, _, _, run = network_run
    error = _gas(run, "mass_error")
    assert np.isfinite(error).all()
    assert np.abs(error).max() < 1e-12, np.abs(error).max()


def test_every_whole_revolution_leaks_a_positive_blowby(network_run):
    """``gas.m_blowby_cycle`` is the blow-by of the last revolution the network saw whole, from one TDC it
    crossed to the next (0 before: the run's start at TDC is not a crossing, so the first revolution is not
    counted). For the second and third /cycle rows it is positive, finite, of the size physics.md's
    sensitivity table gives (0.29-0.31 g at 50-100 % load), and equal to the growth of the cumulative
    ``gas.m_blowby`` over the row (to 2 %: the rows end at the Engine's cycle counter, on communication steps
    of 4 deg, the network splits at TDC within its step; about one step's blow-by near TDC, ~1 %)."""
    _, _, cycles, run = network_run
    rows = cycles.rows
    assert [r["complete"] for r in rows] == [True, True, True, False]
    t, msgs = run.topic("/ringpack/gas")
    t = np.asarray(t, dtype=float) * 1e-9                               # log time = simulation time [s]
    per_cycle = np.array([m["gas.m_blowby_cycle"] for m in msgs], dtype=float)
    total = np.array([m["gas.m_blowby"] for m in msgs], dtype=float)
    assert per_cycle[t <= rows[1]["t_start"] + 0.5 * (rows[1]["t_end"] - rows[1]["t_start"])].max() == 0.0
    for row, nxt in zip(rows[1:3], rows[2:4]):
        value = per_cycle[np.searchsorted(t, 0.5 * (nxt["t_start"] + nxt["t_end"]))]   # half-way into the next
        assert math.isfinite(value) and value > 0.0, (row["cycle"], value)
        grown = np.interp(row["t_end"], t, total) - np.interp(row["t_start"], t, total)
        assert value == pytest.approx(grown, rel=0.02), (row["cycle"], value, grown)
        assert 0.2e-3 < value < 0.4e-3, (row["cycle"], value)           # [kg]


def test_the_lands_lie_between_the_scavenge_and_the_cylinder_pressure(network_run):
    """Each land holds gas that came from the cylinder or the scavenge space, so its pressure stays inside
    the range those two spanned over the run (not at every instant between them: late in the expansion
    land 1 is above the falling cylinder pressure, the reverse flow through the top ring's gap); the lands
    fill from the top, so their peaks fall ring by ring, the first below the cylinder's, the last above
    the scavenge pressure."""
    _, _, _, run = network_run
    p_cyl = _series(run, "/engine", "p_cyl")
    p_scav = _series(run, "/engine", "p_scav")
    lands = np.column_stack([_gas(run, f"p_land[{k}]") for k in range(1, LANDS + 1)])[1:]   # from the first step
    assert lands.shape[0] == p_cyl.shape[0] - 1 and np.isfinite(lands).all()
    low, high = min(p_scav.min(), p_cyl.min()), p_cyl.max()
    assert lands.min() >= low, (lands.min(), low)
    assert lands.max() <= high, (lands.max(), high)
    peaks = lands.max(axis=0)
    assert high > peaks[0] > peaks[1] > peaks[2] > p_scav.max(), (high, peaks, p_scav.max())
    assert _gas(run, "m_reverse_top")[-1] > 0.0                         # land 1 did rise above p_cyl
