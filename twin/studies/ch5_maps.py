"""Study ``ch5-maps`` (thesis Ch.5): 4T50ME-X two-ring maps of lost oil and asperity friction.

Extra metrics: ``Q_oil_cm3`` (initial + injected oil, the sum of the solver's
stores at the end), ``Q_lost_rel_pct`` (Q_lost in % of it), ``Q_scrap_rel_pct``
(oil carried in front of ring 1: the largest V_acc of each stroke, summed, in
% of the oil), ``h_mid_um`` (mean film of ring 1 in mid-stroke, 60–120° of each
stroke). The combined map is the mean of the two min–max normalised maps
(the thesis's normalisation is unstated). Where the injected oil goes is
measured against the same rings run without the lubricator.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .metrics import CONTACT_N
from .report import Report, Value, bdc_axis, judge, pyplot

__all__ = ["METRICS", "SENSITIVITY_METRICS", "report", "maps", "combined"]

SENSITIVITY_METRICS = ("Q_lost_cm3", "Q_consumed_cm3", "Q_drained_cm3", "F_asp_mean_N", "F_asp_contact_N")


def _oil(run) -> float:
    i = run.window.stop - 1
    p = run.result.pack
    return float(1e6 * (p["V_liner"][i] + p["V_acc_total"][i] + p["V_under_rings"][i] + p["V_consumed"][i]
                        + p["V_drained"][i]))


def _scrap(run) -> float:
    from .metrics import dead_centre_steps

    v = run.result.ring["V_acc"][:, 0]
    start = run.window.start or 0
    ends = [i for i in dead_centre_steps(run.result.crank_angle) if i >= start]
    edges = [start] + [e + 1 for e in ends]
    peaks = [v[a:b].max() for a, b in zip(edges[:-1], edges[1:]) if b > a]
    return float(100.0 * 1e6 * sum(peaks) / _oil(run))


def _mid(run) -> float:
    phase = np.mod(run.theta_deg, 180.0)
    sel = (phase >= 60.0) & (phase <= 120.0)
    return float(1e6 * run.ring("h_min")[sel, 0].mean())


def _lost_rel(run) -> float:
    from .metrics import window_lost

    return float(100.0 * 1e6 * sum(window_lost(run)) / _oil(run))


METRICS = {"Q_oil_cm3": _oil, "Q_lost_rel_pct": _lost_rel, "Q_scrap_rel_pct": _scrap, "h_mid_um": _mid}

R_KEY, I_KEY, X_KEY = "ring[1].radius", "quill.position", "ring[1].xh0"


def maps(rows: list[dict], xh0: float, metric: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(r values, I values, metric[I, r]) of the injected points at ``xh0`` (NaN where missing)."""
    sel = [r for r in rows if math.isclose(r.get(X_KEY, math.nan), xh0) and I_KEY in r and "lubricator" not in r]
    rs = np.array(sorted({r[R_KEY] for r in sel}))
    qs = np.array(sorted({r[I_KEY] for r in sel}))
    z = np.full((qs.size, rs.size), np.nan)
    for r in sel:
        z[np.searchsorted(qs, r[I_KEY]), np.searchsorted(rs, r[R_KEY])] = r.get(metric, math.nan)
    return rs, qs, z


def combined(q: np.ndarray, f: np.ndarray, bounds=None) -> np.ndarray:
    """Mean of Q_lost and F_asp,mean, each min–max normalised (over ``bounds`` = (qlo, qhi, flo, fhi))."""
    qlo, qhi, flo, fhi = bounds or (np.nanmin(q), np.nanmax(q), np.nanmin(f), np.nanmax(f))
    return 0.5 * ((q - qlo) / (qhi - qlo) + (f - flo) / (fhi - flo))


def _argmin(rs, qs, z) -> tuple[float, float, float]:
    k = int(np.nanargmin(z))
    i, j = np.unravel_index(k, z.shape)
    return float(rs[j]), float(qs[i]), float(z[i, j])


def _value_at(rows, radius, position, xh0=0.6, metric="Q_lost_cm3", off=False):
    for r in rows:
        if not math.isclose(r.get(X_KEY, math.nan), xh0) or not math.isclose(r.get(R_KEY, math.nan), radius):
            continue
        if off and r.get("lubricator") == "off":
            return r.get(metric)
        if not off and "lubricator" not in r and math.isclose(r.get(I_KEY, math.nan), position):
            return r.get(metric)
    return None


def _rel_range(x: np.ndarray) -> float:
    """(max − min) / min of the finite values (the relative size of the differences among them)."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float((x.max() - x.min()) / x.min()) if x.size and x.min() > 0 else math.nan


def _margin(z: np.ndarray, rs: np.ndarray, radius: float, by: np.ndarray | None = None) -> float:
    """By how much the minimum along I at one radius wins: (runner-up − best) / best of ``z`` in that column,
    best and runner-up ranked by ``by`` (default ``z``): the difference that decides the optimal I."""
    j = int(np.argmin(np.abs(rs - radius)))
    col, rank = z[:, j], (z if by is None else by)[:, j]
    ok = np.flatnonzero(np.isfinite(col) & np.isfinite(rank))
    if ok.size < 2:
        return math.nan
    best, second = ok[np.argsort(rank[ok])[:2]]
    return float(abs(col[second] - col[best]) / abs(col[best])) if col[best] else math.nan


#: The rows also judged at the periodic state (the points after a run-in, grid value ``state = "periodic"``):
#: among them the optimum of F_asp,mean over r and I, which ranks the rings by friction (at a periodic state
#: Q_lost is the feed, so the optimum of Q_lost is not judged there).
PERIODIC_ROWS = ("window_q", "window_f", "i15_r", "i15_to_10", "f56_25_tdc", "f56_25_bdc", "f56_10", "f56_15",
                 "f56_met_25", "trend_small_r", "trend_f", "fmin_r", "fmin_i")


def report(ctx) -> Report:
    """The maps of the first sweep (3 cycles from the assumed film); the points at the periodic state (a run-in
    first, grid value ``state``) judged beside them as a band of the rows that they can evaluate."""
    from dataclasses import replace as copy

    periodic = [r for r in ctx.rows if r.get("state") == "periodic"]
    if not periodic:
        return _report(ctx)
    rep = _report(copy(ctx, rows=[r for r in ctx.rows if "state" not in r]))
    at = copy(ctx, rows=[{k: x for k, x in r.items() if k != "state"} for r in periodic], draw=False)
    per = _report(at)
    case = ctx.spec.cases.get("state", {}).get("periodic", {})
    runin = int(case.get("runin_cycles", 0))
    bounded = "thesis_mode" in case and not case["thesis_mode"]
    radii = sorted({r[R_KEY] for r in periodic})
    label = (f"the periodic state ({runin} cycles run in first{', thesis_mode off' if bounded else ''}; "
             + (f"r {radii[0] * 1e3:.0f}–{radii[-1] * 1e3:.0f} mm, {len(radii)} radii)" if len(radii) > 2 else
                f"r {'/'.join(f'{x * 1e3:.0f}' for x in radii)} mm)"))
    verdicts: dict = {}
    for p in ctx.spec.published:
        if p.id in PERIODIC_ROWS and p.id in per.values and p.id in rep.values:
            rep.values[p.id] = replace(rep.values[p.id], band=rep.values[p.id].band + ((label, per.values[p.id]),))
            verdicts.setdefault(judge(p, per.values[p.id])[0], []).append(p.quantity.split(" (")[0])
    rows = sorted((r for r in at.ok_rows() if I_KEY in r), key=lambda r: (r[R_KEY], r[I_KEY]))
    if rows:
        rep.tables.insert(0, (f"At the periodic state: {runin} cycles run in (lubricator feeding), then the "
                              f"{ctx.spec.run.get('cycles', 3):.0f} cycles measured"
                              + (" — with thesis_mode off: the store under each ring bounded by its film's "
                                 "content and the banks between the rings laid on the liner at the reversals "
                                 "(the thesis's unbounded store ratchets over a run-in, physics.md)"
                                 if bounded else ""),
                              ["r [mm]", "I", "Q_lost [cm³]", "at TDC / BDC [cm³]", "injected [cm³]",
                               "oil in the model [cm³]", "F_asp,mean [N]", "over contact steps [N]", "peak [N]"],
                              [[f"{r[R_KEY] * 1e3:.0f}", f"{r[I_KEY]:.2f}", f"{r['Q_lost_cm3']:.3f}",
                                f"{r['Q_consumed_cm3']:.3f} / {r['Q_drained_cm3']:.3f}", f"{r['Q_injected_cm3']:.2f}",
                                f"{r['Q_oil_cm3']:.1f}", f"{r['F_asp_mean_N']:.1f}",
                                f"{r.get('F_asp_contact_N', math.nan):.1f}",
                                f"{r.get('F_asp_peak_N', math.nan):.0f}"] for r in rows]))
        prs, pqs, pq = maps(at.ok_rows(), 0.6, "Q_lost_cm3")
        rep.tables.insert(1, _quill_effect(ctx, prs, pqs, pq, maps(at.ok_rows(), 0.6, "F_asp_mean_N")[2],
                                           "the periodic state"))
        words = {"agrees": "hold", "disagrees": "do not hold", "not resolved": "are not resolved (below the noise)",
                 "depends": "depend on an unstated input"}
        parts = [f"{words.get(k, k)}: " + "; ".join(verdicts[k]) for k in words if verdicts.get(k)]
        note = f"At {label} the thesis findings that " + ". Those that ".join(parts) + "."
        for a in ctx.spec.assumptions:
            if a.alternative.get("runin_cycles") is not None:
                note += _runin_effect(ctx, a, runin)
        rep.notes.append(note)
    return rep


def _runin_effect(ctx, assumption, runin: int) -> str:
    """A sentence: how much the measured cycles change with a longer run-in (the assumption's rerun points)."""
    longer = int(assumption.alternative["runin_cycles"])
    out = ""
    for point in ctx.sensitivity_points.get(assumption.id, []):
        base, alt = ctx.find_point(point), ctx.find_point(point, assumption.id)
        if not base or not alt:
            continue
        dq, df = alt["Q_lost_cm3"] / base["Q_lost_cm3"] - 1.0, alt["F_asp_mean_N"] / base["F_asp_mean_N"] - 1.0
        out += (f" Run in for {longer} instead of {runin} cycles (r {point[R_KEY] * 1e3:.0f} mm, I {point[I_KEY]:.2f}): "
                f"Q_lost {base['Q_lost_cm3']:.3f} → {alt['Q_lost_cm3']:.3f} cm³ ({dq:+.1%}), F_asp,mean "
                f"{base['F_asp_mean_N']:.1f} → {alt['F_asp_mean_N']:.1f} N ({df:+.0%}), the oil in the model "
                f"{base['Q_oil_cm3']:.1f} → {alt['Q_oil_cm3']:.1f} cm³"
                + (": the asperity friction is not periodic yet." if abs(df) >= _noise(ctx) else "."))
    return out


def _report(ctx) -> Report:
    rep = Report()
    v = rep.values
    rows = ctx.ok_rows()
    rs, qs, q = maps(rows, 0.6, "Q_lost_cm3")
    _, _, f = maps(rows, 0.6, "F_asp_mean_N")
    if q.size == 0 or np.all(np.isnan(q)):
        return rep
    model = ctx.model()
    film_um, sigma_um = 1e6 * model.liner.h_initial, 1e6 * model.surface.sigma
    cycles = float(ctx.spec.run.get("cycles", 3.0))
    r_q, i_q, q_min = _argmin(rs, qs, q)
    r_f, i_f, f_min = _argmin(rs, qs, f)
    q_edge, f_edge = r_q in (rs[0], rs[-1]), r_f in (rs[0], rs[-1])
    v["qmin_r"] = Value(r_q * 1e3, f"{r_q * 1e3:.0f} mm{' at the grid end' if q_edge else ''} ({q_min:.3g} cm³)",
                        edge=q_edge)
    if q_edge and rs.size > 1:
        j0 = int(np.argmin(np.abs(rs - r_q)))
        j1 = 1 if j0 == 0 else j0 - 1
        i0 = int(np.argmin(np.abs(qs - i_q)))
        v["qmin_r"] = replace(v["qmin_r"], why=f"at I = {i_q:.2f} Q_lost is {q[i0, j0]:.3g} cm³ at r {rs[j0] * 1e3:.0f} "
                                                f"mm against {q[i0, j1]:.3g} at {rs[j1] * 1e3:.0f} mm: it still falls "
                                                "at the grid's end, the minimum is not inside the grid")
    spread_qi = _margin(q, rs, r_q)
    v["qmin_i"] = Value(i_q, f"{i_q:.2f} (the runner-up I {100 * spread_qi:.2g} % higher; Q_lost varies "
                             f"{100 * _rel_range(q[:, int(np.argmin(np.abs(rs - r_q)))]):.2g} % along I at r "
                             f"{r_q * 1e3:.0f} mm)", spread=spread_qi, edge=i_q in (qs[0], qs[-1]))
    v["fmin_r"] = Value(r_f * 1e3, f"{r_f * 1e3:.0f} mm{' at the grid end' if f_edge else ''} ({f_min:.3g} N)",
                        edge=f_edge)
    spread_fi = _margin(f, rs, r_f)
    v["fmin_i"] = Value(i_f, f"{i_f:.2f} (the runner-up I {100 * spread_fi:.2g} % higher at r {r_f * 1e3:.0f} mm)",
                        spread=spread_fi, edge=i_f in (qs[0], qs[-1]))
    v["q_ratio"] = Value(float(np.nanmax(q) / q_min), f"{np.nanmax(q) / q_min:.3f}")
    v["f_ratio"] = Value(float(np.nanmax(f) / f_min), f"{np.nanmax(f) / f_min:.3f}",
                         why=f"F_asp,mean spans {f_min:.3g}–{np.nanmax(f):.3g} N over the map (thesis 150–300 N): "
                             "a ratio of numbers far below the thesis's")
    c = combined(q, f)
    r_c, i_c, _ = _argmin(rs, qs, c)
    c_edge = r_c in (rs[0], rs[-1])
    spread_ci = max(_margin(q, rs, r_c, by=c), _margin(f, rs, r_c, by=c))
    v["comb_r"] = Value(r_c * 1e3, f"{r_c * 1e3:.0f} mm", edge=c_edge,
                        why=f"the combined map (each map min–max normalised) has its optimum at r {r_c * 1e3:.0f} mm, "
                            f"between Q_lost's minimum at {r_q * 1e3:.0f} mm and F_asp's at {r_f * 1e3:.0f} mm")
    v["comb_i"] = Value(i_c, f"{i_c:.2f} (Q_lost and F_asp,mean differ from the runner-up I by ≤ "
                             f"{100 * spread_ci:.2g} % at r {r_c * 1e3:.0f} mm)", spread=spread_ci)
    rel = maps(rows, 0.6, "Q_lost_rel_pct")[2]
    v["window_q"] = Value(float(np.nanmean(q)), f"{np.nanmin(q):.3g}–{np.nanmax(q):.3g} cm³",
                          span=(float(np.nanmin(q)), float(np.nanmax(q))),
                          why=_why_lost(ctx, rows, rel, film_um, cycles))
    contact = maps(rows, 0.6, "F_asp_contact_N")[2]
    peak = maps(rows, 0.6, "F_asp_peak_N")[2]
    share = maps(rows, 0.6, "contact_steps_pct")[2]
    h_min = maps(rows, 0.6, "h_min_um")[2]
    band = ()
    if np.isfinite(contact).any():
        band = ((f"F_asp averaged over the contact steps only (> {CONTACT_N:g} N)", Value(
            float(np.nanmean(contact)), f"{np.nanmin(contact):.3g}–{np.nanmax(contact):.3g} N",
            span=(float(np.nanmin(contact)), float(np.nanmax(contact))))),)
    why_f = (f"the asperities touch in {np.nanmin(share):.2g}–{np.nanmax(share):.2g} % of the steps, with peaks of "
             f"{np.nanmin(peak):.3g}–{np.nanmax(peak):.3g} N; the smallest film is {np.nanmin(h_min):.2g} µm "
             f"= {np.nanmin(h_min) / sigma_um:.2g} σ (σ = {sigma_um:.2g} µm): the film carries the load "
             "hydrodynamically over the rest of the cycle") if np.isfinite(share).any() else ""
    v["window_f"] = Value(float(np.nanmean(f)), f"{np.nanmin(f):.3g}–{np.nanmax(f):.3g} N",
                          span=(float(np.nanmin(f)), float(np.nanmax(f))), band=band, why=why_f)
    v["window_c"] = Value(float(np.nanmean(c)), f"{np.nanmin(c):.2f}–{np.nanmax(c):.2f} (mean {np.nanmean(c):.2f})")
    q15_100, q15_300, q10_100 = (_value_at(rows, 0.1, 0.15), _value_at(rows, 0.3, 0.15), _value_at(rows, 0.1, 0.10))
    if q15_100 is not None and q15_300 is not None:
        v["i15_r"] = Value(q15_300 > q15_100, f"{q15_300:.3f} vs {q15_100:.3f} cm³",
                           spread=abs(q15_300 / q15_100 - 1.0))
    if q15_100 is not None and q10_100 is not None:
        v["i15_to_10"] = Value(q10_100 > q15_100, f"{q15_100:.3f} → {q10_100:.3f} cm³",
                               spread=abs(q10_100 / q15_100 - 1.0))
    _fate(ctx, rows, v)
    # trends
    noise = _noise(ctx)
    rel_i = np.diff(f, axis=0) / np.abs(f[:-1])      # along I (toward BDC as I grows), relative
    dfr = np.diff(f, axis=1)    # along r
    steps = rel_i[np.isfinite(rel_i)]
    resolved = steps[np.abs(steps) >= noise]
    share_i = float(np.mean(resolved > 0)) if resolved.size else math.nan
    share_r = float(np.mean(dfr[~np.isnan(dfr)] < 0)) if dfr.size else math.nan
    rising = [f"{qs[i]:.2f} → {qs[i + 1]:.2f}" for i in range(qs.size - 1)
              if np.any(np.abs(rel_i[i][np.isfinite(rel_i[i])]) >= noise)]
    v["trend_f"] = Value(bool(resolved.size) and share_i > 0.8 and share_r > 0.8,
                         f"along I, {resolved.size} of {steps.size} steps above the {100 * noise:.0f} % noise "
                         f"(I {', '.join(rising) or '–'}), F_asp rising with I in {share_i:.0%} of them, by "
                         f"{100 * np.min(np.abs(resolved)) if resolved.size else 0:.0f}–"
                         f"{100 * np.max(np.abs(resolved)) if resolved.size else 0:.0f} %; falls with r in "
                         f"{share_r:.0%} of steps",
                         spread=float(np.max(np.abs(steps))) if steps.size else math.nan)
    i25 = int(np.argmin(np.abs(qs - 0.25)))
    row25 = q[i25]
    j = int(np.nanargmin(row25))
    interior = 0 < j < rs.size - 1
    v["trend_qmin"] = Value(interior and abs(rs[j] - 0.075) <= 0.05,
                            f"minimum over r at I = {qs[i25]:.2f}: r = {rs[j] * 1e3:.0f} mm"
                            + ("" if interior else " (at the grid end)"),
                            why="" if interior else f"Q_lost at I = {qs[i25]:.2f} falls toward the grid's smallest "
                                                    f"radius ({rs[0] * 1e3:.0f} mm): no interior minimum")
    h_mid = maps(rows, 0.6, "h_mid_um")[2]
    drained = maps(rows, 0.6, "Q_drained_cm3")[2]
    thick = float(np.mean(np.diff(h_mid, axis=1)[~np.isnan(np.diff(h_mid, axis=1))] < 0))
    less_bdc = float(np.mean(np.diff(drained, axis=1)[~np.isnan(np.diff(drained, axis=1))] > 0))
    v["trend_small_r"] = Value(thick > 0.8 and less_bdc > 0.8,
                               f"mid-stroke film falls with r in {thick:.0%} of steps, BDC loss rises with r in "
                               f"{less_bdc:.0%}")
    both = (r_q, i_q) == (r_f, i_f)
    v["trend_no_both"] = Value(not both, f"Q_lost min at ({r_q * 1e3:.0f} mm, {i_q:.2f}), F_asp min at "
                                         f"({r_f * 1e3:.0f} mm, {i_f:.2f})")
    rep.summary = (f"Q_lost {np.nanmin(q):.3g}–{np.nanmax(q):.3g} cm³ (thesis 3–4.5), F_asp,mean "
                   f"{np.nanmin(f):.3g}–{np.nanmax(f):.3g} N (150–300) from a {film_um:.3g} µm initial film over "
                   f"{cycles:.0f} cycles; along I Q_lost varies ≤ "
                   f"{100 * np.nanmax([_rel_range(q[:, j]) for j in range(rs.size)]):.2g} %")
    sweep = _xh0_sweep(ctx, rows, v, rep)
    _checks(ctx, v)
    _film_table(ctx, rep)
    rep.tables.append(("Q_lost [cm³] at Xh0 0.6 (rows I, columns r [mm])", ["I"] + [f"{r * 1e3:.0f}" for r in rs],
                       [[f"{qq:.2f}"] + [f"{x:.3f}" for x in q[i]] for i, qq in enumerate(qs)]))
    rep.tables.append(("F_asp,mean [N] at Xh0 0.6", ["I"] + [f"{r * 1e3:.0f}" for r in rs],
                       [[f"{qq:.2f}"] + [f"{x:.1f}" for x in f[i]] for i, qq in enumerate(qs)]))
    rep.tables.append(_quill_effect(ctx, rs, qs, q, f, "the first sweep"))
    if np.isfinite(contact).any():
        rep.tables.append((f"F_asp over the contact steps only (> {CONTACT_N:g} N) [N] (their share of the steps [%]) "
                           "and its peak [N], "
                           "at Xh0 0.6", ["I"] + [f"{r * 1e3:.0f}" for r in rs],
                           [[f"{qq:.2f}"] + [f"{contact[i, k]:.0f} ({share[i, k]:.0f} %), {peak[i, k]:.0f}"
                                             for k in range(rs.size)] for i, qq in enumerate(qs)]))
    if ctx.draw:
        _figures(ctx, rep, rs, qs, q, f, c, (r_q, i_q), (r_f, i_f), (r_c, i_c), sweep)
    return rep


def _noise(ctx) -> float:
    """The study's noise threshold of the map's differences (the ``noise`` of its rows decided along I)."""
    return max((p.noise for p in ctx.spec.published if p.noise > 0.0), default=0.0)


def _quill_effect(ctx, rs, qs, q, f, what: str) -> tuple:
    """A table: Q_lost and F_asp,mean at each (I, r) relative to I = 0.25 at the same r [%]; '≈' where below noise."""
    noise = _noise(ctx)
    ref = int(np.argmin(np.abs(qs - 0.25)))

    def cell(z, i, j):
        d = z[i, j] / z[ref, j] - 1.0 if z[ref, j] else math.nan
        return "≈" if math.isfinite(d) and abs(d) < noise else f"{100 * d:+.0f}"

    return (f"The quill height's effect, {what}: Q_lost / F_asp,mean at each I against I = {qs[ref]:.2f} at the same "
            f"r [%] (≈: within the {100 * noise:.0f} % noise threshold)", ["I"] + [f"{r * 1e3:.0f}" for r in rs],
            [[f"{qq:.2f}"] + [f"{cell(q, i, j)} / {cell(f, i, j)}" for j in range(rs.size)]
             for i, qq in enumerate(qs)])


def _why_lost(ctx, rows, rel, film_um, cycles) -> str:
    """Why Q_lost is what it is, from the points: the share of the oil lost, the initial film's oil, the split."""
    row = next((r for r in rows if "lubricator" not in r and math.isclose(r.get(R_KEY, 0), 0.1)
                and math.isclose(r.get(I_KEY, 0), 0.25) and math.isclose(r.get(X_KEY, 0), 0.6)), None)
    text = (f"the rings lose {np.nanmin(rel):.0f}–{np.nanmax(rel):.0f} % of the oil in {cycles:.0f} cycles (thesis "
            f"9–14 %)")
    if row:
        initial = row["Q_oil_cm3"] - row["Q_injected_cm3"]
        text += (f"; at r 100 mm, I 0.25 the {film_um:.3g} µm initial film holds {initial:.1f} cm³ against "
                 f"{row['Q_injected_cm3']:.2f} cm³ injected, and of the {row['Q_lost_cm3']:.1f} cm³ lost "
                 f"{row['Q_consumed_cm3']:.1f} go at TDC and {row['Q_drained_cm3']:.1f} at BDC")
    return text


def _film_table(ctx, rep) -> None:
    """Q_lost and the asperity friction against the assumed initial liner film (its sensitivity rows)."""
    ids = [a.id for a in ctx.spec.assumptions if a.id.startswith("liner-film") and a.alternative]
    lines = []
    for point in ctx.sensitivity_points.get("liner-film", []):
        runs = [("", ctx.find_point(point))] + [(i, ctx.find_point(point, i)) for i in ids]
        where = f"r {point[R_KEY] * 1e3:.0f} mm, I {point[I_KEY]:.2f}"
        for variant, r in runs:
            if r is None:
                continue
            film = next((a.alternative["liner.h_initial"] for a in ctx.spec.assumptions if a.id == variant),
                        ctx.model().liner.h_initial) if variant else ctx.model().liner.h_initial
            lines.append([where, f"{film * 1e6:.3g}", f"{r['Q_lost_cm3']:.3g}", f"{r['Q_lost_rel_pct']:.3g}",
                          f"{r['F_asp_mean_N']:.3g}", f"{r.get('F_asp_contact_N', math.nan):.3g}",
                          f"{r.get('F_asp_peak_N', math.nan):.3g}", f"{r.get('contact_steps_pct', math.nan):.2g}"])
    if lines:
        lines.sort(key=lambda x: (x[0], -float(x[1])))
        rep.tables.insert(0, ("The first sensitivity: the assumed initial liner film (unstated)",
                              ["point", "initial film [µm]", "Q_lost [cm³]", "Q_lost [% of oil]", "F_asp,mean [N]",
                               "F_asp over contact steps [N]", "F_asp peak [N]", "steps in contact [%]"], lines))


#: "Lost at TDC/BDC" (thesis trend 4, Fig 5.6): at least this share of the injected oil's extra loss is
#: booked at that dead centre; "no TDC loss from it": at most 1 − this share at TDC. One rule for every row.
LOST_AT = 0.75


def _fate(ctx, rows, v) -> None:
    """Where the injected oil goes: losses at TDC/BDC against the same rings without the lubricator."""
    inj = {}
    for radius in (0.1, 0.3):
        off_c = _value_at(rows, radius, 0, metric="Q_consumed_cm3", off=True)
        off_d = _value_at(rows, radius, 0, metric="Q_drained_cm3", off=True)
        for pos in (0.1, 0.15, 0.25):
            c = _value_at(rows, radius, pos, metric="Q_consumed_cm3")
            d = _value_at(rows, radius, pos, metric="Q_drained_cm3")
            vi = _value_at(rows, radius, pos, metric="Q_injected_cm3")
            if None not in (off_c, off_d, c, d, vi):
                inj[(radius, pos)] = (c - off_c, d - off_d, vi)
    if inj:
        def tdc_share(k):
            dc, dd, _ = inj[k]
            return dc / (dc + dd) if dc + dd > 0 else math.nan

        def text(keys):
            return "; ".join(f"r {r * 1e3:.0f} mm: +{dc:.3f} at TDC, +{dd:.3f} at BDC of {vi:.2f} cm³ injected "
                             f"({100 * tdc_share((r, p)):.0f} % at TDC)"
                             for (r, p), (dc, dd, vi) in sorted(inj.items()) if (r, p) in keys)

        shares = {p: [tdc_share(k) for k in inj if k[1] == p] for p in (0.1, 0.15, 0.25)}
        why = ("the share of the injected oil's extra loss booked at TDC is " + ", ".join(
            f"{100 * min(s):.0f}–{100 * max(s):.0f} % at I = {p:.2f}" for p, s in shares.items() if s)
            + f" (\"lost at\" a dead centre: ≥ {100 * LOST_AT:.0f} % there): the split hardly depends on the quill "
              "height")
        k25 = [k for k in inj if k[1] == 0.25]
        if k25:
            v["f56_25_tdc"] = Value(all(tdc_share(k) <= 1.0 - LOST_AT for k in k25), text(k25), why=why)
            d100, d300 = _value_at(rows, 0.1, 0.25, metric="Q_drained_cm3"), _value_at(rows, 0.3, 0.25,
                                                                                         metric="Q_drained_cm3")
            if d100 is not None and d300 is not None:
                v["f56_25_bdc"] = Value(d300 > d100, f"BDC loss {d300:.3f} (r 300) vs {d100:.3f} cm³ (r 100)",
                                        spread=abs(d300 / d100 - 1.0) if d100 else math.nan)
        k10 = [k for k in inj if k[1] == 0.1]
        if k10:
            v["f56_10"] = Value(all(tdc_share(k) >= LOST_AT for k in k10), text(k10), why=why)
        k15 = [k for k in inj if k[1] == 0.15]
        if k15:
            v["f56_15"] = Value(all(tdc_share(k) <= 1.0 - LOST_AT for k in k15), text(k15), why=why)
    met = {pos: _met(ctx, rows, pos) for pos in (0.1, 0.25)}
    if met[0.1] is not None:
        x = met[0.1]
        v["f56_met"] = Value(x + 360.0, f"{x:.0f}° after BDC in the injection cycle, i.e. {x + 360:.0f}° on the "
                                        "thesis's 2nd-cycle axis (r 100 mm, I = 0.10)")
    if met[0.25] is not None:
        x = met[0.25]
        v["f56_met_25"] = Value(x + 360.0, f"{x + 360:.0f}° (r 100 mm, I = 0.25)",
                                why=f"at I = 0.25 the ring reaches the oil {x + 360 - 510:+.0f}° from the thesis's "
                                    "510°" + (f"; at I = 0.10 it does at {met[0.1] + 360:.0f}°"
                                              if met[0.1] is not None else ""))


def _met(ctx, rows, position: float) -> float | None:
    """Crank angle after BDC (in the upstroke) at which ring 1's accumulation first exceeds the same ring's
    without the lubricator by 5 % of one injection (r 100 mm, Xh0 0.6). [deg]"""
    off = next((r for r in rows if r.get("lubricator") == "off" and math.isclose(r.get(R_KEY, 0), 0.1)), None)
    on = next((r for r in rows if "lubricator" not in r and math.isclose(r.get(R_KEY, 0), 0.1)
               and math.isclose(r.get(I_KEY, 0), position) and math.isclose(r.get(X_KEY, 0), 0.6)), None)
    if not off or not on:
        return None
    a, b = ctx.traces(on), ctx.traces(off)
    if a is None or b is None:
        return None
    theta = bdc_axis(a["theta_deg"])
    dv = a["V_acc"][:, 0] - b["V_acc"][:, 0]
    up = (theta > 0) & (theta < 180)
    hit = np.flatnonzero(up & (dv > 0.05 * ctx.model().quill.volume_per_injection))
    return float(theta[hit[0]]) if hit.size else None


def _xh0_sweep(ctx, rows, v, rep):
    """Combined optimum per Xh0 (values, a table row each); returns the curves for Figs 5.7-5.8 or None."""
    xs = sorted({r[X_KEY] for r in rows if X_KEY in r and "lubricator" not in r})
    grid_r = np.round(np.arange(0.05, 0.4001, 0.05), 6)
    per = {}
    for x in xs:
        rs, qs, q = maps(rows, x, "Q_lost_cm3")
        f = maps(rows, x, "F_asp_mean_N")[2]
        rel = maps(rows, x, "Q_lost_rel_pct")[2]
        scrap = maps(rows, x, "Q_scrap_rel_pct")[2]
        keep = np.isin(np.round(rs, 6), grid_r)
        if keep.sum() < 2:
            continue
        per[x] = (rs[keep], qs, q[:, keep], f[:, keep], rel[:, keep], scrap[:, keep])
    if len(per) < 2:
        return None
    allq = np.concatenate([p[2].ravel() for p in per.values()])
    allf = np.concatenate([p[3].ravel() for p in per.values()])
    bounds = (np.nanmin(allq), np.nanmax(allq), np.nanmin(allf), np.nanmax(allf))
    table = []
    best = None
    opt_r, opt_i, rel_q, f_opt, scraps, spread_i, at_725 = [], [], [], [], [], [], None
    for x, (rs, qs, q, f, rel, scrap) in per.items():
        c = combined(q, f, bounds)
        r_c, i_c, c_min = _argmin(rs, qs, c)
        i, j = np.searchsorted(qs, i_c), np.searchsorted(rs, r_c)
        spread_i.append(max(_margin(q, rs, r_c, by=c), _margin(f, rs, r_c, by=c)))
        if math.isclose(x, 0.725):
            at_725 = c_min
        table.append([f"{x:.3f}", f"{r_c * 1e3:.0f}", f"{i_c:.2f}", f"{c_min:.3f}", f"{q[i, j]:.3f}",
                      f"{rel[i, j]:.1f}", f"{f[i, j]:.1f}", f"{scrap[i, j]:.1f}"])
        opt_r.append(r_c * 1e3)
        opt_i.append(i_c)
        rel_q.append(rel[i, j])
        f_opt.append(f[i, j])
        scraps.append(scrap[i, j])
        if best is None or c_min < best[1]:
            best = (x, c_min)
    rep.tables.append(("Combined optimum against Xh0 (Figs 5.7–5.8; r every 50 mm, normalised over all Xh0)",
                       ["Xh0", "r_opt [mm]", "I_opt", "combined", "Q_lost [cm³]", "Q_lost [% of oil]",
                        "F_asp,mean [N]", "Q_scrap [% of oil]"], table))
    v["best_xh0"] = Value(best[0], f"{best[0]:.3f}",
                          why=f"the combined measure is lowest at Xh0 {best[0]:.3f} ({best[1]:.3f})"
                              + (f", {at_725:.3f} at 0.725" if at_725 is not None else ""))

    def span(values, text, why=""):
        return Value(max(values), text, span=(min(values), max(values)), why=why)

    v["opt_r_range"] = span(opt_r, f"{min(opt_r):.0f}–{max(opt_r):.0f} mm")
    v["opt_i_range"] = replace(span(opt_i, f"{min(opt_i):.2f}–{max(opt_i):.2f} (the runner-up I within "
                                           f"{100 * max(spread_i):.2g} % in Q_lost and F_asp,mean at the optima)"),
                               spread=max(spread_i))
    v["rel_q_range"] = span(rel_q, f"{min(rel_q):.1f}–{max(rel_q):.1f} %")
    v["f_opt_range"] = span(f_opt, f"{min(f_opt):.0f}–{max(f_opt):.0f} N")
    v["scrap_range"] = span(scraps, f"{min(scraps):.1f}–{max(scraps):.1f} %")
    return list(per), opt_r, opt_i, rel_q, f_opt, scraps


def _checks(ctx, v) -> None:
    """The [D] checks of Table 5.1: feed rate, propeller law, quill passing angles."""
    from ringpack.kinematics import piston_position
    from scipy.optimize import brentq

    ex = ctx.spec.extra
    rpm = ctx.spec.run["rpm"]
    grams = ex["feed_g_per_kWh"] * ex["shaft_power_W"] / 1e3 / ex["cylinders"] / rpm * 60 / 3600 * 2
    volume = grams / (ex["oil_density"] / 1e3)
    v["feed_check"] = Value(volume, f"{volume:.3f} cm³ ({grams:.3f} g)")
    from enginemodel.operating_point import shaft_power_per_cylinder
    from enginemodel.parameters import load_engine_params
    from enginemodel.speed import speed_setpoint

    from .points import resolve

    s = resolve(ctx.spec, ctx.spec.points()[0])
    eng = load_engine_params(s["engine"])
    n = speed_setpoint(float(s["load"]), eng.omega_MCR) * 30.0 / math.pi
    power = shaft_power_per_cylinder((rpm * math.pi / 30.0 / eng.omega_MCR) ** 3, eng) * eng.n_cylinders
    v["propeller_check"] = Value(n, f"{n:.1f} RPM at load {s['load']}; {power / 1e6:.2f} MW at {rpm} RPM "
                                    "(the Engine FMU's propeller law)")
    model = ctx.model()
    g = model.geometry
    angles = []
    for pos in (0.05, 0.10, 0.15, 0.25, 0.40):
        y = pos * g.stroke
        th = brentq(lambda t: float(piston_position(t, g.crank_radius, g.rod_length)) - y, math.pi, 2 * math.pi)
        angles.append(math.degrees(th) - 180.0)
    v["quill_angles"] = Value(angles[0], "/".join(f"{a:.0f}" for a in angles) + "° (ring 1's top edge; "
                              "the quill height is I·S below the ring's TDC position)")


def _figures(ctx, rep, rs, qs, q, f, c, opt_q, opt_f, opt_c, sweep) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(15, 8))
    marks = {"Q_lost minimum": ((75, 0.25), opt_q), "F_asp minimum": ((400, 0.05), opt_f),
             "combined optimum": ((200, 0.05), opt_c)}
    panels = ((q, "Fig 5.3: Q_lost, 3 cycles", "Q_lost [cm³]", (3.0, 4.5), "Q_lost minimum"),
              (f, "Fig 5.4: F_asp,mean", "F_asp,mean [N]", (150.0, 300.0), "F_asp minimum"),
              (c, "Fig 5.5: combined (normalised)", "combined [-]", (0.3, 0.6), "combined optimum"))
    for row, own in ((0, False), (1, True)):
        for ax, (z, title, label, window, mark) in zip(axes[row], panels):
            vmin, vmax = (np.nanmin(z), np.nanmax(z)) if own else window
            mesh = ax.pcolormesh(rs * 1e3, qs, z, shading="nearest", cmap="viridis", vmin=vmin, vmax=vmax)
            fig.colorbar(mesh, ax=ax, label=label + (" (this project's range)" if own else " (thesis window)"),
                         extend="neither" if own else "both")
            (tr, ti), (sr, si) = marks[mark]
            ax.plot(tr, ti, "r*", ms=14, label="thesis")
            ax.plot(sr * 1e3, si, "wo", ms=8, mec="k", label="this project")
            ax.set(xlabel="r1 [mm]", ylabel="I [-] (quill height / stroke)", title=title)
            ax.legend(fontsize=7, loc="upper right")
    fig.suptitle("4T50ME-X, 50 % load, Xh0 0.6: top, colour bars fixed to the thesis's windows (values outside "
                 "saturate); bottom, this project's own ranges", fontsize=9)
    rep.add_figure(fig, ctx.out, "fig_5_3_5_5.png",
                   "Figs 5.3–5.5: Q_lost, F_asp,mean and their combination over r1 × I at Xh0 0.6; top row in "
                   "the thesis's colour-bar windows (values outside saturate), bottom row in this project's own "
                   "ranges; thesis optima ★, this project's ○", key=True)
    # Fig 5.6: V_acc of ring 1 over the injection cycle (BDC origin), four cases
    fig, ax = plt.subplots(figsize=(7, 4))
    curves = []
    for radius in (0.1, 0.3):
        for pos in (0.1, 0.25):
            row = next((r for r in ctx.ok_rows() if math.isclose(r.get(R_KEY, 0), radius)
                        and math.isclose(r.get(I_KEY, 0), pos) and math.isclose(r.get(X_KEY, 0), 0.6)
                        and "lubricator" not in r), None)
            tr = ctx.traces(row) if row else None
            if tr is not None:
                th = bdc_axis(tr["theta_deg"])
                sel = (th >= 0) & (th <= 360)
                curves.append((th[sel] + 360.0, tr["V_acc"][sel, 0], f"I = {pos:.2f}, r = {radius * 1e3:.0f} mm"))
    scale = max((float(np.max(c[1])) for c in curves), default=1.0) or 1.0
    for th, vac, label in curves:
        ax.plot(th, vac / scale, label=label)
    ax.set(xlim=(360, 720), ylim=(-0.2, 1.0), xlabel="θ [deg], BDC origin (the injection cycle shown as the "
                                                      "thesis's 2nd)", ylabel="V_acc ring 1 / largest [-]",
           title="Fig 5.6: oil in front of the top ring")
    for x, name in ((540, "TDC"), (720, "BDC")):
        ax.axvline(x, color="k", lw=0.5)
        ax.text(x, 0.95, name, fontsize=7, ha="right")
    ax.legend(fontsize=7)
    rep.add_figure(fig, ctx.out, "fig_5_6.png", "Fig 5.6: oil accumulated in front of ring 1 over the cycle with an "
                                                "injection, four cases (normalised by the largest value)")
    if sweep:
        xs, opt_r, opt_i, rel_q, f_opt, scraps = sweep
        fig, axes = plt.subplots(1, 5, figsize=(18, 3.6))
        for ax, y, label, window, title in (
                (axes[0], opt_r, "r_opt [mm]", (150, 300), "Fig 5.7a: optimal r"),
                (axes[1], opt_i, "I_opt [-]", (0.05, 0.1), "Fig 5.7a: optimal I"),
                (axes[2], rel_q, "Q_lost [% of liner + injected]", (9, 14), "Fig 5.7b"),
                (axes[3], f_opt, "F_asp,mean [N]", (50, 150), "Fig 5.7b"),
                (axes[4], scraps, "Q_scrap [% of liner + injected]", (0, 12), "Fig 5.8")):
            ax.axhspan(*window, color="0.88", label="thesis window")
            ax.plot(xs, y, "o-", label="this project")
            ax.axvline(0.725, color="g", lw=0.8, label="thesis best Xh0")
            ax.set(xlabel="Xh0", ylabel=label, title=title)
        axes[0].legend(fontsize=7)
        rep.add_figure(fig, ctx.out, "fig_5_7_5_8.png",
                       "Figs 5.7–5.8: the combined optimum against Xh0, its Q_lost, F_asp,mean and scraped oil; "
                       "the thesis's axis windows shaded, its best Xh0 0.725 in green")
