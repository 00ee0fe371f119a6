"""Ring running-face profiles (physics.md §2): analytic checks."""
import math

import numpy as np
import pytest

from ringpack._jit import njit
from ringpack.errors import InputError
from ringpack.profile import BarrelProfile, TabulatedProfile, profile_height, profile_slope

WIDTH = 5e-3
RADIUS = 150e-3


def _kernel_values(profile, x):
    args = profile.kernel_args()
    h = np.array([profile_height(xi, *args) for xi in x])
    s = np.array([profile_slope(xi, *args) for xi in x])
    return h, s


@pytest.mark.parametrize("shape", ["circular", "parabolic"])
@pytest.mark.parametrize("xh0", [0.0, 0.5, 0.65, 1.0])
def test_minimum_at_xh0(shape, xh0):
    p = BarrelProfile(WIDTH, RADIUS, xh0, shape)
    x = np.linspace(0.0, WIDTH, 2001)
    f = p.f(x)
    assert f.min() == 0.0
    assert np.all(f >= 0.0)
    assert x[np.argmin(f)] == pytest.approx(xh0 * WIDTH, abs=WIDTH / 2000)
    assert p.f(xh0 * WIDTH) == 0.0


def test_symmetric_barrel_is_symmetric():
    p = BarrelProfile(WIDTH, RADIUS, 0.5)
    x = np.linspace(0.0, WIDTH, 101)
    np.testing.assert_allclose(p.f(x), p.f(WIDTH - x), rtol=1e-12, atol=0)


def test_edge_height_known_value():
    # (2.5 mm)^2 / (2 * 150 mm) = 20.833 µm; the arc is higher by d^4/(8 r^3) = 1.45e-9 m
    par = BarrelProfile(WIDTH, RADIUS, 0.5, "parabolic")
    cir = BarrelProfile(WIDTH, RADIUS, 0.5, "circular")
    assert par.f(0.0) == pytest.approx(20.8333333e-6, rel=1e-8, abs=0)
    exact = RADIUS - math.sqrt(RADIUS ** 2 - 2.5e-3 ** 2)
    assert cir.f(0.0) == pytest.approx(exact, rel=1e-9, abs=0)
    assert cir.f(0.0) - par.f(0.0) == pytest.approx(2.5e-3 ** 4 / (8 * RADIUS ** 3), rel=1e-3, abs=0)


def test_circular_and_parabolic_agree_to_fourth_order():
    # f_circ - f_par = d^4/(8 r^3) + O(d^6/r^5): check the bound for r >> width
    x = np.linspace(0.0, WIDTH, 51)
    for radius in (50e-3, 150e-3, 400e-3):
        cir = BarrelProfile(WIDTH, radius, 0.65).f(x)
        par = BarrelProfile(WIDTH, radius, 0.65, "parabolic").f(x)
        d = x - 0.65 * WIDTH
        bound = d ** 4 / (8 * radius ** 3) * (1 + (d / radius) ** 2)
        assert np.all(cir - par >= 0)
        assert np.all(cir - par <= bound + 1e-20)


@pytest.mark.parametrize("shape", ["circular", "parabolic"])
def test_kernels_match_methods(shape):
    p = BarrelProfile(WIDTH, RADIUS, 0.65, shape)
    x = np.linspace(0.0, WIDTH, 37)
    h, s = _kernel_values(p, x)
    np.testing.assert_allclose(h, p.f(x), rtol=1e-14, atol=1e-22)
    dx = 1e-7
    num = (p.f(x + dx) - p.f(x - dx)) / (2 * dx)   # exact for the parabola, O(dx^2/r^2) for the arc
    np.testing.assert_allclose(s, num, rtol=1e-7, atol=1e-12)


def test_kernel_callable_from_compiled_code():
    @njit(cache=False)
    def total(kind, width, radius, xh0, tx, tf):
        acc = 0.0
        for i in range(11):
            acc += profile_height(width * i / 10.0, kind, width, radius, xh0, tx, tf)
        return acc
    p = BarrelProfile(WIDTH, RADIUS, 0.5, "parabolic")
    assert total(*p.kernel_args()) == pytest.approx(p.f(np.linspace(0, WIDTH, 11)).sum(), rel=1e-13, abs=0)
    t = TabulatedProfile([0.0, 1e-3, 3e-3], [5e-6, 0.0, 2e-6])
    assert total(*t.kernel_args()) == pytest.approx(t.f(np.linspace(0, 3e-3, 11)).sum(), rel=1e-13, abs=0)


@pytest.mark.parametrize("kwargs, word", [
    (dict(width=-1e-3, radius=0.1, xh0=0.5), "width"),
    (dict(width=0.0, radius=0.1, xh0=0.5), "width"),
    (dict(width=5e-3, radius=0.1, xh0=-0.1), "xh0"),
    (dict(width=5e-3, radius=0.1, xh0=1.5), "xh0"),
    (dict(width=5e-3, radius=2e-3, xh0=0.5), "radius"),
    (dict(width=5e-3, radius=4e-3, xh0=0.9), "radius"),
    (dict(width=5e-3, radius=math.nan, xh0=0.5), "radius"),
    (dict(width=5e-3, radius=0.1, xh0=0.5, shape="elliptic"), "shape"),
])
def test_barrel_validation(kwargs, word):
    with pytest.raises(InputError, match=word):
        BarrelProfile(**kwargs)


def test_barrel_error_is_value_error_naming_value():
    with pytest.raises(ValueError, match=r"-0\.001"):
        BarrelProfile(-1e-3, 0.1, 0.5)


def test_tabulated_profile_shift_interpolation_and_slope():
    x = np.array([0.0, 1e-3, 2e-3, 4e-3])
    f = np.array([12e-6, 3e-6, 2e-6, 10e-6])
    p = TabulatedProfile(x, f)
    assert p.width == 4e-3
    assert p.xh0 == 0.5
    np.testing.assert_allclose(p.f_nodes, f - 2e-6, atol=1e-20)
    assert p.f(1.5e-3) == pytest.approx(0.5e-6, rel=1e-12, abs=0)
    h, s = _kernel_values(p, np.array([0.5e-3, 1.5e-3, 3e-3, 4e-3]))
    np.testing.assert_allclose(h, [5.5e-6, 0.5e-6, 4e-6, 8e-6], rtol=1e-12)
    np.testing.assert_allclose(s, [-9e-3, -1e-3, 4e-3, 4e-3], rtol=1e-12)
    assert profile_slope(-1e-3, *p.kernel_args()) == 0.0
    assert profile_height(-1e-3, *p.kernel_args()) == p.f_nodes[0]
    with pytest.raises(ValueError):
        p.f_nodes[0] = 1.0          # read-only, the dataclass is frozen


@pytest.mark.parametrize("x, f, word", [
    ([0.0], [0.0], "pairs"),
    ([0.0, 1e-3], [0.0], "pairs"),
    ([0.0, 1e-3, 1e-3], [0.0, 1e-6, 2e-6], "increasing"),
    ([1e-4, 1e-3], [0.0, 1e-6], "start at 0"),
    ([0.0, 1e-3], [0.0, math.inf], "finite"),
])
def test_tabulated_validation(x, f, word):
    with pytest.raises(InputError, match=word):
        TabulatedProfile(x, f)


def test_tabulated_from_file_round_trip(tmp_path):
    path = tmp_path / "ring.csv"
    path.write_text("# measured top ring, x [mm], height [um]\n"
                    "0.0, 8.0\n0.5, 2.0   # comment\n\n1.0, 1.0\n2.96; 6.0\n")
    p = TabulatedProfile.from_file(path)
    np.testing.assert_allclose(p.x_nodes, [0.0, 0.5e-3, 1.0e-3, 2.96e-3], rtol=1e-15)
    np.testing.assert_allclose(p.f_nodes, [7e-6, 1e-6, 0.0, 5e-6], rtol=1e-12, atol=1e-20)
    assert p.width == pytest.approx(2.96e-3, rel=1e-14, abs=0)
    assert p.xh0 == pytest.approx(1.0 / 2.96, rel=1e-14, abs=0)
    q = TabulatedProfile(p.x_nodes, p.f_nodes)
    np.testing.assert_array_equal(q.f(np.linspace(0, p.width, 9)), p.f(np.linspace(0, p.width, 9)))


def test_tabulated_from_missing_file(tmp_path):
    path = tmp_path / "nope.txt"
    with pytest.raises(InputError, match="nope.txt"):
        TabulatedProfile.from_file(path)


@pytest.mark.parametrize("content, word", [
    ("0.0 1.0\n0.5 abc\n", "line 2"),
    ("0.0 1.0 3.0\n", "line 1"),
    ("# only comments\n", "pairs"),
    ("0.0 1.0\n0.0 2.0\n", "increasing"),
])
def test_tabulated_from_bad_file(tmp_path, content, word):
    path = tmp_path / "bad.txt"
    path.write_text(content)
    with pytest.raises(InputError, match=word) as err:
        TabulatedProfile.from_file(path)
    assert "bad.txt" in str(err.value)
