"""The exact published numbers of the studies, on their --quick grids, with the sources' tolerances.

Thesis App. A1 (Fig A1.4: slope −1.95, error < 0.1 % for nx > 75) and Table 3.3
(optimal barrel radius, ±3 %, or on the stated side of its bound); the
derived steady loads of studies.md §3b to 1 %.
"""
from __future__ import annotations

import pytest

from studyhelp import value


def test_a1_error_slope(quick_studies):
    # studies.md §1 trend 1: the log-log slope lies in [-2.1, -1.9] for nx >= 10 (thesis: -1.95)
    slope = value(quick_studies, "a1-slider", "slope").value
    assert -2.1 <= slope <= -1.9
    assert slope == pytest.approx(-1.95, abs=0.1)


def test_a1_error_below_one_per_mille_from_nx_76(quick_studies):
    # studies.md §1 trend 2: error < 0.1 % of p_max for nx >= 76
    ctx = quick_studies["a1-slider"]["ctx"]
    rows = [r for r in ctx.ok_rows() if r["case"] == "incline" and r["nx"] >= 76]
    assert rows and all(r["err_pct"] < 0.1 for r in rows), [(r["nx"], r["err_pct"]) for r in rows]
    assert value(quick_studies, "a1-slider", "nx_bound").value <= 76


def test_a1_analytic_peak_and_load(quick_studies):
    # studies.md §1 [D]: p_max 2.50 MPa at X = 0.833, load 6.47 kN/m
    assert value(quick_studies, "a1-slider", "p_max").value == pytest.approx(2.50, rel=1e-3)
    assert value(quick_studies, "a1-slider", "x_pmax").value == pytest.approx(0.833, abs=0.005)
    assert value(quick_studies, "a1-slider", "load").value == pytest.approx(6.47, rel=2e-3)


@pytest.mark.parametrize("key, table", [("ropt_3_10", 93), ("ropt_6_10", 371), ("ropt_6_20", 185), ("ropt_9_20", 417)])
def test_table_3_3_optimal_radius(quick_studies, key, table):
    assert value(quick_studies, "ch3-optimal-radius", key).value == pytest.approx(table, rel=0.03)


def test_table_3_3_bounds(quick_studies):
    assert value(quick_studies, "ch3-optimal-radius", "ropt_9_10").value > 500     # "> 500 mm"
    assert value(quick_studies, "ch3-optimal-radius", "ropt_3_20").value < 50      # "< 50 mm"


@pytest.mark.parametrize("key, derived", [("wmax_3_10", 1.43), ("wmax_6_10", 5.74), ("wmax_9_10", 12.9),
                                          ("wmax_6_20", 1.43), ("wmax_9_20", 3.23), ("ropt_9_10_d", 842)])
def test_derived_steady_optimum(quick_studies, key, derived):
    assert value(quick_studies, "ch3-optimal-radius", key).value == pytest.approx(derived, rel=0.01)


def test_every_report_covers_every_published_number(quick_studies):
    from twin.studies.report import verdict_rows

    for name, s in quick_studies.items():
        rows = verdict_rows(s["spec"], s["report"])
        assert len(rows) == len(s["spec"].published)
        text = s["report_path"].read_text()
        assert "| quantity | this project | thesis | tag | verdict |" in text
        assert all(p.quantity.split(" (")[0][:30].replace("|", "\\|") in text for p in s["spec"].published), name
        assert "## Assumptions" in text
