"""Cylinder-pressure cycle: gas exchange at p_scav, polytropic compression p V^n = const,
peak calibration (18 MPa at MCR, thesis Fig. 5.2), monotonic rise with load,
continuity at the phase boundaries, astern mirror, and an energy plausibility check.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from ringpack.kinematics import piston_position

from enginemodel import CylinderPressureModel, EngineParams

DEG = math.pi / 180.0
P = EngineParams()
MODEL = CylinderPressureModel.from_params(P)
LOADS = (0.0, 0.1, 0.25, 0.5, 0.75, 1.0, 1.1)


def volume(theta: float) -> float:
    """V = V_c + A y(θ), V_c from the definition of the effective ratio ε = V(EVC)/V_c."""
    area = math.pi / 4 * 0.5**2
    v_clear = area * piston_position(260 * DEG, 1.1, 2.8) / (14.0 - 1.0)
    return v_clear + area * piston_position(theta, 1.1, 2.8)


def p_scav(load: float) -> float:
    return 0.101325e6 + (0.45e6 - 0.101325e6) * load


@pytest.mark.parametrize("load", LOADS)
def test_ports_and_valve_open_give_the_scavenge_pressure(load):
    """From port opening (140°) over BDC to exhaust-valve closure (260°): p = p_scav exactly."""
    for theta in np.linspace(140 * DEG, 259.99 * DEG, 301):
        assert MODEL.p_cyl(theta + 6 * math.pi, load) == p_scav(load)


@pytest.mark.parametrize("load", LOADS)
def test_compression_is_polytropic(load):
    """Between EVC (260°) and the start of combustion (358°): p V^1.35 = p_scav V_EVC^1.35."""
    invariant = p_scav(load) * volume(260 * DEG) ** 1.35
    for theta in np.linspace(260 * DEG, 357.8 * DEG, 500):
        assert MODEL.p_cyl(theta, load) * volume(theta) ** 1.35 == pytest.approx(invariant, rel=1e-6)
    # motored peak at TDC (no heat release at zero load): p_scav ε^n
    assert MODEL.p_cyl(0.0, 0.0) == pytest.approx(0.101325e6 * 14.0**1.35, rel=1e-6)


def _peak(load: float) -> tuple[float, float]:
    theta = np.arange(-5.0, 40.0, 0.01) * DEG
    p = np.array([MODEL.p_cyl(t, load) for t in theta])
    k = int(np.argmax(p))
    return float(p[k]), float(theta[k] / DEG)


def test_peak_pressure_at_mcr_is_18_mpa():
    """Calibrated target; 0.5 % covers interpolation between table nodes (actual ~1e-5)."""
    peak, where = _peak(1.0)
    assert peak == pytest.approx(18.0e6, rel=5e-3)
    assert 5.0 < where < 15.0  # a few degrees after TDC, as on large two-strokes
    assert MODEL.peak_pressure(1.0)[0] == pytest.approx(18.0e6, rel=1e-12)


def test_peak_pressure_rises_with_load():
    peaks = [_peak(load)[0] for load in LOADS]
    assert np.all(np.diff(peaks) > 0)
    assert peaks[0] == pytest.approx(MODEL.compression_pressure(0.0), rel=1e-6)


@pytest.mark.parametrize("load", (0.0, 0.5, 1.0))
@pytest.mark.parametrize("boundary_deg", (110.0, 140.0, 260.0))
def test_pressure_is_continuous_at_the_phase_boundaries(load, boundary_deg):
    eps = 1e-9
    before = MODEL.p_cyl(boundary_deg * DEG - eps, load)
    after = MODEL.p_cyl(boundary_deg * DEG + eps, load)
    assert after == pytest.approx(before, rel=1e-6)


def test_astern_is_the_ahead_cycle_mirrored_in_crank_angle():
    astern = CylinderPressureModel.from_params(EngineParams(astern=True))
    for theta in np.linspace(-3 * math.pi, 3 * math.pi, 777):
        for load in (0.3, 1.0):
            assert astern.p_cyl(-theta, load) == pytest.approx(MODEL.p_cyl(theta, load), rel=1e-13)


@pytest.mark.parametrize("load", (0.25, 0.5, 1.0))
def test_indicated_power_is_plausible_against_the_shaft_power(load):
    """P_i = W_i N must exceed the shaft power, with a mechanical efficiency of 0.85-1.0."""
    work = MODEL.indicated_work(load, n_points=7200)
    omega = 123.0 * math.pi / 30.0 * load ** (1 / 3)
    ratio = work * omega / (2 * math.pi) / (6.0e6 * load / 4)
    assert 1.0 < ratio < 1.0 / 0.85


def test_pressure_is_positive_over_the_whole_cycle():
    for load in (0.0, 1.1):
        p = [MODEL.p_cyl(t, load) for t in np.linspace(0.0, 2 * math.pi, 3601)]
        assert min(p) > 0.0
