"""Piston kinematics of a crosshead engine without pin offset (physics.md §1).

Sign conventions: crank angle ``theta`` is 0 at TDC and pi at BDC; the piston
position ``y`` is measured downward from TDC; the velocity ``v = dy/dt`` is
positive downward.  The crank speed ``omega`` may be negative (astern running)
and may vary in time (``alpha = d omega / dt``).

The three functions take a float ``theta`` or a numpy array of them; each is
one formula, evaluated with :mod:`math` for a float (a fraction of a
microsecond, no numpy scalar overhead) and with numpy's ufuncs for an array.
They are not compiled (the engine FMU needs neither numba nor the solver);
the pack's compiled step (:mod:`ringpack.packloop`) compiles the arithmetic
of each formula (:func:`position_of`, :func:`velocity_of`, :func:`root_argument`:
plain operators, valid for floats and arrays alike) and evaluates the same
trigonometric functions around it, so both give the same numbers to the bit.
"""
from __future__ import annotations

import math

import numpy as np

from ringpack.errors import InputError, check_finite

__all__ = ["piston_position", "piston_velocity", "piston_acceleration", "check_geometry", "root_argument",
           "position_of", "velocity_of"]


def _lib(theta):
    """:mod:`math` for a float (numpy's float64 included), :mod:`numpy` for anything else."""
    return math if isinstance(theta, float) else np


def check_geometry(crank_radius: float, rod_length: float) -> None:
    """Raise :class:`InputError` unless the crank geometry is usable.

    Parameters
    ----------
    crank_radius : float
        Crank radius R, half the stroke. [m]
    rod_length : float
        Connecting-rod length L, must exceed R. [m]

    Raises
    ------
    InputError
        If R or L is not finite, R <= 0 or L <= R.
    """
    radius = check_finite("crank_radius", crank_radius, "m")
    length = check_finite("rod_length", rod_length, "m")
    if radius <= 0.0:
        raise InputError(f"crank_radius must be > 0 m, got {radius!r} m")
    if length <= radius:
        raise InputError(
            f"rod_length must be > crank_radius ({radius!r} m), got {length!r} m"
        )


def piston_position(theta, crank_radius, rod_length):
    """Piston position below TDC.

    Parameters
    ----------
    theta : float or ndarray
        Crank angle, 0 at TDC. [rad]
    crank_radius : float
        Crank radius R. [m]
    rod_length : float
        Connecting-rod length L > R. [m]

    Returns
    -------
    float or ndarray
        Distance of the piston below its TDC position, 0 at TDC, 2R at BDC. [m]

    Notes
    -----
    .. math:: y = R(1 - \\cos\\theta) + L - \\sqrt{L^2 - R^2 \\sin^2\\theta}

    References
    ----------
    H. T. Overgaard, PhD thesis, DTU (2018), and Overgaard, Klit & Vølund,
    Proc IMechE Part J 232 (2018), eq. (1).
    """
    m = _lib(theta)
    return position_of(m.cos(theta), m.sqrt(root_argument(m.sin(theta), crank_radius, rod_length)),
                       crank_radius, rod_length)


def root_argument(sin_theta, crank_radius, rod_length):
    """``L² - R² sin²θ`` [m²], the argument of the square root of :func:`piston_position`."""
    return rod_length * rod_length - crank_radius * crank_radius * sin_theta * sin_theta


def position_of(cos_theta, root, crank_radius, rod_length):
    """``R(1 - cos θ) + L - root`` with ``root = sqrt(root_argument)``: :func:`piston_position`. [m]"""
    return crank_radius * (1.0 - cos_theta) + rod_length - root


def velocity_of(sin_theta, cos_theta, root, omega, crank_radius):
    """``ω (R sin θ + R² sin θ cos θ / root)``: :func:`piston_velocity`. [m/s]"""
    return omega * (crank_radius * sin_theta + crank_radius * crank_radius * sin_theta * cos_theta / root)


def piston_velocity(theta, omega, crank_radius, rod_length):
    """Piston velocity, positive downward.

    Parameters
    ----------
    theta : float or ndarray
        Crank angle, 0 at TDC. [rad]
    omega : float
        Crank speed d(theta)/dt; negative for astern running. [rad/s]
    crank_radius : float
        Crank radius R. [m]
    rod_length : float
        Connecting-rod length L > R. [m]

    Returns
    -------
    float or ndarray
        v = dy/dt, positive when the piston moves toward BDC. [m/s]

    Notes
    -----
    .. math:: v = \\omega\\left(R\\sin\\theta
              + \\frac{R^2 \\sin\\theta\\cos\\theta}{\\sqrt{L^2 - R^2\\sin^2\\theta}}\\right)

    References
    ----------
    Overgaard, Klit & Vølund, Proc IMechE Part J 232(1):85–93 (2018), eq. (1).
    """
    m = _lib(theta)
    s = m.sin(theta)
    return velocity_of(s, m.cos(theta), m.sqrt(root_argument(s, crank_radius, rod_length)), omega, crank_radius)


def piston_acceleration(theta, omega, alpha, crank_radius, rod_length):
    """Piston acceleration, positive downward (exact time derivative of the velocity).

    Parameters
    ----------
    theta : float or ndarray
        Crank angle, 0 at TDC. [rad]
    omega : float
        Crank speed. [rad/s]
    alpha : float
        Crank angular acceleration d(omega)/dt (0 at constant speed). [rad/s²]
    crank_radius : float
        Crank radius R. [m]
    rod_length : float
        Connecting-rod length L > R. [m]

    Returns
    -------
    float or ndarray
        d²y/dt². [m/s²]

    Notes
    -----
    With :math:`g(\\theta) = dy/d\\theta` and :math:`r = \\sqrt{L^2 - R^2\\sin^2\\theta}`:

    .. math:: \\ddot y = \\alpha g + \\omega^2 g', \\quad
              g' = R\\cos\\theta + \\frac{R^2\\cos 2\\theta}{r}
              + \\frac{R^4 \\sin^2\\theta\\cos^2\\theta}{r^3}
    """
    m = _lib(theta)
    s = m.sin(theta)
    c = m.cos(theta)
    r2 = crank_radius * crank_radius
    root = m.sqrt(rod_length * rod_length - r2 * s * s)
    g = crank_radius * s + r2 * s * c / root
    dg = crank_radius * c + r2 * (c * c - s * s) / root + r2 * r2 * s * s * c * c / (root * root * root)
    return alpha * g + omega * omega * dg

