"""Study ``ch3-curvature`` (thesis Ch.3a): ring curvature on the rig geometry, flooded vs starved.

Extra metrics (ring 1, analysed revolution, θ_B from BDC; the upstroke is
θ_B 0–180°, oil entering at the top edge): h0 at 90°, its minimum after TDC
(180–270°), its mean within 2° of the dead centres; starvation onsets after
BDC (0–90°) and after TDC (180–270°) and the end of the accumulation and of
its use after BDC, from the solver's ``regime`` output; inlet and cavitation locations at 90° in the thesis's
coordinate (1 = top edge) and the wetted share there and at the dead centres.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .report import Report, Value, bdc_axis, last_cycle, pyplot

__all__ = ["METRICS", "SENSITIVITY_METRICS", "report"]

SENSITIVITY_METRICS = ("h90_um", "h_turn_um", "starve_onset_deg", "wetted90_pct")


def _th(run) -> np.ndarray:
    return np.mod(bdc_axis(run.theta_deg), 360.0)


def _at(run, name, lo, hi, how=np.mean) -> float:
    th = _th(run)
    sel = (th >= lo) & (th <= hi)
    return float(how(run.ring(name)[sel, 0])) if sel.any() else math.nan


def _first(run, mask, lo, hi) -> float:
    th = _th(run)
    hit = np.flatnonzero(mask & (th > lo) & (th < hi))
    return float(th[hit[0]]) if hit.size else math.nan


def _runs(run, code: int, lo: float, hi: float) -> list[tuple[float, float]]:
    """(start, end) θ_B of the runs of ``regime == code`` inside (lo, hi)."""
    th = _th(run)
    sel = (th > lo) & (th < hi)
    mask = (run.ring("regime")[:, 0] == code) & sel
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(int), [0]))))
    return [(float(th[a]), float(th[b - 1])) for a, b in zip(edges[::2], edges[1::2])]


def _acc_end(run) -> float:
    """End of the first accumulation after BDC (regime 1 = accumulating)."""
    runs = _runs(run, 1, 0.0, 90.0)
    return runs[0][1] if runs else math.nan


def _use_end(run) -> float:
    """End of the use of the accumulated oil after BDC (regime 2 = consuming), after the accumulation."""
    start = _acc_end(run)
    runs = [r for r in _runs(run, 2, 0.0, 90.0) if math.isnan(start) or r[0] >= start]
    return runs[0][1] if runs else math.nan


def _wetted(run, lo, hi) -> float:
    th = _th(run)
    sel = (th >= lo) & (th <= hi)
    width = run.model.rings[0].width
    return float(100.0 * np.mean(np.abs(run.ring("x_cav")[sel, 0] - run.ring("x_inlet")[sel, 0]) / width))


def _wetted_dc(run) -> float:
    th = _th(run)
    width = run.model.rings[0].width
    sel = (th <= 2.0) | (th >= 358.0) | (np.abs(th - 180.0) <= 2.0)
    return float(100.0 * np.min(np.abs(run.ring("x_cav")[sel, 0] - run.ring("x_inlet")[sel, 0]) / width))


def _loc(run, name) -> float:
    th = _th(run)
    sel = (th >= 88.0) & (th <= 92.0)
    return float(np.mean(1.0 - run.ring(name)[sel, 0] / run.model.rings[0].width))


METRICS = {
    "h90_um": lambda r: 1e6 * _at(r, "h_min", 88.0, 92.0),
    "h_turn_um": lambda r: 1e6 * _at(r, "h_min", 180.0, 270.0, np.min),
    "h_dc_um": lambda r: 1e6 * float(np.mean([_at(r, "h_min", 178.0, 182.0), _at(r, "h_min", 0.0, 2.0)])),
    "starve_onset_deg": lambda r: _first(r, r.ring("regime")[:, 0] == 3, 0.0, 90.0),
    "starve_tdc_deg": lambda r: _first(r, r.ring("regime")[:, 0] == 3, 180.0, 270.0),
    "acc_end_deg": _acc_end,
    "use_end_deg": _use_end,
    "x_in90_rel": lambda r: _loc(r, "x_inlet"),
    "x_cav90_rel": lambda r: _loc(r, "x_cav"),
    "wetted90_pct": lambda r: _wetted(r, 88.0, 92.0),
    "wetted_dc_pct": _wetted_dc,
}


def _maxima(h: np.ndarray) -> int:
    k = np.convolve(h, np.ones(5) / 5, mode="valid")
    d = np.sign(np.diff(k))
    d = d[d != 0]
    return int(np.sum((d[:-1] > 0) & (d[1:] < 0)))


def _trace(ctx, row):
    tr = ctx.traces(row) if row else None
    if tr is None:
        return None
    w = last_cycle(tr)
    th = np.mod(bdc_axis(tr["theta_deg"][w]), 360.0)
    order = np.argsort(th)
    return th[order], {k: tr[k][w, 0][order] for k in ("h_min", "h_inlet", "h_cav", "h_out", "x_inlet", "x_cav",
                                                        "V_acc", "starved")}


def report(ctx) -> Report:
    rep = Report()
    v = rep.values
    model = ctx.model()
    width = model.rings[0].width
    radii = (0.1, 0.2, 0.3)
    fl = {r: ctx.find_point({"ring[1].radius": r, "supply": "flooded"}) for r in radii}
    st = {r: ctx.find_point({"ring[1].radius": r, "supply": "starved"}) for r in radii}
    s3, f3 = st.get(0.3), fl.get(0.3)
    if s3:
        for key, name in (("acc_end", "acc_end_deg"), ("use_end", "use_end_deg"), ("onset", "starve_onset_deg"),
                          ("onset_tdc", "starve_tdc_deg")):
            x = s3.get(name, math.nan)
            v[key] = Value(x, f"{x:.0f}°")
        lag = s3.get("starve_tdc_deg", math.nan) - 180.0 - s3.get("starve_onset_deg", math.nan)
        v["onset_lag"] = Value(lag, f"{lag:.0f}°", why=f"the sequence after TDC starts {lag:+.0f}° from the one "
                                                        "after BDC (thesis +20°, its squeeze delay)")
        film = 1e6 * float(ctx.settings_of(s3).get("liner.h_initial", model.liner.h_initial))
        acc, use = s3.get("acc_end_deg", math.nan), s3.get("use_end_deg", math.nan)
        v["acc_end"] = replace(v["acc_end"], why=f"with the {film:.3g} µm starved film (calibrated on the onset row) "
                                                 f"the ring accumulates for {acc:.0f}° after BDC only")
        v["use_end"] = replace(v["use_end"], why=f"the store is used up {use - acc:.0f}° after the accumulation ends")
        v["onset_tdc"] = replace(v["onset_tdc"], why=f"the post-TDC onset is {s3.get('starve_tdc_deg', math.nan) - 180:.0f}° "
                                                     "after TDC (thesis 50°)")
        t = _trace(ctx, s3)
        if t is not None:
            th, c = t
            humps = []
            for lo in (s3.get("starve_onset_deg", math.nan), s3.get("starve_tdc_deg", math.nan)):
                sel = (th > lo) & (th < lo + 40)
                h = c["h_min"][sel]
                humps.append(bool(h.size > 5 and _maxima(h) >= 1))
            v["humps"] = Value(all(humps), f"after {s3.get('starve_onset_deg', math.nan):.0f}°: "
                                           f"{'yes' if humps[0] else 'no'}; after "
                                           f"{s3.get('starve_tdc_deg', math.nan):.0f}°: {'yes' if humps[1] else 'no'}")
    if f3:
        v["inlet90"] = Value(f3["x_in90_rel"], f"{f3['x_in90_rel']:.2f}")
        v["cav90"] = Value(f3["x_cav90_rel"], f"{f3['x_cav90_rel']:.2f}")
        v["wet90"] = Value(f3["wetted90_pct"], f"{f3['wetted90_pct']:.0f} %")
        v["wet_dc"] = Value(f3["wetted_dc_pct"], f"{f3['wetted_dc_pct']:.0f} %")
    rows_f = [fl[r] for r in radii if fl[r]]
    rows_s = [st[r] for r in radii if st[r]]
    if rows_f:
        v["window_a"] = Value(all(2.0 <= r["h_min_um"] and r["h_min_max_um"] <= 10.0 for r in rows_f),
                              "flooded h0 " + "; ".join(f"{r['ring[1].radius'] * 1e3:.0f}: {r['h_min_um']:.2f}–"
                                                        f"{r['h_min_max_um']:.2f} µm" for r in rows_f))
    if rows_s:
        v["window_b"] = Value(all(2.0 <= r["h_min_um"] and r["h_min_max_um"] <= 7.0 for r in rows_s),
                              "starved h0 " + "; ".join(f"{r['ring[1].radius'] * 1e3:.0f}: {r['h_min_um']:.2f}–"
                                                        f"{r['h_min_max_um']:.2f} µm" for r in rows_s))
    if len(rows_f) == 3:
        mid = [r["h90_um"] for r in rows_f]
        v["trend_mid"] = Value(mid[0] > mid[1] > mid[2], "h0 at 90°: " + " > ".join(f"{x:.2f}" for x in mid) + " µm")
        dc = [r["h_dc_um"] for r in rows_f]
        v["trend_dc"] = Value(dc[2] == max(dc), "h0 at the dead centres: " + ", ".join(f"{x:.2f}" for x in dc) + " µm")
    smooth, breaks = True, True
    below = True
    for r in radii:
        tf, ts = _trace(ctx, fl.get(r)), _trace(ctx, st.get(r))
        if tf is not None:
            th, c = tf
            for lo, hi in ((5, 175), (185, 355)):
                sel = (th > lo) & (th < hi)
                smooth &= _maxima(c["h_min"][sel]) == 1
        if ts is not None and tf is not None:
            th_s, cs = ts
            breaks &= bool(np.any(cs["starved"] > 0.5))
            below &= bool(np.all(cs["h_min"] <= np.interp(th_s, tf[0], tf[1]["h_min"]) * (1 + 1e-6)))
    v["trend_smooth"] = Value(smooth and breaks, ("flooded: one maximum per stroke" if smooth else
                                                  "flooded: more than one maximum in a stroke")
                              + ("; starved: starvation onsets present" if breaks else "; starved: never starved"))
    v["trend_below"] = Value(below, "starved ≤ flooded at every step" if below else "starved above flooded somewhere")
    if rows_s:
        locs = [r["x_in90_rel"] for r in rows_s]
        v["trend_inlet"] = Value(all(x < 0.9 for x in locs), "starved inlet at 90°: " + ", ".join(
            f"{x:.2f}" for x in locs))
    h_rule = width ** 2 / 4 / (2 * 0.3) / 2
    v["rule"] = Value(h_rule * 1e6, f"{h_rule * 1e6:.2f} µm")
    rep.tables.append(("Per case (thesis: onsets 30°/230°, accumulation used by 45°, r 300 flooded at 90°: "
                       "inlet 1, cavitation 0.3, 70 % wetted)",
                       ["case", "onset after BDC/TDC [°]", "accumulation end / used [°]", "X_in, X_cav at 90°",
                        "wetted at 90° [%]", "h0 at 90° [µm]", "post-TDC minimum [µm]"],
                       [[f"r {r['ring[1].radius'] * 1e3:.0f} mm, {r['supply']}",
                         f"{r.get('starve_onset_deg', math.nan):.0f}/{r.get('starve_tdc_deg', math.nan):.0f}",
                         f"{r.get('acc_end_deg', math.nan):.0f}/{r.get('use_end_deg', math.nan):.0f}",
                         f"{r['x_in90_rel']:.2f}, {r['x_cav90_rel']:.2f}", f"{r['wetted90_pct']:.0f}",
                         f"{r['h90_um']:.2f}", f"{r['h_turn_um']:.2f}"] for r in rows_f + rows_s]))
    if ctx.draw:
        _figures(ctx, rep, fl, st, width)
    return rep


def _figures(ctx, rep, fl, st, width) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(15, 7))
    for ax, supply, rows in ((axes[0, 0], "flooded", fl), (axes[1, 0], "starved", st)):
        t = _trace(ctx, rows.get(0.3))
        if t is None:
            continue
        th, c = t
        for name, label in (("h_inlet", "h*"), ("h_min", "h0"), ("h_cav", "h_cavi"), ("h_out", "h_out∞")):
            ax.plot(th, c[name] * 1e6, label=label)
        ax.set(xlim=(0, 360), ylim=(0, 15), title=f"Fig 3.2{'ab'[supply == 'starved']}: r 300 mm, {supply}",
               ylabel="film [µm]", xlabel="θ [deg] from BDC")
        ax.legend(fontsize=7)
    for ax, rows, ylim, name in ((axes[0, 1], fl, (2, 10), "Fig 3.3a: flooded h0"),
                                 (axes[1, 1], st, (2, 7), "Fig 3.3b: starved h0")):
        for r in (0.1, 0.2, 0.3):
            t = _trace(ctx, rows.get(r))
            if t is not None:
                ax.plot(t[0], t[1]["h_min"] * 1e6, label=f"r {r * 1e3:.0f} mm")
        ax.set(xlim=(0, 360), ylim=ylim, title=name, xlabel="θ [deg] from BDC", ylabel="h0 [µm]")
        ax.legend(fontsize=7)
    for ax, supply, rows in ((axes[0, 2], "flooded", fl), (axes[1, 2], "starved", st)):
        t = _trace(ctx, rows.get(0.3))
        if t is None:
            continue
        th, c = t
        a, b = 1 - c["x_inlet"] / width, 1 - c["x_cav"] / width
        ax.fill_between(th, np.minimum(a, b), np.maximum(a, b), color="0.85", label="wetted")
        ax.plot(th, a, label="inlet")
        ax.plot(th, b, label="cavitation")
        ax.set(xlim=(0, 360), ylim=(0, 1), title=f"Fig 3.4{'ab'[supply == 'starved']}: r 300 mm, {supply}",
               xlabel="θ [deg] from BDC", ylabel="location (1 = top edge)")
        ax.legend(fontsize=7)
    rep.add_figure(fig, ctx.out, "fig_3_2_3_4.png", "Figs 3.2–3.4: films (r 300 mm), h0 for three radii, inlet and "
                                                    "cavitation locations; θ from BDC, thesis windows", key=True)
