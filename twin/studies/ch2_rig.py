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

from .report import Report, Value, bdc_axis, explain, last_cycle, pyplot, thesis_friction, window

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

KINEMATICS = ("the thesis evaluates eq. (1) on its BDC-origin angle, which mirrors the speed peaks to 74.5°/285.5°; "
              "correct crank kinematics (this project) put them at 105.5°/254.5° (studies.md §0)")
WINDOWS = {300.0: (-60, 40), 600.0: (-30, 20), 900.0: (-15, 15), 1200.0: (-20, 30)}


def _bells(h: np.ndarray) -> int:
    """Number of interior maxima of a smoothed film trace over one stroke."""
    k = np.convolve(h, np.ones(5) / 5, mode="valid")
    d = np.sign(np.diff(k))
    d = d[d != 0]
    return int(np.sum((d[:-1] > 0) & (d[1:] < 0)))


WHY = {
    "bdc_300": "at BDC the squeeze film still carries part of the spring load (h0 ≈ 2.4 µm ≈ 1.5 σ with σ = "
               "1.1·√2·Ra = 1.56 µm); the σ convention is unstated (σ = 1.1 Ra: sensitivity row)",
    "window_h": "η is 15.3 mPa s at every speed; Table 2.1's 12.9–15.3 mPa s at 80–86 °C suggests hotter, "
                "thinner films at the higher speeds (12.9 mPa s: sensitivity row)",
    "window_p": "1200 RPM exceeds 30 W with η 15.3 mPa s at every speed (no viscous heating, as in the thesis, but "
                "its faster runs were likely hotter: 12.9 mPa s is the sensitivity row)",
    "scraped": "the solver's flooded supply keeps the inlet at the leading edge but the ring sweeps the film it left "
               "itself (5 µm only at the start), so the downstroke scrapes the thicker upstroke film, more at higher "
               "N; the thesis's fresh 5 µm in every stroke is not reproduced",
}


def report(ctx) -> Report:
    rep = Report()
    v = rep.values
    rows = sorted(ctx.ok_rows(), key=lambda r: r["rpm"])
    if not rows:
        return rep
    speeds = [r["rpm"] for r in rows]
    up = [r["theta_hmax_up_deg"] for r in rows]
    down = [r["theta_hmax_down_deg"] for r in rows]
    v["hmax_up"] = Value(float(np.mean(up)), "/".join(f"{x:.0f}" for x in up) + "° at " + "/".join(
        f"{n:.0f}" for n in speeds) + " RPM", why=KINEMATICS)
    v["hmax_down"] = Value(float(np.mean(down)), "/".join(f"{x:.0f}" for x in down) + "°", why=KINEMATICS)
    by = {r["rpm"]: r for r in rows}
    for n, key in ((300.0, "turn_300"), (1200.0, "turn_1200")):
        if n in by:
            v[key] = Value(by[n]["theta_turn_deg"], f"{by[n]['theta_turn_deg']:.0f}°")
    if 300.0 in by:
        v["bdc_300"] = Value(by[300.0]["F_bdc_N"], f"{by[300.0]['F_bdc_N']:.1f} N")
        v["share_300"] = Value(by[300.0]["asp_share_pct"], f"{by[300.0]['asp_share_pct']:.0f} %")
    high = [by[n]["asp_share_pct"] for n in (900.0, 1200.0) if n in by]
    if high:
        v["share_900"] = Value(max(high), "/".join(f"{x:.1f}" for x in high) + " %")
    v["window_h"] = Value(all(2.0 <= r["h_min_um"] and r["h_min_max_um"] <= 10.0 for r in rows),
                          "; ".join(f"{r['rpm']:.0f}: {r['h_min_um']:.2f}–{r['h_min_max_um']:.2f} µm" for r in rows))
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
    v["window_p"] = Value(all(0 <= p <= 30 for p in power), ", ".join(f"{p:.1f}" for p in power) + " W")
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
                         + " mm³ per revolution (scraped up, up + down)")
    v["p_vs_measured"] = Value(None, "simulated: " + ", ".join(f"{p:.1f}" for p in power) + " W")
    v["ripple"] = Value(None, "measurement (not modelled)")
    model = ctx.model()
    ring = model.rings[0]
    coulomb = model.contact.mu_s * ring.p_spring * math.pi * model.geometry.bore * ring.width
    v["coulomb"] = Value(None, f"{ring.p_spring / 1e3:.1f} kPa; {coulomb:.1f} N")
    rep.summary = (f"film maxima {np.mean(up):.0f}°/{np.mean(down):.0f}° after BDC (thesis 75/285: its kinematics "
                   f"mirror the speed peaks); power {power[0]:.1f}–{power[-1]:.1f} W (window 0–30)")
    rep.tables.append(("Per speed (thesis: maxima 75/285°, turning point 205/215°, asperity share 45 %/≈0, "
                       "|F| at BDC 33.4 N)", ["N [RPM]", "θ of h0 maxima [°]", "turning point [°]", "P sim [W]",
                                              "asperity share [%]", "|F| at BDC [N]"],
                       [[f"{r['rpm']:.0f}", f"{r['theta_hmax_up_deg']:.0f}/{r['theta_hmax_down_deg']:.0f}",
                         f"{r['theta_turn_deg']:.0f}", f"{r['P_fric_mean_W']:.2f}", f"{r['asp_share_pct']:.1f}",
                         f"{r['F_bdc_N']:.1f}"] for r in rows]))
    explain(v, WHY)
    _figures(ctx, rep, rows)
    return rep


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

