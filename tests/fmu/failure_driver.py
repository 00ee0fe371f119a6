"""Run RingPack.fmu through failure cases; print one JSON line per case (run as a subprocess).

Usage: ``python failure_driver.py RingPack.fmu model.toml``.  Each case uses a
fresh instance, records the FMI statuses and the FMU's log messages, and ends
with terminate + freeInstance -- if any of that took the process down, the
calling test sees a non-zero exit status instead of the last lines.
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from ctypes import c_double as ctypes_double, c_uint as ctypes_uint

from fmuhelp import OMEGA, Slave, ring_inputs

H = math.radians(1.0) / OMEGA
#: Crafted model files the calling test writes next to the strict model (model_file parameter cases).
CRAFTED_MODELS = ("profile_escapes", "deep_nesting", "too_many_cells")


def good(slave, k):
    return slave.step(k * H, H, ring_inputs(k, H))


def bad_input(name, value):
    def case(slave):
        s = [slave.initialize(), good(slave, 0), good(slave, 1)]
        u = ring_inputs(2, H)
        u[name] = value
        s.append(slave.step(2 * H, H, u))
        s.append(good(slave, 2))                    # the instance is still usable
        return s
    return case


def backwards(slave):
    s = [slave.initialize()] + [good(slave, k) for k in range(3)]
    u = ring_inputs(3, H)
    u["crank_angle"] -= 0.5
    s.append(slave.step(3 * H, H, u))
    s.append(good(slave, 3))
    return s


def parameter(values):
    def case(slave):
        return [slave.initialize(values), good(slave, 0), good(slave, 1)]
    return case


def convergence(model_path):
    def case(slave):
        return [slave.initialize({"model_file": model_path}), good(slave, 0)]
    return case


def bad_step_size(slave):
    return [slave.initialize(), slave.call(slave.fmu.doStep, 0.0, -1.0), good(slave, 0)]


def bad_value_reference(slave):
    s = [slave.initialize()]
    s.append(slave.call(slave.fmu.fmi2GetReal, slave.fmu.component, (ctypes_uint * 1)(99999), 1,
                        (ctypes_double * 1)()))
    s.append(slave.call(slave.fmu.setInteger, [slave.vr("p_cyl")], [3]))
    s.append(good(slave, 0))
    return s


def main(fmu, strict_model):
    crafted = Path(strict_model).parent   # the caller writes CRAFTED_MODELS there
    cases = {
        "nan_pressure": bad_input("p_cyl", math.nan),
        "negative_pressure": bad_input("p_scav", -1.0),
        "absurd_temperature": bad_input("T_liner_top", 5000.0),
        "infinite_speed": bad_input("crank_speed", math.inf),
        "backwards": backwards,
        "bad_parameter": parameter({"bore": -1.0}),
        "inconsistent_parameters": parameter({"oil.nu100": 5e-3}),
        "missing_model_file": parameter({"model_file": "/nonexistent/pack.toml"}),
        "percent_in_message": parameter({"model_file": "/nonexistent/%s%n%d.toml"}),
        "convergence": convergence(strict_model),
        **{f"model_file_{name}": parameter({"model_file": str(crafted / f"{name}.toml")})
           for name in CRAFTED_MODELS},
        "model_file_device": parameter({"model_file": "/dev/zero"}),
        "bad_step_size": bad_step_size,
        "bad_value_reference": bad_value_reference,
    }
    for name, case in cases.items():
        slave = Slave(fmu, name)
        statuses = case(slave)
        slave.free()
        print(json.dumps({"case": name, "statuses": statuses, "messages": slave.messages}), flush=True)
    print(json.dumps({"case": "end"}), flush=True)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
