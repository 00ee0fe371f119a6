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
- ``oil_balance.png``: where the oil went: consumed, evaporated (when recorded), drained, on the liner, in
  the banks in front of the rings and in the films under them, stacked, against
  the oil in the model at the start plus the oil injected (cumulative).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .aggregates import WINDOW_CYCLES
from .plotdata import PlotData
from .plotting import pyplot as _pyplot
from .plotting import save as _save
from .plots_oil import STROKE_BARS_CYCLES, consumption_plot, oil_balance_plot, oil_leaving
from .table import FILM_SHOWN_FROM

__all__ = ["make_plots", "oil_leaving", "LEGEND_CYCLES", "STROKE_BARS_CYCLES", "PLOTS"]

#: The files :func:`make_plots` writes (those whose channels are in the recording).
PLOTS = ("films.png", "friction.png", "liner_film.png", "consumption.png", "oil_balance.png")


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


def make_plots(data: PlotData, rows: list[dict], directory: str | Path) -> list[Path]:
    """Write the PNGs this module describes into ``directory``; returns the files written.

    ``data``: the aggregates of one pass (:func:`twin.plotdata.gather`); ``rows``: its ``/cycle`` messages.
    A plot whose channels are not in the file is skipped.
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    plt = _pyplot()
    written = [_films(data, plt, out), _friction(data, plt, out), _liner(data, rows, plt, out),
               consumption_plot(data, rows, plt, out), oil_balance_plot(data, plt, out)]
    return [p for p in written if p is not None]
