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
from ringpack.liner import _triangle_cdf, divert_triangle, inject_triangle, liner_grid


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
    got = divert_triangle(h, edges, yc, w, vol, 0.04, 0.04296)
    assert got == pytest.approx(vol * (_triangle_cdf(0.04296, yc, w) - _triangle_cdf(0.04, yc, w)), rel=1e-12)
    assert 0.0 < got < vol
    assert float(np.dot(h, np.diff(edges))) == pytest.approx(base + vol - got, abs=1e-20)
    assert h.min() >= 0.0


def test_a_band_clear_of_the_triangle_takes_nothing_and_one_over_it_takes_it_all(liner):
    edges, h = liner
    before = h.copy()
    inject_triangle(h, edges, 0.05, 0.02, 2e-6)
    assert divert_triangle(h, edges, 0.05, 0.02, 2e-6, 0.0, 0.039) == 0.0
    assert divert_triangle(h, edges, 0.05, 0.02, 2e-6, 0.02, 0.08) == pytest.approx(2e-6, rel=1e-12)
    np.testing.assert_allclose(h, before, rtol=0.0, atol=1e-17)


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
