"""The oil plots of a replay: ``consumption.png`` and ``oil_balance.png`` (see :mod:`twin.plots`)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .plotdata import PlotData
from .plotting import save as _save

__all__ = ["oil_leaving", "consumption_plot", "oil_balance_plot", "STROKE_BARS_CYCLES"]


#: Up to this many bars are drawn as bars; more as one filled outline (the same picture, one artist).
BARS = 60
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
    if len(values) <= BARS:
        ax.bar(x, values, 0.8, color=colour, lw=0)
    else:                      # one filled outline, not thousands of rectangles
        ax.stairs(values, np.arange(len(values) + 1) - 0.5, fill=True, color=colour)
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


def consumption_plot(data: PlotData, rows: list[dict], plt, out: Path) -> Path | None:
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
          ("V_evaporated", "evaporated (into the cylinder gas)", "C5"),
          ("V_drained", "drained (to the scavenge space)", "C1"),
          ("V_liner", "on the liner", "C0"),
          ("V_acc_total", "in the banks in front of the rings", "C2"),
          ("V_under_rings", "in the films under the rings", "C4"))
_CUMULATIVE = ("V_injected", "V_supplied", "V_consumed", "V_evaporated", "V_drained")


def oil_balance_plot(data: PlotData, plt, out: Path) -> Path | None:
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
    evaporated = f", evaporated {end['V_evaporated']:.1f}" if "V_evaporated" in end else ""
    ax.set_title(f"Oil balance: injected {end['V_injected']:.0f} mm3, consumed {end['V_consumed']:.1f}{evaporated}, "
                 f"drained {end['V_drained']:.1f}, still on the liner {end['V_liner']:.0f} at the end", fontsize=10)
    return _save(fig, plt, out / "oil_balance.png")
