"""Benchmark: ring-steps per second of the pack simulator (``python -m ringpack.bench``).

Not a test: prints medians of repeated runs on this machine. One ring and the
4-ring 4T50ME-X pack, nx = 200, 0.5° steps (each one internal step, as
:func:`ringpack.simulate` takes them; the pack file's own ``switch_step``, the
changes between starved and fed located), one cycle of a firing cycle per
run (the synthetic pressure of :func:`firing_pressure`), after a warm-up run
that also fills the numba cache. Ring-steps count the steps of the run (720
per cycle at 0.5°); the steps refined near and just after the dead centres
(``numerics.dead_centre_window``, ``numerics.reversal_window``) are inside them.
``--gas network`` runs the pack with its gas network (``[gas] model``), which
steps the table a row at a time (:meth:`ringpack.pack.PackSimulator.run_rows`).
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import os
import statistics
import time
from pathlib import Path

import numpy as np

from .model_io import load_model
from .model_overrides import apply_overrides
from .simulation import simulate

DEFAULT_MODEL = Path(__file__).resolve().parents[2] / "models" / "4t50mex_pack4.toml"


def firing_pressure(theta: float) -> float:
    """Synthetic cylinder pressure: 2.5 bar plus a 14 MPa peak 6° after TDC. [Pa]"""
    t = math.remainder(theta - 0.1, 2.0 * math.pi)
    return 2.5e5 + 1.4e7 * math.exp(-(t / 0.35) ** 2)


def measure(model, runs: int, cycles: float, rpm: float, step_deg: float) -> dict:
    """Median wall time of ``runs`` simulations and the derived rates."""
    simulate(model, 0.1, rpm, pressure=firing_pressure, step_deg=step_deg)  # warm-up / compile
    times, iters = [], []
    for _ in range(runs):
        t0 = time.perf_counter()
        r = simulate(model, cycles, rpm, pressure=firing_pressure, step_deg=step_deg)
        times.append(time.perf_counter() - t0)
        iters.append(float(np.mean(r.ring["iterations"])))
    n_steps = len(r.time)
    med = statistics.median(times)
    return {"rings": model.n_rings, "steps": n_steps, "median_s": med,
            "ring_steps_per_s": n_steps * model.n_rings / med, "cycle_s": med / cycles,
            "mean_iterations": statistics.mean(iters), "min_s": min(times), "max_s": max(times)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ringpack.bench", description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=str(DEFAULT_MODEL), help="pack model TOML (default: %(default)s)")
    ap.add_argument("--runs", type=int, default=5, help="repetitions, median reported (>= 5)")
    ap.add_argument("--nx", type=int, default=200)
    ap.add_argument("--step-deg", type=float, default=0.5)
    ap.add_argument("--rpm", type=float, default=96.7)
    ap.add_argument("--cycles", type=float, default=1.0)
    ap.add_argument("--dead-centre-window-deg", type=float, default=None,
                    help="numerics.dead_centre_window [deg] (default: the model's; 0: no refined steps near the "
                         "dead centres, one internal step per step)")
    ap.add_argument("--reversal-window-deg", type=float, default=None,
                    help="numerics.reversal_window [deg] (default: the model's; 0: no refined steps just after the "
                         "dead centres)")
    ap.add_argument("--gas", choices=("fractions", "network"), default=None,
                    help="[gas] model (default: the model's)")
    args = ap.parse_args(argv)
    pack = apply_overrides(load_model(args.model), {"nx": args.nx})
    if args.gas is not None:
        pack = dataclasses.replace(pack, gas=dataclasses.replace(pack.gas, model=args.gas))
    windows = {name: math.radians(deg) for name, deg in (("dead_centre_window", args.dead_centre_window_deg),
                                                        ("reversal_window", args.reversal_window_deg))
               if deg is not None}
    if windows:
        pack = dataclasses.replace(pack, numerics=dataclasses.replace(pack.numerics, **windows))
    single = dataclasses.replace(pack, rings=pack.rings[:1])
    print(f"ringpack benchmark: {os.cpu_count()} cores, nx = {args.nx}, step {args.step_deg} deg "
          f"(refined to {math.degrees(pack.numerics.dead_centre_step):g} deg within "
          f"{math.degrees(pack.numerics.dead_centre_window):g} deg of a dead centre, to "
          f"{math.degrees(pack.numerics.reversal_step):g} deg within {math.degrees(pack.numerics.reversal_window):g} "
          f"deg after it; changes between starved and fed located to "
          f"{math.degrees(pack.numerics.switch_step):g} deg, 0: off), "
          f"{args.rpm} RPM, {args.cycles} cycle(s) per run, median of {args.runs} runs, gas {pack.gas.model}")
    print(f"{'case':<10}{'ring-steps/s':>14}{'s/cycle':>10}{'median s':>10}{'min s':>8}{'max s':>8}{'iter/step':>11}")
    for name, model in (("1 ring", single), (f"{pack.n_rings} rings", pack)):
        m = measure(model, max(args.runs, 1), args.cycles, args.rpm, args.step_deg)
        print(f"{name:<10}{m['ring_steps_per_s']:>14.0f}{m['cycle_s']:>10.3f}{m['median_s']:>10.3f}"
              f"{m['min_s']:>8.3f}{m['max_s']:>8.3f}{m['mean_iterations']:>11.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
