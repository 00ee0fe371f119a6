"""The build step: CLI, bundled model files, unique slave modules, patched binary, model_file."""
from __future__ import annotations

import argparse
import zipfile

from fmuhelp import Slave, ring_inputs

from fmi_support.binary import PatchError, patch_export_library
from twin import build
from twin.build import REPO


def test_build_cli_builds_three_fmus(tmp_path, capsys):
    args = build.add_arguments(argparse.ArgumentParser()).parse_args(
        ["--model", str(REPO / "models" / "4t50mex_2ring.toml"), "--out", str(tmp_path)])
    assert build.run(args) == 0
    assert sorted(p.name for p in tmp_path.glob("*.fmu")) == ["Engine.fmu", "Lubricator.fmu", "RingPack.fmu"]
    assert "RingPack" in capsys.readouterr().out
    modules = set()
    for fmu in tmp_path.glob("*.fmu"):
        with zipfile.ZipFile(fmu) as zf:
            modules.add(zf.read("resources/slavemodule.txt").decode())
            assert "resources/fmu_build.json" in zf.namelist()
    assert modules == {"ringpack_fmu", "engine_fmu", "lubricator_fmu"}


def test_build_reports_a_missing_model(tmp_path, capsys):
    args = build.add_arguments(argparse.ArgumentParser()).parse_args(
        ["--model", str(tmp_path / "none.toml"), "--out", str(tmp_path)])
    assert build.run(args) == 1
    assert "none.toml" in capsys.readouterr().err


def test_profile_files_of_the_model_are_bundled(tmp_path):
    fmu = build.build_fmu(build.FMUS[0], tmp_path, REPO / "models" / "floating_liner_rig.toml")
    with zipfile.ZipFile(fmu) as zf:
        assert "resources/model/profiles/p1_top_ring.csv" in zf.namelist()
    slave = Slave(fmu)
    try:
        assert slave.initialize() == 0, slave.messages
        assert slave.step(0.0, 1e-3, ring_inputs(0, 1e-3)) == 0, slave.messages
    finally:
        slave.free()


def test_model_file_parameter_selects_another_model(ringpack_fmu, tmp_path):
    text = (REPO / "models" / "4t50mex_pack4.toml").read_text(encoding="utf-8")
    wider = tmp_path / "wider.toml"
    wider.write_text(text.replace("bore_mm = 500.0", "bore_mm = 600.0"), encoding="utf-8")
    other, bundled = Slave(ringpack_fmu), Slave(ringpack_fmu)
    try:
        assert other.initialize({"model_file": str(wider)}) == 0 and bundled.initialize() == 0
        for s in (other, bundled):
            assert s.step(0.0, 1e-3, ring_inputs(0, 1e-3)) == 0, s.messages
        # friction force per ring scales with the circumference pi D (same film per unit length)
        f_other, f_bundled = other.get(["ring[1].F_fric"])[0], bundled.get(["ring[1].F_fric"])[0]
        assert abs(f_other / f_bundled - 600.0 / 500.0) < 1e-9
    finally:
        other.free()
        bundled.free()


def test_model_file_with_another_ring_count_is_refused(ringpack_fmu):
    slave = Slave(ringpack_fmu)
    try:
        assert slave.initialize({"model_file": str(REPO / "models" / "large_bore_p3.toml")}) == 0
        errors = [m for status, m in slave.messages if status == 3]
        assert "1 rings" in errors[0] and "built for 4 rings" in errors[0] and "rebuild" in errors[0]
        assert slave.step(0.0, 1e-3, ring_inputs(0, 1e-3)) == 2
    finally:
        slave.free()


def test_binary_patch_is_checked(ringpack_fmu):
    with zipfile.ZipFile(ringpack_fmu) as zf:
        data = zf.read("binaries/linux64/RingPack.pythonfmu.so")
    assert patch_export_library(data) == data            # already patched: unchanged
    try:
        patch_export_library(b"\x7fELF" + bytes(100))
    except PatchError:
        pass
    else:
        raise AssertionError("an unknown binary must be refused")


_BUILD_AFTER_AN_FMU = """
import sys
sys.path.insert(0, sys.argv[3])
from fmuhelp import Slave
Slave(sys.argv[1])            # an FMU in this process: its own pythonfmu goes first on sys.path
from twin import build
try:
    build.build_fmu(build.FMUS[2], sys.argv[2])
except RuntimeError as exc:
    print("REFUSED", exc)
"""


def test_a_build_after_an_fmu_ran_in_the_process_is_refused_clearly(fmus, tmp_path):
    """An FMU instantiated in-process puts its pythonfmu (no build binaries) first on sys.path: a build in
    that process would pack an FMU without its binary. It must say so and name the way out, not pack it."""
    import subprocess
    import sys
    from pathlib import Path

    proc = subprocess.run([sys.executable, "-c", _BUILD_AFTER_AN_FMU, str(fmus["Lubricator"]), str(tmp_path),
                           str(Path(__file__).parent)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "REFUSED pythonfmu packed no binaries/linux64/Lubricator.so" in proc.stdout, proc.stdout[-2000:]
    assert "python -m twin build" in proc.stdout
    assert not (tmp_path / "Lubricator.fmu").exists()    # no FMU that cannot load is left behind
