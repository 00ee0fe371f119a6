"""What every study report shares: verdicts, the sensitivity rows, ``report.md``, figure helpers.

A study module's ``report(ctx)`` computes its values (one per published id of
the study file), draws its figures and returns a :class:`Report`; this module
judges each value against the published number (the ``check`` of the study
file, :func:`judge`), builds the assumption/sensitivity table from the variant
rows and writes ``report.md``. Only the rows whose ``role`` is "prediction"
are counted; the others (calibrated, true by construction, derived [D],
re-interpreted, context) are listed apart, each with what it is. A value
decided by differences below the row's noise threshold is "not resolved"; a
value whose verdict changes under the alternatives of its ``band`` (inputs
the source leaves unstated, other readings of the sentence) "depends"
(:func:`attach_bands`). Every explanation (``Value.why``) is computed by the
study module from the points it explains and the inputs the run used. Thesis
conventions for figures (studies.md §0) live here once: crank angle from BDC
(:func:`bdc_axis`) and the friction sign (:func:`thesis_friction`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..files import atomic_output

__all__ = ["Value", "Report", "StudyContext", "verdict", "judge", "write_report", "bdc_axis", "thesis_friction",
           "pyplot", "fmt", "save", "sensitivity_rows", "last_cycle", "window", "attach_bands",
           "STATUSES", "ROLE_NAMES"]

#: What a verdict says, in the order the counts list them. "depends": the verdict changes with an input the
#: source leaves unstated (the row's band); "not resolved": decided by differences below the noise threshold.
STATUSES = ("agrees", "disagrees", "depends", "not resolved", "not computed", "shown")
#: How the pages name the roles of the rows that are not counted.
ROLE_NAMES = {"calibrated": "calibrated", "construction": "true by construction", "derived": "derived [D]",
              "reinterpreted": "re-interpreted", "context": "context"}


@dataclass(frozen=True)
class Value:
    """This project's value of one published quantity.

    ``value`` is a number (judged by the check), a bool (trend sentences) or
    None (not computable); ``text`` is what the table shows; ``why`` explains a
    disagreement (model element, unstated input).
    """

    value: object
    text: str = ""
    why: str = ""
    span: tuple | None = None       # (lowest, highest) of the values a range/ratio row judges together
    spread: float | None = None     # relative size of the differences that decide the value (vs the row's noise)
    edge: bool = False              # an optimum at the end of the grid: not bracketed
    band: tuple = ()                # ((label, Value), ...): the value under the alternatives of the row's band


@dataclass
class Report:
    """What a study module returns; :func:`write_report` turns it into report.md."""

    values: dict = field(default_factory=dict)
    figures: list = field(default_factory=list)       # (file name, caption)
    key_figure: str = ""
    notes: list = field(default_factory=list)         # paragraphs after the verdict table
    tables: list = field(default_factory=list)        # (title, header list, rows) study-specific tables
    summary: str = ""                                 # one line for validation.md (default: first disagreements)

    def add_figure(self, fig, folder: Path, name: str, caption: str, key: bool = False) -> None:
        """Lay ``fig`` out, write ``folder/name`` (the key figure also small, for the docs) and list it."""
        fig.tight_layout()
        save(fig, folder / name, folder / "small" / "key.png" if key else None)
        self.figures.append((name, caption))
        if key:
            self.key_figure = name


@dataclass
class StudyContext:
    """A finished study run as its report module sees it."""

    spec: object
    out: Path
    rows: list
    traces_dir: Path
    sets: dict
    sensitivity_points: dict = field(default_factory=dict)   # assumption id -> its rerun points
    alternative: dict = field(default_factory=dict)          # a band's assumption alternative (its model keys apply)
    draw: bool = True                                        # draw the figures (not for a band's values)

    def ok_rows(self, variant: str = "") -> list[dict]:
        return [r for r in self.rows if r.get("status") == "ok" and r.get("variant", "") == variant]

    def find(self, variant: str = "", **values) -> dict | None:
        """The ok row whose parameters equal ``values`` (override names with brackets: pass a dict)."""
        return self.find_point(values, variant)

    def find_point(self, point: dict, variant: str = "") -> dict | None:
        for r in self.ok_rows(variant):
            if all(_same(r.get(k), v) for k, v in point.items()):
                return r
        return None

    def traces(self, row: dict) -> dict | None:
        """The traces saved for a row (None if none were kept)."""
        path = self.traces_dir / f"{row['point_id']}.npz"
        if not path.is_file():
            return None
        with np.load(path) as z:
            return {k: z[k] for k in z.files}

    def model(self):
        """The study's model with its ``[overrides]`` and the run's ``--set`` values (model keys only)."""
        import ringpack

        from .spec import RUN_KEYS

        overrides = {k: v for k, v in {**self.spec.overrides, **self.sets, **self.alternative}.items()
                     if k not in RUN_KEYS}
        return ringpack.apply_overrides(ringpack.load_model(self.spec.model), overrides)

    def settings_of(self, row: dict) -> dict:
        """The resolved settings (run keys and overrides) a row ran with: its point, its variant, the --set values."""
        from .points import resolve

        point = {k: row[k] for k in self.spec.grid_keys() if k in row}
        out = resolve(self.spec, point, row.get("variant", ""), self.sets)
        out.update(self.alternative)
        return out

    def column(self, rows: list[dict], name: str) -> np.ndarray:
        return np.array([float(r.get(name, math.nan)) for r in rows])


def _same(a, b) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-12)
    return a == b


def fmt(x, digits: int = 3) -> str:
    """A number with ``digits`` significant digits ('–' for None/NaN)."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, float)):
        return f"{x:.{digits}g}"
    return str(x)


def _thesis_text(p) -> str:
    t = p.thesis
    if isinstance(t, list):
        return f"{fmt(t[0])}–{fmt(t[1])} {p.unit}".strip()
    if isinstance(t, bool):
        return "holds" if t else "does not hold"
    if isinstance(t, (int, float)):
        bound = {"below": "< ", "above": "> "}.get(p.check, "")
        return f"{bound}{fmt(t, 4)} {p.unit}".strip()
    return str(t)


def _finite(x) -> bool:
    return x is not None and not (isinstance(x, float) and not math.isfinite(x))


def _single(p, v: Value | None) -> tuple[str, str]:
    """(status, text) of one value against one published entry, without its band."""
    if p.check == "info" and v is not None and (v.value is not None or v.text):
        return "shown", "shown"
    if v is None or not _finite(v.value):
        return "not computed", "not computed"
    if p.noise > 0.0 and v.spread is not None and math.isfinite(v.spread) and v.spread < p.noise:
        return "not resolved", (f"not resolved: decided by differences of {100 * v.spread:.2g} %, below the "
                                f"{100 * p.noise:.2g} % noise threshold")
    x = v.value
    if p.check == "trend":
        ok = bool(x) == bool(p.thesis if isinstance(p.thesis, bool) else True)
        return ("agrees", "agrees") if ok else ("disagrees", "disagrees")
    t = p.thesis
    if v.edge and p.check in ("abs", "rel") and not math.isclose(float(x), float(t)):
        return "disagrees", f"disagrees ({float(x) - float(t):+.3g} {p.unit}: at the grid's end, not bracketed)".replace(
            " :", ":")
    if p.check == "rel":
        dev = float(x) / float(t) - 1.0
        return ("agrees", "agrees") if abs(dev) <= p.tol else ("disagrees", f"disagrees ({dev:+.0%})")
    if p.check == "abs":
        dev = float(x) - float(t)
        return ("agrees", "agrees") if abs(dev) <= p.tol else (
            "disagrees", f"disagrees ({dev:+.3g} {p.unit})".replace(" )", ")"))
    if p.check in ("range", "ratio"):
        lo, hi = float(t[0]), float(t[1])
        pad = p.tol * (hi - lo)
        xs = [float(a) for a in (v.span if v.span is not None else (x, x))]
        outside = [a - (hi if a > hi else lo) for a in xs if not lo - pad <= a <= hi + pad]
        if not outside:
            return "agrees", "agrees"
        off = max(outside, key=abs)
        if p.check == "ratio":
            worst = xs[0] if abs(xs[0] - (lo + hi) / 2) > abs(xs[-1] - (lo + hi) / 2) else xs[-1]
            return "disagrees", f"disagrees (×{worst:.3g}; the stated magnitude ×{fmt(lo)}–{fmt(hi)})"
        return "disagrees", f"disagrees ({off:+.3g} {p.unit} outside)".replace(" )", ")").replace("  ", " ")
    if p.check == "below":
        ok = float(x) < float(t) * (1 + p.tol)
        return ("agrees", "agrees") if ok else ("disagrees", f"disagrees ({float(x) / float(t) - 1:+.0%})")
    if p.check == "above":
        ok = float(x) > float(t) * (1 - p.tol)
        return ("agrees", "agrees") if ok else ("disagrees", f"disagrees ({float(x) / float(t) - 1:+.0%})")
    raise ValueError(f"unknown check {p.check!r}")


def judge(p, v: Value | None) -> tuple[str, str]:
    """(status, text) of a published entry: one of :data:`STATUSES` and the verdict cell's words.

    A value with a band (the same quantity under alternatives of inputs the
    source leaves unstated, or under another reading of the sentence) agrees
    only if it agrees under every one; if the verdicts differ it "depends".
    """
    status, text = _single(p, v)
    bands = [(label, _single(p, bv)) for label, bv in (v.band if v is not None else ())]
    bands = [(label, s) for label, s in bands if s[0] != "not computed"]
    if not bands or status in ("shown", "not computed"):
        return status, text
    if all(s[0] == status for _, s in bands):
        also = "; ".join(f"{label}: {s[1]}" if s[1] != text else label for label, s in bands)
        return status, f"{text} (also at {also})"
    parts = [f"{text} as assumed"] + [f"{s[1]} at {label}" for label, s in bands]
    return "depends", "depends on an unstated input or reading: " + "; ".join(parts)


def verdict(p, v: Value | None) -> str:
    """'agrees' / 'disagrees (...)' / 'depends …' / 'not resolved …' / 'not computed' / 'shown' (see :func:`judge`)."""
    return judge(p, v)[1]


def attach_bands(ctx: StudyContext, module, report: Report) -> None:
    """Judge the rows with a ``band`` also under each of those assumptions' alternatives.

    The study module's report runs again on the alternative's rows (relabelled
    as the study's own; with ``fill``, the study's rows stand for the points not
    rerun), without figures; its value of each banded row joins the row's band.
    Only an alternative rerun over whole grid products (``at_grid``) or with
    ``fill`` makes a band: a trend evaluated on a few rerun points would hold
    vacuously.
    """
    from dataclasses import replace

    spec = ctx.spec
    keys = spec.grid_keys()
    for a in spec.assumptions:
        rows_for = [p for p in spec.published if a.id in p.band]
        alt_rows = [dict(r, variant="") for r in ctx.rows if r.get("variant") == a.id and r.get("status") == "ok"]
        if not rows_for or not alt_rows or not (a.fill or a.at_grid):
            continue            # a band needs the alternative over whole grid products (or the study's rows beside)
        if a.fill:
            covered = {tuple(r.get(k) for k in keys) for r in alt_rows}
            alt_rows += [r for r in ctx.ok_rows() if tuple(r.get(k) for k in keys) not in covered]
        alt_ctx = StudyContext(spec, ctx.out, alt_rows, ctx.traces_dir, ctx.sets, {}, dict(a.alternative), False)
        try:
            alt = module.report(alt_ctx)
        except Exception as exc:  # a band the module cannot evaluate on the rerun points: say so, keep the study
            report.notes.append(f"The values under {a.alternative_text or a.id} were not computed: "
                                f"{type(exc).__name__}: {exc}")
            continue
        label = a.label or a.alternative_text or a.id
        for p in rows_for:
            v, av = report.values.get(p.id), alt.values.get(p.id)
            if v is not None and av is not None:
                report.values[p.id] = replace(v, band=v.band + ((label, av),))


def sensitivity_rows(ctx: StudyContext, metrics: list[str]) -> list[list[str]]:
    """One row per assumption: the value taken, the alternative, the change of ``metrics``.

    The change is measured on the assumption's points (``at``, else the
    study's ``sensitivity_at``): variant row against the study's own row there.
    """
    out = []
    for a in ctx.spec.assumptions:
        changes = []
        if a.alternative:
            for point in ctx.sensitivity_points.get(a.id, []):
                base, alt = ctx.find_point(point), ctx.find_point(point, a.id)
                where = ", ".join(f"{k} = {fmt(v)}" for k, v in point.items())
                if base is None or alt is None:
                    changes.append(f"{where}: not run")
                    continue
                parts = []
                for m in metrics:
                    b, c = float(base.get(m, math.nan)), float(alt.get(m, math.nan))
                    rel = f" ({c / b - 1:+.0%})" if b and math.isfinite(b) and math.isfinite(c) else ""
                    parts.append(f"{m} {fmt(b)} → {fmt(c)}{rel}")
                changes.append(f"{where}: " + "; ".join(parts))
        effect = "<br>".join(changes) if changes else ("(not rerun on this grid)" if a.alternative
                                                       else "(no rerun: stated choice)")
        replaced = {k: v for k, v in ctx.sets.items() if k in a.alternative}
        text = a.text if not replaced else ("replaced in this run by --set " + ", ".join(
            f"{k} = {fmt(v)}" for k, v in replaced.items()) + f" (the study's own: {a.text})")
        out.append([a.id, text, a.basis, a.alternative_text or "–", effect])
    return out


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    esc = [[str(c).replace("|", "\\|").replace("\n", " ") for c in row] for row in rows]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in esc]
    return "\n".join(lines)


def _shown(v: Value | None) -> str:
    if v is None:
        return "–"
    text = v.text or fmt(v.value)
    for label, bv in v.band:
        text += f"; {label}: {bv.text or fmt(bv.value)}"
    return text


def verdict_rows(spec, report: Report, counted: bool | None = None) -> list[list[str]]:
    """``quantity | this project | thesis | tag | verdict`` for every published entry (``counted``: only the
    predictions, True, or only the other rows, False, with their role and what they are in the verdict cell)."""
    rows = []
    for p in spec.published:
        if counted is not None and p.counted != counted:
            continue
        v = report.values.get(p.id)
        status, judged = judge(p, v)
        if v is not None and v.why and status == "disagrees":
            judged += f": {v.why}"
        elif v is not None and v.why and status == "depends":
            judged += f" — as assumed, {v.why}"
        if not p.counted:
            judged = f"{ROLE_NAMES[p.role]}, not counted — {judged}" + (f" ({p.role_note})" if p.role_note else "")
        thesis = _thesis_text(p) + (f" ({p.note})" if p.note else "")
        if p.role == "derived":
            thesis = f"not a thesis result: {thesis}"
        rows.append([p.quantity, _shown(v), thesis, f"[{p.tag}]", judged])
    return rows


def failed_point_lines(spec, failed: list[dict], limit: int = 20) -> list[str]:
    """Markdown list items naming each failed point (its grid values, its variant) and its error."""
    lines = [f"- {', '.join(f'{k}={r[k]}' for k in spec.grid_keys() if k in r)} "
             f"{('[' + r['variant'] + '] ') if r.get('variant') else ''}{r.get('message', '')}" for r in failed[:limit]]
    if len(failed) > limit:
        lines.append(f"- ... and {len(failed) - limit} more (points.csv)")
    return lines


VERDICT_RULES = ("Verdicts: *agrees* within the tolerance the study file states (on the stated side of a bound, "
                 "every value of a range inside it, a ratio inside the stated magnitude, or the trend sentence "
                 "holds); *disagrees (…)* by how much and, where computed, why; *depends on an unstated input or "
                 "reading*: the verdict changes between the values of an input the source does not give, or "
                 "between two readings of its sentence (each shown); *not resolved*: decided by differences below "
                 "the stated noise threshold; an optimum at the end of the grid is not bracketed and agrees only "
                 "with a thesis value at that end.")


def write_report(ctx: StudyContext, report: Report, sensitivity_metrics: list[str]) -> Path:
    """Write ``report.md`` in the study's folder; returns its path."""
    spec = ctx.spec
    failed = [r for r in ctx.rows if r.get("status") != "ok"]
    lines = [f"# {spec.title}", "", f"Source: {spec.source}.", ""]
    if spec.purpose:
        lines += [spec.purpose, ""]
    run = ", ".join(f"{k} = {v}" for k, v in spec.run.items())
    over = ", ".join(f"`{k}` = {v}" for k, v in spec.overrides.items())
    lines += [f"Study file `models/studies/{spec.name}.toml`{' (--quick grid)' if spec.quick else ''}; "
              f"run: {run or 'defaults'}; overrides: {over or 'none'}"
              + (f"; --set: {', '.join(f'`{k}` = {v}' for k, v in ctx.sets.items())}" if ctx.sets else "")
              + f". {len(ctx.ok_rows())} points ok, {len(failed)} failed.", ""]
    header = ["quantity", "this project", "thesis", "tag", "verdict"]
    lines += ["## Published results and this project", "",
              "Predictions of the thesis (counted in the study's agree/total):", "",
              _md_table(header, verdict_rows(spec, report, counted=True)), ""]
    others = verdict_rows(spec, report, counted=False)
    if others:
        lines += ["Not counted: rows calibrated to the thesis, true by construction, derived here [D], "
                  "re-interpreted, or context (each says what it is):", "", _md_table(header, others), ""]
    lines += ["Tags: [T] table value, [S] stated in the text, [A] read from an axis or colour-bar window, "
              "[D] derived from the stated inputs (a check, not published). " + VERDICT_RULES, ""]
    for para in report.notes:
        lines += [para, ""]
    for title, header, rows in report.tables:
        lines += [f"### {title}", "", _md_table(header, rows), ""]
    lines += ["## Assumptions (what the source leaves unstated) and their sensitivity", "",
              _md_table(["id", "assumption", "basis", "alternative", "effect of the alternative"],
                        sensitivity_rows(ctx, sensitivity_metrics)), ""]
    if report.figures:
        lines += ["## Figures", ""]
        for name, caption in report.figures:
            lines += [f"![{caption}]({name})", "", f"*{caption}*", ""]
    if failed:
        lines += ["## Failed points", ""] + failed_point_lines(spec, failed) + [""]
    path = ctx.out / "report.md"
    with atomic_output(path) as part:
        part.write_text("\n".join(lines), encoding="utf-8")
    return path


# ---------------------------------------------------------------- figures
def pyplot():
    """matplotlib.pyplot on the Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, path: Path, small: Path | None = None) -> None:
    """Write ``fig`` to ``path`` (110 dpi) and, if given, a small copy (55 dpi) for the docs; whole or absent."""
    try:
        with atomic_output(path) as part:
            fig.savefig(part, dpi=110, format="png")
        if small is not None:
            small.parent.mkdir(parents=True, exist_ok=True)
            with atomic_output(small) as part:
                fig.savefig(part, dpi=55, format="png")
    finally:
        pyplot().close(fig)


def window(ax, low: float, high: float, values) -> None:
    """The thesis's axis window on ``ax``: shaded, and the axis widened where this project's values leave it."""
    finite = [float(x) for x in np.ravel(values) if np.isfinite(x)]
    lo, hi = min([low] + finite), max([high] + finite)
    pad = 0.05 * (hi - lo) if (lo < low or hi > high) else 0.0
    ax.axhspan(low, high, color="0.9", zorder=0, label="thesis window")
    ax.set_ylim(lo - pad if lo < low else low, hi + pad if hi > high else high)


def last_cycle(traces: dict, degrees: float = 360.0) -> np.ndarray:
    """Mask of the steps in the last ``degrees`` of crank angle of a point's traces."""
    theta = traces["theta_deg"]
    return theta > theta[-1] - degrees + 1e-9


def bdc_axis(theta_deg: np.ndarray) -> np.ndarray:
    """Crank angle with θ = 0 at BDC (thesis Ch.2, Ch.3, Ch.5), from the model's TDC origin. [deg]"""
    return np.asarray(theta_deg) - 180.0


def thesis_friction(force: np.ndarray) -> np.ndarray:
    """The thesis's friction sign: the force on the liner, + toward TDC (the model's, flipped). [N]"""
    return -np.asarray(force)
