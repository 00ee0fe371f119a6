"""Study ``ch3-optimal-radius`` (thesis Ch.3, Tables 3.2–3.3, Fig 3.5): the load-maximising barrel radius.

Each point is one steady ``solve_film`` at (l0, h0, r); the report finds the
optimum of the load over the r grid by a parabola through the best grid point
and its neighbours (in r), per (l0, h0).
"""
from __future__ import annotations

import math

import numpy as np

from .report import Report, Value, pyplot

__all__ = ["METRICS", "SENSITIVITY_METRICS", "report", "optimum"]

METRICS: dict = {}
SENSITIVITY_METRICS = ("load_kN_m", "p_max_MPa")

_CASES = [(3.0e-3, 10e-6), (6.0e-3, 10e-6), (9.0e-3, 10e-6), (3.0e-3, 20e-6), (6.0e-3, 20e-6), (9.0e-3, 20e-6)]


def optimum(r: np.ndarray, w: np.ndarray) -> tuple[float, float, bool]:
    """(r_opt, W_max, interior) from samples w(r): vertex of the parabola in ln r through the best three.

    ``interior`` is False when the best sample is at an end of the grid (the
    optimum is then that end: a bound, not a maximum).
    """
    i = int(np.nanargmax(w))
    if i == 0 or i == len(r) - 1:
        return float(r[i]), float(w[i]), False
    x, y = np.log(r[i - 1:i + 2]), w[i - 1:i + 2]
    a, b, c = np.polyfit(x, y, 2)
    if a >= 0:
        return float(r[i]), float(w[i]), True
    xv = -b / (2 * a)
    return float(np.exp(xv)), float(np.polyval([a, b, c], xv)), True


def _curve(ctx, width: float, h0: float, variant: str = "") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rows = [r for r in ctx.ok_rows(variant) if math.isclose(r["width"], width) and math.isclose(r["h0"], h0)]
    rows.sort(key=lambda r: r["radius"])
    return ctx.column(rows, "radius"), ctx.column(rows, "load_kN_m"), ctx.column(rows, "p_max_MPa")


def report(ctx) -> Report:
    rep = Report()
    v = rep.values
    table = []
    crowns = []
    wmax = {}
    ropts = []
    for width, h0 in _CASES:
        r, w, p = _curve(ctx, width, h0)
        if r.size < 3:
            continue
        r_opt, w_max, interior = optimum(r, w)
        tag = f"{width * 1e3:.0f}_{h0 * 1e6:.0f}"
        text = f"{r_opt * 1e3:.0f} mm" + ("" if interior else f" (grid end {r[0] * 1e3:.0f}–{r[-1] * 1e3:.0f} mm)")
        v[f"ropt_{tag}"] = Value(r_opt * 1e3, text)
        v[f"ropt_{tag}_d"] = Value(r_opt * 1e3, text)
        v[f"wmax_{tag}"] = Value(w_max, f"{w_max:.3g} kN/m")
        wmax[(width, h0)] = w_max
        ropts.append(r_opt)
        crown = width ** 2 / (8 * r_opt) / h0
        crowns.append(crown)
        band = (r >= 0.05 - 1e-9) & (r <= 0.5 + 1e-9)
        if h0 == 10e-6 and band.any():
            v[f"pmax_{width * 1e3:.0f}"] = Value(float(p[band].max()), f"{p[band].min():.3g}–{p[band].max():.3g} MPa")
            for wl, flo, fhi, plo, phi in ctx.spec.extra.get("windows", []):
                if math.isclose(wl, width):
                    inside = (w[band].min() >= flo and w[band].max() <= fhi and p[band].min() >= plo
                              and p[band].max() <= phi)
                    v[f"window_{width * 1e3:.0f}"] = Value(inside, f"F {w[band].min():.3g}–{w[band].max():.3g} kN/m, "
                                                                    f"p {p[band].min():.3g}–{p[band].max():.3g} MPa")
        table.append([f"{width * 1e3:.0f}", f"{h0 * 1e6:.0f}", text, f"{w_max:.3g}", f"{crown:.3f}"])
    if crowns:
        ok = all(1.1 <= c <= 1.3 for c in crowns)
        v["trend_crown"] = Value(ok, "crown/h0 = " + ", ".join(f"{c:.2f}" for c in crowns))
    if len(wmax) == 6:
        rising = all(wmax[(3e-3, h)] < wmax[(6e-3, h)] < wmax[(9e-3, h)] for h in (10e-6, 20e-6))
        v["trend_load_l0"] = Value(rising, "W'max " + "; ".join(
            f"h0 {h * 1e6:.0f} µm: " + " < ".join(f"{wmax[(l, h)]:.3g}" for l in (3e-3, 6e-3, 9e-3))
            for h in (10e-6, 20e-6)) + " kN/m")
    if ropts:
        spread = max(ropts) / min(ropts)
        v["trend_no_single"] = Value(spread > 2.0, f"r_opt spans {min(ropts) * 1e3:.0f}–{max(ropts) * 1e3:.0f} mm")
    rep.tables.append(("Optimum per case (Table 3.3)", ["l0 [mm]", "h0 [µm]", "r_opt", "W'max [kN/m]",
                                                       "l0²/(8 r_opt h0)"], table))
    rep.notes.append("Table 3.3's \"> 500 mm\" and \"< 50 mm\" are bounds: Fig 3.5 plots r up to 500 mm; the "
                     "optimum of l0 9 mm at 10 µm lies beyond it and that of l0 3 mm at 20 µm below 50 mm. The "
                     "grid here runs 20–1200 mm, so both are found as interior maxima.")
    if ctx.draw:
        _figure(ctx, rep)
    return rep


def _figure(ctx, rep: Report) -> None:
    plt = pyplot()
    windows = {round(w[0], 6): w[1:] for w in ctx.spec.extra.get("windows", [])}
    table = {(3e-3, 10e-6): 93, (6e-3, 10e-6): 371, (6e-3, 20e-6): 185, (9e-3, 20e-6): 417}
    for h0, name in ((10e-6, "fig_3_5.png"), (20e-6, "fig_3_5_h0_20um.png")):
        fig, axes = plt.subplots(2, 3, figsize=(12, 6), sharex=True)
        for j, width in enumerate((3e-3, 6e-3, 9e-3)):
            r, w, p = _curve(ctx, width, h0)
            if r.size < 3:
                continue
            axes[0, j].plot(r * 1e3, w, label="this project")
            axes[1, j].plot(r * 1e3, p)
            r_opt, w_max, _ = optimum(r, w)
            axes[0, j].plot(r_opt * 1e3, w_max, "kv", label=f"optimum {r_opt * 1e3:.0f} mm")
            if (width, h0) in table:
                axes[0, j].axvline(table[(width, h0)], color="r", lw=0.8, label=f"Table 3.3: {table[(width, h0)]} mm")
            win = windows.get(round(width, 6))
            if win and h0 == 10e-6:          # the thesis plots h0 = 10 um in these windows
                axes[0, j].set_ylim(win[0], win[1])
                axes[1, j].set_ylim(win[2], win[3])
            axes[0, j].set(title=f"Fig 3.5{'abc'[j]}: l0 = {width * 1e3:.0f} mm", ylabel="F_z,hyd [kN/m]")
            axes[1, j].set(xlabel="r [mm]", ylabel="p_max [MPa]", xlim=(0, 500))
            axes[0, j].legend(fontsize=7)
        fig.suptitle(f"Steady barrel slider, h0 {h0 * 1e6:.0f} µm, u 5 m/s, η 50 mPa s: load and peak pressure vs r"
                     + (" (thesis windows)" if h0 == 10e-6 else " (not plotted in the thesis)"), fontsize=9)
        rep.add_figure(fig, ctx.out, name, f"F_z,hyd and p_max vs r per l0 at h0 = {h0 * 1e6:.0f} µm; optimum ▼, "
                                           "Table 3.3 in red", key=h0 == 10e-6)
