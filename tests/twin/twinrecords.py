"""A synthetic run recorded to MCAP exactly as the master drives the recorder (no FMU needed)."""
from __future__ import annotations

import math
from dataclasses import replace

from twinfakes import fake_descriptions
from twinscenarios import DEFAULT
from twin.cycles import CycleObserver
from twin.observers import MemoryObserver, Outcome, RunInfo
from twin.recorder import McapRecorder
from twin.scenario import load_scenario, with_overrides
from twin.system import resolve

STEP_NS = 2_000_000       # 2 ms
OMEGA = 10.0              # rad/s: one revolution in ~0.628 s = 314 steps


def synthetic_values(system, n: int) -> dict:
    """Synthetic state at step n: the crank turns uniformly, counters grow."""
    t = n * STEP_NS / 1e9
    theta = OMEGA * t
    v = {"load": 0.75, "time": t}
    for ch in system.channels:
        for f in ch.fields:
            for j, name in enumerate(f.variables):
                v[f"{ch.instance}.{name}"] = math.sin(theta + j) + 2.0
    v.update({"Engine.crank_angle": theta, "Engine.crank_speed": OMEGA, "Engine.cycle": math.floor(theta / (2 * math.pi)),
              "Engine.shaft_power": 1.0e6, "Engine.piston_velocity": math.sin(theta),
              "RingPack.E_fric": 100.0 * t, "RingPack.V_consumed": 1e-9 * t, "RingPack.V_drained": 2e-9 * t,
              "RingPack.V_injected": 3e-9 * t, "RingPack.budget_error": 1e-12,
              "RingPack.ring[1].x_cav": math.nan if n % 7 == 0 else 1e-3})
    for k in system.rings:
        v[f"RingPack.ring[{k}].h_gap"] = 1e-6 * (2 + math.sin(theta) + k)  # the summary's smallest film
        v[f"RingPack.ring[{k}].F_fric_asp"] = 1.0
        v[f"RingPack.ring[{k}].P_fric"] = 2.0
    return v


def record_synthetic(tmp_path, steps=800, finish=True, chunk_kib=8, background=True):
    """Record ``steps`` synthetic steps (2 rings, 3 liner samples) as the master would.

    Returns (system, path of the .mcap, MemoryObserver, CycleObserver, McapRecorder).
    """
    scenario = load_scenario(DEFAULT)
    scenario = with_overrides(scenario, record_path=tmp_path / "synthetic.mcap")
    scenario = replace(scenario, record=replace(scenario.record, chunk_bytes=chunk_kib * 1024))
    system = resolve(scenario, fake_descriptions(tmp_path, rings=2, liner=3))
    cycles = CycleObserver()
    recorder = McapRecorder(scenario.record.path, cycles, background=background)
    memory = MemoryObserver()
    observers = [cycles, recorder, memory]
    for obs in observers:
        obs.wants(system)
    info = RunInfo(system=system, start_ns=0, step_ns=STEP_NS, parameters={"Lubricator.oil_density": 900.0},
                   guids={}, algorithm="gauss-seidel", order=("Engine", "Lubricator", "RingPack"))
    for obs in observers:
        obs.start(info)
    for n in range(steps + 1):
        values = synthetic_values(system, n)
        for obs in observers:
            obs.step(n, n * STEP_NS, values)
    if finish:
        for obs in observers:
            obs.finish(Outcome(status="completed", steps=steps, end_ns=steps * STEP_NS))
    return system, scenario.record.path, memory, cycles, recorder
