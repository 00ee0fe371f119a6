"""MCAP recorder: an observer writing every channel of a run to one ``.mcap`` file.

- JSON messages, one jsonschema per kind of channel (Foxglove reads both);
  ``log_time`` = ``publish_time`` = simulation time in ns since the run start.
- Topics: the scenario's channels (``/engine``, ``/lubricator``,
  ``/ringpack/pack``, ``/ringpack/ring<k>``, ``/liner/film`` decimated), the
  per-cycle summary ``/cycle`` and ``/log`` (FMU warnings and errors and the
  run outcome, as ``foxglove.Log``).
- A channel whose scenario entry has a ``grid`` also publishes its array as a
  ``foxglove.Grid`` (``/liner/grid``), see :mod:`twin.foxglove`.
- Fields that cannot change during the run (parameters, calculated
  parameters: the liner heights of a newer RingPack) are read once, after
  initialisation, and recorded once, in the channel's metadata
  (``constants``); :func:`twin.mcapio.read_run` puts them back into every
  message.
- Metadata records ``scenario``, ``parameters``, ``fmus``, ``versions``,
  ``recording`` (wall-clock start, what ``log_time`` counts) at the start and
  ``outcome`` at the end; the scenario file (and any file a path parameter
  names) as attachments.
- ``log_time`` = simulation time since the run start [ns], or with
  ``record.log_time = "wall"`` (``twin run --log-time wall``) that plus the
  wall-clock time of the start (Unix epoch), so that players show dates.
- Before the file is created, the recording's size is estimated and a run
  whose recording cannot fit the free disk space is refused, saying how much
  it needs; a disk that fills up anyway ends the file cleanly at its last
  whole chunk (:mod:`twin.mcapsink`) and the run stops with a message.
- Chunked (zstd by default). The file is written without a user-space buffer
  and each chunk is handed to the OS when it is complete (and after every
  engine cycle), so a run killed with SIGKILL leaves every finished chunk
  readable; :func:`twin.mcapio.recover` makes such a file whole again.
  ``finish`` writes the summary section and is called by the master whatever
  way the run ends.
- By default the encoding and writing run in a writer process
  (:func:`twin.mcapsink.writer_process`), fed in batches of steps through a
  pipe, so the recording costs the simulation little more than handing the
  values over. If the simulation process is killed, the writer finishes the
  file itself (outcome ``lost``); the last batch (at most ``batch`` steps)
  and anything after the last flushed chunk are lost only if the writer is
  killed too.
"""
from __future__ import annotations

import json
import platform
import shutil
import sys
import time
from datetime import datetime, timezone
from importlib import metadata as importlib_metadata
from operator import itemgetter
from pathlib import Path

from .cycles import CycleObserver
from .errors import RecordingError
from .files import read_bytes
from .mcapsink import ChannelSetup, GridSetup, McapSink, RowLayout, SinkSetup, writer_process
from .observers import Outcome, RunInfo
from .reaper import reap, reap_later
from .scenario import VarRef
from .schemas import LOG_SCHEMA, channel_schema, cycle_schema, grid_schema
from .system import Channel, System

__all__ = ["McapRecorder", "package_versions", "estimate_bytes", "COMPRESSION_FACTOR"]

#: Bytes the estimate of a recording's size assumes per number in a JSON message (a double's repr
#: and its key: 20-28 measured on the default scenario), per message (MCAP record, index, braces),
#: and what the chunk compression divides that by. Measured on the default scenario (3 cycles, 1 deg
#: steps, 460 liner samples): 7.3 MiB of records compress to 1.1 MiB with zstd (6.6x) and 2.4 MiB
#: with lz4 (3.1x); the factors below are a quarter lower, so the estimate errs on the safe side.
BYTES_PER_NUMBER = 26
BYTES_PER_MESSAGE = 60
COMPRESSION_FACTOR = {"zstd": 5.0, "lz4": 2.5, "none": 1.0}

#: Largest file a path parameter names that is attached to the recording. [bytes]
ATTACHMENT_BYTES = (1 << 22) - 1

_LEVEL = {"ok": 2, "warning": 3, "discard": 4, "error": 4, "fatal": 5, "pending": 2}
_PACKAGES = ("ringpack-twin", "fmpy", "pythonfmu", "mcap", "numpy", "scipy", "numba", "jsonschema",
             "libcosimpy", "dask", "distributed", "matplotlib", "tqdm")


def package_versions() -> dict[str, str]:
    """Versions of Python, the platform and the packages a run depends on."""
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in _PACKAGES:
        try:
            out[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _sha256(path: Path) -> str:
    """The FMU file's sha256, streamed ("" if it is not a regular file within the FMU archive limit)."""
    from .files import FMU_LIMITS, sha256_of

    try:
        return sha256_of(path, FMU_LIMITS.file_bytes)
    except (OSError, ValueError):
        return ""


def estimate_bytes(system: System, steps: int, cycles: float, compression: str) -> int:
    """About how many bytes the recording of ``steps`` steps and ``cycles`` engine cycles takes.

    JSON text of every channel's messages (:data:`BYTES_PER_NUMBER` per value plus
    :data:`BYTES_PER_MESSAGE` per message; a grid: 4 bytes per cell in base64),
    divided by :data:`COMPRESSION_FACTOR`, plus the attachments and one ``/cycle``
    message per cycle. An estimate on the safe side, not a bound.
    """
    per_step = 0.0
    for ch in system.channels:
        numbers = sum(len(f.variables) for f in ch.fields if not f.constant)
        size = BYTES_PER_MESSAGE + BYTES_PER_NUMBER * numbers
        if ch.grid is not None:
            size += BYTES_PER_MESSAGE + 400 + 4 * 4 / 3 * len(ch.field(ch.grid.field).variables)
        per_step += size / ch.every
    cycle = BYTES_PER_MESSAGE + 40 * 20
    data = (per_step * steps + cycle * max(cycles, 1.0)) / COMPRESSION_FACTOR.get(compression, 1.0)
    return int(data) + len(system.scenario.text) + 64 * 1024


class McapRecorder:
    """Observer that records a run to ``path``.

    Parameters
    ----------
    path : Path
        The ``.mcap`` file (its folder is created).
    cycles : CycleObserver
        The per-cycle summary whose rows go to ``/cycle``; it must come before
        this recorder in the master's observer list.
    background : bool
        Encode and write in a writer process (default), beside the simulation;
        False writes in this process.
    batch : int
        Steps sent to the writer process at once.
    check_space : bool
        Refuse to start when the estimated recording does not fit the free disk space.
    """

    def __init__(self, path: Path, cycles: CycleObserver, background: bool = True, batch: int = 64,
                 check_space: bool = True):
        self.path = Path(path)
        self.cycles = cycles
        cycles.on_cycle.append(self._write_cycle)
        self.background = background
        self.batch = batch
        self.check_space = check_space
        self.bytes_written = 0
        self.writer_cpu_s = None   # CPU time of the writer process (encoding, writing) [s], once finished
        self.started = False
        self._sink = None      # McapSink in this process, or
        self._conn = None      # the pipe to the writer process
        self._proc = None
        self._pending: list = []
        self._offset = 0

    def wants(self, system: System):
        self.system = system
        wanted = []
        for ch in system.channels:
            for f in ch.fields:
                if not f.constant:
                    wanted.extend((VarRef(ch.instance, v), ch.every) for v in f.variables)
        return wanted

    # -- lifecycle ----------------------------------------------------------------
    def _constants(self, ch: Channel, info: RunInfo) -> dict:
        """The fixed fields of ``ch``, as the FMU reported them after initialisation."""
        out = {}
        for f in ch.fields:
            if f.constant:
                got = [info.parameters.get(f"{ch.instance}.{v}") for v in f.variables]
                out[f.name] = got if f.is_array else got[0]
        return out

    def _setup(self, info: RunInfo) -> SinkSetup:
        s = self.system.scenario
        channels, grids = [], []
        by_rate: dict[int, tuple[list[str], list]] = {}   # every -> (flat keys, [(channel, field slices)])
        for i, ch in enumerate(self.system.channels):
            constants = self._constants(ch, info)
            meta = {"fmu": ch.instance, "every": str(ch.every),
                    "variables": json.dumps({f.name: list(f.variables) if f.is_array else f.variables[0]
                                             for f in ch.fields}),
                    "units": json.dumps({f.name: f.unit for f in ch.fields})}
            if constants:
                meta["constants"] = json.dumps(constants)
            moving = [f for f in ch.fields if not f.constant]
            channels.append(ChannelSetup(ch.topic, channel_schema(ch), meta, tuple(f.name for f in moving)))
            if moving:
                keys, layout = by_rate.setdefault(ch.every, ([], []))
                fields = []
                for f in moving:
                    fields.append((len(keys), len(f.variables) if f.is_array else -1))
                    keys.extend(f"{ch.instance}.{v}" for v in f.variables)
                layout.append((i, tuple(fields)))
        for i, ch in enumerate(self.system.channels):
            if ch.grid is not None and not ch.field(ch.grid.field).constant:
                grids.append((i, ch))
        grid_setups = []
        for i, ch in grids:
            positions = self._constants(ch, info).get(ch.grid.positions)
            grid_setups.append(GridSetup(source=i, field=ch.grid.field, target=len(channels),
                                         frame_id=ch.grid.frame_id, positions_field=ch.grid.positions,
                                         positions=None if positions is None else tuple(positions)))
            channels.append(ChannelSetup(ch.grid.topic, grid_schema(), {
                "source": ch.topic, "field": ch.grid.field, "positions": ch.grid.positions,
                "unit": ch.field(ch.grid.field).unit, "frame_id": ch.grid.frame_id}, ()))
        # per step, one C-level itemgetter call per rate picks the row the writer splits into messages
        self._rates = [(every, itemgetter(*keys) if len(keys) > 1 else (lambda v, k=keys[0]: (v[k],)))
                       for every, (keys, _) in by_rate.items()]
        rows = tuple(RowLayout(tuple(layout)) for _, layout in by_rate.values())
        self._cycle_index, self._log_index = len(channels), len(channels) + 1
        channels.append(ChannelSetup("/cycle", cycle_schema(), {"film": f"ring[k].{self.system.film}"}, ()))
        channels.append(ChannelSetup("/log", LOG_SCHEMA, {}, ()))
        return SinkSetup(path=str(self.path), chunk_bytes=s.record.chunk_bytes, compression=s.record.compression,
                         flush_each_cycle=s.record.flush_each_cycle, channels=tuple(channels), rows=rows,
                         metadata=tuple(self._metadata(info)), attachments=tuple(self._attachments()),
                         grids=tuple(grid_setups), log_offset_ns=self._offset)

    def _check_space(self, info: RunInfo) -> None:
        """Refuse a recording that cannot fit the free space of its disk (see :func:`estimate_bytes`)."""
        run = self.system.scenario.run
        if info.expected_steps is None:
            return
        cycles = run.cycles if run.cycles is not None else 0.0
        need = estimate_bytes(self.system, info.expected_steps, cycles, self.system.scenario.record.compression)
        folder = self.path.parent
        free = shutil.disk_usage(folder).free
        if need > free:
            raise RecordingError(
                f"{self.path}: the recording needs about {need / 2**20:.1f} MiB ({info.expected_steps} steps), "
                f"but only {free / 2**20:.1f} MiB are free on {folder}; free some space, record a shorter run "
                f"(--cycles) or fewer channels, or run with --no-record")

    def start(self, info: RunInfo) -> None:
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RecordingError(f"{self.path}: cannot create its folder ({exc.strerror})") from None
        self._t0 = info.start_ns
        self._last_ns = info.start_ns
        self._flush_each_cycle = self.system.scenario.record.flush_each_cycle
        if self.check_space:
            self._check_space(info)
        self._wall_ns = time.time_ns()
        self._offset = self._wall_ns if self.system.scenario.record.log_time == "wall" else 0
        setup = self._setup(info)
        import multiprocessing

        if not self.background or multiprocessing.current_process().daemon:   # daemons have no children
            self._sink = McapSink(setup)
            self.started = True
            return

        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=writer_process, args=(child, setup), name="twin-mcap-writer")
        self._proc.start()
        child.close()
        try:
            status, detail = self._conn.recv()
        except (EOFError, OSError):
            status, detail = "error", f"the writer process ended (exit status {self._proc.exitcode})"
        if status != "ready":
            self._proc.join()
            self._conn = None
            raise RecordingError(detail if detail.startswith(str(self.path)) else
                                 f"{self.path}: cannot start the recording: {detail}")
        self.started = True

    def _metadata(self, info: RunInfo) -> list[tuple[str, dict]]:
        s = self.system.scenario
        out = [("scenario", {
            "name": s.name, "description": s.description, "file": str(s.file),
            "algorithm": info.algorithm, "order": json.dumps(list(info.order)),
            "pipelined": "true" if info.pipelined else "false",
            "start_ns": str(info.start_ns), "step_ns": str(info.step_ns),
            "cycles": "" if s.run.cycles is None else repr(s.run.cycles),
            "duration_ns": "" if s.run.duration_ns is None else str(s.run.duration_ns),
            "load_basis": s.load.basis, "load_initial": repr(s.load.initial),
            "load_changes": json.dumps([[c.at, c.to, c.ramp] for c in s.load.changes]),
            "connections": json.dumps([["load" if c.source is None else str(c.source), str(c.target)]
                                       for c in s.connections]),
            "rings": json.dumps(list(self.system.rings)),
        })]
        out.append(("parameters", {k: repr(v) for k, v in info.parameters.items()}))
        fmus = {}
        for name, f in self.system.fmus.items():
            fmus.update({f"{name}.guid": f.guid, f"{name}.file": str(f.path), f"{name}.sha256": _sha256(f.path),
                         f"{name}.model_name": f.model_name, f"{name}.generation_tool": f.generation_tool,
                         f"{name}.generation_date": f.generation_date})
        out.append(("fmus", fmus))
        out.append(("versions", package_versions()))
        wall = datetime.fromtimestamp(self._wall_ns / 1e9, tz=timezone.utc)
        out.append(("recording", {
            "wall_clock_start": wall.isoformat(timespec="milliseconds").replace("+00:00", "Z"),
            "wall_clock_start_ns": str(self._wall_ns),
            "log_time": s.record.log_time,
            "log_time_offset_ns": str(self._offset),
            "log_time_meaning": ("simulation time since the run start [ns]" if self._offset == 0 else
                                 "wall-clock start (Unix epoch) + simulation time since the run start [ns]"),
        }))
        return out

    def _attachments(self) -> list[tuple[str, str, bytes]]:
        s = self.system.scenario
        out = [(s.file.name, "application/toml", s.text.encode("utf-8"))]
        for spec in s.fmus:
            for pname, value in spec.parameters:
                p = Path(value) if isinstance(value, str) else None
                if p is None or not p.is_absolute():
                    continue
                try:
                    data = read_bytes(p, ATTACHMENT_BYTES)
                except (OSError, ValueError):       # not a regular file, or larger: not attached
                    continue
                media = "application/toml" if p.suffix == ".toml" else "application/octet-stream"
                out.append((f"{spec.name}.{pname}/{p.name}", media, data))
        return out

    # -- transport ----------------------------------------------------------------
    def _writer_failed(self) -> None:
        """The writer process stopped (a failed write, or it died): raise what it said."""
        conn, self._conn = self._conn, None
        said = None
        try:
            if conn.poll(10):
                said = conn.recv()
        except (EOFError, OSError):
            pass
        conn.close()
        reap(self._proc)
        if said is not None and said[0] == "failed":
            raise RecordingError(said[1])
        raise RecordingError(f"{self.path}: the MCAP writer process ended unexpectedly "
                             f"(exit status {self._proc.exitcode}); the file may be incomplete "
                             "(`twin replay --recover` makes it whole)")

    def _send(self, command: str, args) -> None:
        if self._sink is not None:
            try:
                {"steps": self._sink.steps, "flush": lambda _: self._sink.flush(),
                 "message": lambda a: self._sink.message(*a)}[command](args)
            except RecordingError:
                self._sink = None         # the sink has closed the file
                raise
        elif self._conn is not None:
            try:
                if self._conn.poll():        # the writer speaks only when it has stopped
                    self._writer_failed()
                self._conn.send((command, args))
            except (BrokenPipeError, ConnectionResetError, EOFError):
                self._writer_failed()

    def _drain(self) -> None:
        if self._pending:
            batch, self._pending = self._pending, []
            self._send("steps", batch)

    def step(self, n: int, t_ns: int, values: dict[str, float]) -> None:
        log_ns = t_ns - self._t0 + self._offset
        self._last_ns = t_ns
        rows = [(r, pick(values)) for r, (every, pick) in enumerate(self._rates) if n % every == 0]
        self._pending.append((n, log_ns, rows))
        if self._sink is not None or len(self._pending) >= self.batch:
            self._drain()

    def log(self, t_ns: int, level: int, name: str, message: str) -> None:
        """Write one ``/log`` message (simulation time ``t_ns``)."""
        if self._sink is None and self._conn is None:
            return
        log_ns = max(0, t_ns - self._t0) + self._offset
        data = {"timestamp": {"sec": log_ns // 1_000_000_000, "nsec": log_ns % 1_000_000_000},
                "level": level, "message": message, "name": name, "file": "", "line": 0}
        self._drain()
        self._send("message", (self._log_index, log_ns, data))

    def _write_cycle(self, row: dict) -> None:
        if self._sink is None and self._conn is None:
            return
        self._drain()
        self._send("message", (self._cycle_index, round(row["t_end"] * 1e9) - self._t0 + self._offset, row))
        if self._flush_each_cycle:
            self._send("flush", None)

    def fmu_messages(self, t_ns: int, instance: str, messages) -> None:
        """Record FMU log messages (``(wall time, status, text)`` tuples) on ``/log``."""
        for _, status, text in messages:
            self.log(t_ns, _LEVEL.get(status, 2), instance, text)

    def finish(self, outcome: Outcome) -> None:
        if self._sink is None and self._conn is None:
            return
        level = 2 if outcome.status == "completed" else (3 if outcome.status == "interrupted" else 4)
        self.log(self._last_ns, level, "twin", f"run {outcome.status}" +
                 (f": {outcome.message}" if outcome.message else ""))
        self._drain()
        meta = {"status": outcome.status, "message": outcome.message, "steps": str(outcome.steps),
                "end_log_time_ns": str(outcome.end_ns - self._t0 + self._offset), "wall_s": repr(outcome.wall_s),
                "dostep_s": json.dumps(outcome.dostep_s)}
        if self._sink is not None:
            sink, self._sink = self._sink, None
            self.bytes_written = sink.finish(meta)
            return
        if self._conn is None:        # the writer stopped while the last messages went out (raised there)
            return
        done = False
        try:
            try:
                self._conn.send(("finish", meta))
                status, detail = self._conn.recv()
            except (BrokenPipeError, ConnectionResetError, EOFError):
                self._writer_failed()
            if status == "failed":
                raise RecordingError(detail)
            size, self.writer_cpu_s = detail
            self.bytes_written = int(size)
            done = True
        finally:
            if self._conn is not None:
                self._conn.close()
                self._conn = None
                if done:   # the file is complete: let the writer's interpreter shut down off the run's clock
                    reap_later(self._proc, "twin-mcap-reaper")
                else:
                    reap(self._proc)
