"""One twin run from a scenario: resolve, observe, record, step (``twin run``, bench, sweeps)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from .cycles import CycleObserver
from .master import Master, RunResult
from .observers import Observer, ProgressObserver
from .recorder import McapRecorder
from .scenario import Scenario
from .system import System, resolve

__all__ = ["RunReport", "run_scenario", "DEFAULT_SCENARIO", "REPO"]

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


def run_scenario(scenario: Scenario, record: bool = True, progress: bool = False,
                 observers: Sequence[Observer] = ()) -> RunReport:
    """Run ``scenario``; record to ``scenario.record.path`` if ``record``.

    Parameters
    ----------
    scenario : Scenario
        A loaded scenario (see :func:`twin.scenario.load_scenario`).
    record : bool
        Write the MCAP file.
    progress : bool
        Show a tqdm progress bar on stderr.
    observers : sequence of Observer
        More observers, called after the built-in ones.

    Raises
    ------
    ScenarioError, FMUError, KeyboardInterrupt
        After the recording has been finished.
    """
    system = resolve(scenario)
    cycles = CycleObserver()
    chain: list[Observer] = [cycles]
    recorder = None
    if record:
        recorder = McapRecorder(scenario.record.path, cycles)
        chain.append(recorder)
    chain.extend(observers)
    if progress:
        chain.append(ProgressObserver())
    result = Master(system, chain).run()
    return RunReport(system=system, result=result, cycles=list(cycles.rows),
                     path=recorder.path if recorder else None,
                     bytes_written=recorder.bytes_written if recorder else 0)
