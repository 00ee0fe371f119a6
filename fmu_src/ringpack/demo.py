"""Solver-only demo: a few cycles of the 4-ring 4T50ME-X pack (``python -m ringpack.demo``).

Runs :func:`ringpack.simulate` with the synthetic firing cycle of
:mod:`ringpack.bench` and the model's lubricator injections, prints a summary
table and writes a PNG (films and friction per ring against crank angle).
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from .bench import DEFAULT_MODEL, firing_pressure
from .model_io import load_model
from .simulation import simulate


def summary_lines(model, result, cycles: float) -> list[str]:
    """Per-ring and pack summary of a run, as text lines."""
    r, p = result.ring, result.pack
    lines = [f"{'ring':<6}{'h_min min [um]':>15}{'h_min mean [um]':>16}{'starved [%]':>12}"
             f"{'mean P_fric [W]':>16}{'max W_asp [N/m]':>16}"]
    for k in range(model.n_rings):
        lines.append(f"{k + 1:<6}{r['h_min'][:, k].min() * 1e6:>15.3f}{r['h_min'][:, k].mean() * 1e6:>16.3f}"
                     f"{100 * r['starved'][:, k].mean():>12.1f}{r['P_fric'][:, k].mean():>16.1f}"
                     f"{r['W_asp'][:, k].max():>16.1f}")
    cyc = max(cycles, 1e-12)
    lines += [
        f"friction energy      {p['E_fric'][-1] / cyc:12.1f} J/cycle   mean power {p['P_fric'].mean():9.1f} W",
        f"oil injected         {p['V_injected'][-1] * 1e6:12.4f} cm3      on liner  {p['V_liner'][-1] * 1e6:9.4f} cm3",
        f"oil consumed (TDC)   {p['V_consumed'][-1] * 1e6:12.4f} cm3      drained   {p['V_drained'][-1] * 1e6:9.4f} cm3",
        f"oil budget error     {np.max(np.abs(p['budget_error'])):12.2e} (max relative, every step)",
    ]
    return lines


def plot(model, result, path: Path) -> Path:
    """Films and friction per ring against crank angle into ``path`` (PNG)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    deg = np.degrees(result.crank_angle)
    fig, axes = plt.subplots(3, 1, figsize=(10, 9), sharex=True)
    for k in range(model.n_rings):
        axes[0].plot(deg, result.ring["h_min"][:, k] * 1e6, label=f"ring {k + 1}")
        axes[1].plot(deg, result.ring["F_fric"][:, k], label=f"ring {k + 1}")
    axes[0].set_ylabel("minimum film h0 [µm]")
    axes[0].set_yscale("log")
    axes[1].set_ylabel("friction toward TDC [N]")
    axes[2].plot(deg, result.pack["V_liner"] * 1e6, label="on liner")
    axes[2].plot(deg, result.pack["V_consumed"] * 1e6, label="consumed")
    axes[2].plot(deg, result.pack["V_drained"] * 1e6, label="drained")
    axes[2].set_ylabel("oil [cm³]")
    axes[2].set_xlabel("crank angle [deg], 0 = TDC")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    fig.suptitle(f"{model.name}: {model.n_rings} rings, synthetic firing cycle")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ringpack.demo", description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=str(DEFAULT_MODEL))
    ap.add_argument("--cycles", type=float, default=3.0)
    ap.add_argument("--rpm", type=float, default=96.7)
    ap.add_argument("--out", default="build/demo/ringpack_demo.png")
    args = ap.parse_args(argv)
    model = load_model(args.model)
    t0 = time.perf_counter()
    result = simulate(model, args.cycles, args.rpm, pressure=firing_pressure)
    wall = time.perf_counter() - t0
    print(f"{model.name}: {args.cycles:g} cycles at {args.rpm:g} RPM in {wall:.1f} s "
          f"(real time {args.cycles * 60 / args.rpm:.1f} s)")
    for line in summary_lines(model, result, args.cycles):
        print(line)
    print(f"plot: {plot(model, result, Path(args.out))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
