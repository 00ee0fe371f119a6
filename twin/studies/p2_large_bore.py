"""Study ``p2-large-bore`` (P2): ring curvature on a large bore over one stroke, flooded vs starved.

The analysed stroke is the run's second (an upstroke after a downstroke from
TDC), so the starved ring meets the film the first left; its angle φ runs
0–180°. Extra metrics (ring 1): h0 at φ = 90°, 5°, 175°; the starvation
onset; the inlet location at mid-stroke (1 = the leading, top edge); the
largest peak pressure within 10° of the dead centres and the mean in mid-stroke;
the angle of the h0 minimum in the first 20°.
"""
from __future__ import annotations

import math

import numpy as np

from .report import Report, Value, pyplot

__all__ = ["METRICS", "SENSITIVITY_METRICS", "report"]

SENSITIVITY_METRICS = ("h_mid_um", "starve_onset_deg", "P_fric_mean_W")


def _phi(run) -> np.ndarray:
    step = float(run.settings.get("step_deg", 1.0))
    theta = run.theta_deg
    return theta - (theta[0] - step)


def _at(run, name, lo, hi, how=np.mean) -> float:
    phi = _phi(run)
    sel = (phi >= lo) & (phi <= hi)
    return float(how(run.ring(name)[sel, 0]))


def _onset(run) -> float:
    phi = _phi(run)
    hit = np.flatnonzero(run.ring("starved")[:, 0] > 0.5)
    return float(phi[hit[0]]) if hit.size else math.nan


def _dip(run) -> float:
    phi = _phi(run)
    sel = (phi > 0) & (phi <= 20)
    return float(phi[sel][int(np.argmin(run.ring("h_min")[sel, 0]))])


def _p_dc(run) -> float:
    phi = _phi(run)
    sel = (phi <= 10) | (phi >= 170)
    return float(run.ring("p_max")[sel, 0].max() / 1e6)


METRICS = {
    "h_mid_um": lambda r: 1e6 * _at(r, "h_min", 89, 91),
    "h5_um": lambda r: 1e6 * _at(r, "h_min", 4.5, 5.5),
    "h175_um": lambda r: 1e6 * _at(r, "h_min", 174.5, 175.5),
    "starve_onset_deg": _onset,
    "x_in_mid_rel": lambda r: 1.0 - _at(r, "x_inlet", 85, 95) / r.model.rings[0].width,
    "p_dc_MPa": _p_dc,
    "p_mid_MPa": lambda r: _at(r, "p_max", 80, 100) / 1e6,
    "dip_deg": _dip,
}


def report(ctx) -> Report:
    rep = Report()
    v = rep.values
    radii = (0.1, 0.2, 0.3)
    fl = [ctx.find_point({"ring[1].radius": r, "supply": "flooded"}) for r in radii]
    st = [ctx.find_point({"ring[1].radius": r, "supply": "starved"}) for r in radii]
    if st[1]:
        v["onset"] = Value(st[1]["starve_onset_deg"], f"{st[1]['starve_onset_deg']:.0f}°")
    flooded = [r for r in fl if r]
    starved = [r for r in st if r]
    if flooded:
        v["dip"] = Value(float(np.mean([r["dip_deg"] for r in flooded])),
                         "/".join(f"{r['dip_deg']:.0f}" for r in flooded) + "° (flooded r 100/200/300)")
        v["iter_flooded"] = Value(min(r["iterations_max"] for r in flooded),
                                  "max per step " + "/".join(f"{r['iterations_max']:.0f}" for r in flooded))
        v["inlet_flooded"] = Value(all(r["x_in_mid_rel"] > 0.999 for r in flooded) and all(
            r.get("starve_onset_deg") is None or math.isnan(r.get("starve_onset_deg", math.nan)) for r in flooded),
            "inlet location at mid-stroke " + ", ".join(f"{r['x_in_mid_rel']:.3f}" for r in flooded))
    if starved:
        v["iter_starved"] = Value(max(r["iterations_max"] for r in starved),
                                  "max per step " + "/".join(f"{r['iterations_max']:.0f}" for r in starved))
    every = flooded + starved
    if every:
        v["window_h"] = Value(all(r["h_min_max_um"] <= 50 for r in every),
                              f"h0 up to {max(r['h_min_max_um'] for r in every):.1f} µm")
        v["window_p"] = Value(all(r["P_fric_mean_W"] <= 5e3 for r in every),
                              "mean " + ", ".join(f"{r['P_fric_mean_W'] / 1e3:.2f}" for r in every) + " kW")
        v["window_it"] = Value(all(r["iterations_max"] <= 200 for r in every),
                               f"up to {max(r['iterations_max'] for r in every):.0f}")
    if len(flooded) == 3:
        mid = [r["h_mid_um"] for r in flooded]
        v["trend_mid"] = Value(mid[0] > mid[1] > mid[2], " > ".join(f"{x:.2f}" for x in mid) + " µm at 90°")
        ends = [0.5 * (r["h5_um"] + r["h175_um"]) for r in flooded]
        v["trend_ends"] = Value(ends[2] == max(ends),
                                "mean of 5°/175°: " + ", ".join(f"{x:.2f}" for x in ends) + " µm")
    if len(flooded) == 3 and len(starved) == 3:
        sm = [r["h_mid_um"] for r in starved]
        drop = [f["h_mid_um"] - s["h_mid_um"] for f, s in zip(flooded, starved)]
        v["trend_starved_r"] = Value(sm[0] < sm[1] < sm[2] and drop[0] == max(drop),
                                     "starved h0 at 90°: " + " < ".join(f"{x:.2f}" for x in sm)
                                     + " µm; drop below flooded " + ", ".join(f"{x:.2f}" for x in drop))
        locs = [r["x_in_mid_rel"] for r in starved]
        v["trend_inlet"] = Value(locs[0] < locs[1] < locs[2], "starved inlet at mid-stroke " + " < ".join(
            f"{x:.3f}" for x in locs))
        pdc = all(r["p_dc_MPa"] > r["p_mid_MPa"] for r in every)
        pst = [r["p_mid_MPa"] for r in starved]
        v["trend_p"] = Value(pdc and pst[0] > pst[1] > pst[2], "peak pressure near the dead centres / mid-stroke "
                             "[MPa]: " + ", ".join(f"{r['supply'][0]}{r['ring[1].radius'] * 1e3:.0f} "
                                                   f"{r['p_dc_MPa']:.2f}/{r['p_mid_MPa']:.2f}" for r in every)
                             + "; starved mid-stroke peak " + " > ".join(f"{x:.3f}" for x in pst) + " MPa",
                             why=_why_p(every, pst))
        pf, ps = [r["P_fric_mean_W"] for r in flooded], [r["P_fric_mean_W"] for r in starved]
        v["trend_power"] = Value(pf[0] < pf[1] < pf[2] and ps[0] < ps[1] < ps[2],
                                 "flooded " + " < ".join(f"{x / 1e3:.2f}" for x in pf) + " kW; starved "
                                 + " < ".join(f"{x / 1e3:.2f}" for x in ps) + " kW")
        v["trend_iter"] = Value(all(s["iterations_max"] > f["iterations_max"] for f, s in zip(flooded, starved)),
                                "max iterations flooded/starved " + ", ".join(
                                    f"{f['iterations_max']:.0f}/{s['iterations_max']:.0f}"
                                    for f, s in zip(flooded, starved)))
    rep.tables.append(("Per case", ["r [mm]", "supply", "h0 at 90° [µm]", "h0 at 5°/175° [µm]",
                                    "starvation onset [°]", "mean power [kW]", "max iterations"],
                       [[f"{r['ring[1].radius'] * 1e3:.0f}", r["supply"], f"{r['h_mid_um']:.2f}",
                         f"{r['h5_um']:.2f}/{r['h175_um']:.2f}", f"{r.get('starve_onset_deg', math.nan):.0f}",
                         f"{r['P_fric_mean_W'] / 1e3:.3f}", f"{r['iterations_max']:.0f}"] for r in every]))
    rep.notes.append("Friction here is the wetted film's shear only (the solver's stated simplification); P2 "
                     "integrates the Couette shear over the whole width, cavitated part included, so its power "
                     "loss is higher by the cavitated share.")
    if ctx.draw:
        _figures(ctx, rep, fl, st)
    return rep


def _why_p(every: list, starved_mid: list) -> str:
    """Which rings peak where, from the points."""
    mid = [r for r in every if r["p_mid_MPa"] >= r["p_dc_MPa"]]
    dc = [r for r in every if r["p_mid_MPa"] < r["p_dc_MPa"]]

    def names(rows):
        return ", ".join(f"{r['supply']} r {r['ring[1].radius'] * 1e3:.0f}" for r in rows) or "none"

    falls = all(a > b for a, b in zip(starved_mid, starved_mid[1:]))
    return (f"peak pressure mid-stroke above the dead centres: {names(mid)}; at the dead centres: {names(dc)}; "
            f"the starved mid-stroke peaks {'fall' if falls else 'do not fall'} as r grows")


def _figures(ctx, rep, fl, st) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(15, 7))
    step = float(ctx.spec.run.get("step_deg", 1.0))

    def trace(row):
        tr = ctx.traces(row) if row else None
        if tr is None:
            return None
        sel = tr["theta_deg"] > tr["theta_deg"][-1] - 180.0 + 1e-9
        phi = tr["theta_deg"][sel] - (tr["theta_deg"][sel][0] - step)
        return phi, {k: tr[k][sel, 0] for k in ("h_min", "h_inlet", "h_cav", "h_out", "x_inlet", "x_cav", "p_max",
                                                 "P_fric", "iterations")}

    for col, rows, supply in ((0, fl, "flooded"), (1, st, "starved")):
        for row, r in zip(rows, (100, 200, 300)):
            t = trace(row)
            if t is None:
                continue
            phi, c = t
            axes[col, 0].plot(phi, c["h_min"] * 1e6, label=f"r {r} mm")
            axes[col, 1].plot(phi, 1 - c["x_inlet"] / 5e-3, label=f"inlet, r {r}")
            axes[col, 2].plot(phi, c["P_fric"] / 1e3, label=f"r {r}")
        axes[col, 0].set(xlim=(0, 180), ylim=(0, 50), ylabel="h0 [µm]",
                         title=f"Fig {10 + col}: {supply} h0", xlabel="stroke angle [deg]")
        axes[col, 1].set(xlim=(0, 180), ylim=(0, 1), ylabel="inlet location (1 = leading edge)",
                         title=f"Figs 12–15: {supply} inlet", xlabel="stroke angle [deg]")
        axes[col, 2].set(xlim=(0, 180), ylim=(0, 5), ylabel="power loss [kW]", title=f"Fig 20: {supply}",
                         xlabel="stroke angle [deg]")
        for a in axes[col]:
            a.legend(fontsize=7)
    rep.add_figure(fig, ctx.out, "fig_p2.png",
                   "P2 Figs 10–15, 20: h0, inlet location and power loss over the stroke, "
                   "flooded (top) and starved (bottom), thesis windows", key=True)
