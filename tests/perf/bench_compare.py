"""Benchmark (not a test): ``python -m ringpack.bench`` of this tree and of another, alternated.

    git worktree add /tmp/base <commit>
    .venv/bin/python tests/perf/bench_compare.py --base /tmp/base [--rounds 5] [--nx 200]

Each round runs the solver benchmark once (one run after its warm-up) in a
fresh process per tree, the other tree's right after, so both see the same
machine; prints the median ring-steps/s of each (1 ring and the 4-ring pack)
and the median and range of the per-round ratios. The other tree's sources
are put first on ``PYTHONPATH`` (its numba kernels are cached apart by
content).
"""
from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _run(tree: Path, nx: int, step: float) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(tree / "fmu_src")}
    out = subprocess.run([sys.executable, "-m", "ringpack.bench", "--runs", "1", "--nx", str(nx), "--step-deg",
                          str(step)], env=env, cwd=tree, capture_output=True, text=True, check=True).stdout
    rates = {}
    for line in out.splitlines():
        m = re.match(r"(1 ring|\d+ rings)\s+(\d+)", line)
        if m:
            rates[m.group(1)] = float(m.group(2))
    return rates


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, required=True, help="the other tree (e.g. a worktree of the start commit)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--nx", type=int, default=200)
    ap.add_argument("--step-deg", type=float, default=0.5)
    args = ap.parse_args(argv)
    runs = {"base": [], "this": []}
    for i in range(args.rounds):
        for name, tree in (("base", args.base.resolve()), ("this", ROOT)):
            runs[name].append(_run(tree, args.nx, args.step_deg))
        print(f"round {i + 1}: base {runs['base'][-1]}, this {runs['this'][-1]}", flush=True)
    for case in runs["this"][0]:
        b = [r[case] for r in runs["base"]]
        t = [r[case] for r in runs["this"]]
        ratios = [x / y for x, y in zip(t, b)]
        print(f"{case}: base {statistics.median(b):.0f}, this {statistics.median(t):.0f} ring-steps/s; "
              f"ratio {statistics.median(ratios):.2f} (per round {min(ratios):.2f}-{max(ratios):.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
