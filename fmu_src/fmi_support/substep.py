"""Sub-stepping of one communication step.

An importer may call ``doStep`` with any communication step ``h``.  The slave
splits it into ``n`` equal sub-steps so that none exceeds the largest internal
crank-angle step nor the largest internal time step (the latter bounds steps
of a slow or stopped engine).  Inputs hold over the whole communication step;
the crank angle at the start of sub-step ``k`` (0-based) is

    theta_k = theta + k * omega * h / n,

and the time is ``t_k = t + k * h / n`` -- both from the integer ``k``,
never by adding floats.

Anchored to the crank angle (:func:`grid_substeps`): when a communication step
starts and ends on the sub-step grid -- whole multiples ``j * d`` of the grid
step ``d`` (the largest step angle, halved until a sub-step also keeps within
the largest time step) -- its sub-steps are the grid cells, their start angles
``j * d`` and durations ``d / |omega|`` computed from the integer ``j`` alone.
Communication steps of 0.5, 1, 5 or 10 degrees at a 0.5-degree largest step
then hand the solver bit-identical sub-steps (the dead-centre refinement and
the graded steps after a dead centre, which are cut within a sub-step, follow),
so the outputs at common points agree exactly, not only to rounding: a
rounding-level difference in a sub-step end that lands on the edge of the
dead-centre window switches its refinement on or off, which moved ring 1's
h_min by 0.6 %.  Other steps (starting off the grid, the time bound, a
stopped engine) get the ``n`` equal sub-steps above.
"""
from __future__ import annotations

import math

__all__ = ["substep_count", "substep_angles", "grid_substeps", "GRID_TOL"]

#: Relative slack so that h = n * max_step in floating point gives n, not n + 1.
RATIO_SLACK = 1e-9
#: How far from a grid point, in grid steps, a host's crank angle still counts as on it
#: (the host's own rounding: k * omega * h after 10^4 revolutions is ~1e-9 grid steps off). [-]
GRID_TOL = 1e-6


def substep_count(crank_speed: float, step_size: float, max_step_angle: float,
                  max_step_time: float) -> int:
    """Number of equal sub-steps for one communication step.

    Parameters
    ----------
    crank_speed : float
        Crank speed held over the step (negative astern, 0 stopped). [rad/s]
    step_size : float
        Communication step h > 0. [s]
    max_step_angle : float
        Largest crank-angle increment of one sub-step, > 0. [rad]
    max_step_time : float
        Largest duration of one sub-step, > 0. [s]

    Returns
    -------
    int
        ``n >= 1``.

    Notes
    -----
    :math:`n = \\max(1, \\lceil |\\omega| h / \\Delta\\theta_{max} - \\epsilon\\rceil,
    \\lceil h / \\Delta t_{max} - \\epsilon\\rceil)` with :math:`\\epsilon = 10^{-9}`.
    """
    n_angle = math.ceil(abs(crank_speed) * step_size / max_step_angle - RATIO_SLACK)
    n_time = math.ceil(step_size / max_step_time - RATIO_SLACK)
    return max(1, n_angle, n_time)


def substep_angles(crank_angle: float, crank_speed: float, step_size: float, n: int):
    """Start angle of each sub-step and the sub-step duration.

    Parameters
    ----------
    crank_angle : float
        Crank angle at the start of the communication step. [rad]
    crank_speed : float
        Crank speed held over the step. [rad/s]
    step_size : float
        Communication step. [s]
    n : int
        Number of sub-steps (:func:`substep_count`). [-]

    Returns
    -------
    angles : list of float
        ``theta + k * omega * h / n`` for k = 0 .. n-1. [rad]
    dt : float
        ``h / n``. [s]
    """
    dtheta = crank_speed * step_size / n
    return [crank_angle + k * dtheta for k in range(n)], step_size / n


def grid_substeps(crank_angle: float, crank_speed: float, step_size: float, max_step_angle: float,
                  max_step_time: float):
    """Sub-steps on the crank-angle grid for a communication step that starts and ends on it, or None.

    Parameters
    ----------
    crank_angle : float
        Crank angle at the start of the communication step. [rad]
    crank_speed : float
        Crank speed held over the step; 0 gives None. [rad/s]
    step_size : float
        Communication step h > 0. [s]
    max_step_angle : float
        Largest crank-angle increment of one sub-step, > 0. [rad]
    max_step_time : float
        Largest duration of one sub-step, > 0. [s]

    Returns
    -------
    None, or (starts, durations)
        ``starts[k] = (j0 + s k) d`` and ``durations[k] = d / |omega|`` for the
        ``|j1 - j0|`` grid cells of the step (``s`` the sense of rotation), where
        ``d = max_step_angle / 2^p`` with the least ``p >= 0`` for which
        ``d / |omega| <= max_step_time``, and ``j0 d``, ``j1 d`` are the start and
        the end ``crank_angle + omega h`` to within :data:`GRID_TOL` grid steps. [rad], [s]

    Notes
    -----
    The durations add up to ``|j1 - j0| d / |omega|``, which differs from ``h``
    by the host's rounding only (at most :data:`GRID_TOL` grid steps).
    """
    speed = abs(crank_speed)
    if speed == 0.0 or not (math.isfinite(crank_angle) and math.isfinite(crank_speed)):
        return None
    d = max_step_angle
    while d / speed > max_step_time * (1.0 + RATIO_SLACK):
        d *= 0.5
    a, b = crank_angle / d, (crank_angle + crank_speed * step_size) / d
    j0, j1 = round(a), round(b)
    if j0 == j1 or abs(a - j0) > GRID_TOL or abs(b - j1) > GRID_TOL:
        return None
    sense = 1 if j1 > j0 else -1
    n = abs(j1 - j0)
    return [(j0 + sense * k) * d for k in range(n)], [d / speed] * n
