"""PNG plots of a recorded run (``twin replay --plot DIR``).

- ``films.png``: the film under each ring vs crank angle, one panel per ring,
  one line per whole engine cycle (colour = cycle: a legend up to 8 cycles, a
  colour bar beyond). The film is ``h_gap`` (the expected film gap, always
  > 0) where the recording has it, else ``h_min``; the log axis is clipped to
  [0.01 um, ...]: a smaller value (a floor film, contact) is drawn on the
  axis' bottom edge, never as the log of a number <= 0.
- ``friction.png``: friction force vs crank angle: each ring and the pack
  total in the last whole cycle, and the pack total of every whole cycle.
- ``liner_film.png``: the oil film on the liner (colour, um) over liner
  height (TDC at the top) and time, with the load profile above it, at the
  recorded resolution (the number of samples and their spacing in the title).
- ``consumption.png``: oil consumed (top ring to the combustion chamber) and
  drained (bottom ring to the scavenge space), each on its own axis, per
  stroke (per cycle on runs of more than 12 cycles) [mm3]; consumption and
  feed rate per cycle [g/kWh] on their own axes, partial cycles hollow.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .files import atomic_output
from .mcapio import RunFile
from .replay import cycle_rows, film_field, ring_topics, ringpack_crank_angle
from .table import FILM_SHOWN_FROM

__all__ = ["make_plots", "oil_leaving", "LEGEND_CYCLES", "STROKE_BARS_CYCLES"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _by_cycle(theta: np.ndarray) -> dict[int, np.ndarray]:
    """Indices of samples per whole revolution k (angle in [2 pi k, 2 pi (k+1)])."""
    finite = np.isfinite(theta)
    k = np.where(finite, np.floor(np.where(finite, theta, 0.0) / (2 * math.pi)), -10**9).astype(int)
    out = {}
    for c in np.unique(k[finite]):
        idx = np.nonzero(k == c)[0]
        span = theta[idx].max() - theta[idx].min()
        if span > 2 * math.pi * 0.97:
            out[int(c)] = idx
    return out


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


def _films(run: RunFile, plt, out: Path) -> Path | None:
    rings = ring_topics(run)
    if not rings or "/engine" not in run.topics():
        return None
    n = len(rings)
    cols = 2 if n > 1 else 1
    fig, axes = plt.subplots(math.ceil(n / cols), cols, figsize=(11, 3.2 * math.ceil(n / cols)), squeeze=False,
                             sharex=True, layout="constrained")
    field = film_field(run, rings[0][1])
    series = []
    for k, topic in rings:
        times, h = run.series(topic, field)
        theta = ringpack_crank_angle(run, times)
        theta[(times == 0) | ~np.isfinite(h)] = np.nan   # the initial state and empty values are not a film
        series.append((k, theta, h, _by_cycle(theta)))
    cycles = sorted({c for *_, groups in series for c in groups})
    colour = _cycle_colours(plt, fig, axes, cycles)
    for ax, (k, theta, h, groups) in zip(axes.flat, series):
        clipped = np.maximum(h, FILM_FLOOR)
        below = bool(np.any(h[np.isfinite(theta)] < FILM_FLOOR))
        for c, idx in sorted(groups.items()):
            ax.plot(np.degrees(theta[idx] - 2 * math.pi * c), clipped[idx] * 1e6, color=colour(c), lw=1.2,
                    label=f"cycle {c}")
        ax.set_yscale("log")
        finite = clipped[np.isfinite(theta)]
        top = float(np.max(finite)) * 1.5 if finite.size else 1e-5
        ax.set_ylim(FILM_FLOOR * 1e6, max(top, 2 * FILM_FLOOR) * 1e6)
        ax.set_title(f"ring {k}" + (f" (values below {FILM_FLOOR * 1e6:g} um drawn at the axis)" if below else ""),
                     fontsize=10)
        ax.set_ylabel(f"{field} [um]")
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("crank angle [deg], 0 = TDC")
        ax.set_xticks(range(0, 361, 60))
    if len(cycles) <= LEGEND_CYCLES:
        axes.flat[0].legend(fontsize=7, ncol=2)
    what = "expected film gap h_gap" if field == "h_gap" else "minimum film thickness h_min"
    fig.suptitle(f"Oil film under each ring: {what}")
    return _save(fig, plt, out / "films.png")


def _friction(run: RunFile, plt, out: Path) -> Path | None:
    rings = ring_topics(run)
    if "/ringpack/pack" not in run.topics() or "/engine" not in run.topics():
        return None
    times, total = run.series("/ringpack/pack", "F_fric")
    theta = ringpack_crank_angle(run, times)
    groups = _by_cycle(theta)
    if not groups:
        return None
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 7), sharex=True, layout="constrained")
    last = max(groups)
    for k, topic in rings:
        t_r, f = run.series(topic, "F_fric")
        th = ringpack_crank_angle(run, t_r)
        idx = _by_cycle(th).get(last)
        if idx is not None:
            ax1.plot(np.degrees(th[idx] - 2 * math.pi * last), f[idx], lw=1, label=f"ring {k}")
    idx = groups[last]
    ax1.plot(np.degrees(theta[idx] - 2 * math.pi * last), total[idx], "k", lw=2, label="pack")
    ax1.set_title(f"Friction force on the rings, cycle {last} (positive toward TDC)")
    ax1.set_ylabel("F_fric [N]")
    ax1.legend(fontsize=8)
    colour = _cycle_colours(plt, fig, ax2, sorted(groups))
    for c, idx in sorted(groups.items()):
        ax2.plot(np.degrees(theta[idx] - 2 * math.pi * c), total[idx], color=colour(c), label=f"cycle {c}")
    ax2.set_title("Pack friction force, every whole cycle")
    ax2.set_ylabel("F_fric [N]")
    ax2.set_xlabel("crank angle [deg], 0 = TDC")
    ax2.set_xticks(range(0, 361, 60))
    if len(groups) <= LEGEND_CYCLES:
        ax2.legend(fontsize=7, ncol=3)
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    return _save(fig, plt, out / "friction.png")


def _liner(run: RunFile, plt, out: Path) -> Path | None:
    if "/liner/film" not in run.topics():
        return None
    times, msgs = run.topic("/liner/film")
    if len(msgs) < 2:
        return None
    y = np.array(msgs[0]["y"], dtype=float)
    h = np.array([m["h"] for m in msgs], dtype=float) * 1e6
    t = times * 1e-9
    fig, (ax0, ax1) = plt.subplots(2, 1, figsize=(10, 7), sharex=True, gridspec_kw={"height_ratios": [1, 4]},
                                   layout="constrained")
    if "/engine" in run.topics():
        t_e, msgs_e = run.topic("/engine")
        if msgs_e and "load" in msgs_e[0]:
            ax0.plot(t_e * 1e-9, [100 * m["load"] for m in msgs_e], "k")
            ax0.set_ylabel("load [%]")
            ax0.grid(True, alpha=0.3)
    mesh = ax1.pcolormesh(t, y, h.T, shading="nearest", cmap="magma")
    ax1.invert_yaxis()
    ax1.set_ylabel("liner position below TDC [m]")
    ax1.set_xlabel("time [s]")
    fig.colorbar(mesh, ax=ax1, label="oil film on the liner [um]", orientation="horizontal", fraction=0.05)
    spacing = f", {np.median(np.diff(y)) * 1e3:.2f} mm apart" if y.size > 1 else ""
    ax0.set_title(f"Liner oil film evolution ({y.size} liner samples{spacing}, every {_every(run)} steps)")
    return _save(fig, plt, out / "liner_film.png")


def _every(run: RunFile) -> str:
    channel = run.channel("/liner/film")
    return channel.metadata.get("every", "?") if channel is not None else "?"


#: Runs longer than this many cycles get their oil volumes per cycle, not per stroke.
STROKE_BARS_CYCLES = 12


def oil_leaving(run: RunFile) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool] | None:
    """Oil consumed and drained per stroke, or per cycle on runs of more than :data:`STROKE_BARS_CYCLES`.

    Returns ``(numbers, consumed [mm3], drained [mm3], per_cycle)``: stroke numbers
    (2 per cycle: even = downstroke) or cycle numbers; each step's increment of the
    ring pack's cumulative counters is booked to the stroke its crank angle is in,
    so the bars add up to the run's totals. None if the channels are missing.
    """
    if "/ringpack/pack" not in run.topics() or "/engine" not in run.topics():
        return None
    times, cons = run.series("/ringpack/pack", "V_consumed")
    _, drained = run.series("/ringpack/pack", "V_drained")
    theta = ringpack_crank_angle(run, times)
    ok = np.isfinite(theta)
    stroke = np.floor(theta[ok] / math.pi).astype(int)
    if stroke.size < 2:
        return None
    per_cycle = (stroke.max() - stroke.min()) / 2 > STROKE_BARS_CYCLES
    bins = stroke // 2 if per_cycle else stroke
    labels = np.arange(bins.min(), bins.max() + 1)
    d_cons = np.diff(np.concatenate([[cons[ok][0]], cons[ok]])) * 1e9
    d_drain = np.diff(np.concatenate([[drained[ok][0]], drained[ok]])) * 1e9
    per_c = np.array([d_cons[bins == b].sum() for b in labels])
    per_d = np.array([d_drain[bins == b].sum() for b in labels])
    return labels, per_c, per_d, per_cycle


def _consumption(run: RunFile, plt, out: Path) -> Path | None:
    found = oil_leaving(run)
    if found is None:
        return None
    labels, per_c, per_d, per_cycle = found
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(10, 9.5), layout="constrained",
                                        gridspec_kw={"height_ratios": [1, 1, 1.2]})
    x = np.arange(len(labels))
    unit = "cycle" if per_cycle else "stroke"
    for ax, values, colour, what, log in ((ax1, per_c, "C0", "consumed (to the combustion chamber)", True),
                                          (ax2, per_d, "C1", "drained (to the scavenge space)", False)):
        log = log and bool(np.any(values > 0))   # the first stroke takes the initial film: 100x the others
        ax.bar(x, values, 0.8, color=colour, log=log)
        ax.set_ylabel(f"oil per {unit} [mm3]")
        ax.set_title(f"Cylinder oil {what}, per {unit}" + (" (log axis)" if log else ""), fontsize=10)
        if per_cycle:
            ax.set_xticks(x, [str(b) for b in labels])
            ax.xaxis.set_major_locator(plt.MaxNLocator(nbins=16, integer=True))
        else:
            ax.set_xticks(x, [f"{b // 2}{'d' if b % 2 == 0 else 'u'}" for b in labels], fontsize=7)
    ax2.set_xlabel("engine cycle" if per_cycle else "stroke (cycle number, d = downstroke, u = upstroke)")
    rows = cycle_rows(run)
    if rows:
        c = np.array([r["cycle"] for r in rows], dtype=float)
        whole = np.array([bool(r["complete"]) for r in rows])
        cons_rate = np.array([r["consumption"] for r in rows], dtype=float)
        feed = np.array([r["feed_rate"] for r in rows], dtype=float)
        ax3.plot(c, cons_rate, "-", color="C0", lw=1)
        ax3.plot(c[whole], cons_rate[whole], "o", color="C0", label="consumption (left axis)")
        ax3.plot(c[~whole], cons_rate[~whole], "o", mfc="none", color="C0", label="partial cycle (hollow)")
        ax3.set_ylabel("consumption [g/kWh], log axis", color="C0")
        if np.any(cons_rate > 0):
            ax3.set_yscale("log", nonpositive="mask")
        feed_ax = ax3.twinx()
        feed_ax.plot(c, feed, "--", color="C1", lw=1)
        feed_ax.plot(c[whole], feed[whole], "s", color="C1", label="feed, injected (right axis)")
        feed_ax.plot(c[~whole], feed[~whole], "s", mfc="none", color="C1")
        feed_ax.set_ylabel("feed [g/kWh]", color="C1")
        feed_ax.set_ylim(bottom=0)
        ax3.set_xlabel("engine cycle")
        ax3.xaxis.set_major_locator(plt.MaxNLocator(integer=True))
        ax3.set_title("Cylinder oil per shaft energy, per cycle", fontsize=10)
        handles = [h for a in (ax3, feed_ax) for h in a.get_legend_handles_labels()[0]]
        ax3.legend(handles=handles, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3)
    for ax in (ax1, ax2, ax3):
        ax.grid(True, alpha=0.3)
    return _save(fig, plt, out / "consumption.png")


def make_plots(run: RunFile, directory: str | Path) -> list[Path]:
    """Write the PNGs this module describes into ``directory``; returns the files written.

    A plot whose channels are not in the file is skipped.
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    plt = _pyplot()
    written = []
    for fn in (_films, _friction, _liner, _consumption):
        path = fn(run, plt, out)
        if path is not None:
            written.append(path)
    return written
