"""How long Ch.5's periodic-state point must run in (not a test; prints one line per run-in).

``python tests/perf/ch5_runin.py 48 96 192 384 576`` runs the periodic-state point of
``models/studies/ch5-maps.toml`` at r 100 mm, I 0.25, Xh0 0.6 (the study's own settings: the
Engine model's pressure at 50 % load, 96.7 RPM, 0.5° steps, ``thesis_mode`` off, the lubricator
feeding) after each given number of cycles run in, and prints the 3 measured cycles' F_asp,mean,
F_asp over the contact steps, its peak, Q_lost, the oil in the model and the smallest film (about
0.17 s per cycle). docs/physics.md ("The oil under the rings") quotes its output.
"""
from __future__ import annotations

import argparse
import dataclasses
import time

from twin.study import plan
from twin.studies.points import run_point
from twin.studies.spec import load_study


def periodic_task(radius: float = 0.1, quill: float = 0.25):
    """The study's periodic-state point task at ``radius`` [m] and quill height ``quill`` [-]."""
    tasks = [t for t, _ in plan(load_study("ch5-maps"))]
    found = [t for t in tasks if t.variant == "" and t.point.get("state") == "periodic"
             and t.point.get("lubricator", "on") != "off" and abs(t.point["ring[1].radius"] - radius) < 1e-9
             and abs(t.point["quill.position"] - quill) < 1e-9]
    if len(found) != 1:
        raise SystemExit(f"no single periodic point at r {radius} m, I {quill} in models/studies/ch5-maps.toml")
    return found[0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runin", type=int, nargs="+", help="cycles run in before the 3 measured")
    args = ap.parse_args(argv)
    base = periodic_task()
    for n in args.runin:
        task = dataclasses.replace(base, settings={**base.settings, "runin_cycles": n}, traces=None)
        t0 = time.perf_counter()
        row, _ = run_point(task)
        if row["status"] != "ok":
            print(f"run-in {n}: {row['message']}")
            return 1
        print(f"run-in {n:4d}: F_asp,mean {row['F_asp_mean_N']:.3f} N, over contact steps {row['F_asp_contact_N']:.2f} N, "
              f"peak {row['F_asp_peak_N']:.1f} N, Q_lost {row['Q_lost_cm3']:.4f} cm3, oil in the model "
              f"{row['Q_oil_cm3']:.3f} cm3, h_min {row['h_min_um']:.4f} um ({time.perf_counter() - t0:.1f} s)", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
