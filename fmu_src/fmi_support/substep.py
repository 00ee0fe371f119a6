"""Sub-stepping of one communication step.

An importer may call ``doStep`` with any communication step ``h``.  The slave
splits it into ``n`` equal sub-steps so that none exceeds the largest internal
crank-angle step nor the largest internal time step (the latter bounds steps
of a slow or stopped engine).  Inputs hold over the whole communication step;
the crank angle at the start of sub-step ``k`` (0-based) is

    theta_k = theta + k * omega * h / n,

and the time is ``t_k = t + k * h / n`` -- both from the integer ``k``,
never by adding floats.  With ``h`` a whole multiple of the largest step,
communication steps of 0.1, 1 or 5 degrees therefore give the same sub-steps.
"""
from __future__ import annotations

import math

__all__ = ["substep_count", "substep_angles"]

#: Relative slack so that h = n * max_step in floating point gives n, not n + 1.
RATIO_SLACK = 1e-9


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
