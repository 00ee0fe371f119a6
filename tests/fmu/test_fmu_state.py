"""FMU state: get/set and serialize/deserialize carry the solver's full state.

Save at t1, run to t2, restore, run to t2 again: the outputs at every step
are identical (tolerance 0), also when the serialized state is restored into
a second, fresh instance.  The state must hold the liner film and the
accumulated volumes -- pythonfmu's default (registered variables only) would
restore the outputs but not the film, and the rerun would differ.
"""
from __future__ import annotations

import math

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
        state = slave.fmu.deSerializeFMUstate(b"not a state at all")
        assert slave.call(slave.fmu.setFMUstate, state) == 0    # logged, not fatal
        assert any("deserialization failed" in m for s, m in slave.messages if s == 3)
        assert slave.outputs() == before
        _steps(slave, 3, 5)                                      # still steps
    finally:
        slave.free()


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
