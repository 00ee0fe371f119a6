"""The liner grid with cell edges at the rings' dead-centre positions (issue 19 item 5; docs/physics.md,
"The liner cells at the dead centres").

A ring stops inside what would be one liner cell at each dead centre; the oil its edge lays in the first
micrometres after the reversal must stay there, not be spread over a 0.5 mm cell that the ring then meets
on its way back a degree and a half early. ringpack.liner.liner_grid puts a cell edge at every such height
with graded cells around it; take, put, lay_bank, inject_triangle and remove_band work on any grid of
cell edges and conserve the oil exactly.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ringpack import PackSimulator, load_model
from ringpack.kinematics import piston_position
from ringpack.liner import GRADE_CELLS, GRADE_LEVELS, inject_triangle, lay_bank, liner_grid, put, remove_band, take

MODELS = Path(__file__).resolve().parents[2] / "models"
CELL = 0.5e-3


def test_without_heights_the_cells_are_the_uniform_grid():
    """No refined height: n = ceil(length / cell) equal cells, the edges y0 + c Δy to the last bit."""
    g = liner_grid(0.04, 2.33296, CELL, 0.022)
    length = 2.33296 - 0.04 + 0.044
    n = math.ceil(length / CELL)
    assert g.n == n
    assert np.array_equal(g.edges, (0.04 - 0.022) + np.arange(n + 1) * (length / n))


def test_every_refined_height_is_a_cell_edge_with_graded_cells_around_it():
    """Heights 2.96 mm and 30 mm apart (a ring's two edges, the next ring): each an edge; the finest cell
    cell/256 next to it, each size at most twice its neighbour (four times where the grading meets the pack
    file's cells), no cell above the pack file's cell."""
    points = [0.04, 0.04296, 0.07, 0.07296]
    g = liner_grid(0.04, 0.2, CELL, 0.022, points)
    for p in points:
        c = int(np.flatnonzero(g.edges == p)[0])
        assert g.lengths[c] == pytest.approx(CELL / 2 ** GRADE_LEVELS, rel=1e-6)
        assert g.lengths[c - 1] == pytest.approx(CELL / 2 ** GRADE_LEVELS, rel=1e-6)
    sizes = g.lengths
    assert np.all(sizes > 0.0) and sizes.max() <= CELL * (1 + 1e-12)
    ratio = np.maximum(sizes[1:] / sizes[:-1], sizes[:-1] / sizes[1:])
    assert ratio.max() <= 4.0 + 1e-9 and np.all((ratio <= 2.0 + 1e-9) | (np.maximum(sizes[1:], sizes[:-1]) > CELL / 4))
    graded = 2 * GRADE_CELLS * (GRADE_LEVELS - 1)
    assert g.n <= liner_grid(0.04, 0.2, CELL, 0.022).n + len(points) * graded


def test_heights_closer_than_the_grading_still_get_their_edges():
    """Three heights 0.1 mm apart: fewer grading levels between them, every height an edge, cells > 0."""
    points = [0.003, 0.0031, 0.0032]
    g = liner_grid(0.0, 0.01, CELL, 0.002, points)
    assert set(points) <= set(g.edges.tolist()) and np.all(g.lengths > 0.0)


def test_the_liner_operations_conserve_oil_on_a_graded_grid():
    """2,000 random sweeps, deposits, banks and injections on the graded grid: the oil on the liner plus what
    was taken equals what was put, to 1e-14 relative; no film negative."""
    g = liner_grid(0.04, 0.2, CELL, 0.022, [0.04, 0.04296, 0.07, 0.07296])
    rng = np.random.default_rng(7)
    h = np.full(g.n, 5e-6)
    start = g.volume(h)
    taken = put_total = 0.0
    y = 0.05
    for _ in range(2000):
        step = rng.normal(0.0, 2e-4) * rng.choice([1e-4, 1e-2, 1.0])
        y_new = min(max(y + step, 0.03), 0.19)
        taken += take(h, g.edges, y, y_new)
        vol = rng.uniform(0.0, 1e-9)
        put(h, g.edges, y_new + 0.003, y + 0.003, vol, rng.normal(0.0, 1e-3))
        put_total += vol
        if rng.random() < 0.05:
            bank = rng.uniform(0.0, 1e-8)
            lay_bank(h, g.edges, y_new, -1.0, bank, 20e-6, y_new - 0.01)
            inject_triangle(h, g.edges, 0.1, 0.02, bank)
            put_total += 2.0 * bank
        y = y_new
    taken += remove_band(h, g.edges, 0.1, 0.11)
    assert h.min() >= 0.0
    assert g.volume(h) + taken == pytest.approx(start + put_total, rel=1e-14)


def test_oil_laid_next_to_a_dead_centre_stays_there():
    """A ring edge at a refined height lays 1e-8 m³/m over its first 3.65 µm of travel (the top edge just
    after TDC): on the graded grid the oil stays within 4 µm of the dead centre, the edge coming back meets
    none of it in its last 0.5-0.1 mm and takes all of it by the dead centre. On the uniform 0.5 mm grid the
    same oil is spread over a whole cell: the edge meets most of it 0.1-0.5 mm early, and where the dead
    centre falls inside a cell it leaves part of it beyond, where no ring ever takes it."""
    y_tdc = 0.04
    fine = liner_grid(0.04, 0.2, CELL, 0.022, [y_tdc])
    coarse = liner_grid(0.04, 0.2, CELL, 0.022)
    shifted = liner_grid(0.04, 0.2, CELL, 0.022 + 0.25 * CELL)
    held = {}
    for name, grid in (("fine", fine), ("coarse", coarse), ("shifted", shifted)):
        h = np.zeros(grid.n)
        put(h, grid.edges, y_tdc, y_tdc + 3.65e-6, 1e-8)
        reach = float(grid.edges[np.flatnonzero(h > 0.0).max() + 1] - y_tdc)
        early = take(h, grid.edges, y_tdc + 0.5e-3, y_tdc + 0.1e-3)
        late = take(h, grid.edges, y_tdc + 0.1e-3, y_tdc)
        held[name] = (reach, early, late)
    reach, early, late = held["fine"]
    assert reach <= 4e-6 and early == 0.0 and late == pytest.approx(1e-8, rel=1e-12)
    reach, early, late = held["coarse"]
    assert reach > 0.4e-3 and early > 0.5e-8 and early + late == pytest.approx(1e-8, rel=1e-12)
    reach, early, late = held["shifted"]
    assert reach > 0.2e-3 and early > 0.0 and early + late < 0.9e-8


def test_the_pack_grid_has_every_ring_edge_at_its_dead_centres():
    """The 4T50ME-X pack: its 16 dead-centre edge heights (4 rings, 2 edges, TDC and BDC) are cell edges;
    5,306 cells instead of 4,674; ``dead_centre_cells = false`` gives the uniform grid."""
    model = load_model(MODELS / "4t50mex_pack4.toml")
    sim = PackSimulator(model)
    g = model.geometry
    turns = (piston_position(0.0, g.crank_radius, g.rod_length),
             piston_position(math.pi, g.crank_radius, g.rod_length))
    heights = [t + e for t in turns for r in model.rings for e in (r.offset, r.offset + r.width)]
    assert set(heights) <= set(sim.grid.edges.tolist())
    import dataclasses
    uniform = dataclasses.replace(model, liner=dataclasses.replace(model.liner, dead_centre_cells=False))
    assert (sim.grid.n, PackSimulator(uniform).grid.n) == (5306, 4674)
