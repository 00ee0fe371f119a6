"""Study ``ch2-rig`` (thesis Ch.2 / P1): the floating-liner rig's top ring, 300–1200 RPM, flooded.

Extra metrics (ring 1, the analysed revolution, crank angle θ_B from BDC as
the thesis plots it; the upstroke is θ_B 0–180°): θ of the h0 maximum in each
stroke, after its turning point (the h0 minimum after the dead centre), the turning
point in θ_B 180–270°, mean h0 per stroke, the largest |F| within 20° of BDC,
the oil scraped up in front of the ring per stroke (what the flooded supply
took back, [mm³]), and the mid-upstroke cavitation position in the thesis's
location coordinate (1 = top edge).
"""
from __future__ import annotations

import math

import numpy as np

from .report import Report, Value, bdc_axis, last_cycle, pyplot, thesis_friction, window

__all__ = ["METRICS", "SENSITIVITY_METRICS", "report"]

SENSITIVITY_METRICS = ("P_fric_mean_W", "asp_share_pct", "h_min_um", "h_min_max_um")


def _bdc(run) -> np.ndarray:
    return np.mod(bdc_axis(run.theta_deg), 360.0)


def _argmax_in(run, lo, hi, name="h_min", sign=1.0) -> float:
    th = _bdc(run)
    sel = (th > lo) & (th < hi)
    h = sign * run.ring(name)[sel, 0]
    return float(th[sel][int(np.argmax(h))])


def _mean_in(run, lo, hi) -> float:
    th = _bdc(run)
    sel = (th > lo) & (th < hi)
    return float(1e6 * run.ring("h_min")[sel, 0].mean())


def _bdc_force(run) -> float:
    th = _bdc(run)
    sel = (th < 20.0) | (th > 340.0)
    return float(np.abs(run.ring("F_fric")[sel, 0]).max())


def _scraped(run, lo, hi) -> float:
    """Oil the flooded supply took back in a stroke (what arrived and the ring did not pass). [mm³]

    The flooded supply books its net gift as ``V_supplied``: a fall of it over
    the stroke is the oil scraped up in front of the ring (the accumulation of
    a starved ring).
    """
    th = _bdc(run)
    sel = np.flatnonzero((th > lo) & (th <= hi))
    supplied = run.pack("V_supplied")
    return float(1e9 * max(supplied[sel[0]] - supplied[sel[-1]], 0.0))


def _turn(run, lo, hi) -> float:
    return _argmax_in(run, lo, hi, sign=-1.0)


def _x_cav_mid(run) -> float:
    th = _bdc(run)
    sel = (th > 80.0) & (th < 100.0)
    width = run.model.rings[0].width
    return float(np.mean(1.0 - run.ring("x_cav")[sel, 0] / width))


METRICS = {
    "theta_hmax_up_deg": lambda r: _argmax_in(r, _turn(r, 0.0, 90.0), 180.0),
    "theta_hmax_down_deg": lambda r: _argmax_in(r, _turn(r, 180.0, 270.0), 360.0),
    "theta_turn_deg": lambda r: _turn(r, 180.0, 270.0),
    "h_up_um": lambda r: _mean_in(r, 0.0, 180.0),
    "h_down_um": lambda r: _mean_in(r, 180.0, 360.0),
    "F_bdc_N": _bdc_force,
    "acc_up_mm3": lambda r: _scraped(r, 0.0, 180.0),
    "acc_down_mm3": lambda r: _scraped(r, 180.0, 360.0),
    "x_cav_mid_rel": _x_cav_mid,
}

WINDOWS = {300.0: (-60, 40), 600.0: (-30, 20), 900.0: (-15, 15), 1200.0: (-20, 30)}


def _bells(h: np.ndarray) -> int:
    """Number of interior maxima of a smoothed film trace over one stroke."""
    k = np.convolve(h, np.ones(5) / 5, mode="valid")
    d = np.sign(np.diff(k))
    d = d[d != 0]
    return int(np.sum((d[:-1] > 0) & (d[1:] < 0)))


def _speed_peak_deg(model) -> float:
    """Crank angle after TDC of the largest piston speed in the downstroke (correct crank kinematics). [deg]"""
    from ringpack.kinematics import piston_velocity

    g = model.geometry
    theta = np.radians(np.linspace(0.0, 180.0, 3601))
    return float(np.degrees(theta[np.argmax(np.abs(piston_velocity(theta, 1.0, g.crank_radius, g.rod_length)))]))


def _kinematics(model, up: list, down: list) -> str:
    """Why the film maxima sit where they do: the speed peaks of this project's kinematics and of the thesis's."""
    peak = _speed_peak_deg(model)
    return (f"the film maxima follow the speed peaks; this project's crank kinematics put them at "
            f"{180 - peak:.1f}°/{180 + peak:.1f}° on the BDC axis (maxima at {np.mean(up):.0f}°/{np.mean(down):.0f}°), "
            f"where the thesis's eq. (1) evaluated on its BDC-origin angle mirrors them to {peak:.1f}°/{360 - peak:.1f}° "
            "(studies.md §0)")


def report(ctx) -> Report:
    rep = Report()
    v = rep.values
    rows = sorted(ctx.ok_rows(), key=lambda r: r["rpm"])
    if not rows:
        return rep
    speeds = [r["rpm"] for r in rows]
    up = [r["theta_hmax_up_deg"] for r in rows]
    down = [r["theta_hmax_down_deg"] for r in rows]
    model = ctx.model()
    kinematics = _kinematics(model, up, down)
    v["hmax_up"] = Value(float(np.mean(up)), "/".join(f"{x:.0f}" for x in up) + "° at " + "/".join(
        f"{n:.0f}" for n in speeds) + " RPM", why=kinematics)
    v["hmax_down"] = Value(float(np.mean(down)), "/".join(f"{x:.0f}" for x in down) + "°", why=kinematics)
    by = {r["rpm"]: r for r in rows}
    for n, key in ((300.0, "turn_300"), (1200.0, "turn_1200")):
        if n in by:
            v[key] = Value(by[n]["theta_turn_deg"], f"{by[n]['theta_turn_deg']:.0f}°")
    sigma_um, eta_mpas = 1e6 * model.surface.sigma, 1e3 * model.oil.eta_fixed
    if 300.0 in by:
        v["bdc_300"] = Value(by[300.0]["F_bdc_N"], f"{by[300.0]['F_bdc_N']:.1f} N",
                             why=_why_bdc(ctx, by[300.0], model))
        v["share_300"] = Value(by[300.0]["asp_share_pct"], f"{by[300.0]['asp_share_pct']:.0f} %")
    high = [by[n]["asp_share_pct"] for n in (900.0, 1200.0) if n in by]
    if high:
        v["share_900"] = Value(max(high), "/".join(f"{x:.1f}" for x in high) + " %")
    out_h = [r for r in rows if not (2.0 <= r["h_min_um"] and r["h_min_max_um"] <= 10.0)]
    viscosity = (f"η {eta_mpas:.3g} mPa s at every speed (Table 2.1: 12.9–15.3 mPa s at 80–86 °C)" if eta_mpas > 0
                 else "η from the viscosity model")
    v["window_h"] = Value(not out_h,
                          "; ".join(f"{r['rpm']:.0f}: {r['h_min_um']:.2f}–{r['h_min_max_um']:.2f} µm" for r in rows),
                          why=("h0 leaves 2–10 µm at " + ", ".join(f"{r['rpm']:.0f}" for r in out_h)
                               + f" RPM with {viscosity}") if out_h else "")
    inside, texts = True, []
    bells = True
    for r in rows:
        tr = ctx.traces(r)
        if tr is None:
            continue
        w = last_cycle(tr)
        f = thesis_friction(tr["F_fric"][w, 0])
        lo, hi = WINDOWS.get(r["rpm"], (-math.inf, math.inf))
        inside &= bool(lo <= f.min() and f.max() <= hi)
        texts.append(f"{r['rpm']:.0f}: {f.min():.1f}…{f.max():.1f} N")
        th = np.mod(bdc_axis(tr["theta_deg"][w]), 360.0)
        h = tr["h_min"][w, 0]
        order = np.argsort(th)
        th, h = th[order], h[order]
        for lo_, hi_ in ((5.0, 175.0), (185.0, 355.0)):
            sel = (th > lo_) & (th < hi_)
            bells &= _bells(h[sel]) == 1
    v["window_f"] = Value(inside, "; ".join(texts))
    power = [r["P_fric_mean_W"] for r in rows]
    out_p = [(r["rpm"], r["P_fric_mean_W"]) for r in rows if not 0 <= r["P_fric_mean_W"] <= 30]
    v["window_p"] = Value(not out_p, ", ".join(f"{p:.1f}" for p in power) + " W",
                          why=(", ".join(f"{n:.0f} RPM: {p:.1f} W" for n, p in out_p) + f" with {viscosity} and no "
                               "viscous heating") if out_p else "")
    rising_h = all(a["h_min_max_um"] < b["h_min_max_um"] for a, b in zip(rows, rows[1:]))
    v["trend_bell"] = Value(bells and rising_h, f"{'one' if bells else 'not one'} maximum per stroke; peak h0 "
                            + " → ".join(f"{r['h_min_max_um']:.2f}" for r in rows) + " µm")
    lags = [r["theta_turn_deg"] - 180.0 for r in rows]
    v["trend_lag"] = Value(all(18 <= x <= 42 for x in lags) and lags[-1] > lags[0],   # ±2°: the thesis's axis
                           "lag " + " → ".join(f"{x:.0f}" for x in lags) + "°")
    v["trend_up"] = Value(all(r["h_up_um"] > r["h_down_um"] for r in rows),
                          "; ".join(f"{r['rpm']:.0f}: {r['h_up_um']:.2f} vs {r['h_down_um']:.2f} µm" for r in rows))
    v["trend_power"] = Value(all(a < b for a, b in zip(power, power[1:])),
                             " → ".join(f"{p:.1f}" for p in power) + " W")
    shares = [r["asp_share_pct"] for r in rows]
    v["trend_share"] = Value(shares[0] > 25.0 and all(by[n]["asp_share_pct"] < 5.0 for n in (900.0, 1200.0) if n in by)
                             and all(a >= b for a, b in zip(shares, shares[1:])),
                             " → ".join(f"{s:.1f}" for s in shares) + " %")
    v["trend_acc"] = Value(all(r["acc_down_mm3"] > r["acc_up_mm3"] for r in rows),
                           "; ".join(f"{r['rpm']:.0f}: {r['acc_down_mm3']:.2f} vs {r['acc_up_mm3']:.2f} mm³"
                                     for r in rows))
    xc = [r["x_cav_mid_rel"] for r in rows]
    v["cav_speed"] = Value(max(xc) - min(xc), f"X_cav {min(xc):.2f}–{max(xc):.2f} at θ_B 80–100°")
    scraped = [r["acc_up_mm3"] + r["acc_down_mm3"] for r in rows]
    v["scraped"] = Value(all(a > b for a, b in zip(scraped, scraped[1:])), " → ".join(f"{x:.2f}" for x in scraped)
                         + " mm³ per revolution (scraped up, up + down)",
                         why=f"the scraped volume changes by {scraped[-1] - scraped[0]:+.1f} mm³ from {speeds[0]:.0f} to "
                             f"{speeds[-1]:.0f} RPM, {100 * sum(r['acc_down_mm3'] for r in rows) / max(sum(scraped), 1e-30):.0f} % "
                             f"of it on the downstroke; the supply model is {model.liner.supply!r} with a "
                             f"{1e6 * model.liner.h_initial:.3g} µm film")
    v["p_vs_measured"] = Value(None, "simulated: " + ", ".join(f"{p:.1f}" for p in power) + " W")
    v["ripple"] = Value(None, "measurement (not modelled)")
    ring = model.rings[0]
    coulomb = model.contact.mu_s * ring.p_spring * math.pi * model.geometry.bore * ring.width
    v["coulomb"] = Value(None, f"{ring.p_spring / 1e3:.1f} kPa in the model (2F_tan/(D l0) with F_tan 33.2 N); "
                               f"{coulomb:.1f} N")
    rep.summary = (f"film maxima {np.mean(up):.0f}°/{np.mean(down):.0f}° after BDC (thesis 75/285: its kinematics "
                   f"mirror the speed peaks); power {power[0]:.1f}–{power[-1]:.1f} W (window 0–30)")
    rep.tables.append(("Per speed (thesis: maxima 75/285°, turning point 205/215°, asperity share 45 %/≈0, "
                       "|F| at BDC 33.4 N)", ["N [RPM]", "θ of h0 maxima [°]", "turning point [°]", "P sim [W]",
                                              "asperity share [%]", "|F| at BDC [N]"],
                       [[f"{r['rpm']:.0f}", f"{r['theta_hmax_up_deg']:.0f}/{r['theta_hmax_down_deg']:.0f}",
                         f"{r['theta_turn_deg']:.0f}", f"{r['P_fric_mean_W']:.2f}", f"{r['asp_share_pct']:.1f}",
                         f"{r['F_bdc_N']:.1f}"] for r in rows]))
    if ctx.draw:
        _figures(ctx, rep, rows)
    return rep


def _why_bdc(ctx, row, model) -> str:
    """Why |F| at BDC is below the Coulomb value: the film and the asperities' shares of the friction there."""
    tr = ctx.traces(row)
    if tr is None:
        return ""
    w = last_cycle(tr)
    th = np.mod(bdc_axis(tr["theta_deg"][w]), 360.0)
    k = int(np.argmin(np.minimum(th, 360.0 - th)))
    h, sigma = 1e6 * tr["h_min"][w, 0][k], 1e6 * model.surface.sigma
    asp, total = abs(tr["F_fric_asp"][w, 0][k]), abs(tr["F_fric"][w, 0][k])
    ring = model.rings[0]
    coulomb = model.contact.mu_s * ring.p_spring * math.pi * model.geometry.bore * ring.width
    return (f"at BDC h0 = {h:.2g} µm = {h / sigma:.2g} σ (σ = {sigma:.3g} µm): the asperities give {asp:.1f} N of "
            f"the {total:.1f} N there, short of μs·F_sp = {coulomb:.1f} N: the film still carries part of the load")


def _figures(ctx, rep, rows) -> None:
    plt = pyplot()
    fig = plt.figure(figsize=(14, 7.5))
    grid = fig.add_gridspec(2, 4)
    ax_h = fig.add_subplot(grid[0, :2])
    ax_p = fig.add_subplot(grid[0, 2])
    ax_s = fig.add_subplot(grid[0, 3])
    for i, r in enumerate(rows):
        tr = ctx.traces(r)
        if tr is None:
            continue
        w = last_cycle(tr)
        th = np.mod(bdc_axis(tr["theta_deg"][w]), 360.0)
        order = np.argsort(th)
        ax_h.plot(th[order], tr["h_min"][w, 0][order] * 1e6, label=f"{r['rpm']:.0f} RPM")
        ax = fig.add_subplot(grid[1, i]) if i < 4 else None
        if ax is None:
            continue
        for name, style, label in (("F_fric", "k-", "total"), ("F_fric_oil", "b--", "oil"),
                                   ("F_fric_asp", "r:", "asperity")):
            ax.plot(th[order], thesis_friction(tr[name][w, 0])[order], style, label=label)
        ax.set(xlim=(0, 360), ylim=WINDOWS.get(r["rpm"]), xlabel="θ [deg] from BDC",
               title=f"Fig 2.4{'abcd'[i]}: {r['rpm']:.0f} RPM", ylabel="friction [N] (on the liner, + to TDC)")
        ax.legend(fontsize=6)
    ax_h.set(xlim=(0, 360), ylim=(2, 10), xlabel="θ [deg] from BDC (TDC at 180)", ylabel="h0 [µm]",
             title="Fig 2.2: minimum film (thesis maxima at 75°/285°)")
    for x in (75, 285):
        ax_h.axvline(x, color="r", lw=0.6, ls="--")
    ax_h.legend(fontsize=7)
    speeds = [r["rpm"] for r in rows]
    power = [r["P_fric_mean_W"] for r in rows]
    ax_p.plot(speeds, power, "o-")
    window(ax_p, 0, 30, power)
    ax_p.set(xlabel="N [RPM]", ylabel="mean power loss [W]", title="Fig 2.5")
    shares = [r["asp_share_pct"] for r in rows]
    ax_s.plot(speeds, shares, "o-")
    ax_s.plot([300], [45], "r*", ms=10, label="thesis 45 %")
    window(ax_s, 0, 50, shares)
    ax_s.set(xlabel="N [RPM]", ylabel="asperity share of the power loss [%]", title="Fig 2.6")
    ax_s.legend(fontsize=7)
    rep.add_figure(fig, ctx.out, "fig_2_2_2_6.png",
                   "Figs 2.2, 2.4–2.6 in the thesis's windows and conventions (θ from BDC, "
                   "friction on the liner + toward TDC)", key=True)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5), sharey=True)
    for ax, n in zip(axes, (300.0, 1200.0)):
        r = next((x for x in rows if x["rpm"] == n), None)
        tr = ctx.traces(r) if r else None
        if tr is None:
            continue
        w = last_cycle(tr)
        th = np.mod(bdc_axis(tr["theta_deg"][w]), 360.0)
        order = np.argsort(th)
        width = ctx.model().rings[0].width
        ax.plot(th[order], 1 - tr["x_inlet"][w, 0][order] / width, label="inlet")
        ax.plot(th[order], 1 - tr["x_cav"][w, 0][order] / width, label="cavitation")
        ax.set(xlim=(0, 360), ylim=(0, 1), xlabel="θ [deg] from BDC", title=f"P1 Fig 8: {n:.0f} RPM",
               ylabel="location (1 = top edge)")
        ax.legend(fontsize=7)
    rep.add_figure(fig, ctx.out, "fig_p1_8.png", "P1 Fig 8: inlet and cavitation locations (1 = top edge)")

