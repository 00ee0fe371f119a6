"""The numba side of the C comparison: the loop of ``film_evaluate_many``, and the pack over a cycle."""
from __future__ import annotations

import numpy as np
from numba import njit

from ringpack.film import NRES, evaluate


@njit(cache=True)
def evaluate_many(pars, ring, h0, mode, a_max, tx, tf, faces, cum, res_out):
    """Every sample evaluated once with :func:`ringpack.film.evaluate`; results in ``res_out`` rows.

    (Cached: run through ``bench_eval.py``, which keys numba's cache folder on the solver's sources.)
    """
    res = np.empty(NRES)
    for i in range(h0.shape[0]):
        evaluate(h0[i], mode[i], 0.0, a_max[i], pars[i], tx, tf, faces[ring[i]], cum, res)
        res_out[i] = res


def run(samples) -> np.ndarray:
    """Results of every sample (one row each), as :meth:`cref.CReference.evaluate_many` returns them."""
    out = np.empty((samples.n, NRES))
    cum = np.empty((3, samples.nx))
    evaluate_many(samples.pars, samples.ring, samples.h0, samples.mode, samples.a_max, samples.tx, samples.tf,
                  samples.faces, cum, out)
    return out


def pack_cycle(nx: int, steps: int, step_deg: float = 0.5, rpm: float = 96.7):
    """A callable running the 4-ring pack over ``steps`` steps of the firing cycle (as ``make bench``).

    It returns (ring-steps, film evaluations) of the run. One internal step per step: the
    refinement near and after the dead centres (``numerics.dead_centre_window``,
    ``numerics.reversal_window``, where the solver has them) is off, so that the evaluations of every internal step are counted (the ``iterations`` output
    holds those of a step's last part).
    """
    import dataclasses

    from ringpack.bench import DEFAULT_MODEL, firing_pressure
    from ringpack.model_io import load_model
    from ringpack.model_overrides import apply_overrides
    from ringpack import simulate

    model = apply_overrides(load_model(DEFAULT_MODEL), {"nx": nx})
    off = {k: 0.0 for k in ("dead_centre_window", "reversal_window") if hasattr(model.numerics, k)}
    if off:
        model = dataclasses.replace(model, numerics=dataclasses.replace(model.numerics, **off))
    cycles = steps * step_deg / 360.0

    def run_pack():
        r = simulate(model, cycles, rpm, pressure=firing_pressure, step_deg=step_deg)
        return r.ring["iterations"].size, float(r.ring["iterations"].sum())

    run_pack()
    return run_pack
