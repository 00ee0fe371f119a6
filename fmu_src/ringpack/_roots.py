"""Bracketed Illinois (modified regula falsi) steps shared by the compiled root searches.

Illinois: the secant through the two bracket ends, and when the same end is
replaced twice in a row the function value kept at the other end is halved,
which restores superlinear convergence (Dowell & Jarratt, BIT 11, 1971).
"""
from __future__ import annotations

from ._jit import njit


@njit
def illinois_point(lo, hi, f_lo, f_hi):
    """Next trial point inside (lo, hi); bisection if the secant leaves the bracket."""
    x = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
    if not (lo < x < hi):
        x = 0.5 * (lo + hi)
    return x


@njit
def illinois_update(x, f, lo, hi, f_lo, f_hi, side):
    """Put (x, f) in place of the bracket end with the same sign of f as ``f_lo`` or not.

    Returns the new (lo, hi, f_lo, f_hi, side); ``side`` remembers which end
    was replaced last (-1 lo, +1 hi, 0 none) for the Illinois halving.
    """
    if (f > 0.0) == (f_lo > 0.0):
        lo, f_lo = x, f
        if side == -1:
            f_hi *= 0.5
        side = -1
    else:
        hi, f_hi = x, f
        if side == 1:
            f_lo *= 0.5
        side = 1
    return lo, hi, f_lo, f_hi, side
