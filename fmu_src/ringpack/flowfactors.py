"""Patir & Cheng flow and shear factors of rough surfaces (physics.md §3, §8).

Every function is an ``@njit`` scalar function of the film parameter
``H = h/sigma`` [-] (``sigma`` the composite RMS roughness), returning a
float [-].  The published fits hold for isotropic Gaussian roughness
(gamma = 1) and ``H`` above about 0.5; outside their range the choices below
are stated in each docstring.

References
----------
N. Patir and H. S. Cheng, "An average flow model for determining effects of
three-dimensional roughness on partial hydrodynamic lubrication", ASME J.
Lubr. Technol. 100(1):12–17 (1978) -- phi_x, phi_s.
N. Patir and H. S. Cheng, "Application of average flow model to lubrication
between rough sliding surfaces", ASME J. Lubr. Technol. 101(2):220–229
(1979) -- phi_f, phi_fs, phi_fp.
H. T. Overgaard, PhD thesis, DTU (2018), eqs. [1.6.1]–[1.6.7].
"""
from __future__ import annotations

import math

import numpy as np

from ringpack._jit import njit

__all__ = ["phi_x", "dphi_x_dH", "phi_s", "dphi_s_dH", "expected_gap", "expected_gaps", "dexpected_gap_dH",
           "phi_f", "phi_fs", "phi_fp", "shear_factors", "quintic_table", "H_MIN_X", "H_SWITCH_S", "H_MIN_FS", "H_MAX_FS",
           "H_MIN_FP", "EPS_STAR"]

H_MIN_X = 0.5        # phi_x clamped below this H
H_SWITCH_S = 5.0     # phi_s changes branch here
H_MIN_FS = 0.5       # phi_fs held at its H = 0.5 value below this
H_MAX_FS = 7.0       # phi_fs = 0 from here on
H_MIN_FP = 0.75      # phi_fp clamped below this H
EPS_STAR = 1.0 / 300.0
_SQRT2 = math.sqrt(2.0)
_SQRT_2_OVER_PI = math.sqrt(2.0 / math.pi)
_H_GAP_EXACT = 8.0   # expected_gap(H) == H to machine precision above this
_H_SERIES_F = 6.0    # phi_f uses its large-H series above this
_N_SERIES_F = 40
# c_n = 1/(2n+1) - 3/(2n-1) + 3/(2n-3) - 1/(2n-5), n = 4 .. 43 (frozen into the compiled code)
_C_SERIES_F = np.array([1.0 / (2 * n + 1) - 3.0 / (2 * n - 1) + 3.0 / (2 * n - 3) - 1.0 / (2 * n - 5)
                        for n in range(4, 4 + _N_SERIES_F)])


@njit
def phi_x(H):
    """Pressure flow factor, ``1 - 0.90 exp(-0.56 H)``, H clamped to >= 0.5. [-]"""
    return 1.0 - 0.90 * math.exp(-0.56 * max(H, H_MIN_X))


@njit
def dphi_x_dH(H):
    """d(phi_x)/dH, ``0.504 exp(-0.56 H)``; 0 where phi_x is clamped (H < 0.5). [-]"""
    if H < H_MIN_X:
        return 0.0
    return 0.90 * 0.56 * math.exp(-0.56 * H)


@njit
def phi_s(H):
    """Shear flow factor (moving-surface variance ratio applied by the caller). [-]

    ``1.899 H^0.98 exp(-0.92 H + 0.05 H²)`` for 0 < H <= 5,
    ``1.126 exp(-0.25 H)`` for H > 5, and 0 for H <= 0 (no film).

    Notes
    -----
    The published fits do not meet exactly at H = 5: the lower branch gives
    0.322574, the upper one 0.322604 (jump +3.1e-5, 0.01 %).  No clamp is
    applied at small H (phi_s -> 0 as H -> 0, as the fit does).
    """
    if H <= 0.0:
        return 0.0
    if H <= H_SWITCH_S:
        return 1.899 * H ** 0.98 * math.exp(-0.92 * H + 0.05 * H * H)
    return 1.126 * math.exp(-0.25 * H)


@njit
def dphi_s_dH(H):
    """d(phi_s)/dH of :func:`phi_s` branch by branch (0 for H <= 0). [-]

    Notes
    -----
    .. math:: \\phi_s' = \\phi_s (0.98/H - 0.92 + 0.1 H)\\ (H \\le 5), \\qquad
              \\phi_s' = -0.25\\,\\phi_s\\ (H > 5)

    It grows like H^-0.02 as H -> 0 (finite for every H > 0).
    """
    if H <= 0.0:
        return 0.0
    if H <= H_SWITCH_S:
        return 1.899 * math.exp(-0.92 * H + 0.05 * H * H) * H ** 0.98 * (0.98 / H - 0.92 + 0.1 * H)
    return -0.25 * 1.126 * math.exp(-0.25 * H)


@njit
def expected_gap(H):
    """Expected (average) gap over the roughness, hbar_T / sigma. [-]

    Notes
    -----
    For Gaussian combined roughness (all H, also H <= 0):

    .. math:: \\bar h_T/\\sigma = \\tfrac12\\left[H\\left(1 + \\mathrm{erf}(H/\\sqrt2)\\right)
              + \\sqrt{2/\\pi}\\, e^{-H^2/2}\\right] = H\\Phi(H) + \\varphi(H)

    with Phi, phi the standard normal cdf and pdf.  For H > 8 it returns H
    exactly (the difference is below 1e-16 H).
    """
    if H > _H_GAP_EXACT:
        return H
    return 0.5 * (H * (1.0 + math.erf(H / _SQRT2)) + _SQRT_2_OVER_PI * math.exp(-0.5 * H * H))


@njit
def expected_gaps(h, sigma):
    """``σ · expected_gap(h/σ)`` of each film in ``h`` [m] (the nominal films where σ = 0): the expected gaps. [m]"""
    out = np.empty_like(h)
    for i in range(h.shape[0]):
        out[i] = sigma * expected_gap(h[i] / sigma) if sigma > 0.0 else h[i]
    return out


@njit
def dexpected_gap_dH(H):
    """Exact derivative of :func:`expected_gap`, ``(1 + erf(H/√2))/2 = Phi(H)``. [-]

    Notes
    -----
    With :math:`g = H\\Phi(H) + \\varphi(H)`, :math:`\\Phi' = \\varphi` and
    :math:`\\varphi' = -H\\varphi`:

    .. math:: g' = \\Phi + H\\varphi - H\\varphi = \\Phi(H) = \\tfrac12(1 + \\mathrm{erf}(H/\\sqrt2))

    Returns 1 for H > 8, consistent with ``expected_gap``.
    """
    if H > _H_GAP_EXACT:
        return 1.0
    return 0.5 * (1.0 + math.erf(H / _SQRT2))


@njit
def phi_f(H):
    """Shear stress factor of the Couette term, Patir & Cheng (1979). [-]

    Notes
    -----
    With z = H/3 and eps* = 1/300:

    .. math:: \\phi_f = \\tfrac{35}{32} z \\left[(1 - z^2)^3 \\ln\\frac{z + 1}{\\varepsilon^*}
              + \\tfrac{1}{60}\\left(-55 + z(132 + z(345 + z(-160 + z(-405 + z(60 + 147 z))))))
              \\right)\\right], \\quad H \\le 3

    .. math:: \\phi_f = \\tfrac{35}{32} z \\left[(1 - z^2)^3 \\ln\\frac{z + 1}{z - 1}
              + \\tfrac{z}{15}\\left(66 + z^2(30 z^2 - 80)\\right)\\right], \\quad H > 3

    Both branches give 7/6 with equal slope at H = 3.  The H > 3 form loses
    digits to cancellation (terms ~ z^5 cancel to ~ 1/z); for H > 6 the exact
    expansion in w = 1/z² is used instead,

    .. math:: \\phi_f = 1 - \\tfrac{35}{16} \\sum_{n \\ge 4} c_n w^{n-3}, \\quad
              c_n = \\tfrac{1}{2n+1} - \\tfrac{3}{2n-1} + \\tfrac{3}{2n-3} - \\tfrac{1}{2n-5}

    (= 1 + w/9 + ...), so phi_f -> 1 for large H.  For H <= 0 it returns 0.
    """
    if H <= 0.0:
        return 0.0
    z = H / 3.0
    if H <= 3.0:
        poly = -55.0 + z * (132.0 + z * (345.0 + z * (-160.0 + z * (-405.0 + z * (60.0 + 147.0 * z)))))
        return 35.0 / 32.0 * z * ((1.0 - z * z) ** 3 * math.log((z + 1.0) / EPS_STAR) + poly / 60.0)
    if H <= _H_SERIES_F:
        log_term = 0.0
        if z > 1.0:
            log_term = (1.0 - z * z) ** 3 * math.log((z + 1.0) / (z - 1.0))
        return 35.0 / 32.0 * z * (log_term + z / 15.0 * (66.0 + z * z * (30.0 * z * z - 80.0)))
    w = 1.0 / (z * z)
    total = 0.0
    wk = 1.0
    for i in range(_N_SERIES_F):
        wk *= w
        if wk < 1e-18:  # |c_n| < 1: the remaining terms are below double precision of phi_f ~ 1
            break
        total += _C_SERIES_F[i] * wk
    return 1.0 - 35.0 / 16.0 * total


@njit
def phi_fs(H):
    """Shear stress factor of the roughness (shear flow) term, Patir & Cheng (1979). [-]

    ``11.1 H^2.31 exp(-2.38 H + 0.11 H²)`` for 0.5 < H < 7, 0 for H >= 7.

    Notes
    -----
    Choice below the fit's range: for H <= 0.5 the H = 0.5 value (0.0700) is
    held.  At H = 7 the fit drops from 0.0127 to 0 (published cut-off).
    """
    if H >= H_MAX_FS:
        return 0.0
    Hc = max(H, H_MIN_FS)
    return 11.1 * Hc ** 2.31 * math.exp(-2.38 * Hc + 0.11 * Hc * Hc)


@njit
def phi_fp(H):
    """Shear stress factor of the Poiseuille term, ``1 - 1.40 exp(-0.66 H)``, H clamped to >= 0.75. [-]"""
    return 1.0 - 1.40 * math.exp(-0.66 * max(H, H_MIN_FP))


# -- the shear factors tabulated: a quintic per interval of H -----------------------------------
#
# The friction needs phi_f + phi_fs and phi_fp in every wetted cell once per step: powers,
# exponentials and (phi_f above H = 6) a series each time. Both are tabulated on intervals of H
# by the quintic interpolating them at six Chebyshev points inside the interval (never at its
# ends, so the interval before a jump takes its left-hand value); the kinks and jumps (0.5,
# 0.75, 7) fall on interval ends. Outside the table, and where phi_f is not smooth enough (at
# H = 3, (1 - z²)³ ln(z - 1)), the exact functions are used. Error: tests/physics/test_flowfactors.py.
# (Tabulating phi_x and the expected gap of the film evaluation the same way, 2026-12-22, made
# the C evaluation no faster, 8.72 against 8.89 us at nx = 200, and numba's slower, 9.79 against
# 8.66 us: libm's exp and erf are not where an evaluation's time goes.)

_TAB_DEG = 5


def quintic_table(sample, h_start, h_end, step):
    """Coefficients (n, rows, 6) of the quintics of ``sample(H) -> (rows, H.size)`` on [h_start, h_end). [-]

    Interval i is ``[h_start + i step, h_start + (i + 1) step)``; its row r
    holds c_0 … c_5 of ``Σ c_j t^j``, ``t = (H - H_i)/step`` in [0, 1).
    """
    n = int(round((h_end - h_start) / step))
    k = _TAB_DEG + 1
    t = 0.5 - 0.5 * np.cos(np.pi * (2.0 * np.arange(k) + 1.0) / (2.0 * k))
    inv = np.linalg.inv(np.vander(t, k, increasing=True))
    starts = h_start + step * np.arange(n)
    y = sample((starts[:, None] + step * t[None, :]).ravel())
    y = y.reshape((y.shape[0], n, k))
    return np.ascontiguousarray(np.einsum("jk,fnk->nfj", inv, y))


@njit(inline="always")
def _quintic(c, r, t):
    return c[r, 0] + t * (c[r, 1] + t * (c[r, 2] + t * (c[r, 3] + t * (c[r, 4] + t * c[r, 5]))))


@njit
def _shear_samples(H):
    """(phi_f + phi_fs, phi_fp) at each H of an array (the table's interpolation nodes)."""
    out = np.empty((2, H.size))
    for i in range(H.size):
        out[0, i] = phi_f(H[i]) + phi_fs(H[i])
        out[1, i] = phi_fp(H[i])
    return out


_SHEAR_T = (0.5, 64.0, 1.0 / 32.0)   # shear factors: from H_CONT (the friction holds h >= 0.5 σ) to 64
_SHEAR_EXACT = (3.0, 3.0 + 2.0 / 32.0)  # phi_f's (1 - z²)³ ln(z - 1) at H = 3: exact functions here
_SHEAR_TABLE = quintic_table(_shear_samples, *_SHEAR_T)


@njit(inline="always")
def _interval(H, spec, n):
    x = (H - spec[0]) / spec[2]
    i = min(int(x), n - 1)
    return i, x - i


@njit
def shear_factors(H):
    """(phi_f + phi_fs, phi_fp) at H, tabulated on [0.5, 64) by 1/32 (relative error < 1e-11). [-]

    The friction of a film evaluates both in every wetted cell once per step
    (:mod:`ringpack.friction`): the exact functions cost about 35 ns a cell
    (phi_f's series above H = 6, two powers, exponentials), the table about
    10. Outside [0.5, 64) and on [3, 3.0625) the exact functions.
    """
    if not _SHEAR_T[0] <= H < _SHEAR_T[1] or _SHEAR_EXACT[0] <= H < _SHEAR_EXACT[1]:  # NaN too
        return phi_f(H) + phi_fs(H), phi_fp(H)
    i, t = _interval(H, _SHEAR_T, _SHEAR_TABLE.shape[0])
    c = _SHEAR_TABLE[i]
    return _quintic(c, 0, t), _quintic(c, 1, t)
