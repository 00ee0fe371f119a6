"""Study files (``models/studies/<name>.toml``): a published study as data.

A study file names the solver model, the run settings, the overrides applied to
every point, the grid (one or more products of parameter values), the metrics
per point, the assumptions made for what the source leaves unstated (each with
an alternative that its sensitivity row reruns) and the published numbers the
report compares with. Layout::

    name = "ch5-maps"              # = the file's stem
    title = "..."   cite = "thesis Ch.5"   source = "..."   purpose = "..."
    kind = "cycle"                 # "cycle" (ringpack.simulate) or "film" (ringpack.solve_film)
    model = "../4t50mex_2ring.toml"   # cycle studies; relative to the study file
    metrics = ["Q_lost_cm3", ...]  # columns of points.csv (see twin.studies.metrics)
    traces = ["h_min", "V_acc"]    # ring/pack channels saved per point for the figures (none if absent)
    [run]        cycles, step_deg, rpm, start_deg (0 = TDC, 180 = BDC), pressure, load, engine,
                 pressure_below, inject, window ("all" | "last-cycle" | "last-stroke"), runin_cycles
                 (whole revolutions run first, not recorded: the point starts from their end state)
    [overrides]  "ring[1].xh0" = 0.6, ...          (ringpack override names, SI)
    [[grid]]     "ring[1].radius" = [0.1, 0.2] | {start = .., stop = .., count = .. [, spacing = "log"]}
                 | {start = .., stop = .., step = ..}
    [cases.PARAM.VALUE]            # a grid value standing for run keys / overrides (PARAM not set itself)
    [pressure.NAME]  theta_deg = [...]  p_MPa = [...]   (a periodic trace, linear between points)
    trace_at = [{...}, ...]        # points whose traces are kept (default: every point)
    sensitivity_at = [{...}, ...]  # the points each assumption's alternative reruns
                                   # (both: the nearest grid point with the same keys, within 10 %)
    [quick]      run / overrides / grid / trace_at / sensitivity_at replacing the above (--quick;
                 its sensitivity_at also replaces every assumption's ``at``)
    [[assumption]]  id, text, basis, alternative = {...}, alternative_text, at = [{...}] (default sensitivity_at)
                    | at_grid = [1, ...] (every point of those [[grid]] products), fill = true (the study's own
                    rows stand for the points not rerun when the alternative's values are computed: the
                    alternative does not touch them)
    [[published]]   id, quantity, thesis, unit, tag ("T", "S", "A", "D"), check, tol, note,
                    role (ROLES; default "derived" for [D], "context" for check "info", else "prediction"),
                    role_note (what a row that is not a prediction is), noise (a relative threshold: a value
                    decided by smaller differences reads "not resolved"), band = ["assumption id", ...]
                    (the value also under those alternatives)

Values are SI (the override names' units). A grid key is a run key, a film
key (film studies), a ringpack override name, or a case parameter (a key of
``[cases]``) whose values name the settings they stand for. Errors name the
file and the key.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ScenarioError
from ..tomlkeys import Table

__all__ = ["RUN_KEYS", "FILM_KEYS", "Assumption", "Published", "StudySpec", "load_study", "study_path",
           "study_names", "STUDY_DIR", "expand_values", "point_key", "nearest_point"]

STUDY_DIR = Path(__file__).resolve().parents[2] / "models" / "studies"

#: Keys of [run] (and of cases/alternatives) that are run settings, not model overrides.
RUN_KEYS = ("cycles", "step_deg", "rpm", "pressure", "load", "engine", "pressure_below", "inject", "window",
            "start_deg", "p_scav", "runin_cycles")
#: Keys a film study's points may set (arguments of ringpack.solve_film and its profile).
FILM_KEYS = ("profile", "width", "radius", "xh0", "shape", "h0", "h_in", "h_out", "sliding_speed",
             "viscosity", "nx", "cavitation", "method", "p_lead", "p_trail")
#: Keys whose values are words (any other grid key takes numbers, unless it is a case parameter).
TEXT_KEYS = ("profile", "shape", "cavitation", "method", "pressure", "window", "engine")
KINDS = ("cycle", "film")
WINDOWS = ("all", "last-cycle", "last-stroke")
TAGS = ("T", "S", "A", "D")
CHECKS = ("rel", "abs", "range", "ratio", "below", "above", "trend", "info")
#: What a published row tests. Only "prediction" rows count in a study's agree/total; the others are listed
#: apart, each saying what it is.
ROLES = ("prediction", "calibrated", "construction", "derived", "reinterpreted", "context")


@dataclass(frozen=True)
class Assumption:
    """An input the source leaves unstated, the value taken and its alternative.

    ``alternative`` holds run keys / override names; its sensitivity row reruns
    the points ``at`` (default: the study's ``sensitivity_at``) with it.
    """

    id: str
    text: str
    basis: str
    alternative: dict
    alternative_text: str
    at: tuple | None = None
    at_grid: tuple | None = None
    fill: bool = False
    label: str = ""                 # a short name of the alternative, for the rows judged under it (bands)


@dataclass(frozen=True)
class Published:
    """One published number (or statement) and how the report judges it.

    ``check``: ``rel`` (|sim/thesis - 1| <= tol), ``abs`` (|sim - thesis| <= tol),
    ``range`` (thesis = [lo, hi], sim inside, widened by tol as a fraction of
    the width; a value with a span: all of it inside), ``ratio`` (a trend that
    states a magnitude: the ratio(s) inside thesis = [lo, hi]), ``below``/``above``
    (a bound), ``trend`` (a sentence the study evaluates to true/false),
    ``info`` (shown, no verdict). ``role``: what the row tests (:data:`ROLES`),
    ``role_note`` what a non-prediction row is; ``noise``: relative threshold
    below which the differences deciding the value are not resolved; ``band``:
    assumption ids under whose alternatives the value is also judged.
    """

    id: str
    quantity: str
    thesis: Any
    unit: str
    tag: str
    check: str
    tol: float
    note: str
    role: str = "prediction"
    role_note: str = ""
    noise: float = 0.0
    band: tuple = ()

    @property
    def counted(self) -> bool:
        """A row that tests a thesis prediction (counted in the study's agree/total)."""
        return self.role == "prediction"


@dataclass(frozen=True)
class StudySpec:
    """A loaded study file; ``quick`` selects the coarse grid of ``--quick``."""

    name: str
    path: Path
    title: str
    cite: str
    source: str
    purpose: str
    kind: str
    model: Path | None
    run: dict
    overrides: dict
    grid: tuple
    cases: dict
    pressures: dict
    metrics: tuple
    traces: tuple
    trace_at: tuple | None
    sensitivity_at: tuple
    assumptions: tuple
    published: tuple
    quick: bool = False
    extra: dict = field(default_factory=dict)

    def points(self, products: tuple | None = None) -> list[dict]:
        """Every grid point (products in file order, the last key varying fastest); ``products``: only
        those [[grid]] products (1 = the first)."""
        out: list[dict] = []
        for k, product in enumerate(self.grid, start=1):
            if products is not None and k not in products:
                continue
            names = list(product)
            for combo in itertools.product(*(product[n] for n in names)):
                point = dict(zip(names, combo))
                if point not in out:
                    out.append(point)
        return out

    def grid_keys(self) -> list[str]:
        """All grid parameter names, in first-seen order."""
        keys: list[str] = []
        for product in self.grid:
            keys += [k for k in product if k not in keys]
        return keys


def study_path(name: str) -> Path:
    """The file of study ``name`` in models/studies/ (a path is taken as given)."""
    p = Path(name)
    if p.suffix == ".toml":
        return p
    return STUDY_DIR / f"{name}.toml"


def study_names() -> list[str]:
    """Names of the studies shipped in models/studies/, sorted."""
    return sorted(p.stem for p in STUDY_DIR.glob("*.toml"))


def expand_values(table: Table, name: str) -> tuple:
    """A grid entry: a list, a scalar, ``{start, stop, count[, spacing = "log"]}`` or ``{start, stop, step}``."""
    raw = table.raw(name)
    if isinstance(raw, dict):
        sub = table.table(name)
        start, stop = sub.float("start"), sub.float("stop")
        if sub.has("count"):
            count = sub.int("count", minimum=1)
            spacing = sub.str("spacing", "linear", choices=("linear", "log"))
            if spacing == "log" and not 0 < start < stop:
                raise sub.error("start", "log spacing needs 0 < start < stop")
            values = np.geomspace(start, stop, count) if spacing == "log" else np.linspace(start, stop, count)
        else:
            step = sub.float("step", minimum=0.0, exclusive_minimum=True)
            values = np.arange(round((stop - start) / step) + 1) * step + start
        sub.finish()
        return tuple(float(round(v, 12)) for v in values)
    values = raw if isinstance(raw, list) else [raw]
    if not values:
        raise table.error(name, "no values")
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float, str)) or (
                isinstance(v, float) and not math.isfinite(v)):
            raise table.error(name, f"values must be numbers or case names, got {v!r}")
    return tuple(float(v) if isinstance(v, (int, float)) else v for v in values)


def nearest_point(points: list[dict], selector: dict) -> dict | None:
    """The grid point a ``trace_at``/``sensitivity_at`` entry means: same keys and case values,
    numbers nearest (largest relative difference smallest, at most 10 %); None if none fits."""
    best, best_d = None, 0.1
    for point in points:
        if set(point) != set(selector):
            continue
        d = 0.0
        for k, v in selector.items():
            q = point[k]
            if isinstance(v, str) or isinstance(q, str):
                d = d if v == q else math.inf
            else:
                d = max(d, abs(q - v) / max(abs(v), abs(q), 1e-300))
        if d <= best_d:
            best, best_d = point, d
    return best


def point_key(point: dict, variant: str = "") -> str:
    """Stable text key of a point (its parameters in name order, and the variant)."""
    body = ";".join(f"{k}={point[k]!r}" for k in sorted(point))
    return f"{variant}|{body}"


def _settings(table: Table, kind: str, where: str) -> dict:
    """Run keys, film keys and override names of one table, as given."""
    out = {}
    for key in list(table.data):
        value = table.raw(key)
        if kind == "film" and key not in FILM_KEYS and key not in RUN_KEYS:
            raise table.error(key, f"not a film-study key (allowed: {', '.join(FILM_KEYS)})")
        if isinstance(value, (dict, list)):
            raise table.error(key, f"must be a single value in {where}, got {value!r}")
        out[key] = value
    return out


def _grid(table: Table, key: str) -> tuple:
    products = []
    for sub in table.tables(key, required=True):
        products.append({name: expand_values(sub, name) for name in list(sub.data)})
    return tuple(products)


def _selectors(table: Table, key: str) -> tuple | None:
    if not table.has(key):
        return None
    raw = table.raw(key)
    if not isinstance(raw, list) or not all(isinstance(v, dict) for v in raw):
        raise table.error(key, "must be a list of inline tables of grid values, e.g. [{rpm = 300.0}]")
    return tuple({k: float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v
                  for k, v in d.items()} for d in raw)


def _published(t: Table) -> Published:
    check = t.str("check", choices=CHECKS)
    thesis = t.raw("thesis")
    if check in ("range", "ratio") and not (isinstance(thesis, list) and len(thesis) == 2):
        raise t.error("thesis", f"a {check} check needs thesis = [low, high]")
    tag = t.str("tag", choices=TAGS)
    default = "derived" if tag == "D" else "context" if check == "info" else "prediction"
    role = t.str("role", default, choices=ROLES)
    note = t.str("role_note", "derived from the stated inputs: a check, not a published result"
                 if role == "derived" and not t.has("role") else "")
    if role not in ("prediction", "context") and not note:
        raise t.error("role_note", f"a {role} row must say what it is (role_note)")
    band = t.str_list("band", ())
    p = Published(t.str("id"), t.str("quantity"), thesis, t.str("unit", ""), tag, check,
                  t.float("tol", 0.0, minimum=0.0), t.str("note", ""), role, note,
                  t.float("noise", 0.0, minimum=0.0), tuple(band))
    t.finish()
    return p


def _assumption(t: Table, kind: str, reset_at: bool = False) -> Assumption:
    """One [[assumption]]; ``reset_at``: [quick] sets sensitivity_at, which then replaces every ``at``."""
    alt = t.table("alternative", None)
    at = _selectors(t, "at")
    at_grid = t.raw("at_grid", None)
    if at_grid is not None and (not isinstance(at_grid, list) or not at_grid
                                or not all(isinstance(k, int) and not isinstance(k, bool) and k >= 1 for k in at_grid)):
        raise t.error("at_grid", "must be a list of [[grid]] numbers (1 = the first), e.g. [1]")
    a = Assumption(t.str("id"), t.str("text"), t.str("basis", "assumed"),
                   _settings(alt, kind, "an alternative") if alt is not None else {}, t.str("alternative_text", ""),
                   None if reset_at else at, None if reset_at or at_grid is None else tuple(at_grid),
                   t.bool("fill", False), t.str("label", ""))
    if alt is not None and not a.alternative:
        raise t.error("alternative", "is empty")
    t.finish()
    return a


def load_study(name: str, quick: bool = False) -> StudySpec:
    """Load and check a study file (by name from models/studies/, or a path).

    Raises
    ------
    ScenarioError
        Missing file, bad TOML, unknown or ill-typed key (names the file and key).
    """
    from ringpack.filelimits import MAX_MODEL_BYTES, parse_toml, read_text

    path = study_path(name)
    try:
        data = parse_toml(read_text(path, MAX_MODEL_BYTES), str(path))
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such study (studies: {', '.join(study_names())})") from None
    except (OSError, ValueError) as exc:     # unreadable, not a regular file, too large, not TOML
        raise ScenarioError(str(exc) if str(path) in str(exc) else f"{path}: {exc}") from None
    root = Table(data, path)
    stem = root.str("name")
    if stem != path.stem:
        raise root.error("name", f"must equal the file name {path.stem!r}, got {stem!r}")
    kind = root.str("kind", choices=KINDS)
    model = None
    if kind == "cycle":
        model = (path.parent / root.str("model")).resolve()
        if not model.is_file():
            raise root.error("model", f"model file not found: {model}")
    quick_t = root.table("quick", None)
    pick = (lambda key: quick_t if quick and quick_t is not None and quick_t.has(key) else root)

    run_t = pick("run").table("run", None)
    run = _settings(run_t, kind, "[run]") if run_t is not None else {}
    if run.get("window", "all") not in WINDOWS:
        raise (run_t or root).error("window", f"must be one of {', '.join(WINDOWS)}")
    base_over = root.table("overrides", None)
    overrides = _settings(base_over, kind, "[overrides]") if base_over is not None else {}
    if quick and quick_t is not None and quick_t.has("overrides"):
        overrides.update(_settings(quick_t.table("overrides"), kind, "[quick.overrides]"))
    grid = _grid(pick("grid"), "grid")
    cases: dict = {}
    cases_t = root.table("cases", None)
    if cases_t is not None:
        for param in list(cases_t.data):
            sub = cases_t.table(param)
            cases[param] = {value: _settings(sub.table(value), kind, "a case") for value in list(sub.data)}
            sub.finish()
        cases_t.finish()
    for product in grid:
        for key, values in product.items():
            for v in values:
                if key in cases and v not in cases[key]:
                    raise root.error(f"grid.{key}", f"value {v!r} has no [cases.{key}.{v}] entry")
                if isinstance(v, str) and key not in cases and key not in TEXT_KEYS:
                    raise root.error(f"grid.{key}", f"string value {v!r} needs a [cases.{key}] table")
    for settings in [run, overrides] + [c for param in cases.values() for c in param.values()]:
        if "engine" in settings:             # a file, relative to the study file
            engine = (path.parent / str(settings["engine"])).resolve()
            if not engine.is_file():
                raise root.error("run.engine", f"engine file not found: {engine}")
            settings["engine"] = str(engine)
    pressures = {}
    press_t = root.table("pressure", None)
    if press_t is not None:
        for pname in list(press_t.data):
            sub = press_t.table(pname)
            theta, p = sub.raw("theta_deg"), sub.raw("p_MPa")
            if (not isinstance(theta, list) or not isinstance(p, list) or len(theta) != len(p) or len(theta) < 2
                    or any(b <= a for a, b in zip(theta, theta[1:]))):
                raise sub.error("theta_deg", "theta_deg and p_MPa must be equal-length lists, angles increasing")
            pressures[pname] = (np.radians(np.asarray(theta, float)), np.asarray(p, float) * 1e6)
            sub.finish()
        press_t.finish()
    spec = StudySpec(
        name=stem, path=path, title=root.str("title"), cite=root.str("cite", stem), source=root.str("source"),
        purpose=root.str("purpose", ""),
        kind=kind, model=model, run=run, overrides=overrides, grid=grid, cases=cases, pressures=pressures,
        metrics=root.str_list("metrics"), traces=root.str_list("traces", ()),
        trace_at=_selectors(pick("trace_at"), "trace_at") if root.has("traces") else (),
        sensitivity_at=_selectors(pick("sensitivity_at"), "sensitivity_at") or (),
        assumptions=tuple(_assumption(t, kind, reset_at=quick and quick_t is not None
                                      and quick_t.has("sensitivity_at")) for t in root.tables("assumption")),
        published=tuple(_published(t) for t in root.tables("published")),
        quick=quick, extra=dict(root.raw("extra", {})))
    for key in ("run", "grid", "trace_at", "sensitivity_at"):   # replaced by [quick] ones: still legal keys
        root.raw(key, None)
    if quick_t is not None:
        for key in ("run", "overrides", "grid", "trace_at", "sensitivity_at"):
            quick_t.raw(key, None)
        quick_t.finish()
    root.finish()
    for a in spec.assumptions:
        if "engine" in a.alternative:        # a file, relative to the study file
            engine = (path.parent / str(a.alternative["engine"])).resolve()
            if not engine.is_file():
                raise root.error(f"assumption.{a.id}.alternative.engine", f"engine file not found: {engine}")
            a.alternative["engine"] = str(engine)
        if a.at_grid and max(a.at_grid) > len(spec.grid):
            raise root.error(f"assumption.{a.id}.at_grid", f"the study has {len(spec.grid)} [[grid]] products")
    known = {a.id for a in spec.assumptions if a.alternative}
    for p in spec.published:
        for b in p.band:
            if b not in known:
                raise root.error(f"published.{p.id}.band", f"{b!r} is not an assumption with an alternative")
    ids = [a.id for a in spec.assumptions] + [p.id for p in spec.published]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise root.error("assumption", f"duplicate id {dup[0]!r}")
    return spec
