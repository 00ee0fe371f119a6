"""Study ``p3-transport`` (thesis Ch.4 / P3): one oil supply followed through 3 revolutions of one ring.

Extra metrics: ``consumption_pct`` (oil lost at TDC and BDC in % of the oil
initially over the stroke, πD·S·h + the triangle), ``s1_pct`` … ``s6_pct``
(each stroke's share of that loss), ``down_pct`` (share lost at BDC, i.e. at
the end of downstrokes), ``h_mean_um``. The ring's state per step for the
timelines is the solver's ``regime`` output (flooded, accumulating,
consuming, starved; collapsed and asperity-dominated shown as starved).
"""
from __future__ import annotations

import math

import numpy as np

from .metrics import stroke_losses, window_lost
from .report import Report, Value, pyplot

__all__ = ["METRICS", "SENSITIVITY_METRICS", "report", "states", "STATES"]

SENSITIVITY_METRICS = ("consumption_pct", "s1_pct", "down_pct", "h_mean_um")
STATES = ("flooded", "accumulating", "consuming", "starved")
#: consumption after 3 revolutions [%], thesis Ch.4 / P3 [S]
THESIS = {("flat", "none", 40.0): "10", ("flat", "none", 100.0): "5", ("flat", "combustion", 40.0): "36",
          ("flat", "combustion", 100.0): "16"}


def initial_oil(run) -> float:
    """Oil over the stroke at the start: πD·S·h_initial plus the injected triangle. [m³]"""
    m = run.model
    v = math.pi * m.geometry.bore * m.geometry.stroke * m.liner.h_initial
    if run.settings.get("inject", True):
        v += m.quill.volume_per_injection
    return v


def _consumption(run) -> float:
    return float(100.0 * sum(window_lost(run)) / initial_oil(run))


def _share(k: int):
    def share(run) -> float:
        losses = stroke_losses(run)
        total = losses.sum()
        return float(100.0 * losses[k] / total) if k < losses.size and total > 0 else math.nan
    return share


def _down(run) -> float:
    c, d = window_lost(run)
    return float(100.0 * d / (c + d)) if c + d > 0 else math.nan


METRICS = {"consumption_pct": _consumption, "down_pct": _down,
           "h_mean_um": lambda r: float(1e6 * r.ring("h_min")[:, 0].mean()),
           **{f"s{k + 1}_pct": _share(k) for k in range(6)}}


def states(tr: dict) -> np.ndarray:
    """Ring 1's state per step, an index into STATES: the solver's ``regime`` output (codes 0-3 are
    STATES; collapsed and asperity-dominated count as starved), else from the starved flag and V_acc."""
    if "regime" in tr:
        return np.minimum(tr["regime"][:, 0].astype(int), 3)
    starved = tr["starved"][:, 0] > 0.5
    v = tr["V_acc"][:, 0]
    dv = np.diff(np.concatenate(([0.0], v)))
    out = np.zeros(v.size, dtype=int)
    out[dv > 1e-15] = 1
    out[(dv < -1e-15)] = 2
    out[starved] = 3
    return out


def _intervals(theta: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """(start, end) angles of the runs of True in ``mask``."""
    out = []
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(int), [0]))))
    for a, b in zip(edges[::2], edges[1::2]):
        out.append((float(theta[a]), float(theta[b - 1])))
    return out


def _timeline(tr: dict, first: float = 0.0, last: float = 360.0) -> str:
    theta = tr["theta_deg"]
    st = states(tr)
    sel = (theta > first) & (theta <= last)
    parts = []
    for k, name in enumerate(STATES):
        for a, b in _intervals(theta[sel], st[sel] == k):
            if b - a >= 2.0:
                parts.append((a, f"{name} {a:.0f}–{b:.0f}°"))
    return "; ".join(p for _, p in sorted(parts))


#: Consumption after 3 revolutions, flat profile, no load, 40/70/100 RPM, of an independent implementation of the
#: same model (the figures quoted in issue 20): the gap to the thesis's 10 → 5 % is shared with it. [%]
INDEPENDENT_NO_LOAD = {40.0: 2.67, 70.0: 0.99, 100.0: 0.53}


def report(ctx) -> Report:
    rep = Report()
    v = rep.values
    rows = ctx.ok_rows()

    def row(profile, load, rpm):
        return ctx.find(profile=profile, load=load, rpm=rpm)

    cons = {(r["profile"], r["load"], r["rpm"]): r["consumption_pct"] for r in rows}
    by = {(r["profile"], r["load"], r["rpm"]): r for r in rows}
    none = [(n, cons[("flat", "none", n)]) for n in sorted({r["rpm"] for r in rows}) if ("flat", "none", n) in cons]
    shared = ""
    if not ctx.sets and not ctx.alternative and none:
        shared = ("; an independent implementation of the same model gives " + " / ".join(
            f"{INDEPENDENT_NO_LOAD[n]:.2f}" for n, _ in none if n in INDEPENDENT_NO_LOAD) + " % at " + "/".join(
            f"{n:.0f}" for n, _ in none if n in INDEPENDENT_NO_LOAD) + " RPM (issue 20), this project " + " / ".join(
            f"{c:.2f}" for n, c in none if n in INDEPENDENT_NO_LOAD) + " %: the gap to the thesis is shared")
    open_end = ctx.find(variant="cavitation", profile="flat", load="none", rpm=40.0)
    for load, key in (("none", "none"), ("combustion", "comb")):
        for rpm in (40.0, 100.0):
            c = cons.get(("flat", load, rpm))
            if c is None:
                continue
            r = by[("flat", load, rpm)]
            if load == "none":
                why = f"without gas load the ring passes {100 - c:.1f} % of the oil in 3 revolutions" + shared
                if open_end is not None and rpm == 40.0:
                    why += f"; open-end cavitation (sensitivity row): {open_end['consumption_pct']:.1f} %"
            else:
                why = (f"{r.get('s1_pct', math.nan):.0f} % of the loss is the first stroke's, lost at the first BDC "
                       f"({r.get('down_pct', math.nan):.0f} % of it at BDCs)")
            v[f"c_flat_{key}_{rpm:.0f}"] = Value(c, f"{c:.1f} %", why=why)
    speeds = sorted({r["rpm"] for r in rows})
    cases = [(p, l) for p in ("flat", "third") for l in ("none", "combustion")]

    def series(p, l):
        return [cons.get((p, l, n), math.nan) for n in speeds]

    if speeds:
        falls = all(all(a > b for a, b in zip(series(p, l), series(p, l)[1:])) for p, l in cases)
        v["trend_n"] = Value(falls, "; ".join(f"{p}/{l}: " + " → ".join(f"{x:.1f}" for x in series(p, l)) + " %"
                                              for p, l in cases))
        above = all(cons.get((p, "combustion", n), 0) > cons.get((p, "none", n), math.inf)
                    for p in ("flat", "third") for n in speeds)
        v["trend_load"] = Value(above, "combustion/no load: " + ", ".join(
            f"{cons.get(('flat', 'combustion', n), math.nan):.1f}/{cons.get(('flat', 'none', n), math.nan):.1f} %"
            for n in speeds) + " (flat)")
        below = [cons.get(("third", "none", n), math.nan) - cons.get(("flat", "none", n), math.nan) for n in speeds]
        v["third_none"] = Value(all(-10.0 < d < 0.0 for d in below),
                                "1/3 − flat: " + ", ".join(f"{d:+.1f}" for d in below) + " points")
        comb = [cons.get(("third", "combustion", n), math.nan) - cons.get(("flat", "combustion", n), math.nan)
                for n in speeds]
        v["third_comb"] = Value(all(d > 0.0 for d in comb),
                                "1/3 − flat: " + ", ".join(f"{d:+.2f}" for d in comb) + " points",
                                why=f"the 1/3 profile changes the loss under combustion by {min(comb):+.2f} to "
                                    f"{max(comb):+.2f} points")
        rel = [abs(cons.get(("third", "combustion", n), math.nan) / cons.get(("flat", "combustion", n), math.nan)
                   - 1.0) for n in speeds]
        v["trend_third"] = Value(all(x < 0.25 for x in rel), "relative change " + ", ".join(f"{x:.0%}" for x in rel))
    strokes, downs = [], []
    for r in rows:
        s = [r.get(f"s{k}_pct", math.nan) for k in range(1, 7)]
        strokes.append((r, s))
        downs.append((r, r.get("down_pct", math.nan)))
    if strokes:
        first = all(s[0] == max(s) for _, s in strokes)
        rev2, rev3 = [s[2] + s[3] for _, s in strokes], [s[4] + s[5] for _, s in strokes]
        steady = all(abs(b / a - 1.0) < 0.25 for a, b in zip(rev2, rev3) if a > 0)
        ratios = [b / a for a, b in zip(rev2, rev3) if a > 0]
        v["trend_stroke1"] = Value(first and steady, f"stroke 1 largest in {sum(s[0] == max(s) for _, s in strokes)}"
                                   f"/{len(strokes)} runs; revolution 3 / revolution 2 = "
                                   + ", ".join(f"{x:.2f}" for x in ratios),
                                   why=(f"revolution 3 loses {min(ratios):.2f}–{max(ratios):.2f} × what revolution 2 "
                                        "loses (constant within 25 % is the criterion)") if ratios else "")
        share = {(r["profile"], r["load"], r["rpm"]): r.get("s1_pct", math.nan) for r in rows}
        s1 = {k: x * cons[k] / 100 for k, x in share.items()}
        pairs = [n for n in speeds if ("flat", "combustion", n) in share and ("flat", "none", n) in share]
        if pairs:
            by_share = [share[("flat", "combustion", n)] / share[("flat", "none", n)] for n in pairs]
            by_loss = [s1[("flat", "combustion", n)] / s1[("flat", "none", n)] for n in pairs]
            loss = Value(max(by_loss), "stroke-1 loss in % of the initial oil, combustion/no load: " + ", ".join(
                f"{s1[('flat', 'combustion', n)]:.1f}/{s1[('flat', 'none', n)]:.1f} % (×{x:.3g})"
                for n, x in zip(pairs, by_loss)), span=(min(by_loss), max(by_loss)))
            v["stroke1_comb"] = Value(max(by_share), "stroke 1's share of the loss, combustion/no load (flat): "
                                      + ", ".join(f"{share[('flat', 'combustion', n)]:.0f}/{share[('flat', 'none', n)]:.0f}"
                                                  f" % (×{x:.3g})" for n, x in zip(pairs, by_share)),
                                      span=(min(by_share), max(by_share)),
                                      band=(("the loss reading (stroke 1's loss in % of the initial oil)", loss),))
        dn = {(r["profile"], r["load"], r["rpm"]): d for r, d in downs}
        major = all(d > 50.0 for d in dn.values())
        even = all(dn.get((p, l, speeds[-1]), 0) < dn.get((p, l, speeds[0]), 0) for p, l in cases)
        v["trend_down"] = Value(major and even, "down share " + "; ".join(
            f"{p}/{l}: " + " → ".join(f"{dn.get((p, l, n), math.nan):.0f}" for n in speeds) + " %" for p, l in cases))
    base = row("flat", "none", 40.0)
    if base:
        v["h_mean"] = Value(base["h_mean_um"], f"{base['h_mean_um']:.1f} µm")
    flat = [cons.get(("flat", load, n)) for load in ("none", "combustion") for n in (speeds[0], speeds[-1])] \
        if speeds else []
    if flat and None not in flat:
        rep.summary = (f"consumption, flat profile: no load {flat[0]:.1f} → {flat[1]:.1f} % (thesis 10 → 5"
                       + (", an independent implementation 2.67 → 0.53" if shared else "")
                       + f"), combustion {flat[2]:.0f} → {flat[3]:.0f} % (36 → 16)")
    _timelines(ctx, row, v, rep)
    _checks(ctx, v)
    rep.tables.append(("Consumption after 3 revolutions (Fig 4.5)", ["profile", "load", "N [RPM]", "consumption [%]",
                                                                    "thesis [%]", "down share [%]",
                                                                    "strokes 1–6 [% of loss]"],
                       [[r["profile"], r["load"], f"{r['rpm']:.0f}", f"{r['consumption_pct']:.1f}",
                         THESIS.get((r["profile"], r["load"], r["rpm"]), "–"),
                         f"{r.get('down_pct', math.nan):.0f}",
                         " / ".join(f"{r.get(f's{k}_pct', math.nan):.0f}" for k in range(1, 7))] for r in rows]))
    if ctx.draw:
        _figures(ctx, rep, row, rows, speeds)
    return rep


def _first(theta, mask, after=0.0, before=math.inf) -> float | None:
    hit = np.flatnonzero(mask & (theta > after) & (theta < before))
    return float(theta[hit[0]]) if hit.size else None


def _timelines(ctx, row, v, rep) -> None:
    lines = []
    for p, l in (("flat", "none"), ("flat", "combustion"), ("third", "none"), ("third", "combustion")):
        r = row(p, l, 40.0)
        tr = ctx.traces(r) if r else None
        if tr is None:
            continue
        theta, st = tr["theta_deg"], states(tr)
        lines.append([f"{p}, {l}", _timeline(tr, 0.0, 360.0)])
        if (p, l) == ("flat", "none"):
            acc_end = _first(theta, st != 1, after=theta[np.argmax(st == 1)]) if np.any(st == 1) else None
            if acc_end is not None:
                v["tl_acc_end"] = Value(acc_end, f"{acc_end:.0f}°")
            s0 = _first(theta, st == 3, before=180.0)
            if s0 is not None:
                v["tl_starve"] = Value(s0, f"{s0:.0f}°")
                s1 = _first(theta, st != 3, after=s0)
                if s1 is not None:
                    v["tl_starve_end"] = Value(s1, f"{s1:.0f}°")
        if (p, l) == ("flat", "combustion"):
            down = (theta > 0) & (theta < 180)
            flooded = not np.any(st[down] == 3)
            v["trend_flooded"] = Value(flooded, "no starved step in 0–180°" if flooded else
                                       f"starved from {_first(theta, st == 3, before=180):.0f}°")
            s0 = _first(theta, st == 3, after=180.0 if flooded else 0.0)
            if s0 is not None:
                v["tl_comb_starve"] = Value(s0, f"{s0:.0f}°", why=f"starved from {s0 - 180:.0f}° after BDC "
                                                                 "(thesis 50°)")
        if (p, l) == ("third", "none"):
            s0 = _first(theta, st == 3, before=180.0)
            if s0 is not None:
                f0 = _first(theta, st != 3, after=s0, before=180.0)
                if f0 is not None:
                    v["tl_third_flood"] = Value(f0, f"{f0:.0f}°")
                    f1 = _first(theta, st == 3, after=f0, before=180.0)
                    if f1 is not None:
                        v["tl_third_flood_end"] = Value(
                            f1, f"{f1:.0f}°", why=f"the triangle's oil lasts {f1 - f0:.0f}° from {f0:.0f}° (thesis "
                                                  f"54–80°) with a {ctx.model().quill.width:.3g} m base; its height "
                                                  "and split are unstated (assumption triangle)")
    if lines:
        rep.tables.append(("Ring states in the first revolution at 40 RPM (thesis: see the published rows)",
                           ["case", "this project"], lines))


def _checks(ctx, v) -> None:
    from ringpack.kinematics import piston_position
    from scipy.optimize import brentq

    model = ctx.model()
    g = model.geometry
    speeds = [2 * g.stroke * n / 60 for n in (40, 70, 100)]
    v["speeds"] = Value(speeds[0], ", ".join(f"{s:.3g}" for s in speeds) + " m/s")
    h = model.rings[0].width ** 2 / 4 / (2 * model.rings[0].profile.radius) / 2
    v["flat_oil"] = Value(h, f"{h * 1e6:.2f} µm; {math.pi * g.bore * g.stroke * h * 1e6:.1f} cm³")
    th = brentq(lambda t: float(piston_position(t, g.crank_radius, g.rod_length)) - g.stroke / 3, 0.0, math.pi)
    v["third_angle"] = Value(math.degrees(th), f"{math.degrees(th):.1f}°")
    v["liner_shape"] = Value(None, "see the liner-film figure")


def _figures(ctx, rep, row, rows, speeds) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
    colours = {1: "#cce5ff", 2: "#fff2cc", 3: "#f8cecc"}
    for ax, (p, l), letter in zip(axes.ravel(), (("flat", "none"), ("flat", "combustion"), ("third", "none"),
                                                 ("third", "combustion")), "abcd"):
        r = row(p, l, 40.0)
        tr = ctx.traces(r) if r else None
        if tr is None:
            continue
        theta = tr["theta_deg"]
        sel = theta <= 360.0
        st = states(tr)
        for k, colour in colours.items():
            for a, b in _intervals(theta[sel], st[sel] == k):
                ax.axvspan(a, b, color=colour, lw=0)
        for name, style, label in (("h_min", "k-", "h0"), ("h_inlet", "b--", "h* (inlet)"), ("h_out", "g:", "h_out")):
            ax.plot(theta[sel], tr[name][sel, 0] * 1e6, style, label=label)
        ax.set(ylim=(0, 60), xlim=(0, 360), title=f"Fig 4.2{letter}: {p}, {l} load, 40 RPM", ylabel="film [µm]")
        ax.legend(fontsize=7, loc="upper right")
    for ax in axes[1]:
        ax.set_xlabel("θ [deg] from TDC (shaded: blue accumulating, yellow consuming, red starved)")
    rep.add_figure(fig, ctx.out, "fig_4_2.png",
                   "Fig 4.2: films of the first revolution at 40 RPM, the ring's state shaded")
    fig, axes = plt.subplots(1, 2, figsize=(12, 4), sharey=True)
    for ax, load in zip(axes, ("none", "combustion")):
        for n, colour in zip(speeds, ("C0", "C1", "C2")):
            for p, style in (("flat", "-"), ("third", "--")):
                r = row(p, load, n)
                tr = ctx.traces(r) if r else None
                if tr is None:
                    continue
                if n == speeds[0]:
                    ax.plot(tr["liner_y"], tr["liner_h_first"] * 1e6, style, color="0.6",
                            label=f"{p}, initial")
                ax.plot(tr["liner_y"], tr["liner_h_last"] * 1e6, style, color=colour, label=f"{p}, {n:.0f} RPM")
        ax.set(xlim=(0, 3.72), ylim=(0, 60), xlabel="liner height below TDC [m]", ylabel="liner film [µm]",
               title=f"Fig 4.3: liner film after 3 revolutions, {load} load")
        ax.legend(fontsize=6, ncol=2)
    rep.add_figure(fig, ctx.out, "fig_4_3.png", "Fig 4.3: the liner film initially and after 3 revolutions")
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    labels, sim, thesis = [], [], []
    ref = {key: float(text) for key, text in THESIS.items()}
    for r in rows:
        labels.append(f"{r['profile'][0]}/{r['load'][0]}/{r['rpm']:.0f}")
        sim.append(r["consumption_pct"])
        thesis.append(ref.get((r["profile"], r["load"], r["rpm"]), np.nan))
    x = np.arange(len(labels))
    axes[0].bar(x - 0.2, sim, 0.4, label="this project")
    axes[0].bar(x + 0.2, thesis, 0.4, label="thesis")
    axes[0].set(xticks=x, ylim=(0, 50), ylabel="consumption [% of initial oil]", title="Fig 4.5")
    axes[0].set_xticklabels(labels, rotation=90, fontsize=7)
    axes[0].legend(fontsize=7)
    bottom = np.zeros(len(rows))
    for k in range(1, 7):
        share = np.array([r.get(f"s{k}_pct", 0.0) for r in rows])
        axes[1].bar(x, share, bottom=bottom, label=f"stroke {k}")
        bottom += np.nan_to_num(share)
    axes[1].set(xticks=x, ylim=(0, 100), ylabel="share of the loss [%]", title="Fig 4.4: per stroke")
    axes[1].set_xticklabels(labels, rotation=90, fontsize=7)
    axes[1].legend(fontsize=6)
    down = np.array([r.get("down_pct", np.nan) for r in rows])
    axes[2].bar(x, down, label="downstroke (lost at BDC)")
    axes[2].bar(x, 100 - down, bottom=down, label="upstroke (lost at TDC)")
    axes[2].axhline(50, color="k", lw=0.5)
    axes[2].set(xticks=x, ylim=(0, 100), ylabel="[%]", title="Fig 4.6: down/up split")
    axes[2].set_xticklabels(labels, rotation=90, fontsize=7)
    axes[2].legend(fontsize=7)
    rep.add_figure(fig, ctx.out, "fig_4_4_4_6.png",
                   "Figs 4.4–4.6: consumption after 3 revolutions against the thesis "
                   "(profile/load/RPM), per stroke, and down/up", key=True)
