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
"""
from __future__ import annotations

import hashlib
import json
import os
import platform
import sys
from importlib import metadata as importlib_metadata
from pathlib import Path

from mcap.writer import CompressionType, Writer

from .cycles import CycleObserver
from .observers import Outcome, RunInfo
from .scenario import VarRef
from .schemas import LOG_SCHEMA, channel_schema, cycle_schema, encode, schema_name
from .system import System

__all__ = ["McapRecorder", "UnbufferedFile", "package_versions", "PROFILE"]

PROFILE = ""          # no MCAP profile: plain JSON channels
LIBRARY = "ringpack-twin"
_LEVEL = {"ok": 2, "warning": 3, "discard": 4, "error": 4, "fatal": 5, "pending": 2}
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
_PACKAGES = ("ringpack-twin", "fmpy", "pythonfmu", "mcap", "numpy", "scipy", "numba", "jsonschema",
             "libcosimpy", "dask", "distributed", "matplotlib", "tqdm")


class UnbufferedFile:
    """A write-only file whose every ``write`` goes straight to the OS.

    mcap's writer wraps raw files in a ``BufferedWriter``; this class is not a
    ``RawIOBase``, so it is used as it is, and nothing waits in a user-space
    buffer when the process is killed.
    """

    def __init__(self, path: Path):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._pos = 0

    def write(self, data) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
            self._pos += n
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def fsync(self) -> None:
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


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
    """

    def __init__(self, path: Path, cycles: CycleObserver):
        self.path = Path(path)
        self.cycles = cycles
        cycles.on_cycle.append(self._write_cycle)
        self.bytes_written = 0
        self._writer = None
        self._file = None

    def wants(self, system: System):
        self.system = system
        self._plan = []   # (channel id, every, [(field, key or [keys], is_array)])
        wanted = []
        for ch in system.channels:
            for f in ch.fields:
                wanted.extend((VarRef(ch.instance, v), ch.every) for v in f.variables)
        return wanted

    # -- lifecycle ----------------------------------------------------------------
    def start(self, info: RunInfo) -> None:
        s = self.system.scenario
        rec = s.record
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = UnbufferedFile(self.path)
        self._writer = w = Writer(self._file, chunk_size=rec.chunk_bytes, compression=_COMPRESSION[rec.compression])
        w.start(profile=PROFILE, library=LIBRARY)
        self._t0 = info.start_ns
        self._flush_each_cycle = rec.flush_each_cycle
        schema_ids: dict[str, int] = {}

        def schema_id(schema: dict) -> int:
            key = json.dumps(schema, sort_keys=True)
            if key not in schema_ids:
                schema_ids[key] = w.register_schema(name=schema["title"], encoding="jsonschema",
                                                    data=json.dumps(schema, indent=1).encode())
            return schema_ids[key]

        for ch in self.system.channels:
            meta = {"fmu": ch.instance, "every": str(ch.every),
                    "variables": json.dumps({f.name: list(f.variables) if f.is_array else f.variables[0]
                                             for f in ch.fields}),
                    "units": json.dumps({f.name: f.unit for f in ch.fields})}
            cid = w.register_channel(topic=ch.topic, message_encoding="json",
                                     schema_id=schema_id(channel_schema(ch)), metadata=meta)
            fields = [(f.name, [f"{ch.instance}.{v}" for v in f.variables] if f.is_array
                       else f"{ch.instance}.{f.variables[0]}", f.is_array) for f in ch.fields]
            self._plan.append((cid, ch.every, fields))
        self._cycle_id = w.register_channel(topic="/cycle", message_encoding="json",
                                            schema_id=schema_id(cycle_schema()), metadata={})
        self._log_id = w.register_channel(topic="/log", message_encoding="json",
                                          schema_id=schema_id(LOG_SCHEMA), metadata={})
        self._write_metadata(info)
        self._last_ns = info.start_ns

    def _write_metadata(self, info: RunInfo) -> None:
        s, w = self.system.scenario, self._writer
        w.add_metadata("scenario", {
            "name": s.name, "description": s.description, "file": str(s.file),
            "algorithm": info.algorithm, "order": json.dumps(list(info.order)),
            "start_ns": str(info.start_ns), "step_ns": str(info.step_ns),
            "cycles": "" if s.run.cycles is None else repr(s.run.cycles),
            "duration_ns": "" if s.run.duration_ns is None else str(s.run.duration_ns),
            "load_basis": s.load.basis, "load_initial": repr(s.load.initial),
            "load_changes": json.dumps([[c.at, c.to, c.ramp] for c in s.load.changes]),
            "connections": json.dumps([["load" if c.source is None else str(c.source), str(c.target)]
                                       for c in s.connections]),
            "rings": json.dumps(list(self.system.rings)),
        })
        w.add_metadata("parameters", {k: repr(v) for k, v in info.parameters.items()})
        fmus = {}
        for name, f in self.system.fmus.items():
            fmus.update({f"{name}.guid": f.guid, f"{name}.file": str(f.path), f"{name}.sha256": _sha256(f.path),
                         f"{name}.model_name": f.model_name, f"{name}.generation_tool": f.generation_tool,
                         f"{name}.generation_date": f.generation_date})
        w.add_metadata("fmus", fmus)
        w.add_metadata("versions", package_versions())
        w.add_attachment(create_time=0, log_time=0, name=s.file.name, media_type="application/toml",
                         data=s.text.encode("utf-8"))
        for spec in s.fmus:
            for pname, value in spec.parameters:
                p = Path(value) if isinstance(value, str) else None
                if p is not None and p.is_absolute() and p.is_file() and p.stat().st_size < (1 << 22):
                    w.add_attachment(create_time=0, log_time=0, name=f"{spec.name}.{pname}/{p.name}",
                                     media_type="application/toml" if p.suffix == ".toml" else "application/octet-stream",
                                     data=p.read_bytes())

    def step(self, n: int, t_ns: int, values: dict[str, float]) -> None:
        w = self._writer
        log_ns = t_ns - self._t0
        self._last_ns = t_ns
        for cid, every, fields in self._plan:
            if n % every:
                continue
            msg = {name: ([values[k] for k in key] if is_array else values[key]) for name, key, is_array in fields}
            w.add_message(channel_id=cid, log_time=log_ns, data=encode(msg), publish_time=log_ns, sequence=n)

    def log(self, t_ns: int, level: int, name: str, message: str) -> None:
        """Write one ``/log`` message (simulation time ``t_ns``)."""
        if self._writer is None:
            return
        log_ns = max(0, t_ns - self._t0)
        data = {"timestamp": {"sec": log_ns // 1_000_000_000, "nsec": log_ns % 1_000_000_000},
                "level": level, "message": message, "name": name, "file": "", "line": 0}
        self._writer.add_message(channel_id=self._log_id, log_time=log_ns, data=encode(data), publish_time=log_ns)

    def _write_cycle(self, row: dict) -> None:
        if self._writer is None:
            return
        log_ns = round(row["t_end"] * 1e9) - self._t0
        self._writer.add_message(channel_id=self._cycle_id, log_time=log_ns, data=encode(row),
                                 publish_time=log_ns)
        if self._flush_each_cycle:
            self._writer.flush()

    def fmu_messages(self, t_ns: int, instance: str, messages) -> None:
        """Record FMU log messages (``(wall time, status, text)`` tuples) on ``/log``."""
        for _, status, text in messages:
            self.log(t_ns, _LEVEL.get(status, 2), instance, text)

    def finish(self, outcome: Outcome) -> None:
        if self._writer is None:
            return
        try:
            level = 2 if outcome.status == "completed" else (3 if outcome.status == "interrupted" else 4)
            self.log(self._last_ns, level, "twin", f"run {outcome.status}" +
                     (f": {outcome.message}" if outcome.message else ""))
            self._writer.add_metadata("outcome", {
                "status": outcome.status, "message": outcome.message, "steps": str(outcome.steps),
                "end_log_time_ns": str(outcome.end_ns - self._t0), "wall_s": repr(outcome.wall_s),
                "dostep_s": json.dumps(outcome.dostep_s)})
            self._writer.finish()
        finally:
            self.bytes_written = self._file.tell()
            self._file.close()
            self._writer = None
