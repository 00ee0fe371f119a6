"""Reference path: the tridiagonal FDM of [1.2.1] with its own rupture search.

Used to check the flux form (physics.md §3: "either form is allowed, both must
agree, and the FDM form is the reference"). Every trial wetted interval is
solved by :func:`ringpack.reynolds.fdm_pressure` (Thomas algorithm) and the
Reynolds/open-end rupture point is found by ``scipy.optimize.brentq`` on
"Couette flux at b minus the FDM outlet flux", independently of the flux-form
search in :mod:`ringpack.cavitation`. Slow; not used in time stepping.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from .cavitation import REGIME_RUPTURE, rupture_pressure
from .facegrid import wetted_nodes
from .reynolds import L0, P_LEAD, P_TRAIL, couette_flux, fdm_pressure, film_shape, grid_cells


def _fdm_on(a, b, p_b, h0, par, tx, tf):
    nodes = wetted_nodes(a, b, par)
    cells = grid_cells(nodes, h0, par, tx, tf)
    p, q_a = fdm_pressure(cells, par[P_LEAD], p_b)
    q_b = q_a - float(np.sum(cells[4] * cells[0]))
    return nodes, p, q_a, q_b


def fdm_film(h0, par, tx, tf, regime, b_flux):
    """FilmResult of the FDM reference; rupture searched by brentq when the flux path ruptured.

    The bracket is the flux path's rupture point ± 5 face cells, widened to
    [a, l0] if it does not bracket; the FDM's own residual decides the root.
    """
    from .film import _film_result
    l0 = par[L0]
    if regime == REGIME_RUPTURE:
        p_r = rupture_pressure(par)

        def g(b):
            _, _, _, q_b = _fdm_on(0.0, b, p_r, h0, par, tx, tf)
            return couette_flux(h0 + film_shape(b, par, tx, tf), par) - q_b

        ds = l0 / (par[20] - 1)
        lo, hi = max(b_flux - 5 * ds, 1e-9 * l0), min(b_flux + 5 * ds, l0)
        if g(lo) * g(hi) > 0.0:
            lo, hi = 1e-9 * l0, l0
        b = brentq(g, lo, hi, xtol=1e-15 * l0, rtol=4 * np.finfo(float).eps, maxiter=200)
        nodes, p, q_a, _ = _fdm_on(0.0, b, p_r, h0, par, tx, tf)
    else:
        b = l0
        nodes, p, q_a, _ = _fdm_on(0.0, l0, par[P_TRAIL], h0, par, tx, tf)
    return _film_result(nodes, h0, par, tx, tf, q_a, regime, b, p=p)
