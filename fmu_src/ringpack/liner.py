"""Liner oil film along the stroke, with conservative sweeping and injection (physics.md §10).

The film is an array of cell-average thicknesses ``h[c]`` on a grid of cells
``[edges[c], edges[c+1]]`` in the liner coordinate ``y`` (m below the
piston-crown reference at TDC, the coordinate of physics.md §1): cells of the
pack file's ``cell_size`` along the stroke, and, by default, graded cells
around every ring edge's dead-centre positions with a cell edge exactly there
(:func:`liner_grid`: there a ring stops inside what would be one cell, and the
oil it lays in the first micrometres after the reversal must not be spread
over the cell it meets on its way back; physics.md, "The liner cells at the
dead centres"). The oil volume per unit circumference is exactly
``Σ h_c Δy_c`` and every operation moves volume between the liner and a named
store, so nothing appears or vanishes:

* :func:`take` — a ring's leading edge sweeping from ``y_from`` to ``y_to``
  takes up all the oil in the band (each cell loses the fraction of its
  volume lying on the swept part of what the edge had not swept yet);
* :func:`put` — the film left behind the trailing edge, a volume spread over
  the band the trailing edge swept, linearly varying from the previous
  deposit (the conservative remap between the ring's band and the grid); a
  zero-length band puts it into the cell holding that point;
* :func:`lay_bank` — the oil banked in front of a ring, laid back on the
  liner at a reversal as a film no thicker than the gap it was held in, over
  the length that takes (within the land to the next ring);
* :func:`remove_band` — the initial film under a ring's footprint, which the
  ring holds as its own store;
* :func:`inject_triangle` — a lubricator volume spread as a triangle of base
  ``w`` centred at the quill height (exact cell integrals of the triangle).

:func:`liner_temperature` is the liner's temperature at a height: linear over
the top ring's travel (the rings' viscosity and the film's evaporation take it).

Volumes outside the grid are clamped onto the end cells (the grid covers the
whole travel of the pack with a margin, so this does not occur in use).
"""
from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np

from ._jit import njit


@njit(inline="always")
def liner_temperature(y, z_top, stroke, t_top, dt_liner):
    """Liner temperature at height ``y`` [m]: linear in y over the top ring's travel, held beyond it. [K]

    ``t_top + f dt_liner`` with ``f = (y − z_top)/stroke`` clipped to [0, 1]:
    ``z_top`` [m] is the top ring's upper edge at TDC, ``stroke`` [m], ``t_top``
    [K] the temperature there and ``dt_liner`` [K] the change to the bottom of
    its travel (the ``T_liner_top``/``T_liner_bottom`` inputs; a modelling
    choice: physics.md, "Liner film").
    """
    frac = min(max((y - z_top) / stroke, 0.0), 1.0)
    return t_top + frac * dt_liner


@njit(inline="always")
def cell_of(y, edges):
    """Index of the cell ``[edges[c], edges[c+1])`` holding ``y``, clipped to the grid. [-]"""
    n = edges.shape[0] - 1
    c = np.searchsorted(edges, y, side="right") - 1
    return max(min(c, n - 1), 0)


@njit
def _cell_range(y_a, y_b, edges):
    return cell_of(y_a, edges), cell_of(y_b, edges)


@njit
def take(h, edges, y_from, y_to):
    """Remove the oil a leading edge sweeps moving from ``y_from`` to ``y_to``; return it [m³/m].

    Within the cell holding ``y_from`` the oil is taken to lie on the part the
    edge has not swept yet (the edge came from behind), so consecutive small
    sweeps through one cell take exactly what a single large sweep would —
    no smearing of the film back behind the edge. Every other cell the band
    touches is entered fresh. Each cell loses a fraction of its volume.
    """
    if y_to == y_from:
        return 0.0
    forward = y_to > y_from
    lo_b, hi_b = (y_from, y_to) if forward else (y_to, y_from)
    c0, c1 = _cell_range(lo_b, hi_b, edges)
    vol = 0.0
    for c in range(c0, c1 + 1):
        cs = edges[c]
        ce = edges[c + 1]
        lo = max(lo_b, cs)
        hi = min(hi_b, ce)
        if hi <= lo:
            continue
        if forward:
            unswept = ce - max(y_from, cs)
        else:
            unswept = min(y_from, ce) - cs
        frac = min((hi - lo) / unswept, 1.0) if unswept > 0.0 else 1.0
        dv = h[c] * (ce - cs) * frac
        vol += dv
        h[c] -= h[c] * frac
    return vol


def remove_band(h, edges, y_a, y_b):
    """Empty the liner over [y_a, y_b]: each cell keeps the part of its film outside the band.

    Cell films ``h`` [m] are scaled by the uncovered fraction of the cell
    (the initial film under a ring's footprint belongs to the ring's own
    store, :meth:`ringpack.pack.PackSimulator.reset`). Returns the volume
    removed [m³/m].
    """
    c0, c1 = _cell_range(y_a, y_b, edges)
    removed = 0.0
    for c in range(c0, c1 + 1):
        lo = max(y_a, edges[c])
        hi = min(y_b, edges[c + 1])
        if hi > lo:
            dv = h[c] * (hi - lo)
            removed += dv
            h[c] -= dv / (edges[c + 1] - edges[c])
    return removed


@njit
def put(h, edges, y_a, y_b, vol, slope=0.0):
    """Spread ``vol`` [m³/m] over [y_a, y_b], uniformly or as a film varying linearly along y.

    The film is ``vol/L + slope (y - y_mid)`` over the band of length L
    (``slope`` [m/m], limited to ``|slope| <= 2 vol/L²`` so the film stays
    >= 0); cell integrals are exact, so the volume added is ``vol``; a
    zero-length band puts it into the cell holding that point. With ``slope``
    the change of the outlet film from the previous deposit, the film left
    behind a ring is piecewise linear along its travel instead of piecewise
    constant per step (second order in the step).
    """
    if vol == 0.0:
        return
    if y_b < y_a:
        y_a, y_b = y_b, y_a
    n = h.shape[0]
    length = y_b - y_a
    if length <= 1e-15 * (edges[-1] - edges[0]) / n:
        c = cell_of(y_a, edges)
        h[c] += vol / (edges[c + 1] - edges[c])
        return
    mean = vol / length
    s_max = 2.0 * mean / length
    s = min(max(slope, -s_max), s_max)
    y_mid = 0.5 * (y_a + y_b)
    c0, c1 = _cell_range(y_a, y_b, edges)
    placed = 0.0
    last = c1
    for c in range(c0, c1 + 1):
        lo = max(y_a, edges[c])
        hi = min(y_b, edges[c + 1])
        if hi > lo:
            dv = (hi - lo) * (mean + s * (0.5 * (lo + hi) - y_mid))
            h[c] += dv / (edges[c + 1] - edges[c])
            placed += dv
            last = c
    if placed != vol:  # rounding of the overlap sum, or part of the band outside the grid: into the last
        h[last] += (vol - placed) / (edges[last + 1] - edges[last])   # cell that took oil (not one it only touches)


@njit
def lay_bank(h, edges, edge, toward, vol, height, limit):
    """Lay a bank ``vol`` [m³/m] on the liner from the ring edge ``edge`` [m] away from the ring.

    The bank was held in the gap at the ring's leading edge, of height
    ``height`` [m] there (physics.md §10, "Banks at a reversal"), and at the
    reversal it stays on the liner as a film of that height: over
    ``[edge, edge + vol/height]`` in the direction ``toward`` (-1 up, toward
    TDC; +1 down), but no further than ``limit`` [m] (the next ring's edge: the
    land between the two rings), where a bank too large for the land is laid
    thicker. ``height <= 0``: into the cell at the edge. Exact: ``vol`` is added.
    """
    if vol == 0.0:
        return
    room = abs(limit - edge)
    length = vol / height if height > 0.0 else 0.0
    if length > room:
        length = room
    put(h, edges, edge, edge + toward * length, vol)


@njit
def _triangle_cdf(y, yc, w):
    """Cumulative fraction of a unit-area triangle of base w centred at yc, below y."""
    u = (y - (yc - 0.5 * w)) / w
    if u <= 0.0:
        return 0.0
    if u >= 1.0:
        return 1.0
    if u <= 0.5:
        return 2.0 * u * u
    return 1.0 - 2.0 * (1.0 - u) * (1.0 - u)


@njit
def inject_triangle(h, edges, y_center, width, vol):
    """Add ``vol`` [m³/m] as a triangle of base ``width`` [m] centred at ``y_center`` [m].

    Peak thickness ``2 vol/width`` (physics.md §10 per unit circumference:
    ``2 V_inj/(π D w)``). Exact cell integrals; rounding remainder onto the
    centre cell so the added volume equals ``vol``.
    """
    if vol == 0.0:
        return
    c0, c1 = _cell_range(y_center - 0.5 * width, y_center + 0.5 * width, edges)
    placed = 0.0
    for c in range(c0, c1 + 1):
        f = _triangle_cdf(edges[c + 1], y_center, width) - _triangle_cdf(edges[c], y_center, width)
        if f > 0.0:
            h[c] += vol * f / (edges[c + 1] - edges[c])
            placed += vol * f
    cc = cell_of(y_center, edges)
    h[cc] += (vol - placed) / (edges[cc + 1] - edges[cc])


@njit
def _triangle_share(lo, hi, yc, w, a, b):
    """∫ f(y) s(y) dy over [lo, hi]: f the unit-area triangle of base ``w`` centred at ``yc`` [1/m], ``s`` the
    share ``(y - a)/(b - a)`` clipped to [0, 1] (1 everywhere when ``a == b``) [-]. [-]

    Exact: between the kinks (the triangle's ends and apex, ``a``, ``b``) ``f s`` is a quadratic, which the
    two-point Gauss–Legendre rule integrates exactly; where the share is 1 the triangle's own cell integral
    (:func:`_triangle_cdf`), so that a footprint a ring covers all step takes back what was injected there
    to the last bit.
    """
    lo = max(lo, yc - 0.5 * w)
    hi = min(hi, yc + 0.5 * w)
    if hi <= lo:
        return 0.0
    if a == b:
        return _triangle_cdf(hi, yc, w) - _triangle_cdf(lo, yc, w)
    knots = np.array([lo, hi, min(max(yc, lo), hi), min(max(a, lo), hi), min(max(b, lo), hi)])
    knots.sort()
    r = 0.5 / math.sqrt(3.0)
    total = 0.0
    for i in range(4):
        p, q = knots[i], knots[i + 1]
        if q <= p:
            continue
        ramp = (0.5 * (p + q) - a) / (b - a)
        if ramp >= 1.0:   # the share is 1 on the whole piece: the triangle's own integral, as injected
            total += _triangle_cdf(q, yc, w) - _triangle_cdf(p, yc, w)
        elif ramp > 0.0:
            for x in (0.5 * (p + q) - r * (q - p), 0.5 * (p + q) + r * (q - p)):
                f = 4.0 / (w * w) * max(0.5 * w - abs(x - yc), 0.0)
                total += 0.5 * (q - p) * f * min(max((x - a) / (b - a), 0.0), 1.0)
    return total


@njit
def divert_triangle(h, edges, y_center, width, vol, y_a, y_b, a, b, out):
    """Take back the share over [y_a, y_b] of a triangle :func:`inject_triangle` has just added; return it [m³/m].

    The share at height y is ``(y - a)/(b - a)`` clipped to [0, 1] (all of it when ``a == b``) [-]: the
    fraction of the step's injection that lands at y while a ring still covers it, with ``a`` and ``b``
    where its trailing edge starts and ends the step (the rest lands behind the edge), or the fraction
    that lands behind the edge, with ``a`` and ``b`` swapped (physics.md §10, "The quill under a ring").
    Per cell the exact integral over the overlap (:func:`_triangle_share`), never more than the cell
    holds, so the volume returned is the volume removed; with ``out`` as long as the grid the removed
    oil is also added to ``out`` per cell [m³/m].
    """
    lo_b, hi_b = max(y_a, y_center - 0.5 * width), min(y_b, y_center + 0.5 * width)
    if vol == 0.0 or hi_b <= lo_b:
        return 0.0
    c0, c1 = _cell_range(lo_b, hi_b, edges)
    got = 0.0
    for c in range(c0, c1 + 1):
        lo = max(lo_b, edges[c])
        hi = min(hi_b, edges[c + 1])
        if hi <= lo:
            continue
        size = edges[c + 1] - edges[c]
        dv = min(vol * _triangle_share(lo, hi, y_center, width, a, b), h[c] * size)
        if dv > 0.0:
            h[c] -= dv / size
            got += dv
            if out.shape[0] == h.shape[0]:
                out[c] += dv
    return got


@njit
def ring_edges(top, width, direction):
    """A ring's ``(leading, trailing)`` edges [m] with its top edge at ``top`` [m] and its running face ``width``
    [m] long: the top edge leads while ``direction`` > 0 (sliding toward the liner top), else the bottom."""
    if direction > 0:
        return top, top + width
    return top + width, top


@njit
def land_injection(h, edges, y_center, width, vol, tops_old, tops_new, widths, direction, v_acc):
    """The step's triangle of ``vol`` [m³/m], just added by :func:`inject_triangle`, as it lands while the rings
    move from ``tops_old`` to ``tops_new`` (their top edges [m]); returns per cell the oil to put back behind
    them once they have swept [m³/m] (:func:`put_back`).

    The quill injects at an even rate over the step, so at height y the share that lands before ring k's
    trailing edge has passed y is ring k's: on its footprint at the step's start it goes to the oil in front
    of it (``v_acc[k]``, in place), ahead of it its leading edge sweeps it; the rest, over the band the
    trailing edge sweeps, lands behind the ring and is taken off the liner until the rings have swept, so
    that no edge takes it (physics.md §10, "The quill under a ring"). Exact while a step moves a ring less
    than the land behind it.
    """
    behind = np.zeros(h.shape[0])
    none = np.zeros(0)
    for k in range(tops_old.shape[0]):
        t0 = ring_edges(tops_old[k], widths[k], direction)[1]
        t1 = ring_edges(tops_new[k], widths[k], direction)[1]
        v_acc[k] += divert_triangle(h, edges, y_center, width, vol, tops_old[k], tops_old[k] + widths[k], t0, t1,
                                    none)
        divert_triangle(h, edges, y_center, width, vol, min(t0, t1), max(t0, t1), t1, t0, behind)
    return behind


@njit
def put_back(h, edges, behind):
    """Add per cell the oil ``behind`` [m³/m] (:func:`land_injection`; empty: nothing) to the film ``h`` [m]."""
    for c in range(behind.shape[0]):
        h[c] += behind[c] / (edges[c + 1] - edges[c])


#: Graded cells at a refined height: the finest is ``cell_size / 2**GRADE_LEVELS``, each size doubling
#: after ``GRADE_CELLS`` cells up to ``cell_size / 2`` (0.5 mm cells: 1.95 µm to 125 µm over 0.74 mm on
#: either side, 42 cells). [-]
GRADE_LEVELS, GRADE_CELLS = 8, 3


@dataclass(frozen=True, eq=False)
class LinerGrid:
    """Liner grid: the cell edges ``edges`` [m], increasing; cell c is ``[edges[c], edges[c+1]]``."""

    edges: np.ndarray

    @property
    def n(self) -> int:
        """Number of cells. [-]"""
        return self.edges.size - 1

    @property
    def y0(self) -> float:
        """The grid's first edge. [m]"""
        return float(self.edges[0])

    @property
    def lengths(self) -> np.ndarray:
        """Cell lengths Δy_c. [m]"""
        return np.diff(self.edges)

    @property
    def centers(self) -> np.ndarray:
        """Cell centres. [m]"""
        return 0.5 * (self.edges[1:] + self.edges[:-1])

    def volume(self, h: np.ndarray) -> float:
        """Oil volume per unit circumference ``Σ h_c Δy_c`` (numpy's pairwise sum: the compiled pack's books,
        :func:`ringpack.packloop.pairwise_sum`, to the last bit). [m³/m]"""
        return float(np.sum(h * self.lengths))

    def cells_of(self, heights: np.ndarray) -> np.ndarray:
        """Indices of the cells holding ``heights`` (clipped to the grid). [-]"""
        c = np.searchsorted(self.edges, np.asarray(heights, dtype=float), side="right") - 1
        return np.clip(c, 0, self.n - 1)


def _graded(cell_size: float) -> list:
    """The graded cell sizes away from a refined height, finest first. [m]"""
    return [cell_size / 2.0 ** k for k in range(GRADE_LEVELS, 1, -1) for _ in range(GRADE_CELLS)]


def _segment(a: float, b: float, cell_size: float, fine_a: bool, fine_b: bool) -> list:
    """Interior edges of [a, b]: graded from an end that is refined, cells of at most ``cell_size`` between."""
    left = _graded(cell_size) if fine_a else []
    right = _graded(cell_size) if fine_b else []
    while sum(left) + sum(right) > b - a:   # two refined heights close together: fewer levels
        longer = left if sum(left) >= sum(right) else right
        del longer[-GRADE_CELLS:]
    middle = (b - a) - sum(left) - sum(right)
    n_mid = int(np.ceil(middle / cell_size - 1e-9)) if middle > 1e-9 * cell_size else 0
    if n_mid == 0 and (left or right):   # a sliver left over: into the coarsest graded cell
        (left if left else right)[-1] += middle
    edges = list(a + np.cumsum(left))
    start = edges[-1] if left else a
    edges += [start + k * (middle / n_mid) for k in range(1, n_mid)]
    edges += list(b - np.cumsum(right))[::-1]
    out = []
    for e in edges:   # the blocks meet where one ends and the next starts: that edge once
        if a < e < b and (not out or e - out[-1] > 1e-9 * cell_size):
            out.append(e)
    return out


def liner_grid(y_top: float, y_bottom: float, cell_size: float, margin: float, refine_at=()) -> LinerGrid:
    """Grid covering [y_top - margin, y_bottom + margin] with cells of at most ``cell_size``. [m]

    Each height of ``refine_at`` [m] inside the grid is a cell edge, with
    graded cells either side (:data:`GRADE_LEVELS`, :data:`GRADE_CELLS`);
    without them the cells are uniform.
    """
    lo, hi = y_top - margin, y_bottom + margin
    points = sorted({float(p) for p in refine_at if lo < p < hi})
    anchors = [lo, *points, hi]
    fine = [False, *([True] * len(points)), False]
    edges = [lo]
    for j in range(len(anchors) - 1):
        edges += _segment(anchors[j], anchors[j + 1], cell_size, fine[j], fine[j + 1])
        edges.append(anchors[j + 1])
    return LinerGrid(np.array(edges))
