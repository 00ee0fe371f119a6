"""The records of a run file, read under limits: the reading side's building blocks for :mod:`twin.mcapio`.

* :class:`ReadLimits`: what one file may make the reader hold;
* :class:`Bounded`: a file whose reads never ask for more than what is left of it;
* :class:`Budget`: the limits left for the rest of one file;
* :func:`chunk_records`: a chunk's schema, channel and message records, one at a
  time, after the chunk was decompressed in pieces into one buffer of its
  declared size (never more) and its CRC checked.
"""
from __future__ import annotations

import io
import zlib
from dataclasses import dataclass

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Schema

from .errors import RecordingError

__all__ = ["ReadLimits", "Bounded", "Budget", "chunk_records"]

_PIECE = 1 << 20   # decompression step [bytes]


@dataclass(frozen=True)
class ReadLimits:
    """What one run file may make the reader hold (the defaults read any file the twin writes).

    Parameters
    ----------
    max_chunk_bytes : int
        Uncompressed size one chunk may declare, and the largest record read (the
        recorder writes chunks of ``record.chunk_kib`` = 1 MiB by default, at most
        64 MiB); a pass over the file holds at most two such buffers. [bytes]
    max_total_bytes : int
        Uncompressed size of all chunks of the file together. [bytes]
    max_messages : int
        Messages kept from the file. [-]
    """

    max_chunk_bytes: int = 64 << 20
    max_total_bytes: int = 4 << 30
    max_messages: int = 50_000_000


class Bounded:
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


class Budget:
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


def _inflate(chunk: Chunk) -> bytes | bytearray:
    """The chunk's records, decompressed in pieces into one buffer: never more than it declares, CRC checked."""
    size = chunk.uncompressed_size
    if chunk.compression == "":
        data = chunk.data
        if len(data) != size:
            raise RecordingError(f"a chunk holds {len(data)} bytes, it declares {size}")
    else:
        if chunk.compression == "zstd":
            import zstandard
            reader = zstandard.ZstdDecompressor().stream_reader(io.BytesIO(chunk.data))
        elif chunk.compression == "lz4":
            import lz4.frame
            reader = lz4.frame.LZ4FrameFile(io.BytesIO(chunk.data))
        else:
            raise RecordingError(f"a chunk has the unknown compression {chunk.compression[:40]!r}")
        data, n = bytearray(size), 0
        while True:
            piece = reader.read(min(_PIECE, size + 1 - n))
            if not piece:
                break
            if n + len(piece) > size:
                raise RecordingError(f"a chunk decompresses to more than {size} bytes, it declares {size}")
            data[n:n + len(piece)] = piece
            n += len(piece)
        if n != size:
            raise RecordingError(f"a chunk decompresses to {n} bytes, it declares {size}")
    if chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
        raise RecordingError("a chunk's CRC does not match its content")
    return data


class _View:
    """``read(n)`` over a buffer without copying it whole (``io.BytesIO`` would)."""

    def __init__(self, data):
        self._mv, self._pos = memoryview(data), 0

    def read(self, n: int) -> bytes:
        piece = bytes(self._mv[self._pos:self._pos + n])
        self._pos += len(piece)
        return piece


def chunk_records(chunk: Chunk, budget: Budget):
    """The schema, channel and message records of a chunk, one at a time (never a list of them all)."""
    budget.chunk(chunk)
    data = _inflate(chunk)
    stream = ReadDataStream(_View(data))
    while stream.count < len(data):
        opcode = stream.read1()
        length = stream.read8()
        if opcode == Opcode.MESSAGE:
            yield Message.read(stream, length)
        elif opcode == Opcode.CHANNEL:
            yield Channel.read(stream)
        elif opcode == Opcode.SCHEMA:
            yield Schema.read(stream)
        else:
            stream.read(length)
