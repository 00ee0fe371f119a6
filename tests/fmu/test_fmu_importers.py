"""RingPack.fmu in real importers: fmpy (simulate_fmu and FMU2Slave), libcosim, ecos.

Every importer gets the same inputs at the same communication points and must
give the same outputs as fmpy's FMU2Slave to a relative 1e-12 (dimensionless
diagnostics: absolute 1e-12).  The step h = 2^-7 s = 7 812 500 ns is exact in
binary and in libcosim's nanosecond clock (0.60 deg per step, so the FMU makes
two sub-steps each), so every importer forms the same t and h; simulate_fmu gets
its inputs as a table with a step at every communication point (a repeated time
stamp), which it applies verbatim instead of interpolating.  A 1-ulp difference
in an input would move iteratively found quantities (inlet position, force
residual) by up to the solver tolerance, far more than 1e-12.

* ``ecos`` (the C++ host of ecospy) runs in a subprocess with inputs from an
  ecos scenario file; it must exit 0 -- the pythonfmu exit crash is fixed at
  build time (fmi_support.binary) -- and its CSV (6 decimals) must match.
* ecospy's in-process simulation runs the same libecos engine and is compared
  at full precision.
"""
from __future__ import annotations

import csv
import math
import os
import shutil
import stat
import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmuhelp import P_SCAV, RING_INPUTS, Slave, ring_inputs

from twin.build import host_environment

H_NS = 7_812_500
H = 2.0 ** -7
assert H_NS / 1e9 == H
N = 40


@pytest.fixture(scope="module")
def reference(ringpack_fmu):
    slave = Slave(ringpack_fmu)
    try:
        assert slave.initialize() == 0
        names = [n for n, v in slave.vars.items() if v.causality == "output"]
        rows = []
        for k in range(N):
            assert slave.step(k * H, H, ring_inputs(k, H)) == 0, slave.messages[-3:]
            rows.append(slave.get(names))
    finally:
        slave.free()
    units = {n: slave.vars[n].unit or "-" for n in names}   # Integer and Boolean outputs: compared exactly
    types = {n: slave.vars[n].type for n in names}
    return names, np.array(rows), units, types


def _typed(names, types, getters):
    """Read ``names`` with the getter of each one's FMI type; values as floats, in order."""
    out = [0.0] * len(names)
    for kind, getter in getters.items():
        index = [i for i, n in enumerate(names) if types[n] == kind]
        if index:
            for i, value in zip(index, getter([names[i] for i in index])):
                out[i] = float(value)
    return out


def _assert_same(ref, rows, names_used=None, rel=1e-12, abs_dimensionless=1e-12, abs_other=0.0):
    names, expected, units, _ = ref
    got = np.asarray(rows, dtype=float)
    for j, name in enumerate(names_used or names):
        i = names.index(name)
        floor = abs_dimensionless if units[name] == "1" else abs_other
        tol = rel * np.maximum(np.abs(expected[:, i]), np.abs(got[:, j])) + floor
        bad = np.nonzero(np.abs(got[:, j] - expected[:, i]) > tol)[0]
        assert bad.size == 0, f"{name} at step {bad[0]}: {got[bad[0], j]!r} vs {expected[bad[0], i]!r}"


def test_fmpy_simulate_fmu_with_input_signals(ringpack_fmu, reference):
    from fmpy import simulate_fmu

    lands = [f"p_land[{k}]" for k in (1, 2, 3)]   # unused (pressure-drop model), given to keep fmpy quiet
    rows = [(0.0, *ring_inputs(0, H).values(), *[P_SCAV] * len(lands))]
    for k in range(1, N + 1):   # a step at t_k: the value before, then the value from t_k on
        rows.append((k * H, *ring_inputs(k - 1, H).values(), *[P_SCAV] * len(lands)))
        rows.append((k * H, *ring_inputs(k, H).values(), *[P_SCAV] * len(lands)))
    signals = np.array(rows, dtype=[("time", float)] + [(n, float) for n in (*RING_INPUTS, *lands)])
    names = reference[0]
    result = simulate_fmu(str(ringpack_fmu), stop_time=N * H, output_interval=H, input=signals,
                          output=names, fmi_type="CoSimulation")
    rows = [[r[n] for n in names] for r in result[1:]]
    _assert_same(reference, rows)


def test_libcosim(ringpack_fmu, reference):
    pytest.importorskip("libcosimpy", reason="libcosimpy (PyPI) is not installed; pip install -e '.[test]'")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_step_size(step_size=H_NS)
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(ringpack_fmu), instance_name="rp"))
    vr = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    manipulator = CosimManipulator.create_override()
    observer = CosimObserver.create_last_value()
    execution.add_manipulator(manipulator)
    execution.add_observer(observer)
    names = reference[0]
    inputs = [vr[n] for n in RING_INPUTS]
    rows = []
    for k in range(N):
        u = ring_inputs(k, H)
        manipulator.slave_real_values(index, inputs, [u[n] for n in RING_INPUTS])
        assert execution.step()
        rows.append(_typed(names, reference[3], {
            "Real": lambda ns: observer.last_real_values(index, [vr[n] for n in ns]),
            "Integer": lambda ns: observer.last_integer_values(index, [vr[n] for n in ns]),
            "Boolean": lambda ns: observer.last_boolean_values(index, [vr[n] for n in ns])}))
    _assert_same(reference, rows)


def test_ecos_in_process(ringpack_fmu, reference):
    _ecospy()
    from ecospy.EcosSimulation import EcosSimulation
    from ecospy.EcosSimulationStructure import EcosSimulationStructure

    structure = EcosSimulationStructure()
    structure.add_model("rp", str(ringpack_fmu))
    names = reference[0]
    rows = []
    with EcosSimulation(structure=structure, step_size=H) as sim:
        sim.init()
        for k in range(N):
            for name, value in ring_inputs(k, H).items():
                sim.set_real(f"rp::{name}", value)
            sim.step()
            rows.append(_typed(names, reference[3], {
                kind: (lambda ns, get=get: [get(f"rp::{n}") for n in ns])
                for kind, get in (("Real", sim.get_real), ("Integer", sim.get_integer),
                                  ("Boolean", sim.get_bool))}))
        sim.terminate()
    _assert_same(reference, rows)


def _ecospy():
    """Import ecospy, or skip: not installed, or its library cannot load (libtbb12 missing)."""
    try:
        import ecospy
        import ecospy.lib  # noqa: F401  (loads libecosc.so, which links libtbb.so.12)
    except ImportError as exc:
        pytest.skip(f"ecospy (PyPI) is not installed: {exc}; pip install -e '.[test]'")
    except OSError as exc:
        pytest.skip(f"ecospy's library does not load ({exc}); Debian: apt-get install libtbb12")
    return ecospy


def _ecos_binary(tmp: Path) -> Path:
    ecospy = _ecospy()

    source = Path(ecospy.__file__).parent / "binaries" / "ecos"
    if not source.is_file():
        pytest.skip(f"ecospy ships no Linux ecos binary at {source}")
    target = tmp / "ecos"
    shutil.copy2(source, target)          # the wheel installs it without the execute bit
    target.chmod(target.stat().st_mode | stat.S_IXUSR)
    probe = subprocess.run([str(target), "--version"], capture_output=True, text=True)
    if probe.returncode != 0 and "libtbb" in probe.stderr:
        pytest.skip(f"ecos needs Debian's libtbb12 (apt-get install libtbb12): {probe.stderr.strip()}")
    return target


def _scenario(path: Path) -> None:
    """ecos scenario: inputs of step k applied at t = k h (exact in binary), before step k."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<ecos:Scenario xmlns:ecos="http://github.com/Ecos-platform/libecos/resources/schema/'
             'ScenarioConfig" name="ringpack_inputs">']
    for k in range(N):
        t = k * H
        u = ring_inputs(k, H)
        names = RING_INPUTS if k == 0 else [n for n in RING_INPUTS if u[n] != ring_inputs(k - 1, H)[n]]
        lines.append(f'  <ecos:action t="{t!r}">')
        lines += [f'    <ecos:variable id="instance::{n}"><ecos:real value="{u[n]!r}"/></ecos:variable>'
                  for n in names]
        lines.append("  </ecos:action>")
    lines.append("</ecos:Scenario>")
    path.write_text("\n".join(lines), encoding="utf-8")


def _number(cell: str) -> float:
    """A CSV cell of ecos: a number, or a Boolean as 0/1 or true/false."""
    text = cell.strip().lower()
    return {"true": 1.0, "false": 0.0}[text] if text.isalpha() else float(text)


def test_ecos_host_runs_and_exits_cleanly(ringpack_fmu, reference, tmp_path):
    ecos = _ecos_binary(tmp_path)
    fmu = tmp_path / "RingPack.fmu"
    shutil.copy2(ringpack_fmu, fmu)
    _scenario(tmp_path / "scenario.xml")
    env = host_environment()
    env.pop("PYTHONPATH", None)
    proc = subprocess.run([str(ecos), "simulate", "--path", str(fmu), "--stepSize", repr(H),
                           "--stopTime", repr(N * H), "--scenarioConfig", str(tmp_path / "scenario.xml"),
                           "--noParallel"], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, f"ecos exit status {proc.returncode}: {proc.stdout[-1500:]}{proc.stderr[-1500:]}"
    with open(tmp_path / "RingPack.csv", newline="") as fh:
        table = list(csv.reader(fh))
    header = [c.strip() for c in table[0]]
    names = reference[0]
    kinds = {"Real": "REAL", "Integer": "INT", "Boolean": "BOOL"}
    columns = [header.index(f"instance::{n}[{kinds[reference[3][n]]}]") for n in names]
    rows = [[_number(r[c]) for c in columns] for r in table[2:N + 2]]   # row 1 is t = 0
    # the CSV has 6 decimals: agreement to half a unit in the last place printed
    _assert_same(reference, rows, rel=1e-12, abs_dimensionless=5.1e-7, abs_other=5.1e-7)
    assert len(rows) == N and os.path.getsize(tmp_path / "RingPack.csv") > 0
    assert not math.isnan(rows[-1][names.index("F_fric")])
