"""The MCAP file of a run: writing it, in this process or in a writer process.

:class:`McapSink` owns the file: header, schemas, channels, metadata and
attachments at the start; messages (each channel counts its own ``sequence``
from 1; a channel with a grid also publishes each message's array as a
``foxglove.Grid``); ``outcome`` metadata and the summary at the end. The file
is written without a user-space buffer, and every chunk is handed to the OS
when it is complete (and on :meth:`McapSink.flush`), so a killed writer leaves
every finished chunk readable.

A write that fails (a full disk, ``ENOSPC``) ends the file there: it is cut
back to the end of the last whole record (the last whole chunk), the
``outcome`` metadata (status ``failed``), the data-end record and a footer
without summary are appended if they fit (a valid MCAP file that readers read
from the start; ``twin replay --recover`` can re-index it once there is room),
and :class:`~twin.errors.RecordingError` says where the file stops.

:func:`writer_process` runs a sink in a child process fed through a pipe, so
that JSON encoding and MCAP chunking run beside the simulation (on a second
core) instead of inside it. The child ignores SIGINT/SIGTERM (Ctrl-C reaches
the parent, which finishes the file through the pipe); if the parent dies
without finishing (SIGKILL), the child sees the pipe close and finishes the
file itself with the outcome ``lost``; if the file cannot be written, the
child sends ``("failed", message)`` and exits.
"""
from __future__ import annotations

import json
import os
import signal
import time
from dataclasses import dataclass

from mcap.data_stream import RecordBuilder
from mcap.records import DataEnd, Footer, Metadata
from mcap.writer import MCAP0_MAGIC, CompressionType, Writer

from .errors import RecordingError
from .foxglove import GridGeometry, grid_message
from .schemas import encode

__all__ = ["ChannelSetup", "GridSetup", "RowLayout", "SinkSetup", "McapSink", "UnbufferedFile", "writer_process",
           "LIBRARY"]

LIBRARY = "ringpack-twin"
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


@dataclass(frozen=True)
class ChannelSetup:
    """One channel: topic, jsonschema (dict), channel metadata, field names (their layout: :class:`RowLayout`)."""

    topic: str
    schema: dict
    metadata: dict
    fields: tuple[str, ...]


@dataclass(frozen=True)
class GridSetup:
    """Channel ``source``'s array ``field`` also goes to channel ``target`` as a ``foxglove.Grid``.

    The cells lie at ``positions`` (values recorded once), or else at the array
    ``positions_field`` of the channel's first message.
    """

    source: int
    field: str
    target: int
    frame_id: str
    positions_field: str
    positions: tuple[float, ...] | None = None


@dataclass(frozen=True)
class RowLayout:
    """How one row of values (all channels recorded at one rate, flattened) splits into messages.

    ``channels``: ``(channel index, fields)`` with one ``(start, length)`` per field of the
    channel, ``length = -1`` for a scalar at ``row[start]``, else the array ``row[start:start+length]``.
    """

    channels: tuple[tuple[int, tuple[tuple[int, int], ...]], ...]


@dataclass(frozen=True)
class SinkSetup:
    """Everything the file needs before the first message (picklable: it crosses to the writer process)."""

    path: str
    chunk_bytes: int
    compression: str
    flush_each_cycle: bool
    channels: tuple[ChannelSetup, ...]       # the data channels, the grids, then /cycle, then /log
    rows: tuple[RowLayout, ...]              # the rows a step sends, by rate
    metadata: tuple[tuple[str, dict], ...]
    attachments: tuple[tuple[str, str, bytes], ...]
    grids: tuple[GridSetup, ...] = ()
    log_offset_ns: int = 0                   # log time = simulation time since the start + this [ns]


class UnbufferedFile:
    """A write-only file whose every ``write`` goes straight to the OS.

    mcap's writer wraps raw files in a ``BufferedWriter``; this class is not a
    ``RawIOBase``, so it is used as it is, and nothing waits in a user-space
    buffer when the process is killed. A write that fails is undone (the file
    is cut back to where the write began) and the error re-raised, so the file
    always ends after a whole record.
    """

    def __init__(self, path: str):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._pos = 0

    def write(self, data) -> int:
        view = memoryview(data)
        start = self._pos
        try:
            while view:
                n = os.write(self._fd, view)
                view = view[n:]
                self._pos += n
        except OSError:
            self.truncate(start)
            raise
        return len(data)

    def truncate(self, pos: int) -> None:
        """Cut the file back to ``pos`` bytes and write on from there (never raises)."""
        try:
            os.ftruncate(self._fd, pos)
            os.lseek(self._fd, pos, os.SEEK_SET)
            self._pos = pos
        except OSError:
            pass

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


def _plan(layout: RowLayout) -> tuple[tuple[int, int, int, tuple | None], ...]:
    """How :meth:`McapSink._step_messages` builds each message of a row of ``layout``.

    ``(channel index, start, stop, fields)`` per channel: a channel of scalars only, at
    consecutive places of the row, is ``row[start:stop]`` zipped with its field names
    (``fields`` None: one C-level pass instead of a test and an index per field); any
    other channel keeps its ``fields`` of :class:`RowLayout`. Either way the message
    has the same keys in the same order, so the same JSON bytes.
    """
    plan = []
    for index, fields in layout.channels:
        start = fields[0][0] if fields else 0
        packed = all(length < 0 and at == start + k for k, (at, length) in enumerate(fields))
        plan.append((index, start, start + len(fields), None) if packed else (index, 0, 0, fields))
    return tuple(plan)


def _records(*records) -> bytes:
    builder = RecordBuilder()
    for record in records:
        record.write(builder)
    return builder.end()


class McapSink:
    """Writes one run file. Channel ``i`` of the setup is addressed by its index ``i``.

    Raises
    ------
    RecordingError
        From any method, once the file cannot be written (the file then ends as
        the module docstring says; later calls raise the same error).
    """

    def __init__(self, setup: SinkSetup):
        self.setup = setup
        try:
            self._file = UnbufferedFile(setup.path)
        except OSError as exc:
            raise RecordingError(f"{setup.path}: cannot create the recording ({exc.strerror})") from None
        self._failed: RecordingError | None = None
        self.last_ns = 0
        self._on_disk_ns = 0           # log time of the last message whose chunk is on disk
        self._w = Writer(self._file, chunk_size=setup.chunk_bytes, compression=_COMPRESSION[setup.compression])
        self._sequence = [0] * len(setup.channels)
        self._grids = {g.source: g for g in setup.grids}
        self._plans = tuple(_plan(layout) for layout in setup.rows)
        self._frames: dict[int, dict] = {}
        self._guard(self._start)

    def _start(self) -> None:
        w, setup = self._w, self.setup
        w.start(profile="", library=LIBRARY)
        schema_ids: dict[str, int] = {}
        self._ids, self._names = [], []
        for ch in setup.channels:
            key = json.dumps(ch.schema, sort_keys=True)
            if key not in schema_ids:
                schema_ids[key] = w.register_schema(name=ch.schema["title"], encoding="jsonschema",
                                                    data=json.dumps(ch.schema, indent=1).encode())
            self._ids.append(w.register_channel(topic=ch.topic, message_encoding="json",
                                                schema_id=schema_ids[key], metadata=ch.metadata))
            self._names.append(ch.fields)
        for name, data in setup.metadata:
            w.add_metadata(name, data)
        for name, media_type, data in setup.attachments:
            w.add_attachment(create_time=0, log_time=0, name=name, media_type=media_type, data=data)
        self._start_end = self._file.tell()

    # -- failures -------------------------------------------------------------------
    def _guard(self, action, *args):
        """Run ``action``; on a write error end the file where it stands and raise :class:`RecordingError`."""
        if self._failed is not None:
            raise self._failed
        try:
            return action(*args)
        except OSError as exc:
            self._failed = self._end_early(exc)
            raise self._failed from None

    def _end_early(self, exc: OSError, outcome: dict | None = None) -> RecordingError:
        """Close the file after its last whole record; return the error that says so."""
        f = self._file
        good = f.tell()
        status = {"status": "failed", "message": f"recording stopped: {exc.strerror}", "steps": "",
                  "end_log_time_ns": str(self._on_disk_ns), "wall_s": "", "dostep_s": "{}"}
        if outcome is not None:
            status = dict(outcome, message=f"{outcome.get('message', '')}; recording stopped: {exc.strerror}")
        ending = "closed with its outcome and a footer (no index: readers read it from the start)"
        for tail in ((Metadata("outcome", status), DataEnd(0), Footer(0, 0, 0)), (DataEnd(0), Footer(0, 0, 0))):
            try:
                f.write(_records(*tail) + MCAP0_MAGIC)
                break
            except OSError:
                f.truncate(good)
                ending = "closed with a footer only" if len(tail) == 3 else \
                    "left without a footer (`twin replay` reads it; --recover makes it whole)"
        f.close()
        held = (self._on_disk_ns - self.setup.log_offset_ns) * 1e-9
        reason = "the disk is full" if exc.errno == 28 else "a write failed"
        return RecordingError(f"{self.setup.path}: {reason} ({exc.strerror}): the recording stopped; the file holds "
                              f"the run at least up to t = {max(held, 0.0):.4f} s (its last whole chunk), {ending}")

    # -- messages ---------------------------------------------------------------------
    def steps(self, batch) -> None:
        """``batch``: ``[(n, log_ns, [(row layout index, row of values)])]``."""
        self._guard(self._steps, batch)

    def _steps(self, batch) -> None:
        file = self._file
        for n, log_ns, rows in batch:
            at, before = file._pos, self.last_ns
            try:
                self._step_messages(rows, log_ns)
            finally:
                self._chunk_written(at, before)
            self.last_ns = log_ns

    def _step_messages(self, rows, log_ns: int) -> None:
        add, ids, names, plans = self._w.add_message, self._ids, self._names, self._plans
        seq, grids = self._sequence, self._grids
        for r, row in rows:
            for index, start, stop, fields in plans[r]:
                if fields is None:
                    message = dict(zip(names[index], row[start:stop]))
                else:
                    message = {name: row[start] if length < 0 else list(row[start:start + length])
                               for name, (start, length) in zip(names[index], fields)}
                seq[index] += 1
                add(ids[index], log_ns, encode(message), log_ns, seq[index])
                grid = grids.get(index)
                if grid is not None:
                    frame = self._frames.get(index) or self._frame(grid, message, log_ns)
                    if frame:
                        seq[grid.target] += 1
                        add(ids[grid.target], log_ns, encode(grid_message(log_ns, message[grid.field], frame)),
                            log_ns, seq[grid.target])

    def _frame(self, grid: GridSetup, message: dict, log_ns: int) -> dict:
        """The fixed part of ``grid``'s messages, from its positions ({} if they cannot place a grid: logged)."""
        try:
            positions = grid.positions if grid.positions is not None else message[grid.positions_field]
            frame = GridGeometry.of(positions).frame(grid.frame_id)
        except (KeyError, TypeError, ValueError) as exc:
            frame = {}
            topic = self.setup.channels[grid.target].topic
            self._message(len(self.setup.channels) - 1, log_ns, {
                "timestamp": {"sec": log_ns // 1_000_000_000, "nsec": log_ns % 1_000_000_000}, "level": 3,
                "message": f"{topic} not recorded: {grid.positions_field} cannot place it: {exc}",
                "name": "twin", "file": "", "line": 0})
        self._frames[grid.source] = frame
        return frame

    def message(self, index: int, log_ns: int, message: dict) -> None:
        """One message given as a dict (the ``/cycle`` and ``/log`` channels)."""
        self._guard(self._message, index, log_ns, message)

    def _message(self, index: int, log_ns: int, message: dict) -> None:
        self._sequence[index] += 1
        at = self._file._pos
        try:
            self._w.add_message(channel_id=self._ids[index], log_time=log_ns, data=encode(message),
                                publish_time=log_ns, sequence=self._sequence[index])
        finally:
            self._chunk_written(at, self.last_ns)

    def flush(self) -> None:
        self._guard(self._flush)

    def _flush(self) -> None:
        at = self._file._pos
        try:
            self._w.flush()
        finally:
            self._chunk_written(at, self.last_ns)

    def _chunk_written(self, at: int, held_ns: int) -> None:
        """If the file grew past ``at``, a whole chunk went to disk holding every step up to ``held_ns``.

        Called also when a later write failed (the chunk's message indexes, a next
        chunk): the file is cut back only to the end of that chunk.
        """
        if self._file._pos != at:
            self._on_disk_ns = max(self._on_disk_ns, held_ns)

    def finish(self, outcome: dict) -> int:
        """Write the ``outcome`` metadata and the summary; close; return the file size. [bytes]

        If that fails, the file ends after its last whole chunk (with ``outcome``)
        and :class:`RecordingError` says so.
        """
        if self._failed is not None:
            raise self._failed
        data_end = self._file.tell()
        try:
            self._w.add_metadata("outcome", outcome)
            self._w.finish()
        except OSError as exc:
            self._file.truncate(data_end)
            self._failed = self._end_early(exc, outcome)
            raise self._failed from None
        size = self._file.tell()
        self._file.close()
        return size


def writer_process(conn, setup: SinkSetup) -> None:
    """Child-process main: build the sink, acknowledge, then obey commands until ``finish`` or EOF."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    os.nice(10)
    try:
        sink = McapSink(setup)
    except Exception as exc:
        conn.send(("error", str(exc) if isinstance(exc, RecordingError) else f"{type(exc).__name__}: {exc}"))
        return
    conn.send(("ready", None))
    cpu = 0.0     # CPU time of encoding and writing, reported at the end [s]
    try:
        while True:
            try:
                command, args = conn.recv()
            except (EOFError, OSError):     # the parent is gone without finishing: close the file ourselves
                sink.finish({"status": "lost", "message": "the simulation process ended without finishing the "
                             "recording (killed?); the writer process closed the file", "steps": "",
                             "end_log_time_ns": str(sink.last_ns), "wall_s": "", "dostep_s": "{}"})
                return
            t0 = time.process_time()
            if command == "steps":
                sink.steps(args)
            elif command == "message":
                sink.message(*args)
            elif command == "flush":
                sink.flush()
            elif command == "finish":
                size = sink.finish(args)
                conn.send(("done", (size, cpu + time.process_time() - t0)))
                return
            cpu += time.process_time() - t0
    except RecordingError as exc:      # the file could not be written: it is closed; tell the parent
        try:
            conn.send(("failed", str(exc)))
        except OSError:
            pass
