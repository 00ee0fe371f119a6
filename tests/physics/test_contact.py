"""Greenwood & Tripp asperity contact (physics.md §7)."""
import math

import numpy as np
import pytest

from ringpack._jit import njit
from ringpack.contact import (F1, F2, F32, F52, F_n, F_n_table, H_TABLE_MAX, asperity_pressure,
                              composite_modulus, contact_area_fraction, dasperity_pressure_dH,
                              dF2_dH, dF52_dH, gt_constant)
from ringpack.errors import InputError

# Accuracy achieved by the tabulated F_{5/2}, F_{3/2} against adaptive quadrature
# (cubic Hermite in ln F on a 0.01 grid, exact slopes): ~1e-12; asserted with margin.
TABLE_RTOL = 1e-10
H_OFF_GRID = np.linspace(0.0, 4.0, 41) + 0.00437     # between table nodes


def _f_at_zero(n):
    """F_n(0) = 2^((n-1)/2) Gamma((n+1)/2) / sqrt(2 pi) (half-normal moments)."""
    return 2 ** ((n - 1) / 2) * math.gamma((n + 1) / 2) / math.sqrt(2 * math.pi)


@pytest.mark.parametrize("n", [0.5, 1.0, 1.5, 2.0, 2.5])
def test_values_at_zero(n):
    assert F_n(n, 0.0) == pytest.approx(_f_at_zero(n), rel=1e-12, abs=0)
    assert F_n_table(n, 0.0)[0] == pytest.approx(_f_at_zero(n), rel=1e-13, abs=0)
    assert F52(0.0) == pytest.approx(_f_at_zero(2.5), rel=1e-13, abs=0)
    assert F2(0.0) == pytest.approx(0.5, rel=1e-15, abs=0)
    assert F1(0.0) == pytest.approx(1 / math.sqrt(2 * math.pi), rel=1e-15, abs=0)


@pytest.mark.parametrize("H", [-3.0, -1.2, 0.0, 0.7, 2.0, 3.3, 5.0, 8.0])
def test_closed_forms_against_quadrature(H):
    # the closed form cancels to ~2 phi/H^3: its rounding error grows ~H^6 (1.3e-11 at H = 8)
    tol = 1e-12 if H <= 4 else 3e-11
    assert F2(H) == pytest.approx(F_n(2.0, H), rel=tol, abs=0)
    assert F1(H) == pytest.approx(F_n(1.0, H), rel=1e-11, abs=0)


def test_gauss_legendre_builder_against_quadrature():
    H = np.array([-3.0, -1.0, 0.0, 0.5, 1.0, 2.0, 4.0, 6.0, 10.0])
    for n in (0.5, 1.5, 2.5):
        ref = np.array([F_n(n, h) for h in H])
        np.testing.assert_allclose(F_n_table(n, H), ref, rtol=1e-12)


def test_tabulated_F52_F32_against_quadrature_0_to_4():
    ref52 = np.array([F_n(2.5, h) for h in H_OFF_GRID])
    ref32 = np.array([F_n(1.5, h) for h in H_OFF_GRID])
    got52 = np.array([F52(h) for h in H_OFF_GRID])
    got32 = np.array([F32(h) for h in H_OFF_GRID])
    np.testing.assert_allclose(got52, ref52, rtol=TABLE_RTOL)
    np.testing.assert_allclose(got32, ref32, rtol=TABLE_RTOL)


def test_tabulated_F52_on_whole_table_range():
    H = np.linspace(-3.0, H_TABLE_MAX, 2603) + 1e-4
    H = H[H <= H_TABLE_MAX]
    np.testing.assert_allclose([F52(h) for h in H], F_n_table(2.5, H), rtol=TABLE_RTOL)


def test_large_H_asymptote():
    # F_n(H) ~ phi(H) Gamma(n+1)/H^(n+1) (1 - (n+1)(n+2)/(2H^2) + (n+1)..(n+4)/(8H^4) - ...)
    H = 9.5
    phi = math.exp(-0.5 * H * H) / math.sqrt(2 * math.pi)
    # three terms; the first neglected one is -(3.5*4.5*5.5*6.5*7.5*8.5)/(48 H^6) = -1.0e-3
    asym = phi * math.gamma(3.5) / H ** 3.5 * (1 - 3.5 * 4.5 / (2 * H * H)
                                                + 3.5 * 4.5 * 5.5 * 6.5 / (8 * H ** 4))
    assert F52(H) == pytest.approx(asym, rel=1.5e-3, abs=0)


def test_outside_the_table():
    assert F52(H_TABLE_MAX + 0.5) == 0.0 and F32(20.0) == 0.0
    assert F52(-4.0) > F52(-3.0) > 0.0
    assert math.isnan(F52(math.nan))


@pytest.mark.parametrize("H", [-2.0, 0.0, 0.3, 1.0, 2.5, 4.0, 6.0])
def test_derivatives_against_finite_differences(H):
    dH = 1e-5
    scale = F_n(1.5, H)
    assert dF52_dH(H) == pytest.approx((F52(H + dH) - F52(H - dH)) / (2 * dH), rel=1e-7, abs=1e-9 * scale)
    assert dF2_dH(H) == pytest.approx((F2(H + dH) - F2(H - dH)) / (2 * dH), rel=1e-7, abs=0)
    e, ebs, sob = 1.3e11, 0.05, 1e-4
    num = (asperity_pressure(H + dH, e, ebs, sob) - asperity_pressure(H - dH, e, ebs, sob)) / (2 * dH)
    assert dasperity_pressure_dH(H, e, ebs, sob) == pytest.approx(num, rel=1e-7, abs=1e-9 * e * scale)


def test_monotone_decreasing():
    H = np.linspace(-3.0, 9.9, 1000)
    for fun in (F52, F32, F2, F1):
        values = np.array([fun(h) for h in H])
        assert np.all(values > 0)
        assert np.all(np.diff(values) < 0)


def test_magnitudes_with_thesis_defaults():
    # eta*beta*sigma = 0.05, sigma/beta = 1e-4: K = (16 sqrt2/15) pi 0.0025 0.01 = 1.18477e-4
    assert gt_constant(0.05, 1e-4) == pytest.approx(1.18477e-4, rel=1e-5, abs=0)
    e_composite = composite_modulus(120e9, 0.26, 120e9, 0.26)     # grey cast iron pair
    # at H = 0 (film equal to the roughness) p_asp = K E' 0.61663 ~ 9.8 MPa
    p0 = asperity_pressure(0.0, e_composite, 0.05, 1e-4)
    assert p0 == pytest.approx(1.18477e-4 * 128.7e9 * 0.616634, rel=1e-3, abs=0)
    assert 5e6 < p0 < 20e6
    assert asperity_pressure(4.0, e_composite, 0.05, 1e-4) < 1e-5 * p0
    assert contact_area_fraction(0.0, 0.05) == pytest.approx(math.pi ** 2 * 0.0025 * 0.5, rel=1e-14, abs=0)


def test_composite_modulus():
    assert composite_modulus(210e9, 0.3, 210e9, 0.3) == pytest.approx(210e9 / (1 - 0.09), rel=1e-14, abs=0)
    e_mixed = composite_modulus(210e9, 0.3, 120e9, 0.26)
    assert 120e9 / (1 - 0.26 ** 2) < e_mixed < 210e9 / (1 - 0.09)


@pytest.mark.parametrize("args, word", [
    ((0.0, 0.3, 1e11, 0.3), "E1"), ((1e11, 0.5, 1e11, 0.3), "nu1"),
    ((1e11, 0.3, -1e11, 0.3), "E2"), ((1e11, 0.3, 1e11, math.nan), "nu2"),
])
def test_composite_modulus_validation(args, word):
    with pytest.raises(InputError, match=word):
        composite_modulus(*args)


def test_callable_from_compiled_code():
    @njit(cache=False)
    def load(H):
        return (asperity_pressure(H, 1e11, 0.05, 1e-4) + dasperity_pressure_dH(H, 1e11, 0.05, 1e-4)
                + contact_area_fraction(H, 0.05) + dF2_dH(H))
    H = 1.7
    ref = (asperity_pressure(H, 1e11, 0.05, 1e-4) + dasperity_pressure_dH(H, 1e11, 0.05, 1e-4)
           + contact_area_fraction(H, 0.05) + dF2_dH(H))
    assert load(H) == pytest.approx(ref, rel=1e-14, abs=0)


def test_fused_pressure_and_slope_match_the_separate_kernels():
    # the face loop evaluates p_asp and dp_asp/dH from one table lookup
    from ringpack.contact import asperity_pressure_slope
    for H in np.linspace(0.0, 6.0, 241) + 0.0037:
        p, dp = asperity_pressure_slope(H, 1.28e11, 0.05, 1e-4)
        assert p == asperity_pressure(H, 1.28e11, 0.05, 1e-4)
        assert dp == pytest.approx(dasperity_pressure_dH(H, 1.28e11, 0.05, 1e-4), rel=1e-8)
