"""The standalone FMUs (twin build --standalone) run where no Python is installed.

Each FMU runs in our own C host (tests/fmu/nativehost.py) in a private mount
namespace in which every Python installation, this virtual environment and
the caches (``~/.cache``, so also the machine's numba cache) are covered by
empty directories, with an empty environment (``env -i``): only the FMU's own
runtime is left.  Its outputs must equal those of the lean FMU run by fmpy in
this interpreter (same code, same package versions: to a relative 1e-12;
counters and flags exactly).  RingPack also runs in ecos (C++) that way.
The bundle itself: CPython 3.11 and only the packages each slave imports
(Engine and Lubricator: no numba), no tests, the numba kernels compiled.

The three FMUs are built once per session (about a minute each).  Skipped
without a C compiler, or where ``unshare -m`` is not permitted (root or user
namespaces are needed; CI runs as root).
"""
from __future__ import annotations

import csv
import json
import shutil

import subprocess
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description
from fmuhelp import Slave, ring_inputs
from nativehost import compile_host, hidden_python, lines, namespace_reason, run_host, unpack


H = 2.0 ** -7      # communication step [s], exact in binary and in integer ns
N = 20
SIZE_LIMIT = 150e6  # [bytes] per FMU


@pytest.fixture(scope="module")
def isolation():
    reason = namespace_reason()
    if reason:
        pytest.skip(reason)


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    return compile_host(tmp_path_factory.mktemp("standalone_host"))


def _inputs(name: str, k: int) -> dict[str, float]:
    """Inputs of step k: the ring inputs for RingPack, a load ramp / crank angle for the others."""
    if name == "RingPack":
        return ring_inputs(k, H)
    if name == "Engine":
        return {"load": 0.5 + 0.01 * k}
    return {"crank_angle": 12.9 * k * H, "shaft_power": 1.0e6, "load": 0.75}


def _script(slave_vars, name: str, names: list[str]) -> str:
    """Host script: per step set the inputs, doStep, get every output with its type's getter."""
    out = []
    for k in range(N):
        out += [f"set {slave_vars[n].valueReference} {v!r}" for n, v in _inputs(name, k).items()]
        out.append(f"step {k * H!r} {H!r}")
        for tag, kind in (("get", "Real"), ("geti", "Integer"), ("getb", "Boolean")):
            vrs = [str(slave_vars[n].valueReference) for n in names if slave_vars[n].type == kind]
            if vrs:
                out.append(f"{tag} {len(vrs)} {' '.join(vrs)}")
    return "\n".join(out) + "\n"


def _reference(fmu, name: str, names: list[str]) -> np.ndarray:
    slave = Slave(fmu)
    try:
        assert slave.initialize() == 0, slave.messages
        rows = []
        for k in range(N):
            assert slave.step(k * H, H, _inputs(name, k)) == 0, slave.messages[-3:]
            rows.append(slave.get(names))
    finally:
        slave.free()
    return np.array(rows)


def _host_rows(proc, slave_vars, names) -> np.ndarray:
    parts = {tag: lines(proc, tag) for tag in ("get", "geti", "getb")}
    rows = []
    for k in range(N):
        by_name = {}
        for tag, kind in (("get", "Real"), ("geti", "Integer"), ("getb", "Boolean")):
            typed = [n for n in names if slave_vars[n].type == kind]
            if typed:
                by_name.update(zip(typed, map(float, parts[tag][k])))
        rows.append([by_name[n] for n in names])
    return np.array(rows)


@pytest.mark.parametrize("name", ["RingPack", "Engine", "Lubricator"])
def test_standalone_fmu_runs_with_python_hidden(isolation, host, fmus, standalone_fmus, tmp_path, name):
    variables = {v.name: v for v in read_model_description(str(standalone_fmus[name])).modelVariables}
    names = [n for n, v in variables.items() if v.causality == "output"]
    unpacked = unpack(standalone_fmus[name], tmp_path)
    proc = run_host(host, unpacked, _script(variables, name, names), wrap=hidden_python)
    assert proc.returncode == 0, f"exit status {proc.returncode}: {proc.stdout[-2000:]} {proc.stderr[-2000:]}"
    assert lines(proc, "init") == [["0"]] and all(s == ["0"] for s in lines(proc, "step"))
    got, expected = _host_rows(proc, variables, names), _reference(fmus[name], name, names)
    tol = 1e-12 * np.maximum(np.abs(expected), np.abs(got))
    bad = np.argwhere(np.abs(got - expected) > tol)
    assert bad.size == 0, f"{names[bad[0][1]]} at step {bad[0][0]}: {got[tuple(bad[0])]!r} vs {expected[tuple(bad[0])]!r}"


def test_standalone_ringpack_in_ecos_with_python_hidden(isolation, ringpack_fmu, standalone_fmus, tmp_path):
    from test_fmu_importers import N as STEPS
    from test_fmu_importers import _ecos_binary, _scenario

    ecos = _ecos_binary(tmp_path)
    fmu = tmp_path / "RingPack.fmu"
    shutil.copy2(standalone_fmus["RingPack"], fmu)
    _scenario(tmp_path / "scenario.xml")
    step = 2.0 ** -7
    command = hidden_python([str(ecos), "simulate", "--path", str(fmu), "--stepSize", repr(step), "--stopTime",
                             repr(STEPS * step), "--scenarioConfig", str(tmp_path / "scenario.xml"),
                             "--noParallel"])
    proc = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"ecos exit status {proc.returncode}: {proc.stdout[-1500:]}{proc.stderr[-1500:]}"
    with open(tmp_path / "RingPack.csv", newline="") as fh:
        table = list(csv.reader(fh))
    header = [c.strip() for c in table[0]]
    column = header.index("instance::F_fric[REAL]")
    friction = [float(r[column]) for r in table[2:STEPS + 2]]
    slave = Slave(ringpack_fmu)
    try:
        assert slave.initialize() == 0
        expected = []
        for k in range(STEPS):
            assert slave.step(k * step, step, ring_inputs(k, step)) == 0
            expected.append(slave.get(["F_fric"])[0])
    finally:
        slave.free()
    assert len(friction) == STEPS
    assert np.allclose(friction, expected, rtol=1e-12, atol=5.1e-7)   # the CSV prints 6 decimals


@pytest.mark.parametrize("name", ["RingPack", "Engine", "Lubricator"])
def test_standalone_bundle_holds_what_the_slave_imports_and_no_more(standalone_fmus, name):
    fmu = standalone_fmus[name]
    assert fmu.stat().st_size <= SIZE_LIMIT, f"{fmu.name}: {fmu.stat().st_size / 1e6:.1f} MB"
    with zipfile.ZipFile(fmu) as zf:
        entries = zf.namelist()
        record = json.loads(zf.read("resources/fmu_build.json"))["standalone"]
    site = "resources/python/lib/python3.11/site-packages/"
    packages = {e[len(site):].split("/")[0] for e in entries if e.startswith(site)}
    assert "resources/python/lib/libpython3.11.so.1.0" in entries
    assert "resources/python/lib/python3.11/os.py" in entries
    assert "resources/python_env" not in entries            # nothing points at the build machine
    assert not any("/tests/" in e or "/test/" in e or "/idlelib/" in e for e in entries)
    assert "scipy" not in packages and "pythonfmu" not in packages   # pythonfmu: resources/pythonfmu
    assert record["python"].startswith("3.11.")
    if name == "RingPack":
        assert {"numpy", "numba", "llvmlite"} <= packages
        assert record["numba_cache"] and any(e.startswith("resources/numba_cache/") and e.endswith(".nbi")
                                             for e in entries)
    else:
        assert "numpy" in packages and not {"numba", "llvmlite"} & packages
        assert record["numba_cache"] is None
