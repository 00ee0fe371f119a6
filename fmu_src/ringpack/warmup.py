"""Compile every numba kernel once into the on-disk cache (run by ``make`` after install).

The cache is content-addressed (:mod:`ringpack._jit`), so this one run serves
every later process and FMU instance of the same source.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .film import solve_film
from .model_io import load_model
from .profile import BarrelProfile, TabulatedProfile
from .simulation import simulate

MODELS = Path(__file__).resolve().parents[2] / "models"


def main() -> int:
    t0 = time.perf_counter()
    barrel = BarrelProfile(3e-3, 0.1, 0.5)
    table = TabulatedProfile(np.array([0.0, 1e-3, 3e-3]), np.array([5e-6, 0.0, 8e-6]))
    for profile in (barrel, table):
        for cav in ("reynolds", "half-sommerfeld", "open-end"):
            for method in ("flux", "fdm"):
                solve_film(profile, 2e-6, 3.0, 0.03, cavitation=cav, method=method, sigma=0.5e-6,
                           flow_factors=True)
    path = MODELS / "4t50mex_2ring.toml"
    if path.exists():
        simulate(load_model(path), 0.05, 96.7, step_deg=1.0)
    print(f"ringpack: numba kernels compiled and cached in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
