"""Film solver: FDM reference vs flux form, boundary conditions, bad input."""
import math

import numpy as np
import pytest

from ringpack import BarrelProfile, InputError, TabulatedProfile, solve_film
from ringpack.film import MODE_FLOODED, R_DW, R_W, evaluate, make_par, work_arrays

BARREL = BarrelProfile(5e-3, 0.15, 0.5)
ASYM = BarrelProfile(2.96e-3, 0.1, 0.7)


@pytest.mark.parametrize("cavitation", ["reynolds", "half-sommerfeld", "open-end"])
@pytest.mark.parametrize("profile,speed", [(BARREL, 5.0), (ASYM, -3.0), (ASYM, 3.0)])
@pytest.mark.parametrize("rough", [False, True])
def test_flux_form_agrees_with_fdm_reference(cavitation, profile, speed, rough):
    # physics.md §3: both forms must agree; issue 2: to 1e-6 relative
    kw = dict(p_lead=1.2e5, p_trail=1e5, p_sat=2e4, cavitation=cavitation, nx=200,
              squeeze_velocity=-1e-4, sigma=0.7e-6 if rough else 0.0, flow_factors=rough)
    flux = solve_film(profile, 3e-6, speed, 0.03, method="flux", **kw)
    fdm = solve_film(profile, 3e-6, speed, 0.03, method="fdm", **kw)
    assert fdm.load == pytest.approx(flux.load, rel=1e-6)
    assert fdm.x_cav == pytest.approx(flux.x_cav, rel=1e-6)
    assert fdm.flow == pytest.approx(flux.flow, rel=1e-6)
    assert np.max(np.abs(fdm.p - flux.p)) <= 1e-6 * np.max(np.abs(flux.p))


def test_direction_mirrors_the_film():
    up = solve_film(ASYM, 2e-6, 4.0, 0.03)
    down = solve_film(ASYM.__class__(ASYM.width, ASYM.radius, 1 - ASYM.xh0), 2e-6, -4.0, 0.03)
    assert down.load == pytest.approx(up.load, rel=1e-12)
    assert np.max(np.abs(down.p[::-1] - up.p)) <= 1e-9 * np.max(np.abs(up.p))
    assert down.x_cav == pytest.approx(ASYM.width - up.x_cav, rel=1e-12)


def test_open_end_differs_from_reynolds():
    # Open-end (Han & Lee 1998): the film may run below p_trail down to p_sat before
    # it ruptures, the cavity stays at p_sat to the trailing edge -> later rupture,
    # lower load (the sub-ambient loop), different outlet film.
    kw = dict(p_lead=2e5, p_trail=2e5, nx=400)
    rey = solve_film(BARREL, 2e-6, 5.0, 0.05, cavitation="reynolds", **kw)
    oe = solve_film(BARREL, 2e-6, 5.0, 0.05, cavitation="open-end", p_sat=0.0, **kw)
    assert rey.regime == oe.regime == "rupture"
    assert oe.x_cav > rey.x_cav
    assert oe.p.min() == pytest.approx(0.0, abs=1.0) and rey.p.min() >= 2e5 - 1.0
    total = lambda r, p_dry: r.load + 2e5 * r.x_inlet + p_dry * (BARREL.width - r.x_cav)
    assert total(oe, 0.0) < total(rey, 2e5) - 100.0
    assert abs(oe.flow_out - rey.flow_out) / rey.flow_out > 1e-4


def test_adverse_gradient_full_film_reverse_poiseuille():
    # downstroke under combustion load: p_trail >> p_lead, gas pressure rise larger
    # than the hydrodynamic dip -> no cavitation (physics.md §4)
    r = solve_film(BARREL, 3e-6, 1.0, 0.01, p_lead=5e6, p_trail=1e7)
    assert r.regime == "full" and r.x_cav == BARREL.width
    assert r.p[-1] == pytest.approx(1e7) and r.p.min() >= 5e6 - 1.0
    assert r.flow < 1.0 * 3e-6 / 2  # Poiseuille flow runs back against the Couette flow


def test_half_sommerfeld_clips_below_p_cav():
    r = solve_film(BARREL, 2e-6, 5.0, 0.05, cavitation="half-sommerfeld", p_lead=1e5, p_trail=1e5)
    assert r.p.min() < 1e5  # unclipped film returned ...
    x = r.x
    clipped = np.trapezoid(np.maximum(r.p, 1e5), x)
    assert r.load == pytest.approx(clipped, rel=1e-12)  # ... load integrates the clipped one


def test_perturbation_stiffness_matches_finite_difference():
    par, tx, tf = make_par(ASYM, 3.0, 0.035, 5e5, 2.5e5, 2.5e5, 0.0, 1, 200, squeeze_v0=-2e-3,
                           squeeze_v1=1e3, sigma=0.78e-6, flow_factors=True, e_composite=1.3e11)
    face, cum, res = work_arrays(200, par, tx, tf)
    h, d = 2e-6, 1e-12
    evaluate(h, MODE_FLOODED, 0.0, 0.0, par, tx, tf, face, cum, res)
    k = res[R_DW]
    evaluate(h + d, MODE_FLOODED, 0.0, 0.0, par, tx, tf, face, cum, res)
    w2 = res[R_W]
    evaluate(h - d, MODE_FLOODED, 0.0, 0.0, par, tx, tf, face, cum, res)
    w1 = res[R_W]
    assert k == pytest.approx((w2 - w1) / (2 * d), rel=1e-4)


@pytest.mark.parametrize("kwargs,word", [
    (dict(h0=math.nan), "h0"), (dict(h0=-1e-6), "h0"), (dict(viscosity=-0.01), "viscosity"),
    (dict(viscosity=math.nan), "viscosity"), (dict(nx=5), "nx"), (dict(cavitation="swift"), "cavitation"),
    (dict(sliding_speed=math.inf), "sliding_speed"), (dict(p_lead=math.nan), "p_lead"),
])
def test_bad_film_input_names_the_quantity(kwargs, word):
    args = dict(profile=BARREL, h0=2e-6, sliding_speed=5.0, viscosity=0.05)
    args.update(kwargs)
    with pytest.raises(ValueError, match=word):
        solve_film(**args)


@pytest.mark.parametrize("args,word", [
    ((-5e-3, 0.1, 0.5), "width"), ((5e-3, 0.1, 1.3), "xh0"), ((5e-3, 2e-3, 0.5), "radius"),
])
def test_bad_profile_names_the_quantity(args, word):
    with pytest.raises(InputError, match=word):
        BarrelProfile(*args)


def test_tabulated_profile_film_matches_barrel():
    x = np.linspace(0, BARREL.width, 2001)
    tab = TabulatedProfile(x, BARREL.f(x))
    a = solve_film(BARREL, 2e-6, 5.0, 0.05)
    b = solve_film(tab, 2e-6, 5.0, 0.05)
    assert b.load == pytest.approx(a.load, rel=1e-4)


def test_couette_friction_of_a_parallel_film():
    # parallel smooth film, equal end pressures: no pressure gradient, τ = η U / h (physics.md §8)
    flat = TabulatedProfile(np.array([0.0, 4e-3]), np.array([0.0, 0.0]))
    r = solve_film(flat, 5e-6, 3.0, 0.02, p_lead=1e5, p_trail=1e5, cavitation="reynolds", nx=50)
    assert r.friction == pytest.approx(0.02 * 3.0 * 4e-3 / 5e-6, rel=1e-12)


def test_friction_over_the_span_equals_friction_over_the_cells():
    # the pack's friction (flux-form dp/ds over the wetted cells) and solve_film's
    # (node pressures) are one discrete model
    from ringpack.facegrid import wetted_cells
    from ringpack.film import MODE_INLET, R_A, R_B, R_QA
    from ringpack.friction import film_friction, film_friction_span
    from ringpack.reynolds import flux_pressure
    par, tx, tf = make_par(ASYM, 4.0, 0.03, 4e5, 3e5, 3e5, 0.0, 1, 200, squeeze_v0=-1e-3, squeeze_v1=0.0,
                           sigma=0.7e-6, flow_factors=True, e_composite=1.28e11)
    face, cum, res = work_arrays(200, par, tx, tf)
    evaluate(3e-6, MODE_INLET, 0.0, 0.4e-3, par, tx, tf, face, cum, res)
    a, b, q = res[R_A], res[R_B], res[R_QA]
    cells = wetted_cells(a, b, 3e-6, par, tx, tf, face)
    f_cells = film_friction(cells, flux_pressure(cells, 4e5, q), par)
    assert film_friction_span(a, b, 3e-6, q, par, tx, tf, face) == pytest.approx(f_cells, rel=1e-12)
