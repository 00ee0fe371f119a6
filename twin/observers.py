"""Observers: what the master calls after initialisation, after every step and at the end.

An observer says which variables it needs and how often
(:meth:`Observer.wants`); the master reads exactly the union of those (plus
what the connections need) from the FMUs, so a decimated channel costs nothing
on the steps it skips. ``values`` passed to :meth:`Observer.step` maps
``"Instance.variable"`` to the value read at that step, plus ``"load"`` (the
load set point held over the step that just ended) and ``"time"`` [s].
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Protocol

import numpy as np

from .scenario import VarRef
from .system import System

__all__ = ["RunInfo", "Outcome", "Observer", "MemoryObserver", "ProgressObserver"]


@dataclass(frozen=True)
class RunInfo:
    """What is known once the FMUs are initialised."""

    system: System
    start_ns: int
    step_ns: int
    parameters: dict[str, object]   # "Instance.name" -> value after initialisation
    guids: dict[str, str]
    algorithm: str
    order: tuple[str, ...]
    pipelined: bool = False   # the FMUs ahead of the last ones stepped in a second process
    expected_steps: int | None = None   # about how many steps the run takes (at the initial speed)


@dataclass
class Outcome:
    """How a run ended.

    ``status`` is ``"completed"``, ``"failed"`` (an FMU error; ``message`` has
    the FMU's own words) or ``"interrupted"`` (Ctrl-C).
    """

    status: str
    message: str = ""
    steps: int = 0
    end_ns: int = 0
    wall_s: float = 0.0
    init_s: float = 0.0     # of wall_s: loading and initialising the FMUs, starting the observers
    dostep_s: dict[str, float] = field(default_factory=dict)


class Observer(Protocol):
    """The interface the master calls."""

    def wants(self, system: System) -> Iterable[tuple[VarRef, int]]:
        """(variable, every n steps) pairs this observer reads."""

    def start(self, info: RunInfo) -> None:
        """Called once, after initialisation, before the initial state is passed to :meth:`step`."""

    def step(self, n: int, t_ns: int, values: dict[str, float]) -> None:
        """Called with the state at ``t_ns`` (n = 0 is the initial state)."""

    def finish(self, outcome: Outcome) -> None:
        """Called exactly once, whatever happened (also after errors and Ctrl-C)."""


class MemoryObserver:
    """Keeps every value it is offered, in memory (for tests and sweeps).

    Parameters
    ----------
    variables : iterable of VarRef, optional
        What to keep every step; default: every variable of every channel,
        at the channel's own rate.
    """

    def __init__(self, variables: Iterable[VarRef] | None = None):
        self._requested = None if variables is None else tuple(variables)
        self.time_ns: list[int] = []
        self.steps: list[int] = []
        self.data: dict[str, list[tuple[int, float]]] = {}
        self.info: RunInfo | None = None
        self.outcome: Outcome | None = None

    def wants(self, system: System) -> Iterable[tuple[VarRef, int]]:
        if self._requested is not None:
            return [(ref, 1) for ref in self._requested]
        wanted = []
        for channel in system.channels:
            for f in channel.fields:
                wanted.extend((VarRef(channel.instance, v), channel.every) for v in f.variables)
        return wanted

    def start(self, info: RunInfo) -> None:
        self.info = info

    def step(self, n: int, t_ns: int, values: dict[str, float]) -> None:
        self.steps.append(n)
        self.time_ns.append(t_ns)
        for key, value in values.items():
            self.data.setdefault(key, []).append((t_ns, value))

    def finish(self, outcome: Outcome) -> None:
        self.outcome = outcome

    def series(self, key: str) -> tuple[np.ndarray, np.ndarray]:
        """(log times [ns], values) of ``"Instance.variable"`` (or ``"load"``)."""
        pairs = self.data.get(key, [])
        return (np.array([p[0] for p in pairs], dtype=np.int64),
                np.array([p[1] for p in pairs], dtype=float))


class ProgressObserver:
    """A tqdm progress bar in engine cycles (or simulated seconds)."""

    def __init__(self, disable: bool = False):
        self.disable = disable
        self._bar = None
        self._theta0 = 0.0
        self._shown = 0.0

    def wants(self, system: System) -> Iterable[tuple[VarRef, int]]:
        self._angle = str(system.scenario.run.crank_angle)
        return [(system.scenario.run.crank_angle, 1)]

    def start(self, info: RunInfo) -> None:
        from tqdm import tqdm

        run = info.system.scenario.run
        self._cycles = run.cycles
        self._start = info.start_ns
        total = run.cycles if run.cycles is not None else run.duration_ns * 1e-9
        unit = "cycle" if run.cycles is not None else "s"
        self._bar = tqdm(total=total, unit=unit, disable=self.disable, leave=True,
                         desc=info.system.scenario.name, bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} "
                         "{unit} [{elapsed}<{remaining}, {rate_fmt}]")

    def step(self, n: int, t_ns: int, values: dict[str, float]) -> None:
        if n == 0:
            self._theta0 = values[self._angle]
            return
        if self._cycles is not None:
            done = abs(values[self._angle] - self._theta0) / (2.0 * math.pi)
        else:
            done = (t_ns - self._start) * 1e-9
        done = min(done, self._bar.total)
        if done - self._shown >= 0.01 * self._bar.total or done >= self._bar.total:
            self._bar.update(done - self._shown)
            self._shown = done

    def finish(self, outcome: Outcome) -> None:
        if self._bar is not None:
            self._bar.close()
