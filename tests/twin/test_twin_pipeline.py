"""The pipelined master: the engine and lubricator in a second process, ahead of the ring pack.

What it must keep: the numbers (bit for bit the single-process run's, both
coupling orders), an FMU error of the head process reported like any other
(its message, at its step, a finished file), the split only where nothing
flows back, and no orphaned child when the run is killed.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from twinscenarios import REPO, assert_failed_file_names, polled_run, write_scenario
from twinfakes import fake_descriptions
from twin.cycles import CycleObserver
from twin.errors import FMUError
from twin.headproc import split
from twin.master import Master
from twin.mcapio import read_run
from twin.observers import MemoryObserver
from twin.recorder import McapRecorder
from twin.scenario import load_scenario
from twin.system import resolve


def _run(path, pipeline, record=False):
    system = resolve(load_scenario(path))
    memory = MemoryObserver()
    observers = [memory]
    if record:
        cycles = CycleObserver()
        observers = [cycles, McapRecorder(system.scenario.record.path, cycles), memory]
    result = Master(system, observers, pipeline=pipeline).run()
    return system, result, memory


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_pipelined_run_equals_the_single_process_run_bit_for_bit(tmp_path, fmu_dir, algorithm):
    path = write_scenario(tmp_path, fmu_dir, name="pipe", cycles=1.2, step_deg=4.0, change_at=0.5,
                          algorithm=algorithm)
    _, single, a = _run(path, pipeline=False)
    _, piped, b = _run(path, pipeline=True)
    assert piped.pipelined and not single.pipelined
    assert piped.steps == single.steps > 100 and piped.revolutions == single.revolutions
    _same(a, b)                                              # NaN == NaN
    assert piped.dostep_s["Engine"] > 0 and piped.dostep_s["Lubricator"] > 0 and piped.dostep_s["RingPack"] > 0


def _same(a: MemoryObserver, b: MemoryObserver) -> None:
    assert a.time_ns == b.time_ns and a.data.keys() == b.data.keys()
    for key in a.data:
        np.testing.assert_array_equal(np.array([v for _, v in a.data[key]], dtype=float),
                                      np.array([v for _, v in b.data[key]], dtype=float), err_msg=key)


def test_astern_and_stopped_engines_run_pipelined_like_in_one_process(tmp_path, fmu_dir):
    """Legal states: astern (the crank angle decreases), and a stopped engine (zero load, zero speed,
    a time step) whose ring pack keeps its squeeze films and whose lubricator does not inject."""
    astern = write_scenario(tmp_path, fmu_dir, name="astern", cycles=0.6, step_deg=4.0, change_at=0.3,
                            replace={"initial_load = 0.75 ": "astern = true\ninitial_load = 0.75 "},
                            extra="[fmu.Lubricator.parameters]\nastern = true\n")
    stopped = write_scenario(tmp_path, fmu_dir, name="stopped", cycles=0.3, change_at=0.3,
                             replace={"cycles = 0.3 ": "duration_s = 0.2 ", "step_deg = 3.0 ": "step_s = 0.002 ",
                                      "initial = 0.75 ": "initial = 0.0 ", "initial_load = 0.75 ": "initial_load = 0.0 "})
    for path in (astern, stopped):
        _, single, a = _run(path, pipeline=False)
        _, piped, b = _run(path, pipeline=True)
        assert piped.pipelined and piped.steps == single.steps > 50
        _same(a, b)
    _, theta = a.series("Engine.crank_angle")
    assert np.all(theta == theta[0]) and np.all(a.series("Engine.crank_speed")[1] == 0.0)
    assert np.all(np.isfinite(a.series("RingPack.ring[1].h_min")[1]))
    assert np.all(a.series("Lubricator.injections")[1] == 0.0)
    _, single, a = _run(astern, pipeline=False)
    _, theta = a.series("Engine.crank_angle")
    assert np.all(np.diff(theta) < 0.0) and np.all(a.series("Engine.crank_speed")[1] < 0.0)


def test_split_needs_a_head_that_nothing_feeds_back_into(tmp_path):
    def system(replace=None, extra=""):
        path = write_scenario(tmp_path, tmp_path, name="split", replace=replace, extra=extra)
        return resolve(load_scenario(path), fake_descriptions(tmp_path, rings=2, liner=3))

    assert split(system()) == (["Engine", "Lubricator"], ["RingPack"])
    # the ring pack feeds the lubricator: only the engine can run ahead
    fed = system(replace={'from = "Engine.shaft_power"': 'from = "RingPack.P_fric"'})
    assert split(fed) == (["Engine"], ["Lubricator", "RingPack"])
    # ... and feeding the engine too leaves nothing to split
    looped = system(replace={'from = "Engine.shaft_power"': 'from = "RingPack.P_fric"',
                             'to = ["Engine.load", "Lubricator.load"]': 'to = "Lubricator.load"'},
                    extra='[[connection]]\nfrom = "RingPack.P_fric"\nto = "Engine.load"\n')
    assert split(looped) is None


def test_failing_head_fmu_stops_the_run_at_its_step_with_its_message(tmp_path, fmu_dir):
    # miswired on purpose: the lubricator is fed the piston velocity as shaft power, negative in the upstroke
    path = write_scenario(tmp_path, fmu_dir, name="headfail", cycles=1.0, step_deg=6.0,
                          replace={'from = "Engine.shaft_power"': 'from = "Engine.piston_velocity"'})
    failures = {}
    for pipeline in (False, True):
        system = resolve(load_scenario(path))
        memory = MemoryObserver()
        cycles = CycleObserver()
        recorder = McapRecorder(system.scenario.record.path, cycles)
        with pytest.raises(FMUError) as info:
            Master(system, [cycles, recorder, memory], pipeline=pipeline).run()
        err = info.value
        assert err.instance == "Lubricator" and err.function == "fmi2DoStep" and "shaft_power" in str(err)
        assert_failed_file_names(system.scenario.record.path, "shaft_power")
        assert memory.info.pipelined is pipeline
        failures[pipeline] = (str(err), memory.outcome.steps, memory.time_ns)
    assert failures[True] == failures[False]      # same message, same step, same recorded points


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(x) for x in path.read_text().split()] if path.exists() else []


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(") ")[1][0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs /proc")
def test_killed_run_leaves_no_head_process_behind(tmp_path, fmu_dir):
    path = write_scenario(tmp_path, fmu_dir, name="orphan", cycles=40.0, step_deg=4.0, change_at=20.0)
    out = tmp_path / "orphan.mcap"
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), str(REPO / "fmu_src"), env.get("PYTHONPATH", "")])
    proc = subprocess.Popen([sys.executable, "-m", "twin", "run", str(path), "--no-progress"], cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(polled_run(out).topic("/cycle")[1]) < 1:
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.2)
    children = _children(proc.pid)
    assert len(children) >= 2                      # the head process and the MCAP writer
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and any(_alive(c) for c in children):
        time.sleep(0.2)
    assert not any(_alive(c) for c in children)
    assert read_run(out).metadata["outcome"]["status"] == "lost"


def test_bench_compare_alternates_the_two_modes(tmp_path, fmu_dir):
    """twin bench --compare: one pipelined and one single-process run per round (figures, not asserted)."""
    from twin.bench import bench

    path = write_scenario(tmp_path, fmu_dir, name="bench", cycles=0.3, step_deg=4.0, change_at=0.1)
    out = bench(path, runs=2, warmup=False, compare=True)
    assert [r["pipelined"] for r in out["runs"]] == [True, True]
    assert [r["pipelined"] for r in out["single_process"]["runs"]] == [False, False]
    for figures in (out, out["single_process"]):
        m = figures["median"]
        assert m["real_time_factor"] > 0 and 0 <= m["outside_ringpack_share"] < 1 and m["mcap_bytes_per_cycle"] > 0
        assert {r["steps"] for r in figures["runs"]} == {out["runs"][0]["steps"]}
