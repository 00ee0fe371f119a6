"""``twin bench``: speed of the twin on the default scenario with recording on.

Figures (median over ``--runs`` runs, after one warm-up run that fills the
numba cache and the OS file cache):

- real-time factor = simulated time / wall time of stepping (everything after
  the FMUs are loaded and initialised: stepping, reading and setting values,
  observers, recording, finishing the file); also given over the whole run,
  start-up included (loading the FMUs imports the solver and its numba
  kernels: a fixed cost of about a second, reported on its own);
- share of the wall time outside the ring-pack solver = 1 - (wall time
  inside ``RingPack.fmi2DoStep``) / stepping wall time: the FMU calls of the
  other FMUs, getting and setting values, the master and the recording (the
  parts of it left in the master's process: pipelined, the default, the
  engine and lubricator step in a second process and their doStep columns
  are their own time there, beside the ring pack; ``--single-process``
  measures everything in one process);
- MCAP bytes per simulated engine cycle;
- CPU time of the MCAP writer process per step (JSON encoding, chunking,
  compression, writing: what it needs of the second core to keep up).

Timing is reported, never asserted (tests do not time anything).
"""
from __future__ import annotations

import math
import statistics
import tempfile
from pathlib import Path

__all__ = ["bench", "add_arguments", "run"]


_MEDIANS = ("wall_s", "init_s", "simulated_s", "real_time_factor", "real_time_factor_whole", "writer_cpu_us_per_step",
            "outside_ringpack_share", "mcap_bytes_per_cycle")


def bench(scenario_path: Path, runs: int = 3, cycles: float | None = None, fmu_dir: Path | None = None,
          warmup: bool = True, ringpack: str = "RingPack", parameters: dict | None = None,
          pipeline: bool | None = None, compare: bool = False) -> dict:
    """Run the scenario ``runs`` times (plus a warm-up) with recording; return the figures per run and medians.

    ``compare``: alternate pipelined and single-process runs (one of each per round, so both see
    the same machine) and add the single-process figures under ``"single_process"``.
    """
    from .runner import run_scenario
    from .scenario import load_scenario, with_overrides

    modes = (True, False) if compare else (pipeline,)
    rows: dict = {mode: [] for mode in modes}
    with tempfile.TemporaryDirectory(prefix="twin-bench-") as tmp:
        for i in range(runs + (1 if warmup else 0)):
            for mode in modes:
                scenario = with_overrides(load_scenario(scenario_path), fmu_dir=fmu_dir, cycles=cycles,
                                          record_path=Path(tmp) / f"bench{i}.mcap", parameters=parameters,
                                          pipeline=mode)
                report = run_scenario(scenario, record=True)
                if warmup and i == 0:
                    continue
                r = report.result
                sim = r.steps * r.step_ns / 1e9
                stepping = r.wall_s - r.init_s
                rows[mode].append({
                    "wall_s": r.wall_s, "init_s": r.init_s, "simulated_s": sim, "steps": r.steps,
                    "real_time_factor": sim / stepping,
                    "real_time_factor_whole": sim / r.wall_s,
                    "outside_ringpack_share": 1.0 - r.dostep_s.get(ringpack, 0.0) / stepping,
                    "dostep_share": {k: v / stepping for k, v in r.dostep_s.items()},
                    "mcap_bytes": report.bytes_written,
                    "revolutions": r.revolutions,
                    "mcap_bytes_per_cycle": report.bytes_written / r.revolutions,
                    "writer_cpu_us_per_step": (math.nan if report.writer_cpu_s is None
                                               else report.writer_cpu_s / r.steps * 1e6),
                    "pipelined": r.pipelined,
                })

    def summary(found):
        return {"runs": found, "median": {k: statistics.median(row[k] for row in found) for k in _MEDIANS}}

    out = summary(rows[modes[0]])
    if compare:
        out["single_process"] = summary(rows[False])
    return out


def add_arguments(parser):
    from .runner import DEFAULT_SCENARIO

    parser.add_argument("scenario", nargs="?", type=Path, default=DEFAULT_SCENARIO,
                        help="scenario TOML (default: the default scenario)")
    parser.add_argument("--runs", type=int, default=3, help="timed runs (median reported), default 3")
    parser.add_argument("--cycles", type=float, default=None, help="run length [revolutions] (default: scenario's)")
    parser.add_argument("--fmu-dir", type=Path, default=None, help="folder with the built FMUs")
    parser.add_argument("--no-warmup", action="store_true", help="time the first run too")
    parser.add_argument("--single-process", action="store_true",
                        help="step every FMU in the master's process (default: the scenario's run.pipeline)")
    parser.add_argument("--compare", action="store_true",
                        help="alternate pipelined and single-process runs and print both and their ratio")
    parser.add_argument("--set", action="append", metavar="INSTANCE.PARAM=VALUE", default=[],
                        help="override an FMU parameter (repeatable)")
    return parser


def _report(out: dict) -> None:
    from .table import format_table

    rows = out["runs"]
    names = sorted(rows[0]["dostep_share"])
    print(format_table(
        ["run", "wall [s]", "start-up [s]", "simulated [s]", "steps", "RTF stepping", "RTF whole",
         "outside RingPack [%]"] + [f"{n} doStep [%]" for n in names] + ["MCAP [KiB/cycle]"],
        [[i + 1, f"{r['wall_s']:.2f}", f"{r['init_s']:.2f}", f"{r['simulated_s']:.3f}", r["steps"],
          f"{r['real_time_factor']:.2f}", f"{r['real_time_factor_whole']:.2f}",
          f"{100 * r['outside_ringpack_share']:.1f}"] + [f"{100 * r['dostep_share'][n]:.1f}" for n in names]
         + [f"{r['mcap_bytes_per_cycle'] / 1024:.1f}"] for i, r in enumerate(rows)]))
    m = out["median"]
    mode = ("pipelined: the FMUs ahead of the ring pack stepped in a second process" if rows[0]["pipelined"]
            else "all FMUs stepped in one process")
    print(f"\n{mode}; median of {len(rows)}: real-time factor {m['real_time_factor']:.2f} while stepping "
          f"({m['real_time_factor_whole']:.2f} with the {m['init_s']:.2f} s start-up), "
          f"{100 * m['outside_ringpack_share']:.1f} % of the wall time outside the ring-pack solver's doStep, "
          f"{m['mcap_bytes_per_cycle'] / 1024:.1f} KiB of MCAP per simulated cycle, "
          + (f"MCAP writer process {m['writer_cpu_us_per_step']:.0f} us CPU per step\n"
             if math.isfinite(m["writer_cpu_us_per_step"]) else "recorded in the master's process\n"))


def run(args) -> int:
    from .cli import parse_sets

    out = bench(args.scenario, runs=args.runs, cycles=args.cycles, fmu_dir=args.fmu_dir, warmup=not args.no_warmup,
                parameters=parse_sets(args.set), pipeline=False if args.single_process else None,
                compare=args.compare)
    _report(out)
    if args.compare:
        single = out["single_process"]
        _report(single)
        a, b = out["median"], single["median"]
        ratios = [p["real_time_factor"] / q["real_time_factor"] for p, q in zip(out["runs"], single["runs"])]
        print(f"pipelined / single-process real-time factor: {a['real_time_factor'] / b['real_time_factor']:.2f} "
              f"(ratio of the medians; per round {statistics.median(ratios):.2f} median, "
              f"{min(ratios):.2f}-{max(ratios):.2f})")
    return 0
