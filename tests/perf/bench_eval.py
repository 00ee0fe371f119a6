"""Benchmark (not a test): one film evaluation in numba against the C reference, and the C bound.

    .venv/bin/python tests/perf/bench_eval.py [--nx 200] [--runs 7]
    PYTHONPATH=/tmp/base/fmu_src .venv/bin/python tests/perf/bench_eval.py   # another tree's solver
    .venv/bin/python tests/perf/bench_eval.py --callgrind     # instruction counts (runs valgrind)

Samples the film evaluations the 4-ring pack makes over one firing cycle
(:func:`cref.sample_states`: every ring's converged state of every 0.5° step),
checks that the numba kernel (:func:`ringpack.film.evaluate`) and the C
reference (``film_eval.c``) give bit-identical results on all of them, then
times both on the same states, alternated in this process (median of
``--runs`` rounds of CPU time), and the pack itself on the same cycle
(µs per ring-step, evaluations per ring-step). The C bound of a ring-step is
two C evaluations (a converged Newton needs at least two: the residual at the
start and at the root).

With ``--callgrind`` the script runs itself under valgrind's callgrind, each
region once between client requests (``cg_zero``/``cg_dump`` of film_eval.c),
and prints the instruction counts from callgrind's dumps: deterministic,
unlike the times on a shared machine.
"""
from __future__ import annotations

import argparse
import hashlib
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
BUILD = ROOT / "build" / "perf"


def _numba_cache_for_this_source() -> None:
    """Cache the benchmark's own numba loop in a folder named by the solver's sources.

    numba's stock cache of ``evalloop.evaluate_many`` does not notice a change
    in the ringpack kernels it compiles in; a folder per source hash does.
    """
    import importlib.util

    h = hashlib.sha1()
    src = Path(importlib.util.find_spec("ringpack").origin).parent   # the solver this run imports (PYTHONPATH)
    for path in sorted(src.glob("*.py")) + [HERE / "evalloop.py"]:
        h.update(path.read_bytes())
    os.environ.setdefault("NUMBA_CACHE_DIR", str(BUILD / f"numba-{h.hexdigest()[:12]}"))


def _callgrind_counts(prefix: str) -> dict[str, int]:
    """Instruction counts (``summary``) of the callgrind dumps named ``prefix``.* by their ``desc`` trigger."""
    out = {}
    for path in Path(prefix).parent.glob(Path(prefix).name + ".*"):
        name, total = None, None
        with open(path, encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if line.startswith("desc: Trigger: Client Request: "):
                    name = line.split(": ", 3)[3].strip()
                elif line.startswith("summary:") or line.startswith("totals:"):
                    total = int(line.split()[1])
        if name:
            out[name] = total
    return out


def _callgrind(args) -> int:
    """Run this script under callgrind (a warm run first fills the caches) and print the counts."""
    BUILD.mkdir(parents=True, exist_ok=True)
    here = [sys.executable, __file__, "--nx", str(args.nx), "--steps", str(args.steps)]
    subprocess.run(here + ["--runs", "1"], check=True, capture_output=True)   # compile outside valgrind
    prefix = BUILD / f"cg.{os.getpid()}"
    done = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={prefix}.%p"] + here
                          + ["--in-valgrind"], check=True, capture_output=True, text=True)
    n, ring_steps, evals = (float(x) for x in done.stdout.split("counts:")[1].split())
    counts = _callgrind_counts(str(prefix))
    for path in BUILD.glob(prefix.name + ".*"):
        path.unlink()
    c, nb, pk = counts["c"] / n, counts["numba"] / n, counts["pack"] / ring_steps
    print(done.stdout.split("counts:")[0].strip())
    print(f"instructions per evaluation: C {c:.0f}, numba {nb:.0f} (ratio {nb / c:.2f})")
    print(f"instructions per ring-step of the pack: {pk:.0f} ({evals / ring_steps:.2f} evaluations); "
          f"C bound 2 x {c:.0f} = {2 * c:.0f}: {pk / (2 * c):.2f} x the bound")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nx", type=int, default=200)
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--steps", type=int, default=720, help="0.5 deg steps of the sampled run (720 = a cycle)")
    ap.add_argument("--callgrind", action="store_true",
                    help="instruction counts per region, from a run of this script under valgrind's callgrind")
    ap.add_argument("--in-valgrind", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    _numba_cache_for_this_source()
    if args.callgrind:
        return _callgrind(args)
    sys.path.insert(0, str(HERE))
    import numpy as np

    import cref
    import evalloop

    samples = cref.sample_states(nx=args.nx, steps=args.steps)
    c = cref.CReference(cref.build(BUILD))
    rc, rn = c.evaluate_many(samples), evalloop.run(samples)
    same = np.array_equal(rc.view(np.int64), rn.view(np.int64))
    print(f"{samples.n} sampled evaluations at nx = {args.nx}: numba and C "
          f"{'bit-identical' if same else 'DIFFER'}")
    if not same:
        return 1
    pack = evalloop.pack_cycle(args.nx, args.steps)   # compile / warm
    print(f"solver: {Path(sys.modules['ringpack'].__file__).parent}")
    if args.in_valgrind:
        c.lib.cg_zero()
        c.evaluate_many(samples)
        c.lib.cg_dump(b"c")
        c.lib.cg_zero()
        evalloop.run(samples)
        c.lib.cg_dump(b"numba")
        c.lib.cg_zero()
        ring_steps, evals = pack()
        c.lib.cg_dump(b"pack")
        print(f"counts: {samples.n} {ring_steps} {evals}")
        return 0
    tc, tn, tp = [], [], []
    for _ in range(args.runs):
        t0 = time.thread_time()
        c.evaluate_many(samples)
        tc.append((time.thread_time() - t0) / samples.n * 1e6)
        t0 = time.thread_time()
        evalloop.run(samples)
        tn.append((time.thread_time() - t0) / samples.n * 1e6)
        t0 = time.thread_time()
        ring_steps, evals = pack()
        tp.append((time.thread_time() - t0) / ring_steps * 1e6)
    mc, mn, mp = statistics.median(tc), statistics.median(tn), statistics.median(tp)
    ratios = [n / c_ for n, c_ in zip(tn, tc)]
    print(f"one evaluation: C {mc:.2f} us, numba {mn:.2f} us (ratio {mn / mc:.2f}; per round "
          f"{min(ratios):.2f}-{max(ratios):.2f})")
    print(f"pack: {mp:.2f} us per ring-step, {evals / ring_steps:.2f} evaluations per ring-step; "
          f"C bound 2 x {mc:.2f} = {2 * mc:.2f} us: {mp / (2 * mc):.2f} x the bound")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
