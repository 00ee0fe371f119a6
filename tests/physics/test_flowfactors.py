"""Patir & Cheng flow and shear factors (physics.md §3, §8)."""
import math
from decimal import Decimal, getcontext

import numpy as np
import pytest
from scipy.integrate import quad

from ringpack._jit import njit
from ringpack.flowfactors import (dexpected_gap_dH, dphi_s_dH, dphi_x_dH, expected_gap, phi_f,
                                  phi_fp, phi_fs, phi_s, phi_x, shear_factors)


def _central(fun, H, dH=1e-6):
    return (fun(H + dH) - fun(H - dH)) / (2 * dH)


def test_large_H_limits():
    assert phi_x(50.0) == pytest.approx(1.0, abs=1e-12)
    assert phi_s(200.0) < 1e-20
    assert phi_f(1e4) == pytest.approx(1.0, abs=1e-7)
    assert phi_f(300.0) == pytest.approx(1.0 + 1.0 / (9 * (300.0 / 3) ** 2), rel=1e-9, abs=0)  # 1 + w/9
    assert phi_fp(50.0) == pytest.approx(1.0, abs=1e-12)
    assert phi_fs(7.0) == 0.0 and phi_fs(20.0) == 0.0
    assert expected_gap(9.0) == 9.0
    assert expected_gap(5.0) == pytest.approx(5.0, rel=1e-7, abs=0)


def test_expected_gap_values():
    assert expected_gap(0.0) == pytest.approx(1 / math.sqrt(2 * math.pi), rel=1e-15, abs=0)
    # E[max(H - delta, 0)] over a standard normal delta, by quadrature
    for H in (-2.0, -0.5, 0.3, 1.0, 2.5, 4.0, 7.9, 8.1):
        ref, _ = quad(lambda d: (H - d) * math.exp(-0.5 * d * d) / math.sqrt(2 * math.pi),
                      -np.inf, H, epsabs=0, epsrel=1e-13)
        assert expected_gap(H) == pytest.approx(ref, rel=1e-11, abs=0)


@pytest.mark.parametrize("H", [0.6, 1.0, 2.0, 3.0, 4.5, 5.5, 8.0])
def test_derivatives_against_central_differences(H):
    # error of the central difference ~ dH^2 f'''/6 + eps/dH < 1e-8
    assert dphi_x_dH(H) == pytest.approx(_central(phi_x, H), abs=1e-8)
    assert dphi_s_dH(H) == pytest.approx(_central(phi_s, H), abs=1e-8)
    assert dexpected_gap_dH(H) == pytest.approx(_central(expected_gap, H), abs=1e-8)


def test_derivative_of_expected_gap_for_negative_and_small_H():
    for H in (-3.0, -1.0, 0.0, 0.2):
        assert dexpected_gap_dH(H) == pytest.approx(_central(expected_gap, H), abs=1e-8)


def test_clamps():
    assert phi_x(0.1) == phi_x(0.5) and dphi_x_dH(0.1) == 0.0
    assert phi_fp(0.2) == phi_fp(0.75)
    assert phi_fs(0.1) == phi_fs(0.5)
    assert phi_fs(0.5) == pytest.approx(11.1 * 0.5 ** 2.31 * math.exp(-1.19 + 0.0275), rel=1e-14, abs=0)
    assert phi_s(0.0) == 0.0 and phi_s(-1.0) == 0.0 and phi_f(0.0) == 0.0


def test_phi_s_branch_switch_at_5():
    # the published fits: 1.899*5^0.98*exp(-3.35) = 0.322574, 1.126*exp(-1.25) = 0.322604
    low, high = phi_s(5.0), phi_s(5.0 + 1e-12)
    assert low == pytest.approx(0.322574, abs=1e-6)
    assert high == pytest.approx(0.322604, abs=1e-6)
    assert 0 < high - low < 4e-5            # jump 3.1e-5 (0.01 %), both branches positive


def test_phi_f_branches_are_smooth_at_3():
    # both branches give 7/6 and the same slope at H = 3 (z = 1)
    assert phi_f(3.0) == pytest.approx(7.0 / 6.0, rel=1e-15, abs=0)
    assert phi_f(3.0 + 1e-9) == pytest.approx(7.0 / 6.0, rel=1e-8, abs=0)
    left = (phi_f(3.0) - phi_f(3.0 - 1e-5)) / 1e-5
    right = (phi_f(3.0 + 1e-5) - phi_f(3.0)) / 1e-5
    assert left == pytest.approx(right, abs=1e-4)


def _phi_f_closed_decimal(H):
    """Closed form of the H > 3 branch evaluated with 60 digits (no cancellation problem)."""
    getcontext().prec = 60
    z = Decimal(H) / 3
    bracket = (1 - z * z) ** 3 * ((z + 1) / (z - 1)).ln() + z / 15 * (66 + z * z * (30 * z * z - 80))
    return float(Decimal(35) / 32 * z * bracket)


@pytest.mark.parametrize("H", [3.5, 5.0, 5.999, 6.001, 8.0, 15.0, 40.0, 300.0])
def test_phi_f_large_H_form_against_exact_arithmetic(H):
    assert phi_f(H) == pytest.approx(_phi_f_closed_decimal(H), rel=1e-13, abs=0)


def test_phi_f_small_H_branch_value():
    getcontext().prec = 60
    z = Decimal(1.5) / 3
    poly = -55 + z * (132 + z * (345 + z * (-160 + z * (-405 + z * (60 + 147 * z)))))
    ref = Decimal(35) / 32 * z * ((1 - z * z) ** 3 * ((z + 1) * 300).ln() + poly / 60)
    assert phi_f(1.5) == pytest.approx(float(ref), rel=1e-14, abs=0)


def test_phi_fs_cut_at_7():
    below = phi_fs(7.0 - 1e-12)
    assert below == pytest.approx(0.0126765, abs=1e-6)   # published fit ends at 0.0127, then 0
    assert phi_fs(7.0) == 0.0


def test_callable_from_compiled_code():
    @njit(cache=False)
    def combo(H):
        return (phi_x(H) + dphi_x_dH(H) + phi_s(H) + dphi_s_dH(H) + expected_gap(H)
                + dexpected_gap_dH(H) + phi_f(H) + phi_fs(H) + phi_fp(H))
    H = 2.0
    ref = (phi_x(H) + dphi_x_dH(H) + phi_s(H) + dphi_s_dH(H) + expected_gap(H)
           + dexpected_gap_dH(H) + phi_f(H) + phi_fs(H) + phi_fp(H))
    assert combo(H) == pytest.approx(ref, rel=1e-14, abs=0)


def test_tabulated_shear_factors_match_the_fits():
    """The friction's table (flowfactors.shear_factors) against the exact fits: relative 1e-11
    on 200,000 random H and every 1/64 from 0.5 to 70, the jump of phi_fs at H = 7 and the
    kink of phi_fp at 0.75 kept (a smooth interpolation across them would be off by 1e-2)."""
    rng = np.random.default_rng(7)
    H = np.concatenate([rng.uniform(0.5, 70.0, 200_000), np.arange(0.5, 70.0, 1 / 64),
                        [0.75, 0.75 + 1e-9, 3.0 - 1e-12, 3.0, 3.0625, 6.0, 7.0 - 1e-12, 7.0, 64.0, 0.2, 1e3]])
    for h in H:
        couette, poiseuille = shear_factors(h)
        exact_c, exact_p = phi_f(h) + phi_fs(h), phi_fp(h)
        assert abs(couette - exact_c) <= 1e-11 * abs(exact_c), (h, couette, exact_c)
        assert abs(poiseuille - exact_p) <= 1e-11 * abs(exact_p), (h, poiseuille, exact_p)
    # either side of the cut-off at H = 7 the tabulated Couette factor jumps as the fit does
    assert shear_factors(7.0 - 1e-12)[0] - shear_factors(7.0)[0] == pytest.approx(phi_fs(7.0 - 1e-12), rel=1e-9)
