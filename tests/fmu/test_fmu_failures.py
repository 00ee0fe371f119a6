"""Never take the host down: bad inputs, bad parameters and solver failures through fmpy.

The cases run in a subprocess (``failure_driver.py``) so that a crash cannot
take pytest with it.  Each case must end with the process alive, the FMI
status expected (2 = fmi2Discard from doStep; 0 from initialisation, which
pythonfmu cannot make fmi2Error without going fatal, with an fmi2Error-level
message instead), a message naming the quantity and value, and the instance
still usable (the next good step returns 0) and freeable.
"""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from failure_driver import CRAFTED_MODELS
from fmuhelp import Slave, ring_inputs

from twin.build import REPO

HERE = Path(__file__).parent


@pytest.fixture(scope="module")
def results(ringpack_fmu, tmp_path_factory):
    text = (REPO / "models" / "4t50mex_pack4.toml").read_text(encoding="utf-8")
    strict = tmp_path_factory.mktemp("strict") / "strict_pack.toml"
    strict.write_text(text.replace("[numerics]", "[numerics]\nmax_iterations = 1"), encoding="utf-8")
    rig = (REPO / "models" / "floating_liner_rig.toml").read_text(encoding="utf-8")
    crafted = {"profile_escapes": rig.replace('"profiles/p1_top_ring.csv"', '"../../etc/hostname"'),
               "deep_nesting": "name = " + "[" * 3000 + "]" * 3000,
               "too_many_cells": re.sub(r"cell_size_mm = [0-9.]+", "cell_size_mm = 0.005", text)}
    assert set(crafted) == set(CRAFTED_MODELS)
    for name, content in crafted.items():
        (strict.parent / f"{name}.toml").write_text(content, encoding="utf-8")
    proc = subprocess.run([sys.executable, str(HERE / "failure_driver.py"), str(ringpack_fmu), str(strict)],
                          capture_output=True, text=True, timeout=300, cwd=HERE)
    lines = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    assert proc.returncode == 0, f"host process died ({proc.returncode}): {proc.stderr[-2000:]}"
    assert lines and lines[-1]["case"] == "end"
    return {r["case"]: r for r in lines[:-1]}


def _errors(result, level):
    return [m for s, m in result["messages"] if s == level]


@pytest.mark.parametrize("case,words", [
    ("nan_pressure", ["p_cyl", "nan"]),
    ("negative_pressure", ["p_scav", "-1", "range"]),
    ("absurd_temperature", ["T_liner_top", "5000", "K"]),
    ("infinite_speed", ["crank_speed", "inf"]),
])
def test_bad_input_is_a_logged_discard(results, case, words):
    r = results[case]
    assert r["statuses"] == [0, 0, 0, 2, 0]
    (message,) = _errors(r, 2)
    assert all(w in message for w in words), message
    assert "crank angle" in message


def test_crank_angle_jumping_backwards(results):
    r = results["backwards"]
    assert r["statuses"] == [0, 0, 0, 0, 2, 0]
    (message,) = _errors(r, 2)
    assert "crank_angle jumps backwards" in message and "sub-step 1 of" in message


@pytest.mark.parametrize("case,words", [
    ("bad_parameter", ["bore", "-1"]),
    ("inconsistent_parameters", ["nu100"]),
    ("missing_model_file", ["/nonexistent/pack.toml", "not found"]),
    # the host's logger treats the text as a printf format: '%' must arrive escaped
    ("percent_in_message", ["/nonexistent/%s%n%d.toml", "not found"]),
    # model files are untrusted: bounded reads, profiles kept below the model's folder
    ("model_file_profile_escapes", ["profile_file", "../../etc/hostname", "outside the model's directory"]),
    ("model_file_deep_nesting", ["deep_nesting.toml", "nested too deeply"]),
    ("model_file_too_many_cells", ["too_many_cells.toml", "liner cells", "at most"]),
    ("model_file_device", ["/dev/zero", "not a regular file"]),
])
def test_bad_parameters_fail_initialisation(results, case, words):
    r = results[case]
    assert r["statuses"] == [0, 2, 2]
    init_errors = _errors(r, 3)
    assert init_errors and all(w in init_errors[0] for w in words), init_errors
    assert init_errors[0].startswith("initialisation failed")


def test_solver_failure_is_a_logged_discard(results):
    r = results["convergence"]
    assert r["statuses"] == [0, 2]
    (message,) = _errors(r, 2)
    assert "ConvergenceError" in message and re.search(r"\(ring \d, crank angle", message), message


def test_bad_calls_are_logged_errors(results):
    assert results["bad_step_size"]["statuses"] == [0, 2, 0]
    r = results["bad_value_reference"]
    assert r["statuses"] == [0, 0, 0, 0]
    errors = _errors(r, 3)
    assert any("99999" in m for m in errors) and any("p_cyl is a Real" in m for m in errors)


def test_failures_are_logged_with_logging_off(ringpack_fmu):
    # the launcher passes warnings and errors on whatever loggingOn says (pythonfmu alone: only with it on)
    slave = Slave(ringpack_fmu, logging_on=False)
    try:
        assert slave.initialize({"bore": 0.5}) == 0
        assert slave.step(0.0, 1e-3, dict(ring_inputs(0, 1e-3), p_cyl=float("nan"))) == 2
        assert any(status == 2 and "p_cyl" in text for status, text in slave.messages), slave.messages
        slave.call(slave.fmu.setReal, [slave.vr("F_fric")], [1.0])   # an output cannot be set
        assert any(status == 3 and "F_fric" in text for status, text in slave.messages), slave.messages
    finally:
        slave.free()
