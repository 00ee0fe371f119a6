"""Reading recorded runs, also truncated or damaged ones, and making a truncated file whole.

A run file may come from elsewhere (a colleague, a bug report), so it is read
as untrusted input, front to back, record by record, never through its index
(a summary section that lies cannot send the reader anywhere):

* a record may not claim more bytes than the file has left, and no read asks
  the operating system for more than that (:class:`twin.mcaprecords.Bounded`);
* a chunk may not declare more than :attr:`ReadLimits.max_chunk_bytes`
  uncompressed, all chunks of a file together not more than
  :attr:`ReadLimits.max_total_bytes`, nor hold more than
  :attr:`ReadLimits.max_messages` messages; a chunk is decompressed in pieces
  and refused as soon as it yields more than it declared (a decompression
  bomb never gets further than its claim), and its CRC is checked.

Reading stops at the first record that is broken or over a limit and keeps
what came before, with a note saying where and why -- which is also how a
run killed with SIGKILL (no summary, ending inside a chunk) is read.
:func:`recover` writes what was readable into a new, valid file (plus a
``recovery`` metadata record).

Memory: :func:`scan` holds one record at a time -- at most one chunk as stored
and its content, each at most :attr:`ReadLimits.max_chunk_bytes` -- and hands
the messages one by one to its caller, so a pass over a file (``twin replay``,
:func:`recover`) needs the same memory for 8 cycles as for 2,000.
:func:`read_run` keeps every message (tests and small files).
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.records import Attachment, Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import MCAP0_MAGIC, CompressionType, Writer

from .errors import RecordingError
from .files import atomic_output, open_regular
from .mcaprecords import Bounded, Budget, ReadLimits, chunk_records
from .schemas import NONFINITE, decode

__all__ = ["RunIndex", "RunFile", "ReadLimits", "scan", "read_run", "recover", "recording_problem"]

def _json_object(text) -> dict:
    """A JSON object from a file's metadata or schema; {} if it is not one (a foreign or damaged file)."""
    try:
        value = json.loads(text)
    except (ValueError, RecursionError):
        return {}
    return value if isinstance(value, dict) else {}


@dataclass
class RunIndex:
    """What a run file says about itself: header, schemas, channels, metadata (no messages).

    ``complete`` is True when the file has its footer (the writer finished); ``note`` says why
    the linear reading stopped early, if it did; ``message_counts`` and ``last_log_time`` are
    those of the messages read; ``attachments`` their count.
    """

    path: Path
    complete: bool = False
    note: str = ""
    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    message_counts: dict[int, int] = field(default_factory=dict)
    last_log_time: int | None = None
    attachment_count: int = 0
    file_size: int = 0

    def topics(self) -> list[str]:
        return [c.topic for c in self.channels.values()]

    @property
    def offset_ns(self) -> int:
        """What was added to the simulation time to form ``log_time`` (the wall-clock start, or 0). [ns]"""
        return int(self.metadata.get("recording", {}).get("log_time_offset_ns", "0") or 0)

    @property
    def n_messages(self) -> int:
        return sum(self.message_counts.values())

    def channel(self, topic: str) -> Channel | None:
        return next((c for c in self.channels.values() if c.topic == topic), None)

    def schema_name(self, topic: str) -> str:
        """The schema name of ``topic`` ("" if it has none)."""
        channel = self.channel(topic)
        schema = self.schemas.get(channel.schema_id) if channel is not None else None
        return schema.name if schema is not None else ""

    def fields(self, topic: str) -> list[str]:
        """The fields of ``topic``'s messages in the schema's order, constant fields included."""
        channel = self.channel(topic)
        if channel is None:
            return []
        names = []
        schema = self.schemas.get(channel.schema_id)
        if schema is not None and schema.encoding == "jsonschema":
            props = _json_object(schema.data).get("properties")
            names = [n for n in props if n != NONFINITE] if isinstance(props, dict) else []
        constants = self.constants(channel)
        order = _json_object(channel.metadata.get("variables", "{}"))
        return [n for n in order if n in names or n in constants] if order else names

    def constants(self, channel: Channel) -> dict:
        """The fields recorded once, in the channel's metadata (put into every message on reading)."""
        cache = self.__dict__.setdefault("_constants", {})
        if channel.id not in cache:
            cache[channel.id] = _json_object(channel.metadata.get("constants", "{}"))
        return cache[channel.id]

    def decode(self, message: Message) -> dict:
        """The message as a dict, with its channel's constant fields (a :class:`RecordingError` if not JSON)."""
        channel = self.channels.get(message.channel_id)
        topic = channel.topic if channel is not None else f"channel {message.channel_id}"
        try:
            decoded = decode(message.data)
        except (ValueError, RecursionError, AttributeError) as exc:   # (UnicodeDecodeError is a ValueError)
            decoded = exc
        if not isinstance(decoded, dict):
            raise RecordingError(f"{self.path}: the message on {topic} at log time {message.log_time} ns is not "
                                 f"a JSON object of the twin ({str(decoded)[:80]})")
        if channel is not None:
            constants = self.constants(channel)
            if constants:
                decoded.update(constants)
        return decoded

    def counts(self) -> dict[str, int]:
        """Messages read per topic."""
        out = {c.topic: 0 for c in self.channels.values()}
        for cid, n in self.message_counts.items():
            if cid in self.channels:
                out[self.channels[cid].topic] += n
        return out


@dataclass
class RunFile(RunIndex):
    """Everything readable in one ``.mcap`` run file, every message held (:func:`read_run`)."""

    messages: list[Message] = field(default_factory=list)
    attachments: list[Attachment] = field(default_factory=list)

    def topic(self, topic: str) -> tuple[np.ndarray, list[dict]]:
        """(times since the run start [ns], decoded messages) of ``topic``, in log-time order.

        Fields recorded once (the channel's ``constants``) are put into every message. Decoded
        once per topic (the messages are shared between calls: do not modify them).
        """
        cache = self.__dict__.setdefault("_decoded", {})
        if topic not in cache:
            ids = {cid for cid, c in self.channels.items() if c.topic == topic}
            chosen = sorted((m for m in self.messages if m.channel_id in ids), key=lambda m: (m.log_time, m.sequence))
            msgs = [self.decode(m) for m in chosen]
            cache[topic] = (np.array([m.log_time for m in chosen], dtype=np.int64) - self.offset_ns, msgs)
        times, msgs = cache[topic]
        return times.copy(), msgs

    def series(self, topic: str, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(log times [ns], values) of field ``name`` of ``topic``; arrays come as 2-D."""
        times, msgs = self.topic(topic)
        return times, np.array([m[name] for m in msgs], dtype=float)


class _CallerError(Exception):
    """An exception raised by a callback of :func:`scan`, passed through unchanged (not a damaged record)."""

    def __init__(self, error: Exception):
        super().__init__(str(error))
        self.error = error


def _open_recording(path: Path):
    """The file opened for reading, type checked on the descriptor: (file object, size)."""
    if path.is_dir():
        raise RecordingError(f"{path}: is a directory, not an MCAP file")
    try:
        fh = open_regular(path, 1 << 62)
    except FileNotFoundError:
        raise RecordingError(f"{path}: no such file") from None
    except ValueError as exc:
        raise RecordingError(f"{path}: {exc}, not an MCAP file") from None
    return fh, os.fstat(fh.fileno()).st_size


def recording_problem(path: Path) -> str:
    """Why the existing file ``path`` is not an MCAP recording ("" if it is one: it starts with the MCAP magic,
    as does one a killed run left unfinished)."""
    try:
        with open_regular(path, 1 << 62) as fh:
            head = fh.read(len(MCAP0_MAGIC))
    except OSError as exc:
        return f"cannot read it ({exc.strerror or exc})"
    except ValueError as exc:
        return str(exc)
    return "" if head == MCAP0_MAGIC else "it does not start like an MCAP file"


def scan(path: str | Path, on_message, limits: ReadLimits = ReadLimits(), index: RunIndex | None = None,
         on_record=None, on_progress=None) -> RunIndex:
    """Read ``path`` front to back, record by record (see the module docstring), holding one at a time.

    Parameters
    ----------
    on_message : callable
        ``on_message(index, message)`` for each message in file order; ``index`` knows the
        channels and schemas seen so far. It may raise :class:`RecordingError` (the scan stops).
    index : RunIndex, optional
        Filled in and returned (default: a new one).
    on_record : callable, optional
        ``on_record(record)`` for every other record (schemas, channels, metadata, attachments).
    on_progress : callable, optional
        ``on_progress(bytes read so far, file size)`` after each top-level record.

    Raises
    ------
    RecordingError
        No such file, not a regular file, not MCAP (no readable header).
    """
    path = Path(path)
    run = index if index is not None else RunIndex(path=path)
    budget = Budget(limits)
    fh, size = _open_recording(path)
    run.file_size = size

    def take(record) -> None:
        if isinstance(record, Message):
            budget.message()
            run.message_counts[record.channel_id] = run.message_counts.get(record.channel_id, 0) + 1
            if run.last_log_time is None or record.log_time > run.last_log_time:
                run.last_log_time = record.log_time
            try:
                on_message(run, record)
            except Exception as exc:
                raise _CallerError(exc) from exc
            return
        if isinstance(record, Header):
            run.header = record
        elif isinstance(record, Schema):
            run.schemas[record.id] = record
        elif isinstance(record, Channel):
            run.channels[record.id] = record
        elif isinstance(record, Metadata):
            run.metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Attachment):
            run.attachment_count += 1
        elif isinstance(record, Footer):
            run.complete = True
        if on_record is not None:
            try:
                on_record(record)
            except Exception as exc:
                raise _CallerError(exc) from exc

    with fh:
        stream = Bounded(fh, size)
        records = StreamReader(stream, emit_chunks=True, validate_crcs=False,
                               record_size_limit=min(size, limits.max_chunk_bytes + 4096)).records
        while True:
            at = stream.tell()
            try:
                record = next(records)
                for r in (chunk_records(record, budget) if isinstance(record, Chunk) else (record,)):
                    take(r)
            except StopIteration:
                break
            except _CallerError as wrapped:   # the caller's own error (a message it refused, a full disk)
                raise wrapped.error from None
            except Exception as exc:   # a truncated or damaged record, or a limit: keep what came before
                why = str(exc) if isinstance(exc, RecordingError) else f"{type(exc).__name__} {str(exc)[:100]}"
                run.note = (f"read linearly; stopped at the record at byte {at} of {size}: {why}"
                            if at < size else "")
                run.complete = False
                break
            if on_progress is not None:
                on_progress(stream.tell(), size)
    if run.header is None:
        if size == len(MCAP0_MAGIC) and not recording_problem(path):   # a writer opened it, no record on disk yet
            raise RecordingError(f"{path}: holds only the MCAP magic (8 bytes): a run that has not written its "
                                 "header yet, or was killed before it did; nothing to read")
        raise RecordingError(f"{path}: not an MCAP file, or nothing readable in it ({run.note})")
    if not run.complete and not run.note:
        run.note = "read linearly; the file ends without its footer"
    return run


def read_run(path: str | Path, limits: ReadLimits = ReadLimits()) -> RunFile:
    """Read a run file (also a truncated or damaged one; see the module docstring), every message kept.

    Parameters
    ----------
    path : str or Path
        The ``.mcap`` file.
    limits : ReadLimits
        What the file may make the reader hold.

    Raises
    ------
    RecordingError
        No such file, not an MCAP file, or not even its header is readable.
    """
    path = Path(path)
    run = RunFile(path=path)

    def keep(record) -> None:
        if isinstance(record, Attachment):
            run.attachments.append(record)

    scan(path, lambda _, m: run.messages.append(m), limits, index=run, on_record=keep)
    run.messages.sort(key=lambda m: (m.log_time, m.sequence))
    return run


def recover(source: str | Path, target: str | Path, limits: ReadLimits = ReadLimits(),
            on_progress=None) -> RunIndex:
    """Rewrite the readable part of ``source`` into a valid MCAP file ``target``, one record at a time.

    Returns the :class:`RunIndex` read from ``source`` (with ``limits``).
    """
    source, target = Path(source), Path(target)
    if target.resolve() == source.resolve():
        raise RecordingError(f"{target}: recover into a new file, not over the damaged one")
    _open_recording(source)[0].close()          # a missing or non-MCAP source: no output file at all
    with atomic_output(target) as part, open(part, "wb") as fh:
        writer = Writer(fh, compression=CompressionType.ZSTD)
        started, schema_map, chan_map = [], {}, {}

        def start(run: RunIndex) -> None:
            if not started and run.header is not None:
                writer.start(profile=run.header.profile, library=run.header.library)
                started.append(True)

        def record(r) -> None:
            if isinstance(r, Header):
                writer.start(profile=r.profile, library=r.library)
                started.append(True)
            elif not started:
                return
            elif isinstance(r, Schema) and r.id not in schema_map:
                schema_map[r.id] = writer.register_schema(r.name, r.encoding, r.data)
            elif isinstance(r, Channel) and r.id not in chan_map:
                chan_map[r.id] = writer.register_channel(r.topic, r.message_encoding,
                                                         schema_map.get(r.schema_id, 0), dict(r.metadata))
            elif isinstance(r, Metadata):
                writer.add_metadata(r.name, dict(r.metadata))
            elif isinstance(r, Attachment):
                writer.add_attachment(r.create_time, r.log_time, r.name, r.media_type, r.data)

        def message(run: RunIndex, m: Message) -> None:
            start(run)
            if m.channel_id in chan_map:
                writer.add_message(chan_map[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)

        run = scan(source, message, limits, on_record=record, on_progress=on_progress)
        last = run.last_log_time or 0
        writer.add_metadata("recovery", {
            "source": str(source.resolve()), "source_complete": str(run.complete).lower(),
            "messages": str(run.n_messages), "last_log_time_ns": str(last), "note": run.note})
        if "outcome" not in run.metadata:
            writer.add_metadata("outcome", {"status": "killed", "message": "the run ended without finishing "
                                            "its file; recovered from its finished chunks",
                                            "steps": "", "end_log_time_ns": str(last), "wall_s": "", "dostep_s": "{}"})
        writer.finish()
    return run
