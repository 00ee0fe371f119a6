"""Engine load profile: an initial load followed by steps and ramps.

The profile is data (the ``[load]`` table of a scenario). Its abscissa is
either simulation time [s] or engine revolutions (cycles) since the run start;
the master evaluates it at the start of every communication step and holds the
value over the step.
"""
from __future__ import annotations

from dataclasses import dataclass

from .tomlkeys import Table

__all__ = ["LoadChange", "LoadProfile", "BASES", "parse_load"]

#: Legal abscissas of a load profile.
BASES = ("cycles", "time")


@dataclass(frozen=True)
class LoadChange:
    """A change of the load set point.

    Parameters
    ----------
    at : float
        Where the change starts, in the profile's basis. [cycles] or [s]
    to : float
        Load after the change. [-]
    ramp : float
        Length of the linear ramp, in the basis; 0 is a step. [cycles] or [s]
    """

    at: float
    to: float
    ramp: float = 0.0


@dataclass(frozen=True)
class LoadProfile:
    """Piecewise-linear engine load as a function of time or cycles.

    Parameters
    ----------
    basis : str
        ``"cycles"`` (engine revolutions since the start) or ``"time"`` [s].
    initial : float
        Load before the first change. [-]
    changes : tuple of LoadChange
        Changes in increasing ``at``; a change starts from whatever load the
        profile has reached at its ``at`` (so a ramp cut short by the next
        change continues from where it was).

    Notes
    -----
    With changes :math:`(a_i, L_i, r_i)` and :math:`L_0` the initial load,

    .. math:: L(x) = L_{i-1}^* + (L_i - L_{i-1}^*) \\min(1, (x - a_i)/r_i)
              \\quad a_i \\le x < a_{i+1},

    where :math:`L_{i-1}^* = L(a_i^-)`; a step (:math:`r_i = 0`) jumps at
    :math:`x = a_i` (the new value holds from :math:`a_i` on).
    """

    basis: str
    initial: float
    changes: tuple[LoadChange, ...] = ()

    def value(self, x: float) -> float:
        """Load at abscissa ``x`` (time [s] or cycles, per ``basis``). [-]"""
        load = self.initial
        for change in self.changes:
            if x < change.at:
                break
            if change.ramp <= 0.0:
                load = change.to
            else:
                frac = min(1.0, (x - change.at) / change.ramp)
                load = load + (change.to - load) * frac
        return load

    def breakpoints(self) -> tuple[tuple[float, float], ...]:
        """(abscissa, load) corners of the profile, for plots and exports."""
        points = [(0.0, self.initial)]
        for change in self.changes:
            before = self.value(change.at - 1e-12 * max(1.0, abs(change.at))) if change.at > 0 else self.initial
            points.append((change.at, before))
            end = change.at + change.ramp
            points.append((end, self.value(end)))
        return tuple(points)


def parse_load(table: Table) -> LoadProfile:
    """Read the ``[load]`` table of a scenario.

    Parameters
    ----------
    table : Table
        The ``[load]`` table: ``basis``, ``initial`` and ``[[load.change]]``
        entries with ``at``, ``to`` and optional ``ramp``.
    """
    basis = table.str("basis", "cycles", choices=BASES)
    initial = table.float("initial", minimum=0.0, maximum=1.2)
    changes = []
    last_end = 0.0
    for entry in table.tables("change"):
        change = LoadChange(
            at=entry.float("at", minimum=0.0),
            to=entry.float("to", minimum=0.0, maximum=1.2),
            ramp=entry.float("ramp", 0.0, minimum=0.0),
        )
        entry.finish()
        if change.at < last_end:
            raise entry.error("at", f"changes must be in time order and not overlap a previous ramp "
                                    f"(previous change ends at {last_end:g}), got {change.at:g}")
        last_end = change.at + change.ramp
        changes.append(change)
    table.finish()
    return LoadProfile(basis=basis, initial=initial, changes=tuple(changes))
