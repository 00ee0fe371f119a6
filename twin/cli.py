"""twin: the command line of the engine-lubricator-ring-pack digital twin.

Subcommands: build, run, replay, check, bench, export, sweep (each with --help).
Errors print one line on stderr and set the exit status: 1 for a failed run or
bad input, 2 for bad usage, 130 when interrupted.
"""
from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

__all__ = ["main", "parse_sets"]


def parse_sets(items: list[str] | None) -> dict[str, dict[str, object]]:
    """``["RingPack.nx=120", "Engine.astern=true"]`` -> ``{"RingPack": {"nx": 120}, ...}``.

    Values are read as TOML values (numbers, true/false, quoted strings); a
    bare word is taken as a string.
    """
    out: dict[str, dict[str, object]] = {}
    for item in items or []:
        ref, eq, text = item.partition("=")
        instance, dot, name = ref.strip().partition(".")
        if not eq or not dot or not name:
            raise ValueError(f"--set expects Instance.parameter=value, got {item!r}")
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        out.setdefault(instance, {})[name] = value
    return out


def _scenario_args(p: argparse.ArgumentParser, optional: bool = True) -> None:
    from .runner import DEFAULT_SCENARIO

    if optional:
        p.add_argument("scenario", nargs="?", type=Path, default=DEFAULT_SCENARIO,
                       help=f"scenario TOML (default: {DEFAULT_SCENARIO.relative_to(DEFAULT_SCENARIO.parents[1])})")
    else:
        p.add_argument("scenario", type=Path, help="scenario TOML")
    p.add_argument("--fmu-dir", type=Path, default=None,
                   help="folder with the built FMUs (default: the scenario's fmu files, build/fmus)")
    p.add_argument("--set", action="append", metavar="INSTANCE.PARAM=VALUE", default=[],
                   help="override an FMU parameter (repeatable), e.g. --set RingPack.nx=120")
    p.add_argument("--cycles", type=float, default=None, help="run length in engine revolutions")
    p.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"), default=None,
                   help="coupling order (default: the scenario's)")


def load_with_overrides(args, record_path: Path | None = None):
    """The scenario named on the command line, with --fmu-dir/--set/--cycles/--algorithm applied."""
    from .scenario import load_scenario, with_overrides

    scenario = load_scenario(args.scenario)
    pipeline = False if getattr(args, "single_process", False) else None
    return with_overrides(scenario, parameters=parse_sets(args.set), fmu_dir=args.fmu_dir,
                          cycles=args.cycles, algorithm=args.algorithm, record_path=record_path,
                          pipeline=pipeline, log_time=getattr(args, "log_time", None))


def _run(args) -> int:
    from .errors import FMUError, RecordingError, ScenarioError
    from .runner import TwinRun, check_output
    from .table import cycle_table

    scenario = load_with_overrides(args, record_path=args.out)
    record = not args.no_record
    if record:
        check_output(scenario.record.path, overwrite=args.force)
    from .runner import MAX_STEPS

    args.max_steps = MAX_STEPS if args.max_steps is None else args.max_steps
    if args.max_steps < 0:
        raise ValueError(f"--max-steps must be >= 0 (0: no limit), got {args.max_steps}")
    run = TwinRun(scenario, record=record, progress=not args.no_progress, max_steps=args.max_steps)
    try:
        report = run.run()
    except (KeyboardInterrupt, FMUError, ScenarioError, RecordingError) as exc:
        if run.cycles.rows:                 # what was simulated before it stopped
            print(cycle_table(run.cycles.rows))
        interrupted = isinstance(exc, KeyboardInterrupt)
        print(f"twin run: {'interrupted' if interrupted else exc}", file=sys.stderr)
        if run.recording is not None and not isinstance(exc, RecordingError):
            print(f"twin run: recording finished: {run.recording}", file=sys.stderr)
        return 130 if interrupted else 1
    r = report.result
    print(cycle_table(report.cycles))
    sim = r.steps * r.step_ns * 1e-9
    stepping = max(r.wall_s - r.init_s, 1e-9)
    print(f"\n{r.steps} steps of {r.step_ns * 1e-6:.4f} ms, {sim:.3f} s simulated in {r.wall_s:.2f} s "
          f"({r.init_s:.2f} s start-up); real-time factor {sim / stepping:.2f} while stepping"
          + ("; pipelined (a second process ran the FMUs ahead of the ring pack)" if r.pipelined else ""))
    if report.path is not None:
        print(f"recording: {report.path} ({report.bytes_written / 1024:.0f} KiB)")
    return 0


def _replay(args) -> int:
    from .replay import replay_file

    result = replay_file(args.file, plot=args.plot, csv=args.csv, recover_to=args.recover,
                         layout=args.foxglove_layout, progress=not args.no_progress)
    if result.recovered is not None:
        print(f"recovered {result.recovered} messages from {args.file} into {args.recover}")
    print(result.summary)
    if result.csv is not None:
        print(f"\nCSV: {len(result.csv)} files in {args.csv}")
    if result.plots is not None:
        print(f"plots: {', '.join(str(f) for f in result.plots) or 'none (channels missing)'}")
    if result.layout is not None:
        print(f"Foxglove layout: {result.layout} (Foxglove: Layouts > Import from file)")
    return 0


def _delegate(module: str):
    """(add_arguments, run) of a subcommand module, imported only when it is used."""
    import importlib

    def add(p):
        try:
            mod = importlib.import_module(f"twin.{module}")
        except ImportError as exc:
            p.set_defaults(_missing=f"twin {module}: not available ({exc})")
            return
        mod.add_arguments(p)
        p.set_defaults(_func=mod.run)

    return add


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="twin", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser("build", help="build Engine.fmu, Lubricator.fmu, RingPack.fmu into build/fmus/",
                       description="Build the three FMUs (pythonfmu) into build/fmus/.")
    _delegate("build")(p)

    p = sub.add_parser("run", help="run a scenario and record it to runs/<name>.mcap",
                       description="Run a twin scenario (default: 4T50ME-X, 75 % then 50 % load), "
                                   "record every channel to MCAP and print the per-cycle summary.")
    _scenario_args(p)
    p.add_argument("--out", type=Path, default=None, help="MCAP file (default: the scenario's, runs/<name>.mcap)")
    p.add_argument("--force", action="store_true",
                   help="overwrite the MCAP file if it exists and is an MCAP recording (default: refuse)")
    p.add_argument("--no-record", action="store_true", help="do not write an MCAP file")
    p.add_argument("--log-time", choices=("simulation", "wall"), default=None,
                   help="MCAP log_time: simulation time since the start (default: the scenario's record.log_time), "
                        "or that plus the wall-clock start, so that players show dates")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--max-steps", type=int, default=None, metavar="N",
                   help="refuse a run estimated to take more than N steps (default 20,000,000; 0: no limit)")
    p.add_argument("--single-process", action="store_true",
                   help="step every FMU in this process (default: the scenario's run.pipeline, on: the "
                        "engine and lubricator run ahead in a second process; the results are the same)")
    p.set_defaults(_func=_run)

    p = sub.add_parser("replay", help="summarise, plot or export a recorded run",
                       description="Read a run file (also one truncated by a killed run), print its summary; "
                                   "optionally write PNG plots and CSV files, or recover it into a valid file.")
    p.add_argument("file", type=Path, help="the .mcap file")
    p.add_argument("--plot", type=Path, metavar="DIR", default=None,
                   help="write films.png, friction.png, liner_film.png, consumption.png, oil_balance.png into DIR")
    p.add_argument("--csv", type=Path, metavar="DIR", default=None, help="write one CSV per topic into DIR")
    p.add_argument("--recover", type=Path, metavar="OUT", default=None,
                   help="rewrite the readable part of FILE into a valid MCAP file OUT")
    p.add_argument("--foxglove-layout", action="store_true",
                   help="write a Foxglove layout for this recording next to it (FILE.foxglove-layout.json)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(_func=_replay)

    p = sub.add_parser("check", help="run the FMU compliance checks on the built FMUs",
                       description="FMU compliance checks (modelDescription, fmpy validation, ...).")
    _delegate("check")(p)

    p = sub.add_parser("bench", help="benchmark the default scenario with recording on",
                       description="Real-time factor, share of wall time outside the ring-pack solver, "
                                   "MCAP bytes per simulated cycle; median over runs.")
    _delegate("bench")(p)

    p = sub.add_parser("export", help="export a scenario as an SSP 1.0 archive (--ssp OUT.ssp)",
                       description="Write the system (three FMUs, parameters, connections) as an SSP 1.0 "
                                   "archive that libcosim (libcosimpy) can run.")
    _delegate("ssp")(p)

    p = sub.add_parser("sweep", help="parameter sweep of short runs on Dask (CSV + heat map)",
                       description="Grid of parameter values, one short run each, on a local Dask cluster "
                                   "or an existing scheduler; results as CSV and heat-map PNGs.")
    _delegate("sweep")(p)

    p = sub.add_parser("study", help="the thesis's studies regenerated, with the published results side by side",
                       description="twin study list | run NAME... | all: each study of models/studies/ on Dask, "
                                   "points.csv, figures and report.md per study (validation.md with all).")
    _delegate("study")(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``twin`` console script and ``python -m twin``."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "_missing", None):
        print(args._missing, file=sys.stderr)
        return 2
    from .errors import FMUError, RecordingError, ScenarioError

    try:
        return int(args._func(args) or 0)
    except (ScenarioError, RecordingError, FMUError, ValueError) as exc:
        print(f"twin {args.command}: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:          # `twin replay ... | head`: stop quietly
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as exc:           # a file that cannot be read or written: name it, no traceback
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"twin {args.command}: {where}{exc.strerror or exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"twin {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
