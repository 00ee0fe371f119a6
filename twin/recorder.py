"""MCAP recorder: an observer writing every channel of a run to one ``.mcap`` file.

- JSON messages, one jsonschema per kind of channel (Foxglove reads both);
  ``log_time`` = ``publish_time`` = simulation time in ns since the run start.
- Topics: the scenario's channels (``/engine``, ``/lubricator``,
  ``/ringpack/pack``, ``/ringpack/ring<k>``, ``/liner/film`` decimated), the
  per-cycle summary ``/cycle`` and ``/log`` (FMU warnings and errors and the
  run outcome, as ``foxglove.Log``).
- Metadata records ``scenario``, ``parameters``, ``fmus``, ``versions`` at
  the start and ``outcome`` at the end; the scenario file (and any file a
  path parameter names) as attachments.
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

import hashlib
import json
import platform
import sys
from importlib import metadata as importlib_metadata
from operator import itemgetter
from pathlib import Path

from .cycles import CycleObserver
from .errors import RecordingError
from .mcapsink import ChannelSetup, McapSink, RowLayout, SinkSetup, writer_process
from .observers import Outcome, RunInfo
from .reaper import reap, reap_later
from .scenario import VarRef
from .schemas import LOG_SCHEMA, channel_schema, cycle_schema
from .system import System

__all__ = ["McapRecorder", "package_versions"]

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
    if not Path(path).is_file():
        return ""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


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
    """

    def __init__(self, path: Path, cycles: CycleObserver, background: bool = True, batch: int = 64):
        self.path = Path(path)
        self.cycles = cycles
        cycles.on_cycle.append(self._write_cycle)
        self.background = background
        self.batch = batch
        self.bytes_written = 0
        self._sink = None      # McapSink in this process, or
        self._conn = None      # the pipe to the writer process
        self._proc = None
        self._pending: list = []

    def wants(self, system: System):
        self.system = system
        wanted = []
        for ch in system.channels:
            for f in ch.fields:
                wanted.extend((VarRef(ch.instance, v), ch.every) for v in f.variables)
        return wanted

    # -- lifecycle ----------------------------------------------------------------
    def _setup(self, info: RunInfo) -> SinkSetup:
        s = self.system.scenario
        channels = []
        by_rate: dict[int, tuple[list[str], list]] = {}   # every -> (flat keys, [(channel, field slices)])
        for i, ch in enumerate(self.system.channels):
            meta = {"fmu": ch.instance, "every": str(ch.every),
                    "variables": json.dumps({f.name: list(f.variables) if f.is_array else f.variables[0]
                                             for f in ch.fields}),
                    "units": json.dumps({f.name: f.unit for f in ch.fields})}
            channels.append(ChannelSetup(ch.topic, channel_schema(ch), meta,
                                         tuple(f.name for f in ch.fields)))
            keys, layout = by_rate.setdefault(ch.every, ([], []))
            fields = []
            for f in ch.fields:
                fields.append((len(keys), len(f.variables) if f.is_array else -1))
                keys.extend(f"{ch.instance}.{v}" for v in f.variables)
            layout.append((i, tuple(fields)))
        # per step, one C-level itemgetter call per rate picks the row the writer splits into messages
        self._rates = [(every, itemgetter(*keys) if len(keys) > 1 else (lambda v, k=keys[0]: (v[k],)))
                       for every, (keys, _) in by_rate.items()]
        rows = tuple(RowLayout(tuple(layout)) for _, layout in by_rate.values())
        self._cycle_index, self._log_index = len(channels), len(channels) + 1
        channels.append(ChannelSetup("/cycle", cycle_schema(), {}, ()))
        channels.append(ChannelSetup("/log", LOG_SCHEMA, {}, ()))
        return SinkSetup(path=str(self.path), chunk_bytes=s.record.chunk_bytes, compression=s.record.compression,
                         flush_each_cycle=s.record.flush_each_cycle, channels=tuple(channels), rows=rows,
                         metadata=tuple(self._metadata(info)), attachments=tuple(self._attachments()))

    def start(self, info: RunInfo) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._t0 = info.start_ns
        self._last_ns = info.start_ns
        self._flush_each_cycle = self.system.scenario.record.flush_each_cycle
        setup = self._setup(info)
        import multiprocessing

        if not self.background or multiprocessing.current_process().daemon:   # daemons have no children
            self._sink = McapSink(setup)
            return

        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=writer_process, args=(child, setup), name="twin-mcap-writer")
        self._proc.start()
        child.close()
        status, detail = self._conn.recv()
        if status != "ready":
            self._proc.join()
            raise RecordingError(f"{self.path}: cannot start the recording: {detail}")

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
        return out

    def _attachments(self) -> list[tuple[str, str, bytes]]:
        s = self.system.scenario
        out = [(s.file.name, "application/toml", s.text.encode("utf-8"))]
        for spec in s.fmus:
            for pname, value in spec.parameters:
                p = Path(value) if isinstance(value, str) else None
                if p is not None and p.is_absolute() and p.is_file() and p.stat().st_size < (1 << 22):
                    media = "application/toml" if p.suffix == ".toml" else "application/octet-stream"
                    out.append((f"{spec.name}.{pname}/{p.name}", media, p.read_bytes()))
        return out

    # -- transport ----------------------------------------------------------------
    def _send(self, command: str, args) -> None:
        if self._sink is not None:
            {"steps": self._sink.steps, "flush": lambda _: self._sink.flush(),
             "message": lambda a: self._sink.message(*a)}[command](args)
        elif self._conn is not None:
            self._conn.send((command, args))

    def _drain(self) -> None:
        if self._pending:
            batch, self._pending = self._pending, []
            self._send("steps", batch)

    def step(self, n: int, t_ns: int, values: dict[str, float]) -> None:
        log_ns = t_ns - self._t0
        self._last_ns = t_ns
        rows = [(r, pick(values)) for r, (every, pick) in enumerate(self._rates) if n % every == 0]
        self._pending.append((n, log_ns, rows))
        if self._sink is not None or len(self._pending) >= self.batch:
            self._drain()

    def log(self, t_ns: int, level: int, name: str, message: str) -> None:
        """Write one ``/log`` message (simulation time ``t_ns``)."""
        if self._sink is None and self._conn is None:
            return
        log_ns = max(0, t_ns - self._t0)
        data = {"timestamp": {"sec": log_ns // 1_000_000_000, "nsec": log_ns % 1_000_000_000},
                "level": level, "message": message, "name": name, "file": "", "line": 0}
        self._drain()
        self._send("message", (self._log_index, log_ns, data))

    def _write_cycle(self, row: dict) -> None:
        if self._sink is None and self._conn is None:
            return
        self._drain()
        self._send("message", (self._cycle_index, round(row["t_end"] * 1e9) - self._t0, row))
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
                "end_log_time_ns": str(outcome.end_ns - self._t0), "wall_s": repr(outcome.wall_s),
                "dostep_s": json.dumps(outcome.dostep_s)}
        if self._sink is not None:
            sink, self._sink = self._sink, None
            self.bytes_written = sink.finish(meta)
            return
        conn, self._conn = self._conn, None
        done = False
        try:
            conn.send(("finish", meta))
            status, size = conn.recv()
            self.bytes_written = int(size)
            done = True
        finally:
            conn.close()
            if done:   # the file is complete: let the writer's interpreter shut down off the run's clock
                reap_later(self._proc, "twin-mcap-reaper")
            else:
                reap(self._proc)
