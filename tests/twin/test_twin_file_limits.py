"""Files that never end, files far too large, archives that expand to gigabytes or climb out: one line each.

Every case runs the ``twin`` command in a child process limited to 1 GiB of
address space and a timeout (:mod:`twinproc`), so that a regression (reading
``/dev/zero`` whole, waiting on a FIFO, unzipping a bomb) fails the test
rather than taking the machine down. The rule they check is the one of
:mod:`twin.files` and :mod:`ringpack.filelimits`: type and size on the open
descriptor before any read; archives checked before any entry is read.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from twinarchives import crafted_fmus
from twinproc import one_line, run_twin
from twinscenarios import REPO

SCENARIO = REPO / "models" / "scenario_default.toml"


def _model_file(tmp_path: Path, kind: str) -> Path:
    if kind == "device":
        return Path("/dev/zero")
    if kind == "fifo":
        path = tmp_path / "model.fifo"
        os.mkfifo(path)
        return path
    path = tmp_path / "huge.toml"            # 200 MB, sparse: reads as zeros, costs no disk
    with open(path, "wb") as fh:
        fh.truncate(200_000_000)
    return path


@pytest.mark.parametrize("kind, words", [("device", "not a regular file (a character device)"),
                                         ("fifo", "not a regular file (a FIFO)"),
                                         ("huge", "200000000 bytes, larger than the limit of 1048576 bytes")])
def test_a_model_file_that_never_ends_or_is_too_large(tmp_path, fmu_dir, kind, words):
    path = _model_file(tmp_path, kind)
    proc, _ = run_twin(["run", str(SCENARIO), "--fmu-dir", str(fmu_dir), "--set", f'RingPack.model_file="{path}"',
                        "--no-record", "--no-progress"], tmp_path, timeout=120)
    err = one_line(proc)
    assert err.startswith("twin run: --set RingPack.model_file: ") and str(path) in err and words in err


def test_a_study_whose_engine_model_is_a_device(tmp_path):
    proc, _ = run_twin(["study", "run", "ch6-rig", "--set", "engine=/dev/zero", "--out", str(tmp_path / "out"),
                        "--workers", "0", "--no-progress"], tmp_path, timeout=120)
    err = one_line(proc)
    assert "engine = '/dev/zero'" in err and "not a regular file (a character device)" in err
    assert not (tmp_path / "out").exists()              # nothing was created for a study that cannot run


def test_a_study_with_a_bad_set_creates_no_folder(tmp_path):
    proc, _ = run_twin(["study", "run", "ch6-rig", "--set", "ring[1].widthh=0.003", "--out", str(tmp_path / "out"),
                        "--workers", "0", "--no-progress"], tmp_path, timeout=120)
    err = one_line(proc)
    assert "unknown parameter 'ring[1].widthh'" in err and not (tmp_path / "out").exists()


@pytest.mark.parametrize("kind, words", [
    ("bomb", "entry 'modelDescription.xml' declares 2147483648 bytes uncompressed, more than the limit"),
    ("big_resource", "entry 'resources/model/big.bin' declares 2147483648 bytes uncompressed, more than the limit"),
    ("climb", "entry '../../evil.txt' climbs out with '..'"),
])
def test_twin_check_on_archives_that_expand_or_climb_out(tmp_path, fmu_dir, kind, words):
    fmus = crafted_fmus(fmu_dir, tmp_path / kind, kind)
    proc, _ = run_twin(["check", "--fmus", str(fmus)], tmp_path, timeout=120)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    ring = [line for line in proc.stdout.splitlines() if line.startswith("RingPack.fmu")]
    assert len(ring) == 1 and ring[0].startswith(f"RingPack.fmu: [project] error: not a readable FMU archive: {words}"), \
        proc.stdout[-2000:]


@pytest.mark.parametrize("kind, words", [("climb", "entry '../../evil.txt' climbs out with '..'"),
                                         ("bomb", "entry 'modelDescription.xml' declares 2147483648 bytes")])
def test_twin_run_refuses_such_an_fmu_before_fmpy_reads_it(tmp_path, fmu_dir, kind, words):
    fmus = crafted_fmus(fmu_dir, tmp_path / kind, kind)
    proc, _ = run_twin(["run", str(SCENARIO), "--fmu-dir", str(fmus), "--no-record", "--no-progress"], tmp_path,
                       timeout=120)
    err = one_line(proc)
    assert "key 'fmu.RingPack.file'" in err and "RingPack.fmu: not a readable FMU archive" in err and words in err
    assert not (tmp_path / "evil.txt").exists() and not (tmp_path.parent / "evil.txt").exists()
