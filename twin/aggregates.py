"""Per-cycle aggregates of a recorded run, built message by message in one pass (``twin replay --plot``).

Nothing here holds every message: each aggregate keeps what its plot shows,
bounded whatever the run's length --

* :class:`AngleCurves`: one field against crank angle, each whole cycle
  binned to :data:`BINS` bins; the curves of at most :data:`KEPT_CYCLES`
  cycles spread evenly over the run (every cycle, every 2nd, every 4th, ...),
  the last whole cycle, and the envelope (smallest and largest value per bin)
  over every whole cycle;
* :class:`LinerFilm`: the liner film averaged over each cycle at every liner
  height (pairs of columns merged beyond :data:`MAX_COLUMNS`), and the last
  :data:`WINDOW_CYCLES` cycles time-resolved (at most :data:`WINDOW_SAMPLES`
  samples a cycle);
* :class:`StrokeBook`: each step's increment of a cumulative counter booked
  to the stroke its crank angle is in (the bars add up to the run's total);
* :class:`Decimated`: samples of a few numbers, every k-th kept (k doubling
  so that at most :data:`MAX_POINTS` stay), and the last one.

The crank angle of a ring-pack sample comes from :class:`CrankClock` (the
coupling contract, see :mod:`twin.replay`). Bookkeeping only: no physics.
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

__all__ = ["BINS", "KEPT_CYCLES", "MAX_COLUMNS", "WINDOW_CYCLES", "WINDOW_SAMPLES", "MAX_POINTS", "CrankClock",
           "AngleCurves", "LinerFilm", "StrokeBook", "Decimated"]

TWO_PI = 2.0 * math.pi
#: Crank-angle bins per revolution of an :class:`AngleCurves` (0.5 deg).
BINS = 720
#: Whole cycles whose curves are kept, spread evenly over the run.
KEPT_CYCLES = 24
#: Columns (cycles, or groups of cycles) of the per-cycle liner map.
MAX_COLUMNS = 500
#: Cycles of the time-resolved liner window (the whole run when it is this short).
WINDOW_CYCLES = 12
#: Liner samples kept per cycle of the window.
WINDOW_SAMPLES = 360
#: Points of a :class:`Decimated` series.
MAX_POINTS = 2000
#: A cycle is whole when its samples span this share of a revolution.
WHOLE = 0.97


class CrankClock:
    """Crank angle [rad, continuous] at which a ring-pack sample logged at ``t`` [ns] holds.

    Under Gauss-Seidel the ring pack ran from the Engine's outputs at ``t``
    (``theta + omega h``), under Jacobi from those at ``t - h``; the first
    sample (the initial state) gets the Engine's initial angle; NaN when the
    Engine's sample is not there. The last ``keep`` Engine samples are kept.
    """

    def __init__(self, step_ns: int, jacobi: bool, keep: int = 4):
        self.step_ns, self.jacobi, self.keep = int(step_ns), bool(jacobi), keep
        self._h = self.step_ns * 1e-9
        self._recent: dict[int, tuple[float, float]] = {}
        self._order: deque[int] = deque()
        self.first: tuple[int, float] | None = None

    def engine(self, t: int, theta: float, omega: float) -> None:
        """Record the Engine's crank angle [rad] and speed [rad/s] at ``t`` [ns] (the last few are kept)."""
        if self.first is None:
            self.first = (t, theta)
        self._recent[t] = (theta, omega)
        self._order.append(t)
        while len(self._order) > self.keep:
            self._recent.pop(self._order.popleft(), None)

    def angle(self, t: int) -> float:
        if self.first is not None and t == self.first[0]:
            return self.first[1]
        got = self._recent.get(t - self.step_ns if self.jacobi else t)
        return got[0] + got[1] * self._h if got is not None else math.nan


def _cycle(theta: float) -> int:
    return int(math.floor(theta / TWO_PI))


class _Cycle:
    """Bins of the cycle being filled."""

    def __init__(self, number: int, bins: int):
        self.number = number
        self.sums = np.zeros(bins)
        self.counts = np.zeros(bins, dtype=np.int64)
        self.lo, self.hi = math.inf, -math.inf

    def add(self, theta: float, value: float) -> None:
        within = theta - TWO_PI * self.number
        b = min(int(within / TWO_PI * len(self.sums)), len(self.sums) - 1)
        self.sums[b] += value
        self.counts[b] += 1
        self.lo, self.hi = min(self.lo, theta), max(self.hi, theta)

    def whole(self) -> bool:
        return self.hi - self.lo > WHOLE * TWO_PI

    def curve(self) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.counts > 0, self.sums / np.maximum(self.counts, 1), np.nan)


class AngleCurves:
    """One field against crank angle, per whole cycle (see the module docstring)."""

    def __init__(self, bins: int = BINS, kept: int = KEPT_CYCLES):
        self.bins, self.max_kept = bins, kept
        self.kept: dict[int, np.ndarray] = {}
        self.stride = 1
        self.last: tuple[int, np.ndarray] | None = None
        self.lo = np.full(bins, np.nan)
        self.hi = np.full(bins, np.nan)
        self.whole = 0
        self._now: _Cycle | None = None

    @property
    def angles_deg(self) -> np.ndarray:
        """Bin centres [deg], 0 = TDC."""
        return (np.arange(self.bins) + 0.5) * 360.0 / self.bins

    def add(self, theta: float, value: float) -> None:
        if not (math.isfinite(theta) and math.isfinite(value)):
            return
        c = _cycle(theta)
        if self._now is None or c != self._now.number:
            self._close()
            self._now = _Cycle(c, self.bins)
        self._now.add(theta, value)

    def _close(self) -> None:
        now, self._now = self._now, None
        if now is None or not now.whole():
            return
        curve = now.curve()
        self.whole += 1
        self.last = (now.number, curve)
        self.lo, self.hi = np.fmin(self.lo, curve), np.fmax(self.hi, curve)
        if now.number % self.stride == 0:
            self.kept[now.number] = curve
        while len(self.kept) > self.max_kept:
            self.stride *= 2
            self.kept = {c: v for c, v in self.kept.items() if c % self.stride == 0}

    def finish(self) -> None:
        self._close()


class LinerFilm:
    """The liner film per cycle and over the last cycles (see the module docstring)."""

    def __init__(self, max_columns: int = MAX_COLUMNS, window_cycles: int = WINDOW_CYCLES,
                 window_samples: int = WINDOW_SAMPLES):
        self.max_columns, self.window_samples = max_columns, window_samples
        self.y: np.ndarray | None = None
        self.columns: list[list] = []          # [first cycle, last cycle, mean film, samples]
        self.window: deque[list] = deque(maxlen=window_cycles)   # per cycle: [cycle, stride, [(t, h)]]
        self.samples = 0
        self._c: int | None = None
        self._sum: np.ndarray | None = None
        self._n: np.ndarray | None = None

    def add(self, theta: float, t_s: float, y, h) -> None:
        if not math.isfinite(theta):
            return
        h = np.asarray(h, dtype=float)
        if self.y is None:
            self.y = np.asarray(y, dtype=float)
        if h.shape != self.y.shape:
            return
        self.samples += 1
        c = _cycle(theta)
        if c != self._c:
            self._close()
            self._c, self._sum, self._n = c, np.zeros_like(h), np.zeros(h.shape, dtype=np.int64)
            self.window.append([c, 1, []])
        finite = np.isfinite(h)
        self._sum += np.where(finite, h, 0.0)
        self._n += finite
        cycle = self.window[-1]
        cycle[2].append((t_s, h))
        if len(cycle[2]) > self.window_samples:      # keep every other sample from now on
            cycle[1] *= 2
            cycle[2] = cycle[2][::2]

    def _close(self) -> None:
        if self._c is None:
            return
        with np.errstate(invalid="ignore"):
            mean = np.where(self._n > 0, self._sum / np.maximum(self._n, 1), np.nan)
        self.columns.append([self._c, self._c, mean, int(self._n.max(initial=0))])
        if len(self.columns) > self.max_columns:
            merged = []
            for a, b in zip(self.columns[0::2], self.columns[1::2]):
                w = a[3] + b[3]
                mean = (a[2] * a[3] + b[2] * b[3]) / w if w else a[2]
                merged.append([a[0], b[1], mean, w])
            if len(self.columns) % 2:
                merged.append(self.columns[-1])
            self.columns = merged
        self._c = None

    def finish(self) -> None:
        self._close()

    @property
    def cycles_per_column(self) -> int:
        return max((c[1] - c[0] + 1 for c in self.columns), default=1)


class StrokeBook:
    """Each increment of a cumulative counter booked to its stroke: ``sums[stroke]`` (2 strokes a cycle, even =
    downstroke)."""

    def __init__(self):
        self.sums: dict[int, float] = {}
        self._last: float | None = None

    def add(self, theta: float, value: float) -> None:
        if not (math.isfinite(theta) and math.isfinite(value)):
            return
        stroke = int(math.floor(theta / math.pi))
        d = 0.0 if self._last is None else value - self._last
        self._last = value
        self.sums[stroke] = self.sums.get(stroke, 0.0) + d


class Decimated:
    """Samples ``(x, values...)``: every k-th kept, k doubling so that at most ``max_points`` stay; and the last."""

    def __init__(self, max_points: int = MAX_POINTS):
        self.max_points = max_points
        self.points: list[tuple] = []
        self.last: tuple | None = None
        self.first: tuple | None = None
        self._k, self._n = 1, 0

    def add(self, point: tuple) -> None:
        if self.first is None:
            self.first = point
        self.last = point
        if self._n % self._k == 0:
            self.points.append(point)
            if len(self.points) > self.max_points:
                self.points = self.points[::2]
                self._k *= 2
        self._n += 1

    def array(self) -> np.ndarray:
        """The kept points and the last one, as rows of a 2-D array."""
        rows = list(self.points)
        if self.last is not None and (not rows or rows[-1] is not self.last):
            rows.append(self.last)
        return np.array(rows, dtype=float)
