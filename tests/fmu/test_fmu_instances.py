"""Instances: independent in one process, reset reproduces, the three FMUs coexist.

* Two RingPack instances with different parameters, stepped interleaved, each
  give exactly what a solo run of the same configuration gives.
* fmi2Reset followed by the same run reproduces the first run exactly.
* Engine and Lubricator, loaded beside RingPack in the same process, give
  exactly what EngineSimulator / LubricatorSimulator give when called directly
  (their slave modules have distinct names, so each runs its own code).
"""
from __future__ import annotations

import math

from fmuhelp import OMEGA, Slave, ring_inputs, run_ringpack

from enginemodel import EngineSimulator, LubricatorSimulator, load_engine_params, load_lubricator_params
from twin.build import REPO

H = math.radians(1.0) / OMEGA
STEPS = 30
OTHER = {"ring[1].radius": 0.05, "oil.nu40": 1.5e-4}


def test_two_instances_are_independent(ringpack_fmu):
    solo = {}
    for key, params in (("a", {}), ("b", OTHER)):
        s = Slave(ringpack_fmu, f"solo_{key}")
        try:
            solo[key] = run_ringpack(s, STEPS, H, params)
        finally:
            s.free()
    a, b = Slave(ringpack_fmu, "a"), Slave(ringpack_fmu, "b")
    try:
        assert a.initialize() == 0 and b.initialize(OTHER) == 0
        rows = {"a": [], "b": []}
        for k in range(STEPS):
            for key, s in (("b", b), ("a", a)):
                assert s.step(k * H, H, ring_inputs(k, H)) == 0
                rows[key].append(s.outputs())
    finally:
        a.free()
        b.free()
    assert rows["a"] == solo["a"] and rows["b"] == solo["b"]
    assert solo["a"][-1]["ring[1].h_min"] != solo["b"][-1]["ring[1].h_min"]


def test_reset_and_rerun_reproduce(ringpack_fmu):
    s = Slave(ringpack_fmu)
    try:
        first = run_ringpack(s, STEPS, H, OTHER)
        assert s.call(s.fmu.reset) == 0
        second = run_ringpack(s, STEPS, H, OTHER)
    finally:
        s.free()
    assert first == second


def test_engine_and_lubricator_match_their_simulators_beside_ringpack(fmus):
    ring = Slave(fmus["RingPack"], "ring")
    engine, lube = Slave(fmus["Engine"], "engine"), Slave(fmus["Lubricator"], "lube")
    e_sim = EngineSimulator(load_engine_params(REPO / "models" / "engine_4t50mex.toml"))
    l_sim = LubricatorSimulator(load_lubricator_params(REPO / "models" / "lubricator_4t50mex.toml"))
    h = 0.01
    try:
        assert ring.initialize() == engine.initialize() == lube.initialize() == 0
        e_names = [n for n, v in engine.vars.items() if v.causality == "output"]
        l_names = [n for n, v in lube.vars.items() if v.causality == "output"]
        for k in range(200):
            load = 0.5 + 0.25 * math.sin(0.05 * k)
            assert engine.step(k * h, h, {"load": load}) == 0
            e_out = e_sim.step(load, h).as_dict()
            assert engine.get(e_names) == [e_out[n] for n in e_names]
            inputs = {"crank_angle": e_out["crank_angle"], "shaft_power": e_out["shaft_power"], "load": load}
            assert lube.step(k * h, h, inputs) == 0
            l_out = l_sim.step(inputs["crank_angle"], inputs["shaft_power"], load, h).as_dict()
            assert lube.get(l_names) == [l_out[n] for n in l_names]
            if k < 5:
                assert ring.step(k * H, H, ring_inputs(k, H)) == 0
        assert l_out["injections"] > 0          # the run reached at least one injection
    finally:
        for s in (ring, engine, lube):
            s.free()
