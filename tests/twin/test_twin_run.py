"""Short twin runs with the real FMUs, read back from MCAP.

One short run (1.5 cycles at a coarse communication step, load step inside)
is shared by the first tests; the others start their own runs (failing FMU,
SIGKILL, SIGINT) in subprocesses where the point is how the process ends.
"""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from foxglove_rules import problems
from twinscenarios import REPO, assert_failed_file_names, assert_replay_equals_memory, polled_run, write_scenario
from twin.cycles import CycleObserver
from twin.errors import FMUError
from twin.master import Master
from twin.mcapio import read_run
from twin.observers import MemoryObserver
from twin.recorder import McapRecorder
from twin.scenario import VarRef, load_scenario
from twin.system import resolve

BUDGET = ("V_liner", "V_acc_total", "V_under_rings", "V_consumed", "V_drained")


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), str(REPO / "fmu_src"), env.get("PYTHONPATH", "")])
    return env


@pytest.fixture(scope="module")
def short_run(tmp_path_factory, fmu_dir):
    tmp = tmp_path_factory.mktemp("short")
    path = write_scenario(tmp, fmu_dir, name="short", cycles=2.2, step_deg=4.0, change_at=1.0)
    system = resolve(load_scenario(path))
    extra = [VarRef("Lubricator", "V_injected")] + [VarRef("RingPack", n) for n in BUDGET + ("V_injected",)]
    cycles = CycleObserver()
    memory = MemoryObserver()
    budget = MemoryObserver(extra)
    recorder = McapRecorder(system.scenario.record.path, cycles)
    result = Master(system, [cycles, recorder, memory, budget]).run()
    return system, result, memory, budget, cycles, system.scenario.record.path


def test_every_channel_is_recorded_with_its_schema(short_run):
    system, result, _, _, _, path = short_run
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        assert set(channels) == {c.topic for c in system.channels} | {"/liner/grid", "/cycle", "/log"}
        rings = [t for t in channels if t.startswith("/ringpack/ring")]
        assert len(rings) == len(system.rings) >= 2
        for s in summary.schemas.values():
            assert problems(json.loads(s.data)) == [], s.name     # Foxglove's/Lichtblick's parser takes it
        validators = {sid: jsonschema.Draft202012Validator(json.loads(s.data)) for sid, s in summary.schemas.items()}
        seen = set()
        for schema, channel, message in reader.iter_messages():
            if channel.topic not in seen:       # validate the first message of every topic
                validators[schema.id].validate(json.loads(message.data))
                seen.add(channel.topic)
        assert seen == set(channels)          # /log has at least the outcome line
        counts = summary.statistics.channel_message_counts
        assert counts[channels["/engine"].id] == result.steps + 1
        assert counts[channels["/liner/film"].id] == result.steps // 5 + 1
        assert counts[channels["/liner/grid"].id] == counts[channels["/liner/film"].id]
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        attachment = next(reader.iter_attachments())
    assert meta["outcome"]["status"] == "completed"
    assert result.pipelined and meta["scenario"]["pipelined"] == "true"   # the default
    for name, info in system.fmus.items():
        assert meta["fmus"][f"{name}.guid"] == info.guid
    assert "RingPack.nx" in meta["parameters"] and meta["versions"]["fmpy"] == "0.3.32"
    assert attachment.data.decode() == system.scenario.text


def test_replayed_values_equal_the_in_memory_observer(short_run):
    system, _, memory, _, _, path = short_run
    run = read_run(path)
    assert run.complete
    assert_replay_equals_memory(system, run, memory)


def test_oil_budget_over_the_run(short_run):
    """Lubricator injected = RingPack injected = liner + accumulated + under rings + consumed + drained - initial.

    Tolerance: 1e-9 of the oil in the system (physics.md section 6 asks 1e-9 at every step); the
    lubricator-to-ring-pack hand-over is exact up to summation round-off under Gauss-Seidel.
    """
    _, _, _, budget, _, _ = short_run
    lub = budget.series("Lubricator.V_injected")[1]
    inj = budget.series("RingPack.V_injected")[1]
    held = sum(budget.series(f"RingPack.{n}")[1] for n in BUDGET)
    assert lub[-1] > 0.0, "the run must contain an injection"
    np.testing.assert_allclose(inj, lub, rtol=0, atol=1e-12 * lub[-1])
    # reference: the outputs at t0 (the initial film, before any doStep); every step must
    # conserve the oil from there on
    assert held[0] > 0.0
    total = held[0] + inj[-1]
    np.testing.assert_allclose(held - held[0], inj - inj[0], rtol=0, atol=1e-9 * total)


def test_replay_shows_where_the_oil_went(short_run, tmp_path):
    """The summary's oil balance and oil_balance.png close: start + injected = consumed + drained + held."""
    from twin.plotdata import gather
    from twin.replay import replay_file

    _, _, _, budget, _, path = short_run
    result = replay_file(path, plot=tmp_path / "plots")
    assert "oil_balance.png" in {p.name for p in result.plots}
    assert "oil balance  in the model at the start" in result.summary and "on liner [mm3]" in result.summary
    _, data, rows = gather(path)
    start = rows[0]["V_model_start"]
    flows = sum(r["V_injected"] - r["V_consumed"] - r["V_drained"] for r in rows)
    held = rows[-1]["V_liner"] + rows[-1]["V_banks"] + rows[-1]["V_films"]
    assert abs(start + flows - held) < 1e-9 * (start + sum(r["V_injected"] for r in rows))
    last = dict(zip(data.balance_fields, data.balance.array()[-1, 1:]))
    for name in BUDGET:
        assert last[name] == pytest.approx(budget.series(f"RingPack.{name}")[1][-1], rel=1e-12)


def test_cycle_summary_has_the_consumption(short_run):
    _, _, _, _, cycles, path = short_run
    rows = read_run(path).topic("/cycle")[1]
    assert rows == cycles.rows
    whole = [r for r in rows if r["complete"]]
    assert whole and all(r["consumption"] >= 0 and r["E_shaft"] > 0 and r["film_min"] > 0 for r in whole)
    assert rows[0]["load_mean"] == pytest.approx(0.75) and rows[-1]["load_mean"] == pytest.approx(0.5)
    for r in rows:   # what came in left as thrown off, evaporated (0 here) and drained, or stayed (retained)
        evaporated = r["V_evaporated"] if math.isfinite(r["V_evaporated"]) else 0.0
        gone = r["V_consumed"] + evaporated + r["V_drained"] + r["V_retained"]
        assert abs(gone - r["V_injected"]) < 1e-9 * r["V_model_start"], r
    assert any(abs(r["V_retained"]) > 1e-9 for r in rows)       # > 1 mm3: the oil in the model does change


def test_failing_fmu_stops_the_run_with_its_message_and_a_finished_file(tmp_path, fmu_dir):
    # miswired on purpose: the piston velocity goes negative in the upstroke, a negative pressure
    path = write_scenario(tmp_path, fmu_dir, name="fail", cycles=1.0, step_deg=6.0,
                          replace={'from = "Engine.p_scav"': 'from = "Engine.piston_velocity"'})
    system = resolve(load_scenario(path))
    cycles = CycleObserver()
    recorder = McapRecorder(system.scenario.record.path, cycles)
    with pytest.raises(FMUError) as info:
        Master(system, [cycles, recorder]).run()
    err = info.value
    assert err.instance == "RingPack" and err.function == "fmi2DoStep" and err.messages
    assert "p_scav" in str(err)
    assert_failed_file_names(system.scenario.record.path, "p_scav")
    # the CLI says the same in one line per fact and exits 1
    proc = subprocess.run([sys.executable, "-m", "twin", "run", str(path), "--no-progress", "--force"], cwd=tmp_path,
                          capture_output=True, text=True, env=_env())
    assert proc.returncode == 1 and "p_scav" in proc.stderr and "recording finished" in proc.stderr


def _start(tmp_path, fmu_dir, name):
    path = write_scenario(tmp_path, fmu_dir, name=name, cycles=40.0, step_deg=4.0, change_at=20.0)
    out = tmp_path / f"{name}.mcap"
    proc = subprocess.Popen([sys.executable, "-m", "twin", "run", str(path), "--no-progress"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(),
                            start_new_session=True)   # its own process group: the run and its writer
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:       # wait for the first flushed cycle (a few chunks on disk)
        if len(polled_run(out).topic("/cycle")[1]) >= 2:
            return proc, out
        if proc.poll() is not None:
            pytest.fail(f"run ended early: {proc.stderr.read()}")
        time.sleep(0.2)
    proc.kill()
    pytest.fail("no cycle recorded within 120 s")


def test_sigkill_leaves_finished_chunks_readable_and_recoverable(tmp_path, fmu_dir):
    """SIGKILL to the run and its MCAP writer process: the finished chunks stay readable."""
    proc, out = _start(tmp_path, fmu_dir, "killed")
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    time.sleep(0.5)
    run = read_run(out)
    assert not run.complete and "read linearly" in run.note
    assert len(run.topic("/cycle")[1]) >= 2 and len(run.topic("/engine")[1]) > 90
    fixed = tmp_path / "recovered.mcap"
    proc2 = subprocess.run([sys.executable, "-m", "twin", "replay", str(out), "--recover", str(fixed)],
                           cwd=tmp_path, capture_output=True, text=True, env=_env())
    assert proc2.returncode == 0, proc2.stderr
    with open(fixed, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary.statistics.message_count == len(run.messages)


def test_sigkill_of_the_run_alone_lets_the_writer_finish_the_file(tmp_path, fmu_dir):
    proc, out = _start(tmp_path, fmu_dir, "lost")
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not polled_run(out).complete:
        time.sleep(0.2)
    run = read_run(out)
    assert run.complete and run.metadata["outcome"]["status"] == "lost"
    assert len(run.topic("/cycle")[1]) >= 2


def test_ctrl_c_finishes_the_file(tmp_path, fmu_dir):
    proc, out = _start(tmp_path, fmu_dir, "interrupted")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted" in err
    run = read_run(out)
    assert run.complete and run.metadata["outcome"]["status"] == "interrupted"


def test_the_evaporating_liner_books_its_oil_per_cycle(tmp_path, fmu_dir):
    """RingPack's evaporation on (the host sets evaporation.model = 1): every cycle books evaporated oil,
    /ringpack/oil records it, and the feed splits into thrown off + evaporated + drained + retained
    (g/kWh) to rounding; the replay's oil balance closes with it."""
    from twin.replay import oil_balance_text

    extra = ('[fmu.RingPack.parameters]\n"evaporation.model" = 1\n\n[[channel]]\ntopic = "/ringpack/oil"\n'
             'fmu = "RingPack"\nvariables = ["V_consumed", "V_evaporated", "V_drained", "V_liner"]\n')
    path = write_scenario(tmp_path, fmu_dir, name="evaporating", cycles=2.2, step_deg=4.0, change_at=1.0,
                          extra=extra, replace={'"V_drained", "V_injected", "V_supplied", "budget_error"]':
                                                '"V_evaporated", "V_drained", "V_injected", "V_supplied", '
                                                '"budget_error"]'})
    system = resolve(load_scenario(path))
    assert system.evaporated
    cycles = CycleObserver()
    memory = MemoryObserver()
    Master(system, [cycles, McapRecorder(system.scenario.record.path, cycles), memory]).run()
    rows = cycles.rows
    assert len(rows) == 3 and all(r["V_evaporated"] > 0.0 for r in rows)
    for r in rows:
        split = r["consumption"] + r["evaporation"] + r["drain_rate"] + r["retained"]
        assert split == pytest.approx(r["feed_rate"], rel=1e-9, abs=1e-9 * max(abs(r["retained"]), 1e-3))
        # the same split in mm3: the ring pack's counters against the change of the oil it holds
        gone = r["V_consumed"] + r["V_evaporated"] + r["V_drained"] + r["V_retained"]
        assert abs(gone - r["V_injected"]) < 1e-9 * r["V_model_start"], r
    run = read_run(system.scenario.record.path)
    _, msgs = run.topic("/ringpack/oil")
    assert msgs[-1]["V_evaporated"] == pytest.approx(sum(r["V_evaporated"] for r in rows), rel=1e-12)
    text = oil_balance_text(rows)
    assert "evaporated" in text
    gap = float(text.split("unaccounted ")[1].split(" mm3")[0])
    assert abs(gap) < 1e-6   # mm3, of ~2e4 in the model
    # oil_balance.png stacks the evaporated oil (recorded on /ringpack/pack): the stack closes with it
    from twin.plotdata import gather
    from twin.replay import replay_file

    result = replay_file(system.scenario.record.path, plot=tmp_path / "plots")
    assert "oil_balance.png" in {p.name for p in result.plots}
    _, data, _ = gather(system.scenario.record.path)
    assert "V_evaporated" in data.balance_fields
    points = data.balance.array()
    col = {f: points[:, 1 + i] for i, f in enumerate(data.balance_fields)}
    held = col["V_liner"] + col["V_acc_total"] + col["V_under_rings"]
    gone = col["V_consumed"] + col["V_evaporated"] + col["V_drained"]
    inflow = col["V_injected"] + col["V_supplied"]
    assert col["V_evaporated"][-1] > col["V_evaporated"][0]
    np.testing.assert_allclose((held + gone - inflow) - (held + gone - inflow)[0], 0.0, atol=1e-9 * held[0])
