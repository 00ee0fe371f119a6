"""Walther viscosity (physics.md §9)."""
import math

import numpy as np
import pytest

from ringpack._jit import njit
from ringpack.errors import InputError
from ringpack.viscosity import Lubricant, walther_dynamic, walther_fit, walther_kinematic

CST = 1e-6
VG220 = dict(nu40=220 * CST, nu100=19 * CST, density=900.0)


@pytest.mark.parametrize("nu40, nu100", [(220, 19), (100, 11), (32, 5.4), (1000, 50)])
def test_round_trip_at_fit_points(nu40, nu100):
    c1, c2 = walther_fit(nu40 * CST, nu100 * CST)
    assert walther_kinematic(313.15, c1, c2) == pytest.approx(nu40 * CST, rel=1e-12, abs=0)
    assert walther_kinematic(373.15, c1, c2) == pytest.approx(nu100 * CST, rel=1e-12, abs=0)


def test_monotone_decreasing_in_temperature():
    lub = Lubricant(**VG220)
    temperatures = np.linspace(250.0, 600.0, 200)
    eta = np.array([lub.viscosity(t) for t in temperatures])
    assert np.all(np.diff(eta) < 0)
    assert np.all(eta > 0)


def test_walther_line_is_straight_in_loglog():
    # the defining property: W = log10(log10(nu/cSt + 0.8)) is linear in log10(T)
    c1, c2 = walther_fit(220 * CST, 19 * CST)
    t = np.array([280.0, 320.0, 350.0, 420.0])
    w = np.array([math.log10(math.log10(walther_kinematic(ti, c1, c2) / CST + 0.8)) for ti in t])
    slope = np.diff(w) / np.diff(np.log10(t))
    np.testing.assert_allclose(slope, -c2, rtol=1e-9)


def test_typical_iso_vg_220_oil():
    # ISO VG 220 mineral oil (nu40 = 220 cSt, nu100 = 19 cSt, VI ~ 95): ASTM D341 charts
    # give about 50-55 cSt at 70 °C; accept 45..60 cSt and require it lies between the fit points
    lub = Lubricant(**VG220)
    nu70 = lub.kinematic_viscosity(343.15) / CST
    assert 45.0 < nu70 < 60.0
    assert lub.viscosity(343.15) == pytest.approx(900.0 * nu70 * CST, rel=1e-14, abs=0)


def test_dynamic_is_density_times_kinematic_and_compiles_inside_numba():
    c1, c2 = walther_fit(220 * CST, 19 * CST)

    @njit(cache=False)
    def ratio(t):
        return walther_dynamic(t, c1, c2, 850.0) / walther_kinematic(t, c1, c2)
    assert ratio(330.0) == pytest.approx(850.0, rel=1e-14, abs=0)


def test_fixed_viscosity_override():
    lub = Lubricant(**VG220, eta_fixed=0.05)
    assert lub.viscosity(300.0) == 0.05
    assert lub.viscosity(450.0) == 0.05
    assert lub.C1 == Lubricant(**VG220).C1     # the Walther fit is still available


def test_lubricant_is_frozen():
    lub = Lubricant(**VG220)
    with pytest.raises(AttributeError):
        lub.density = 800.0


@pytest.mark.parametrize("kwargs, word", [
    (dict(nu40=19 * CST, nu100=220 * CST, density=900.0), "nu40"),
    (dict(nu40=220 * CST, nu100=0.0, density=900.0), "nu100"),
    (dict(nu40=220 * CST, nu100=-1 * CST, density=900.0), "nu100"),
    (dict(nu40=math.nan, nu100=19 * CST, density=900.0), "nu40"),
    (dict(nu40=220 * CST, nu100=19 * CST, density=0.0), "density"),
    (dict(nu40=220 * CST, nu100=19 * CST, density=900.0, eta_fixed=-0.01), "eta_fixed"),
])
def test_bad_lubricant(kwargs, word):
    with pytest.raises(InputError, match=word):
        Lubricant(**kwargs)


@pytest.mark.parametrize("temperature", [80.0, 150.0, 1000.0, math.nan, math.inf, -273.15])
def test_absurd_temperature(temperature):
    lub = Lubricant(**VG220)
    with pytest.raises(InputError, match="temperature T"):
        lub.viscosity(temperature)
