"""MCAP recorder, reader fallback, recovery, replay and plots on synthetic data (no FMU needed).

The recorder is driven exactly as the master drives it (wants/start/step/finish)
with made-up values, so the file format is tested on its own.
"""
from __future__ import annotations

import json
import math

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from foxglove_rules import problems
from twinfakes import fake_descriptions
from twinrecords import OMEGA, STEP_NS, record_synthetic as _record, synthetic_values as _values
from twinscenarios import DEFAULT, assert_replay_equals_memory
from twin.cycles import CycleObserver
from twin.errors import RecordingError
from twin.mcapio import read_run, recover
from twin.observers import RunInfo
from twin.plotdata import gather
from twin.plots import PLOTS, make_plots
from twin.recorder import McapRecorder
from twin.replay import export_csv, summary_text
from twin.scenario import load_scenario, with_overrides
from twin.system import resolve

STEPS_FULL = 1600          # a run whose file (~0.4 MB) does not fit the "disk" of the full-disk tests


def _strict_json(data: bytes):
    """json.loads that refuses NaN/Infinity (what JavaScript's JSON.parse refuses)."""
    def refuse(token):
        raise ValueError(f"non-JSON number {token}")
    return json.loads(data, parse_constant=refuse)


def test_every_channel_has_its_jsonschema_and_messages_validate(tmp_path):
    system, path, _, _, _ = _record(tmp_path)
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        topics = {c.topic: c for c in summary.channels.values()}
        expected = {c.topic for c in system.channels} | {"/liner/grid", "/cycle", "/log"}
        assert set(topics) == expected
        validators = {}
        for sid, schema in summary.schemas.items():
            assert schema.encoding == "jsonschema"
            data = json.loads(schema.data)
            assert problems(data) == [], schema.name          # what Foxglove's/Lichtblick's parser accepts
            validators[sid] = jsonschema.Draft202012Validator(data)
        counts, sequences = {}, {}
        for schema, channel, message in reader.iter_messages():
            assert channel.message_encoding == "json"
            validators[schema.id].validate(_strict_json(message.data))
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            sequences.setdefault(channel.topic, []).append(message.sequence)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        attachments = [a.name for a in reader.iter_attachments()]
    assert counts["/engine"] == 801 and counts["/liner/film"] == 161      # every 5th step
    assert counts["/liner/grid"] == counts["/liner/film"]
    assert counts["/cycle"] == 3                                         # 2 whole revolutions + the partial last
    for topic, seq in sequences.items():                                 # each channel counts its messages
        assert seq == list(range(1, len(seq) + 1)), topic
    assert set(meta) == {"scenario", "parameters", "fmus", "versions", "recording", "outcome"}
    assert meta["outcome"]["status"] == "completed" and "fmpy" in meta["versions"]
    assert meta["recording"]["log_time"] == "simulation" and meta["recording"]["log_time_offset_ns"] == "0"
    assert meta["recording"]["wall_clock_start"].endswith("Z")
    assert attachments == ["scenario_default.toml"]


def test_schemas_give_each_unit_once_and_arrays_a_generic_description(tmp_path):
    system, path, _, _, _ = _record(tmp_path)
    run = read_run(path)
    schemas = {run.schema_name(c.topic): json.loads(run.schemas[c.schema_id].data) for c in run.channels.values()}
    ring = schemas["twin.ringpack.ring"]["properties"]
    assert ring["h_min"]["type"] == "number" and ring["h_min"]["description"].count("[m]") == 1
    film = schemas["twin.liner.film"]["properties"]
    assert film["h"]["description"] == "Liner oil film thickness at liner.y[j] (j = 1..3) [m]"
    assert "sample j" in film["y"]["description"] and "sample 3" not in film["y"]["description"]
    cycle = schemas["twin.cycle"]["properties"]
    assert cycle["consumption"]["description"].endswith("[g/kWh]") and cycle["complete"]["type"] == "boolean"
    for schema in schemas.values():                                     # no type arrays anywhere
        assert all(isinstance(p.get("type", "x"), str) for p in schema["properties"].values())


def test_foxglove_rules_reject_what_the_parser_rejects():
    """The checker is not vacuous: the old ["number", "null"] fields fail it, and so do its other cases."""
    ok = {"type": "object", "properties": {"a": {"type": "number"}, "b": {"type": "array", "items": {"type": "integer"}},
                                           "c": {"type": "string", "contentEncoding": "base64"},
                                           "d": {"oneOf": [{"const": 1}, {"const": 2}]}}}
    assert problems(ok) == []
    assert problems({"type": "object", "properties": {"x": {"type": ["number", "null"]}}}) == [
        "x: unsupported type ['number', 'null']"]
    assert problems({"type": "object", "properties": {"x": {"type": "array", "items": {"type": ["number", "null"]}}}})
    assert problems({"type": "object", "properties": {"x": {"type": "object"}}})         # no properties
    assert problems({"type": "object", "properties": {"x": {"type": "null"}}})
    assert problems({"type": "object", "properties": {"x": {"oneOf": [{"const": "a"}]}}})


def test_non_finite_values_are_left_out_and_named(tmp_path):
    """JSON has no NaN: a NaN field is absent from the message and named in `nonfinite`; decode restores it."""
    from twin.schemas import decode, encode

    data = encode({"a": 1.5, "b": math.nan, "c": [1.0, math.inf, -2.0], "d": -math.inf, "n": 3, "f": True})
    raw = _strict_json(data)
    assert raw == {"a": 1.5, "n": 3, "f": True, "nonfinite": ["b=nan", "c=[1.0,inf,-2.0]", "d=-inf"]}
    back = decode(data)
    assert math.isnan(back["b"]) and back["c"][1] == math.inf and back["d"] == -math.inf and back["n"] == 3
    assert encode({"a": 1.0}) == b'{"a":1.0}'                             # finite messages carry no extra field
    system, path, _, _, _ = _record(tmp_path, steps=20)
    with open(path, "rb") as fh:
        for _, channel, message in make_reader(fh).iter_messages(topics=["/ringpack/ring1"]):
            raw = _strict_json(message.data)
            if message.sequence % 7 == 1:                                 # steps 0, 7, 14: x_cav is NaN
                assert "x_cav" not in raw and raw["nonfinite"] == ["x_cav=nan"]
            else:
                assert "nonfinite" not in raw and raw["x_cav"] == 1e-3


def test_replayed_values_equal_the_observed_ones_nan_included(tmp_path):
    system, path, memory, _, _ = _record(tmp_path)
    run = read_run(path)
    assert run.complete
    assert_replay_equals_memory(system, run, memory)
    assert np.isnan(run.series("/ringpack/ring1", "x_cav")[1][0])


def test_cycle_rows_book_every_step_once(tmp_path):
    _, path, _, cycles, _ = _record(tmp_path)
    rows = cycles.rows
    assert [r["complete"] for r in rows] == [True, True, False]
    t_end = 800 * STEP_NS / 1e9
    assert sum(r["E_fric"] for r in rows) == pytest.approx(100.0 * t_end, rel=1e-12)
    assert sum(r["V_consumed"] for r in rows) == pytest.approx(1e-9 * t_end, rel=1e-12)
    # consumption = rho V / E: 900 kg/m3 * 1e-9 m3/s / (1 MW) in g/kWh
    assert rows[1]["consumption"] == pytest.approx(900 * 1e-9 * 1e3 / (1e6 / 3.6e6), rel=1e-9)
    assert rows[1]["film_min"] == pytest.approx(1e-6 * 2, rel=1e-3) and rows[1]["film_ring"] == 1
    assert rows[1]["asperity_share"] == pytest.approx(np.mean(np.abs(np.sin(np.linspace(0, 2 * np.pi, 2000)))) / 2,
                                                      rel=1e-2)


def test_truncated_file_reads_linearly_and_recovers(tmp_path):
    _, path, memory, _, _ = _record(tmp_path, steps=800, finish=True, background=False)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])          # cut inside a chunk, no summary, no footer
    with open(cut, "rb") as fh, pytest.raises(Exception):
        make_reader(fh).get_summary()
    run = read_run(cut)
    assert not run.complete and "read linearly" in run.note
    times, msgs = run.topic("/engine")
    assert 100 < len(msgs) < 801
    want = memory.series("Engine.crank_angle")[1][: len(msgs)]
    np.testing.assert_array_equal([m["crank_angle"] for m in msgs], want)
    fixed = tmp_path / "fixed.mcap"
    recover(cut, fixed)
    with open(fixed, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary.statistics.message_count == len(run.messages)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert meta["recovery"]["source_complete"] == "false" and meta["outcome"]["status"] == "killed"
    again = read_run(fixed)
    assert again.complete and len(again.messages) == len(run.messages)
    with pytest.raises(RecordingError, match="new file"):
        recover(cut, cut)


def test_unfinished_writer_leaves_finished_chunks(tmp_path):
    # in-process writer that never finishes: like a run killed with its writer
    _, path, _, _, _ = _record(tmp_path, steps=800, finish=False, background=False)
    run = read_run(path)
    assert not run.complete and run.messages
    assert "outcome" not in run.metadata


def test_writer_process_finishes_the_file_when_the_run_vanishes(tmp_path):
    _, path, _, _, recorder = _record(tmp_path, steps=400, finish=False, background=True)
    recorder._conn.close()                  # what the writer sees when the simulation is SIGKILLed
    recorder._proc.join(timeout=30)
    run = read_run(path)
    assert run.complete and run.metadata["outcome"]["status"] == "lost"
    assert len(run.topic("/engine")[1]) >= 401 - recorder.batch


def test_not_mcap_is_a_recording_error(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"hello world, not mcap at all")
    with pytest.raises(RecordingError, match="not an MCAP file"):
        read_run(junk)
    junk.write_bytes(b"hello wo")          # 8 bytes, not the magic
    with pytest.raises(RecordingError, match="not an MCAP file"):
        read_run(junk)


def test_a_file_a_writer_has_just_opened_says_so(tmp_path):
    """The writer puts the magic on disk at once and its header with the first chunk: a reader polling
    a starting run sees 8 bytes, and is told it is a run not yet written, not a damaged file."""
    from mcap.writer import MCAP0_MAGIC

    fresh = tmp_path / "fresh.mcap"
    fresh.write_bytes(MCAP0_MAGIC)
    with pytest.raises(RecordingError, match="only the MCAP magic"):
        read_run(fresh)


def test_replay_summary_csv_and_plots(tmp_path):
    _, path, _, _, _ = _record(tmp_path)
    index, data, rows = gather(path)
    text = summary_text(index, rows)
    assert "/ringpack/ring2" in text and "consumption [g/kWh]" in text
    files = export_csv(path, tmp_path / "csv")
    names = {f.name for f in files}
    assert {"engine.csv", "ringpack_ring1.csv", "liner_film.csv", "cycle.csv"} <= names
    header = (tmp_path / "csv" / "liner_film.csv").read_text().splitlines()[0]
    assert header == "time_s,y[1],y[2],y[3],h[1],h[2],h[3]"
    pngs = make_plots(data, rows, tmp_path / "plots")
    assert {p.name for p in pngs} == set(PLOTS)
    assert all(p.stat().st_size > 10_000 for p in pngs)


def test_ring_pack_crank_angle_follows_the_coupling_order(tmp_path):
    """Gauss-Seidel: the ring pack ran from theta(t_n+1) for one step; Jacobi: from theta(t_n)."""
    from twin.replay import ringpack_crank_angle

    _, path, _, _, _ = _record(tmp_path, steps=50)
    run = read_run(path)
    t_eng, msgs = run.topic("/engine")
    theta = np.array([m["crank_angle"] for m in msgs])
    omega = np.array([m["crank_speed"] for m in msgs])
    h = STEP_NS / 1e9
    gs = ringpack_crank_angle(run, t_eng)
    assert gs[0] == theta[0]
    np.testing.assert_allclose(gs[1:], theta[1:] + omega[1:] * h, rtol=0, atol=1e-12)
    run.metadata["scenario"]["algorithm"] = "jacobi"
    jac = ringpack_crank_angle(run, t_eng)
    np.testing.assert_allclose(jac[1:], theta[:-1] + omega[:-1] * h, rtol=0, atol=1e-12)


def test_fixed_liner_heights_are_read_once_and_put_back_on_replay(tmp_path):
    """A RingPack whose liner.y[j] are calculated parameters: recorded once (channel metadata), not per message."""
    system, path, memory, _, recorder = _record(tmp_path, steps=60, liner_fixed=True)
    film = next(c for c in system.channels if c.topic == "/liner/film")
    assert film.field("y").constant and not film.field("h").constant
    wanted = {str(ref) for ref, _ in recorder.wants(system)}
    assert "RingPack.liner.y[1]" not in wanted and "RingPack.liner.h[1]" in wanted      # never read per step
    run = read_run(path)
    channel = next(c for c in run.channels.values() if c.topic == "/liner/film")
    assert json.loads(channel.metadata["constants"]) == {"y": [0.5, 0.75, 1.0]}
    schema = json.loads(run.schemas[channel.schema_id].data)
    assert set(schema["properties"]) == {"h", "nonfinite"}
    with open(path, "rb") as fh:
        raw = [json.loads(m.data) for _, _, m in make_reader(fh).iter_messages(topics=["/liner/film"])]
    assert all(set(m) == {"h"} for m in raw)
    _, msgs = run.topic("/liner/film")
    assert all(m["y"] == [0.5, 0.75, 1.0] for m in msgs) and run.fields("/liner/film") == ["y", "h"]
    grid = [json.loads(m.data) for m in run.messages if run.channels[m.channel_id].topic == "/liner/grid"]
    assert len(grid) == len(msgs) and grid[0]["cell_size"]["y"] == pytest.approx(0.25, rel=1e-12)


def test_integer_and_boolean_outputs_are_json_integers_and_booleans(tmp_path):
    system, path, memory, cycles, _ = _record(tmp_path, steps=60, newer=True)
    assert system.film == "h_gap"                                # the per-cycle film is h_gap when there
    assert cycles.rows[0]["film_min"] == pytest.approx(min(1e-6 * (2 + math.sin(OMEGA * n * STEP_NS / 1e9) + 1)
                                                           for n in range(1, 61)), rel=1e-12)
    run = read_run(path)
    channel = next(c for c in run.channels.values() if c.topic == "/ringpack/ring1")
    props = json.loads(run.schemas[channel.schema_id].data)["properties"]
    assert (props["starved"]["type"], props["iterations"]["type"], props["regime"]["type"]) == (
        "boolean", "integer", "integer")
    assert props["h_gap"]["type"] == "number"
    with open(path, "rb") as fh:
        raw = [json.loads(m.data) for _, _, m in make_reader(fh).iter_messages(topics=["/ringpack/ring1"])]
    assert [m["starved"] for m in raw[:4]] == [True, False, False, True]
    assert [m["iterations"] for m in raw[:6]] == [0, 1, 2, 3, 4, 0] and isinstance(raw[1]["iterations"], int)
    assert_replay_equals_memory(system, run, memory)


def test_wall_log_time_starts_at_the_wall_clock_and_replays_from_zero(tmp_path):
    import time

    before = time.time_ns()
    system, path, memory, _, _ = _record(tmp_path, steps=40, log_time="wall")
    run = read_run(path)
    start = int(run.metadata["recording"]["wall_clock_start_ns"])
    assert before <= start <= time.time_ns() and run.offset_ns == start
    assert min(m.log_time for m in run.messages) == start       # the first step is at the wall-clock start
    times, _ = run.topic("/engine")
    assert times[0] == 0 and times[-1] == 40 * STEP_NS          # replay counts from the run start again
    assert_replay_equals_memory(system, run, memory)
    with open(path, "rb") as fh:
        logs = [json.loads(m.data) for _, _, m in make_reader(fh).iter_messages(topics=["/log"])]
    assert logs[-1]["timestamp"]["sec"] == (start + 40 * STEP_NS) // 10**9


def _fill_up(monkeypatch, limit: int, after: int):
    """os.write fails with ENOSPC once the file would pass ``limit`` bytes (a disk that is full); once cut
    back, the file may grow by ``after`` bytes more (what the failed write left free)."""
    import errno
    import os

    import twin.mcapsink as sink

    real, real_truncate = os.write, os.ftruncate
    disk = {"n": 0, "limit": limit}

    def write(fd, data):
        room = disk["limit"] - disk["n"]
        if room <= 0:
            raise OSError(errno.ENOSPC, "No space left on device")
        n = real(fd, bytes(data[:room]))
        disk["n"] += n
        return n

    def truncate(fd, size):
        disk["n"] = size
        if disk["limit"] == limit:            # the first cut after the failure: this much is free now
            disk["limit"] = size + after
        real_truncate(fd, size)

    monkeypatch.setattr(sink.os, "write", write)
    monkeypatch.setattr(sink.os, "ftruncate", truncate)


@pytest.mark.parametrize("after, ending", [(1000, "closed with its outcome and a footer"),
                                           (100, "closed with a footer only"),     # the outcome takes ~230 bytes
                                           (20, "left without a footer")])         # data end + footer: 50
def test_a_full_disk_ends_the_file_at_its_last_whole_chunk(tmp_path, monkeypatch, after, ending):
    """In-process writer on a 'disk' that fills up: one RecordingError, the file valid up to the last chunk."""
    room = 100_000                              # the whole file would be ~0.4 MB
    _fill_up(monkeypatch, room, after)
    with pytest.raises(RecordingError) as info:
        _record(tmp_path, steps=STEPS_FULL, background=False)
    message = str(info.value)
    assert "synthetic.mcap: the disk is full (No space left on device)" in message
    assert "its last whole chunk" in message and ending in message and "\n" not in message
    monkeypatch.undo()
    path = tmp_path / "synthetic.mcap"
    assert path.stat().st_size <= room + after           # what was whole, plus what fitted after
    run = read_run(path)
    assert run.complete == ("footer" in ending and "without" not in ending)   # with a footer: valid MCAP
    if "outcome" in ending:
        assert run.metadata["outcome"]["status"] == "failed" and "No space" in run.metadata["outcome"]["message"]
    else:
        assert "outcome" not in run.metadata
    held = float(message.split("up to t = ")[1].split(" s")[0])
    times, msgs = run.topic("/engine")
    assert held - 1e-9 <= times[-1] * 1e-9 <= held + 0.05 and len(msgs) > 50   # held, and at most one chunk more
    system = resolve(load_scenario(DEFAULT), fake_descriptions(tmp_path))
    want = [_values(system, n)["Engine.crank_angle"] for n in range(len(msgs))]
    np.testing.assert_array_equal([m["crank_angle"] for m in msgs], want)   # what is there is right
    if not run.complete:
        fixed = tmp_path / "fixed.mcap"
        recover(path, fixed)                                                 # --recover makes it whole
        assert read_run(fixed).complete


def test_a_disk_with_no_room_at_all_is_one_line_at_the_start(tmp_path):
    """/dev/full: every write fails with ENOSPC; the recorder refuses to start, in one line, nothing left over."""
    import os

    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full on this system")
    link = tmp_path / "full.mcap"
    link.symlink_to("/dev/full")
    scenario = with_overrides(load_scenario(DEFAULT), record_path=link)
    system = resolve(scenario, fake_descriptions(tmp_path))
    cycles = CycleObserver()
    recorder = McapRecorder(link, cycles, check_space=False)
    for obs in (cycles, recorder):
        obs.wants(system)
    info = RunInfo(system=system, start_ns=0, step_ns=STEP_NS, parameters={"Lubricator.oil_density": 900.0},
                   guids={}, algorithm="gauss-seidel", order=("Engine", "Lubricator", "RingPack"))
    cycles.start(info)
    with pytest.raises(RecordingError, match=r"full.mcap: the disk is full \(No space left on device\)"):
        recorder.start(info)
    assert not recorder.started


def test_a_recording_that_cannot_fit_is_refused_before_the_file_exists(tmp_path, monkeypatch):
    import shutil
    from collections import namedtuple

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda _: usage(10 * 2**20, 10 * 2**20 - 2**20, 2**20))
    with pytest.raises(RecordingError) as info:
        _record(tmp_path, steps=10, expected_steps=10**7)
    message = str(info.value)
    assert "synthetic.mcap: the recording needs about" in message and "only 1.0 MiB are free" in message
    assert "--no-record" in message and not (tmp_path / "synthetic.mcap").exists()
    _record(tmp_path, steps=10, expected_steps=10)          # a short one fits


def _contact(system, n: int, step_ns: int) -> dict:
    """Like _values, but ring 1's minimum film goes to 0 and below (heavy contact, as issue 8's FMU reports)."""
    v = _values(system, n, step_ns)
    theta = v["Engine.crank_angle"]
    v["RingPack.ring[1].h_min"] = 2e-6 * math.cos(theta) if n % 9 else 0.0
    return v


def test_plots_scale_to_long_runs_and_never_take_the_log_of_nothing(tmp_path):
    """14 cycles, a film <= 0: the four plots are written without a warning; cycles get a colour bar."""
    import warnings

    from twin.plots import LEGEND_CYCLES, STROKE_BARS_CYCLES, oil_leaving

    steps = 14 * 32                                       # 20 ms steps: 31.4 per revolution
    system, path, _, _, _ = _record(tmp_path, steps=steps, step_ns=20_000_000, values=_contact, chunk_kib=64,
                                    gap=False)           # no h_gap: films.png shows h_min, 0 and below included
    assert system.film == "h_min" and "h_gap" not in read_run(path).fields("/ringpack/ring1")
    run = read_run(path)
    _, data, rows = gather(path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                    # log of 0 or less, a legend over the panels: no
        pngs = make_plots(data, rows, tmp_path / "plots")
    assert {p.name for p in pngs} == set(PLOTS)
    numbers, consumed, drained, per_cycle = oil_leaving(data)
    assert per_cycle and 14 > STROKE_BARS_CYCLES and len(numbers) == 15
    _, v_cons = run.series("/ringpack/pack", "V_consumed")
    _, v_drain = run.series("/ringpack/pack", "V_drained")
    assert consumed.sum() == pytest.approx((v_cons[-1] - v_cons[0]) * 1e9, rel=1e-9)   # the bars add up
    assert drained.sum() == pytest.approx((v_drain[-1] - v_drain[0]) * 1e9, rel=1e-9)
    (tmp_path / "short").mkdir()
    numbers, consumed, _, per_cycle = oil_leaving(gather(_record(tmp_path / "short", steps=400)[1])[1])
    assert not per_cycle and list(numbers) == [0, 1, 2]              # 1.27 revolutions: strokes 0d, 0u, 1d
    assert 14 > LEGEND_CYCLES


def test_many_cycles_get_a_colour_bar_few_a_legend():
    from twin.plots import LEGEND_CYCLES, _cycle_colours, _pyplot

    plt = _pyplot()
    for cycles, bars in ((list(range(LEGEND_CYCLES)), 0), (list(range(129)), 1)):
        fig, ax = plt.subplots()
        colour = _cycle_colours(plt, fig, ax, cycles)
        assert len(fig.axes) == 1 + bars
        assert colour(cycles[0]) != colour(cycles[-1])
        plt.close(fig)


def test_the_table_names_partial_cycles_and_shows_the_oil_still_in_the_model():
    """Whole cycles are rows; a partial last cycle is a line under the table; the oil held is in columns, and
    the oil the cycle left in the model (retained) beside thrown off, evaporated and drained."""
    from twin.table import CYCLE_COLUMNS, cycle_table

    row = {"cycle": 0, "complete": True, "t_start": 0.0, "t_end": 0.5, "E_fric": 700.0, "V_liner": 1.8e-5,
           "V_banks": 4.3e-9, "V_films": 5.5e-8, "V_consumed": 4.1e-9, "V_evaporated": 6.7e-9,
           "V_drained": 1.75e-7, "V_retained": -2.25e-9, "retained": -0.0123}
    text = cycle_table([row, dict(row, cycle=1), dict(row, cycle=2, complete=False, t_end=0.0015, E_fric=0.9)])
    lines = text.splitlines()
    assert "on liner [mm3]" in lines[0] and "in banks [mm3]" in lines[0] and "in films [mm3]" in lines[0]
    assert len([line for line in lines[2:] if line.lstrip()[:1].isdigit()]) == 2          # two rows
    assert "partial cycles, not in the table" in text and "cycle 2 (0.0015 s, 0.9 J)" in text
    assert "18000.0" in lines[2] and "4.30" in lines[2] and "55.00" in lines[2]             # mm3
    assert "what 'consumption'" in text
    headers = [c[0] for c in CYCLE_COLUMNS]
    cells = dict(zip(headers, lines[2].split()))
    shown = [cells[f"{name} [mm3]"] for name in ("consumed", "evaporated", "drained", "retained")]
    assert shown == ["4.100", "6.700", "175.000", "-2.250"]                                  # mm3, signed
    assert cells["retained [g/kWh]"] == "-0.0123"
    assert headers.index("retained [mm3]") == headers.index("drained [mm3]") + 1
    assert "retained = the change over the cycle" in " ".join(text.split())
    only = cycle_table([dict(row, complete=False)])                                         # nothing whole
    assert "0 (partial)" in only


def test_the_summary_table_shows_no_film_below_the_physical_range():
    from twin.table import cycle_table

    row = {"cycle": 3, "complete": True, "film_min": 1e-10, "film_ring": 1}
    assert "<0.01" in cycle_table([row]) and "1e-04" not in cycle_table([row])
    assert "  2.5  " in cycle_table([dict(row, film_min=2.5e-6)])


def test_the_foxglove_layout_shipped_is_the_one_the_twin_writes(tmp_path):
    """twin/foxglove_layout.json = the layout of the default scenario; --foxglove-layout writes the recording's."""
    from twin.foxglove import layout
    from twin.replay import write_layout

    shipped = json.loads((DEFAULT.parents[1] / "twin" / "foxglove_layout.json").read_text())
    assert shipped == json.loads(json.dumps(layout([1, 2, 3, 4], ("h_gap", "h_min"), "/liner/grid")))
    _, path, _, _, _ = _record(tmp_path, steps=50)
    written = write_layout(read_run(path))
    assert written == tmp_path / "synthetic.foxglove-layout.json"
    mine = json.loads(written.read_text())
    films = [p["value"] for p in mine["configById"]["Plot!films"]["paths"]]
    assert films == ["/ringpack/ring1.h_gap", "/ringpack/ring2.h_gap"]          # what this recording has
    assert mine["configById"]["3D!liner"]["topics"]["/liner/grid"]["colorField"] == "h"
    run = read_run(path)
    for panel in mine["configById"].values():                 # every plotted path is a field of a recorded topic
        for p in panel.get("paths", []):
            topic, _, field = p["value"].rpartition(".")
            assert field in run.fields(topic), p["value"]


def test_grid_messages_place_the_liner_film_top_down(tmp_path):
    """foxglove.Grid: one column, one cell per sample, deepest first; data = FLOAT32 film, little-endian."""
    import base64
    import struct

    _, path, memory, _, _ = _record(tmp_path, steps=10)
    run = read_run(path)
    _, grids = run.topic("/liner/grid")
    _, films = run.topic("/liner/film")
    first = grids[0]
    assert first["column_count"] == 1 and first["cell_stride"] == 4 and first["row_stride"] == 4
    assert first["fields"] == [{"name": "h", "offset": 0, "type": 7}]
    assert first["cell_size"]["y"] == pytest.approx(0.25, rel=1e-12)
    assert first["pose"]["position"]["y"] == pytest.approx(-(1.0 + 0.125), rel=1e-12)   # below the deepest cell
    cells = struct.unpack("<3f", base64.b64decode(first["data"]))
    np.testing.assert_allclose(cells, films[0]["h"][::-1], rtol=1e-7)                  # float32 of the film
    assert [g["timestamp"] for g in grids[:2]] == [{"sec": 0, "nsec": 0}, {"sec": 0, "nsec": 5 * STEP_NS}]



def test_rows_split_into_messages_as_their_layout_says(tmp_path):
    """McapSink alone: each message holds row[start] per scalar field and row[start:start+length] per array,
    keys in the channel's field order (so the JSON text is fixed), for a channel of consecutive scalars
    and for the others (an array between scalars, scalars in another order than the row's, one integer
    field); log time = publish time, each channel counts its own sequence from 1; a NaN goes to
    ``nonfinite`` as anywhere else."""
    from twin.mcapsink import ChannelSetup, McapSink, RowLayout, SinkSetup
    from twin.schemas import decode

    names = (("a", "b", "c"), ("s", "arr", "t"), ("late", "early"), ("only",))
    layout = RowLayout(((0, ((0, -1), (1, -1), (2, -1))), (1, ((3, -1), (4, 3), (7, -1))),
                        (2, ((9, -1), (8, -1))), (3, ((10, -1),))))
    channels = tuple(ChannelSetup(f"/c{i}", {"title": f"c{i}", "type": "object"}, {}, fields)
                     for i, fields in enumerate(names))
    setup = SinkSetup(path=str(tmp_path / "rows.mcap"), chunk_bytes=1 << 20, compression="zstd",
                      flush_each_cycle=False, channels=channels, rows=(layout,), metadata=(), attachments=())
    rows = [tuple(float(100 * n + k) for k in range(10)) + (n,) for n in range(4)]
    rows[2] = (rows[2][0], math.nan) + rows[2][2:]
    sink = McapSink(setup)
    sink.steps([(n, n * 1000, [(0, row)]) for n, row in enumerate(rows)])
    sink.finish({"status": "completed"})

    with open(setup.path, "rb") as fh:
        got = [(c.topic, m.log_time, m.publish_time, m.sequence, m.data)
               for _, c, m in make_reader(fh).iter_messages()]
    assert sorted((t, lt) for t, lt, _, _, _ in got) == sorted((f"/c{i}", n * 1000) for i in range(4) for n in range(4))
    for topic, log_time, publish_time, sequence, data in got:
        n = log_time // 1000
        row = rows[n]
        assert publish_time == log_time and sequence == n + 1
        want = {"/c0": {"a": row[0], "b": row[1], "c": row[2]},
                "/c1": {"s": row[3], "arr": list(row[4:7]), "t": row[7]},
                "/c2": {"late": row[9], "early": row[8]},
                "/c3": {"only": n}}[topic]
        if topic == "/c0" and n == 2:
            assert data == b'{"a":200.0,"c":202.0,"nonfinite":["b=nan"]}'
            continue
        assert data == json.dumps(want, separators=(",", ":")).encode()      # these keys, this order, these values
        assert decode(data) == want
