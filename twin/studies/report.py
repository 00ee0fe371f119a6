"""What every study report shares: verdicts, the sensitivity rows, ``report.md``, figure helpers.

A study module's ``report(ctx)`` computes its values (one per published id of
the study file), draws its figures and returns a :class:`Report`; this module
judges each value against the published number (the ``check`` of the study
file), builds the assumption/sensitivity table from the variant rows and
writes ``report.md``. Thesis conventions for figures (studies.md §0) live
here once: crank angle from BDC (:func:`bdc_axis`) and the friction sign
(:func:`thesis_friction`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..files import atomic_output

__all__ = ["Value", "Report", "StudyContext", "verdict", "write_report", "bdc_axis", "thesis_friction", "pyplot",
           "fmt", "save", "sensitivity_rows", "last_cycle", "explain", "window"]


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

        overrides = {k: v for k, v in {**self.spec.overrides, **self.sets}.items() if k not in RUN_KEYS}
        return ringpack.apply_overrides(ringpack.load_model(self.spec.model), overrides)

    def column(self, rows: list[dict], name: str) -> np.ndarray:
        return np.array([float(r.get(name, math.nan)) for r in rows])


def explain(values: dict, why: dict) -> None:
    """Attach the study's explanation of a disagreement (``why[id]``) to the values computed."""
    from dataclasses import replace

    for key, text in why.items():
        if key in values and not values[key].why:
            values[key] = replace(values[key], why=text)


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


def verdict(p, v: Value | None) -> str:
    """'agrees' / 'disagrees (...)' / 'not computed' / 'shown' for one published entry."""
    if p.check == "info" and v is not None and (v.value is not None or v.text):
        return "shown"
    if v is None or v.value is None or (isinstance(v.value, float) and not math.isfinite(v.value)):
        return "not computed"
    x = v.value
    if p.check == "trend":
        return "agrees" if bool(x) == bool(p.thesis if isinstance(p.thesis, bool) else True) else "disagrees"
    t = p.thesis
    if p.check == "rel":
        dev = float(x) / float(t) - 1.0
        return "agrees" if abs(dev) <= p.tol else f"disagrees ({dev:+.0%})"
    if p.check == "abs":
        dev = float(x) - float(t)
        return "agrees" if abs(dev) <= p.tol else f"disagrees ({dev:+.3g} {p.unit})".replace(" )", ")")
    if p.check == "range":
        lo, hi = float(t[0]), float(t[1])
        pad = p.tol * (hi - lo)
        if lo - pad <= float(x) <= hi + pad:
            return "agrees"
        off = float(x) - (hi if float(x) > hi else lo)
        return f"disagrees ({off:+.3g} {p.unit} outside)".replace("  ", " ")
    if p.check == "below":
        return "agrees" if float(x) < float(t) * (1 + p.tol) else f"disagrees ({float(x) / float(t) - 1:+.0%})"
    if p.check == "above":
        return "agrees" if float(x) > float(t) * (1 - p.tol) else f"disagrees ({float(x) / float(t) - 1:+.0%})"
    raise ValueError(f"unknown check {p.check!r}")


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
        effect = "<br>".join(changes) if changes else "(no rerun: stated choice)"
        out.append([a.id, a.text, a.basis, a.alternative_text or "–", effect])
    return out


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    esc = [[str(c).replace("|", "\\|").replace("\n", " ") for c in row] for row in rows]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in esc]
    return "\n".join(lines)


def verdict_rows(spec, report: Report) -> list[list[str]]:
    """``quantity | this project | thesis | tag | verdict`` for every published entry."""
    rows = []
    for p in spec.published:
        v = report.values.get(p.id)
        shown = (v.text or fmt(v.value)) if v is not None else "–"
        judged = verdict(p, v)
        if v is not None and v.why and judged.startswith("disagrees"):
            judged += f": {v.why}"
        thesis = _thesis_text(p) + (f" ({p.note})" if p.note else "")
        rows.append([p.quantity, shown, thesis, f"[{p.tag}]", judged])
    return rows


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
    lines += ["## Published results and this project", "",
              _md_table(["quantity", "this project", "thesis", "tag", "verdict"], verdict_rows(spec, report)), ""]
    lines += [f"Tags: [T] table value, [S] stated in the text, [A] read from an axis or colour-bar window, "
              f"[D] derived from the stated inputs (a check, not published).", ""]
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
        lines += ["## Failed points", ""]
        lines += [f"- {', '.join(f'{k}={r[k]}' for k in spec.grid_keys() if k in r)} "
                  f"{('[' + r['variant'] + '] ') if r.get('variant') else ''}{r.get('message', '')}"
                  for r in failed[:20]]
        lines.append("")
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
