"""Gas pressures above and below each ring of the pack (physics.md §11).

Rings are numbered from the top, k = 0 ... N-1 here (ring 1 ... N in the
outputs).  Ring k sees ``p_above[k]`` on its top (combustion) side and
``p_below[k]`` on its bottom side; ``p_above[0]`` is the cylinder pressure and
``p_below[N-1]`` the scavenge pressure.  The land between rings k and k+1 has
one pressure, so ``p_above[k+1] == p_below[k]``.

Two ways to get the inter-ring (land) pressures:

* :func:`inter_ring_pressures` -- the thesis's pressure-drop model
  ``p_below_k = (1 - PD_k) p_above_k``, never below the scavenge pressure.
* :func:`pressures_from_inputs` -- the N-1 land pressures are given.

Both are plain Python: they run once per step on a handful of numbers. The third,
``[gas] model = "network"``, computes the land pressures from land volumes and
the rings' end gaps instead (:mod:`ringpack.gasnetwork`; docs/physics.md, "The
gas between the rings").
All pressures are absolute [Pa].
"""
from __future__ import annotations

from collections.abc import Sequence

from ringpack.errors import InputError, check_finite

__all__ = ["inter_ring_pressures", "pressures_from_inputs"]


def _pressure(name: str, value: float) -> float:
    p = check_finite(name, value, "Pa")
    if p < 0.0:
        raise InputError(f"{name} must be >= 0 Pa (absolute), got {p!r} Pa")
    return p


def inter_ring_pressures(p_cyl: float, p_scav: float,
                         pressure_drops: Sequence[float]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Pressures above and below each ring from the pressure-drop model.

    Parameters
    ----------
    p_cyl : float
        Cylinder pressure above the top ring (absolute). [Pa]
    p_scav : float
        Scavenge pressure below the last ring (absolute). [Pa]
    pressure_drops : sequence of float
        PD_k, the relative pressure drop across ring k for every ring except
        the last (N - 1 entries for N rings; empty for a single ring), each in
        [0, 1). [-]

    Returns
    -------
    (p_above, p_below) : tuple of tuple of float
        N pressures each. [Pa]

    Raises
    ------
    InputError
        If a pressure is not finite or negative, or a PD_k is outside [0, 1).

    Notes
    -----
    .. math:: p_{above,0} = p_{cyl}, \\quad
              p_{below,k} = \\max\\left((1 - PD_k)\\,p_{above,k},\\ p_{scav}\\right), \\quad
              p_{above,k+1} = p_{below,k}, \\quad p_{below,N-1} = p_{scav}

    The last ring's drop is whatever remains down to p_scav.  When the
    cylinder pressure is below the scavenge pressure (scavenging, ports open)
    every land pressure is p_scav: the model only describes drops toward the
    crankcase side.

    References
    ----------
    H. T. Overgaard, PhD thesis, DTU (2018): PD1 = 33 % (paper P3), PD1 = 50 %
    and PD2 = 75 % (Table 5.1).
    """
    p_top = _pressure("p_cyl", p_cyl)
    p_bottom = _pressure("p_scav", p_scav)
    drops = tuple(pressure_drops)
    above = [p_top]
    below = []
    for k, pd in enumerate(drops):
        value = float(pd)
        if not 0.0 <= value < 1.0:  # (False for NaN too) the message is built only on failure
            name = f"pressure_drops[{k}] (PD of ring {k + 1})"
            value = check_finite(name, pd)
            raise InputError(f"{name} must be in [0, 1), got {value!r}")
        p_next = max((1.0 - value) * above[k], p_bottom)
        below.append(p_next)
        above.append(p_next)
    below.append(p_bottom)
    return tuple(above), tuple(below)


def pressures_from_inputs(p_cyl: float, p_scav: float,
                          p_land: Sequence[float]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Pressures above and below each ring from given land pressures.

    Parameters
    ----------
    p_cyl : float
        Cylinder pressure above the top ring (absolute). [Pa]
    p_scav : float
        Scavenge pressure below the last ring (absolute). [Pa]
    p_land : sequence of float
        The N - 1 pressures between consecutive rings, top land first
        (absolute). [Pa]

    Returns
    -------
    (p_above, p_below) : tuple of tuple of float
        ``p_above = (p_cyl, *p_land)``, ``p_below = (*p_land, p_scav)``. [Pa]

    Raises
    ------
    InputError
        If a pressure is not finite or negative.

    Notes
    -----
    No ordering is imposed: a land pressure above the cylinder pressure
    (reverse blow-by late in the expansion) is legal.
    """
    p_top = _pressure("p_cyl", p_cyl)
    p_bottom = _pressure("p_scav", p_scav)
    lands = tuple(_pressure(f"p_land[{k}]", p) for k, p in enumerate(p_land))
    return (p_top, *lands), (*lands, p_bottom)

