"""Sensitivity of the gas network's results to its assumed parameters (not a test; prints a table).

``python tests/perf/gas_sensitivity.py`` runs the 4T50ME-X 4-ring pack
(``models/4t50mex_pack4.toml``) with ``[gas] model = "network"`` under the
engine model at a constant load (``models/engine_4t50mex.toml``, steady from
its ``initial_load``), 1° steps, for ``--revolutions`` revolutions, and prints
per row: the blow-by of the last revolution [g], its mean [l/min at 0 °C,
101.325 kPa], the reverse flow through the top ring's gap in that revolution
[g], the land pressures' peaks [bar] and the crank angle over which each ring
was collapsed in it [deg]. One parameter is varied at a time from the pack file's values
(end gap of every ring, discharge coefficient, land clearance), then the load.
docs/physics.md ("The gas between the rings") quotes its output.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

import numpy as np

from enginemodel.engine import EngineSimulator
from enginemodel.parameters import load_engine_params
from ringpack import PackInputs, PackSimulator, load_model
from ringpack.gasnetwork import RHO_NORMAL

MODELS = Path(__file__).resolve().parents[2] / "models"


def run(model, load: float, revolutions: int, step_deg: float = 1.0) -> dict:
    params = dataclasses.replace(load_engine_params(MODELS / "engine_4t50mex.toml"), initial_load=load)
    eng = EngineSimulator(params)
    sim = PackSimulator(model)
    omega = abs(eng.outputs().crank_speed)
    per_rev = round(360.0 / step_deg)
    dt = math.radians(step_deg) / omega
    n = per_rev * revolutions
    peaks = np.zeros(model.n_rings - 1)
    collapsed = np.zeros(model.n_rings, dtype=int)
    rev0 = 0.0
    for i in range(n):
        o = eng.outputs()
        out = sim.step(PackInputs(o.crank_angle, o.crank_speed, o.p_cyl, o.p_scav, o.T_liner_top,
                                  o.T_liner_bottom), dt)
        eng.step(load, dt)
        g = sim.gas_outputs()
        if i == n - per_rev - 1:
            rev0 = g["m_reverse_top"]
        if i >= n - per_rev:
            peaks = np.maximum(peaks, g["p_land"])
            collapsed += [r.regime == 4 for r in out.rings]
    cycle = g["m_blowby_cycle"]
    return {"blowby_g": cycle * 1e3, "Q_lmin": cycle * omega / (2 * math.pi) / RHO_NORMAL * 6e4,
            "reverse_g": (g["m_reverse_top"] - rev0) * 1e3, "peaks_bar": peaks / 1e5, "collapsed": collapsed * step_deg,
            "rpm": omega * 30 / math.pi, "mass_error": g["mass_error"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--revolutions", type=int, default=3)
    ap.add_argument("--steps", action="store_true",
                    help="instead: the pack file's case at 75 %% load at crank steps of 2, 1, 0.5 and 0.25 deg")
    args = ap.parse_args(argv)
    base = load_model(MODELS / "4t50mex_pack4.toml")
    base = dataclasses.replace(base, gas=dataclasses.replace(base.gas, model="network"))

    def gaps(g):
        return dataclasses.replace(base, rings=tuple(dataclasses.replace(r, end_gap=g) for r in base.rings))

    def gas(**kw):
        return dataclasses.replace(base, gas=dataclasses.replace(base.gas, **kw))

    cases = [("pack file (gap 2 mm, Cd 0.65, c 0.5 mm)", base, 0.75),
             ("end gap 1 mm", gaps(1e-3), 0.75), ("end gap 4 mm", gaps(4e-3), 0.75),
             ("Cd 0.5", gas(discharge_coefficient=0.5), 0.75), ("Cd 0.8", gas(discharge_coefficient=0.8), 0.75),
             ("land clearance 0.25 mm", gas(land_clearance=0.25e-3), 0.75),
             ("land clearance 1 mm", gas(land_clearance=1e-3), 0.75),
             ("load 25 %", base, 0.25), ("load 50 %", base, 0.5), ("load 100 %", base, 1.0)]
    if args.steps:
        cases = [(f"step {d:g} deg", base, 0.75, d) for d in (2.0, 1.0, 0.5, 0.25)]
    else:
        cases = [(name, model, load, 1.0) for name, model, load in cases]
    print(f"| case | load | rpm | blow-by [g/cycle] | blow-by [l/min normal] | reverse, top gap [g/cycle] | "
          f"land peaks [bar] | collapsed [deg] per ring | gas budget |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, model, load, step in cases:
        r = run(model, load, args.revolutions, step)
        print(f"| {name} | {load:.0%} | {r['rpm']:.1f} | {r['blowby_g']:.3f} | {r['Q_lmin']:.1f} | "
              f"{r['reverse_g']:.3f} | {' / '.join(f'{p:.1f}' for p in r['peaks_bar'])} | "
              f"{' / '.join(f'{c:g}' for c in r['collapsed'])} | {r['mass_error']:.1e} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
