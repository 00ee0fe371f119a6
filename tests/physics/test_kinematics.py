"""Kinematics of a crosshead engine (physics.md §1): analytic checks."""
import math

import numpy as np
import pytest

from ringpack.errors import InputError
from ringpack.kinematics import (check_geometry, piston_acceleration, piston_position,
                                 piston_velocity)

R, L = 1.1, 2.8          # 4T50ME-X: stroke 2.2 m, rod 2.8 m (Table 5.1)
OMEGA = 96.7 * 2 * math.pi / 60


def test_dead_centre_positions():
    assert piston_position(0.0, R, L) == 0.0
    assert piston_position(math.pi, R, L) == pytest.approx(2 * R, rel=1e-15, abs=0)
    assert piston_position(2 * math.pi, R, L) == pytest.approx(0.0, abs=1e-14)


def test_velocity_zero_at_dead_centres():
    for theta in (0.0, math.pi, 2 * math.pi):
        assert abs(piston_velocity(theta, OMEGA, R, L)) < 1e-13 * OMEGA * R


def test_velocity_sign_convention():
    # downstroke: moving toward BDC, v > 0; upstroke: v < 0
    assert piston_velocity(math.radians(90), OMEGA, R, L) > 0
    assert piston_velocity(math.radians(270), OMEGA, R, L) < 0
    assert piston_velocity(math.radians(90), OMEGA, R, L) == pytest.approx(OMEGA * R, rel=1e-15, abs=0)


def test_velocity_is_derivative_of_position():
    # central difference in time, error O(dt^2) ~ (omega dt)^2 * y''' / 6 < 1e-7 relative
    theta = np.linspace(0.0, 2 * math.pi, 73)
    dt = 1e-5
    dtheta = OMEGA * dt
    num = (piston_position(theta + dtheta, R, L) - piston_position(theta - dtheta, R, L)) / (2 * dt)
    exact = piston_velocity(theta, OMEGA, R, L)
    assert np.max(np.abs(num - exact)) < 1e-7 * OMEGA * R


def test_acceleration_is_derivative_of_velocity_with_varying_speed():
    # omega(t) = omega0 + alpha t: theta(t) = theta0 + omega0 t + alpha t^2/2
    alpha = 3.0
    dt = 1e-5
    for theta0 in np.linspace(0.0, 2 * math.pi, 37):
        def vel(t):
            return piston_velocity(theta0 + OMEGA * t + 0.5 * alpha * t * t, OMEGA + alpha * t, R, L)
        num = (vel(dt) - vel(-dt)) / (2 * dt)
        exact = piston_acceleration(theta0, OMEGA, alpha, R, L)
        assert abs(num - exact) < 1e-6 * OMEGA ** 2 * R


def test_astern_symmetry():
    theta = np.linspace(0.0, 2 * math.pi, 25)
    np.testing.assert_allclose(piston_velocity(theta, -OMEGA, R, L), -piston_velocity(theta, OMEGA, R, L),
                               rtol=0, atol=0)
    np.testing.assert_allclose(piston_acceleration(theta, -OMEGA, 0.0, R, L),
                               piston_acceleration(theta, OMEGA, 0.0, R, L), rtol=0, atol=0)
    # running astern through -theta retraces the position
    np.testing.assert_allclose(piston_position(-theta, R, L), piston_position(theta, R, L), atol=1e-15)


def test_long_rod_limit_is_simple_harmonic():
    # the obliquity terms are bounded by (R/L) times the harmonic amplitude (R, omega R,
    # omega^2 R); check that bound for L = 1e3 R and 1e6 R, i.e. convergence like R/L
    theta = np.linspace(0.0, 2 * math.pi, 49)
    for ratio in (1e3, 1e6):
        long_rod = ratio * R
        tol = 1.0 / ratio
        assert np.max(np.abs(piston_position(theta, R, long_rod) - R * (1 - np.cos(theta)))) < tol * R
        assert np.max(np.abs(piston_velocity(theta, OMEGA, R, long_rod) - OMEGA * R * np.sin(theta))) \
            < tol * OMEGA * R
        assert np.max(np.abs(piston_acceleration(theta, OMEGA, 0.0, R, long_rod)
                             - OMEGA ** 2 * R * np.cos(theta))) < 1.01 * tol * OMEGA ** 2 * R


def test_tdc_acceleration_closed_form():
    # at TDC: a = omega^2 R (1 + R/L)
    assert piston_acceleration(0.0, OMEGA, 0.0, R, L) == pytest.approx(OMEGA ** 2 * R * (1 + R / L), rel=1e-14, abs=0)


def test_float_and_array_paths_agree():
    """A float goes through math, an array through numpy's ufuncs: the same formula, to rounding."""
    theta = np.linspace(-7.0, 7.0, 57)
    for f, args in ((piston_position, (R, L)), (piston_velocity, (OMEGA, R, L)),
                    (piston_acceleration, (OMEGA, 3.0, R, L))):
        vector = f(theta, *args)
        scalar = np.array([f(float(t), *args) for t in theta])
        float64 = np.array([f(t, *args) for t in theta])          # numpy scalars are floats too
        assert isinstance(f(0.3, *args), float)
        np.testing.assert_allclose(scalar, vector, rtol=1e-13, atol=1e-15 * np.max(np.abs(vector)))
        np.testing.assert_array_equal(float64, scalar)


@pytest.mark.parametrize("r, l", [(0.0, 1.0), (-1.0, 2.0), (1.0, 1.0), (1.0, 0.5), (math.nan, 2.0)])
def test_bad_geometry(r, l):
    with pytest.raises(InputError, match="crank_radius|rod_length"):
        check_geometry(r, l)


def test_good_geometry():
    check_geometry(R, L)
