"""``twin study``: the thesis's studies, regenerated and compared with the published results.

``twin study list | run NAME... | all``. A study is data
(``models/studies/<name>.toml``, see :mod:`twin.studies.spec`); its points run
as Dask tasks on the sweep machinery of :mod:`twin.sweep` (a local cluster, or
``--scheduler ADDRESS``), each calling the solver package. Per study, in
``OUT/<name>/``: ``points.csv`` (one row per point, written as points finish),
``traces/<point_id>.npz`` (the channels the figures need), the figures and
``report.md``. A rerun skips the points already in ``points.csv`` with the same
settings and solver source (``--fresh`` recomputes them); a failed point is
kept with its message and retried on the next run. ``all`` also writes
``OUT/validation.md`` and, with ``--docs DIR``, ``DIR/validation.md`` with small
PNGs in ``DIR/validation/``. ``--scheduler`` trusts whatever answers at the
address as ``twin sweep`` does (docs/security.md, Dask sweeps).
"""
from __future__ import annotations

import csv
import hashlib
import json
import math
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .files import atomic_output, writable_folder_problem

__all__ = ["plan", "run_studies", "study_folder", "read_rows", "add_arguments", "run", "parse_study_sets"]

DEFAULT_OUT = Path("runs/studies")
FILM_BATCH = 25          # steady film points per Dask task (a few ms each: batching saves the scheduling)
_TAIL = ("status", "message", "wall_s", "settings_hash")


def parse_study_sets(items: list[str] | None) -> dict:
    """``["ring[1].width=0.003", "liner.supply=\\"flooded\\""]`` -> dict (values read as TOML values)."""
    out = {}
    for item in items or []:
        key, eq, text = item.partition("=")
        if not eq or not key.strip():
            raise ValueError(f"--set expects KEY=VALUE (an override name or run key), got {item!r}")
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        out[key.strip()] = float(value) if isinstance(value, int) and not isinstance(value, bool) else value
    return out


def study_folder(out: Path, spec, sets: dict) -> Path:
    """``OUT/<name>`` (``-quick`` for --quick; ``+key=value`` per --set, beside the thesis's)."""
    name = spec.name + ("-quick" if spec.quick else "")
    for k, v in sorted(sets.items()):
        name += f"+{k}={v}".replace("/", "_").replace(" ", "")
    return out / name


_SOURCE_HASH: list[str] = []


def _source_hash() -> str:
    """Hash of the solver and engine-model sources: results computed by other code are not reused."""
    if not _SOURCE_HASH:
        root = Path(__file__).resolve().parents[1] / "fmu_src"
        h = hashlib.sha1()
        for path in sorted(list((root / "ringpack").glob("*.py")) + list((root / "enginemodel").glob("*.py"))):
            h.update(path.name.encode())
            h.update(path.read_bytes())
        _SOURCE_HASH.append(h.hexdigest()[:16])
    return _SOURCE_HASH[0]


def _model_text(path: Path | None) -> str:
    """The model file's text and its profile tables' (what a point's results depend on)."""
    from ringpack.filelimits import MAX_MODEL_BYTES, MAX_PROFILE_BYTES, parse_toml, read_text

    if path is None:
        return ""
    text = read_text(path, MAX_MODEL_BYTES)
    for ring in parse_toml(text, str(path)).get("ring", []):
        if "profile_file" in ring:
            text += read_text(path.parent / ring["profile_file"], MAX_PROFILE_BYTES)
    return text


def _engine_text(settings: dict) -> str:
    """The text of the engine model a point names (``engine``), read as a model file: bounded, regular files only."""
    from ringpack.filelimits import MAX_MODEL_BYTES, read_text

    if "engine" not in settings:
        return ""
    path = Path(str(settings["engine"]))
    try:
        return read_text(path, MAX_MODEL_BYTES)
    except (OSError, ValueError) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise ValueError(f"engine = {str(path)[:200]!r}: cannot read the engine model: {why}") from None


def _settings_hash(task, model_text: str) -> str:
    used = {k: v for k, v in task.pressures.items() if task.settings.get("pressure") == k}
    payload = json.dumps({"kind": task.kind, "model": model_text, "settings": task.settings,
                          "pressures": {k: [list(map(float, a)) for a in v] for k, v in used.items()},
                          "metrics": list(task.metrics), "traces": task.traces, "source": _source_hash(),
                          "engine": _engine_text(task.settings)},
                         sort_keys=True, default=str)
    return hashlib.sha1(payload.encode()).hexdigest()[:16]


def _check_point(spec, settings: dict, base_model, where: str) -> None:
    """Fail early (one line naming the study and the point) on an illegal override or run value."""
    from .studies.spec import RUN_KEYS

    if spec.kind != "cycle":
        return
    import ringpack

    overrides = {k: v for k, v in settings.items() if k not in RUN_KEYS}
    try:
        ringpack.apply_overrides(base_model, overrides)
    except ValueError as exc:
        raise ValueError(f"{spec.path}: {where}: {exc}") from None
    if "rpm" not in settings:
        raise ValueError(f"{spec.path}: {where}: no rpm (set it in [run] or the grid)")


def plan(spec, sets: dict | None = None) -> list:
    """The point tasks of a study: its grid, then each assumption's alternative at ``sensitivity_at``."""
    from .studies.points import PointTask, resolve

    sets = sets or {}
    grid_keys = set(spec.grid_keys())
    clash = sorted(grid_keys & set(sets))
    if clash:
        raise ValueError(f"--set {clash[0]}: the study {spec.name} varies it on its grid")
    base_model = None
    model_text = _model_text(spec.model)
    if spec.kind == "cycle":
        import ringpack

        base_model = ringpack.load_model(spec.model)
    points = spec.points()
    traced_at = None if spec.trace_at is None else [_grid_point(spec, points, t, "trace_at") for t in spec.trace_at]
    tasks = []

    def add(point, variant):
        settings = resolve(spec, point, variant, sets)
        where = f"point {point}" + (f" [{variant}]" if variant else "")
        _check_point(spec, settings, base_model, where)
        traced = traced_at is None or point in traced_at
        task = PointTask(spec.name, spec.kind, str(spec.model) if spec.model else None, point, variant, settings,
                         spec.pressures, spec.metrics, spec.traces if traced else None)
        tasks.append((task, _settings_hash(task, model_text)))

    for point in points:
        add(point, "")
    for a in spec.assumptions:
        if a.alternative:
            for point in sensitivity_points(spec, points, a):
                add(point, a.id)
    return tasks


def sensitivity_points(spec, points: list[dict], assumption) -> list[dict]:
    """The grid points an assumption's alternative reruns (its ``at_grid`` products, its ``at``, else the
    study's ``sensitivity_at``)."""
    if assumption.at_grid is not None:
        return spec.points(assumption.at_grid)
    selectors = assumption.at if assumption.at is not None else spec.sensitivity_at
    return [_grid_point(spec, points, t, "sensitivity_at") for t in selectors]


def _grid_point(spec, points: list[dict], selector: dict, key: str) -> dict:
    from .studies.spec import nearest_point

    point = nearest_point(points, selector)
    if point is None:
        raise ValueError(f"{spec.path}: {key} {selector} is not near a grid point (same keys, within 10 %)")
    return point


def _number(text: str):
    try:
        return float(text)
    except ValueError:
        return text


def read_rows(path: Path) -> list[dict]:
    """Rows of a points.csv, numbers as floats (empty cells dropped)."""
    if not path.is_file():
        return []
    with open(path, newline="") as fh:
        return [{k: (v if k in ("variant", "point_id", "status", "message", "settings_hash") else _number(v))
                 for k, v in r.items() if v != "" or k == "variant"} for r in csv.DictReader(fh)]


@dataclass
class _StudyRun:
    spec: object
    folder: Path
    tasks: list
    columns: list
    done: dict = field(default_factory=dict)       # point_id -> row kept from an earlier run
    rows: dict = field(default_factory=dict)       # point_id -> row of this run
    writer: object = None
    handle: object = None
    reused: int = 0

    def open(self, fresh: bool) -> list:
        """Keep the finished points of an earlier run; return the tasks still to run."""
        self.folder.mkdir(parents=True, exist_ok=True)
        (self.folder / "traces").mkdir(exist_ok=True)
        old = {} if fresh else {r["point_id"]: r for r in read_rows(self.folder / "points.csv")}
        todo = []
        from .studies.points import point_id

        for task, digest in self.tasks:
            pid = point_id(task.point, task.variant)
            row = old.get(pid)
            trace_ok = task.traces is None or (self.folder / "traces" / f"{pid}.npz").is_file()
            if row and row.get("status") == "ok" and row.get("settings_hash") == digest and trace_ok:
                self.done[pid] = row
            else:
                todo.append((task, digest))
        self.reused = len(self.done)
        self.handle = open(self.folder / "points.csv", "w", newline="")
        self.writer = csv.DictWriter(self.handle, fieldnames=self.columns, extrasaction="ignore")
        self.writer.writeheader()
        for row in self.done.values():
            self.writer.writerow(row)
        self.handle.flush()
        return todo

    def add(self, row: dict, traces: dict, digest: str) -> None:
        import numpy as np

        # a metric that does not apply to a point (NaN) is an empty cell
        row = {k: ("" if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}
        row["settings_hash"] = digest
        if traces:
            with atomic_output(self.folder / "traces" / f"{row['point_id']}.npz") as part, open(part, "wb") as fh:
                np.savez_compressed(fh, **traces)
        self.rows[row["point_id"]] = row
        self.writer.writerow(row)
        self.handle.flush()

    def close(self) -> list[dict]:
        """Rewrite points.csv in plan order; return the rows."""
        from .studies.points import point_id

        self.handle.close()
        ordered = []
        for task, _ in self.tasks:
            pid = point_id(task.point, task.variant)
            row = self.rows.get(pid) or self.done.get(pid)
            if row is not None:
                ordered.append(row)
        with atomic_output(self.folder / "points.csv") as part, open(part, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=self.columns, extrasaction="ignore")
            w.writeheader()
            for row in ordered:
                w.writerow(row)
        return read_rows(self.folder / "points.csv")


def _failed_row(task, exc) -> tuple[dict, dict]:
    from .studies.points import point_id

    return (dict(task.point, variant=task.variant, point_id=point_id(task.point, task.variant), status="failed",
                 message=f"{type(exc).__name__}: {exc}", wall_s=math.nan), {})


def run_studies(names: list[str], quick: bool = False, out: Path = DEFAULT_OUT, scheduler: str | None = None,
                workers: int | None = None, sets: dict | None = None, fresh: bool = False,
                progress: bool = True) -> list[dict]:
    """Run the named studies' points (one Dask client for all), then write each report.

    Returns one summary per study: name, folder, report path, points, reused,
    failed, worker seconds, the Report.
    """
    from .studies import registry
    from .studies.report import StudyContext, attach_bands, write_report
    from .studies.spec import load_study
    from .sweep import dask_client, run_tasks

    sets = sets or {}
    runs = []
    for name in names:
        spec = load_study(name, quick=quick)
        tasks = plan(spec, sets)
        columns = spec.grid_keys() + ["variant", "point_id"] + list(spec.metrics) + list(_TAIL)
        runs.append(_StudyRun(spec, study_folder(Path(out), spec, sets), tasks, columns))
    batches = []          # [(study run, [(task, digest), ...])]: film points go FILM_BATCH to a Dask task
    for r in runs:
        todo = r.open(fresh)
        size = FILM_BATCH if r.spec.kind == "film" else 1
        batches += [(r, todo[i:i + size]) for i in range(0, len(todo), size)]
    t0 = time.perf_counter()
    try:
        if batches:
            from .studies.points import run_points

            def done(i, results):
                r, items = batches[i]
                for (_, digest), result in zip(items, results):
                    r.add(*result, digest)

            def lost(i, exc):
                return [_failed_row(task, exc) for task, _ in batches[i][1]]

            calls = [([task for task, _ in items],) for _, items in batches]
            if workers == 0 and not scheduler:      # in this process, no cluster (debugging, tiny studies)
                from tqdm import tqdm

                for i, call in enumerate(tqdm(calls, unit="task", disable=not progress, desc="study")):
                    done(i, run_points(*call))
            else:
                with dask_client(scheduler, workers, len(batches)) as client:
                    run_tasks(client, run_points, calls, progress=progress, desc="study", unit="task",
                              key="twin-study", on_result=done, on_error=lost)
    finally:
        rows_of = {id(r): r.close() for r in runs}
    wall = time.perf_counter() - t0
    summaries = []
    for r in runs:
        rows = rows_of[id(r)]
        points = r.spec.points()
        ctx = StudyContext(r.spec, r.folder, rows, r.folder / "traces", sets,
                           {a.id: sensitivity_points(r.spec, points, a) for a in r.spec.assumptions})
        module = registry.module_for(r.spec.name)
        report = module.report(ctx)
        attach_bands(ctx, module, report)
        path = write_report(ctx, report, list(module.SENSITIVITY_METRICS or r.spec.metrics[:3]))
        summaries.append({"name": r.spec.name, "spec": r.spec, "folder": r.folder, "report_path": path,
                          "report": report, "points": len(rows), "reused": r.reused,
                          "failed": sum(1 for x in rows if x.get("status") != "ok"),
                          "worker_s": sum(float(x.get("wall_s", 0.0) or 0.0) for x in rows
                                          if isinstance(x.get("wall_s"), float) and math.isfinite(x["wall_s"])),
                          "wall_s": wall, "ctx": ctx})
    return summaries


def add_arguments(parser):
    parser.add_argument("action", choices=("list", "run", "all"),
                        help="list the studies, run the named ones, or run all (and write validation.md)")
    parser.add_argument("names", nargs="*", metavar="NAME",
                        help="study names (for run; twin study list shows them) or study files (.toml)")
    parser.add_argument("--quick", action="store_true", help="the coarse grids (CI)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="existing dask.distributed scheduler, trusted with the tasks and their results (see "
                             "docs/security.md; default: a local cluster)")
    parser.add_argument("--workers", type=int, default=None,
                        help="local cluster worker processes (default: cores; 0: run in this process, no cluster)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a model parameter or run key for every point (repeatable), e.g. "
                             "--set ring[1].width=0.003; results go beside the thesis's (OUT/NAME+KEY=VALUE)")
    parser.add_argument("--fresh", action="store_true", help="recompute every point (ignore points.csv)")
    parser.add_argument("--docs", type=Path, default=None, metavar="DIR",
                        help="with all: also write DIR/validation.md and its PNGs in DIR/validation/")
    parser.add_argument("--no-progress", action="store_true")
    return parser


def run(args) -> int:
    from .studies.spec import load_study, study_names

    if args.action == "list":
        for name in study_names():
            full, quick = load_study(name), load_study(name, quick=True)
            print(f"{name:20s} {full.kind:5s} {len(full.points()):4d} points ({len(quick.points())} quick)  "
                  f"{full.title}")
        return 0
    if args.action == "run" and not args.names:
        raise ValueError("twin study run needs at least one study name (twin study list shows them)")
    if args.action == "all" and args.names:
        raise ValueError("twin study all takes no names (use run NAME...)")
    if args.docs is not None and args.action != "all":
        raise ValueError("--docs goes with twin study all")
    names = study_names() if args.action == "all" else args.names
    if args.workers is not None and args.workers < 0:
        raise ValueError(f"--workers must be >= 0, got {args.workers}")
    for folder in [args.out] + ([args.docs] if args.docs is not None else []):
        problem = writable_folder_problem(folder)   # before the runs; created only once the points are planned
        if problem:
            raise ValueError(f"{folder}: cannot write there: {problem}")
    t0 = time.perf_counter()
    summaries = run_studies(names, quick=args.quick, out=args.out, scheduler=args.scheduler, workers=args.workers,
                            sets=parse_study_sets(args.set), fresh=args.fresh, progress=not args.no_progress)
    total = time.perf_counter() - t0
    for s in summaries:
        print(f"{s['name']:20s} {s['points']:4d} points ({s['reused']} reused, {s['failed']} failed), "
              f"{s['worker_s']:7.1f} s in workers; {s['report_path']}")
    if args.action == "all":
        from .studies.validation_doc import record_timing, write_validation

        timing = {"total_s": total, "workers": args.workers, "scheduler": args.scheduler, "quick": args.quick,
                  "computed": sum(s["points"] - s["reused"] for s in summaries)}
        timings = record_timing(Path(args.out), timing, sum(s["points"] for s in summaries))
        path = write_validation(summaries, Path(args.out), timing, timings=timings)
        print(f"validation summary: {path}")
        if args.docs is not None:
            path = write_validation(summaries, Path(args.docs), timing, docs=True, timings=timings)
            print(f"docs: {path}")
    print(f"{total:.1f} s wall")
    failed = sum(s["failed"] for s in summaries)
    if failed:
        print(f"twin study: {failed} point(s) failed (see the reports)", file=sys.stderr)
    return 0 if not failed else 1
