"""The run's clock: communication points, revolutions, the load profile's abscissa, the end.

Shared by the master and its head process (:mod:`twin.headproc`), so that both
count steps, evaluate the load profile and stop at exactly the same
communication point.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import ScenarioError
from .scenario import Scenario

__all__ = ["RunClock", "step_ns_of"]


def step_ns_of(scenario: Scenario, values: dict) -> int:
    """The fixed communication step [ns]: as given, or ``step_deg`` at the crank speed after initialisation."""
    run = scenario.run
    if run.step_ns is not None:
        return run.step_ns
    omega = abs(values[str(run.crank_speed)])
    if not omega > 0.0:
        raise ScenarioError(f"{scenario.file}: key 'run.step_deg': {run.crank_speed} is {omega} rad/s after "
                            f"initialisation (the engine is not turning: is its initial load 0?); a step in "
                            f"crank degrees needs a turning engine, give run.step_s for a stopped one")
    return max(1, round(run.step_angle / omega * 1e9))


@dataclass(frozen=True)
class RunClock:
    """Step n runs from ``t_n = start + n h`` to ``t_n+1`` (integer nanoseconds).

    Parameters
    ----------
    scenario : Scenario
    theta0 : float
        Crank angle after initialisation. [rad]
    step_ns : int
        Communication step h. [ns]
    max_steps : int
        Steps after which a run of ``cycles`` revolutions is declared stuck.
    """

    scenario: Scenario
    theta0: float
    step_ns: int
    max_steps: int

    @classmethod
    def start(cls, scenario: Scenario, values: dict) -> "RunClock":
        """The clock of a run whose initial values are ``values``."""
        run = scenario.run
        step_ns = step_ns_of(scenario, values)
        if run.duration_ns is not None:
            max_steps = -(-run.duration_ns // step_ns)
        else:
            omega = abs(values[str(run.crank_speed)]) or 1e-3
            max_steps = int(20 * run.cycles * 2 * math.pi / (omega * step_ns * 1e-9)) + 100
        return cls(scenario, values[str(run.crank_angle)], step_ns, max_steps)

    def expected_steps(self, values: dict) -> int:
        """About how many steps the run takes: exact for a duration, at the initial speed for cycles."""
        run = self.scenario.run
        if run.duration_ns is not None:
            return self.max_steps
        omega = abs(values[str(run.crank_speed)])
        return math.ceil(run.cycles * 2 * math.pi / (omega * self.step_ns * 1e-9)) if omega > 0 else self.max_steps

    def t_ns(self, n: int) -> int:
        return self.scenario.run.start_ns + n * self.step_ns

    def interval(self, n: int) -> tuple[float, float]:
        """(t, h) of step n in seconds, as libcosim computes them (t = ns / 1e9, h = t_next - t),
        so that Jacobi runs agree bit for bit."""
        t = self.t_ns(n) / 1e9
        return t, self.t_ns(n + 1) / 1e9 - t

    def cycles(self, values: dict) -> float:
        """Revolutions since the start, ``|theta - theta0| / 2 pi``."""
        return abs(values[str(self.scenario.run.crank_angle)] - self.theta0) / (2.0 * math.pi)

    def load(self, n: int, values: dict) -> float:
        """The load set point over step n, from the profile at its start (time or revolutions)."""
        scenario = self.scenario
        if scenario.load.basis == "time":
            x = (self.t_ns(n) - scenario.run.start_ns) / 1e9
        else:
            x = self.cycles(values)
        return scenario.load.value(x)

    def done(self, n: int, values: dict) -> bool:
        """Whether the run ends at communication point n (values: the state there).

        Raises
        ------
        ScenarioError
            ``cycles`` revolutions not reached after ``max_steps`` steps.
        """
        run = self.scenario.run
        if run.duration_ns is not None:
            return n >= self.max_steps
        # stop at the communication point nearest to the requested number of revolutions
        h = self.step_ns / 1e9
        half_step = 0.5 * abs(values[str(run.crank_speed)]) * h / (2.0 * math.pi)
        if self.cycles(values) + half_step >= run.cycles:
            return True
        if n >= self.max_steps:
            raise ScenarioError(f"{self.scenario.file}: key 'run.cycles': only {self.cycles(values):.3f} "
                                f"revolutions after {n} steps; is the engine turning?")
        return False
