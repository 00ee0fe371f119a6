"""A stage: FMU instances of a system that one process steps together.

The master steps its FMUs as one stage, or (pipelined, :mod:`twin.headproc`)
as two: the head in a child process one step ahead, the tail in the master's
process. A stage makes exactly the FMI calls for its FMUs that the whole
system would make for them, in the same order, so a pipelined run gives the
same numbers as a single-process one.

Every step it sets each FMU's connected inputs in one write (skipped when no
value changed: an FMU input keeps its value until set), and reads what the
connections and the observers need, each group of variables at its own rate,
in one call per FMI type.
"""
from __future__ import annotations

from typing import Sequence

from .errors import FMUError
from .fmu import FmuInstance, ReadPlan, WritePlan
from .scenario import VarRef
from .system import System

__all__ = ["Stage"]


class Stage:
    """The FMU instances ``names`` of ``system``, instantiated by :meth:`open`.

    Parameters
    ----------
    system : System
        The resolved system.
    names : sequence of str
        Instances of this stage (any order; they step in ``run.order`` and are
        initialised in the order of the scenario file, as the whole system is).
    wanted : dict
        ``{every: set of VarRef}``: what to read every ``every`` steps (the
        connections' sources at 1, plus what the observers want).
    """

    def __init__(self, system: System, names: Sequence[str], wanted: dict[int, set[VarRef]]):
        scenario = system.scenario
        self.system = system
        mine = set(names)
        self.init_order = [spec.name for spec in scenario.fmus if spec.name in mine]
        self.order = [name for name in scenario.run.order if name in mine]
        self.jacobi = scenario.run.algorithm == "jacobi"
        self.wanted = wanted
        self.fmus: dict[str, FmuInstance] = {}
        self._written: dict[str, list] = {}   # the last row written to each FMU's inputs
        self.retries = 0   # discarded steps solved again as two half steps

    # -- lifecycle ------------------------------------------------------------------
    def open(self) -> None:
        """Instantiate the FMUs (fmpy) and build the read and write plans."""
        for name in self.init_order:
            self.fmus[name] = FmuInstance(self.system.fmus[name])
        self._build_plans()

    def close(self) -> None:
        """Terminate and free every instance (never raises)."""
        for inst in self.fmus.values():
            inst.close()

    def _build_plans(self) -> None:
        sys_ = self.system
        run = sys_.scenario.run
        order = list(run.order)
        always = self.wanted.get(1, set())
        self._groups = []   # (every, {instance: ReadPlan}); a decimated group skips what is read anyway
        for every in sorted(self.wanted):
            refs = self.wanted[every] if every == 1 else self.wanted[every] - always
            plans = {}
            for name, inst in self.fmus.items():
                vs = [inst.info.variables[r.variable] for r in sorted(refs, key=str) if r.instance == name]
                if vs:
                    plans[name] = ReadPlan(vs, prefix=f"{name}.")
            if plans:
                self._groups.append((every, plans))
        # One write per FMU and step: its connected inputs and its share of the load profile. A source
        # is taken from this step's values if it is known when the FMU is set ("load"; in Gauss-Seidel
        # also the outputs of the FMUs before it in run.order), else from the previous communication point.
        targets: dict[str, list] = {name: [] for name in self.fmus}   # (input, source key, known this step)
        for conn in sys_.connections:
            name = conn.target.instance
            if name not in targets:
                continue
            if conn.source is None:
                targets[name].append((conn.target, "load", True))
            else:
                fresh = not self.jacobi and conn.source.instance in order[:order.index(name)]
                targets[name].append((conn.target, str(conn.source), fresh))
        self._inputs = {name: (WritePlan([sys_.variable(t) for t, _, _ in rows]),
                               [(key, fresh) for _, key, fresh in rows])
                        for name, rows in targets.items() if rows}
        self._load_plans = {name: WritePlan([sys_.variable(t) for t, key, _ in rows if key == "load"])
                            for name, rows in targets.items() if any(key == "load" for _, key, _ in rows)}

    # -- values ---------------------------------------------------------------------
    def _read(self, name: str, n: int, values: dict) -> None:
        inst = self.fmus[name]
        for every, plans in self._groups:
            plan = plans.get(name)
            if plan is not None and n % every == 0:
                inst.read(plan, values)

    def _set_inputs(self, name: str, new: dict, old: dict) -> None:
        """Set the inputs of ``name``: sources known this step from ``new``, the others from ``old``."""
        if name in self._inputs:
            plan, sources = self._inputs[name]
            row = [new[k] if fresh else old[k] for k, fresh in sources]
            if row != self._written.get(name):
                self.fmus[name].write(plan, row)
                self._written[name] = row

    # -- initialisation (libcosim's fixed-step algorithm) ---------------------------------
    def initialise(self, rounds: Sequence[dict], known: dict) -> tuple[dict, list[dict]]:
        """Initialise this stage's FMUs as the whole system's initialisation would.

        Parameters and start values, the initial load, ``setupExperiment``,
        ``enterInitializationMode``; then one round per FMU of the system: read every FMU, then
        set every FMU; ``exitInitializationMode``; a last read and set.

        Parameters
        ----------
        rounds : sequence of dict
            One per round: what the other stages (the head) read in that round ({} without them).
        known : dict
            The other stages' values after their initialisation.

        Returns
        -------
        values : dict
            The values after initialisation (``load``, ``time``, ``known`` and this stage's reads).
        read : list of dict
            What each round read (for a later stage).
        """
        scenario = self.system.scenario
        t0 = scenario.run.start_ns / 1e9
        load = scenario.load.value(0.0)
        values: dict = {"load": load, "time": t0}
        for spec in scenario.fmus:
            if spec.name in self.fmus:
                self.fmus[spec.name].set_values(dict(spec.parameters))
        for name, plan in self._load_plans.items():   # before the first read; other inputs keep their starts
            self.fmus[name].write(plan, [load] * plan.n)
        for name in self.init_order:
            self.fmus[name].setup(t0)
        for name in self.init_order:
            self.fmus[name].enter_initialization()
        read = []
        for other in rounds:
            current = dict(values)
            current.update(other)
            self._init_round(current)
            read.append(current)
        values.update(known)
        for name in self.init_order:
            self.fmus[name].exit_initialization()
        self._init_round(values)
        return values, read

    def _init_round(self, current: dict) -> None:
        """Read every FMU into ``current``, then set every FMU from it."""
        for name in self.init_order:
            self._read(name, 0, current)
        for name in self.init_order:
            self._set_inputs(name, current, current)

    def parameters(self) -> dict[str, object]:
        """``{"Instance.parameter": value}`` after initialisation: parameters, calculated parameters, constants."""
        out = {}
        for name, inst in self.fmus.items():
            names = [v.name for v in inst.info.fixed_variables()]
            for k, v in inst.get_values(names).items():
                out[f"{name}.{k}"] = v
        return out

    # -- stepping -------------------------------------------------------------------
    def step(self, n: int, t: float, h: float, new: dict, old: dict) -> None:
        """Step n from ``t`` over ``h`` [s]; read the results into ``new`` (``old``: the values at t).

        ``new`` holds the load of the step and, in Gauss-Seidel, whatever stages before this one
        produced in this step.
        """
        if self.jacobi:
            for name in self.order:
                self._set_inputs(name, new, old)
            for name in self.order:
                self._do_step(name, t, h)
            for name in self.order:
                self._read(name, n + 1, new)
        else:
            for name in self.order:
                self._set_inputs(name, new, old)
                self._do_step(name, t, h)
                self._read(name, n + 1, new)

    def _do_step(self, name: str, t: float, h: float) -> None:
        """``fmi2DoStep``; a discarded step is retried once as two half steps, and the retry logged.

        FMI 2.0 lets an FMU refuse a step with ``fmi2Discard`` (RingPack.fmu does so only when its
        own retries fail) and leave its state at the step's start, as RingPack.fmu documents. The
        master then steps it over ``h/2`` twice with the same inputs, except that inputs fed from
        the run's crank angle (``run.crank_angle``) start the second half advanced by
        ``crank_speed * h/2`` (the clock's own rule). The FMU's message and the master's note go
        to ``/log``; a second failure raises the first one's error with the retry's outcome.
        """
        inst = self.fmus[name]
        try:
            inst.do_step(t, h)
            return
        except FMUError as exc:
            if exc.status != "discard":
                raise
            first = exc
        half = 0.5 * h
        inst.log_note("warning", f"master: {name} discarded the step at t = {t:.9g} s; retrying it as two "
                                 f"half steps of {half:.9g} s")
        try:
            inst.do_step(t, half)
            self._advance_clock_inputs(name, half)
            inst.do_step(t + half, half)
        except FMUError as exc:
            raise FMUError(first.instance, first.function, first.status, first.time,
                           first.messages + (f"master: the retry as two half steps failed too: "
                                             f"{'; '.join(exc.messages) or exc.status}",)) from None
        self.retries += 1
        inst.log_note("warning", f"master: {name} solved the step at t = {t:.9g} s as two half steps")

    def _advance_clock_inputs(self, name: str, dt: float) -> None:
        """Advance the inputs of ``name`` fed by the run's crank angle by ``crank_speed * dt`` [rad]."""
        if name not in self._inputs:
            return
        run = self.system.scenario.run
        plan, sources = self._inputs[name]
        row = list(self._written[name])
        keys = [key for key, _ in sources]
        speed_key, angle_key = str(run.crank_speed), str(run.crank_angle)
        if angle_key not in keys or speed_key not in keys:
            return
        speed = row[keys.index(speed_key)]
        for i, key in enumerate(keys):
            if key == angle_key:
                row[i] += speed * dt
        self.fmus[name].write(plan, row)
        self._written[name] = row

    def new_messages(self) -> list[tuple[str, list]]:
        """``[(instance, messages)]`` the FMUs logged since the last call (only those with any)."""
        return [(name, inst.new_messages()) for name, inst in self.fmus.items() if inst.has_new_messages()]

    def dostep_s(self) -> dict[str, float]:
        """Wall time spent in each FMU's ``fmi2DoStep`` so far. [s]"""
        return {name: inst.dostep_s for name, inst in self.fmus.items()}
