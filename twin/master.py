"""The co-simulation master: fixed communication step, integer-nanosecond time.

Contract
--------
- Time is an integer number of nanoseconds, ``t_n = t_0 + n h`` (never a
  running float sum); the FMUs get ``t_n / 1e9`` and ``t_n+1 / 1e9 - t_n / 1e9`` (as libcosim computes
  them, so the sum of the steps an FMU sees telescopes to the elapsed time).
- The step ``h`` is fixed for the run. Given in crank degrees it is converted
  once, with the crank speed after initialisation: ``h = step / |omega_0|``
  rounded to whole nanoseconds (so after a load change the step in degrees
  follows the speed).
- Initialisation follows libcosim's fixed-step algorithm so that the Jacobi
  order reproduces it: set parameters and start values, ``setupExperiment``,
  ``enterInitializationMode``, as many rounds of "read outputs, set connected
  inputs" as there are FMUs, ``exitInitializationMode``, one more transfer.
- Step n (from ``t_n`` to ``t_n+1``), with ``load = profile(x_n)`` evaluated
  at the start of the step (``x`` = time or revolutions since the start):

  * ``"gauss-seidel"`` (default): FMUs step one after the other in
    ``run.order``; each first receives the newest values of its sources (so
    the Lubricator and the RingPack see the Engine at ``t_n+1``, the
    RingPack sees the ``q_inj`` the Lubricator delivered over the same step,
    and the lubricator's and ring pack's injected volumes agree at every
    step). The downstream FMUs therefore run one communication step ahead of
    a zero-order hold of the engine state; replay corrects its crank-angle
    axis for that (see :mod:`twin.replay`).
  * ``"jacobi"``: all FMUs step from inputs set after the previous step,
    then all outputs are transferred, as libcosim does.

- Pipelined (``run.pipeline``, the default): when nothing flows back from the
  last FMUs of ``run.order`` to the first ones (the ring pack feeds neither the
  engine nor the lubricator), the first ones run in a child process ahead of
  the rest (:mod:`twin.headproc`), on the second core. Every FMU receives the
  same FMI calls with the same values as in one process, so the results are
  identical; only the wall time changes. Systems that cannot be split, and
  runs inside daemon processes (which have no children), step in one process.
- Observers are called with the initial state (n = 0) and after every step;
  ``finish`` is always called, also on an FMU error and on Ctrl-C (SIGINT and
  SIGTERM only set a stop flag while the run owns the main thread, so the FMUs
  are never interrupted half-way through a step).
"""
from __future__ import annotations

import multiprocessing
import signal
import threading
import time
from dataclasses import dataclass
from typing import Sequence

from .clock import RunClock
from .errors import FMUError
from .headproc import HeadProcess, head_steps, split
from .observers import Observer, Outcome, RunInfo
from .scenario import VarRef
from .stage import Stage
from .system import System

__all__ = ["Master", "RunResult", "run_system"]


@dataclass(frozen=True)
class RunResult:
    """What a finished run reports (effort counters; no values)."""

    outcome: Outcome
    step_ns: int
    steps: int
    wall_s: float
    init_s: float        # part of wall_s spent loading and initialising the FMUs and starting the observers
    dostep_s: dict[str, float]
    revolutions: float   # engine revolutions simulated, |theta_end - theta_0| / (2 pi)
    pipelined: bool = False   # the head FMUs ran in a second process


class _StopFlag:
    def __init__(self):
        self.reason = ""

    def __call__(self, signum, _frame):
        if self.reason:            # second signal: give up immediately
            raise KeyboardInterrupt
        self.reason = "interrupted (SIGINT)" if signum == signal.SIGINT else f"stopped by signal {signum}"


class Master:
    """Steps a resolved system and feeds observers.

    Parameters
    ----------
    system : System
        From :func:`twin.system.resolve`.
    observers : sequence of Observer
        Called in this order.
    pipeline : bool, optional
        Override the scenario's ``run.pipeline``.
    """

    def __init__(self, system: System, observers: Sequence[Observer] = (), pipeline: bool | None = None):
        self.system = system
        self.observers = list(observers)
        self.scenario = system.scenario
        self.pipeline = self.scenario.run.pipeline if pipeline is None else bool(pipeline)

    def _wanted(self) -> dict[int, set[VarRef]]:
        """``{every: variables}`` to read: the clock and the connections' sources every step, plus the observers'."""
        wanted = self._wanted_by(self.system.fmus)
        for obs in self.observers:
            for ref, every in obs.wants(self.system):
                wanted.setdefault(int(every), set()).add(ref)
        return wanted

    def _split(self):
        if not self.pipeline or multiprocessing.current_process().daemon:   # daemons have no children
            return None
        return split(self.system)

    # -- run --------------------------------------------------------------------
    def run(self) -> RunResult:
        """Initialise, step to the end, finish observers; re-raise errors afterwards."""
        scenario, run = self.scenario, self.scenario.run
        outcome = Outcome(status="failed", message="not started")
        stop = _StopFlag()
        handlers = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                handlers[sig] = signal.signal(sig, stop)
        wall0 = time.perf_counter()
        init_s = 0.0
        n, t_ns, step_ns = 0, run.start_ns, 0
        started: list[Observer] = []
        error: BaseException | None = None
        wanted = self._wanted()
        parts = self._split()
        head = None
        local = Stage(self.system, [s.name for s in scenario.fmus] if parts is None else parts[1], wanted)
        values: dict = {}
        clock = None
        try:
            if parts is not None:
                head = HeadProcess(self.system, parts[0], wanted, rounds=len(scenario.fmus))
            local.open()
            values, parameters, clock = self._initialise(local, head)
            step_ns = clock.step_ns
            info = RunInfo(system=self.system, start_ns=run.start_ns, step_ns=step_ns, parameters=parameters,
                           guids={k: f.guid for k, f in self.system.fmus.items()},
                           algorithm=run.algorithm, order=tuple(run.order), pipelined=head is not None,
                           expected_steps=clock.expected_steps(values))
            for obs in self.observers:
                obs.start(info)
                started.append(obs)
            init_s = time.perf_counter() - wall0
            for obs in self.observers:
                obs.step(0, t_ns, values)
            self._forward(t_ns, local, head)
            if head is not None:
                head.go()
            while True:
                if stop.reason:
                    raise KeyboardInterrupt
                if head is None:
                    if clock.done(n, values):
                        break
                    new, told = {"load": clock.load(n, values)}, ()
                else:
                    item = head.next_step()   # the head's values at t_n+1 (raises the head's error of step n)
                    if item is None:
                        break
                    new, told = item
                t, h = clock.interval(n)
                local.step(n, t, h, new, values)
                n += 1
                t_ns = clock.t_ns(n)
                new["time"] = t_ns / 1e9
                values = new
                for obs in self.observers:
                    obs.step(n, t_ns, values)
                self._forward(t_ns, local, head, told)
            outcome = Outcome(status="completed")
        except FMUError as exc:
            outcome, error = Outcome(status="failed", message=str(exc)), exc
        except KeyboardInterrupt as exc:
            outcome, error = Outcome(status="interrupted", message=stop.reason or "interrupted (SIGINT)"), exc
        except BaseException as exc:
            outcome, error = Outcome(status="failed", message=f"{type(exc).__name__}: {exc}"), exc
        finally:
            for sig, old in handlers.items():
                signal.signal(sig, old)
            if head is not None:
                head.close()
            outcome.steps, outcome.end_ns = n, t_ns
            outcome.wall_s = time.perf_counter() - wall0
            outcome.init_s = init_s
            outcome.dostep_s = {**(head.dostep_s if head is not None else {}), **local.dostep_s()}
            self._forward(t_ns, local, head, observers=started)
            for obs in started:
                try:
                    obs.finish(outcome)
                except Exception as exc:   # one broken observer must not keep the others from finishing
                    error = error or exc
            local.close()
        if error is not None:
            raise error
        return RunResult(outcome=outcome, step_ns=step_ns, steps=n, wall_s=outcome.wall_s, init_s=init_s,
                         dostep_s=outcome.dostep_s, revolutions=clock.cycles(values) if clock else 0.0,
                         pipelined=head is not None)

    def initial_state(self) -> tuple[dict, int]:
        """Instantiate and initialise the FMUs in this process; return (values at the start, step [ns]); free them."""
        stage = Stage(self.system, [s.name for s in self.scenario.fmus], self._wanted())
        try:
            stage.open()
            values, _, clock = self._initialise(stage, None)
            return values, clock.step_ns
        finally:
            stage.close()

    def end_ns(self) -> int | None:
        """The communication point [ns] at which the run ends, found by stepping only the FMUs that hold
        the clock (the pipelined head: the engine and the lubricator, fast); None if the system has
        no such part (something flows back to the clock's FMU)."""
        parts = split(self.system)
        if parts is None:
            return None
        stage = Stage(self.system, parts[0], self._wanted_by(parts[0]))
        try:
            stage.open()
            values, _ = stage.initialise([{}] * len(self.scenario.fmus), {})
            clock = RunClock.start(self.scenario, values)
            n = 0
            for n, _ in head_steps(stage, clock, values):
                pass
            return clock.t_ns(n)
        finally:
            stage.close()

    def _wanted_by(self, names) -> dict[int, set[VarRef]]:
        """What the FMUs ``names`` must read every step for the run to go on: the clock and the connections."""
        run = self.scenario.run
        refs = {run.crank_angle, run.crank_speed}
        refs.update(c.source for c in self.system.connections if c.source is not None and c.source.instance in names)
        return {1: refs}

    def _forward(self, t_ns: int, local: Stage, head: HeadProcess | None, told=(),
                 observers: Sequence[Observer] | None = None) -> None:
        """Pass what the FMUs logged since the last call (``told``: the head's, of this step) to observers."""
        batches = list(told)
        if head is not None and head.messages:
            batches.extend(head.messages)
            head.messages.clear()
        batches.extend(local.new_messages())
        for name, messages in batches:
            for obs in (self.observers if observers is None else observers):
                take = getattr(obs, "fmu_messages", None)
                if take is not None:
                    take(t_ns, name, messages)

    def _initialise(self, local: Stage, head: HeadProcess | None) -> tuple[dict, dict, RunClock]:
        """libcosim's fixed-step initialisation (:meth:`twin.stage.Stage.initialise`); the head's share runs
        in its process, and each of the local stage's rounds sees what the head read in the same round."""
        if head is None:
            per_round, known, parameters = [{}] * len(self.scenario.fmus), {}, {}
        else:
            per_round, known, parameters = head.initial()
        values, _ = local.initialise(per_round, known)
        parameters.update(local.parameters())
        return values, parameters, RunClock.start(self.scenario, values)


def run_system(system: System, observers: Sequence[Observer] = ()) -> RunResult:
    """Run ``system`` with ``observers``; see :class:`Master`."""
    return Master(system, observers).run()
