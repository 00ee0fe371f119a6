"""Benchmark (not a test): wall time per revolution of the engine-driven 4-ring pack, per film, alternated.

    .venv/bin/python tests/perf/film_cost.py --cases mass_conserving,dead_centre_step=0.0625 reynolds
    git worktree add /tmp/base <commit>
    .venv/bin/python tests/perf/film_cost.py --base /tmp/base --cases mass_conserving,dead_centre_step=0.0625

The 4T50ME-X engine model at 75 % load drives the pack of ``models/4t50mex_pack4.toml`` (its own
numerics but for the case's ``[numerics]`` fields, angles in degrees) every 1°, sub-stepped as RingPack.fmu
does (``tests/soak/test_step_convergence.py``). Each case is ``FILM[,KEY=VALUE...]``. Each round runs every
case once in a fresh process, and with ``--base`` the same case of the other tree right after it (its
sources first on ``PYTHONPATH``, its numba kernels cached apart by content), so that all see the same
machine. Printed: the seconds for revolutions 2 to N of each run (the first compiles and starts from the
initial film), the median over the rounds, the ratios of the medians, and the friction per revolution of
each tree (that both trees computed the same run).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _one(case: str, revolutions: int) -> dict:
    """Run one case here (the tree on ``sys.path``): the seconds and friction energy [J] per revolution."""
    import dataclasses

    import test_step_convergence as sc
    from enginemodel.engine import EngineSimulator
    from enginemodel.parameters import load_engine_params
    from fmi_support.substep import substep_count
    from ringpack import PackSimulator, load_model

    film, *fields = case.split(",")
    numerics = {k: sc._numerics_value(k, float(v)) for k, v in (f.split("=", 1) for f in fields)}
    model = load_model(sc.MODELS / "4t50mex_pack4.toml")
    model = dataclasses.replace(model, numerics=dataclasses.replace(model.numerics, film=film, **numerics))
    eng = EngineSimulator(load_engine_params(sc.MODELS / "engine_4t50mex.toml"))
    sim = PackSimulator(model)
    h = math.radians(sc.COMM_DEG) / abs(eng.outputs().crank_speed)
    seconds, energy = [], []
    for _ in range(revolutions):
        t0 = time.perf_counter()
        e0 = sim.outputs().E_fric
        for _ in range(int(round(360.0 / sc.COMM_DEG))):
            o = eng.outputs()
            n = substep_count(o.crank_speed, h, model.numerics.max_step_angle, model.numerics.max_step_time)
            sim.advance_substeps(sc._engine_inputs(o, model, h), h, n)
            eng.step(0.75, h)
        seconds.append(time.perf_counter() - t0)
        energy.append(sim.outputs().E_fric - e0)
    return {"seconds": seconds, "energy": energy}


def _run(tree: Path, case: str, revolutions: int) -> dict:
    """:func:`_one` in a fresh process with ``tree``'s sources."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(str(tree / p) for p in ("fmu_src", "tests/soak"))}
    out = subprocess.run([sys.executable, __file__, "--one", case, "--revolutions", str(revolutions)], env=env,
                         cwd=tree, capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=["mass_conserving,dead_centre_step=0.0625", "reynolds"],
                    help="FILM[,KEY=VALUE...] ([numerics] fields, angles in degrees)")
    ap.add_argument("--base", type=Path, default=None, help="another tree, each case alternated with it")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--revolutions", type=int, default=6)
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one is not None:
        print(json.dumps(_one(args.one, args.revolutions)))
        return 0
    trees = [("this", ROOT)] + ([("base", args.base.resolve())] if args.base else [])
    totals: dict[tuple[str, str], list[float]] = {}
    energy: dict[tuple[str, str], list[float]] = {}
    for i in range(args.rounds):
        for case in args.cases:
            for name, tree in trees:
                r = _run(tree, case, args.revolutions)
                totals.setdefault((name, case), []).append(sum(r["seconds"][1:]))
                energy[(name, case)] = r["energy"]
                print(f"round {i + 1}, {name}, {case}: revolutions 2-{args.revolutions} "
                      f"{sum(r['seconds'][1:]):.2f} s ({' '.join(f'{s:.2f}' for s in r['seconds'][1:])})",
                      flush=True)
    medians = {key: statistics.median(v) for key, v in totals.items()}
    first = medians[("this", args.cases[0])]
    for (name, case), m in medians.items():
        print(f"{name}, {case}: median {m:.2f} s for revolutions 2-{args.revolutions}, "
              f"{m / first:.2f} times this tree's {args.cases[0]}; friction per revolution "
              + " ".join(f"{e:.2f}" for e in energy[(name, case)]) + " J")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
