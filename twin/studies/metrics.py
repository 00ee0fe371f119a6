"""Scalar metrics of one study point, computed from the solver's outputs (no physics here).

A cycle point's metrics read a :class:`CycleRun` (the ``ringpack.simulate``
result and its analysis window); a film point's read a :class:`FilmRun` (the
``ringpack.solve_film`` result). Names carry their unit (``Q_lost_cm3``,
``F_asp_mean_N``); ``CYCLE_METRICS``/``FILM_METRICS`` are the registries a
study file's ``metrics`` list picks from, together with the study module's own.
Volumes are pack totals (the solver's outputs are already × πD); forces and
powers sum the rings.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["CycleRun", "FilmRun", "CYCLE_METRICS", "FILM_METRICS", "window_slice", "window_lost", "lost_between",
           "stroke_losses", "dead_centre_steps"]


@dataclass(frozen=True)
class CycleRun:
    """A finished cycle point: result, model, settings and the analysis window.

    Attributes
    ----------
    result : ringpack.SimulationResult
    model : ringpack.PackModel
        The model the point ran (overrides applied).
    settings : dict
        Resolved run keys and overrides of the point.
    window : slice
        Steps analysed (``window = "all"``: every step; ``"last-cycle"``/``"last-stroke"``:
        the last 360°/180°).
    speed : ndarray
        Piston speed |v| in the middle of every step, where the ring outputs
        hold (from ``ringpack.kinematics``). [m/s]
    """

    result: object
    model: object
    settings: dict
    window: slice
    speed: np.ndarray

    def ring(self, name: str) -> np.ndarray:
        """Ring output ``name`` over the window, shape (steps, rings)."""
        return self.result.ring[name][self.window]

    def pack(self, name: str) -> np.ndarray:
        """Pack output ``name`` over the window."""
        return self.result.pack[name][self.window]

    def change(self, name: str) -> float:
        """Increase of a cumulative pack output over the window (from before its first step)."""
        series = self.result.pack[name]
        start = self.window.start or 0
        before = series[start - 1] if start > 0 else 0.0
        return float(series[self.window][-1] - before)

    @property
    def theta_deg(self) -> np.ndarray:
        """Crank angle at the end of each step of the window, from TDC, continuous. [deg]"""
        return np.degrees(self.result.crank_angle[self.window])


@dataclass(frozen=True)
class FilmRun:
    """A finished film point: the ``ringpack.FilmResult`` and the point's settings."""

    film: object
    settings: dict


def window_slice(n_steps: int, step_deg: float, window: str) -> slice:
    """Steps of the analysis window: all, or the last whole 360° or 180° of the run."""
    if window in ("last-cycle", "last-stroke"):
        per = int(round((360.0 if window == "last-cycle" else 180.0) / step_deg))
        return slice(max(n_steps - per, 0), n_steps)
    return slice(0, n_steps)


def dead_centre_steps(theta_rad: np.ndarray) -> np.ndarray:
    """Indices of the steps that end exactly at a dead centre (θ a multiple of 180°)."""
    x = np.degrees(theta_rad) / 180.0
    return np.flatnonzero(np.abs(x - np.round(x)) < 1e-6)


def _pending(run: CycleRun, i: int) -> tuple[float, float]:
    """Oil the reversal at the end of step ``i`` will book: (consumed, drained). [m³]

    The pack books what sits in front of the rings at the first step after a
    dead centre: at TDC the top ring's (every ring's in thesis mode) goes to
    consumed, at BDC the last ring's (every ring's in thesis mode) to drained.
    Zero unless step ``i`` ends at a dead centre.
    """
    theta = math.degrees(run.result.crank_angle[i])
    k = round(theta / 180.0)
    if i < 0 or abs(theta / 180.0 - k) > 1e-6 or k == 0:
        return 0.0, 0.0
    v_acc = run.result.ring["V_acc"][i]
    thesis = run.model.numerics.thesis_mode
    if k % 2 == 0:          # TDC: end of an upstroke
        return float(v_acc.sum() if thesis else v_acc[0]), 0.0
    return 0.0, float(v_acc.sum() if thesis else v_acc[-1])


def lost_between(run: CycleRun, i0: int, i1: int) -> tuple[float, float]:
    """Oil consumed and drained from the end of step ``i0`` to the end of step ``i1``. [m³]

    Counts the bookings of the reversals inside the interval, including one at
    its end (``i1`` at a dead centre) and excluding one at its start; ``i0 = -1``
    is the initial state.
    """
    pack = run.result.pack
    c0, d0 = (pack["V_consumed"][i0], pack["V_drained"][i0]) if i0 >= 0 else (0.0, 0.0)
    pc0, pd0 = _pending(run, i0) if i0 >= 0 else (0.0, 0.0)
    pc1, pd1 = _pending(run, i1)
    return (float(pack["V_consumed"][i1] + pc1 - c0 - pc0), float(pack["V_drained"][i1] + pd1 - d0 - pd0))


def window_lost(run: CycleRun) -> tuple[float, float]:
    """Oil consumed and drained over the analysis window (see :func:`lost_between`). [m³]"""
    start = run.window.start or 0
    return lost_between(run, start - 1, run.window.stop - 1)


def stroke_losses(run: CycleRun) -> np.ndarray:
    """Oil lost (consumed + drained) in each whole stroke of the window, in order. [m³]

    A stroke runs from one dead centre to the next; the oil in front of the
    ring(s) at its end is its loss (thesis Ch.4: "lost at the reversal").
    """
    start = run.window.start or 0
    ends = [i for i in dead_centre_steps(run.result.crank_angle) if start - 1 <= i <= run.window.stop - 1]
    if start == 0:
        ends = [-1] + ends
    return np.array([sum(lost_between(run, a, b)) for a, b in zip(ends[:-1], ends[1:])])


#: A step with asperity contact: the rings' asperity friction summed above this (the Greenwood–Tripp load
#: never quite vanishes; 1 N of friction is ≈ 6 N of asperity load at μs 0.16). [N]
CONTACT_N = 1.0


def _contact(run: CycleRun) -> tuple[float, float]:
    """(mean asperity friction over the steps with contact [N], share of the steps with contact [%])."""
    f = np.abs(run.ring("F_fric_asp")).sum(axis=1)
    on = f > CONTACT_N
    return (float(f[on].mean()) if on.any() else 0.0), float(100.0 * on.mean())


def _asp_share(run: CycleRun) -> float:
    power = run.pack("P_fric").sum()
    if power <= 0.0:
        return math.nan
    asp = (np.abs(run.ring("F_fric_asp")).sum(axis=1) * run.speed[run.window]).sum()
    return float(100.0 * asp / power)


CYCLE_METRICS = {
    "Q_lost_cm3": lambda r: 1e6 * sum(window_lost(r)),
    "Q_consumed_cm3": lambda r: 1e6 * window_lost(r)[0],
    "Q_drained_cm3": lambda r: 1e6 * window_lost(r)[1],
    "Q_injected_cm3": lambda r: 1e6 * r.change("V_injected"),
    "F_asp_mean_N": lambda r: float(np.abs(r.ring("F_fric_asp")).sum(axis=1).mean()),
    "F_asp_contact_N": lambda r: _contact(r)[0],
    "F_asp_peak_N": lambda r: float(np.abs(r.ring("F_fric_asp")).sum(axis=1).max()),
    "contact_steps_pct": lambda r: _contact(r)[1],
    "F_fric_mean_N": lambda r: float(np.abs(r.pack("F_fric")).mean()),
    "P_fric_mean_W": lambda r: float(r.pack("P_fric").mean()),
    "asp_share_pct": _asp_share,
    "h_min_um": lambda r: float(1e6 * r.ring("h_min").min()),
    "h_min_max_um": lambda r: float(1e6 * r.ring("h_min").max()),
    "starved_pct": lambda r: float(100.0 * r.ring("starved")[:, 0].mean()),
    "iterations_max": lambda r: float(r.ring("iterations").max()),
    "budget_error_max": lambda r: float(np.abs(r.pack("budget_error")).max()),
}

FILM_METRICS = {
    "load_kN_m": lambda r: r.film.load / 1e3,
    "p_max_MPa": lambda r: r.film.p_max / 1e6,
    "x_cav_rel": lambda r: r.film.x_cav / r.settings["width"] if "width" in r.settings else math.nan,
    "flow_mm2_s": lambda r: r.film.flow * 1e6,
}
