"""Reading recorded runs, also truncated or damaged ones, and making a truncated file whole.

A run file may come from elsewhere (a colleague, a bug report), so it is read
as untrusted input, front to back, record by record, never through its index
(a summary section that lies cannot send the reader anywhere):

* a record may not claim more bytes than the file has left, and no read asks
  the operating system for more than that (:class:`_Bounded`);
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
"""
from __future__ import annotations

import dataclasses
import io
import json
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.records import Attachment, Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from .errors import RecordingError
from .files import atomic_output
from .schemas import NONFINITE, decode

__all__ = ["RunFile", "ReadLimits", "read_run", "recover"]

_PIECE = 1 << 20   # decompression step [bytes]


@dataclass(frozen=True)
class ReadLimits:
    """What one run file may make the reader hold (the defaults read any file the twin writes).

    Parameters
    ----------
    max_chunk_bytes : int
        Uncompressed size one chunk may declare (the recorder writes chunks of at
        most ``record.chunk_kib`` <= 1 GiB). [bytes]
    max_total_bytes : int
        Uncompressed size of all chunks of the file together. [bytes]
    max_messages : int
        Messages kept from the file. [-]
    """

    max_chunk_bytes: int = 1 << 30
    max_total_bytes: int = 4 << 30
    max_messages: int = 50_000_000


class _Bounded:
    """A binary file whose reads never ask for more than what is left of it.

    (Not an ``io.RawIOBase``: mcap would wrap that in a ``BufferedReader``,
    whose ``read(n)`` allocates ``n`` bytes before reading.)
    """

    def __init__(self, fh, size: int):
        self._fh, self._size, self._pos = fh, size, 0

    def read(self, n: int = -1) -> bytes:
        left = self._size - self._pos
        data = self._fh.read(left if n is None or n < 0 or n > left else n)
        self._pos += len(data)
        return data

    def tell(self) -> int:
        return self._pos


class _Budget:
    """The limits left for the rest of one file."""

    def __init__(self, limits: ReadLimits):
        self.limits = limits
        self.bytes = limits.max_total_bytes
        self.messages = limits.max_messages

    def chunk(self, chunk: Chunk) -> None:
        size = chunk.uncompressed_size
        if size > self.limits.max_chunk_bytes:
            raise RecordingError(f"a chunk declares {size} bytes uncompressed, more than the limit of "
                                 f"{self.limits.max_chunk_bytes}")
        if size > self.bytes:
            raise RecordingError(f"the chunks declare more than the limit of {self.limits.max_total_bytes} "
                                 "bytes uncompressed in all")
        self.bytes -= size

    def message(self) -> None:
        self.messages -= 1
        if self.messages < 0:
            raise RecordingError(f"more than the limit of {self.limits.max_messages} messages")


def _inflate(chunk: Chunk) -> bytes:
    """The chunk's records, decompressed in pieces: never more than it declares, CRC checked."""
    size = chunk.uncompressed_size
    if chunk.compression == "":
        reader = io.BytesIO(chunk.data)
    elif chunk.compression == "zstd":
        import zstandard
        reader = zstandard.ZstdDecompressor().stream_reader(io.BytesIO(chunk.data))
    elif chunk.compression == "lz4":
        import lz4.frame
        reader = lz4.frame.LZ4FrameFile(io.BytesIO(chunk.data))
    else:
        raise RecordingError(f"a chunk has the unknown compression {chunk.compression[:40]!r}")
    pieces, n = [], 0
    while n <= size:
        piece = reader.read(min(_PIECE, size + 1 - n))
        if not piece:
            break
        pieces.append(piece)
        n += len(piece)
    if n != size:
        raise RecordingError(f"a chunk decompresses to {'more than' if n > size else n} bytes, it declares {size}")
    data = b"".join(pieces)
    if chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
        raise RecordingError("a chunk's CRC does not match its content")
    return data


def _chunk_records(chunk: Chunk, budget: _Budget) -> list:
    budget.chunk(chunk)
    plain = dataclasses.replace(chunk, compression="", data=_inflate(chunk))
    return breakup_chunk(plain, validate_crc=False)


def _json_object(text) -> dict:
    """A JSON object from a file's metadata or schema; {} if it is not one (a foreign or damaged file)."""
    try:
        value = json.loads(text)
    except (ValueError, RecursionError):
        return {}
    return value if isinstance(value, dict) else {}


@dataclass
class RunFile:
    """Everything readable in one ``.mcap`` run file.

    ``complete`` is True when the file has its summary section (the writer
    finished); ``note`` says why the linear fallback was used, if it was.
    """

    path: Path
    complete: bool
    note: str = ""
    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: list[Attachment] = field(default_factory=list)

    def topics(self) -> list[str]:
        return [c.topic for c in self.channels.values()]

    @property
    def offset_ns(self) -> int:
        """What was added to the simulation time to form ``log_time`` (the wall-clock start, or 0). [ns]"""
        return int(self.metadata.get("recording", {}).get("log_time_offset_ns", "0") or 0)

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
        constants = _json_object(channel.metadata.get("constants", "{}"))
        order = _json_object(channel.metadata.get("variables", "{}"))
        return [n for n in order if n in names or n in constants] if order else names

    def topic(self, topic: str) -> tuple[np.ndarray, list[dict]]:
        """(times since the run start [ns], decoded messages) of ``topic``, in log-time order.

        Fields recorded once (the channel's ``constants``) are put into every message. Decoded
        once per topic (the messages are shared between calls: do not modify them).
        """
        cache = self.__dict__.setdefault("_decoded", {})
        if topic not in cache:
            cache[topic] = self._decode_topic(topic)
        times, msgs = cache[topic]
        return times.copy(), msgs

    def _decode_topic(self, topic: str) -> tuple[np.ndarray, list[dict]]:
        ids = {cid for cid, c in self.channels.items() if c.topic == topic}
        chosen = sorted((m for m in self.messages if m.channel_id in ids), key=lambda m: (m.log_time, m.sequence))
        channel = self.channel(topic)
        constants = _json_object(channel.metadata.get("constants", "{}")) if channel is not None else {}
        msgs = [self._decode(topic, m) for m in chosen]
        if constants:
            for m in msgs:
                m.update(constants)
        times = np.array([m.log_time for m in chosen], dtype=np.int64) - self.offset_ns
        return times, msgs

    def _decode(self, topic: str, message: Message) -> dict:
        try:
            decoded = decode(message.data)
        except (ValueError, RecursionError, AttributeError) as exc:   # (UnicodeDecodeError is a ValueError)
            decoded = exc
        if not isinstance(decoded, dict):
            raise RecordingError(f"{self.path}: the message on {topic} at log time {message.log_time} ns is not "
                                 f"a JSON object of the twin ({str(decoded)[:80]})")
        return decoded

    def series(self, topic: str, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(log times [ns], values) of field ``name`` of ``topic``; arrays come as 2-D."""
        times, msgs = self.topic(topic)
        return times, np.array([m[name] for m in msgs], dtype=float)

    def counts(self) -> dict[str, int]:
        out = {c.topic: 0 for c in self.channels.values()}
        for m in self.messages:
            out[self.channels[m.channel_id].topic] += 1
        return out


def _read(path: Path, limits: ReadLimits) -> RunFile:
    run = RunFile(path=path, complete=False)
    budget = _Budget(limits)

    def take(record) -> None:
        if isinstance(record, Header):
            run.header = record
        elif isinstance(record, Schema):
            run.schemas[record.id] = record
        elif isinstance(record, Channel):
            run.channels[record.id] = record
        elif isinstance(record, Message):
            budget.message()
            run.messages.append(record)
        elif isinstance(record, Metadata):
            run.metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Attachment):
            run.attachments.append(record)
        elif isinstance(record, Footer):
            run.complete = True

    size = path.stat().st_size
    with open(path, "rb") as fh:
        stream = _Bounded(fh, size)
        records = StreamReader(stream, emit_chunks=True, validate_crcs=False, record_size_limit=size).records
        while True:
            at = stream.tell()
            try:
                record = next(records)
                for r in (_chunk_records(record, budget) if isinstance(record, Chunk) else (record,)):
                    take(r)
            except StopIteration:
                break
            except Exception as exc:   # a truncated or damaged record, or a limit: keep what came before
                why = str(exc) if isinstance(exc, RecordingError) else f"{type(exc).__name__} {str(exc)[:100]}"
                run.note = (f"read linearly; stopped at the record at byte {at} of {size}: {why}"
                            if at < size else "")
                run.complete = False
                break
    if run.header is None:
        raise RecordingError(f"{path}: not an MCAP file, or nothing readable in it ({run.note})")
    if not run.complete and not run.note:
        run.note = "read linearly; the file ends without its footer"
    run.messages.sort(key=lambda m: (m.log_time, m.sequence))
    return run


def read_run(path: str | Path, limits: ReadLimits = ReadLimits()) -> RunFile:
    """Read a run file (also a truncated or damaged one; see the module docstring).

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
    if path.is_dir():
        raise RecordingError(f"{path}: is a directory, not an MCAP file")
    if not path.is_file():
        raise RecordingError(f"{path}: no such file")
    return _read(path, limits)


def recover(source: str | Path, target: str | Path, limits: ReadLimits = ReadLimits()) -> RunFile:
    """Rewrite the readable part of ``source`` into a valid MCAP file ``target``.

    Returns the :class:`RunFile` read from ``source`` (with ``limits``).
    """
    run = read_run(source, limits)
    target = Path(target)
    if target.resolve() == Path(source).resolve():
        raise RecordingError(f"{target}: recover into a new file, not over the damaged one")
    with atomic_output(target) as part, open(part, "wb") as fh:
        writer = Writer(fh, compression=CompressionType.ZSTD)
        writer.start(profile=run.header.profile, library=run.header.library)
        schema_map = {sid: writer.register_schema(s.name, s.encoding, s.data) for sid, s in sorted(run.schemas.items())}
        chan_map = {cid: writer.register_channel(c.topic, c.message_encoding, schema_map.get(c.schema_id, 0),
                                                 dict(c.metadata)) for cid, c in sorted(run.channels.items())}
        for m in run.messages:
            if m.channel_id in chan_map:
                writer.add_message(chan_map[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)
        for name, data in run.metadata.items():
            writer.add_metadata(name, data)
        for a in run.attachments:
            writer.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
        last = max((m.log_time for m in run.messages), default=0)
        writer.add_metadata("recovery", {
            "source": str(Path(source).resolve()), "source_complete": str(run.complete).lower(),
            "messages": str(len(run.messages)), "last_log_time_ns": str(last), "note": run.note})
        if "outcome" not in run.metadata:
            writer.add_metadata("outcome", {"status": "killed", "message": "the run ended without finishing "
                                            "its file; recovered from its finished chunks",
                                            "steps": "", "end_log_time_ns": str(last), "wall_s": "", "dostep_s": "{}"})
        writer.finish()
    return run
