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

- Observers are called with the initial state (n = 0) and after every step;
  ``finish`` is always called, also on an FMU error and on Ctrl-C (SIGINT and
  SIGTERM only set a stop flag while the run owns the main thread, so the FMUs
  are never interrupted half-way through a step).
"""
from __future__ import annotations

import math
import signal
import threading
import time
from dataclasses import dataclass
from typing import Sequence

from .errors import FMUError, ScenarioError
from .fmu import FmuInstance, ReadPlan, WritePlan
from .observers import Observer, Outcome, RunInfo
from .scenario import VarRef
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
    """

    def __init__(self, system: System, observers: Sequence[Observer] = ()):
        self.system = system
        self.observers = list(observers)
        self.scenario = system.scenario
        self.fmus: dict[str, FmuInstance] = {}

    # -- plans ------------------------------------------------------------------
    def _build_plans(self) -> None:
        sys_, run = self.system, self.scenario.run
        wanted: dict[int, set[VarRef]] = {1: {run.crank_angle, run.crank_speed}}
        order = list(run.order)
        jacobi = run.algorithm == "jacobi"
        targets: dict[str, list] = {name: [] for name in self.fmus}   # (input, source key, known this step)
        for conn in sys_.connections:
            name = conn.target.instance
            if conn.source is None:
                targets[name].append((conn.target, "load", True))
            else:
                fresh = not jacobi and conn.source.instance in order[:order.index(name)]
                targets[name].append((conn.target, str(conn.source), fresh))
                wanted[1].add(conn.source)
        for obs in self.observers:
            for ref, every in obs.wants(sys_):
                wanted.setdefault(int(every), set()).add(ref)
        always = wanted[1]
        self._groups = []   # (every, {instance: ReadPlan}); a decimated group skips what is read anyway
        for every in sorted(wanted):
            refs = wanted[every] if every == 1 else wanted[every] - always
            plans = {}
            for name, inst in self.fmus.items():
                vs = [inst.info.variables[r.variable] for r in sorted(refs, key=str) if r.instance == name]
                if vs:
                    plans[name] = ReadPlan(vs, prefix=f"{name}.")
            if plans:
                self._groups.append((every, plans))
        # One write per FMU and step: its connected inputs and its share of the load profile. Each
        # source is taken from this step's values if it is already known when the FMU is set
        # ("load"; in Gauss-Seidel also the outputs of the FMUs before it in run.order), else from
        # the previous communication point.
        self._inputs = {name: (WritePlan([sys_.variable(t) for t, _, _ in rows]),
                               [(key, fresh) for _, key, fresh in rows])
                        for name, rows in targets.items() if rows}
        self._written: dict[str, list] = {}   # the last row written to each FMU's inputs
        self._load_plans = {name: WritePlan([sys_.variable(t) for t, key, _ in rows if key == "load"])
                            for name, rows in targets.items() if any(key == "load" for _, key, _ in rows)}

    def _read(self, name: str, n: int, values: dict) -> None:
        inst = self.fmus[name]
        for every, plans in self._groups:
            plan = plans.get(name)
            if plan is not None and n % every == 0:
                inst.read(plan, values)

    def _set_inputs(self, name: str, new: dict, old: dict) -> None:
        """Set the inputs of ``name``: sources known this step from ``new``, the others from ``old``.

        Skipped when none changed since the last write (an FMU input keeps its value until set):
        an engine at constant load is not told its load again every step.
        """
        if name in self._inputs:
            plan, sources = self._inputs[name]
            row = [new[k] if fresh else old[k] for k, fresh in sources]
            if row != self._written.get(name):
                self.fmus[name].write(plan, row)
                self._written[name] = row

    def _cycles(self, values: dict) -> float:
        return abs(values[self._angle_key] - self._theta0) / (2.0 * math.pi)

    def _abscissa(self, t_ns: int, values: dict) -> float:
        if self.scenario.load.basis == "time":
            return (t_ns - self.scenario.run.start_ns) / 1e9
        return self._cycles(values)

    # -- run --------------------------------------------------------------------
    def run(self) -> RunResult:
        """Initialise, step to the end, finish observers; re-raise errors afterwards."""
        scenario, run = self.scenario, self.scenario.run
        order = list(run.order)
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
        try:
            for spec in scenario.fmus:
                self.fmus[spec.name] = FmuInstance(self.system.fmus[spec.name])
            self._build_plans()
            self._angle_key = str(run.crank_angle)
            values = self._initialise()
            self._theta0 = values[self._angle_key]
            step_ns = self._step_ns(values)
            info = RunInfo(system=self.system, start_ns=run.start_ns, step_ns=step_ns,
                           parameters=self._parameters(), guids={k: f.info.guid for k, f in self.fmus.items()},
                           algorithm=run.algorithm, order=tuple(order))
            for obs in self.observers:
                obs.start(info)
                started.append(obs)
            init_s = time.perf_counter() - wall0
            for obs in self.observers:
                obs.step(0, t_ns, values)
            max_steps = self._max_steps(step_ns, values)
            self._h = step_ns / 1e9
            jacobi = run.algorithm == "jacobi"
            while not self._done(n, max_steps, values):
                if stop.reason:
                    raise KeyboardInterrupt
                if n >= max_steps:
                    raise ScenarioError(f"{scenario.file}: key 'run.cycles': only {self._cycles(values):.3f} "
                                        f"revolutions after {n} steps; is the engine turning?")
                # as libcosim: t = ns / 1e9 and h = t_next - t in doubles, so that Jacobi runs agree bit for bit
                t = t_ns / 1e9
                h = (run.start_ns + (n + 1) * step_ns) / 1e9 - t
                load = scenario.load.value(self._abscissa(t_ns, values))
                new = {"load": load}
                if jacobi:
                    for name in order:
                        self._set_inputs(name, new, values)
                    for name in order:
                        self.fmus[name].do_step(t, h)
                    for name in order:
                        self._read(name, n + 1, new)
                else:
                    for name in order:
                        self._set_inputs(name, new, values)
                        self.fmus[name].do_step(t, h)
                        self._read(name, n + 1, new)
                n += 1
                t_ns = run.start_ns + n * step_ns
                new["time"] = t_ns / 1e9
                values = new
                for obs in self.observers:
                    obs.step(n, t_ns, values)
                self._forward_messages(t_ns)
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
            outcome.steps, outcome.end_ns = n, t_ns
            outcome.wall_s = time.perf_counter() - wall0
            outcome.init_s = init_s
            outcome.dostep_s = {k: f.dostep_s for k, f in self.fmus.items()}
            self._forward_messages(t_ns, started)
            for obs in started:
                try:
                    obs.finish(outcome)
                except Exception as exc:   # one broken observer must not keep the others from finishing
                    error = error or exc
            for inst in self.fmus.values():
                inst.close()
        if error is not None:
            raise error
        return RunResult(outcome=outcome, step_ns=step_ns, steps=n, wall_s=outcome.wall_s, init_s=init_s,
                         dostep_s=outcome.dostep_s, revolutions=self._cycles(values))

    def initial_state(self) -> tuple[dict, int]:
        """Instantiate and initialise the FMUs; return (values at the start, step [ns]); free them."""
        try:
            for spec in self.scenario.fmus:
                self.fmus[spec.name] = FmuInstance(self.system.fmus[spec.name])
            self._build_plans()
            self._angle_key = str(self.scenario.run.crank_angle)
            values = self._initialise()
            return values, self._step_ns(values)
        finally:
            for inst in self.fmus.values():
                inst.close()
            self.fmus = {}

    def _forward_messages(self, t_ns: int, observers: Sequence[Observer] | None = None) -> None:
        """Pass what the FMUs logged since the last call to observers that take it."""
        for name, inst in self.fmus.items():
            if inst.has_new_messages():
                messages = inst.new_messages()
                for obs in (self.observers if observers is None else observers):
                    take = getattr(obs, "fmu_messages", None)
                    if take is not None:
                        take(t_ns, name, messages)

    def _initialise(self) -> dict:
        scenario = self.scenario
        t0 = scenario.run.start_ns / 1e9
        load = scenario.load.value(0.0)
        values: dict = {"load": load, "time": t0}
        for spec in scenario.fmus:
            self.fmus[spec.name].set_values(dict(spec.parameters))
        for name, plan in self._load_plans.items():   # before the first read; other inputs keep their starts
            self.fmus[name].write(plan, [load] * plan.n)
        for inst in self.fmus.values():
            inst.setup(t0)
        for inst in self.fmus.values():
            inst.enter_initialization()
        for _ in range(len(self.fmus)):          # as libcosim: one round per FMU
            current = dict(values)
            for name in self.fmus:
                self._read(name, 0, current)
            for name in self.fmus:
                self._set_inputs(name, current, current)
        for inst in self.fmus.values():
            inst.exit_initialization()
        for name in self.fmus:
            self._read(name, 0, values)
        for name in self.fmus:
            self._set_inputs(name, values, values)
        return values

    def _step_ns(self, values: dict) -> int:
        run = self.scenario.run
        if run.step_ns is not None:
            return run.step_ns
        omega = abs(values[str(run.crank_speed)])
        if not omega > 0.0:
            raise ScenarioError(f"{self.scenario.file}: key 'run.step_deg': the crank speed after "
                                f"initialisation is {omega} rad/s; give run.step_s for a stopped engine")
        return max(1, round(run.step_angle / omega * 1e9))

    def _max_steps(self, step_ns: int, values: dict) -> int:
        run = self.scenario.run
        if run.duration_ns is not None:
            return -(-run.duration_ns // step_ns)
        omega = abs(values[str(run.crank_speed)]) or 1e-3
        return int(20 * run.cycles * 2 * math.pi / (omega * step_ns * 1e-9)) + 100

    def _done(self, n: int, max_steps: int, values: dict) -> bool:
        run = self.scenario.run
        if run.duration_ns is not None:
            return n >= max_steps
        # stop at the communication point nearest to the requested number of revolutions
        half_step = 0.5 * abs(values[str(run.crank_speed)]) * self._h / (2.0 * math.pi)
        return self._cycles(values) + half_step >= run.cycles

    def _parameters(self) -> dict[str, object]:
        out = {}
        for name, inst in self.fmus.items():
            names = [v.name for v in inst.info.parameters()]
            for k, v in inst.get_values(names).items():
                out[f"{name}.{k}"] = v
        return out


def run_system(system: System, observers: Sequence[Observer] = ()) -> RunResult:
    """Run ``system`` with ``observers``; see :class:`Master`."""
    return Master(system, observers).run()
