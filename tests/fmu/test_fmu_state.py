"""FMU state: get/set and serialize/deserialize carry the solver's full state.

Save at t1, run to t2, restore, run to t2 again: the outputs at every step
are identical (tolerance 0), also when the serialized state is restored into
a second, fresh instance.  The state must hold the liner film and the
accumulated volumes -- pythonfmu's default (registered variables only) would
restore the outputs but not the film, and the rerun would differ.

Serialized states are untrusted input (they travel in files and bug reports):
crafted ones (pickles, huge claims, cuts, seeded mutants) go through fmpy in
a subprocess (``state_fuzz_driver.py``) and must each be refused -- the
deserialization or the set returning fmi2Error with a message of that status,
the instance keeping its state -- or be a state that steps.  The returned
status is what a master rolling back relies on, so it is checked, not only the log.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from fmuhelp import OMEGA, Slave, ring_inputs

H = math.radians(1.0) / OMEGA
T1, T2 = 40, 70   # steps


def _steps(slave, k0, k1):
    rows = []
    for k in range(k0, k1):
        assert slave.step(k * H, H, ring_inputs(k, H)) == 0, slave.messages[-3:]
        rows.append(slave.outputs())
    return rows


def test_get_set_state_reruns_identically(ringpack_fmu):
    slave = Slave(ringpack_fmu)
    try:
        assert slave.initialize() == 0
        _steps(slave, 0, T1)
        state = slave.fmu.getFMUstate()
        first = _steps(slave, T1, T2)
        slave.fmu.setFMUstate(state)
        assert slave.outputs() != first[-1]           # really back at t1
        second = _steps(slave, T1, T2)
        slave.fmu.setFMUstate(state)                  # the same state can be restored twice
        third = _steps(slave, T1, T2)
        slave.fmu.freeFMUstate(state)
    finally:
        slave.free()
    assert first == second == third


def test_serialized_state_restores_into_another_instance(ringpack_fmu):
    a = Slave(ringpack_fmu, "a")
    b = Slave(ringpack_fmu, "b")
    try:
        assert a.initialize() == 0 and b.initialize() == 0
        _steps(a, 0, T1)
        state = a.fmu.getFMUstate()
        data = a.fmu.serializeFMUstate(state)
        a.fmu.freeFMUstate(state)
        first = _steps(a, T1, T2)
        restored = b.fmu.deSerializeFMUstate(data)
        b.fmu.setFMUstate(restored)
        b.fmu.freeFMUstate(restored)
        second = _steps(b, T1, T2)
        assert not [m for s, m in b.messages if s >= 2]
    finally:
        a.free()
        b.free()
    assert first == second
    assert data.startswith(b"RPFMUST")


def test_foreign_bytes_are_refused_and_the_instance_lives_on(ringpack_fmu):
    slave = Slave(ringpack_fmu)
    try:
        assert slave.initialize() == 0
        _steps(slave, 0, 3)
        before = slave.outputs()
        assert slave.call(slave.fmu.deSerializeFMUstate, b"not a state at all") == 3   # fmi2Error, not fatal
        assert any(m.startswith("fmi2DeSerializeFMUstate: deserialization failed") for s, m in slave.messages
                   if s == 3), slave.messages[-2:]
        assert slave.outputs() == before
        _steps(slave, 3, 5)                                      # still steps
    finally:
        slave.free()


def test_a_huge_header_claim_is_an_error_from_deserialize(ringpack_fmu):
    """The issue's case: the right magic and a header length of 1.4e9 bytes (no allocation, fmi2Error)."""
    slave = Slave(ringpack_fmu)
    try:
        assert slave.initialize() == 0
        _steps(slave, 0, 3)
        before = slave.outputs()
        crafted = b"RPFMUST\x02" + (1409286144).to_bytes(4, "little") + b"{}"
        assert slave.call(slave.fmu.deSerializeFMUstate, crafted) == 3
        assert "header length 1409286144 bytes exceeds the limit" in slave.messages[-1][1]
        assert slave.outputs() == before
        _steps(slave, 3, 5)
    finally:
        slave.free()


def test_a_state_of_another_model_is_an_error_from_deserialize(fmus):
    engine, ring = Slave(fmus["Engine"]), Slave(fmus["RingPack"])
    try:
        assert engine.initialize() == 0 and ring.initialize() == 0
        data = engine.fmu.serializeFMUstate(engine.fmu.getFMUstate())
        assert ring.call(ring.fmu.deSerializeFMUstate, data) == 3
        assert "a state of 'Engine', this FMU is 'RingPack'" in ring.messages[-1][1]
    finally:
        engine.free()
        ring.free()


@pytest.mark.parametrize("name,inputs", [
    ("Engine", lambda k: {"load": 0.5}),
    ("Lubricator", lambda k: {"crank_angle": k * 0.2, "shaft_power": 1.1e6, "load": 0.75}),
])
def test_engine_and_lubricator_state(fmus, name, inputs):
    slave = Slave(fmus[name])
    h = 0.02
    outs = [n for n, v in slave.vars.items() if v.causality == "output"]

    def run(k0, k1):
        rows = []
        for k in range(k0, k1):
            assert slave.step(k * h, h, inputs(k)) == 0, slave.messages[-3:]
            rows.append(slave.get(outs))
        return rows
    try:
        assert slave.initialize() == 0
        run(0, 50)
        data = slave.fmu.serializeFMUstate(slave.fmu.getFMUstate())
        first = run(50, 120)
        slave.fmu.setFMUstate(slave.fmu.deSerializeFMUstate(data))
        second = run(50, 120)
    finally:
        slave.free()
    assert first == second


# ------------------------------------------------------------------ untrusted serialized states
FUZZ_MUTANTS = 1000   # RingPack; a third of it for Engine and Lubricator


@pytest.fixture(scope="module")
def fuzzed(fmus, tmp_path_factory):
    """state_fuzz_driver.py over the three FMUs, in a subprocess (a crash cannot take pytest down)."""
    out = tmp_path_factory.mktemp("state_fuzz")
    here = Path(__file__).parent
    proc = subprocess.run([sys.executable, str(here / "state_fuzz_driver.py"), str(out), "20240613",
                           str(FUZZ_MUTANTS), str(fmus["RingPack"]), str(fmus["Engine"]), str(fmus["Lubricator"])],
                          capture_output=True, text=True, timeout=600, cwd=here)
    lines = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    assert proc.returncode == 0, f"host process died ({proc.returncode}): {proc.stderr[-2000:]}"
    assert lines and lines[-1]["fmu"] == "end", proc.stderr[-2000:]
    return {r["fmu"]: r for r in lines}, out


@pytest.mark.parametrize("name", ["RingPack", "Engine", "Lubricator"])
def test_crafted_and_mutated_states_are_refused_or_step(fuzzed, name):
    """Pickles, random bytes, huge claims, cuts and seeded mutants: logged fmi2Error or a usable state."""
    results, out = fuzzed
    r = results[name]
    assert r["anomalies"] == [], r["anomalies"][:5]
    assert r["cases"] >= FUZZ_MUTANTS // 3 and r["refused"] > r["cases"] // 2
    assert r["accepted"] > 0 and set(r["steps"]) <= {"0", "2"}      # accepted mutants step (ok or discard)
    assert r["refusal_messages"] > 20                                 # messages say what is wrong
    assert not list(out.iterdir())                                    # no pickle wrote its file


def test_fuzzing_stays_in_bounded_memory(fuzzed):
    # headers claiming terabytes are refused before allocating: the driver's peak stays near
    # an ordinary FMU process (numba, three FMUs), far below what one claim would need
    assert fuzzed[0]["end"]["maxrss_kib"] < 1 << 20, fuzzed[0]["end"]


def test_refused_state_keeps_the_instance_and_names_the_problem(ringpack_fmu):
    a, b = Slave(ringpack_fmu, "keep_a"), Slave(ringpack_fmu, "keep_b")
    try:
        assert a.initialize() == 0 and b.initialize({"oil.nu40": 2.0e-4}) == 0
        _steps(a, 0, 5)
        _steps(b, 0, 3)
        data = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
        before = b.outputs()
        state = b.fmu.deSerializeFMUstate(data)
        assert b.call(b.fmu.setFMUstate, state) == 3        # fmi2Error returned, not only logged
        b.fmu.freeFMUstate(state)
        errors = [m for s, m in b.messages if s == 3]
        assert errors and "parameter oil.nu40" in errors[0], errors
        assert b.outputs() == before
        _steps(b, 3, 5)
    finally:
        a.free()
        b.free()
