"""MCAP recorder, reader fallback, recovery, replay and plots on synthetic data (no FMU needed).

The recorder is driven exactly as the master drives it (wants/start/step/finish)
with made-up values, so the file format is tested on its own.
"""
from __future__ import annotations

import json

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from twinrecords import STEP_NS, record_synthetic as _record
from twinscenarios import assert_replay_equals_memory
from twin.errors import RecordingError
from twin.mcapio import read_run, recover
from twin.plots import make_plots
from twin.replay import export_csv, summary_text

def test_every_channel_has_its_jsonschema_and_messages_validate(tmp_path):
    system, path, _, _, _ = _record(tmp_path)
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        topics = {c.topic: c for c in summary.channels.values()}
        expected = {c.topic for c in system.channels} | {"/cycle", "/log"}
        assert set(topics) == expected
        validators = {}
        for sid, schema in summary.schemas.items():
            assert schema.encoding == "jsonschema"
            validators[sid] = jsonschema.Draft202012Validator(json.loads(schema.data))
        counts = {}
        for schema, channel, message in reader.iter_messages():
            assert channel.message_encoding == "json"
            validators[schema.id].validate(json.loads(message.data))
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        attachments = [a.name for a in reader.iter_attachments()]
    assert counts["/engine"] == 801 and counts["/liner/film"] == 161      # every 5th step
    assert counts["/cycle"] == 3                                         # 2 whole revolutions + the partial last
    assert set(meta) == {"scenario", "parameters", "fmus", "versions", "outcome"}
    assert meta["outcome"]["status"] == "completed" and "fmpy" in meta["versions"]
    assert attachments == ["scenario_default.toml"]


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
    assert rows[1]["h_min"] == pytest.approx(1e-6 * 2, rel=1e-3) and rows[1]["h_min_ring"] == 1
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
    with pytest.raises(RecordingError):
        read_run(junk)


def test_replay_summary_csv_and_plots(tmp_path):
    _, path, _, _, _ = _record(tmp_path)
    run = read_run(path)
    text = summary_text(run)
    assert "/ringpack/ring2" in text and "consumption [g/kWh]" in text
    files = export_csv(run, tmp_path / "csv")
    names = {f.name for f in files}
    assert {"engine.csv", "ringpack_ring1.csv", "liner_film.csv", "cycle.csv"} <= names
    header = (tmp_path / "csv" / "liner_film.csv").read_text().splitlines()[0]
    assert header == "time_s,y[1],y[2],y[3],h[1],h[2],h[3]"
    pngs = make_plots(run, tmp_path / "plots")
    assert {p.name for p in pngs} == {"films.png", "friction.png", "liner_film.png", "consumption.png"}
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
