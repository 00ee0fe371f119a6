"""Bad input and faults, as a user meets them on the command line: one line, exit 1, nothing half-written.

Each row of the tables below is one mistake (or fault) and the words the one
line on stderr must contain: the file, the key or option, the value. After a
row, the output the command would have written does not exist (or is
unchanged), so nothing half-written is left looking valid.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from twinscenarios import REPO, write_scenario
from twin.cli import main

PACK = REPO / "models" / "4t50mex_pack4.toml"


def _one_line(capsys, argv: list[str]) -> str:
    """Run ``twin ARGV`` in this process; it must exit 1 with exactly one line on stderr."""
    status = main(argv)
    err = capsys.readouterr().err.strip()
    assert status == 1, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


def _files(tmp_path: Path) -> dict[str, Path]:
    """Bad files of every kind a user may hand over."""
    out = {"missing": tmp_path / "absent.toml", "directory": tmp_path / "a_folder", "empty": tmp_path / "empty.toml",
           "binary": tmp_path / "binary.toml", "negative": tmp_path / "negative.toml", "nan": tmp_path / "nan.toml"}
    out["directory"].mkdir()
    out["empty"].write_text("")
    out["binary"].write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00binary")
    text = PACK.read_text()
    out["negative"].write_text(text.replace("bore_mm = 500.0", "bore_mm = -500.0"))
    out["nan"].write_text(text.replace("bore_mm = 500.0", "bore_mm = nan"))
    return out


# ---- twin run: the run length ------------------------------------------------------------------------------
@pytest.mark.parametrize("cycles", ["0", "-3", "nan", "inf", "1e12"])
def test_run_length_on_the_command_line(tmp_path, capsys, fmu_dir, cycles):
    out = tmp_path / "x.mcap"
    err = _one_line(capsys, ["run", "--fmu-dir", str(fmu_dir), "--cycles", cycles, "--out", str(out), "--no-progress"])
    assert "--cycles" in err and "> 0 and <= 1e+06" in err and f"got {float(cycles)!r}" in err
    assert not out.exists()


@pytest.mark.parametrize("cycles, replace, key, words", [
    (1e12, {}, "run.cycles", "<= 1e+06, got 1e+12"),
    (0.0, {}, "run.cycles", "must be > 0 and <= 1e+06, got 0"),
    (1.0, {"initial_load = 0.75 ": "initial_load = -0.5 "}, "fmu.Engine.parameters.initial_load",
     "Engine.initial_load = -0.5 is outside [0, 1.1]"),
    (1.0, {"initial_load = 0.75 ": "initial_load = nan "}, "fmu.Engine.parameters.initial_load",
     "must be finite, got nan"),
])
def test_run_scenario_values(tmp_path, capsys, fmu_dir, cycles, replace, key, words):
    path = write_scenario(tmp_path, fmu_dir, name="bad", cycles=cycles, replace=replace)
    err = _one_line(capsys, ["run", str(path), "--no-progress"])
    assert "scenario_bad.toml" in err and f"'{key}'" in err and words in err
    assert not (tmp_path / "bad.mcap").exists()


@pytest.mark.parametrize("value, words", [("-0.5", "Engine.initial_load = -0.5 is outside [0, 1.1]"),
                                          ("nan", "must be finite, got nan"),
                                          ('"high"', "Engine.initial_load is Real, got 'high'")])
def test_run_set_values(tmp_path, capsys, fmu_dir, value, words):
    out = tmp_path / "x.mcap"
    err = _one_line(capsys, ["run", "--fmu-dir", str(fmu_dir), "--set", f"Engine.initial_load={value}",
                             "--out", str(out), "--no-progress"])
    assert err.startswith("twin run: --set Engine.initial_load: ") and words in err
    assert not out.exists()


def test_run_set_unknown_parameter(tmp_path, capsys, fmu_dir):
    err = _one_line(capsys, ["run", "--fmu-dir", str(fmu_dir), "--set", "Engine.initial_loadd=0.5",
                             "--out", str(tmp_path / "x.mcap"), "--no-progress"])
    assert "--set Engine.initial_loadd" in err and "no variable 'initial_loadd'" in err and "initial_load" in err


# ---- twin run: model files, checked before anything starts -------------------------------------------------------
@pytest.mark.parametrize("kind, words", [
    ("missing", "absent.toml: no such file"),
    ("directory", "a_folder: is a directory, not a model file"),
    ("empty", "empty.toml: the file is empty"),
    ("binary", "binary.toml: not a text (UTF-8) file: byte 0x89 at offset 0"),
    ("negative", "geometry.bore_mm = -500 is outside the allowed range"),      # the FMU's own check, at
    ("nan", "geometry.bore_mm = nan is outside the allowed range"),            # initialisation: no step
])
def test_run_model_file(tmp_path, capsys, fmu_dir, kind, words):
    bad = _files(tmp_path)[kind]
    path = write_scenario(tmp_path, fmu_dir, name="model", replace={
        "[fmu.RingPack]\n": f'[fmu.RingPack]\nparameters = {{ model_file = {{ path = "{bad.as_posix()}" }} }}\n'})
    err = _one_line(capsys, ["run", str(path), "--no-progress"])
    assert words in err
    if kind in ("negative", "nan"):
        assert "RingPack: fmi2ExitInitializationMode" in err
    else:
        assert "scenario_model.toml" in err and "'fmu.RingPack.parameters.model_file'" in err
    assert not (tmp_path / "model.mcap").exists()               # nothing was recorded


def test_run_model_file_from_the_command_line(tmp_path, capsys, fmu_dir):
    bad = _files(tmp_path)["directory"]
    err = _one_line(capsys, ["run", "--fmu-dir", str(fmu_dir), "--set", f'RingPack.model_file="{bad}"',
                             "--out", str(tmp_path / "x.mcap"), "--no-progress"])
    assert err.startswith("twin run: --set RingPack.model_file: ") and "is a directory" in err


# ---- twin run: the scenario file and the output -----------------------------------------------------------------
@pytest.mark.parametrize("kind, words", [
    ("binary", "binary.toml: scenario file is not UTF-8 text (invalid start byte at byte 0)"),
    ("directory", "a_folder: is a directory, not a scenario file"),
    ("missing", "absent.toml: cannot read scenario file (No such file or directory)"),
])
def test_run_scenario_file(tmp_path, capsys, kind, words):
    err = _one_line(capsys, ["run", str(_files(tmp_path)[kind]), "--no-progress"])
    assert words in err


def test_run_refuses_to_overwrite_a_recording(tmp_path, capsys, fmu_dir):
    out = tmp_path / "earlier.mcap"
    out.write_bytes(b"an earlier run")
    err = _one_line(capsys, ["run", "--fmu-dir", str(fmu_dir), "--out", str(out), "--no-progress"])
    assert "earlier.mcap: exists" in err and "--force" in err
    assert out.read_bytes() == b"an earlier run"


def test_force_replaces_only_an_mcap_recording(tmp_path, capsys, fmu_dir):
    """--force over a file that is not a recording (a copy of README.md): refused, the file unchanged."""
    out = tmp_path / "notes.mcap"
    out.write_bytes((REPO / "README.md").read_bytes())
    err = _one_line(capsys, ["run", "--fmu-dir", str(fmu_dir), "--out", str(out), "--force", "--no-progress"])
    assert "notes.mcap: exists and is not an MCAP recording" in err and "--force replaces only a recording" in err
    assert out.read_bytes() == (REPO / "README.md").read_bytes()


@pytest.mark.parametrize("step_deg, extra, words", [
    (1e-6, [], "e+09 steps of 1e-09 s"),                      # 8 cycles at a micro-degree (1 ns steps)
    (1.0, ["--max-steps", "100"], "more than the limit of 100"),
])
def test_a_run_of_too_many_steps_is_refused_unless_asked(tmp_path, capsys, fmu_dir, step_deg, extra, words):
    path = write_scenario(tmp_path, fmu_dir, name="tiny", cycles=8.0, step_deg=step_deg)
    err = _one_line(capsys, ["run", str(path), "--no-record", "--no-progress"] + extra)
    assert "scenario_tiny.toml: key 'run.step_deg'" in err and words in err and "--max-steps" in err


@pytest.mark.parametrize("where, words", [("folder", "is a directory"), ("under_a_file", "is not a folder")])
def test_run_output_that_cannot_be_a_file(tmp_path, capsys, fmu_dir, where, words):
    (tmp_path / "a_file").write_text("x")
    out = {"folder": tmp_path, "under_a_file": tmp_path / "a_file" / "sub" / "x.mcap"}[where]
    err = _one_line(capsys, ["run", "--fmu-dir", str(fmu_dir), "--out", str(out), "--no-progress"])
    assert str(out) in err and words in err


def test_run_into_a_missing_subfolder_creates_it(tmp_path, fmu_dir):
    out = tmp_path / "new" / "sub" / "x.mcap"
    assert main(["run", "--fmu-dir", str(fmu_dir), "--cycles", "0.2", "--out", str(out), "--no-progress"]) == 0
    assert out.is_file()


def test_a_failed_run_without_recording_still_prints_its_cycles(tmp_path, capsys, fmu_dir):
    """--no-record: the per-cycle table of what ran before the FMU error, then the error in one line."""
    path = write_scenario(tmp_path, fmu_dir, name="fail", cycles=1.0, step_deg=6.0,
                          replace={'from = "Engine.p_scav"': 'from = "Engine.piston_velocity"'})
    assert main(["run", str(path), "--no-record", "--no-progress"]) == 1
    captured = capsys.readouterr()
    assert "consumption [g/kWh]" in captured.out and "film [um]" in captured.out
    assert len(captured.err.strip().splitlines()) == 1 and "p_scav" in captured.err
    assert "recording finished" not in captured.err and not (tmp_path / "fail.mcap").exists()


# ---- twin build: the model file is the user's, not pythonfmu's build copy ----------------------------------------
@pytest.mark.parametrize("kind, words", [("missing", "absent.toml not found"),
                                         ("directory", "a_folder is a directory, not a model file"),
                                         ("binary", "binary.toml: model file cannot be read"),
                                         ("empty", "empty.toml: missing required key"),
                                         ("negative", "negative.toml: geometry.bore_mm = -500 is outside")])
def test_build_model_file(tmp_path, capsys, kind, words):
    bad = _files(tmp_path)[kind]
    out = tmp_path / "fmus"
    status = main(["build", "--model", str(bad), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert status == 1 and len(err.splitlines()) == 1 and words in err, err
    assert "pythonfmu" not in err and not list(out.glob("*.fmu"))        # no FMU built from a bad file


def test_build_other_model_file_builds_nothing(tmp_path, capsys):
    bad = _files(tmp_path)["binary"]
    status = main(["build", "--engine-model", str(bad), "--out", str(tmp_path / "fmus")])
    err = capsys.readouterr().err.strip()
    assert status == 1 and len(err.splitlines()) == 1 and "binary.toml" in err and "UTF-8" in err
    assert not (tmp_path / "fmus").exists()               # checked before RingPack.fmu would have been built


# ---- twin replay: files that cannot be read or written -----------------------------------------------------------
@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A small synthetic recording (no FMU needed)."""
    from twinrecords import record_synthetic as _record

    tmp = tmp_path_factory.mktemp("replay")
    _, path, _, _, _ = _record(tmp, steps=400)
    return path


@pytest.mark.parametrize("option", ["--plot", "--csv", "--recover"])
def test_replay_output_that_cannot_be_written(tmp_path, capsys, recording, option):
    (tmp_path / "a_file").write_text("x")
    target = tmp_path / "a_file" / "sub"
    err = _one_line(capsys, ["replay", str(recording), option, str(target)])
    assert str(target) in err and "Not a directory" in err
    err = _one_line(capsys, ["replay", str(recording), option, "/proc/twin-test/out"])
    assert "/proc/twin-test" in err


@pytest.mark.parametrize("kind, words", [("directory", "is a directory, not an MCAP file"),
                                         ("binary", "not an MCAP file"), ("missing", "no such file")])
def test_replay_input_that_is_not_a_recording(tmp_path, capsys, kind, words):
    bad = _files(tmp_path)[kind]
    err = _one_line(capsys, ["replay", str(bad)])
    assert str(bad) in err and words in err


def test_outputs_are_whole_or_absent(tmp_path):
    """A CSV, PNG or recovered file whose writing fails leaves nothing under its name."""
    from twin.files import atomic_output

    target = tmp_path / "table.csv"
    with pytest.raises(OSError, match="No space left"):
        with atomic_output(target) as part:
            part.write_text("half a table")
            raise OSError(28, "No space left on device", str(part))
    assert not target.exists() and not list(tmp_path.iterdir())
    with atomic_output(target) as part:
        part.write_text("a whole table")
    assert target.read_text() == "a whole table" and [p.name for p in tmp_path.iterdir()] == ["table.csv"]


# ---- twin sweep ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("param, words", [
    ("RingPack.quill.positon=0.1,0.3", "--param RingPack.quill.positon: RingPack.fmu has no variable 'quill.positon'"),
    ("RingPack.quill.position=0.1,7", "--param RingPack.quill.position: RingPack.quill.position = 7.0 is outside"),
    ("Pump.x=1,2", "parameter override for unknown FMU instance 'Pump'"),
    ("RingPack.nx=50.5,60", "--param RingPack.nx: RingPack.nx is Integer"),
])
def test_sweep_parameters_are_checked_before_any_run(tmp_path, capsys, fmu_dir, param, words):
    out = tmp_path / "sweep"
    started = time.monotonic()
    err = _one_line(capsys, ["sweep", "--fmu-dir", str(fmu_dir), "--param", param, "--out", str(out), "--no-progress"])
    assert words in err and not out.exists()
    assert time.monotonic() - started < 60       # no Dask cluster, no runs (a generous bound, not a timing test)


def test_sweep_output_that_cannot_be_written(tmp_path, capsys, fmu_dir):
    (tmp_path / "a_file").write_text("x")
    out = tmp_path / "a_file" / "sweep"
    err = _one_line(capsys, ["sweep", "--fmu-dir", str(fmu_dir), "--param", "RingPack.quill.position=0.1,0.3",
                             "--out", str(out), "--no-progress"])
    assert str(out) in err


def test_sweep_where_every_point_fails_writes_no_maps(tmp_path, capsys, fmu_dir, monkeypatch):
    """Every point failed (here: the runs are stood in for, the Dask path is test_twin_sweep's): no maps."""
    import twin.sweep as sweep

    def all_fail(scenario, params, **_):
        return [dict(p, status="failed", message="RingPack: fmi2DoStep returned discard: p_scav < 0")
                for p in sweep.grid(params)]

    monkeypatch.setattr(sweep, "run_sweep", all_fail)
    out = tmp_path / "sweep"
    status = main(["sweep", "--fmu-dir", str(fmu_dir), "--param", "RingPack.quill.position=0.1,0.3",
                   "--out", str(out), "--no-progress"])
    captured = capsys.readouterr()
    assert status == 1 and "all 2 runs failed; no maps written" in captured.err
    assert [p.name for p in out.iterdir()] == ["sweep.csv"]
    assert "p_scav" in (out / "sweep.csv").read_text()            # the table keeps the reasons


# ---- twin check ----------------------------------------------------------------------------------------------------
def test_check_labels_findings_by_checker_not_by_fmu():
    """The project's own rules are labelled [project] for every FMU (they were [ringpack], also for Lubricator)."""
    from twin.check import check_model_description

    xml = (b'<fmiModelDescription fmiVersion="2.0" modelName="Lubricator" guid="{x}"><CoSimulation '
           b'modelIdentifier="Lubricator"/><ModelVariables><ScalarVariable name="q" valueReference="0" '
           b'causality="output"><Real/></ScalarVariable></ModelVariables><ModelStructure/></fmiModelDescription>')
    findings = check_model_description(xml, "Lubricator.fmu")
    assert findings and all(f.checker == "project" for f in findings)
    assert str(findings[0]).startswith("Lubricator.fmu: [project] error: ")


# ---- a full disk ----------------------------------------------------------------------------------------------------
def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), str(REPO / "fmu_src"), env.get("PYTHONPATH", "")])
    return env


def _assert_ended_cleanly(proc: subprocess.CompletedProcess, out: Path, words: str) -> None:
    """Exit 1, one line naming the file and the fault, the file readable up to its last whole chunk."""
    from twin.mcapio import read_run

    lines = [line for line in proc.stderr.strip().splitlines() if line.startswith("twin run:")]
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr and len(lines) == 1, proc.stderr[-2000:]
    assert str(out) in lines[0] and words in lines[0] and "its last whole chunk" in lines[0]
    run = read_run(out)
    held = float(lines[0].split("up to t = ")[1].split(" s")[0])
    times, msgs = run.topic("/engine")
    assert held > 0 and times[-1] * 1e-9 >= held - 5e-5, (lines[0], times[-1:])   # t has 4 decimals
    assert len(run.topic("/cycle")[1]) >= 1, lines[0]


def test_a_disk_that_fills_up_during_a_run_ends_it_cleanly(tmp_path, fmu_dir):
    """A real ENOSPC: a 2 MiB tmpfs (needs root, as CI runs) that another file fills while the twin records."""
    mount = tmp_path / "small"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mount)], capture_output=True,
                          text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here (not root, or no CAP_SYS_ADMIN): {done.stderr.strip()}")
    try:
        # 10 cycles: the size estimate (~1.3 MiB) fits the 2 MiB, so the run starts
        path = write_scenario(tmp_path, fmu_dir, name="full", cycles=10.0, step_deg=4.0, change_at=5.0)
        out = mount / "full.mcap"
        proc = subprocess.Popen([sys.executable, "-m", "twin", "run", str(path), "--out", str(out), "--no-progress"],
                                cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env())
        deadline = time.monotonic() + 600   # generous: a loaded machine starts the FMUs slowly
        while time.monotonic() < deadline and proc.poll() is None and (not out.exists()
                                                                        or out.stat().st_size < 100_000):
            time.sleep(0.05)                           # the first cycles are on disk
        with open(mount / "filler", "wb", buffering=0) as fh:   # someone fills the disk (unbuffered)
            try:
                while True:
                    fh.write(b"\0" * 65536)
                    fh.flush()
            except OSError:
                pass
        stdout, stderr = proc.communicate(timeout=600)
        _assert_ended_cleanly(subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr), out,
                              "the disk is full (No space left on device)")
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True)


def test_a_write_that_fails_during_a_run_ends_it_cleanly(tmp_path, fmu_dir):
    """Without root: a file-size limit (RLIMIT_FSIZE, SIGXFSZ ignored, so writes fail with EFBIG) on the run."""
    import resource

    path = write_scenario(tmp_path, fmu_dir, name="big", cycles=12.0, step_deg=4.0, change_at=6.0)
    out = tmp_path / "big.mcap"
    limit = 600_000

    def small_files():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)     # inherited by the writer process
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    proc = subprocess.run([sys.executable, "-m", "twin", "run", str(path), "--no-progress"], cwd=tmp_path,
                          capture_output=True, text=True, env=_env(), preexec_fn=small_files, timeout=600)
    _assert_ended_cleanly(proc, out, "a write failed (File too large)")
    assert out.stat().st_size <= limit
