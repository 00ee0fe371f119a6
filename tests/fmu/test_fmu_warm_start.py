"""RingPack.fmu's warm start: ``save_state`` written at fmi2Terminate, ``initial_state`` read at initialisation.

A run-in of one revolution writes its state; a second instance starts from it with the films,
liner and banks of the run-in and its counters at zero. Bad files are an initialisation error
naming the file, never a crash; an unwritable ``save_state`` is logged at terminate (its folder is made if it can be).
"""
from __future__ import annotations

import math
from pathlib import Path

from fmuhelp import OMEGA, Slave, ring_inputs

H = math.radians(1.0) / OMEGA   # 1° communication steps at MCR speed [s]


def _run_in(ringpack_fmu, path, steps=360):
    slave = Slave(ringpack_fmu)
    assert slave.initialize({"save_state": str(path)}) == 0, slave.messages
    for k in range(steps):
        assert slave.step(k * H, H, ring_inputs(k, H)) == 0, slave.messages[-3:]
    out = slave.outputs()
    slave.free()          # fmi2Terminate writes the state
    return out


def test_a_run_in_state_starts_the_next_run(ringpack_fmu, tmp_path):
    path = tmp_path / "warm.rpstate"
    end = _run_in(ringpack_fmu, path)
    assert path.is_file() and path.stat().st_size > 0
    warm = Slave(ringpack_fmu)
    try:
        assert warm.initialize({"initial_state": str(path)}) == 0, warm.messages
        start = warm.outputs()
        for name in ("V_liner", "V_acc_total", "V_under_rings", "ring[1].h_min", "ring[4].h_min"):
            assert start[name] == end[name], name
        assert start["V_consumed"] == start["V_drained"] == start["V_injected"] == start["E_fric"] == 0.0
        for k in range(30):      # and it steps on from there
            assert warm.step(k * H, H, ring_inputs(k, H)) == 0, warm.messages[-3:]
        assert abs(warm.outputs()["budget_error"]) <= 1e-12
    finally:
        warm.free()


def test_bad_state_files_are_initialisation_errors(ringpack_fmu, tmp_path):
    junk = tmp_path / "junk.rpstate"
    junk.write_bytes(b"not a state at all")
    for bad, why in (("/dev/zero", "not a regular file"), (str(tmp_path / "missing"), "No such file"),
                     (str(junk), "initial_state")):
        slave = Slave(ringpack_fmu)
        try:
            slave.initialize({"initial_state": bad})     # the error is logged (status 3), as for model_file
            errors = [m for status, m in slave.messages if status == 3]
            assert errors and errors[0].startswith("initialisation failed"), slave.messages
            assert "initial_state" in errors[0] and why in errors[0], errors
            assert slave.step(0.0, H, ring_inputs(0, H)) != 0     # refused, not crashed
        finally:
            slave.free()


def test_an_unwritable_save_state_is_logged_at_terminate(ringpack_fmu, tmp_path):
    slave = Slave(ringpack_fmu)
    target = Path("/proc/ringpack-no-such-dir/warm.rpstate")   # not creatable, even as root
    assert slave.initialize({"save_state": str(target)}) == 0
    assert slave.step(0.0, H, ring_inputs(0, H)) == 0
    slave.call(slave.fmu.terminate)
    text = " ".join(m for _, m in slave.messages)
    assert "save_state" in text and "not written" in text, text
    assert not target.exists()
    slave.fmu.freeInstance()
