"""Textbook film cases of physics.md §13 against their analytic solutions.

Sources: Overgaard (2018) thesis App. A1.1 (fixed-incline slider), A1.2
(incline-decline slider), the 1-D parallel squeeze film, and Martin's rigid
cylinder on a plane (Martin 1916; W = 2.4496 η U R / h0 with Reynolds BC).
Tolerances are those the sources support (the slider's is physics.md's).
"""
import numpy as np
import pytest

from ringpack import BarrelProfile, TabulatedProfile, solve_film

L0, H_IN, H_OUT, ETA, U = 5e-3, 50e-6, 10e-6, 0.05, 5.0


def incline_exact(x):
    """Analytic incline-slider pressure [A1.1]. [Pa]"""
    sh = H_IN - H_OUT
    return 6 * ETA * U * L0 * sh * x * (L0 - x) / ((L0 * H_OUT + L0 * sh - sh * x) ** 2 * (sh + 2 * H_OUT))


def incline_profile():
    return TabulatedProfile(np.array([0.0, L0]), np.array([H_IN - H_OUT, 0.0]))


def incline_error(nx, method="flux"):
    r = solve_film(incline_profile(), H_OUT, U, ETA, nx=nx, cavitation="half-sommerfeld", method=method)
    exact = incline_exact(r.x)
    return np.max(np.abs(r.p - exact)) / exact.max()


@pytest.mark.parametrize("nx", [76, 100, 200, 400])
def test_incline_slider_error_below_0p1_percent(nx):
    # physics.md §13: max error < 0.1 % for nx > 75 (thesis Fig. A1.4)
    assert incline_error(nx) < 1e-3


def test_incline_slider_second_order():
    nxs = np.array([26, 51, 101, 201, 401])
    errs = np.array([incline_error(int(n)) for n in nxs])
    slope = np.polyfit(np.log(nxs - 1), np.log(errs), 1)[0]
    assert slope == pytest.approx(-2.0, abs=0.1)  # thesis Fig. A1.4: slope ≈ -2


def test_incline_slider_fdm_reference_same_error():
    # the FDM (reference) and the flux form are one discrete model
    assert incline_error(101, "fdm") == pytest.approx(incline_error(101, "flux"), rel=1e-9)


def incline_decline_profile(nx_table=3):
    return TabulatedProfile(np.array([0.0, L0 / 2, L0]), np.array([H_IN - H_OUT, 0.0, H_IN - H_OUT]))


def local_flux(r, prof, pressure):
    """Flux c - h³/(12η) dp/dx in each wetted cell, smooth surfaces. [m²/s]"""
    xm = 0.5 * (r.x[1:] + r.x[:-1])
    h = H_OUT + prof.f(xm)
    return U * h / 2 - h ** 3 / (12 * ETA) * np.diff(pressure) / np.diff(r.x)


def test_incline_decline_reynolds_flow_constant_half_sommerfeld_not():
    # thesis A1.2 / Fig. A1.6: Reynolds BC keeps continuity up to the rupture
    # point; clipping the half-Sommerfeld solution breaks it in the divergent part
    prof = incline_decline_profile()
    rey = solve_film(prof, H_OUT, U, ETA, nx=201, cavitation="reynolds")
    q = local_flux(rey, prof, rey.p)
    assert rey.regime == "rupture" and L0 / 2 < rey.x_cav < L0
    assert np.ptp(q) / np.abs(q).mean() < 1e-9
    hs = solve_film(prof, H_OUT, U, ETA, nx=201, cavitation="half-sommerfeld")
    q_hs = local_flux(hs, prof, np.maximum(hs.p, 0.0))
    assert np.ptp(q_hs) / np.abs(q_hs).mean() > 0.1


def test_parallel_squeeze_film_load():
    # 1-D parallel plates, both ends ambient: W' = -η l0³ ḣ0 / h0³
    flat = TabulatedProfile(np.array([0.0, L0]), np.array([0.0, 0.0]))
    h0, hdot = 5e-6, -1e-3
    r = solve_film(flat, h0, 0.0, ETA, nx=201, cavitation="reynolds", squeeze_velocity=hdot)
    exact = -ETA * L0 ** 3 * hdot / h0 ** 3
    # the nodal pressures of a parabola are exact; its trapezoidal integral is low by
    # exactly (Δx/l0)² = 1/(nx-1)²
    assert r.load == pytest.approx(exact * (1 - 1 / 200 ** 2), rel=1e-9)


def test_martin_wide_parabolic_ring():
    # Martin (1916): rigid cylinder on a plane, flooded, Reynolds BC: W = 2.4496 η U R / h0.
    # A ring of finite width tends to it as the width grows against sqrt(R h0).
    radius, h0 = 0.1, 1e-6
    ratios = []
    for width in (5e-3, 10e-3, 20e-3, 40e-3):
        prof = BarrelProfile(width, radius, 0.5, shape="parabolic")
        r = solve_film(prof, h0, U, ETA, nx=801, cavitation="reynolds")
        ratios.append(r.load / (2.4496 * ETA * U * radius / h0))
    errors = np.abs(1 - np.array(ratios))
    assert np.all(np.diff(errors) < 0)
    assert errors[-1] < 2e-3
