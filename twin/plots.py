"""PNG plots of a recorded run (``twin replay --plot DIR``).

- ``films.png``: minimum film thickness of each ring vs crank angle, one
  panel per ring, one line per whole engine cycle (colour = cycle).
- ``friction.png``: friction force vs crank angle: each ring and the pack
  total in the last whole cycle, and the pack total of every whole cycle.
- ``liner_film.png``: the oil film on the liner (colour, um) over liner
  height (TDC at the top) and time, with the load profile above it.
- ``consumption.png``: oil consumed (top ring to the combustion chamber) and
  drained (bottom ring to the scavenge space) per stroke [mm3], and
  consumption and feed rate per cycle [g/kWh].
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .mcapio import RunFile
from .replay import cycle_rows, ringpack_crank_angle

__all__ = ["make_plots"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _ring_topics(run: RunFile) -> list[tuple[int, str]]:
    rings = []
    for topic in run.topics():
        if topic.startswith("/ringpack/ring") and topic[len("/ringpack/ring"):].isdigit():
            rings.append((int(topic[len("/ringpack/ring"):]), topic))
    return sorted(rings)


def _by_cycle(theta: np.ndarray) -> dict[int, np.ndarray]:
    """Indices of samples per whole revolution k (angle in [2 pi k, 2 pi (k+1)])."""
    finite = np.isfinite(theta)
    k = np.where(finite, np.floor(np.where(finite, theta, 0.0) / (2 * math.pi)), -10**9).astype(int)
    out = {}
    for c in np.unique(k[finite]):
        idx = np.nonzero(k == c)[0]
        span = theta[idx].max() - theta[idx].min()
        if span > 2 * math.pi * 0.97:
            out[int(c)] = idx
    return out


def _save(fig, plt, path: Path) -> Path:
    """Lay out, write (PNG, 110 dpi) and close a figure; returns its path."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _films(run: RunFile, plt, out: Path) -> Path | None:
    rings = _ring_topics(run)
    if not rings or "/engine" not in run.topics():
        return None
    n = len(rings)
    cols = 2 if n > 1 else 1
    fig, axes = plt.subplots(math.ceil(n / cols), cols, figsize=(11, 3.2 * math.ceil(n / cols)), squeeze=False,
                             sharex=True)
    cmap = plt.get_cmap("viridis")
    for ax, (k, topic) in zip(axes.flat, rings):
        # the expected gap (> 0) where recorded: the nominal separation h_min may be <= 0 in heavy contact
        field = "h_gap" if "h_gap" in run.fields(topic) else "h_min"
        times, h = run.series(topic, field)
        theta = ringpack_crank_angle(run, times)
        theta[(times == 0) | ~(h > 0)] = np.nan   # the initial state and empty values are not a film
        groups = _by_cycle(theta)
        for i, (c, idx) in enumerate(sorted(groups.items())):
            ax.plot(np.degrees(theta[idx] - 2 * math.pi * c), h[idx] * 1e6, color=cmap(i / max(1, len(groups) - 1)),
                    lw=1.2, label=f"cycle {c}")
        ax.set_title(f"ring {k}")
        ax.set_ylabel(f"{field} [um]")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("crank angle [deg], 0 = TDC")
        ax.set_xticks(range(0, 361, 60))
    axes.flat[0].legend(fontsize=7, ncol=2)
    fig.suptitle("Minimum oil film thickness per ring")
    return _save(fig, plt, out / "films.png")


def _friction(run: RunFile, plt, out: Path) -> Path | None:
    rings = _ring_topics(run)
    if "/ringpack/pack" not in run.topics() or "/engine" not in run.topics():
        return None
    times, total = run.series("/ringpack/pack", "F_fric")
    theta = ringpack_crank_angle(run, times)
    groups = _by_cycle(theta)
    if not groups:
        return None
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    last = max(groups)
    for k, topic in rings:
        t_r, f = run.series(topic, "F_fric")
        th = ringpack_crank_angle(run, t_r)
        idx = _by_cycle(th).get(last)
        if idx is not None:
            ax1.plot(np.degrees(th[idx] - 2 * math.pi * last), f[idx], lw=1, label=f"ring {k}")
    idx = groups[last]
    ax1.plot(np.degrees(theta[idx] - 2 * math.pi * last), total[idx], "k", lw=2, label="pack")
    ax1.set_title(f"Friction force on the rings, cycle {last} (positive toward TDC)")
    ax1.set_ylabel("F_fric [N]")
    ax1.legend(fontsize=8)
    cmap = plt.get_cmap("viridis")
    for i, (c, idx) in enumerate(sorted(groups.items())):
        ax2.plot(np.degrees(theta[idx] - 2 * math.pi * c), total[idx], color=cmap(i / max(1, len(groups) - 1)),
                 label=f"cycle {c}")
    ax2.set_title("Pack friction force, every whole cycle")
    ax2.set_ylabel("F_fric [N]")
    ax2.set_xlabel("crank angle [deg], 0 = TDC")
    ax2.set_xticks(range(0, 361, 60))
    ax2.legend(fontsize=7, ncol=3)
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    return _save(fig, plt, out / "friction.png")


def _liner(run: RunFile, plt, out: Path) -> Path | None:
    if "/liner/film" not in run.topics():
        return None
    times, msgs = run.topic("/liner/film")
    if len(msgs) < 2:
        return None
    y = np.array(msgs[0]["y"], dtype=float)
    h = np.array([m["h"] for m in msgs], dtype=float) * 1e6
    t = times * 1e-9
    fig, (ax0, ax1) = plt.subplots(2, 1, figsize=(10, 7), sharex=True, gridspec_kw={"height_ratios": [1, 4]})
    if "/engine" in run.topics():
        t_e, msgs_e = run.topic("/engine")
        if msgs_e and "load" in msgs_e[0]:
            ax0.plot(t_e * 1e-9, [100 * m["load"] for m in msgs_e], "k")
            ax0.set_ylabel("load [%]")
            ax0.grid(True, alpha=0.3)
    mesh = ax1.pcolormesh(t, y, h.T, shading="nearest", cmap="magma")
    ax1.invert_yaxis()
    ax1.set_ylabel("liner position below TDC [m]")
    ax1.set_xlabel("time [s]")
    fig.colorbar(mesh, ax=ax1, label="oil film on the liner [um]", orientation="horizontal", pad=0.12,
                 fraction=0.05)
    ax0.set_title("Liner oil film evolution")
    return _save(fig, plt, out / "liner_film.png")


def _consumption(run: RunFile, plt, out: Path) -> Path | None:
    if "/ringpack/pack" not in run.topics() or "/engine" not in run.topics():
        return None
    times, cons = run.series("/ringpack/pack", "V_consumed")
    _, drained = run.series("/ringpack/pack", "V_drained")
    theta = ringpack_crank_angle(run, times)
    ok = np.isfinite(theta)
    stroke = np.floor(theta[ok] / math.pi).astype(int)
    if stroke.size < 2:
        return None
    strokes = np.arange(stroke.min(), stroke.max() + 1)
    d_cons = np.diff(np.concatenate([[cons[ok][0]], cons[ok]])) * 1e9
    d_drain = np.diff(np.concatenate([[drained[ok][0]], drained[ok]])) * 1e9
    per_c = np.array([d_cons[stroke == s].sum() for s in strokes])
    per_d = np.array([d_drain[stroke == s].sum() for s in strokes])
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 7))
    x = np.arange(len(strokes))
    ax1.bar(x - 0.2, per_c, 0.4, label="consumed (to the combustion chamber)")
    ax1.bar(x + 0.2, per_d, 0.4, label="drained (to the scavenge space)")
    ax1.set_xticks(x, [f"{s // 2}{'d' if s % 2 == 0 else 'u'}" for s in strokes], fontsize=7)
    ax1.set_xlabel("stroke (cycle number, d = downstroke, u = upstroke)")
    ax1.set_ylabel("oil per stroke [mm3]")
    ax1.set_title("Cylinder oil leaving the ring pack per stroke")
    ax1.legend(fontsize=8)
    rows = cycle_rows(run)
    if rows:
        c = [r["cycle"] for r in rows]
        ax2.plot(c, [r["consumption"] for r in rows], "o-", label="consumption")
        ax2.plot(c, [r["feed_rate"] for r in rows], "s--", label="feed (injected)")
        for r in rows:
            if not r["complete"]:
                ax2.annotate("partial", (r["cycle"], r["consumption"]), fontsize=7)
        ax2.set_xlabel("cycle")
        ax2.xaxis.set_major_locator(plt.MaxNLocator(integer=True))
        ax2.set_ylabel("[g/kWh]")
        ax2.set_title("Cylinder oil per shaft energy, per cycle")
        ax2.legend(fontsize=8)
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    return _save(fig, plt, out / "consumption.png")


def make_plots(run: RunFile, directory: str | Path) -> list[Path]:
    """Write the PNGs this module describes into ``directory``; returns the files written.

    A plot whose channels are not in the file is skipped.
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    plt = _pyplot()
    written = []
    for fn in (_films, _friction, _liner, _consumption):
        path = fn(run, plt, out)
        if path is not None:
            written.append(path)
    return written
