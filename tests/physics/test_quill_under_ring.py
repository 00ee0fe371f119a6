"""The quill's oil where a ring covers the quill (docs/physics.md §10, "The quill under a ring").

The lubricator injects while the rings pass the quill (4T50ME-X: injection 310-325°, the rings pass at
317-322°). The triangle of each step is put on the liner before the rings sweep; the part of it that lands
on a ring's footprint used to stay on the liner under the ring, where no leading edge sweeps it, and
passed the ring untouched to reappear behind it — how much did so depended on where the step's start put
the ring. It is the ring's oil: ``packloop._advance_part`` gives it to the oil in front of the ring
(``liner.divert_triangle``). Outside ``thesis_mode`` only (the thesis adds the triangle to the liner).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from engine_drive import MODELS, drive
from ringpack import load_model
from ringpack.liner import (_triangle_cdf, _triangle_share, divert_triangle, inject_triangle, land_injection,
                            liner_grid, put_back, take)


NONE = np.zeros(0)


@pytest.fixture()
def liner():
    """A graded grid (edges at 40 and 42.96 mm) with a film of 0-10 µm on it."""
    grid = liner_grid(0.0, 0.1, 0.5e-3, 0.0, [0.04, 0.04296])
    h = np.random.default_rng(7).uniform(0.0, 10e-6, grid.n)
    return grid.edges, h


def test_the_part_taken_back_is_the_triangles_integral_over_the_band(liner):
    """Over a footprint that the triangle's flank crosses: the returned volume is vol × (F(y_b) − F(y_a)) of
    the triangle's distribution to 1e-12, and the liner holds exactly its film plus the rest."""
    edges, h = liner
    base = float(np.dot(h, np.diff(edges)))
    vol, yc, w = 2e-6, 0.05, 0.02
    inject_triangle(h, edges, yc, w, vol)
    got = divert_triangle(h, edges, yc, w, vol, 0.04, 0.04296, 0.0, 0.0, NONE)
    assert got == pytest.approx(vol * (_triangle_cdf(0.04296, yc, w) - _triangle_cdf(0.04, yc, w)), rel=1e-12)
    assert 0.0 < got < vol
    assert float(np.dot(h, np.diff(edges))) == pytest.approx(base + vol - got, abs=1e-20)
    assert h.min() >= 0.0


def test_a_band_clear_of_the_triangle_takes_nothing_and_one_over_it_takes_it_all(liner):
    edges, h = liner
    before = h.copy()
    inject_triangle(h, edges, 0.05, 0.02, 2e-6)
    assert divert_triangle(h, edges, 0.05, 0.02, 2e-6, 0.0, 0.039, 0.0, 0.0, NONE) == 0.0
    assert divert_triangle(h, edges, 0.05, 0.02, 2e-6, 0.02, 0.08, 0.0, 0.0, NONE) == pytest.approx(2e-6, rel=1e-12)
    np.testing.assert_allclose(h, before, rtol=0.0, atol=1e-17)


def _quadrature(lo, hi, yc, w, a, b, n=400_000):
    """∫ f s dy by the midpoint rule on ``n`` points (f the unit triangle, s the clipped ramp): the reference."""
    y = lo + (np.arange(n) + 0.5) * (hi - lo) / n
    f = np.maximum(0.5 * w - np.abs(y - yc), 0.0) * 4.0 / (w * w)
    s = np.ones_like(y) if a == b else np.clip((y - a) / (b - a), 0.0, 1.0)
    return float(np.sum(f * s) * (hi - lo) / n)


@pytest.mark.parametrize("lo, hi, a, b", [(0.0, 0.1, 0.045, 0.052), (0.041, 0.047, 0.052, 0.045),
                                          (0.03, 0.055, 0.0501, 0.0499), (0.049, 0.07, 0.02, 0.09),
                                          (0.04, 0.06, 0.05, 0.05)])
def test_the_share_of_the_triangle_is_its_exact_integral(lo, hi, a, b):
    """``_triangle_share`` (two-point Gauss between the kinks) against a 400,000-point midpoint rule to
    1e-9 of the triangle; what lands while the edge covers y and what lands after add up to the triangle
    over the edge's band, to 1e-14."""
    yc, w = 0.05, 0.02
    assert _triangle_share(lo, hi, yc, w, a, b) == pytest.approx(_quadrature(lo, hi, yc, w, a, b), abs=1e-9)
    band = (min(a, b), max(a, b))
    both = _triangle_share(*band, yc, w, a, b) + _triangle_share(*band, yc, w, b, a)
    assert both == pytest.approx(_triangle_cdf(band[1], yc, w) - _triangle_cdf(band[0], yc, w), abs=1e-14)


def _crossing(steps: int, timed: bool) -> tuple[float, float]:
    """A ring 4 mm wide passing the quill's 20 mm band at constant speed while the quill injects at a
    constant rate onto a dry liner, in ``steps`` steps, in ``packloop._advance_part``'s order: each step's
    triangle goes on the liner, lands (``liner.land_injection``: the ring's share on its footprint to the
    ring, the share behind its trailing edge set aside; ``timed``, else all of the footprint's triangle to
    the ring and nothing set aside, the rule before), the leading edge sweeps, the set-aside oil is put back.
    Returns (oil with the ring, oil on the liner) [m³/m]."""
    grid = liner_grid(0.0, 0.1, 0.5e-3, 0.0, [])
    edges = grid.edges
    h = np.zeros(grid.n)
    yc, w, width, vol = 0.05, 0.02, 0.004, 3e-6
    top_start, top_end = 0.063, 0.033     # the ring moves toward smaller y: its top edge leads
    ring = 0.0
    for i in range(steps):
        top0 = top_start + (top_end - top_start) * i / steps
        top1 = top_start + (top_end - top_start) * (i + 1) / steps
        inject_triangle(h, edges, yc, w, vol / steps)
        behind = NONE
        if timed:
            bank = np.zeros(1)
            behind = land_injection(h, edges, yc, w, vol / steps, np.array([top0]), np.array([top1]),
                                    np.array([width]), 1.0, bank)
            ring += bank[0]
        else:
            ring += divert_triangle(h, edges, yc, w, vol / steps, top0, top0 + width, 0.0, 0.0, NONE)
        ring += take(h, edges, top0, top1)
        put_back(h, edges, behind)
    return ring, float(np.dot(h, np.diff(edges)))


def test_what_lands_behind_a_passing_ring_stays_on_the_liner_whatever_the_step():
    """The oil at y that lands before the trailing edge has passed y is the ring's, the rest stays on the
    liner: exactly vol × ∫ f(y) clip(t_T(y)/T, 0, 1) dy for a ring at constant speed (t_T(y) when the edge
    passes y, T the crossing). Timed, 8 to 512 steps over the crossing (the ring moves 3.75 mm down to
    0.06 mm per step) give it to 1e-12 (measured 4e-16); all on the footprint to the ring (the rule
    before), 8 steps gave 11.0 % more, 32 steps 2.8 %, 512 steps 0.17 %: an error of the first order in
    the step. Nothing is lost: ring + liner = injected to 1e-12."""
    exact = 3e-6 * _quadrature(0.0, 0.1, 0.05, 0.02, 0.067, 0.037)
    for steps in (8, 32, 128, 512):
        ring, left = _crossing(steps, timed=True)
        assert ring + left == pytest.approx(3e-6, rel=1e-12)
        assert ring == pytest.approx(exact, rel=1e-12), steps
    old = [_crossing(steps, timed=False)[0] / exact - 1.0 for steps in (8, 32, 512)]
    assert old[0] > 0.1 and 0.02 < old[1] < 0.04 and 0.0 < old[2] < 0.005, old


def test_no_quill_oil_is_left_under_a_ring_and_the_budget_closes():
    """Two revolutions under the engine at 75 % load with steps of 1/16° (a ring moves less than its width
    per step there): at every 1° the liner cells wholly under a ring's footprint hold no oil (before, the
    quill's oil lay there while a ring covered the quill), the quill did inject while its band overlapped a
    footprint (so the check is not empty), and the budget closes to 1e-12."""
    model = load_model(MODELS / "4t50mex_pack4.toml")
    model = dataclasses.replace(model, numerics=dataclasses.replace(model.numerics,
                                                                   max_step_angle=math.radians(0.0625)))
    widths = np.array([r.width for r in model.rings])
    quill = {"y": None, "w": model.quill.width}
    seen = {"worst": 0.0, "covered": 0, "budget": 0.0, "injected": 0.0}

    def each(sim):
        state = sim.get_state()
        out = sim.outputs()
        edges = sim.grid.edges
        quill["y"] = sim.quill_height
        injecting = out.V_injected > seen["injected"]
        seen["injected"] = out.V_injected
        seen["budget"] = max(seen["budget"], abs(out.budget_error))
        for top, width in zip(state.y_top, widths):
            inside = (edges[:-1] >= top) & (edges[1:] <= top + width)
            seen["worst"] = max(seen["worst"], float(np.max(state.liner_h[inside], initial=0.0)))
            if injecting and top < quill["y"] + 0.5 * quill["w"] and top + width > quill["y"] - 0.5 * quill["w"]:
                seen["covered"] += 1

    drive(model, 2.0, each)
    assert seen["covered"] > 0, seen
    assert seen["worst"] == 0.0, seen
    assert seen["budget"] <= 1e-12, seen
