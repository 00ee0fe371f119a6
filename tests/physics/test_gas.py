"""Gas pressures above and below the rings (physics.md §11)."""
import math

import pytest

from ringpack.errors import InputError
from ringpack.gas import inter_ring_pressures, pressures_from_inputs

P_SCAV = 3.5e5


def test_table_5_1_pressure_drops():
    # 4T50ME-X (thesis Table 5.1): PD1 = 50 %, PD2 = 75 %, three rings
    p_cyl = 15e6
    above, below = inter_ring_pressures(p_cyl, P_SCAV, (0.50, 0.75))
    assert above == (15e6, 7.5e6, 1.875e6)
    assert below == (7.5e6, 1.875e6, P_SCAV)


def test_two_rings_thesis_p3():
    # paper P3: PD1 = 33 %
    above, below = inter_ring_pressures(18e6, P_SCAV, [0.33])
    assert above == (18e6, pytest.approx(0.67 * 18e6, rel=1e-15, abs=0))
    assert below[0] == above[1] and below[1] == P_SCAV


def test_floor_at_scavenge_pressure():
    above, below = inter_ring_pressures(1.0e6, P_SCAV, (0.5, 0.75))
    # 0.5 MPa after ring 1, 0.125 MPa after ring 2 would be below p_scav: floored
    assert below == (5e5, P_SCAV, P_SCAV)
    assert above == (1.0e6, 5e5, P_SCAV)
    # cylinder below scavenge pressure (ports open): all lands at p_scav
    above, below = inter_ring_pressures(3.0e5, P_SCAV, (0.5,))
    assert above == (3.0e5, P_SCAV) and below == (P_SCAV, P_SCAV)


def test_single_ring_and_zero_drop():
    assert inter_ring_pressures(2e6, P_SCAV, ()) == ((2e6,), (P_SCAV,))
    assert inter_ring_pressures(2e6, P_SCAV, (0.0, 0.0)) == ((2e6, 2e6, 2e6), (2e6, 2e6, P_SCAV))


def test_land_pressures_as_inputs():
    above, below = pressures_from_inputs(12e6, P_SCAV, (4e6, 1e6))
    assert above == (12e6, 4e6, 1e6)
    assert below == (4e6, 1e6, P_SCAV)
    assert pressures_from_inputs(12e6, P_SCAV, ()) == ((12e6,), (P_SCAV,))


@pytest.mark.parametrize("p_cyl, p_scav, drops, word", [
    (-1.0, P_SCAV, (0.5,), "p_cyl"),
    (math.nan, P_SCAV, (0.5,), "p_cyl"),
    (1e6, -2.0, (0.5,), "p_scav"),
    (1e6, math.inf, (0.5,), "p_scav"),
    (1e6, P_SCAV, (1.0,), r"pressure_drops\[0\]"),
    (1e6, P_SCAV, (0.5, -0.1), r"pressure_drops\[1\]"),
    (1e6, P_SCAV, (math.nan,), r"pressure_drops\[0\]"),
])
def test_bad_pressure_drop_inputs(p_cyl, p_scav, drops, word):
    with pytest.raises(InputError, match=word):
        inter_ring_pressures(p_cyl, p_scav, drops)


@pytest.mark.parametrize("p_land, word", [((-1.0,), r"p_land\[0\]"), ((1e6, math.nan), r"p_land\[1\]")])
def test_bad_land_pressures(p_land, word):
    with pytest.raises(InputError, match=word):
        pressures_from_inputs(1e7, P_SCAV, p_land)


def test_error_names_value():
    with pytest.raises(ValueError, match="-5"):
        inter_ring_pressures(-5.0, P_SCAV, ())
