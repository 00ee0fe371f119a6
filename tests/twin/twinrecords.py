"""A synthetic run recorded to MCAP exactly as the master drives the recorder (no FMU needed)."""
from __future__ import annotations

import math
from dataclasses import replace

from twinfakes import fake_descriptions
from twinscenarios import DEFAULT
from twin.cycles import CycleObserver
from twin.observers import MemoryObserver, Outcome, RunInfo
from twin.recorder import McapRecorder
from twin.scenario import VarRef, load_scenario, with_overrides
from twin.system import resolve

STEP_NS = 2_000_000       # 2 ms
OMEGA = 10.0              # rad/s: one revolution in ~0.628 s = 314 steps

#: The default scenario for a RingPack without h_gap and regime (an older build): recorded if there.
OLDER = {'"ring[{k}].h_min", "ring[{k}].h_gap",': '"ring[{k}].h_min",',
         '"ring[{k}].regime", "ring[{k}].iterations"]': '"ring[{k}].iterations"]\noptional = ["ring[{k}].h_gap", '
                                                      '"ring[{k}].regime"]'}


def synthetic_values(system, n: int, step_ns: int = STEP_NS) -> dict:
    """Synthetic state at step n: the crank turns uniformly, counters grow."""
    t = n * step_ns / 1e9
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
    for j in range(1, 4):
        v[f"RingPack.liner.y[{j}]"] = 0.5 + 0.25 * (j - 1)         # equally spaced liner heights [m]
    for k in system.rings:
        v[f"RingPack.ring[{k}].h_min"] = 1e-6 * (1 + math.sin(theta) + k)
        v[f"RingPack.ring[{k}].h_gap"] = 1e-6 * (2 + math.sin(theta) + k)  # the summary's smallest film
        if system.variable(VarRef("RingPack", f"ring[{k}].starved")).type == "Boolean":   # a newer FMU
            v[f"RingPack.ring[{k}].starved"] = n % 3 == 0
            v[f"RingPack.ring[{k}].iterations"] = n % 5
            v[f"RingPack.ring[{k}].regime"] = n % 6
        v[f"RingPack.ring[{k}].F_fric_asp"] = 1.0
        v[f"RingPack.ring[{k}].P_fric"] = 2.0
    return v


def record_synthetic(tmp_path, steps=800, finish=True, chunk_kib=8, background=True, liner_fixed=False,
                     newer=False, log_time=None, expected_steps=None, step_ns=STEP_NS, values=synthetic_values,
                     gap=True):
    """Record ``steps`` synthetic steps (2 rings, 3 liner samples) as the master would.

    ``liner_fixed``, ``newer``, ``gap``: the RingPack interface (:func:`twinfakes.interfaces`);
    ``values(system, n, step_ns)``: the state at step n.

    Returns (system, path of the .mcap, MemoryObserver, CycleObserver, McapRecorder).
    """
    path = DEFAULT
    if not gap:     # an older RingPack: the scenario lists h_gap and regime as optional
        text = DEFAULT.read_text()
        for old, new in OLDER.items():
            assert old in text, old
            text = text.replace(old, new)
        path = tmp_path / "scenario_default.toml"
        path.write_text(text)
    scenario = load_scenario(path)
    scenario = with_overrides(scenario, record_path=tmp_path / "synthetic.mcap", log_time=log_time)
    scenario = replace(scenario, record=replace(scenario.record, chunk_bytes=chunk_kib * 1024))
    system = resolve(scenario, fake_descriptions(tmp_path, rings=2, liner=3, liner_fixed=liner_fixed, newer=newer,
                                                 gap=gap))
    cycles = CycleObserver()
    recorder = McapRecorder(scenario.record.path, cycles, background=background)
    memory = MemoryObserver()
    observers = [cycles, recorder, memory]
    for obs in observers:
        obs.wants(system)
    parameters = {"Lubricator.oil_density": 900.0}
    if liner_fixed:
        parameters.update({f"RingPack.liner.y[{j}]": 0.5 + 0.25 * (j - 1) for j in range(1, 4)})
    info = RunInfo(system=system, start_ns=0, step_ns=step_ns, parameters=parameters,
                   guids={}, algorithm="gauss-seidel", order=("Engine", "Lubricator", "RingPack"),
                   expected_steps=expected_steps)
    for obs in observers:
        obs.start(info)
    for n in range(steps + 1):
        state = values(system, n, step_ns)
        for obs in observers:
            obs.step(n, n * step_ns, state)
    if finish:
        for obs in observers:
            obs.finish(Outcome(status="completed", steps=steps, end_ns=steps * step_ns))
    return system, scenario.record.path, memory, cycles, recorder
