"""Study ``a1-slider`` (thesis App. A1, §1.3): the film solver against the analytic slider.

Point metrics: ``err_pct`` (max nodal error against eq. A1.1.1, in % of the
analytic peak), ``x_pmax_rel``, ``q_var_pct`` (variation of the flux between
the pressure peak X_m and the film end), ``net_load_ratio`` (|∫p|/∫|p| of the
unclipped pressure). The analytic pressure and the flux are the thesis's own
check formulas applied to the solver's output (they are the reference, not
a model the twin runs).
"""
from __future__ import annotations

import math

import numpy as np

from .report import Report, Value, fmt, pyplot

__all__ = ["METRICS", "SENSITIVITY_METRICS", "report", "incline_pressure"]

SENSITIVITY_METRICS = ("err_pct",)


def incline_pressure(x, width, h_in, h_out, viscosity, speed):
    """Analytic pressure of the fixed-incline slider, thesis eq. A1.1.1. [Pa]

    ``p = 6 η U l0 s_h x (l0 − x) / ((l0 h_out + l0 s_h − s_h x)² (s_h + 2 h_out))``,
    ``s_h = h_in − h_out``, p = 0 at both ends.
    """
    sh = h_in - h_out
    return 6 * viscosity * speed * width * sh * x * (width - x) / (
        (width * h_out + width * sh - sh * x) ** 2 * (sh + 2 * h_out))


def _analytic_peak(s: dict) -> tuple[float, float]:
    """(p_max [Pa], X of p_max) of the analytic incline slider, on a fine grid."""
    x = np.linspace(0.0, s["width"], 200001)
    p = incline_pressure(x, s["width"], s["h_in"], s["h_out"], s["viscosity"], s["sliding_speed"])
    return float(p.max()), float(x[p.argmax()] / s["width"])


def _err(run) -> float:
    s = run.settings
    if s.get("profile") != "incline":
        return math.nan
    exact = incline_pressure(run.film.x, s["width"], s["h_in"], s["h_out"], s["viscosity"], s["sliding_speed"])
    return float(100.0 * np.max(np.abs(run.film.p - exact)) / _analytic_peak(s)[0])


def flux(x: np.ndarray, p: np.ndarray, s: dict) -> tuple[np.ndarray, np.ndarray]:
    """Cell midpoints [m] and the flux ``U h/2 − h³/(12η) dp/dx`` in each wetted cell [m²/s].

    ``x``, ``p``: the solver's nodes and pressures; ``s``: the point's settings.
    Smooth surfaces, film at the cell midpoints (the solver's discrete model,
    from the solver's profile); a half-Sommerfeld solution is clipped at
    p_cav = 0 first.
    """
    from .points import film_profile

    if s.get("cavitation") == "half-sommerfeld":
        p = np.maximum(p, 0.0)
    xm = 0.5 * (x[1:] + x[:-1])
    h0 = float(s["h_out"]) if s.get("profile") != "barrel" else float(s["h0"])
    h = h0 + film_profile(s).f(xm)
    q = s["sliding_speed"] * h / 2 - h ** 3 / (12 * s["viscosity"]) * np.diff(p) / np.diff(x)
    return xm, q


def _q_var(run) -> float:
    """Max |q/q(X_m) − 1| between the pressure peak and the film end, in %."""
    if run.settings.get("profile") == "incline":
        return math.nan
    _, q = flux(run.film.x, run.film.p, run.settings)
    i = int(np.argmax(run.film.p))
    seg = q[i:]
    return float(100.0 * np.max(np.abs(seg / seg[0] - 1.0)))


def _net_load(run) -> float:
    x, p = run.film.x, run.film.p
    if run.settings.get("profile") != "barrel" or run.settings.get("cavitation") != "half-sommerfeld":
        return math.nan
    total = np.trapezoid(np.abs(p), x)
    return float(abs(np.trapezoid(p, x)) / total)


METRICS = {
    "err_pct": _err,
    "x_pmax_rel": lambda r: float(r.film.x[np.argmax(r.film.p)] / r.settings["width"]),
    "q_var_pct": _q_var,
    "net_load_ratio": _net_load,
}


def report(ctx) -> Report:
    rep = Report()
    inc = sorted((r for r in ctx.ok_rows() if r.get("case") == "incline"), key=lambda r: r["nx"])
    nx = ctx.column(inc, "nx")
    err = ctx.column(inc, "err_pct")
    s0 = ctx.spec.run
    p_an, x_an = _analytic_peak(s0)
    v = rep.values
    if len(inc) >= 3:
        slope = float(np.polyfit(np.log(nx), np.log(err), 1)[0])
        slope_cells = float(np.polyfit(np.log(nx - 1), np.log(err), 1)[0])
        v["slope"] = Value(slope, f"{slope:.3f} (fitted on nx − 1: {slope_cells:.3f})")
        below = [n for i, n in enumerate(nx) if np.all(err[i:] < 0.1)]
        if below:
            v["nx_bound"] = Value(float(below[0]), f"{below[0]:.0f} (ε = {fmt(err[list(nx).index(below[0])])} %; "
                                  f"grid {', '.join(f'{n:.0f}' for n in nx)})")
        e76 = float(np.exp(np.interp(np.log(76.0), np.log(nx), np.log(err))))
        v["err_76"] = Value(e76, f"{e76:.3f} %" + ("" if 76.0 in nx else " (interpolated)"))
        last = inc[-1]
        v["p_max"] = Value(last["p_max_MPa"], f"{last['p_max_MPa']:.4f} MPa at nx = {last['nx']:.0f} "
                                              f"(analytic {p_an / 1e6:.4f})")
        v["x_pmax"] = Value(last["x_pmax_rel"], f"{last['x_pmax_rel']:.4f} (analytic {x_an:.4f})")
        v["load"] = Value(last["load_kN_m"], f"{last['load_kN_m']:.4f} kN/m")
    r10, r50 = ctx.find(case="incline", nx=10.0), ctx.find(case="incline", nx=50.0)
    if r10:
        ok = r10["err_pct"] < 5.0 and abs(r10["x_pmax_rel"] - x_an) <= 1.0 / 9.0
        v["shape_10"] = Value(ok, f"{'holds' if ok else 'fails'}: ε = {r10['err_pct']:.2f} %, peak at X = "
                              f"{r10['x_pmax_rel']:.3f}")
    if r50:
        v["exact_50"] = Value(r50["err_pct"] < 0.5, f"ε = {r50['err_pct']:.3f} %")
    rey = ctx.find(case="incline-decline", cavitation="reynolds")
    hs = ctx.find(case="incline-decline", cavitation="half-sommerfeld")
    if rey:
        v["reynolds_flow"] = Value(rey["q_var_pct"] < 1e-6, f"max variation {rey['q_var_pct']:.1e} %")
    if hs:
        v["hs_flow"] = Value(hs["q_var_pct"] > 1.0, f"max variation {hs['q_var_pct']:.1f} %")
    sym_hs = ctx.find(case="symmetric", cavitation="half-sommerfeld")
    sym_rey = ctx.find(case="symmetric", cavitation="reynolds")
    if sym_hs:
        v["full_sommerfeld"] = Value(sym_hs["net_load_ratio"] < 1e-6, f"|∫p|/∫|p| = {sym_hs['net_load_ratio']:.1e}")
        tr = ctx.traces(sym_hs)
        if tr is not None:
            x, p = tr["x"] / s0["width"], tr["p"]
            tail = p[x > 0.5 + 1e-9]
            v["hs_zero"] = Value(bool(np.all(tail <= 1e-9 * np.abs(p).max())),
                                 f"max clipped p for X > 0.5: {max(float(np.maximum(tail, 0).max()), 0.0):.1e} Pa")
    if sym_rey:
        v["reynolds_cav"] = Value(sym_rey["x_cav_rel"] > 0.5, f"X_cav = {sym_rey['x_cav_rel']:.3f}")
    rep.tables.append(("Error vs nx (Fig A1.4)", ["nx", "ε [%]", "thesis bound"],
                       [[f"{n:.0f}", f"{e:.4g}", "< 0.1 % for nx > 75" if n > 75 else ""] for n, e in zip(nx, err)]))
    if ctx.draw:
        _figures(ctx, rep, inc, p_an)
    return rep


def _figures(ctx, rep: Report, inc: list, p_an: float) -> None:
    plt = pyplot()
    s0 = ctx.spec.run
    out = ctx.out
    # Fig A1.3: p(x) for a few nx against the analytic solution, window 0-5 MPa over 0-5 mm
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    xs = np.linspace(0, s0["width"], 400)
    ax[0].plot(xs * 1e3, incline_pressure(xs, s0["width"], s0["h_in"], s0["h_out"], s0["viscosity"],
                                          s0["sliding_speed"]) / 1e6, "k-", lw=2, label="analytic (A1.1.1)")
    for n in (10.0, 20.0, 50.0):
        r = ctx.find(case="incline", nx=n)
        tr = ctx.traces(r) if r else None
        if tr is not None:
            ax[0].plot(tr["x"] * 1e3, tr["p"] / 1e6, "o--", ms=3, label=f"nx = {n:.0f}")
    ax[0].set(xlim=(0, 5), ylim=(0, 5), xlabel="x [mm] (inlet at 0)", ylabel="p [MPa]",
              title="Fig A1.3: fixed-incline slider (nx = 3, 5: solver minimum is 10)")
    ax[0].legend(fontsize=8)
    if inc:
        nx, err = ctx.column(inc, "nx"), ctx.column(inc, "err_pct")
        ax[1].loglog(nx, err, "o-", label="this project")
        k = np.polyfit(np.log(nx), np.log(err), 1)
        ax[1].loglog(nx, np.exp(np.polyval(k, np.log(nx))), "k:", label=f"fit, slope {k[0]:.2f} (thesis −1.95)")
        ax[1].axhline(0.1, color="r", lw=0.8, label="0.1 % (thesis: nx > 75)")
        ax[1].axvline(75, color="r", lw=0.8, ls="--")
    ax[1].set(xlim=(1, 1e3), ylim=(1e-4, 1e2), xlabel="nx", ylabel="ε [% of p_max,an]", title="Fig A1.4: error vs nx")
    ax[1].legend(fontsize=8)
    rep.add_figure(fig, out, "fig_a1_3_4.png", "Fig A1.3/A1.4 in the thesis's windows: p(x) against eq. A1.1.1 and "
                                               "the log–log error with its fitted slope", key=True)
    # Fig A1.6: q(x)/q(X_m) for both conditions on the incline-decline slider; Fig 1.3-1.5 symmetric slider
    from .points import resolve

    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for cav, style in (("reynolds", "-"), ("half-sommerfeld", "--")):
        r = ctx.find(case="incline-decline", cavitation=cav)
        tr = ctx.traces(r) if r else None
        if tr is not None:
            s = resolve(ctx.spec, {"case": "incline-decline", "cavitation": cav, "nx": r["nx"]})
            xm, q = flux(tr["x"], tr["p"], s)
            i = int(np.argmax(tr["p"]))
            ax[0].plot(xm / s["width"], q / q[i], style, label=cav)
        r = ctx.find(case="symmetric", cavitation=cav)
        tr = ctx.traces(r) if r else None
        if tr is not None:
            label = cav + (" (before clipping = full Sommerfeld)" if cav != "reynolds" else "")
            ax[1].plot(tr["x"] / s0["width"], tr["p"] / 1e6, style, label=label)
    ax[0].set(xlabel="X", ylabel="q / q(X_m)", title="Fig A1.6: flow, incline–decline slider")
    ax[1].set(xlabel="X", ylabel="p [MPa]", title="§1.3: symmetric slider")
    ax[1].axhline(0, color="k", lw=0.5)
    for a in ax:
        a.legend(fontsize=8)
    rep.add_figure(fig, out, "fig_a1_6.png", "Flux q(x)/q(X_m) under both conditions (Fig A1.6) and the symmetric "
                                             "slider's pressures (Figs 1.3–1.5)")
