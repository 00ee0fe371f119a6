"""The MCAP file of a run: writing it, in this process or in a writer process.

:class:`McapSink` owns the file: header, schemas, channels, metadata and
attachments at the start; messages; ``outcome`` metadata and the summary at
the end. The file is written without a user-space buffer, and every chunk is
handed to the OS when it is complete (and on :meth:`McapSink.flush`), so a
killed writer leaves every finished chunk readable.

:func:`writer_process` runs a sink in a child process fed through a pipe, so
that JSON encoding and MCAP chunking run beside the simulation (on a second
core) instead of inside it. The child ignores SIGINT/SIGTERM (Ctrl-C reaches
the parent, which finishes the file through the pipe); if the parent dies
without finishing (SIGKILL), the child sees the pipe close and finishes the
file itself with the outcome ``lost``.
"""
from __future__ import annotations

import json
import os
import signal
from dataclasses import dataclass

from mcap.writer import CompressionType, Writer

from .schemas import encode

__all__ = ["ChannelSetup", "RowLayout", "SinkSetup", "McapSink", "UnbufferedFile", "writer_process", "LIBRARY"]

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
    channels: tuple[ChannelSetup, ...]       # the data channels, then /cycle, then /log
    rows: tuple[RowLayout, ...]              # the rows a step sends, by rate
    metadata: tuple[tuple[str, dict], ...]
    attachments: tuple[tuple[str, str, bytes], ...]


class UnbufferedFile:
    """A write-only file whose every ``write`` goes straight to the OS.

    mcap's writer wraps raw files in a ``BufferedWriter``; this class is not a
    ``RawIOBase``, so it is used as it is, and nothing waits in a user-space
    buffer when the process is killed.
    """

    def __init__(self, path: str):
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

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


class McapSink:
    """Writes one run file. Channel ``i`` of the setup is addressed by its index ``i``."""

    def __init__(self, setup: SinkSetup):
        self.setup = setup
        self._file = UnbufferedFile(setup.path)
        self._w = w = Writer(self._file, chunk_size=setup.chunk_bytes, compression=_COMPRESSION[setup.compression])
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
        self.last_ns = 0

    def steps(self, batch) -> None:
        """``batch``: ``[(n, log_ns, [(row layout index, row of values)])]``."""
        add, ids, names, layouts = self._w.add_message, self._ids, self._names, self.setup.rows
        for n, log_ns, rows in batch:
            for r, row in rows:
                for index, fields in layouts[r].channels:
                    message = {name: row[start] if length < 0 else list(row[start:start + length])
                               for name, (start, length) in zip(names[index], fields)}
                    add(channel_id=ids[index], log_time=log_ns, data=encode(message), publish_time=log_ns,
                        sequence=n)
            self.last_ns = log_ns

    def message(self, index: int, log_ns: int, message: dict) -> None:
        """One message given as a dict (the ``/cycle`` and ``/log`` channels)."""
        self._w.add_message(channel_id=self._ids[index], log_time=log_ns, data=encode(message), publish_time=log_ns)

    def flush(self) -> None:
        self._w.flush()

    def finish(self, outcome: dict) -> int:
        """Write the ``outcome`` metadata and the summary; close; return the file size. [bytes]"""
        try:
            self._w.add_metadata("outcome", outcome)
            self._w.finish()
        finally:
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
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    conn.send(("ready", None))
    while True:
        try:
            command, args = conn.recv()
        except (EOFError, OSError):     # the parent is gone without finishing: close the file ourselves
            sink.finish({"status": "lost", "message": "the simulation process ended without finishing the "
                         "recording (killed?); the writer process closed the file", "steps": "",
                         "end_log_time_ns": str(sink.last_ns), "wall_s": "", "dostep_s": "{}"})
            return
        if command == "steps":
            sink.steps(args)
        elif command == "message":
            sink.message(*args)
        elif command == "flush":
            sink.flush()
        elif command == "finish":
            conn.send(("done", sink.finish(args)))
            return
