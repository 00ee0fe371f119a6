"""Study ``ch6-rig`` (thesis Ch.6): the reciprocating LIF rig — film, friction and power of a segment.

The segment load is the grid's ``ring[1].p_spring`` (F = p_sp·b·l0 with the
model's b = πD and l0). Extra metrics (ring 1, analysis window): asymmetry of
h0 about mid-cycle, largest asperity and oil friction, mean |F| in mid-stroke
(80–100°, 260–280°) and largest |F| within 10° of the dead centres, and the
share of the cycle with asperity friction above 10 % of μs·F.
"""
from __future__ import annotations

import math

import numpy as np

from .report import Report, Value, last_cycle, pyplot, thesis_friction, window

__all__ = ["METRICS", "SENSITIVITY_METRICS", "report"]

SENSITIVITY_METRICS = ("h_min_um", "h_min_max_um", "P_fric_mean_W")


def _phase(run) -> np.ndarray:
    return np.mod(run.theta_deg, 360.0)


def _asym(run) -> float:
    phi, h = _phase(run), run.ring("h_min")[:, 0]
    order = np.argsort(phi)
    mirrored = np.interp(360.0 - phi, phi[order], h[order], period=360.0)
    return float(1e6 * np.max(np.abs(h - mirrored)))


def _mid(run) -> float:
    phi, f = _phase(run), np.abs(run.ring("F_fric")[:, 0])
    sel = ((phi >= 80) & (phi <= 100)) | ((phi >= 260) & (phi <= 280))
    return float(f[sel].mean())


def _dc(run) -> float:
    phi, f = _phase(run), np.abs(run.ring("F_fric")[:, 0])
    sel = (phi <= 10) | (phi >= 350) | (np.abs(phi - 180) <= 10)
    return float(f[sel].max())


def segment_load(model) -> float:
    """Radial load of the segment F = p_sp·πD·l0 (πD = b). [N]"""
    ring = model.rings[0]
    return ring.p_spring * math.pi * model.geometry.bore * ring.width


def _cover(run) -> float:
    limit = 0.1 * run.model.contact.mu_s * segment_load(run.model)
    return float(100.0 * np.mean(np.abs(run.ring("F_fric_asp")[:, 0]) > limit))


METRICS = {
    "h_asym_um": _asym,
    "F_asp_max_N": lambda r: float(np.abs(r.ring("F_fric_asp")[:, 0]).max()),
    "F_oil_max_N": lambda r: float(np.abs(r.ring("F_fric_oil")[:, 0]).max()),
    "F_mid_N": _mid,
    "F_dc_N": _dc,
    "asp_cover_pct": _cover,
}

def report(ctx) -> Report:
    """The thesis's loads 30/90/130 N are the grid's three spring pressures, smallest first (so that a
    ``--set`` of the ring's width still maps them; the loads shown are the run's, p_sp·b·l0)."""
    rep = Report()
    v = rep.values
    model = ctx.model()
    b_l0 = math.pi * model.geometry.bore * model.rings[0].width
    mu_s = model.contact.mu_s
    rows = ctx.ok_rows()
    by_load = sorted((r for r in rows if r["rpm"] == 60.0), key=lambda r: r["ring[1].p_spring"])
    springs = sorted({r["ring[1].p_spring"] for r in rows})
    at30 = sorted((r for r in rows if springs and r["ring[1].p_spring"] == springs[0]), key=lambda r: r["rpm"])
    loads = [r["ring[1].p_spring"] * b_l0 for r in by_load]
    thesis_loads = dict(zip(springs, (30.0, 90.0, 130.0)))
    r30 = next((r for r in by_load if r["ring[1].p_spring"] == springs[0]), None) if springs else None
    if r30:
        v["h_min_30"] = Value(r30["h_min_um"], f"{r30['h_min_um']:.2f} µm")
        v["h_max_30"] = Value(r30["h_min_max_um"], f"{r30['h_min_max_um']:.2f} µm")
        v["trend_sym"] = Value(r30["h_asym_um"], f"{r30['h_asym_um']:.2f} µm")
    for load, key, hi in ((90.0, "window_90", 4.0), (130.0, "window_130", 6.0)):
        r = next((x for x in by_load if thesis_loads.get(x["ring[1].p_spring"]) == load), None)
        if r:
            v[key] = Value(r["h_min_um"] >= 0 and r["h_min_max_um"] <= hi,
                           f"h0 {r['h_min_um']:.2f}–{r['h_min_max_um']:.2f} µm")
    if len(by_load) >= 2:
        means = []
        for r in by_load:
            tr = ctx.traces(r)
            means.append(float(tr["h_min"][last_cycle(tr), 0].mean() * 1e6) if tr is not None else math.nan)
        falls = all(a > b for a, b in zip(means, means[1:])) and all(
            a["h_min_um"] > b["h_min_um"] for a, b in zip(by_load, by_load[1:]))
        v["trend_h_load"] = Value(falls, "mean h0 " + " > ".join(f"{m:.2f}" for m in means) + " µm at "
                                  + "/".join(f"{f:.0f}" for f in loads) + " N")
        v["load_per_b"] = Value(max(loads) / (math.pi * model.geometry.bore) / 1e3,
                                f"{min(loads) / (math.pi * model.geometry.bore) / 1e3:.2f}–"
                                f"{max(loads) / (math.pi * model.geometry.bore) / 1e3:.2f} kN/m")
    speed = 2 * model.geometry.stroke * 10 / 60 * 100
    v["speed_10"] = Value(speed, f"{speed:.3g} cm/s")
    if at30:
        rpm = [r["rpm"] for r in at30]
        power = [r["P_fric_mean_W"] * 1e3 for r in at30]
        i = int(np.argmin(power))
        shares = ", ".join(f"{r['asp_share_pct']:.0f} % at {r['rpm']:.0f}" for r in at30 if r["rpm"] <= 60.0)
        v["p_min_rpm"] = Value(rpm[i], f"{rpm[i]:.0f} RPM ({power[i]:.1f} mW)",
                               why=f"the asperity share of the power is {shares} RPM (σ = "
                                   f"{1e6 * model.surface.sigma:.3g} µm; E, ν unstated): the power is lowest at "
                                   f"{rpm[i]:.0f} RPM")
        v["window_p"] = Value(all(40 <= p <= 140 for p in power), ", ".join(f"{p:.0f}" for p in power) + " mW")
        if 60.0 in rpm:
            j = rpm.index(60.0)
            ok = all(a > b for a, b in zip(power[:j + 1], power[1:j + 1])) and all(
                a < b for a, b in zip(power[j:], power[j + 1:]))
            v["trend_p"] = Value(ok, " → ".join(f"{p:.0f}" for p in power) + " mW",
                                 why=f"the power is lowest at {rpm[i]:.0f} RPM (see the speed row)")
        fr = [ctx.traces(r) for r in at30 if r["rpm"] in (10.0, 20.0, 40.0)]
        if fr and all(t is not None for t in fr):
            lo = min(float(thesis_friction(t["F_fric"][last_cycle(t), 0]).min()) for t in fr)
            hi = max(float(thesis_friction(t["F_fric"][last_cycle(t), 0]).max()) for t in fr)
            v["window_f"] = Value(lo >= -10 and hi <= 10, f"{lo:.2f} … {hi:.2f} N")
        r10 = next((r for r in at30 if r["rpm"] == 10.0), None)
        if r10:
            bound = mu_s * springs[0] * b_l0
            cover = r10["asp_cover_pct"] >= 90.0 and r10["F_dc_N"] >= r10["F_mid_N"]
            v["trend_10rpm"] = Value(cover, f"asperity friction over {r10['asp_cover_pct']:.0f} % of the cycle; "
                                     f"dead centres {r10['F_dc_N']:.2f} N vs mid-stroke {r10['F_mid_N']:.2f} N")
            v["bound_6n"] = Value(r10["F_asp_max_N"], f"{r10['F_asp_max_N']:.2f} N (μs·F = {bound:.1f} N)")
            v["hyd_10rpm"] = Value(r10["F_oil_max_N"] / r10["F_asp_max_N"],
                                   f"{r10['F_oil_max_N'] / r10['F_asp_max_N']:.3f} ({r10['F_oil_max_N']:.3f} N)")
        r40 = next((r for r in at30 if r["rpm"] == 40.0), None)
        if r40:
            ratio = r40["F_mid_N"] / r40["F_dc_N"]
            v["trend_40rpm"] = Value(ratio < 0.3, f"mid-stroke / dead centre = {ratio:.2f}")
        rep.tables.append(("Power loss at 30 N (Fig 6.8)", ["N [RPM]", "P sim [mW]", "thesis window",
                                                            "asperity share [%]", "h0 min–max [µm]"],
                           [[f"{r['rpm']:.0f}", f"{r['P_fric_mean_W'] * 1e3:.1f}", "40–140 mW",
                             f"{r['asp_share_pct']:.0f}", f"{r['h_min_um']:.2f}–{r['h_min_max_um']:.2f}"]
                            for r in at30]))
    rep.tables.append(("Film per load at 60 RPM (Fig 6.6)", ["load [N]", "h0 min [µm]", "h0 max [µm]",
                                                             "thesis window"],
                       [[f"{f:.0f}", f"{r['h_min_um']:.2f}", f"{r['h_min_max_um']:.2f}",
                         {30: "2–8 µm [S]", 90: "0–4 µm [A]", 130: "0–6 µm [A]"}.get(
                             thesis_loads.get(r["ring[1].p_spring"]), "")]
                        for f, r in zip(loads, by_load)]))
    v["lif_error"] = Value(None, "measurement uncertainty (≈ 7–25 %), not a model output")
    v["debris"] = Value(None, "measurement effect, not modelled")
    if ctx.draw:
        _figures(ctx, rep, by_load, loads, at30, thesis_loads)
    return rep


def _figures(ctx, rep, by_load, loads, at30, thesis_loads) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5))
    windows = {30.0: (0, 10), 90.0: (0, 4), 130.0: (0, 6)}     # Fig 6.6 [A], by the thesis's load
    for ax, r, f in zip(axes[0], by_load, loads):
        tr = ctx.traces(r)
        if tr is None:
            continue
        w = last_cycle(tr)
        th = np.mod(tr["theta_deg"][w], 360.0)
        order = np.argsort(th)
        ax.plot(th[order], tr["h_min"][w, 0][order] * 1e6)
        ax.set(xlim=(0, 360), ylim=windows.get(thesis_loads.get(r["ring[1].p_spring"]), (None, None)),
               xlabel="θ [deg] (0 = TDC side)",
               ylabel="h0 [µm]", title=f"Fig 6.6: {f:.0f} N, 60 RPM")
    for ax, rpm in zip(axes[1], (10.0, 20.0, 40.0)):
        r = next((x for x in at30 if x["rpm"] == rpm), None)
        tr = ctx.traces(r) if r else None
        if tr is None:
            continue
        w = last_cycle(tr)
        th = np.mod(tr["theta_deg"][w], 360.0)
        order = np.argsort(th)
        for name, style, label in (("F_fric", "k-", "total"), ("F_fric_oil", "b--", "oil"),
                                   ("F_fric_asp", "r:", "asperity")):
            ax.plot(th[order], thesis_friction(tr[name][w, 0])[order], style, label=label)
        ax.set(xlim=(0, 360), ylim=(-10, 10), xlabel="θ [deg]", ylabel="friction [N] (thesis sign)",
               title=f"Fig 6.7: 30 N, {rpm:.0f} RPM")
        ax.legend(fontsize=7)
    rep.add_figure(fig, ctx.out, "fig_6_6_6_7.png",
                   "Figs 6.6/6.7 in the thesis's windows: h0(θ) per load at 60 RPM, friction per speed at 30 N "
                   "(force on the liner, + toward TDC)", key=True)
    fig, ax = plt.subplots(figsize=(5.5, 4))
    power = [r["P_fric_mean_W"] * 1e3 for r in at30]
    ax.plot([r["rpm"] for r in at30], power, "o-", label="this project")
    ax.axvline(60, color="r", lw=0.8, label="thesis minimum (60 RPM)")
    window(ax, 40, 140, power)
    ax.set(xlabel="N [RPM]", ylabel="mean power loss [mW]", title="Fig 6.8: 30 N")
    ax.legend(fontsize=8)
    rep.add_figure(fig, ctx.out, "fig_6_8.png",
                   "Fig 6.8: cycle-mean power loss vs speed at 30 N (thesis window 40–140 mW)")
