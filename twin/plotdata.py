"""What the replay plots show, gathered in one pass over a recording (a consumer of :func:`twin.replaypass.replay_pass`).

:class:`PlotData` keeps, per ring, the film and the friction force against
crank angle, the pack's friction force, the liner film, the oil consumed and
drained per stroke and the ring pack's oil volumes over the run, each as a
bounded aggregate of :mod:`twin.aggregates`; the per-cycle rows come from
:class:`twin.replaypass.CycleRows`. The initial state (the first sample) is
not a step's result and is left out of the curves.
"""
from __future__ import annotations

import math

from .aggregates import TWO_PI, AngleCurves, CrankClock, Decimated, LinerFilm, StrokeBook
from .mcapio import RunIndex
from .replay import film_field, ring_topics

__all__ = ["PlotData", "BALANCE_FIELDS", "gather"]

#: The ring pack's oil volumes the oil balance shows (those the recording has). [m3]
BALANCE_FIELDS = ("V_injected", "V_supplied", "V_consumed", "V_evaporated", "V_drained", "V_liner", "V_acc_total",
                  "V_under_rings")


class PlotData:
    """The aggregates of one recording (see the module docstring)."""

    topics = None      # every topic: the rings are known only once the file's channels are read

    def __init__(self, index: RunIndex):
        self.index = index
        self._ready = False

    def _setup(self) -> None:
        """The per-ring aggregates, once the channels are known (they come before the first message)."""
        index = self.index
        scenario = index.metadata.get("scenario", {})
        self._ready = True
        self.step_ns = int(scenario.get("step_ns", "0") or 0)
        self.clock = CrankClock(self.step_ns, scenario.get("algorithm") == "jacobi")
        self.rings = [k for k, _ in ring_topics(index)]
        self._ring_of = {topic: k for k, topic in ring_topics(index)}
        self.film = film_field(index, ring_topics(index)[0][1]) if self.rings else "h_min"
        self.films = {k: AngleCurves() for k in self.rings}
        self.ring_friction = {k: AngleCurves() for k in self.rings}
        self.pack_friction = AngleCurves()
        self.liner = LinerFilm()
        self.consumed, self.drained = StrokeBook(), StrokeBook()
        topics = index.topics()
        pack = index.fields("/ringpack/pack")
        self.balance_fields = tuple(f for f in BALANCE_FIELDS if f in pack)
        self.balance = Decimated()
        self.has_engine = "/engine" in topics
        self.has_pack = "/ringpack/pack" in topics
        self.has_liner = "/liner/film" in topics
        self.liner_every = (index.channel("/liner/film").metadata.get("every", "?") if self.has_liner else "?")

    def add(self, topic: str, t_ns: int, m: dict) -> None:
        if not self._ready:
            self._setup()
        nan = math.nan
        if topic == "/engine":
            self.clock.engine(t_ns, m.get("crank_angle", nan), m.get("crank_speed", nan))
            return
        theta = self.clock.angle(t_ns)
        initial = self.clock.first is not None and t_ns == self.clock.first[0]
        if topic == "/ringpack/pack":
            self.consumed.add(theta, m.get("V_consumed", nan))
            self.drained.add(theta, m.get("V_drained", nan))
            if math.isfinite(theta):
                self.balance.add((theta / TWO_PI,) + tuple(m.get(f, nan) for f in self.balance_fields))
            if not initial:
                self.pack_friction.add(theta, m.get("F_fric", nan))
        elif topic in self._ring_of:
            if not initial:
                k = self._ring_of[topic]
                self.films[k].add(theta, m.get(self.film, nan))
                self.ring_friction[k].add(theta, m.get("F_fric", nan))
        elif topic == "/liner/film" and "h" in m and "y" in m:
            self.liner.add(theta, t_ns * 1e-9, m["y"], m["h"])

    def finish(self) -> None:
        if not self._ready:
            self._setup()
        for curves in (*self.films.values(), *self.ring_friction.values(), self.pack_friction):
            curves.finish()
        self.liner.finish()


def gather(path, limits=None, progress: bool = False):
    """One pass over the recording ``path``: (its index, :class:`PlotData`, its ``/cycle`` rows)."""
    from pathlib import Path

    from .mcapio import ReadLimits
    from .replaypass import CycleRows, replay_pass

    index = RunIndex(path=Path(path))
    data, rows = PlotData(index), CycleRows()
    replay_pass(path, [data, rows], limits or ReadLimits(), progress=progress, index=index)
    return index, data, rows.rows
