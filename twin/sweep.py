"""``twin sweep``: parameter maps from many short twin runs on Dask.

A sweep is the full grid of the values given with ``--param`` (e.g. ring
curvature x quill position, as the thesis's Figs. 5.3-5.5). Each grid point
is one short run of the scenario (a few cycles, no recording) in a Dask task;
a local cluster (one single-threaded worker process per core) is started
unless ``--scheduler ADDRESS`` names an existing ``dask.distributed``
scheduler, whose workers must see the same scenario and FMU paths (a shared
file system). Whatever answers at that address runs the tasks and sends back
pickled results, so use a private network or ``tls://`` (docs/security.md).
A failed point is kept in the table with its error message.

Each point reports the per-cycle summary (see :mod:`twin.cycles`) of its last
whole cycle. Results: ``sweep.csv`` and one heat map per metric
(``<metric>.png``) over the first two swept parameters, axes with the FMU's
units.

Before Dask starts, :func:`check_params` checks every swept name and value
against the FMUs (a misspelled parameter is one line, not a map of failed
points); a sweep whose every point failed writes its table (with the reasons)
but no maps.
"""
from __future__ import annotations

import csv
import itertools
import math
import sys
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .errors import ScenarioError
from .files import atomic_output

__all__ = ["parse_values", "grid", "check_params", "axis_label", "run_point", "dask_client", "run_tasks", "run_sweep",
           "heat_maps", "add_arguments", "run"]

DEFAULT_METRICS = ("consumption", "E_fric", "film_min", "asperity_share")


def parse_values(text: str) -> tuple[str, list[float]]:
    """``"RingPack.ring[1].radius=0.1:0.3:5"`` (start:stop:count) or ``"...=0.1,0.2"``.

    Returns the ``Instance.parameter`` name and the values.
    """
    name, eq, spec = text.partition("=")
    if not eq or "." not in name:
        raise ValueError(f"--param expects Instance.parameter=start:stop:count or =v1,v2,..., got {text!r}")
    try:
        if ":" in spec:
            start, stop, count = spec.split(":")
            values = list(np.linspace(float(start), float(stop), int(count)))
        else:
            values = [float(v) for v in spec.split(",")]
    except ValueError:
        raise ValueError(f"--param {name}: cannot read values from {spec!r}") from None
    if not values:
        raise ValueError(f"--param {name}: no values")
    return name.strip(), [float(v) for v in values]


def check_params(scenario_path: Path, params: list[tuple[str, list[float]]], fmu_dir: Path | None = None,
                 cycles: float | None = None) -> tuple[list[tuple[str, list]], dict[str, str]]:
    """Check every swept parameter and value against the FMUs, as each run would; before any run starts.

    Returns the parameters with values of the FMU's type (an Integer parameter
    gets ints) and ``{name: unit}``.

    Raises
    ------
    ScenarioError
        Naming ``--param Instance.name``: no such FMU instance or parameter, the
        wrong type, or a value outside the FMU's [min, max].
    """
    import fmpy

    from .scenario import load_scenario, with_overrides
    from .system import resolve

    base = with_overrides(load_scenario(scenario_path), fmu_dir=fmu_dir, cycles=cycles)
    system = resolve(base)
    descriptions = {name: fmpy.read_model_description(str(info.path)) for name, info in system.fmus.items()}
    typed, units = [], {}
    for ref, values in params:
        instance, _, name = ref.partition(".")
        info = system.fmus.get(instance)
        var = info.variables.get(name) if info is not None else None
        if var is not None and var.type == "Integer":
            if not all(float(v).is_integer() for v in values):
                raise ScenarioError(f"--param {ref}: {ref} is Integer, got {values}")
            values = [int(v) for v in values]
        for value in values:
            resolve(with_overrides(base, parameters={instance: {name: value}}, option="--param"), descriptions)
        typed.append((ref, values))
        units[ref] = var.unit if var is not None and var.unit else "-"
    return typed, units


def grid(params: list[tuple[str, list[float]]]) -> list[dict[str, float]]:
    """All combinations, the last parameter varying fastest."""
    names = [n for n, _ in params]
    return [dict(zip(names, combo)) for combo in itertools.product(*[v for _, v in params])]


def run_point(scenario_path: str, point: dict[str, float], fmu_dir: str | None, cycles: float | None,
              algorithm: str | None = None) -> dict:
    """One grid point: run the scenario with ``point``'s parameters; return the last whole cycle's row."""
    from .runner import run_scenario
    from .scenario import load_scenario, with_overrides

    overrides: dict[str, dict[str, object]] = {}
    for ref, value in point.items():
        instance, _, name = ref.partition(".")
        overrides.setdefault(instance, {})[name] = value
    row: dict = dict(point)
    try:
        scenario = with_overrides(load_scenario(scenario_path), parameters=overrides,
                                  fmu_dir=Path(fmu_dir) if fmu_dir else None, cycles=cycles, algorithm=algorithm)
        report = run_scenario(scenario, record=False)
        whole = [r for r in report.cycles if r["complete"]] or report.cycles
        row.update({k: v for k, v in whole[-1].items()} if whole else {})
        row.update(status="ok", message="", wall_s=report.result.wall_s)
    except Exception as exc:   # keep the point, with the reason, instead of losing the sweep
        row.update(status="failed", message=f"{type(exc).__name__}: {exc}")
    return row


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None, tasks: int = 1):
    """A ``dask.distributed`` client: on ``scheduler`` if given, else on a local cluster.

    The local cluster has ``workers`` single-threaded worker processes (default:
    one per core, at most ``tasks``); both are closed on exit.
    """
    from dask.distributed import Client, LocalCluster

    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        import os

        n = workers or max(1, min(tasks, os.cpu_count() or 1))
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_tasks(client, func, calls: list[tuple], progress: bool = True, desc: str = "sweep", unit: str = "run",
              key: str = "twin-point", on_result=None, on_error=None) -> list:
    """``func(*call)`` for every call as Dask tasks; results in ``calls`` order, with a progress bar.

    ``on_result(i, result)`` is called as each task finishes (in completion
    order); a task that raises (e.g. a lost worker) gives ``on_error(i, exc)``
    as its result, or re-raises if ``on_error`` is None.
    """
    from dask.distributed import as_completed
    from tqdm import tqdm

    futures = [client.submit(func, *call, pure=False, key=f"{key}-{i}") for i, call in enumerate(calls)]
    index = {f.key: i for i, f in enumerate(futures)}
    results: list = [None] * len(calls)
    with tqdm(total=len(calls), unit=unit, disable=not progress, desc=desc) as bar:
        for future in as_completed(futures):
            i = index[future.key]
            try:
                results[i] = future.result()
            except Exception as exc:
                if on_error is None:
                    raise
                results[i] = on_error(i, exc)
            if on_result is not None:
                on_result(i, results[i])
            bar.update(1)
    return results


def run_sweep(scenario_path: Path, params: list[tuple[str, list[float]]], fmu_dir: Path | None = None,
              cycles: float | None = 3.0, scheduler: str | None = None, workers: int | None = None,
              progress: bool = True, algorithm: str | None = None) -> list[dict]:
    """Run every grid point on Dask; rows in grid order."""
    points = grid(params)
    calls = [(str(Path(scenario_path).resolve()), p, str(Path(fmu_dir).resolve()) if fmu_dir else None, cycles,
              algorithm) for p in points]
    with dask_client(scheduler, workers, len(points)) as client:
        return run_tasks(client, run_point, calls, progress=progress, desc="sweep")


def write_csv(rows: list[dict], path: Path) -> Path:
    """All rows, the union of their keys as columns."""
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with atomic_output(path) as part, open(part, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in keys})
    return path


def axis_label(name: str, units: dict[str, str] | None) -> str:
    """``"RingPack.ring[1].radius [m]"``: a swept parameter with its unit."""
    return f"{name} [{(units or {}).get(name, '-')}]"


def heat_maps(rows: list[dict], params: list[tuple[str, list[float]]], metrics, out: Path,
              units: dict[str, str] | None = None) -> list[Path]:
    """One PNG per metric: a heat map over the first two parameters (a line for one parameter).

    ``units``: ``{parameter: unit}`` for the axis labels (the FMU's units, :func:`check_params`).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .cycles import CYCLE_FIELDS

    metric_units = {n: u for n, u, _ in CYCLE_FIELDS}

    def label(name: str) -> str:
        return axis_label(name, units)

    written = []
    (p1, v1) = params[0]
    for metric in metrics:
        fig, ax = plt.subplots(figsize=(7, 5))
        if len(params) == 1:
            y = [r.get(metric, math.nan) if r.get("status") == "ok" else math.nan for r in rows]
            ax.plot(v1, y, "o-")
            ax.set_xlabel(label(p1))
            ax.set_ylabel(f"{metric} [{metric_units.get(metric, '-')}]")
        else:
            (p2, v2) = params[1]
            z = np.full((len(v2), len(v1)), np.nan)
            for r in rows:
                if r.get("status") == "ok" and all(r[n] == vals[0] for n, vals in params[2:]):
                    z[v2.index(r[p2]), v1.index(r[p1])] = r.get(metric, math.nan)
            mesh = ax.pcolormesh(v1, v2, z, shading="nearest", cmap="viridis")
            fig.colorbar(mesh, ax=ax, label=f"{metric} [{metric_units.get(metric, '-')}]")
            ax.set_xlabel(label(p1))
            ax.set_ylabel(label(p2))
            if len(params) > 2:
                ax.set_title(", ".join(f"{n} = {vals[0]:g}" for n, vals in params[2:]), fontsize=8)
        fig.suptitle(f"{metric}, last whole cycle of each run")
        fig.tight_layout()
        path = out / f"{metric}.png"
        try:
            with atomic_output(path) as part:
                fig.savefig(part, dpi=110, format="png")
        finally:
            plt.close(fig)
        written.append(path)
    return written


def add_arguments(parser):
    from .runner import DEFAULT_SCENARIO

    parser.add_argument("scenario", nargs="?", type=Path, default=DEFAULT_SCENARIO, help="scenario TOML")
    parser.add_argument("--param", action="append", required=True, metavar="INSTANCE.PARAM=A:B:N|V1,V2",
                        help="a swept parameter (repeatable), e.g. 'RingPack.ring[1].radius=0.1:0.3:5'")
    parser.add_argument("--cycles", type=float, default=3.0, help="length of each run [revolutions] (default 3)")
    parser.add_argument("--fmu-dir", type=Path, default=None, help="folder with the built FMUs")
    parser.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"), default=None)
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="existing dask.distributed scheduler, e.g. tcp://10.0.0.5:8786 (default: local cluster); "
                             "whatever answers there runs the tasks and returns pickled results: use tls:// or "
                             "a private network (docs/security.md)")
    parser.add_argument("--workers", type=int, default=None, help="local cluster worker processes (default: cores)")
    parser.add_argument("--metric", action="append", default=None,
                        help=f"metric to map (repeatable; default: {', '.join(DEFAULT_METRICS)})")
    parser.add_argument("--out", type=Path, default=Path("runs/sweep"), help="output folder (default runs/sweep)")
    parser.add_argument("--no-progress", action="store_true")
    return parser


def run(args) -> int:
    import os

    from .cycles import CYCLE_FIELDS

    params = [parse_values(p) for p in args.param]
    metrics = args.metric or DEFAULT_METRICS
    known = {name for name, _, _ in CYCLE_FIELDS}
    for metric in metrics:
        if metric not in known:
            raise ValueError(f"--metric {metric}: not a per-cycle field (one of {', '.join(sorted(known))})")
    params, units = check_params(args.scenario, params, fmu_dir=args.fmu_dir, cycles=args.cycles)
    args.out.mkdir(parents=True, exist_ok=True)          # before the runs: an unwritable folder fails here
    if not os.access(args.out, os.W_OK | os.X_OK):
        raise OSError(13, "not writable", str(args.out))
    rows = run_sweep(args.scenario, params, fmu_dir=args.fmu_dir, cycles=args.cycles, scheduler=args.scheduler,
                     workers=args.workers, progress=not args.no_progress, algorithm=args.algorithm)
    table = write_csv(rows, args.out / "sweep.csv")
    failed = [r for r in rows if r.get("status") != "ok"]
    for r in failed[:5]:
        print(f"  failed at {', '.join(f'{n}={r[n]:g}' for n, _ in params)}: {r['message']}")
    if len(failed) == len(rows):
        print(f"twin sweep: all {len(rows)} runs failed; no maps written; table with the reasons: {table}",
              file=sys.stderr)
        return 1
    pngs = heat_maps(rows, params, metrics, args.out, units)
    print(f"{len(rows)} runs, {len(failed)} failed; table {table}; maps {', '.join(map(str, pngs))}")
    return 0 if not failed else 1
