"""Scenario files: the system (FMUs, connections, logged channels) as data.

A scenario TOML in ``models/`` says which FMUs take part and with which
parameters, how their variables are connected, what the load profile is, how
the master steps, and what gets recorded. :func:`load_scenario` reads and
checks the file on its own (types, ranges, unknown keys);
:func:`twin.system.resolve` then checks it against the built FMUs'
``modelDescription.xml`` (variables exist, causalities and types fit).
Every error names the file and the key.

File paths inside a scenario are relative to the scenario file. String
parameters written as ``{ path = "..." }`` are such paths too; they reach the
FMU as absolute paths.
"""
from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

from ringpack.filelimits import read_text

from .errors import ScenarioError
from .loadprofile import LoadProfile, parse_load
from .tomlkeys import Table

__all__ = ["VarRef", "Connection", "GridSpec", "ChannelSpec", "FmuSpec", "RunSpec", "RecordSpec",
           "SummarySpec", "Scenario", "load_scenario", "with_overrides", "ALGORITHMS", "LOAD_SOURCE",
           "LOG_TIMES", "MAX_CYCLES", "MAX_DURATION_S"]

#: Coupling algorithms of the master: sequential (Gauss-Seidel) or parallel (Jacobi).
ALGORITHMS = ("gauss-seidel", "jacobi")
#: Name of the load-profile signal as a connection source.
LOAD_SOURCE = "load"
COMPRESSIONS = ("zstd", "lz4", "none")
#: What an MCAP ``log_time`` counts: simulation time since the run start, or that plus the wall-clock start.
LOG_TIMES = ("simulation", "wall")
#: Longest run a scenario may ask for: 1e6 engine revolutions (about 135 h of engine time at
#: 123 rpm) or 1e6 s; beyond that a run is a mistake, not a study.
MAX_CYCLES = 1e6
MAX_DURATION_S = 1e6
#: Largest scenario file read. [bytes]
MAX_SCENARIO_BYTES = 1 << 20


@dataclass(frozen=True)
class VarRef:
    """``Instance.variable``; the variable name may itself contain dots."""

    instance: str
    variable: str

    def __str__(self) -> str:
        return f"{self.instance}.{self.variable}"


@dataclass(frozen=True)
class Connection:
    """One edge: ``source`` output (or the load profile) to ``target`` input."""

    source: VarRef | None  # None: the load profile
    target: VarRef
    key: str               # where it was written, for error messages


@dataclass(frozen=True)
class GridSpec:
    """An array field of a channel also published as a ``foxglove.Grid`` (an image in Foxglove's 3D panel).

    One column of cells, one cell per array element, placed along the channel's
    ``positions`` array (equally spaced, e.g. liner heights below TDC [m]),
    deepest first, so that the top of the image is the top of the liner.
    """

    topic: str
    field: str       # the array shown
    positions: str   # the array of the cells' centres [m]
    frame_id: str
    key: str


@dataclass(frozen=True)
class ChannelSpec:
    """One MCAP topic (or a family ``/ringpack/ring{k}``) before expansion.

    ``variables`` are scalar fields; a ``{k}`` in the topic and the names runs
    over the rings the FMU has; the field name drops a leading ``name[{k}].``.
    ``optional`` are more scalar fields, recorded if the FMU has them (outputs a
    newer FMU adds). ``arrays`` maps a field name to a template with ``[*]``
    (``liner.h[*]``), recorded as one JSON array. ``every`` decimates the
    channel (steps).
    """

    topic: str
    instance: str
    variables: tuple[str, ...]
    arrays: tuple[tuple[str, str], ...]
    every: int
    key: str
    optional: tuple[str, ...] = ()
    grid: GridSpec | None = None


@dataclass(frozen=True)
class FmuSpec:
    """One FMU instance: its file and the parameter values to set."""

    name: str
    path: Path
    parameters: tuple[tuple[str, object], ...]
    key: str
    set_by_command: tuple[str, ...] = ()   # parameters given on the command line (named so in errors)
    path_parameters: tuple[str, ...] = ()  # string parameters given as { path = ... } (files, checked)
    option: str = "--set"                  # the command-line option that gave them (--set, --param)

    def parameter_key(self, name: str) -> str:
        """Where parameter ``name`` was given: ``fmu.Engine.parameters.x`` or ``--set Engine.x``."""
        if name in self.set_by_command:
            return f"{self.option} {self.name}.{name}"
        return f"{self.key}.parameters.{name}"


@dataclass(frozen=True)
class RunSpec:
    """How the master steps.

    ``step_ns`` is the communication step when given in seconds; when it is
    given as a crank angle (``step_angle`` [rad]) the master converts it once,
    with the crank speed after initialisation, into a fixed integer number of
    nanoseconds. The run ends after ``cycles`` engine revolutions or
    ``duration_ns``.
    """

    start_ns: int
    step_ns: int | None
    step_angle: float | None
    cycles: float | None
    duration_ns: int | None
    algorithm: str
    order: tuple[str, ...]
    crank_angle: VarRef
    crank_speed: VarRef
    pipeline: bool = True   # run the FMUs the last ones do not feed in a second process (twin.headproc)


@dataclass(frozen=True)
class RecordSpec:
    """MCAP output: file, chunking, compression; flush after every cycle; what ``log_time`` counts."""

    path: Path
    chunk_bytes: int
    compression: str
    flush_each_cycle: bool
    log_time: str = "simulation"   # or "wall": simulation time + the wall-clock start (Unix epoch)


@dataclass(frozen=True)
class SummarySpec:
    """Which instances play engine, lubricator and ring pack in the per-cycle summary."""

    engine: str
    lubricator: str
    ringpack: str
    oil_density: float | None       # [kg/m3]
    oil_density_from: VarRef | None


@dataclass(frozen=True)
class Scenario:
    """A whole scenario file, checked on its own (not yet against the FMUs)."""

    name: str
    description: str
    file: Path
    text: str
    fmus: tuple[FmuSpec, ...]
    connections: tuple[Connection, ...]
    channels: tuple[ChannelSpec, ...]
    run: RunSpec
    load: LoadProfile
    record: RecordSpec
    summary: SummarySpec

    def fmu(self, name: str) -> FmuSpec:
        for spec in self.fmus:
            if spec.name == name:
                return spec
        raise KeyError(name)


def _read_text(file: Path) -> str:
    """The scenario's text: a regular file (a device or FIFO never ends) of at most MAX_SCENARIO_BYTES."""
    if file.is_dir():
        raise ScenarioError(f"{file}: is a directory, not a scenario file")
    try:
        return read_text(file, MAX_SCENARIO_BYTES)
    except OSError as exc:
        raise ScenarioError(f"{file}: cannot read scenario file ({exc.strerror})") from None
    except ValueError as exc:
        reason = str(exc)
        if reason == "not a regular file":
            raise ScenarioError(f"{file}: cannot read scenario file (not a regular file)") from None
        raise ScenarioError(f"{file}: scenario file {'is ' if reason.startswith('not ') else ''}{reason}") from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and check a scenario file.

    Parameters
    ----------
    path : str or Path
        The scenario TOML.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Missing/unknown keys, wrong types or values out of range; the message
        names the file and the key.
    """
    from .scenario_parse import (parse_channels, parse_connections, parse_fmus, parse_record, parse_run,
                                 parse_summary)

    file = Path(path)
    text = _read_text(file)
    try:
        data = tomllib.loads(text)
    except ValueError as exc:   # TOMLDecodeError, or an integer of more than 4300 digits
        raise ScenarioError(f"{file}: not valid TOML: {str(exc)[:300]}") from None
    except RecursionError:
        raise ScenarioError(f"{file}: not valid TOML: arrays or tables nested too deeply") from None
    root = Table(data, file)
    head = root.table("scenario")
    name = head.str("name")
    if not re.match(r"^[A-Za-z0-9_.-]+$", name):
        raise head.error("name", f"must be a file-name-safe word (letters, digits, _ . -), got {name!r}")
    description = head.str("description", "")
    head.finish()
    base = file.resolve().parent
    fmus = parse_fmus(root, base)
    instances = {spec.name for spec in fmus}
    scenario = Scenario(
        name=name, description=description, file=file.resolve(), text=text, fmus=fmus,
        connections=parse_connections(root, instances),
        channels=parse_channels(root, instances),
        run=parse_run(root, instances),
        load=parse_load(root.table("load")),
        record=parse_record(root, name),
        summary=parse_summary(root, instances),
    )
    root.finish()
    return scenario


def with_overrides(scenario: Scenario, parameters: dict[str, dict[str, object]] | None = None,
                   fmu_dir: Path | None = None, cycles: float | None = None,
                   record_path: Path | None = None, algorithm: str | None = None,
                   pipeline: bool | None = None, log_time: str | None = None, option: str = "--set") -> Scenario:
    """A copy of ``scenario`` with parameters, FMU folder, length or output replaced.

    Parameters
    ----------
    parameters : dict, optional
        ``{instance: {parameter: value}}`` set on top of the file's values.
    fmu_dir : Path, optional
        Folder holding the built FMUs (the file names stay those of the scenario).
    cycles : float, optional
        New run length in engine revolutions. [-]
    record_path : Path, optional
        New MCAP file.
    algorithm : str, optional
        ``"gauss-seidel"`` or ``"jacobi"``.
    pipeline : bool, optional
        Whether the master may step the head FMUs in a second process.
    log_time : str, optional
        ``"simulation"`` or ``"wall"`` (see :class:`RecordSpec`).
    option : str
        The command-line option that gave ``parameters`` (named in errors).

    Raises
    ------
    ScenarioError
        An unknown instance, a non-finite parameter value, a run length that is
        not a finite number in (0, 1e6]; the message names the option.
    """
    from dataclasses import replace

    fmus = []
    for spec in scenario.fmus:
        given = (parameters or {}).get(spec.name, {})
        for name, value in given.items():
            if isinstance(value, float) and not math.isfinite(value):
                raise ScenarioError(f"{option} {spec.name}.{name}: must be finite, got {value!r}")
        params = dict(spec.parameters)
        params.update(given)
        path = spec.path if fmu_dir is None else Path(fmu_dir).resolve() / spec.path.name
        fmus.append(replace(spec, parameters=tuple(params.items()), path=path, option=option if given else spec.option,
                            set_by_command=tuple(dict.fromkeys(spec.set_by_command + tuple(given)))))
    unknown = set(parameters or {}) - {spec.name for spec in scenario.fmus}
    if unknown:
        raise ScenarioError(f"{scenario.file}: parameter override for unknown FMU instance "
                            f"{sorted(unknown)[0]!r}")
    run = scenario.run
    if cycles is not None:
        if not (isinstance(cycles, (int, float)) and math.isfinite(cycles) and 0 < cycles <= MAX_CYCLES):
            raise ScenarioError(f"--cycles: must be a finite number of engine revolutions > 0 and "
                                f"<= {MAX_CYCLES:g}, got {cycles!r}")
        run = replace(run, cycles=float(cycles), duration_ns=None)
    if algorithm is not None:
        if algorithm not in ALGORITHMS:
            raise ScenarioError(f"algorithm must be one of {ALGORITHMS}, got {algorithm!r}")
        run = replace(run, algorithm=algorithm)
    if pipeline is not None:
        run = replace(run, pipeline=bool(pipeline))
    record = scenario.record if record_path is None else replace(scenario.record, path=Path(record_path))
    if log_time is not None:
        if log_time not in LOG_TIMES:
            raise ScenarioError(f"--log-time: must be one of {', '.join(LOG_TIMES)}, got {log_time!r}")
        record = replace(record, log_time=log_time)
    return replace(scenario, fmus=tuple(fmus), run=run, record=record)

