"""Greenwood & Tripp asperity contact (physics.md §7).

``F_n(H) = (2 pi)^(-1/2) * integral_H^inf (s - H)^n exp(-s²/2) ds`` for the
film parameter ``H = h/sigma`` [-].

* :func:`F_n` -- reference value by ``scipy.integrate.quad`` (plain Python).
* :func:`F_n_table` -- vectorised Gauss–Legendre quadrature (numpy), exact to
  machine precision; used once at import to build the tables below.
* :func:`F52`, :func:`F32` -- ``@njit``: cubic Hermite interpolation of ln F on
  a grid H = -3 ... 10 (step 0.01) with the exact slopes
  ``d ln F_n/dH = -n F_(n-1)/F_n``.  The tables are module constants that
  numba freezes into the compiled code.  Below H = -3 ln F is extended
  linearly (C¹, positive, monotone; not expected in use since h > 0), above
  H = 10 the functions return 0 (F_{5/2}(10) = 7.5e-26).
* :func:`F2` -- exact closed form with erfc.

References
----------
J. A. Greenwood and J. H. Tripp, "The contact of two nominally flat rough
surfaces", Proc IMechE 185:625–633 (1970).
H. T. Overgaard, PhD thesis, DTU (2018), §1.6.2.
"""
from __future__ import annotations

import math

import numpy as np

from ringpack._jit import njit
from ringpack.errors import InputError, check_finite

__all__ = ["F_n", "F_n_table", "F52", "dF52_dH", "F32", "F2", "dF2_dH", "F1",
           "asperity_pressure", "dasperity_pressure_dH", "contact_area_fraction",
           "gt_constant", "composite_modulus", "H_TABLE_MIN", "H_TABLE_MAX", "H_TABLE_STEP"]

_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)
_INV_SQRT2 = 1.0 / math.sqrt(2.0)
_GT_FACTOR = 16.0 * math.sqrt(2.0) / 15.0 * math.pi
H_TABLE_MIN = -3.0
H_TABLE_MAX = 10.0
H_TABLE_STEP = 0.01


def F_n(n: float, H: float) -> float:
    """Greenwood–Tripp integral by adaptive quadrature (reference, slow). [-]

    Parameters
    ----------
    n : float
        Order, e.g. 2.5. [-]
    H : float
        Film parameter h/sigma. [-]

    Notes
    -----
    .. math:: F_n(H) = \\frac{1}{\\sqrt{2\\pi}} \\int_0^\\infty t^n e^{-(t + H)^2/2}\\,dt
    """
    from scipy.integrate import quad

    value, _ = quad(lambda t: t ** n * math.exp(-0.5 * (t + H) ** 2), 0.0, np.inf,
                    epsabs=0.0, epsrel=1e-13, limit=200)
    return value * _INV_SQRT_2PI


def F_n_table(n: float, H, nodes: int = 80) -> np.ndarray:
    """Greenwood–Tripp integral on an array of H by Gauss–Legendre quadrature. [-]

    Parameters
    ----------
    n : float
        Order > -1. [-]
    H : array_like
        Film parameters, -3 <= H <= 40 is tested territory. [-]
    nodes : int
        Gauss–Legendre nodes per H.

    Notes
    -----
    With t = u² the integrand becomes smooth (``u^(2n+1)`` is regular at 0):

    .. math:: F_n = \\frac{2 e^{-H^2/2}}{\\sqrt{2\\pi}} \\int_0^{U} u^{2n+1} e^{-Hu^2 - u^4/2}\\,du

    truncated where ``H U² + U⁴/2 = 60`` (neglected tail < e^-50 of the
    integrand's peak); 80 nodes give machine precision.
    """
    h = np.atleast_1d(np.asarray(H, dtype=float))
    x, w = np.polynomial.legendre.leggauss(nodes)
    upper = np.sqrt(-h + np.sqrt(h * h + 120.0))
    u = 0.5 * upper[:, None] * (x[None, :] + 1.0)
    integrand = u ** (2.0 * n + 1.0) * np.exp(-h[:, None] * u * u - 0.5 * u ** 4)
    return 2.0 * _INV_SQRT_2PI * np.exp(-0.5 * h * h) * (integrand @ w) * 0.5 * upper


def _build_tables():
    grid = np.linspace(H_TABLE_MIN, H_TABLE_MAX, int(round((H_TABLE_MAX - H_TABLE_MIN) / H_TABLE_STEP)) + 1)
    f52, f32, f12 = (F_n_table(n, grid) for n in (2.5, 1.5, 0.5))
    return np.log(f52), -2.5 * f32 / f52, np.log(f32), -1.5 * f12 / f32


_LN_F52, _DLN_F52, _LN_F32, _DLN_F32 = _build_tables()


@njit(inline="always")
def _hermite_exp_slope(H, y, m):
    """(exp(Y), exp(Y) dY/dH) of the cubic Hermite interpolant Y of (y, m) — value and slope at once."""
    if not H_TABLE_MIN <= H <= H_TABLE_MAX:
        if H > H_TABLE_MAX:
            return 0.0, 0.0
        if H < H_TABLE_MIN:
            v = math.exp(y[0] + m[0] * (H - H_TABLE_MIN))
            return v, v * m[0]
        return math.nan, math.nan
    u = (H - H_TABLE_MIN) / H_TABLE_STEP
    i = int(math.floor(u))
    if i > y.size - 2:
        i = y.size - 2
    t = u - i
    s = 1.0 - t
    value = ((1.0 + 2.0 * t) * s * s * y[i] + t * s * s * H_TABLE_STEP * m[i]
             + t * t * (3.0 - 2.0 * t) * y[i + 1] - t * t * s * H_TABLE_STEP * m[i + 1])
    # d/dt of the Hermite basis, divided by the step: dY/dH
    slope = (6.0 * t * (t - 1.0) * (y[i] - y[i + 1]) / H_TABLE_STEP
             + (1.0 - 4.0 * t + 3.0 * t * t) * m[i] + t * (3.0 * t - 2.0) * m[i + 1])
    v = math.exp(value)
    return v, v * slope


@njit
def _hermite_exp(H, y, m):
    """exp of the cubic Hermite interpolant of (y, m = dy/dH) on the table grid."""
    return _hermite_exp_slope(H, y, m)[0]


@njit
def asperity_pressure_slope(H, E_composite, eta_beta_sigma, sigma_over_beta):
    """(p_asp [Pa], dp_asp/dH [Pa]) from one table evaluation.

    The slope is the exact derivative of the interpolated K E' F_{5/2} that
    :func:`asperity_pressure` returns (it agrees with ``dasperity_pressure_dH``,
    i.e. -(5/2) K E' F_{3/2}, to the table accuracy).
    """
    f, df = _hermite_exp_slope(H, _LN_F52, _DLN_F52)
    k = gt_constant(eta_beta_sigma, sigma_over_beta) * E_composite
    return k * f, k * df


@njit
def F52(H):
    """Greenwood–Tripp F_{5/2}(H), tabulated (relative error < 1e-9 on [-3, 10]). [-]"""
    return _hermite_exp(H, _LN_F52, _DLN_F52)


@njit
def F32(H):
    """Greenwood–Tripp F_{3/2}(H), tabulated (relative error < 1e-9 on [-3, 10]). [-]"""
    return _hermite_exp(H, _LN_F32, _DLN_F32)


@njit
def dF52_dH(H):
    """d F_{5/2}/dH = -(5/2) F_{3/2}(H). [-]"""
    return -2.5 * F32(H)


@njit
def F1(H):
    """Greenwood–Tripp F_1(H) = phi(H) - H Q(H), exact. [-]"""
    return _INV_SQRT_2PI * math.exp(-0.5 * H * H) - H * 0.5 * math.erfc(H * _INV_SQRT2)


@njit
def F2(H):
    """Greenwood–Tripp F_2(H), exact closed form. [-]

    Notes
    -----
    .. math:: F_2 = (1 + H^2) Q(H) - H\\varphi(H), \\quad
              Q = \\tfrac12 \\mathrm{erfc}(H/\\sqrt2), \\quad \\varphi = e^{-H^2/2}/\\sqrt{2\\pi}

    The two terms cancel to ~2 phi/H³, so rounding of the erfc and exp
    arguments is amplified ~H⁶: relative error 2e-13 at H = 4, 1e-11 at H = 8,
    5e-11 at H = 10 (immaterial: F_2(8) = 1.8e-17).
    """
    return (1.0 + H * H) * 0.5 * math.erfc(H * _INV_SQRT2) - H * _INV_SQRT_2PI * math.exp(-0.5 * H * H)


@njit
def dF2_dH(H):
    """d F_2/dH = -2 F_1(H). [-]"""
    return -2.0 * F1(H)


@njit
def gt_constant(eta_beta_sigma, sigma_over_beta):
    """Greenwood–Tripp K = (16√2/15) pi (eta beta sigma)² sqrt(sigma/beta). [-]"""
    return _GT_FACTOR * eta_beta_sigma * eta_beta_sigma * math.sqrt(sigma_over_beta)


@njit
def asperity_pressure(H, E_composite, eta_beta_sigma, sigma_over_beta):
    """Nominal asperity contact pressure p_asp = K E' F_{5/2}(H). [Pa]

    Parameters
    ----------
    H : float
        Film parameter h/sigma. [-]
    E_composite : float
        Composite elastic modulus E' (:func:`composite_modulus`). [Pa]
    eta_beta_sigma : float
        Asperity density x radius x roughness, eta*beta*sigma (default 0.05). [-]
    sigma_over_beta : float
        Roughness over asperity radius, sigma/beta (default 1e-4). [-]

    Notes
    -----
    .. math:: p_{asp} = K E' F_{5/2}(H), \\quad
              K = \\frac{16\\sqrt2}{15}\\pi(\\eta\\beta\\sigma)^2\\sqrt{\\sigma/\\beta}

    References
    ----------
    Greenwood & Tripp (1970); Overgaard thesis §1.6.2.
    """
    return gt_constant(eta_beta_sigma, sigma_over_beta) * E_composite * F52(H)


@njit
def dasperity_pressure_dH(H, E_composite, eta_beta_sigma, sigma_over_beta):
    """d p_asp / dH = -(5/2) K E' F_{3/2}(H) (<= 0). [Pa]"""
    return gt_constant(eta_beta_sigma, sigma_over_beta) * E_composite * dF52_dH(H)


@njit
def contact_area_fraction(H, eta_beta_sigma):
    """Real-to-nominal contact area ratio pi² (eta beta sigma)² F_2(H). [-]

    ``A'_d = integral of contact_area_fraction over the face [m per m]``.
    """
    return math.pi * math.pi * eta_beta_sigma * eta_beta_sigma * F2(H)


def composite_modulus(E1: float, nu1: float, E2: float, nu2: float) -> float:
    """Composite elastic modulus exactly as physics.md §7 writes it. [Pa]

    Parameters
    ----------
    E1, E2 : float
        Young's moduli of ring and liner. [Pa]
    nu1, nu2 : float
        Poisson ratios of ring and liner, in [0, 0.5). [-]

    Notes
    -----
    .. math:: E' = \\frac{2}{(1 - \\nu_1^2)/E_1 + (1 - \\nu_2^2)/E_2}

    The factor 2 in the numerator makes E' = E/(1 - nu²) for equal materials
    (the convention of physics.md; some texts omit the 2 and get half this).
    """
    values = {"E1": E1, "nu1": nu1, "E2": E2, "nu2": nu2}
    for name, value in values.items():
        v = check_finite(name, value, "Pa" if name[0] == "E" else "")
        if name[0] == "E" and v <= 0.0:
            raise InputError(f"Young's modulus {name} must be > 0 Pa, got {v!r} Pa")
        if name[0] == "n" and not 0.0 <= v < 0.5:
            raise InputError(f"Poisson ratio {name} must be in [0, 0.5), got {v!r}")
    return 2.0 / ((1.0 - nu1 * nu1) / E1 + (1.0 - nu2 * nu2) / E2)
