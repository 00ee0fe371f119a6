"""One study point: resolve its settings, run the solver, return its row and traces.

The physics is the solver's: a cycle point calls ``ringpack.load_model``,
``ringpack.apply_overrides`` and steps ``ringpack.PackSimulator``
(:func:`twin.studies.driver.run_cycles`, ``simulate`` from any start angle);
a film point calls ``ringpack.solve_film``. The cylinder pressure of an engine case comes from
``enginemodel.cylinder_pressure`` (the Engine FMU's model). This module only
turns a study file's data into those calls and the outputs into a row.

:func:`run_point` runs in a Dask worker: it takes plain data (a
:class:`PointTask`) and never raises -- a failure is the row's ``status`` and
``message``.
"""
from __future__ import annotations

import hashlib
import math
import time
from dataclasses import dataclass

import numpy as np

from .driver import run_cycles
from .metrics import CYCLE_METRICS, FILM_METRICS, CycleRun, FilmRun, window_slice
from .spec import FILM_KEYS, RUN_KEYS, StudySpec, point_key

__all__ = ["PointTask", "resolve", "run_point", "run_points", "point_id", "periodic_pressure", "film_profile",
           "FILM_PROFILES"]

FILM_PROFILES = ("barrel", "incline", "incline-decline")


@dataclass(frozen=True)
class PointTask:
    """Everything a worker needs for one point (picklable plain data).

    Attributes
    ----------
    study : str
        Study name (selects the study module's extra metrics).
    kind : str
        "cycle" or "film".
    model : str or None
        Solver model file of a cycle study.
    point : dict
        The grid values (the row's parameter columns).
    variant : str
        "" for the study's own point, else the id of the assumption whose
        alternative this sensitivity point applies.
    settings : dict
        Resolved run keys, film keys and override names.
    pressures : dict
        Named pressure traces of the study: name -> (theta [rad], p [Pa]).
    metrics : tuple of str
    traces : tuple of str or None
        Channels to keep (None: none).
    """

    study: str
    kind: str
    model: str | None
    point: dict
    variant: str
    settings: dict
    pressures: dict
    metrics: tuple
    traces: tuple | None


def point_id(point: dict, variant: str = "") -> str:
    """Short stable id of a point (names its trace file)."""
    return hashlib.sha1(point_key(point, variant).encode()).hexdigest()[:12]


def resolve(spec: StudySpec, point: dict, variant: str = "", sets: dict | None = None) -> dict:
    """The settings of one point, later entries winning.

    Order: ``[run]``, ``[overrides]``, ``--set`` values, the cases named by the
    point's case parameters, the point's other values, the assumption's
    alternative (sensitivity points).
    """
    out = dict(spec.run)
    out.update(spec.overrides)
    out.update(sets or {})
    for key, value in point.items():
        if key in spec.cases:
            out.update(spec.cases[key][value])
    out.update({k: v for k, v in point.items() if k not in spec.cases})
    if variant:
        out.update(next(a.alternative for a in spec.assumptions if a.id == variant))
    return out


def periodic_pressure(theta: np.ndarray, p: np.ndarray):
    """``p(θ)``: linear between the table's points, periodic over 360°. [Pa]"""
    period = 2.0 * math.pi
    th = np.concatenate((theta - period, theta, theta + period))
    pp = np.concatenate((p, p, p))

    def pressure(angle: float) -> float:
        return float(np.interp(angle % period, th, pp))

    return pressure


def _gas(settings: dict, pressures: dict, model):
    """(pressure callable or None, p_scav [Pa], pressure_below callable or None) of a cycle point."""
    name = settings.get("pressure", "none")
    p_scav = float(settings.get("p_scav", model.gas.p_scav))
    if name == "none":
        p_cyl = None
    elif name == "engine":
        from enginemodel.cylinder_pressure import CylinderPressureModel
        from enginemodel.operating_point import scavenge_pressure
        from enginemodel.parameters import load_engine_params

        engine = CylinderPressureModel.from_params(load_engine_params(settings["engine"]))
        load = float(settings["load"])
        p_scav = float(settings.get("p_scav", scavenge_pressure(load, engine.params)))

        def p_cyl(theta, engine=engine, load=load):
            return engine.p_cyl(theta, load)
    elif name in pressures:
        p_cyl = periodic_pressure(*pressures[name])
    else:
        raise ValueError(f"pressure {name!r}: not 'none', 'engine' or a [pressure.{name}] table")
    below = settings.get("pressure_below")
    p_below = None
    if below not in (None, "none") and p_cyl is not None:
        ratio = float(below)

        def p_below(theta, ratio=ratio, p_cyl=p_cyl, floor=p_scav):
            return max(floor, ratio * p_cyl(theta))
    return p_cyl, p_scav, p_below


def _cycle(task: PointTask, extra_metrics: dict) -> tuple[dict, dict]:
    import ringpack
    from ringpack.kinematics import piston_velocity

    s = task.settings
    overrides = {k: v for k, v in s.items() if k not in RUN_KEYS}
    model = ringpack.apply_overrides(ringpack.load_model(task.model), overrides)
    p_cyl, p_scav, p_below = _gas(s, task.pressures, model)
    step = float(s.get("step_deg", 0.5))
    rpm = float(s["rpm"])
    result = run_cycles(model, float(s.get("cycles", 1.0)), rpm, start_deg=float(s.get("start_deg", 0.0)),
                        pressure=p_cyl, pressure_below=p_below, p_scav=p_scav, step_deg=step,
                        inject=bool(s.get("inject", True)), runin_cycles=int(s.get("runin_cycles", 0)))
    g = model.geometry
    omega = rpm * math.pi / 30.0
    # ring outputs hold at the middle of each step (ringpack.PackSimulator.advance)
    middle = result.crank_angle - 0.5 * math.radians(step)
    speed = np.abs(piston_velocity(middle, omega, g.crank_radius, g.rod_length))
    run = CycleRun(result, model, s, window_slice(result.time.size, step, s.get("window", "all")), speed)
    metrics = {name: _metric(name, run, CYCLE_METRICS, extra_metrics) for name in task.metrics}
    traces = {}
    if task.traces is not None:
        traces["theta_deg"] = np.degrees(result.crank_angle)
        for name in task.traces:
            if name == "liner":
                traces["liner_y"] = result.liner_y
                traces["liner_h_first"] = result.liner_h[0]
                traces["liner_h_last"] = result.liner_h[-1]
            elif name.startswith("pack."):
                traces[name] = result.pack[name[5:]]
            else:
                traces[name] = result.ring[name]
    return metrics, traces


def film_profile(s: dict):
    """The running-face profile of a film point's settings (a ringpack profile)."""
    import ringpack

    kind = s.get("profile", "barrel")
    if kind == "barrel":
        return ringpack.BarrelProfile(float(s["width"]), float(s["radius"]), float(s.get("xh0", 0.5)),
                                      s.get("shape", "circular"))
    width, rise = float(s["width"]), float(s["h_in"]) - float(s["h_out"])
    if kind == "incline":
        return ringpack.TabulatedProfile(np.array([0.0, width]), np.array([rise, 0.0]))
    if kind == "incline-decline":
        return ringpack.TabulatedProfile(np.array([0.0, width / 2, width]), np.array([rise, 0.0, rise]))
    raise ValueError(f"profile {kind!r} is not one of {', '.join(FILM_PROFILES)}")


def _film(task: PointTask, extra_metrics: dict) -> tuple[dict, dict]:
    import ringpack

    s = task.settings
    h0 = float(s["h_out"]) if s.get("profile", "barrel") != "barrel" else float(s["h0"])
    film = ringpack.solve_film(film_profile(s), h0, float(s["sliding_speed"]), float(s["viscosity"]),
                               p_lead=float(s.get("p_lead", 0.0)), p_trail=float(s.get("p_trail", 0.0)),
                               cavitation=s.get("cavitation", "reynolds"), nx=int(s.get("nx", 200)),
                               method=s.get("method", "flux"))
    run = FilmRun(film, s)
    metrics = {name: _metric(name, run, FILM_METRICS, extra_metrics) for name in task.metrics}
    traces = {"x": film.x, "p": film.p, "h": film.h} if task.traces is not None else {}
    return metrics, traces


def _metric(name: str, run, generic: dict, extra: dict) -> float:
    func = extra.get(name) or generic.get(name)
    if func is None:
        raise ValueError(f"unknown metric {name!r}")
    return float(func(run))


def run_point(task: PointTask) -> tuple[dict, dict]:
    """Run one point; return (row, traces). Never raises: failures are in the row.

    The row holds the point's parameters, ``variant``, ``point_id``, the
    metrics, ``status`` ("ok"/"failed"), ``message`` and ``wall_s``.
    """
    from . import registry

    row = dict(task.point)
    row.update(variant=task.variant, point_id=point_id(task.point, task.variant))
    t0 = time.perf_counter()
    try:
        extra = registry.extra_metrics(task.study)
        metrics, traces = (_cycle if task.kind == "cycle" else _film)(task, extra)
        row.update(metrics)
        row.update(status="ok", message="")
    except Exception as exc:  # keep the point with its reason instead of losing the study
        traces = {}
        row.update(status="failed", message=f"{type(exc).__name__}: {exc}".replace("\n", " "))
    row["wall_s"] = round(time.perf_counter() - t0, 4)
    return row, traces


def run_points(tasks: list[PointTask]) -> list[tuple[dict, dict]]:
    """:func:`run_point` for a batch of points in one Dask task (cheap film points)."""
    return [run_point(task) for task in tasks]


assert set(FILM_KEYS).isdisjoint(RUN_KEYS)
