"""Every trend sentence of studies.md, evaluated by its study's report on the --quick grid.

Source: shared/spec/studies.md, the "Trends" of each study (H. T. Overgaard,
PhD thesis DTU 2018, and its papers P1-P3). Each row names the study, the
trend's number there and the report value that evaluates it (the sentence
and its criterion are in the study file's ``[[published]]`` entry). Where the
project disagrees after an honest attempt the test is a strict xfail with the
reason the report gives: it fails loudly the day the model starts to agree.
"""
from __future__ import annotations

import pytest

from studyhelp import holds, value

# (study, trend number in studies.md, report value)
TRENDS = [
    ("a1-slider", 3, "reynolds_flow"), ("a1-slider", 3, "hs_flow"), ("a1-slider", 4, "full_sommerfeld"),
    ("ch2-rig", 1, "trend_bell"), ("ch2-rig", 2, "trend_lag"), ("ch2-rig", 3, "trend_up"),
    ("ch2-rig", 4, "trend_power"), ("ch2-rig", 5, "trend_share"), ("ch2-rig", 7, "trend_acc"),
    ("ch3-curvature", 1, "trend_mid"), ("ch3-curvature", 2, "trend_dc"), ("ch3-curvature", 3, "trend_smooth"),
    ("ch3-curvature", 4, "trend_inlet"), ("ch3-curvature", 5, "trend_below"),
    ("ch3-optimal-radius", 1, "trend_crown"), ("ch3-optimal-radius", 2, "trend_load_l0"),
    ("ch3-optimal-radius", 3, "trend_no_single"),
    ("p3-transport", 1, "trend_n"), ("p3-transport", 2, "trend_load"), ("p3-transport", 3, "trend_stroke1"),
    ("p3-transport", 4, "trend_down"), ("p3-transport", 5, "trend_flooded"), ("p3-transport", 6, "trend_third"),
    ("p2-large-bore", 1, "trend_mid"), ("p2-large-bore", 2, "trend_ends"), ("p2-large-bore", 3, "trend_starved_r"),
    ("p2-large-bore", 4, "trend_inlet"), ("p2-large-bore", 5, "trend_p"), ("p2-large-bore", 6, "trend_power"),
    ("p2-large-bore", 7, "trend_iter"),
    ("ch5-maps", 1, "trend_f"), ("ch5-maps", 2, "trend_qmin"), ("ch5-maps", 3, "trend_small_r"),
    ("ch5-maps", 4, "f56_10"), ("ch5-maps", 4, "f56_15"), ("ch5-maps", 5, "trend_no_both"),
    ("ch6-rig", 1, "trend_h_load"), ("ch6-rig", 2, "trend_10rpm"), ("ch6-rig", 3, "trend_40rpm"),
    ("ch6-rig", 4, "trend_p"),
]

# Known disagreements (the study reports say by how much and why).
DISAGREE = {
    ("p3-transport", "trend_stroke1"): "revolution 3 loses 6-30 % less than revolution 2 without gas load "
                                       "(the liner film thins between the strokes)",
    ("ch5-maps", "trend_qmin"): "Q_lost falls monotonically toward the smallest radius (50 mm)",
    ("ch5-maps", "f56_10"): "the injected oil is met in the upstroke and reaches TDC at every I: half of it "
                            "is lost there, the rest at BDC, whatever I",
    ("ch5-maps", "f56_15"): "the same split as at I = 0.10 (about half at TDC): by the one rule of both rows "
                            "(>= 75 % of the extra loss at a dead centre) the oil is lost at neither alone",
    ("ch6-rig", "trend_p"): "the power-loss minimum is at 20-40 RPM, not 60 RPM",
    ("ch6-rig", "trend_10rpm"): "depends on the unstated sigma: holds at sigma = 1.1 sqrt(2) Ra, but at 1.1 Ra the "
                                "asperities touch over about 57 % of the 10 RPM cycle only",
    ("p2-large-bore", "trend_p"): "starved rings peak mid-stroke (1.2-1.5 MPa on the narrow wetted band) above "
                                  "their dead-centre peaks (0.9-1.2 MPa); flooded rings peak at the dead centres",
}


def _cases():
    for study, number, key in TRENDS:
        reason = DISAGREE.get((study, key))
        marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
        yield pytest.param(study, key, id=f"{study}-trend{number}-{key}", marks=marks)


@pytest.mark.parametrize("study, key", list(_cases()))
def test_trend_sentence(quick_studies, study, key):
    assert holds(quick_studies, study, key), value(quick_studies, study, key).text


def test_ch2_coulomb_friction_at_bdc(quick_studies):
    # studies.md §2 trend 6: |F| near BDC at 300 RPM approaches mu_s F_sp = 33.4 N
    f = value(quick_studies, "ch2-rig", "bdc_300").value
    assert 0.6 * 33.4 < f <= 1.05 * 33.4


def test_ch6_asperity_friction_bounded_by_coulomb(quick_studies):
    # studies.md §7 trend 2: at 10 RPM bounded by mu_s F = 6 N at 30 N (plus the tau0 share, < 5 %)
    assert value(quick_studies, "ch6-rig", "bound_6n").value < 6.0 * 1.05


def test_ch6_stroke_symmetry_within_a_few_um(quick_studies):
    # studies.md §7 trend 5: departures from stroke symmetry are only a few um (30 N, 60 RPM)
    assert value(quick_studies, "ch6-rig", "trend_sym").value < 3.0


def test_ch2_cavitation_point_barely_speed_dependent(quick_studies):
    # studies.md §2 results: the cavitation point barely depends on the speed (mid-upstroke location)
    assert value(quick_studies, "ch2-rig", "cav_speed").value < 0.1
