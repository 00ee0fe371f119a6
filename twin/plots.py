"""PNG plots of a recorded run (``twin replay --plot DIR``), from the per-cycle aggregates of :mod:`twin.plotdata`.

Readable at any length (8 cycles or 2,000), because each plot shows an
aggregate, never every sample:

- ``films.png``: the film under each ring vs crank angle: the band between
  the smallest and largest value over every whole cycle (grey), and the
  cycles of :class:`twin.aggregates.AngleCurves` (all up to 24, else 24 spread
  evenly) as lines coloured by cycle (a legend up to 8, a colour bar beyond).
  The film is ``h_gap`` (the expected film gap, > 0) where the recording has
  it, else ``h_min``; the log axis is clipped to [0.01 um, ...]: a smaller
  value (a floor film, contact) is drawn on the axis' bottom edge.
- ``friction.png``: friction force vs crank angle: each ring and the pack in
  the last whole cycle; the pack's band over every whole cycle and its kept
  cycles.
- ``liner_film.png``: the oil film on the liner (colour, um) over liner height
  (TDC at the top): time-resolved over the whole run when it has at most 12
  cycles; for a longer run, the film averaged over each cycle against the
  cycle number, and the last 12 cycles time-resolved below it.
- ``consumption.png``: oil consumed (top ring to the combustion chamber) and
  drained (bottom ring to the scavenge space) per stroke (per cycle beyond 12
  cycles) on linear axes from zero (a bar far above the rest, the first
  stroke taking the initial film, is cut at the axis and labelled with its
  value; zero bars are marked); consumption per cycle and, as running
  averages over the run, consumption and feed rate [g/kWh].
- ``oil_balance.png``: where the oil went: consumed, drained, on the liner, in
  the banks in front of the rings and in the films under them, stacked, against
  the oil in the model at the start plus the oil injected (cumulative).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .aggregates import WINDOW_CYCLES
from .files import atomic_output
from .plotdata import PlotData
from .table import FILM_SHOWN_FROM

__all__ = ["make_plots", "oil_leaving", "LEGEND_CYCLES", "STROKE_BARS_CYCLES", "PLOTS"]

#: The files :func:`make_plots` writes (those whose channels are in the recording).
PLOTS = ("films.png", "friction.png", "liner_film.png", "consumption.png", "oil_balance.png")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, plt, path: Path) -> Path:
    """Write (PNG, 110 dpi; the figures lay themselves out: constrained layout) and close a figure; returns its path."""
    try:
        with atomic_output(path) as part:
            fig.savefig(part, dpi=110, format="png")
    finally:
        plt.close(fig)
    return path


#: Cycles up to which a plot has a legend of its cycles; a colour bar beyond.
LEGEND_CYCLES = 8
#: Lower end of the film axes: films below it are drawn at it (as the summary table shows them). [m]
FILM_FLOOR = FILM_SHOWN_FROM


def _cycle_colours(plt, fig, axes, cycles: list[int]):
    """``colour(cycle)``; adds a colour bar of the cycles to ``fig`` if there are more than :data:`LEGEND_CYCLES`."""
    import matplotlib as mpl

    cmap = plt.get_cmap("viridis")
    lo, hi = (min(cycles), max(cycles)) if cycles else (0, 1)
    norm = mpl.colors.Normalize(vmin=lo, vmax=max(hi, lo + 1))
    if len(cycles) > LEGEND_CYCLES:
        bar = fig.colorbar(mpl.cm.ScalarMappable(norm=norm, cmap=cmap), ax=axes, fraction=0.03, pad=0.02)
        bar.set_label("engine cycle")
        bar.locator = mpl.ticker.MaxNLocator(integer=True)
        bar.update_ticks()
    return lambda c: cmap(norm(c))


def _line(ax, x, y, **kw) -> None:
    """``y`` against ``x`` where ``y`` is finite (empty bins are left out, the line joins the rest)."""
    ok = np.isfinite(y)
    if np.any(ok):
        ax.plot(x[ok], y[ok], **kw)


def _band(ax, curves, scale: float, floor: float | None = None) -> None:
    lo, hi = curves.lo * scale, curves.hi * scale
    if floor is not None:
        lo, hi = np.maximum(lo, floor), np.maximum(hi, floor)
    ok = np.isfinite(lo) & np.isfinite(hi)
    if np.any(ok):
        ax.fill_between(curves.angles_deg[ok], lo[ok], hi[ok], color="0.85", lw=0,
                        label=f"range over {curves.whole} whole cycles")


def _kept_note(curves) -> str:
    return "every cycle" if curves.stride == 1 else f"every {curves.stride}th cycle"


def _films(data: PlotData, plt, out: Path) -> Path | None:
    rings = [k for k in data.rings if data.films[k].whole]
    if not rings or not data.has_engine:
        return None
    n = len(rings)
    cols = 2 if n > 1 else 1
    fig, axes = plt.subplots(math.ceil(n / cols), cols, figsize=(11, 3.2 * math.ceil(n / cols)), squeeze=False,
                             sharex=True, layout="constrained")
    cycles = sorted({c for k in rings for c in data.films[k].kept})
    colour = _cycle_colours(plt, fig, axes, cycles)
    floor = FILM_FLOOR * 1e6
    for ax, k in zip(axes.flat, rings):
        curves = data.films[k]
        _band(ax, curves, 1e6, floor)
        for c, curve in sorted(curves.kept.items()):
            _line(ax, curves.angles_deg, np.maximum(curve * 1e6, floor), color=colour(c), lw=1.1, label=f"cycle {c}")
        ax.set_yscale("log")
        top = np.nanmax(curves.hi) * 1e6 * 1.5 if np.any(np.isfinite(curves.hi)) else 10.0
        ax.set_ylim(floor, max(top, 2 * floor))
        below = bool(np.nanmin(curves.lo) < FILM_FLOOR) if np.any(np.isfinite(curves.lo)) else False
        ax.set_title(f"ring {k}" + (f" (values below {floor:g} um drawn at the axis)" if below else ""), fontsize=10)
        ax.set_ylabel(f"{data.film} [um]")
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("crank angle [deg], 0 = TDC")
        ax.set_xticks(range(0, 361, 60))
    if len(cycles) <= LEGEND_CYCLES:
        axes.flat[0].legend(fontsize=7, ncol=2)
    what = "expected film gap h_gap" if data.film == "h_gap" else "minimum film thickness h_min"
    fig.suptitle(f"Oil film under each ring: {what} ({_kept_note(data.films[rings[0]])} drawn, "
                 f"{data.films[rings[0]].whole} whole cycles in the grey range)")
    return _save(fig, plt, out / "films.png")


def _friction(data: PlotData, plt, out: Path) -> Path | None:
    pack = data.pack_friction
    if pack.last is None or not data.has_engine:
        return None
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 7), sharex=True, layout="constrained")
    last, curve = pack.last
    x = pack.angles_deg
    for k in data.rings:
        ring = data.ring_friction[k].last
        if ring is not None and ring[0] == last:
            _line(ax1, x, ring[1], lw=1, label=f"ring {k}")
    _line(ax1, x, curve, color="k", lw=2, label="pack")
    ax1.set_title(f"Friction force on the rings, cycle {last} (the last whole one; positive toward TDC)")
    ax1.set_ylabel("F_fric [N]")
    ax1.legend(fontsize=8)
    cycles = sorted(pack.kept)
    colour = _cycle_colours(plt, fig, ax2, cycles)
    _band(ax2, pack, 1.0)
    for c, kept in sorted(pack.kept.items()):
        _line(ax2, x, kept, color=colour(c), lw=1, label=f"cycle {c}")
    ax2.set_title(f"Pack friction force: {_kept_note(pack)} of {pack.whole} whole cycles, and their range", fontsize=10)
    ax2.set_ylabel("F_fric [N]")
    ax2.set_xlabel("crank angle [deg], 0 = TDC")
    ax2.set_xticks(range(0, 361, 60))
    if len(cycles) <= LEGEND_CYCLES:
        ax2.legend(fontsize=7, ncol=3)
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    return _save(fig, plt, out / "friction.png")


def _load_steps(ax, rows: list[dict], x_key: str) -> None:
    """The mean load of each cycle as steps (over time, or over the cycle number)."""
    if not rows:
        return
    if x_key == "time":
        xs = [v for r in rows for v in (r["t_start"], r["t_end"])]
    else:
        xs = [v for r in rows for v in (r["cycle"] - 0.5, r["cycle"] + 0.5)]
    ys = [100 * r["load_mean"] for r in rows for _ in (0, 1)]
    ax.plot(xs, ys, "k")
    ax.set_ylabel("load [%]")
    ax.grid(True, alpha=0.3)


def _window_map(fig, ax, data: PlotData, vmax: float | None):
    t = [s[0] for cycle in data.liner.window for s in cycle[2]]
    h = np.array([s[1] for cycle in data.liner.window for s in cycle[2]]) * 1e6
    mesh = ax.pcolormesh(np.array(t), data.liner.y, h.T, shading="nearest", cmap="magma", vmin=0, vmax=vmax)
    ax.invert_yaxis()
    ax.set_ylabel("liner position below TDC [m]")
    ax.set_xlabel("time [s]")
    return mesh


def _liner(data: PlotData, rows: list[dict], plt, out: Path) -> Path | None:
    liner = data.liner
    if liner.y is None or liner.samples < 2:
        return None
    y = liner.y
    spacing = f", {np.median(np.diff(y)) * 1e3:.2f} mm apart" if y.size > 1 else ""
    per = max(c[1] for c in liner.window)
    every = f"every {data.liner_every} steps" + (f" (every {per}th of those kept)" if per > 1 else "")
    if len(liner.columns) <= WINDOW_CYCLES:
        fig, (ax0, ax1) = plt.subplots(2, 1, figsize=(10, 7), sharex=True, gridspec_kw={"height_ratios": [1, 4]},
                                       layout="constrained")
        _load_steps(ax0, rows, "time")
        mesh = _window_map(fig, ax1, data, None)
        fig.colorbar(mesh, ax=ax1, label="oil film on the liner [um]", orientation="horizontal", fraction=0.05)
        ax0.set_title(f"Liner oil film evolution ({y.size} liner samples{spacing}, {every})")
        return _save(fig, plt, out / "liner_film.png")
    fig, (ax0, ax1, ax2) = plt.subplots(3, 1, figsize=(10, 11), gridspec_kw={"height_ratios": [1, 4, 4]},
                                        layout="constrained")
    _load_steps(ax0, rows, "cycle")
    x = np.array([(c[0] + c[1]) / 2 for c in liner.columns], dtype=float)
    h = np.array([c[2] for c in liner.columns]) * 1e6
    window = np.array([s[1] for cycle in liner.window for s in cycle[2]])
    finite = np.concatenate([h[np.isfinite(h)], window[np.isfinite(window)] * 1e6])
    vmax = float(np.percentile(finite, 99.5)) if finite.size else None
    mesh = ax1.pcolormesh(x, y, h.T, shading="nearest", cmap="magma", vmin=0, vmax=vmax)
    ax1.invert_yaxis()
    ax1.set_ylabel("liner position below TDC [m]")
    ax1.set_xlabel("engine cycle")
    ax0.sharex(ax1)
    group = liner.cycles_per_column
    ax1.set_title("mean over each cycle" if group == 1 else
                  f"mean over groups of up to {group} cycles (columns merged in pairs to stay at most "
                  f"{liner.max_columns})", fontsize=10)
    _window_map(fig, ax2, data, vmax)
    ax2.set_title(f"the last {len(liner.window)} cycles, time-resolved (same colour scale)", fontsize=10)
    fig.colorbar(mesh, ax=[ax1, ax2], label="oil film on the liner [um]", orientation="horizontal", fraction=0.04)
    cycles = sum(c[1] - c[0] + 1 for c in liner.columns)
    ax0.set_title(f"Liner oil film over {cycles} cycles ({y.size} liner samples{spacing}, {every})")
    return _save(fig, plt, out / "liner_film.png")


#: Runs longer than this many cycles get their oil volumes per cycle, not per stroke.
STROKE_BARS_CYCLES = 12


def oil_leaving(data: PlotData) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool] | None:
    """Oil consumed and drained per stroke, or per cycle on runs of more than :data:`STROKE_BARS_CYCLES`.

    Returns ``(numbers, consumed [mm3], drained [mm3], per_cycle)``: stroke numbers
    (2 per cycle: even = downstroke) or cycle numbers; each step's increment of the
    ring pack's cumulative counters is booked to the stroke its crank angle is in,
    so the bars add up to the run's totals. None if the channels are missing.
    """
    if not data.has_pack or not data.has_engine or not data.consumed.sums:
        return None
    strokes = sorted(data.consumed.sums)
    if len(strokes) < 2:
        return None
    per_cycle = (strokes[-1] - strokes[0]) / 2 > STROKE_BARS_CYCLES
    first, last = (strokes[0] // 2, strokes[-1] // 2) if per_cycle else (strokes[0], strokes[-1])
    labels = np.arange(first, last + 1)
    index = {b: i for i, b in enumerate(labels)}
    out = []
    for book in (data.consumed, data.drained):
        sums = np.zeros(len(labels))
        for stroke, v in book.sums.items():
            sums[index[stroke // 2 if per_cycle else stroke]] += v
        out.append(sums * 1e9)
    return labels, out[0], out[1], per_cycle


def _bars(ax, values: np.ndarray, colour: str) -> None:
    """Bars on a linear axis from 0; one far above the rest is cut at the axis and labelled; zeros marked."""
    x = np.arange(len(values))
    ax.bar(x, values, 0.8 if len(values) <= 60 else 1.0, color=colour, lw=0)
    ordered = np.sort(values[np.isfinite(values)])
    if ordered.size >= 3 and ordered[-2] > 0 and ordered[-1] > 5 * ordered[-2]:
        top = 1.6 * ordered[-2]
        ax.set_ylim(0, top)
        for i in np.nonzero(values > top)[0]:
            ax.annotate(f"{values[i]:.3g} (cut)", (x[i], top), xytext=(0, -12), textcoords="offset points",
                        ha="center", fontsize=7, color="k")
    else:
        ax.set_ylim(0, max(float(ordered[-1]) * 1.1, 1e-12) if ordered.size else 1.0)
    zeros = np.nonzero(values == 0)[0]
    if zeros.size:
        ax.plot(x[zeros], np.zeros(zeros.size), "x", color="k", ms=4, label="zero", clip_on=False, zorder=3)


def _consumption(data: PlotData, rows: list[dict], plt, out: Path) -> Path | None:
    found = oil_leaving(data)
    if found is None:
        return None
    labels, per_c, per_d, per_cycle = found
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(10, 9.5), layout="constrained",
                                        gridspec_kw={"height_ratios": [1, 1, 1.2]})
    unit = "cycle" if per_cycle else "stroke"
    x = np.arange(len(labels))
    for ax, values, colour, what in ((ax1, per_c, "C0", "consumed (to the combustion chamber)"),
                                     (ax2, per_d, "C1", "drained (to the scavenge space)")):
        _bars(ax, values, colour)
        ax.set_ylabel(f"oil per {unit} [mm3]")
        ax.set_title(f"Cylinder oil {what}, per {unit}, linear axis from 0 (x: zero)", fontsize=10)
        if per_cycle:
            ax.set_xticks(x, [str(b) for b in labels])
            ax.xaxis.set_major_locator(plt.MaxNLocator(nbins=16, integer=True))
        else:
            ax.set_xticks(x, [f"{b // 2}{'d' if b % 2 == 0 else 'u'}" for b in labels], fontsize=7)
    ax2.set_xlabel("engine cycle" if per_cycle else "stroke (cycle number, d = downstroke, u = upstroke)")
    if rows:
        c = np.array([r["cycle"] for r in rows], dtype=float)
        whole = np.array([bool(r["complete"]) for r in rows])
        rate = np.array([r["consumption"] for r in rows], dtype=float)
        e = np.array([r["E_shaft"] for r in rows], dtype=float)
        ok = np.isfinite(rate) & np.isfinite(e) & (e > 0)
        mass_c = np.cumsum(np.where(ok, rate * e, 0.0))
        feed = np.array([r["feed_rate"] for r in rows], dtype=float)
        okf = np.isfinite(feed) & np.isfinite(e) & (e > 0)
        e_cum = np.cumsum(np.where(ok, e, 0.0))
        with np.errstate(invalid="ignore", divide="ignore"):
            mean_c = mass_c / e_cum
            mean_f = np.cumsum(np.where(okf, feed * e, 0.0)) / np.cumsum(np.where(okf, e, 0.0))
        ax3.plot(c[whole], rate[whole], "o", color="C0", ms=3, label="consumption of the cycle")
        ax3.plot(c[~whole], rate[~whole], "o", mfc="none", color="C0", ms=4, label="partial cycle (hollow)")
        ax3.plot(c, mean_c, "-", color="C0", lw=1.5, label="consumption, running average (left axis)")
        ax3.set_ylabel("consumption [g/kWh]", color="C0")
        ax3.set_ylim(bottom=0)
        feed_ax = ax3.twinx()
        feed_ax.plot(c, mean_f, "--", color="C1", lw=1.5, label="feed injected, running average (right axis)")
        feed_ax.set_ylabel("feed [g/kWh]", color="C1")
        feed_ax.set_ylim(bottom=0)
        ax3.set_xlabel("engine cycle")
        ax3.xaxis.set_major_locator(plt.MaxNLocator(integer=True))
        ax3.set_title("Cylinder oil per shaft energy (running averages: the oil over all cycles so far / their "
                      "shaft work)", fontsize=10)
        handles = [h for a in (ax3, feed_ax) for h in a.get_legend_handles_labels()[0]]
        ax3.legend(handles=handles, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2)
    for ax in (ax1, ax2, ax3):
        ax.grid(True, alpha=0.3)
    return _save(fig, plt, out / "consumption.png")


#: (field, label, colour) of the stacked volumes of the oil balance.
_STACK = (("V_consumed", "consumed (to the combustion chamber)", "C3"),
          ("V_drained", "drained (to the scavenge space)", "C1"),
          ("V_liner", "on the liner", "C0"),
          ("V_acc_total", "in the banks in front of the rings", "C2"),
          ("V_under_rings", "in the films under the rings", "C4"))
_CUMULATIVE = ("V_injected", "V_supplied", "V_consumed", "V_drained")


def _oil_balance(data: PlotData, plt, out: Path) -> Path | None:
    fields = data.balance_fields
    need = {"V_injected", "V_consumed", "V_drained", "V_liner"}
    points = data.balance.array()
    if not need <= set(fields) or points.shape[0] < 2:
        return None
    col = {f: points[:, 1 + i] for i, f in enumerate(fields)}
    for f in _CUMULATIVE:            # counters since the start of the recording
        if f in col:
            col[f] = col[f] - col[f][0]
    x = points[:, 0] - points[0, 0]
    held0 = sum(col[f][0] for f in ("V_liner", "V_acc_total", "V_under_rings") if f in col)
    fig, ax = plt.subplots(figsize=(10, 6), layout="constrained")
    stack = [(col[f] * 1e9, label, colour) for f, label, colour in _STACK if f in col]
    ax.stackplot(x, *[s for s, _, _ in stack], labels=[label for _, label, _ in stack],
                 colors=[colour for *_, colour in stack], alpha=0.85)
    supplied = col.get("V_supplied", np.zeros_like(x))
    ax.plot(x, (held0 + col["V_injected"] + supplied) * 1e9, "k", lw=2,
            label="in the model at the start + injected" + (" + supplied" if np.any(supplied) else ""))
    ax.plot(x, col["V_injected"] * 1e9, "k--", lw=1.2, label="injected (cumulative)")
    ax.set_xlabel("engine revolutions since the start")
    ax.set_ylabel("oil [mm3]")
    ax.set_ylim(bottom=0)
    ax.set_xlim(0, max(float(x[-1]), 1e-9))
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    end = {f: col[f][-1] * 1e9 for f in col}
    ax.set_title(f"Oil balance: injected {end['V_injected']:.0f} mm3, consumed {end['V_consumed']:.1f}, drained "
                 f"{end['V_drained']:.1f}, still on the liner {end['V_liner']:.0f} at the end", fontsize=10)
    return _save(fig, plt, out / "oil_balance.png")


def make_plots(data: PlotData, rows: list[dict], directory: str | Path) -> list[Path]:
    """Write the PNGs this module describes into ``directory``; returns the files written.

    ``data``: the aggregates of one pass (:func:`twin.plotdata.gather`); ``rows``: its ``/cycle`` messages.
    A plot whose channels are not in the file is skipped.
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    plt = _pyplot()
    written = [_films(data, plt, out), _friction(data, plt, out), _liner(data, rows, plt, out),
               _consumption(data, rows, plt, out), _oil_balance(data, plt, out)]
    return [p for p in written if p is not None]
