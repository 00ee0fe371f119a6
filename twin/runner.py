"""One twin run from a scenario: resolve, observe, record, step (``twin run``, bench, sweeps).

:class:`TwinRun` keeps the per-cycle rows of a run also when it fails, so that
the command line can show what was simulated before the error;
:func:`run_scenario` is the one-call form.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from .cycles import CycleObserver
from .errors import RecordingError, ScenarioError
from .master import Master, RunResult
from .mcapio import recording_problem
from .observers import Observer, ProgressObserver
from .recorder import McapRecorder
from .scenario import Scenario
from .system import System, resolve

__all__ = ["RunReport", "TwinRun", "run_scenario", "check_output", "recording_problem", "StepLimit",
           "MAX_STEPS",
           "DEFAULT_SCENARIO", "REPO"]

REPO = Path(__file__).resolve().parents[1]
#: The scenario ``twin run`` uses without an argument.
DEFAULT_SCENARIO = REPO / "models" / "scenario_default.toml"


@dataclass(frozen=True)
class RunReport:
    """A finished run: the result counters, the per-cycle rows and the file written."""

    system: System
    result: RunResult
    cycles: list[dict]
    path: Path | None
    bytes_written: int
    writer_cpu_s: float | None = None   # CPU time of the MCAP writer process [s] (None: none ran)


def check_output(path: Path, overwrite: bool) -> None:
    """Refuse an output file that exists (unless ``overwrite`` and it is an MCAP recording), is a folder,
    or cannot be created.

    Raises
    ------
    RecordingError
        Naming the file and what to do.
    """
    from .files import writable_folder_problem

    path = Path(path)
    if path.is_dir():
        raise RecordingError(f"{path}: is a directory; give an .mcap file name (--out)")
    if path.exists() or path.is_symlink():
        if not overwrite:
            raise RecordingError(f"{path}: exists (an earlier run?); pass --force to overwrite it, or --out NEW.mcap")
        problem = recording_problem(path)
        if problem:
            raise RecordingError(f"{path}: exists and is not an MCAP recording ({problem}); --force replaces only "
                                 "a recording: give another --out, or remove the file yourself")
    problem = writable_folder_problem(path.parent)
    if problem:
        raise RecordingError(f"{path}: cannot create it: {problem}")


#: Runs estimated to take more steps than this are refused unless the caller raises the limit
#: (``twin run --max-steps``): at the default scenario's ~1-2 ms of wall time a step, 20 million
#: steps are 6-11 hours (2,000 cycles at 1 deg are 720,000 steps).
MAX_STEPS = 20_000_000


class StepLimit:
    """Observer that refuses, before the first step, a run estimated to take more than ``max_steps`` steps.

    The estimate is the clock's (:attr:`twin.observers.RunInfo.expected_steps`: exact for a duration,
    at the initial speed for cycles). ``max_steps`` 0: no limit.
    """

    def __init__(self, max_steps: int = MAX_STEPS):
        self.max_steps = int(max_steps)

    def wants(self, system: System):
        return []

    def start(self, info) -> None:
        n = info.expected_steps
        if self.max_steps and n is not None and n > self.max_steps:
            run = info.system.scenario.run
            key = "run.step_deg" if run.step_angle is not None else "run.step_s"
            raise ScenarioError(
                f"{info.system.scenario.file}: key '{key}': the run would take about {n:.3g} "
                f"steps of {info.step_ns * 1e-9:.3g} s, more than the limit of {self.max_steps:.3g}; choose a "
                f"larger step or a shorter run, or pass --max-steps {n} to run it anyway")

    def step(self, n: int, t_ns: int, values) -> None:
        pass

    def finish(self, outcome) -> None:
        pass


class TwinRun:
    """A scenario made ready to run: resolved against its FMUs, observers chosen.

    Parameters
    ----------
    scenario : Scenario
        A loaded scenario (see :func:`twin.scenario.load_scenario`).
    record : bool
        Write the MCAP file ``scenario.record.path``.
    progress : bool
        Show a tqdm progress bar on stderr.
    observers : sequence of Observer
        More observers, called after the built-in ones.
    max_steps : int
        Refuse a run estimated above this many steps (:class:`StepLimit`; 0: no limit).

    Raises
    ------
    ScenarioError
        The scenario does not fit its FMUs (from :func:`twin.system.resolve`).
    """

    def __init__(self, scenario: Scenario, record: bool = True, progress: bool = False,
                 observers: Sequence[Observer] = (), max_steps: int = MAX_STEPS):
        self.system = resolve(scenario)
        self.cycles = CycleObserver()
        chain: list[Observer] = [StepLimit(max_steps), self.cycles]
        self.recorder = McapRecorder(scenario.record.path, self.cycles) if record else None
        if self.recorder is not None:
            chain.append(self.recorder)
        chain.extend(observers)
        if progress:
            chain.append(ProgressObserver())
        self._chain = chain

    @property
    def recording(self) -> Path | None:
        """The MCAP file, once the recording has started (None before, or without recording)."""
        return self.recorder.path if self.recorder is not None and self.recorder.started else None

    def run(self) -> RunReport:
        """Step the run to its end.

        Raises
        ------
        FMUError, ScenarioError, RecordingError, KeyboardInterrupt
            After the recording has been finished; :attr:`cycles` keeps the rows so far.
        """
        result = Master(self.system, self._chain).run()
        r = self.recorder
        return RunReport(system=self.system, result=result, cycles=list(self.cycles.rows),
                         path=r.path if r else None, bytes_written=r.bytes_written if r else 0,
                         writer_cpu_s=r.writer_cpu_s if r else None)


def run_scenario(scenario: Scenario, record: bool = True, progress: bool = False,
                 observers: Sequence[Observer] = ()) -> RunReport:
    """Run ``scenario``; record to ``scenario.record.path`` if ``record`` (see :class:`TwinRun`)."""
    return TwinRun(scenario, record=record, progress=progress, observers=observers).run()
