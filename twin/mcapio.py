"""Reading recorded runs, also truncated ones, and making a truncated file whole.

:func:`read_run` first uses mcap's seeking reader (summary and indexes at the
end of the file). A run killed with SIGKILL has no summary and ends inside a
chunk; the seeking reader fails on it, so the fallback reads the file from the
start, record by record, keeps every chunk whose CRC checks, and stops at the
first broken record. :func:`recover` writes what was readable into a new,
valid file (plus a ``recovery`` metadata record).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.reader import SeekingReader
from mcap.records import Attachment, Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from .errors import RecordingError
from .schemas import decode

__all__ = ["RunFile", "read_run", "recover"]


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

    def topic(self, topic: str) -> tuple[np.ndarray, list[dict]]:
        """(log times [ns], decoded messages) of ``topic``, in log-time order."""
        ids = {cid for cid, c in self.channels.items() if c.topic == topic}
        chosen = sorted((m for m in self.messages if m.channel_id in ids), key=lambda m: (m.log_time, m.sequence))
        return np.array([m.log_time for m in chosen], dtype=np.int64), [decode(m.data) for m in chosen]

    def series(self, topic: str, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(log times [ns], values) of field ``name`` of ``topic``; arrays come as 2-D."""
        times, msgs = self.topic(topic)
        return times, np.array([m[name] for m in msgs], dtype=float)

    def fields(self, topic: str) -> list[str]:
        """Field names of ``topic``'s messages (those of its first message; [] if it has none)."""
        ids = {cid for cid, c in self.channels.items() if c.topic == topic}
        first = next((m for m in self.messages if m.channel_id in ids), None)
        return list(decode(first.data)) if first is not None else []

    def counts(self) -> dict[str, int]:
        out = {c.topic: 0 for c in self.channels.values()}
        for m in self.messages:
            out[self.channels[m.channel_id].topic] += 1
        return out


def _read_seeking(path: Path) -> RunFile:
    with open(path, "rb") as fh:
        reader = SeekingReader(fh, validate_crcs=True)
        summary = reader.get_summary()
        if summary is None:
            raise RecordingError("no summary section")
        run = RunFile(path=path, complete=True, header=reader.get_header())
        run.schemas = dict(summary.schemas)
        run.channels = dict(summary.channels)
        run.messages = [m for _, _, m in reader.iter_messages(log_time_order=True)]
        run.metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        run.attachments = list(reader.iter_attachments())
    return run


def _read_linear(path: Path, note: str) -> RunFile:
    run = RunFile(path=path, complete=False, note=note)

    def take(record) -> None:
        if isinstance(record, Header):
            run.header = record
        elif isinstance(record, Schema):
            run.schemas[record.id] = record
        elif isinstance(record, Channel):
            run.channels[record.id] = record
        elif isinstance(record, Message):
            run.messages.append(record)
        elif isinstance(record, Metadata):
            run.metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Attachment):
            run.attachments.append(record)
        elif isinstance(record, Footer):
            run.complete = True

    with open(path, "rb") as fh:
        records = StreamReader(fh, emit_chunks=True, validate_crcs=False).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except Exception as exc:   # a truncated record: keep what came before
                run.note += f"; stopped at byte {fh.tell()} of {path.stat().st_size}: {type(exc).__name__}"
                break
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except Exception as exc:
                    run.note += f"; dropped a damaged chunk: {type(exc).__name__}"
                    break
                for r in inner:
                    take(r)
            else:
                take(record)
    if run.header is None:
        raise RecordingError(f"{path}: not an MCAP file, or nothing readable in it ({run.note.strip('; ')})")
    run.messages.sort(key=lambda m: (m.log_time, m.sequence))
    return run


def read_run(path: str | Path) -> RunFile:
    """Read a run file; fall back to a linear read if the file has no valid summary.

    Raises
    ------
    RecordingError
        Not an MCAP file, or not even its header is readable.
    """
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: no such file")
    try:
        return _read_seeking(path)
    except Exception as exc:
        return _read_linear(path, note=f"seeking read failed ({type(exc).__name__}: {exc}); read linearly")


def recover(source: str | Path, target: str | Path) -> RunFile:
    """Rewrite the readable part of ``source`` into a valid MCAP file ``target``.

    Returns the :class:`RunFile` read from ``source``.
    """
    run = read_run(source)
    target = Path(target)
    if target.resolve() == Path(source).resolve():
        raise RecordingError(f"{target}: recover into a new file, not over the damaged one")
    with open(target, "wb") as fh:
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
